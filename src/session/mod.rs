//! A study session: `contingency run` (live, on hardware or the built-in simulator) and
//! `contingency replay` (a recorded session or capture, at full speed).
//!
//! - [`config`]: the protocol's settings (TOML).
//! - [`core`]: phases, pipeline, kicks and record rows on the processing thread; the same
//!   for live sessions and replays.
//! - [`record`]: the session directory and its files.
//! - [`live`]: the threads of a live session: IMU reader, processing, robot, status.
//! - [`replay`]: the same core over a capture, with the recorded robot timeline.

pub mod config;
pub mod core;
pub mod live;
pub mod record;
pub mod replay;

use crate::adaptation::agent::{Agent, QTable};
use crate::adaptation::live::AdaptivePolicy;
use crate::adaptation::profile::Profile;
use crate::train_tool::{self, TrainRequest};
use config::SessionConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The default simulated infant (and profile) when none is named: U05 of the paper.
pub const DEFAULT_PROFILE: &str = include_str!("../../fixtures/infants/U05.toml");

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
    /// Times the IMU link was reopened.
    pub reconnects: u64,
}

/// `session.toml`: everything needed to understand and replay the session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionInfo {
    /// Program and version that ran it.
    pub program: String,
    /// The infant's pseudonymous id.
    pub infant: String,
    /// Seed of the agent's exploration (and the simulator's world).
    pub seed: u64,
    /// Speed factor of the simulated world (1 on hardware).
    pub speed: f64,
    /// Wall-clock start, µs since the Unix epoch.
    pub started_unix_us: u64,
    /// `running`, `completed`, `interrupted`, or what failed.
    pub ended: String,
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
    /// The protocol's settings.
    pub config: SessionConfig,
    /// The infant's profile.
    pub profile: Profile,
}

impl SessionInfo {
    /// As TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Reads a session directory's `session.toml`.
    pub fn load(dir: &Path) -> Result<SessionInfo, String> {
        let path = dir.join("session.toml");
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let info: SessionInfo =
            toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        info.config
            .check()
            .map_err(|e| format!("{}: config: {e}", path.display()))?;
        Ok(info)
    }
}

/// The program's name and version, as `session.toml` gives them.
pub fn program() -> String {
    format!("contingency {}", env!("CARGO_PKG_VERSION"))
}

/// The profile at `path`, or the default one.
pub fn load_profile(path: Option<&Path>) -> Result<Profile, String> {
    match path {
        Some(p) => Profile::load(p).map_err(|e| e.to_string()),
        None => {
            Profile::parse(DEFAULT_PROFILE, "the built-in profile U05").map_err(|e| e.to_string())
        }
    }
}

/// The starting Q-table: read from `policy` (a `qtable.csv` of `contingency train`), or
/// trained from the profile now with `train`'s calibrated defaults and `seed`. Returns the
/// table and where it came from.
pub fn starting_table(
    profile: &Profile,
    policy: Option<&Path>,
    seed: u64,
) -> Result<(QTable, String), String> {
    match policy {
        Some(path) => train_tool::read_qtable(path)
            .map(|t| (t, path.display().to_string()))
            .map_err(|e| e.to_string()),
        None => {
            let request = TrainRequest {
                seed,
                ..TrainRequest::default()
            };
            let agent = train_tool::train_profile(profile, &request, |_| {});
            Ok((
                agent.table().clone(),
                format!("trained from the profile in-process (train defaults, seed {seed})"),
            ))
        }
    }
}

/// The session's agent: goes on from `table`, exploring at `train`'s lowest ε when learning
/// online, seeded from `seed`.
pub fn adaptive_policy(
    profile: &Profile,
    table: QTable,
    config: &SessionConfig,
    seed: u64,
) -> AdaptivePolicy {
    let mut learning = TrainRequest::default().learning(profile);
    learning.epsilon = learning.epsilon_min;
    let agent = Agent::from_table(learning, table, seed ^ 0x5E55_1011);
    AdaptivePolicy::new(
        agent,
        profile.gamma(),
        config.adaptation.start_level,
        config.adaptation.online,
    )
}
