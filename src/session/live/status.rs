//! The live status line on standard output: redrawn in place on a terminal, a line every
//! 10 s of wall time otherwise.

use crate::session::events::{RobotState, Status};
use contingency_model::LEVEL_NAMES;
use std::io::{self, IsTerminal, Write};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// The status line on standard output: redrawn in place on a terminal, a line every 10 s
/// of wall time otherwise.
pub struct StatusLine {
    on: bool,
    tty: bool,
    /// The terminal's keys are read (listed in the line).
    keys: bool,
    last: Option<Instant>,
}

impl StatusLine {
    /// A status line, shown if `on`, listing the keys if `keys`.
    pub fn new(on: bool, keys: bool) -> StatusLine {
        StatusLine {
            on,
            tty: io::stdout().is_terminal(),
            keys,
            last: None,
        }
    }

    /// Shows `s`, at most every 200 ms on a terminal, every 10 s otherwise.
    pub fn show(&mut self, s: &Status, robot: RobotState) {
        let every = if self.tty {
            Duration::from_millis(200)
        } else {
            Duration::from_secs(10)
        };
        let typing = super::keys::TYPING.load(Ordering::SeqCst);
        if !self.on || typing || self.last.is_some_and(|l| l.elapsed() < every) {
            return;
        }
        self.last = Some(Instant::now());
        let mut line = format_status(s, robot);
        if self.keys {
            line = format!("{line} | {}", super::keys::KEYS);
        }
        let mut out = io::stdout().lock();
        let _ = if self.tty {
            write!(out, "\r\x1b[2K{line}")
        } else {
            writeln!(out, "{line}")
        };
        let _ = out.flush();
    }

    /// Clears the line (before the summary).
    pub fn clear(&mut self) {
        if self.on && self.tty {
            let _ = write!(io::stdout(), "\r\x1b[2K");
            let _ = io::stdout().flush();
        }
    }
}

fn format_status(s: &Status, robot: RobotState) -> String {
    let left = s
        .left_s
        .map_or(String::new(), |l| format!(" {l:5.1} s left"));
    let segment = s
        .segment
        .map_or(String::new(), |i| format!(" segment {}", i + 1));
    let level = s.level.map_or(String::new(), |(l, t)| {
        format!(
            " | {} θ {t:.2} m/s²",
            LEVEL_NAMES[l.min(LEVEL_NAMES.len() - 1)]
        )
    });
    let peak = s.last_peak.map_or("-".into(), |p| format!("{p:.2}"));
    let robot = match robot {
        RobotState::Connecting => "connecting",
        RobotState::Ready => "ready",
        RobotState::Down => "DOWN",
        RobotState::Stalled => "STALLED",
        RobotState::Resting => "resting",
    };
    let paused = if s.paused { " PAUSED" } else { "" };
    format!(
        "{:>7.1} s {}{paused}{segment}{left}{level} | movements {} rewards {} last peak {peak} | robot {robot}",
        s.elapsed_s,
        s.phase.name(),
        s.movements,
        s.rewards,
    )
}
