//! `session.toml`: everything needed to understand and replay a session, versioned.
//!
//! Format 2 (this program) writes `format = 2`; a record without the key is format 1, from
//! before the record had a number. Both have the same CSV files and columns and are read
//! alike; a newer format is refused, naming it.

use super::config::SessionConfig;
use contingency_model::profile::Profile;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The record format this program writes.
pub const FORMAT: u32 = 2;

/// What a session ended with.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Totals {
    /// Samples processed.
    pub samples: u64,
    /// Movements of the rewarded leg.
    pub movements: u64,
    /// Kicks ordered (demonstration and reward).
    pub kicks: u64,
    /// Samples the ring dropped (the processing thread fell behind).
    pub ring_dropped: u64,
    /// Corrupt frame candidates the decoder rejected.
    pub corrupt: u64,
    /// Records missing by the sensors' counters.
    pub gaps: u64,
    /// Gaps the detector bridged (short ones: movements went on across them).
    #[serde(default)]
    pub gaps_bridged: u64,
    /// Gaps that closed an open movement or a restarted stream (too long to bridge).
    #[serde(default)]
    pub gaps_closing: u64,
    /// Times the IMU link was reopened.
    pub reconnects: u64,
}

/// How far the data can be trusted: the share of records lost.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataQuality {
    /// Records lost ÷ records the sensors sent (received + lost), by their counters.
    pub lost_share: f64,
    /// Whether that share is at most the config's `quality.max_lost_share`.
    pub reliable: bool,
}

impl DataQuality {
    /// The quality of `totals` against `max_lost_share`.
    pub fn of(totals: &Totals, max_lost_share: f64) -> DataQuality {
        let sent = totals.samples + totals.gaps;
        let lost_share = if sent == 0 {
            0.0
        } else {
            totals.gaps as f64 / sent as f64
        };
        DataQuality {
            lost_share,
            reliable: lost_share <= max_lost_share,
        }
    }
}

/// `session.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionInfo {
    /// The record's format ([`FORMAT`]; 1 when absent).
    #[serde(default = "format_1")]
    pub format: u32,
    /// Program and version that ran it.
    pub program: String,
    /// The infant's pseudonymous id.
    pub infant: String,
    /// Seed of the agent's exploration (and the simulator's world).
    pub seed: u64,
    /// Speed factor of the simulated world (1 on hardware, 0 for a replay).
    pub speed: f64,
    /// Wall-clock start, µs since the Unix epoch.
    pub started_unix_us: u64,
    /// `running`, `completed`, `interrupted`, or what failed.
    pub ended: String,
    /// Times `run --resume` went on with the session after it stopped without ending.
    #[serde(default)]
    pub resumes: u32,
    /// The IMU access point's address.
    pub imu: String,
    /// The robot's address.
    pub robot: String,
    /// Whether the devices were the built-in simulator's.
    pub simulated: bool,
    /// Sensors streaming.
    pub sensors: Vec<u16>,
    /// The rewarded leg's sensor.
    pub target_sensor: u16,
    /// Output rate, Hz.
    pub rate_hz: f32,
    /// Where the starting Q-table came from (it is saved as `policy.csv`).
    pub policy: String,
    /// Counts at the end.
    pub totals: Totals,
    /// How far the data can be trusted (absent in format 1).
    #[serde(default)]
    pub quality: DataQuality,
    /// The protocol's settings.
    pub config: SessionConfig,
    /// The infant's profile.
    pub profile: Profile,
    /// Each resume, in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub resumed: Vec<Resumed>,
}

/// One `run --resume`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Resumed {
    /// The capture the resumed run recorded (a new file beside the first).
    pub capture: String,
    /// Samples of the capture before it that the session went on from (its checkpoint's).
    pub after_samples: u64,
    /// The checkpoint it went on from, kept as this file.
    pub checkpoint: String,
    /// Wall time from that checkpoint to the resume, s.
    pub wall_lost_s: f64,
}

fn format_1() -> u32 {
    1
}

/// Why a `session.toml` could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum InfoError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// Not a `session.toml` (the message names the key).
    #[error("{path}: {source}")]
    Syntax {
        /// The file.
        path: PathBuf,
        /// What the TOML reader said.
        source: toml::de::Error,
    },
    /// A format this program does not know.
    #[error("{path}: format = {format} is newer than this program's {FORMAT}")]
    Format {
        /// The file.
        path: PathBuf,
        /// The record's format.
        format: u32,
    },
    /// Its settings or profile break a rule.
    #[error("{path}: {problem}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The rule, naming the key.
        problem: String,
    },
    /// It has no TOML form.
    #[error("cannot write session.toml: {0}")]
    Serialize(#[from] toml::ser::Error),
    /// It could not be written.
    #[error(transparent)]
    Write(#[from] super::record_error::RecordError),
}

impl SessionInfo {
    /// Reads and checks a session directory's `session.toml`.
    pub fn load(dir: &Path) -> Result<SessionInfo, InfoError> {
        let path = dir.join("session.toml");
        let text = std::fs::read_to_string(&path).map_err(|source| InfoError::Read {
            path: path.clone(),
            source,
        })?;
        let info: SessionInfo = toml::from_str(&text).map_err(|source| InfoError::Syntax {
            path: path.clone(),
            source,
        })?;
        if info.format > FORMAT {
            return Err(InfoError::Format {
                path,
                format: info.format,
            });
        }
        let invalid = |problem: String| InfoError::Invalid {
            path: path.clone(),
            problem,
        };
        info.config
            .check()
            .map_err(|e| invalid(format!("config: {e}")))?;
        let profile = toml::to_string(&info.profile)?;
        Profile::parse(&profile, "its profile").map_err(|e| invalid(e.to_string()))?;
        Ok(info)
    }

    /// Writes it as `dir/session.toml`, owner-only and synced, replaced whole (a crash
    /// leaves the old one or the new one).
    pub fn write(&self, dir: &Path) -> Result<(), InfoError> {
        let path = dir.join("session.toml");
        let text = toml::to_string(self)?;
        crate::files::replace_owner_only(&path, &text)
            .map_err(super::record_error::RecordError::at(&path))?;
        Ok(())
    }
}

/// The program's name and version, as `session.toml` gives them.
pub fn program() -> String {
    format!("contingency {}", env!("CARGO_PKG_VERSION"))
}
