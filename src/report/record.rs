//! A session directory read whole for a report: `session.toml`, the three row files,
//! `events.jsonl` and the checkpoints each resume went on from, and the runs they divide the
//! session into.

use crate::session::checkpoint::{Checkpoint, CheckpointError};
use crate::session::info::{InfoError, SessionInfo};
use crate::session::rows::{MovementRow, RewardRow, RowsError, SegmentRow, read_rows};
use std::path::{Path, PathBuf};

/// A line of `events.jsonl`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct Event {
    /// Wall clock, µs since the Unix epoch.
    pub unix_us: u64,
    /// Sensor time, µs (0 before the first sample of a run).
    pub sensor_us: u64,
    /// Its name (`phase`, `pause`, `mark`, `robot_down`, ...).
    pub event: String,
    /// `phase` of a `phase` event.
    #[serde(default)]
    pub phase: Option<String>,
    /// A mark's note.
    #[serde(default)]
    pub text: Option<String>,
}

/// One run of the session: the first, or one `run --resume` went on with.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Its events, in order.
    pub events: Vec<Event>,
    /// Rows of each file before it (from the checkpoint it went on from).
    pub rows_before: RowCounts,
    /// Sensor time where its part of the record ends, µs (the next resume's checkpoint, or
    /// the last time the record knows).
    pub end_us: u64,
}

/// Rows per file.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RowCounts {
    /// `movements.csv`.
    pub movements: usize,
    /// `segments.csv`.
    pub segments: usize,
    /// `rewards.csv`.
    pub rewards: usize,
}

/// A session's record.
#[derive(Debug, Clone)]
pub struct Record {
    /// The directory.
    pub dir: PathBuf,
    /// `session.toml`.
    pub info: SessionInfo,
    /// `movements.csv`.
    pub movements: Vec<MovementRow>,
    /// `segments.csv`.
    pub segments: Vec<SegmentRow>,
    /// `rewards.csv`.
    pub rewards: Vec<RewardRow>,
    /// The runs, in order (one unless the session was resumed).
    pub runs: Vec<Run>,
}

/// A record too broken to report.
#[derive(Debug, thiserror::Error)]
pub enum RecordReadError {
    /// `session.toml`.
    #[error(transparent)]
    Info(#[from] InfoError),
    /// A row file.
    #[error(transparent)]
    Rows(#[from] RowsError),
    /// A resume's checkpoint.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// `events.jsonl` could not be read.
    #[error("cannot read {path}: {source}")]
    Events {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// A line of `events.jsonl` that is not an event (not the last one, which a crash may
    /// have torn).
    #[error("{path}:{line}: not an event: {reason}")]
    Event {
        /// The file.
        path: PathBuf,
        /// Line, from 1.
        line: usize,
        /// What the parser said.
        reason: String,
    },
}

impl Record {
    /// Reads the record in `dir`.
    pub fn load(dir: &Path) -> Result<Record, RecordReadError> {
        let info = SessionInfo::load(dir)?;
        let movements = read_rows::<MovementRow>(dir)?;
        let segments = read_rows::<SegmentRow>(dir)?;
        let rewards = read_rows::<RewardRow>(dir)?;
        let events = read_events(&dir.join("events.jsonl"))?;
        let mut resumes = Vec::new();
        for resumed in &info.resumed {
            let checkpoint = Checkpoint::load(&dir.join(&resumed.checkpoint))?;
            resumes.push((rows_at(dir, &checkpoint), checkpoint.at_us));
        }
        let mut record = Record {
            dir: dir.to_owned(),
            info,
            movements,
            segments,
            rewards,
            runs: Vec::new(),
        };
        record.runs = record.split_runs(events, &resumes);
        Ok(record)
    }

    /// The events divided at each `resumed`, each run with the rows before it and its end.
    fn split_runs(&self, events: Vec<Event>, resumes: &[(RowCounts, u64)]) -> Vec<Run> {
        let mut runs: Vec<Run> = vec![Run {
            events: Vec::new(),
            rows_before: RowCounts::default(),
            end_us: 0,
        }];
        for event in events {
            if event.event == "resumed" && runs.len() <= resumes.len() {
                let (rows, at_us) = resumes[runs.len() - 1];
                if let Some(last) = runs.last_mut() {
                    last.end_us = at_us;
                }
                runs.push(Run {
                    events: Vec::new(),
                    rows_before: rows,
                    end_us: 0,
                });
            }
            if let Some(run) = runs.last_mut() {
                run.events.push(event);
            }
        }
        let last_known =
            self.last_known_us(runs.last().map_or(RowCounts::default(), |r| r.rows_before));
        if let Some(last) = runs.last_mut() {
            let last_event = last.events.iter().map(|e| e.sensor_us).max().unwrap_or(0);
            last.end_us = last_known.max(last_event);
        }
        runs
    }

    /// The latest sensor time of the rows after `before`, µs.
    fn last_known_us(&self, before: RowCounts) -> u64 {
        let movements = self
            .movements
            .iter()
            .skip(before.movements)
            .map(|m| m.t_peak_us);
        let segments = self.segments.iter().skip(before.segments).map(|s| s.end_us);
        let rewards = self.rewards.iter().skip(before.rewards).map(|r| r.end_us);
        movements.chain(segments).chain(rewards).max().unwrap_or(0)
    }

    /// Whether the session ran to its end.
    pub fn completed(&self) -> bool {
        self.info.ended == crate::session::info::Ended::Completed
    }
}

/// The rows of each file a checkpoint's byte lengths hold (lines after the header).
fn rows_at(dir: &Path, checkpoint: &Checkpoint) -> RowCounts {
    let rows = |file: &str, len: u64| {
        let bytes = contingency_drivers::regular::read(&dir.join(file)).unwrap_or_default();
        let end = (len as usize).min(bytes.len());
        bytes[..end]
            .iter()
            .filter(|b| **b == b'\n')
            .count()
            .saturating_sub(1)
    };
    let l = &checkpoint.lengths;
    RowCounts {
        movements: rows("movements.csv", l.movements),
        segments: rows("segments.csv", l.segments),
        rewards: rows("rewards.csv", l.rewards),
    }
}

/// The events of `path`; a torn last line is dropped, any other bad line refused. A record
/// without the file has none.
fn read_events(path: &Path) -> Result<Vec<Event>, RecordReadError> {
    let text = match contingency_drivers::regular::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => {
            return Err(RecordReadError::Events {
                path: path.to_owned(),
                source,
            });
        }
    };
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    let mut events = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        match serde_json::from_str::<Event>(line) {
            Ok(event) => events.push(event),
            Err(_) if i + 1 == lines.len() && !complete => break,
            Err(e) => {
                return Err(RecordReadError::Event {
                    path: path.to_owned(),
                    line: i + 1,
                    reason: e.to_string(),
                });
            }
        }
    }
    Ok(events)
}
