//! The study protocol's settings: phase lengths, the demonstration, learning, the detector,
//! the robot's kick. Read from TOML (unknown keys are refused, naming the key), overridden
//! from the command line, and written into every session's `session.toml`.
//!
//! ```toml
//! [phases]
//! baseline_s = 120.0          # robot inactive
//! demonstration_kicks = 3     # kicks shown before the contingency
//! demonstration_gap_s = 2.0   # quiet time after each demonstration kick
//! segments = 12               # contingency segments...
//! segment_s = 40.0            # ...of 40 s (8 min in all)
//! extinction = true           # robot inactive again afterwards...
//! extinction_s = 120.0        # ...for 2 min
//!
//! [adaptation]
//! start_level = 0             # the first segment's level (0 = low)
//! online = true               # the agent keeps learning in the session
//!
//! [detector]
//! floor_mps2 = 3.0
//! hysteresis_mps2 = 0.5
//! min_pause_ms = 80.0
//! target_sensor = 0           # the rewarded leg's sensor id; 0 = the first one streaming
//! max_bridged_records = 8     # a gap of up to 8 lost records does not end a movement
//!
//! [quality]
//! max_lost_share = 0.2        # more records lost than this share: the data are unreliable
//!
//! [robot]
//! extra_pause_ms = 0.0        # quiet time after a reward kick ends
//! ready_within_s = 10.0       # the robot ready before the baseline, or the run fails
//! # [[robot.kick.joints]]     # the reward kick; default: right knee to 1.2 rad and back
//!
//! [shimmer]                   # Shimmer3 IMUs (--imu shimmer:…) only; unset, as configured
//! # rate_hz = 128.0           # set the sampling rate (--shimmer-rate overrides it)
//! # sensors = "wr_accel,gyro" # set the sensors (--shimmer-sensors overrides it)
//! ```

use crate::pipeline::{DetectorConfig, GateConfig, PipelineConfig, SignalConfig};
use contingency_drivers::nao::KickTrajectory;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Phase lengths, in sensor time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Phases {
    /// Baseline, s.
    pub baseline_s: f64,
    /// Demonstration kicks.
    pub demonstration_kicks: u32,
    /// Quiet time after each demonstration kick, s.
    pub demonstration_gap_s: f64,
    /// Contingency segments.
    pub segments: u32,
    /// Segment length, s.
    pub segment_s: f64,
    /// Whether the extinction phase runs.
    pub extinction: bool,
    /// Extinction, s.
    pub extinction_s: f64,
}

impl Phases {
    /// The protocol's length in sensor time, s, with kicks of `kick_s` (pauses add to it).
    pub fn planned_s(&self, kick_s: f64) -> f64 {
        let demonstration =
            f64::from(self.demonstration_kicks) * (self.demonstration_gap_s + kick_s);
        let extinction = if self.extinction {
            self.extinction_s
        } else {
            0.0
        };
        self.baseline_s + demonstration + f64::from(self.segments) * self.segment_s + extinction
    }
}

impl Default for Phases {
    fn default() -> Phases {
        Phases {
            baseline_s: 120.0,
            demonstration_kicks: 3,
            demonstration_gap_s: 2.0,
            segments: 12,
            segment_s: 40.0,
            extinction: true,
            extinction_s: 120.0,
        }
    }
}

/// The agent in the session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Adaptation {
    /// Level of the first segment, 0 (low) to 4 (high).
    pub start_level: usize,
    /// Whether the agent keeps learning (ε-greedy) or follows its table.
    pub online: bool,
}

impl Default for Adaptation {
    fn default() -> Adaptation {
        Adaptation {
            start_level: 0,
            online: true,
        }
    }
}

/// The movement detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Detector {
    /// Detection floor, m/s².
    pub floor_mps2: f32,
    /// Hysteresis below the floor, m/s².
    pub hysteresis_mps2: f32,
    /// Pause that ends a movement, ms.
    pub min_pause_ms: f64,
    /// The rewarded leg's sensor; 0 = the first sensor the access point lists.
    pub target_sensor: u16,
    /// Gaps of at most this many lost records are bridged (a movement goes on across them);
    /// a longer one closes the open movement.
    pub max_bridged_records: u32,
}

impl Default for Detector {
    fn default() -> Detector {
        let d = DetectorConfig::default();
        Detector {
            floor_mps2: d.floor_mps2,
            hysteresis_mps2: d.hysteresis_mps2,
            min_pause_ms: d.min_pause_us as f64 / 1000.0,
            target_sensor: 0,
            max_bridged_records: d.max_bridged_records,
        }
    }
}

/// When the data of a session are reliable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Quality {
    /// A session that lost a larger share of its records (by the sensors' counters) says its
    /// data are unreliable, in its summary and `session.toml`.
    pub max_lost_share: f64,
}

impl Default for Quality {
    fn default() -> Quality {
        Quality {
            max_lost_share: 0.2,
        }
    }
}

/// The robot's part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Quiet time after a reward kick ends, ms.
    pub extra_pause_ms: f64,
    /// How long the robot may take to be ready (connected, limits read, the kick checked)
    /// before the baseline, s of wall time; a robot not ready by then fails the run.
    pub ready_within_s: f64,
    /// The reward kick.
    pub kick: KickTrajectory,
}

