//! `contingency ctl`: one command to the session running in a directory, through its
//! control socket.

use crate::session::control::CONTROL_SOCKET;
use crate::session::control::{Command, CommandError};
use std::io::{self, BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// `contingency ctl`'s arguments (its help is the command's doc in `cli/mod.rs`).
#[derive(Debug, Clone, clap::Args)]
pub struct CtlArgs {
    /// The running session's record directory.
    pub session_dir: PathBuf,
    /// The command and, for `mark`, its text.
    #[arg(required = true, num_args = 1.., trailing_var_arg = true)]
    pub command: Vec<String>,
}

/// Why a command did not reach a session.
#[derive(Debug, thiserror::Error)]
pub enum CtlError {
    /// Not a command.
    #[error(transparent)]
    Command(#[from] CommandError),
    /// No session listens in the directory.
    #[error("no session runs in {dir}: {source}")]
    NoSession {
        /// The directory.
        dir: PathBuf,
        /// Why the socket could not be reached.
        source: io::Error,
    },
    /// The session went away before answering.
    #[error("the session in {dir} did not answer: {source}")]
    NoAnswer {
        /// The directory.
        dir: PathBuf,
        /// What the socket said.
        source: io::Error,
    },
}

/// Sends the command; prints the session's answer.
pub fn exec(args: &CtlArgs) -> ExitCode {
    match send(&args.session_dir, &args.command.join(" ")) {
        Ok(answer) => {
            let refused = !answer.starts_with("ok");
            let _ = writeln!(io::stdout(), "{answer}");
            if refused {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e @ CtlError::Command(_)) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

/// Sends `line` to the session in `dir`; its answer line (`ok: …` or `error: …`). A line
/// that is no command (a mark with a control character among them) is refused here, before
/// anything is sent.
pub fn send(dir: &Path, line: &str) -> Result<String, CtlError> {
    let command: Command = line.parse()?;
    let no_session = |source| CtlError::NoSession {
        dir: dir.to_owned(),
        source,
    };
    let mut stream = UnixStream::connect(dir.join(CONTROL_SOCKET)).map_err(no_session)?;
    let no_answer = |source| CtlError::NoAnswer {
        dir: dir.to_owned(),
        source,
    };
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .map_err(no_answer)?;
    writeln!(stream, "{command}").map_err(no_answer)?;
    let mut answer = String::new();
    BufReader::new(&stream)
        .read_line(&mut answer)
        .map_err(no_answer)?;
    if answer.is_empty() {
        return Err(no_answer(io::ErrorKind::UnexpectedEof.into()));
    }
    Ok(answer.trim_end().to_owned())
}
