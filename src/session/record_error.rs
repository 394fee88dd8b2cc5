//! The one error of a record's files: the file or directory, and what the system said.
//! Every part of the session that writes the record (rows, checkpoint, `session.toml`, the
//! syncer) reports it, so it sits below all of them.

use std::io;
use std::path::{Path, PathBuf};

/// A file of the record that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("session record {path}: {source}")]
pub struct RecordError {
    /// The file or directory.
    pub path: PathBuf,
    /// What went wrong.
    pub source: io::Error,
}

impl RecordError {
    /// An error of `path`.
    pub fn at(path: &Path) -> impl FnOnce(io::Error) -> RecordError + '_ {
        move |source| RecordError {
            path: path.to_owned(),
            source,
        }
    }
}