impl Default for RobotConfig {
    fn default() -> RobotConfig {
        RobotConfig {
            extra_pause_ms: 0.0,
            ready_within_s: 10.0,
            kick: KickTrajectory::default(),
        }
    }
}

/// What Shimmer3 IMUs (`--imu shimmer:…`) are set to before the session: `[shimmer]`, or
/// `--shimmer-rate` and `--shimmer-sensors`, which override it. Unset, each device streams as
/// it is configured; an IMU that is not a Shimmer ignores it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ShimmerConfig {
    /// The sampling rate to set, Hz.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    /// The sensors to set: names joined by commas (`wr_accel,gyro`) or the bitmask in hex.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensors: Option<String>,
}

impl ShimmerConfig {
    /// Whether nothing is set (then the record leaves the table out).
    pub fn is_unset(&self) -> bool {
        self.rate_hz.is_none() && self.sensors.is_none()
    }
}

/// Every setting of a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SessionConfig {
    /// Phase lengths.
    pub phases: Phases,
    /// The agent.
    pub adaptation: Adaptation,
    /// The detector.
    pub detector: Detector,
    /// When the data are reliable.
    pub quality: Quality,
    /// The robot.
    pub robot: RobotConfig,
    /// Shimmer3 IMUs' settings.
    #[serde(skip_serializing_if = "ShimmerConfig::is_unset")]
    pub shimmer: ShimmerConfig,
}

/// Seconds as whole µs; the checks keep them finite and non-negative.
pub fn micros(seconds: f64) -> u64 {
    (seconds * 1e6).round() as u64
}

/// A setting the types allow but the study does not.
#[derive(Debug, thiserror::Error)]
pub enum InvalidSetting {
    /// A value outside its range.
    #[error("{key} = {value} {rule}")]
    Value {
        /// The key, as in the file (`phases.segment_s`).
        key: &'static str,
        /// The value given.
        value: String,
        /// The rule it breaks.
        rule: &'static str,
    },
    /// A number outside its range.
    #[error(transparent)]
    Range(contingency_model::limits::OutOfRange),
    /// A reward kick that is not a trajectory.
    #[error("robot.kick: {0}")]
    Kick(#[source] contingency_drivers::nao::NaoError),
}

/// Why a configuration could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}: {source}")]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// Not TOML, or a key or type the config does not have (the message names it).
    #[error("config {origin}: {source}")]
    Syntax {
        /// Where the text came from.
        origin: String,
        /// What the TOML reader said.
        source: toml::de::Error,
    },
    /// A value the study does not allow.
    #[error("config {origin}: {source}")]
    Invalid {
        /// Where the settings came from.
        origin: String,
        /// The setting.
        source: InvalidSetting,
    },
}

