//! The `contingency` command line.

use clap::{Parser, Subcommand};
use contingency::decode::{self, DecodeError, Format};
use contingency::detect::{self, DetectError, DetectOptions};
use contingency::pipeline::DetectorConfig;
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
    /// Detect leg movements in a CSV of raw samples of one sensor.
    ///
    /// The CSV needs the header `t_us,ax,ay,az,gx,gy,gz`: sensor time in µs (increasing),
    /// accelerometer in m/s² including gravity, gyroscope in rad/s. The movement signal is the
    /// acceleration magnitude minus gravity; a movement starts above the floor and ends after
    /// the signal stayed below floor − hysteresis for the minimum pause. The sample rate is
    /// taken from the median time step; a missing stretch of samples closes a movement.
    Detect {
        /// The CSV file.
        #[arg(long)]
        samples: PathBuf,
        /// Print one JSON object per movement per line:
        /// `{"start_us":..,"peak_us":..,"end_us":..,"peak_mps2":..}`.
        #[arg(long)]
        json: bool,
        /// Detection floor, m/s².
        #[arg(long, default_value_t = DetectorConfig::default().floor_mps2)]
        floor: f32,
        /// Hysteresis below the floor before a movement may end, m/s².
        #[arg(long, default_value_t = DetectorConfig::default().hysteresis_mps2)]
        hysteresis: f32,
        /// Minimum pause that ends a movement, ms.
        #[arg(long, default_value_t = DetectorConfig::default().min_pause_us / 1000)]
        min_pause_ms: u64,
        /// Low-pass the accelerometer axes (2nd-order Butterworth) at this cut-off, Hz.
        #[arg(long)]
        lowpass_hz: Option<f32>,
        /// Start a movement only while the angular-velocity magnitude exceeds this, rad/s.
        #[arg(long)]
        onset_gyro: Option<f32>,
    },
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
    match Cli::parse().command {
        Command::Decode(DecodeCommand::Imu { file, json }) => {
            let format = if json { Format::Json } else { Format::Table };
            let mut out = io::BufWriter::new(io::stdout().lock());
            let mut err = io::stderr().lock();
            let result = decode::imu::decode_file(&file, format, &mut out, &mut err);
            exit(result, |e| match e {
                DecodeError::Write(e) => Some(e),
                DecodeError::Read { .. } => None,
            })
        }
        Command::Detect {
            samples,
            json,
            floor,
            hysteresis,
            min_pause_ms,
            lowpass_hz,
            onset_gyro,
        } => {
            let options = DetectOptions {
                detector: DetectorConfig {
                    floor_mps2: floor,
                    hysteresis_mps2: hysteresis,
                    min_pause_us: min_pause_ms.saturating_mul(1000),
                    onset_gyro_rad_s: onset_gyro,
                },
                lowpass_hz,
                json,
            };
            let mut out = io::BufWriter::new(io::stdout().lock());
            let result = detect::run(&samples, &options, &mut out);
            exit(result, |e| match e {
                DetectError::Write(e) => Some(e),
                _ => None,
            })
        }
    }
}

/// The exit status of a tool: 0 on success, 2 with the error on standard error otherwise.
/// A reader that stopped early (`| head`) is not a failure.
fn exit<T, E: std::fmt::Display>(
    result: Result<T, E>,
    write_error: impl FnOnce(&E) -> Option<&io::Error>,
) -> ExitCode {
    match result {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) if write_error(&e).is_some_and(|w| w.kind() == ErrorKind::BrokenPipe) => {
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
