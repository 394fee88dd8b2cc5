//! What a calibration is and what each dataset gives: the specification its shards share,
//! θ* and the seeds of each dataset, a dataset's sessions inferred, and the errors; both
//! sources of sessions ([`super::record`] for `run`'s records) use them.

use crate::cli::output::OutputError;
use crate::inference::calibration::{self, ParamOutcome};
use crate::inference::params::{Prior, Space};
use crate::inference::sessions::{RECORD_HEARD_AFTER_S, Session, SessionError};
use crate::inference::{posterior, smc};
use crate::planning::merge::MergeError;
use crate::session::verify::{Damaged, verified_first};
use contingency_model::profile::ProfileError;
use serde::{Deserialize, Serialize};
use sha2::Digest;
use std::path::{Path, PathBuf};

/// Where a calibration's sessions come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    /// Records of `contingency run` on the hardware simulator.
    Run,
    /// The segment-level simulated infant.
    Model,
}

/// Why a calibration stopped.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// `--profile`.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// A `--prior`.
    #[error(transparent)]
    Prior(#[from] crate::cli::infer::InferError),
    /// An option out of its range.
    #[error("--{name} {value} is not {range}")]
    Option {
        /// The option.
        name: &'static str,
        /// Its value.
        value: String,
        /// Its range.
        range: &'static str,
    },
    /// A dataset's θ* makes a profile `run` refuses.
    #[error(
        "dataset {dataset}: the priors drew {values}, a profile `run` refuses ({reason}); narrow the prior with --prior"
    )]
    Truth {
        /// The dataset.
        dataset: u32,
        /// θ*, by name.
        values: String,
        /// Why `run` refuses it.
        reason: String,
    },
    /// A session could not be recorded.
    #[error("{record}: `contingency run` {status}; its standard error is in {log}")]
    Record {
        /// The record.
        record: PathBuf,
        /// How it ended.
        status: String,
        /// Its log.
        log: PathBuf,
    },
    /// A record that does not verify.
    #[error(transparent)]
    Damaged(#[from] Damaged),
    /// A record `infer` cannot use.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// The shards.
    #[error(transparent)]
    Merge(#[from] MergeError),
    /// What the command writes could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

crate::cli::output::stdout_error!(CalibrateError);

/// One estimated parameter and its prior, as the specification holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Estimated {
    /// Its name.
    pub name: String,
    /// Its prior.
    pub prior: Prior,
}

/// Everything that decides a calibration's results: what its shards must share.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrateSpec {
    /// The base profile's infant.
    pub profile: String,
    /// SHA-256 of the base profile's TOML.
    pub profile_sha256: String,
    /// The parameters estimated, in the draws' order, with their priors.
    pub parameters: Vec<Estimated>,
    /// Datasets.
    pub datasets: u32,
    /// Sessions per dataset.
    pub sessions: u32,
    /// Where the sessions come from.
    pub source: Source,
    /// The simulator's speed (`run`).
    pub speed: f64,
    /// SHA-256 of the session configuration `run` read, if one was given.
    pub config_sha256: Option<String>,
    /// Particles per posterior.
    pub particles: usize,
    /// The seed.
    pub seed: u64,
}

impl CalibrateSpec {
    /// The seed of dataset `i`.
    pub(crate) fn dataset_seed(&self, i: u32) -> u64 {
        self.seed.wrapping_mul(1_000_003).wrapping_add(u64::from(i))
    }

    /// The seed of session `k` of dataset `i`.
    pub(crate) fn session_seed(&self, i: u32, k: u32) -> u64 {
        self.dataset_seed(i)
            .wrapping_mul(64)
            .wrapping_add(u64::from(k))
    }
}

/// What one dataset gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetResult {
    /// Its index, from 0.
    pub dataset: u32,
    /// Each parameter's outcome, in the specification's order.
    pub parameters: Vec<ParamOutcome>,
}

/// SHA-256 of the file at `path`, lowercase hex.
pub(crate) fn sha256_of(path: &Path) -> Result<String, CalibrateError> {
    let bytes = std::fs::read(path).map_err(OutputError::file(path))?;
    Ok(format!("{:x}", sha2::Sha256::digest(&bytes)))
}

/// Dataset `i`'s outcomes: `infer`'s posterior of `sessions` against `truth`.
pub(crate) fn inferred(
    space: &Space,
    spec: &CalibrateSpec,
    i: u32,
    truth: &[f64],
    sessions: &[Session],
) -> DatasetResult {
    let settings = smc::Settings {
        particles: spec.particles,
        seed: spec.dataset_seed(i),
        ..smc::Settings::DEFAULT
    };
    let post = posterior(space.clone(), sessions, &settings);
    DatasetResult {
        dataset: i,
        parameters: calibration::outcomes(&post, truth, spec.dataset_seed(i)),
    }
}

/// The sessions of `dirs`, verified first, read as `infer` reads them.
pub(crate) fn recorded(dirs: &[PathBuf]) -> Result<Vec<Session>, CalibrateError> {
    for dir in dirs {
        verified_first(dir, false)?;
    }
    Ok(Session::from_records(dirs, RECORD_HEARD_AFTER_S)?)
}
