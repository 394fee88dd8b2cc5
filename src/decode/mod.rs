//! `contingency decode`: turn a byte capture into frames a person or a script can read.

pub mod imu;
pub mod qi;

use std::io;
use std::path::PathBuf;

/// Why a decode tool stopped. Damage inside the capture is not an error: it is reported in
/// the output and counted in the summary.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// The capture could not be opened or read.
    #[error("cannot read capture {path}: {source}")]
    Read {
        /// The capture's path.
        path: PathBuf,
        /// What the system said.
        source: io::Error,
    },
    /// The output could not be written.
    #[error("cannot write output: {0}")]
    Write(#[from] io::Error),
}

/// How to print decoded frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// An aligned table for reading.
    Table,
    /// One JSON object per frame per line, then a summary line.
    Json,
}

impl Format {
    /// `Json` if `--json` was given, else `Table`.
    pub fn from_json(json: bool) -> Format {
        if json { Format::Json } else { Format::Table }
    }
}
