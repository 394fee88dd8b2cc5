//! Fault scripts: timed faults for the simulator's devices, read from TOML.
//!
//! ```toml
//! [[fault]]
//! kind = "unplug-imu"      # the access point's pty vanishes...
//! at = 30.0                # ...30 s of simulated time after the devices started
//! seconds = 0.7            # ...and comes back at the same path 0.7 s later
//!
//! [[fault]]
//! kind = "burst"           # the next 64 bytes the access point sends are line noise
//! at = 45.0
//! bytes = 64
//!
//! [[fault]]
//! kind = "unplug-robot"    # the robot's link drops for 2 s
//! at = 60.0
//! seconds = 2.0
//!
//! [[fault]]
//! kind = "stall-robot"     # the robot takes calls and never answers, for 5 s
//! at = 90.0
//! seconds = 5.0
//! ```
//!
//! Times are simulated seconds, so a script means the same at any `--speed`.

use serde::Deserialize;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// One scripted fault.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ScriptedFault {
    /// The access point's pty vanishes for `seconds`.
    UnplugImu {
        /// When, simulated seconds from the start.
        at: f64,
        /// How long it stays away.
        seconds: f64,
    },
    /// The robot's pty vanishes for `seconds` (its connection drops).
    UnplugRobot {
        /// When, simulated seconds from the start.
        at: f64,
        /// How long it stays away.
        seconds: f64,
    },
    /// The robot stops answering for `seconds`.
    StallRobot {
        /// When, simulated seconds from the start.
        at: f64,
        /// How long it stays hung.
        seconds: f64,
    },
    /// The next `bytes` bytes the access point sends are garbled.
    Burst {
        /// When, simulated seconds from the start.
        at: f64,
        /// How many bytes.
        bytes: u64,
    },
}

/// A fault's start or end, as the script runner carries them out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Unplug the access point.
    UnplugImu,
    /// Plug it back in.
    PlugImu,
    /// Unplug the robot.
    UnplugRobot,
    /// Plug it back in.
    PlugRobot,
    /// The robot hangs.
    StallRobot,
    /// It answers again.
    ReviveRobot,
    /// Garble this many bytes.
    Burst(u64),
}

/// A fault script.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultScript {
    /// The faults, in any order.
    #[serde(default, rename = "fault")]
    pub faults: Vec<ScriptedFault>,
}

/// A fault script that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ScriptError {
    /// The file could not be read.
    #[error("cannot read fault script {}: {source}", path.display())]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The file is no valid script.
    #[error("fault script {}: {problem}", path.display())]
    Invalid {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        problem: ScriptProblem,
    },
}

/// What is wrong with a script's text.
#[derive(Debug, thiserror::Error)]
pub enum ScriptProblem {
    /// Not TOML of a script (the reader names the key or value and its line).
    #[error("{0}")]
    Toml(#[from] toml::de::Error),
    /// A fault's times are not non-negative numbers of seconds.
    #[error("fault {0}: `at` and `seconds` must be non-negative numbers of seconds")]
    Times(usize),
}

impl FaultScript {
    /// Reads a script; the error names the file and, from the TOML reader, the bad key or
    /// value and its line.
    pub fn load(path: &Path) -> Result<FaultScript, ScriptError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScriptError::Read {
            path: path.to_owned(),
            source,
        })?;
        FaultScript::parse(&text).map_err(|problem| ScriptError::Invalid {
            path: path.to_owned(),
            problem,
        })
    }

    /// Parses a script and checks its times.
    pub fn parse(text: &str) -> Result<FaultScript, ScriptProblem> {
        let script: FaultScript = toml::from_str(text)?;
        for (i, f) in script.faults.iter().enumerate() {
            let (at, seconds) = match *f {
                ScriptedFault::UnplugImu { at, seconds }
                | ScriptedFault::UnplugRobot { at, seconds }
                | ScriptedFault::StallRobot { at, seconds } => (at, seconds),
                ScriptedFault::Burst { at, .. } => (at, 0.0),
            };
            if !(at >= 0.0 && seconds >= 0.0 && (at + seconds).is_finite()) {
                return Err(ScriptProblem::Times(i + 1));
            }
        }
        Ok(script)
    }

    /// The steps in time order (simulated seconds), each fault's end after its start.
    pub fn timeline(&self) -> Vec<(f64, Step)> {
        let mut steps = Vec::new();
        for f in &self.faults {
            match *f {
                ScriptedFault::UnplugImu { at, seconds } => {
                    steps.push((at, Step::UnplugImu));
                    steps.push((at + seconds, Step::PlugImu));
                }
                ScriptedFault::UnplugRobot { at, seconds } => {
                    steps.push((at, Step::UnplugRobot));
                    steps.push((at + seconds, Step::PlugRobot));
                }
                ScriptedFault::StallRobot { at, seconds } => {
                    steps.push((at, Step::StallRobot));
                    steps.push((at + seconds, Step::ReviveRobot));
                }
                ScriptedFault::Burst { at, bytes } => steps.push((at, Step::Burst(bytes))),
            }
        }
        // Stable: at equal times a fault's start stays before its end.
        steps.sort_by(|a, b| a.0.total_cmp(&b.0));
        steps
    }

    /// Runs the timeline from now, simulated time being real time × `speed`: calls `apply`
    /// with each step when it is due, until the script ends or `stop` is set.
    pub fn run(&self, speed: f64, stop: &AtomicBool, mut apply: impl FnMut(f64, Step)) {
        let started = Instant::now();
        for (at, step) in self.timeline() {
            // A time past what a Duration holds never comes.
            let Ok(due) = Duration::try_from_secs_f64(at / speed) else {
                return;
            };
            while let Some(wait) = due.checked_sub(started.elapsed()) {
                if stop.load(Ordering::SeqCst) {
                    return;
                }
                std::thread::sleep(wait.min(Duration::from_millis(20)));
            }
            apply(at, step);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_script_parses_into_an_ordered_timeline() {
        let text = include_str!("script.rs")
            .lines()
            .filter_map(|l| l.strip_prefix("//! "))
            .skip_while(|l| !l.starts_with("```toml"))
            .skip(1)
            .take_while(|l| !l.starts_with("```"))
            .map(|l| l.split('#').next().unwrap_or(""))
            .collect::<Vec<_>>()
            .join("\n");
        let script = FaultScript::parse(&text).unwrap();
        assert_eq!(script.faults.len(), 4);
        let t = script.timeline();
        assert_eq!(t[0], (30.0, Step::UnplugImu));
        assert_eq!(t[1], (30.7, Step::PlugImu));
        assert_eq!(t[2], (45.0, Step::Burst(64)));
        assert_eq!(t.last(), Some(&(95.0, Step::ReviveRobot)));
    }

    #[test]
    fn unknown_kinds_keys_and_bad_times_are_refused_by_name() {
        let e = FaultScript::parse("[[fault]]\nkind = \"flood\"\nat = 1.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("flood"), "{e}");
        let e = FaultScript::parse("[[fault]]\nkind = \"burst\"\nat = 1.0\nbytes = 3\nlen = 4\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("len"), "{e}");
        let e = FaultScript::parse("[[fault]]\nkind = \"unplug-imu\"\nat = -1.0\nseconds = 1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("fault 1"), "{e}");
    }
}
