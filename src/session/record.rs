//! The session record: a directory per session, owner-only, written as the session goes and
//! flushed to disk at every segment end, so a crash loses at most the current segment.
//!
//! | file | what |
//! |---|---|
//! | `session.toml` | config, profile, policy, program version, seed, devices, how it ended |
//! | `policy.csv` | the Q-table the session started from (`train`'s layout) |
//! | `movements.csv` | `t_peak_us,sensor,peak_mps2,phase,segment,threshold,outcome` |
//! | `segments.csv` | `segment,start_us,end_us,level,threshold,count_hits,count_succ_hits,avg_succ_acc,reward,disengaged,action,next_level` |
//! | `rewards.csv` | `kick,kind,trigger_us,end_us,sent_unix_us,ended_unix_us,latency_us,result` |
//! | `qtable.csv` | the Q-table after the last closed segment |
//! | `events.jsonl` | connects, disconnects, gaps, faults, errors: one JSON object a line |
//! | `imu.pcapng` | the raw IMU bytes with their arrival times (live sessions) |
//!
//! Numbers are written in Rust's shortest round-trip form, so the same session processed
//! twice gives the same bytes.

use crate::adaptation::agent::QTable;
use crate::train_tool;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// Creates `dir` (and missing parents) owner-only; fails if it exists and is not empty, so a
/// record is never mixed with another.
pub fn create_dir(dir: &Path) -> io::Result<()> {
    if dir.exists() && std::fs::read_dir(dir)?.next().is_some() {
        return Err(io::Error::new(
            io::ErrorKind::AlreadyExists,
            format!("{} exists and is not empty", dir.display()),
        ));
    }
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
}

/// A new owner-only file (truncated if it exists).
pub fn owner_only(path: &Path) -> io::Result<File> {
    OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
}

/// Writes `text` to `path` owner-only and syncs it.
pub fn write_file(path: &Path, text: &str) -> io::Result<()> {
    let mut f = owner_only(path)?;
    f.write_all(text.as_bytes())?;
    f.sync_data()
}

/// One CSV or JSON-lines file of the record.
#[derive(Debug)]
struct Log {
    out: BufWriter<File>,
}

impl Log {
    fn create(path: &Path, header: &str) -> io::Result<Log> {
        let mut out = BufWriter::with_capacity(64 * 1024, owner_only(path)?);
        if !header.is_empty() {
            writeln!(out, "{header}")?;
        }
        Ok(Log { out })
    }

    fn sync(&mut self) -> io::Result<()> {
        self.out.flush()?;
        self.out.get_ref().sync_data()
    }
}

/// The header of `movements.csv`.
pub const MOVEMENTS_HEADER: &str = "t_peak_us,sensor,peak_mps2,phase,segment,threshold,outcome";
/// The header of `segments.csv`.
pub const SEGMENTS_HEADER: &str = "segment,start_us,end_us,level,threshold,count_hits,count_succ_hits,avg_succ_acc,reward,disengaged,action,next_level";
/// The header of `rewards.csv`.
pub const REWARDS_HEADER: &str =
    "kick,kind,trigger_us,end_us,sent_unix_us,ended_unix_us,latency_us,result";

/// The open record of a running session.
#[derive(Debug)]
pub struct SessionRecord {
    dir: PathBuf,
    movements: Log,
    segments: Log,
    rewards: Log,
    events: Log,
    gamma: [f64; crate::adaptation::agent::LEVELS],
}

impl SessionRecord {
    /// Opens the record's files in `dir` (which must exist, owner-only); `gamma` is Γ, for
    /// the thresholds column of `qtable.csv`.
    pub fn create(dir: &Path, gamma: [f64; crate::adaptation::agent::LEVELS]) -> io::Result<Self> {
        Ok(SessionRecord {
            dir: dir.to_owned(),
            movements: Log::create(&dir.join("movements.csv"), MOVEMENTS_HEADER)?,
            segments: Log::create(&dir.join("segments.csv"), SEGMENTS_HEADER)?,
            rewards: Log::create(&dir.join("rewards.csv"), REWARDS_HEADER)?,
            events: Log::create(&dir.join("events.jsonl"), "")?,
            gamma,
        })
    }

    /// The record's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Appends a row to `movements.csv` (fields already in order).
    pub fn movement(&mut self, row: std::fmt::Arguments<'_>) -> io::Result<()> {
        writeln!(self.movements.out, "{row}")
    }

    /// Appends a row to `segments.csv`.
    pub fn segment(&mut self, row: std::fmt::Arguments<'_>) -> io::Result<()> {
        writeln!(self.segments.out, "{row}")
    }

    /// Appends a row to `rewards.csv`.
    pub fn reward(&mut self, row: std::fmt::Arguments<'_>) -> io::Result<()> {
        writeln!(self.rewards.out, "{row}")
    }

    /// Appends an event to `events.jsonl`: `{"unix_us":..,"sensor_us":..,"event":..,...}`.
    pub fn event(
        &mut self,
        sensor_us: u64,
        event: &str,
        detail: serde_json::Value,
    ) -> io::Result<()> {
        let mut line = serde_json::json!({
            "unix_us": unix_us(),
            "sensor_us": sensor_us,
            "event": event,
        });
        if let (Some(line), serde_json::Value::Object(more)) = (line.as_object_mut(), detail) {
            line.extend(more);
        }
        writeln!(self.events.out, "{line}")
    }

    /// Writes `qtable.csv` and pushes every file to disk: what a crash may not lose.
    pub fn checkpoint(&mut self, table: &QTable) -> io::Result<()> {
        let report = train_tool::report(table, &self.gamma);
        write_file(
            &self.dir.join("qtable.csv"),
            &train_tool::qtable_csv(&report),
        )?;
        self.sync()
    }

    /// Pushes every file to disk.
    pub fn sync(&mut self) -> io::Result<()> {
        for log in [
            &mut self.movements,
            &mut self.segments,
            &mut self.rewards,
            &mut self.events,
        ] {
            log.sync()?;
        }
        Ok(())
    }
}

/// Wall-clock time, µs since the Unix epoch.
pub fn unix_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}