impl SessionConfig {
    /// Reads a configuration file; errors name the file and the key.
    pub fn load(path: &Path) -> Result<SessionConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_owned(),
            source,
        })?;
        SessionConfig::parse(&text, &path.display().to_string())
    }

    /// Parses and checks TOML text; `origin` says where it came from in errors.
    pub fn parse(text: &str, origin: &str) -> Result<SessionConfig, ConfigError> {
        let config: SessionConfig = toml::from_str(text).map_err(|source| ConfigError::Syntax {
            origin: origin.to_owned(),
            source,
        })?;
        config.check().map_err(|source| ConfigError::Invalid {
            origin: origin.to_owned(),
            source,
        })?;
        Ok(config)
    }

    /// The configuration as TOML.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    /// Checks values the types allow but the study does not, naming the key.
    pub fn check(&self) -> Result<(), InvalidSetting> {
        let p = &self.phases;
        let bad = |key, value: &dyn std::fmt::Debug, rule| {
            Err(InvalidSetting::Value {
                key,
                value: format!("{value:?}"),
                rule,
            })
        };
        for (key, seconds) in [
            ("phases.baseline_s", p.baseline_s),
            ("phases.demonstration_gap_s", p.demonstration_gap_s),
            ("phases.extinction_s", p.extinction_s),
            ("detector.min_pause_ms", self.detector.min_pause_ms / 1000.0),
            ("robot.extra_pause_ms", self.robot.extra_pause_ms / 1000.0),
            ("robot.ready_within_s", self.robot.ready_within_s),
        ] {
            if !(0.0..=86_400.0).contains(&seconds) {
                return bad(key, &seconds, "is not a duration from 0 to a day (s)");
            }
        }
        if !(0.5..=3600.0).contains(&p.segment_s) {
            return bad(
                "phases.segment_s",
                &p.segment_s,
                "is not from 0.5 to 3600 s",
            );
        }
        if p.segments > 1000 {
            return bad("phases.segments", &p.segments, "is more than 1000");
        }
        if p.demonstration_kicks > 100 {
            return bad(
                "phases.demonstration_kicks",
                &p.demonstration_kicks,
                "is more than 100",
            );
        }
        if self.adaptation.start_level >= contingency_model::LEVELS {
            return bad(
                "adaptation.start_level",
                &self.adaptation.start_level,
                "is not a level (0 = low to 4 = high)",
            );
        }
        self.pipeline(128.0, 0)
            .detector
            .check(|field| format!("detector.{field}"))
            .map_err(InvalidSetting::Range)?;
        let q = self.quality.max_lost_share;
        if !(0.0..=1.0).contains(&q) {
            return bad("quality.max_lost_share", &q, "is not a share from 0 to 1");
        }
        if let Some(hz) = self.shimmer.rate_hz
            && contingency_protocol::shimmer::clock::divider_of(hz).is_err()
        {
            return bad("shimmer.rate_hz", &hz, "is not a rate from 0.5 to 32768 Hz");
        }
        if let Some(sensors) = &self.shimmer.sensors
            && contingency_protocol::shimmer::SensorSet::parse(sensors).is_err()
        {
            return bad(
                "shimmer.sensors",
                sensors,
                "names a sensor a Shimmer3 does not have (docs/shimmer-protocol.md)",
            );
        }
        contingency_drivers::nao::check_shape(&self.robot.kick).map_err(InvalidSetting::Kick)
    }

    /// The pipeline's settings for sensors at `rate_hz` with the rewarded leg `target`.
    pub fn pipeline(&self, rate_hz: f32, target: u16) -> PipelineConfig {
        PipelineConfig {
            rate_hz,
            target_sensor: target,
            signal: SignalConfig::default(),
            detector: DetectorConfig {
                floor_mps2: self.detector.floor_mps2,
                hysteresis_mps2: self.detector.hysteresis_mps2,
                min_pause_us: micros(self.detector.min_pause_ms / 1000.0),
                onset_gyro_rad_s: None,
                max_bridged_records: self.detector.max_bridged_records,
            },
            gate: GateConfig {
                extra_pause_us: micros(self.robot.extra_pause_ms / 1000.0),
            },
            segment_us: micros(self.phases.segment_s),
        }
    }

    /// The session's length in sensor time if every kick took `kick_s`, s.
    pub fn nominal_length_s(&self, kick_s: f64) -> f64 {
        let p = &self.phases;
        p.baseline_s
            + f64::from(p.demonstration_kicks) * (kick_s + p.demonstration_gap_s)
            + f64::from(p.segments) * p.segment_s
            + if p.extinction { p.extinction_s } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_config_is_the_default() {
        let text: String = include_str!("config.rs")
            .lines()
            .filter_map(|l| l.strip_prefix("//! "))
            .skip_while(|l| !l.starts_with("```toml"))
            .skip(1)
            .take_while(|l| !l.starts_with("```"))
            .map(|l| format!("{}\n", l.split('#').next().unwrap_or("")))
            .collect();
        assert_eq!(
            SessionConfig::parse(&text, "docs").unwrap(),
            SessionConfig::default()
        );
        assert_eq!(
            SessionConfig::parse("", "empty").unwrap(),
            SessionConfig::default()
        );
        let toml = SessionConfig::default().to_toml().unwrap();
        assert_eq!(
            SessionConfig::parse(&toml, "round").unwrap(),
            SessionConfig::default()
        );
        // Unset, the Shimmer table is not written (records before it keep their bytes); set,
        // it goes round.
        assert!(!toml.contains("shimmer"), "{toml}");
        let set = SessionConfig::parse(
            "[shimmer]\nrate_hz = 128.0\nsensors = \"wr_accel,gyro\"\n",
            "s",
        )
        .unwrap();
        assert_eq!(set.shimmer.rate_hz, Some(128.0));
        assert_eq!(
            SessionConfig::parse(&set.to_toml().unwrap(), "round").unwrap(),
            set
        );
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused_by_name() {
        let refused = |text: &str| {
            SessionConfig::parse(text, "c.toml")
                .unwrap_err()
                .to_string()
        };
        for (text, expected) in [
            ("[phases]\nbaseline = 60\n", "baseline"),
            ("[phase]\n", "phase"),
            ("[phases]\nsegment_s = 0.0\n", "phases.segment_s = 0.0"),
            (
                "[adaptation]\nstart_level = 7\n",
                "adaptation.start_level = 7",
            ),
            ("[phases]\nbaseline_s = -1.0\n", "phases.baseline_s = -1"),
            ("[phases]\nsegments = 5000\n", "phases.segments = 5000"),
            (
                "[detector]\nfloor_mps2 = 0.0\n",
                "detector.floor_mps2 = 0.0",
            ),
            (
                "[detector]\nhysteresis_mps2 = 3.0\n",
                "detector.hysteresis_mps2 = 3.0 is not from 0 to below the floor",
            ),
            (
                "[shimmer]\nrate_hz = 0.1\n",
                "shimmer.rate_hz = 0.1 is not a rate",
            ),
            (
                "[shimmer]\nsensors = \"gyro,ecg\"\n",
                "shimmer.sensors = \"gyro,ecg\" names a sensor",
            ),
            ("[shimmer]\nrate = 128\n", "rate"),
        ] {
            let e = refused(text);
            assert!(e.contains(expected) && e.contains("c.toml"), "{e}");
        }
    }
}
