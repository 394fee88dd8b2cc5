//! The `contingency` command line.

use clap::{Parser, Subcommand};
use contingency::decode::{self, DecodeError, Format};
use std::io::{self, ErrorKind};
use std::path::PathBuf;
use std::process::ExitCode;

/// Runs infant-robot movement-contingency studies: IMU leg-movement peaks in, adaptive NAO
/// reward kicks out.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Decode a byte capture of a wire protocol into readable frames or JSON lines.
    #[command(subcommand)]
    Decode(DecodeCommand),
}

#[derive(Debug, Subcommand)]
enum DecodeCommand {
    /// Decode an IMU access-point capture (the Opal-style protocol, docs/imu-protocol.md).
    ///
    /// FILE holds the raw bytes as read from the access point's serial port. Damage in the
    /// capture does not stop the decode: corrupt candidates are reported with their byte
    /// offset and reason, bytes in no frame are counted, and decoding resumes one byte on.
    /// The exit status is 0 whenever the capture could be read to its end.
    Imu {
        /// The capture file.
        file: PathBuf,
        /// Print one JSON object per frame per line (`offset`, `kind` and the frame's fields),
        /// then a last line `{"summary": {"frames": {KIND: N, ...}, "corrupt": N,
        /// "skipped_bytes": N}}`. Corrupt candidates then go to standard error.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Decode(DecodeCommand::Imu { file, json }) => {
            let format = if json { Format::Json } else { Format::Table };
            let mut out = io::BufWriter::new(io::stdout().lock());
            let mut err = io::stderr().lock();
            decode::imu::decode_file(&file, format, &mut out, &mut err).map(|_| ())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // A reader that stopped early (`| head`) is not a failure of the decode.
        Err(DecodeError::Write(e)) if e.kind() == ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
