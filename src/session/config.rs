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
//!
//! [robot]
//! extra_pause_ms = 0.0        # quiet time after a reward kick ends
//! # [[robot.kick.joints]]     # the reward kick; default: right knee to 1.2 rad and back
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
}

impl Default for Detector {
    fn default() -> Detector {
        let d = DetectorConfig::default();
        Detector {
            floor_mps2: d.floor_mps2,
            hysteresis_mps2: d.hysteresis_mps2,
            min_pause_ms: d.min_pause_us as f64 / 1000.0,
            target_sensor: 0,
        }
    }
}

/// The robot's part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Quiet time after a reward kick ends, ms.
    pub extra_pause_ms: f64,
    /// The reward kick.
    pub kick: KickTrajectory,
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
    /// The robot.
    pub robot: RobotConfig,
}

/// Seconds as whole µs; the checks keep them finite and non-negative.
pub fn micros(seconds: f64) -> u64 {
    (seconds * 1e6).round() as u64
}

impl SessionConfig {
    /// Reads a configuration file; errors name the file and the key.
    pub fn load(path: &Path) -> Result<SessionConfig, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read config {}: {e}", path.display()))?;
        SessionConfig::parse(&text).map_err(|e| format!("config {}: {e}", path.display()))
    }

    /// Parses and checks TOML text.
    pub fn parse(text: &str) -> Result<SessionConfig, String> {
        let config: SessionConfig = toml::from_str(text).map_err(|e| e.to_string())?;
        config.check()?;
        Ok(config)
    }

    /// The configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks values the types allow but the study does not, naming the key.
    pub fn check(&self) -> Result<(), String> {
        let p = &self.phases;
        let day = 86_400.0;
        for (key, v) in [
            ("phases.baseline_s", p.baseline_s),
            ("phases.demonstration_gap_s", p.demonstration_gap_s),
            ("phases.extinction_s", p.extinction_s),
            ("detector.min_pause_ms", self.detector.min_pause_ms / 1000.0),
            ("robot.extra_pause_ms", self.robot.extra_pause_ms / 1000.0),
        ] {
            if !(0.0..=day).contains(&v) {
                return Err(format!("{key} = {v} is not a duration from 0 to a day"));
            }
        }
        if !(0.5..=3600.0).contains(&p.segment_s) {
            return Err(format!(
                "phases.segment_s = {} is not from 0.5 to 3600 s",
                p.segment_s
            ));
        }
        if p.segments > 1000 || p.demonstration_kicks > 100 {
            return Err("phases.segments is at most 1000, demonstration_kicks 100".into());
        }
        if self.adaptation.start_level >= crate::adaptation::agent::LEVELS {
            return Err(format!(
                "adaptation.start_level = {} is not a level (0 = low to 4 = high)",
                self.adaptation.start_level
            ));
        }
        let d = &self.detector;
        let floor_ok = d.floor_mps2.is_finite() && d.floor_mps2 > 0.0;
        let hysteresis_ok = d.hysteresis_mps2.is_finite() && d.hysteresis_mps2 >= 0.0;
        if !(floor_ok && hysteresis_ok) {
            return Err(
                "detector.floor_mps2 must be positive, hysteresis_mps2 not negative".into(),
            );
        }
        contingency_drivers::nao::check_shape(&self.robot.kick)
            .map_err(|e| format!("robot.kick: {e}"))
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
            SessionConfig::parse(&text).unwrap(),
            SessionConfig::default()
        );
        assert_eq!(SessionConfig::parse("").unwrap(), SessionConfig::default());
        let round = SessionConfig::parse(&SessionConfig::default().to_toml()).unwrap();
        assert_eq!(round, SessionConfig::default());
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused_by_name() {
        let e = SessionConfig::parse("[phases]\nbaseline = 60\n").unwrap_err();
        assert!(e.contains("baseline"), "{e}");
        let e = SessionConfig::parse("[phase]\n").unwrap_err();
        assert!(e.contains("phase"), "{e}");
        let e = SessionConfig::parse("[phases]\nsegment_s = 0.0\n").unwrap_err();
        assert!(e.contains("phases.segment_s"), "{e}");
        let e = SessionConfig::parse("[adaptation]\nstart_level = 7\n").unwrap_err();
        assert!(e.contains("start_level"), "{e}");
        let e = SessionConfig::parse("[phases]\nbaseline_s = -1.0\n").unwrap_err();
        assert!(e.contains("phases.baseline_s"), "{e}");
    }
}
