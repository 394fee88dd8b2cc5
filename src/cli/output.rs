//! The one error of what a command writes: its standard output, or a file of its results.
//! Every command's error carries it (`Output`), so a closed standard output (`| head`) is
//! told apart the same way everywhere ([`super::exit`]).

use std::io;
use std::path::{Path, PathBuf};

/// What a command writes could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// Standard output.
    #[error("cannot write output: {0}")]
    Stdout(#[from] io::Error),
    /// A file of the command's results.
    #[error("cannot write {path}: {source}")]
    File {
        /// The file or directory.
        path: PathBuf,
        /// What the system said.
        source: io::Error,
    },
}

impl OutputError {
    /// The error of writing `path`, for `map_err`.
    pub fn file(path: &Path) -> impl FnOnce(io::Error) -> OutputError + use<> {
        let path = path.to_owned();
        move |source| OutputError::File { path, source }
    }

    /// Whether standard output was closed by its reader (`| head`): not a failure.
    pub fn closed_stdout(&self) -> bool {
        matches!(self, OutputError::Stdout(e) if e.kind() == io::ErrorKind::BrokenPipe)
    }
}

/// `?` on a write to standard output gives the command's error: `impl From<io::Error>` for
/// an error with an `Output(#[from] OutputError)` variant.
macro_rules! stdout_error {
    ($error:ty) => {
        impl From<std::io::Error> for $error {
            fn from(e: std::io::Error) -> $error {
                <$error>::from($crate::cli::output::OutputError::Stdout(e))
            }
        }
    };
}
pub(crate) use stdout_error;

/// Writes a shard's file into `dir` (made owner-only if new) and says so on `out`: how every
/// `--shard` run ends.
pub fn write_shard<S: serde::Serialize, R: serde::Serialize>(
    file: &crate::planning::merge::ShardFile<S, R>,
    dir: &Path,
    out: &mut dyn io::Write,
) -> Result<(), OutputError> {
    crate::files::results_dir(dir).map_err(OutputError::file(dir))?;
    let path = file.write(dir).map_err(OutputError::file(dir))?;
    writeln!(
        out,
        "wrote {} ({} units)",
        path.display(),
        file.results.len()
    )?;
    out.flush()?;
    Ok(())
}
