//! The session record: a directory per session, owner-only, written as the session goes and
//! synced so that a crash loses at most the last few seconds (docs/session.md,
//! "Durability").
//!
//! | file | what |
//! |---|---|
//! | `session.toml` | format, config, profile, policy, program version, seed, devices, how it ended, resumes ([`SessionInfo`](super::info::SessionInfo)) |
//! | `policy.csv` | the Q-table the session started from (the Q-table file's layout) |
//! | `movements.csv` | [`MovementRow`]s |
//! | `segments.csv` | [`SegmentRow`]s |
//! | `rewards.csv` | [`RewardRow`]s |
//! | `qtable.csv` | the Q-table after the last closed segment |
//! | `events.jsonl` | connects, disconnects, gaps, phases, the experimenter's commands: one JSON object a line |
//! | `checkpoint.json` | where the session stood at its last sync ([`Checkpoint`]) |
//! | `imu.pcapng` | the raw IMU bytes with their arrival times (live sessions; a resumed run's `imu-N.pcapng`) |
//!
//! Every CSV file has its header on disk from the start; rows are the [`rows`](super::rows)
//! structs. Rows are pushed to disk (with the live capture) at every segment's end, at every
//! phase change, at every command and at least every [`SYNC_EVERY_US`] of sensor time outside
//! the contingency phase or while it is paused, and then the checkpoint is replaced;
//! `qtable.csv`, `session.toml` and the checkpoint are replaced whole (written aside, then
//! renamed). A row torn by a crash is dropped when the file is read
//! ([`read_rows`](super::rows::read_rows)).

use super::checkpoint::{Checkpoint, FileLengths};
use super::manifest;
use super::record_error::RecordError;
use super::rows::{MovementRow, RewardRow, Row, SegmentRow};
use super::syncer::Syncer;
use crate::adaptation::agent::QTable;
use crate::adaptation::qtable;
use crate::files::create_owner_only;
use contingency_drivers::imu_ap::CaptureProgress;
use contingency_model::LEVELS;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The Q-table after the last closed segment, in the session directory.
pub const QTABLE: &str = "qtable.csv";

/// The first run's capture in the session directory (a resumed run's is `imu-N.pcapng`).
pub const FIRST_CAPTURE: &str = "imu.pcapng";

/// Outside the contingency phase (whose segment ends sync), rows are synced at least this
/// often, µs of sensor time.
pub const SYNC_EVERY_US: u64 = 10_000_000;

/// One CSV file of rows `R`, header written at creation.
#[derive(Debug)]
struct Table<R> {
    path: PathBuf,
    out: csv::Writer<File>,
    row: PhantomData<R>,
}

impl<R: Row> Table<R> {
    fn create(dir: &Path) -> Result<Table<R>, RecordError> {
        let path = dir.join(R::FILE);
        let file = create_owner_only(&path).map_err(RecordError::at(&path))?;
        let mut out = csv::WriterBuilder::new()
            .has_headers(false)
            .buffer_capacity(64 * 1024)
            .from_writer(file);
        out.write_record(R::columns())
            .map_err(|e| RecordError::at(&path)(e.into()))?;
        Ok(Table {
            path,
            out,
            row: PhantomData,
        })
    }

    /// The file as a crashed session left it, cut to `len` bytes (what its last checkpoint
    /// had on disk), rows appended after.
    fn reopen(dir: &Path, len: u64) -> Result<Table<R>, RecordError> {
        let path = dir.join(R::FILE);
        let file = reopen_at(&path, len)?;
        let out = csv::WriterBuilder::new()
            .has_headers(false)
            .buffer_capacity(64 * 1024)
            .from_writer(file);
        Ok(Table {
            path,
            out,
            row: PhantomData,
        })
    }

    /// Bytes on disk (after a sync).
    fn len(&self) -> Result<u64, RecordError> {
        let file = self.out.get_ref();
        file.metadata()
            .map(|m| m.len())
            .map_err(RecordError::at(&self.path))
    }

    fn append(&mut self, row: &R) -> Result<(), RecordError> {
        self.out
            .serialize(row)
            .map_err(|e| RecordError::at(&self.path)(e.into()))
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        self.out.flush().map_err(RecordError::at(&self.path))
    }

    fn watch(&self, syncer: &Syncer) -> Result<(), RecordError> {
        syncer.watch(self.path.clone(), self.out.get_ref())
    }
}

/// `events.jsonl`.
#[derive(Debug)]
struct Events {
    path: PathBuf,
    out: BufWriter<File>,
}

/// The open record of a running session.
#[derive(Debug)]
pub struct SessionRecord {
    /// The live run's capture (written by the driver's thread), synced with the rows, and
    /// how many samples it holds: a checkpoint's samples are on disk in it.
    capture: Option<LiveCapture>,
    qtable: PathBuf,
    movements: Table<MovementRow>,
    segments: Table<SegmentRow>,
    rewards: Table<RewardRow>,
    events: Events,
    gamma: [f64; LEVELS],
    /// `qtable.csv`'s text since the last segment's end, replaced at the next sync.
    qtable_text: Option<String>,
    /// Where the syncs go (the disk's waits are off the processing thread).
    syncer: Syncer,
    /// The space held for closing after a failed write ([`manifest::RESERVE`]).
    reserve: Option<PathBuf>,
}

impl SessionRecord {
    /// Opens the record's files in `dir` (which must exist, owner-only), each CSV file with its
    /// header; `gamma` is Γ, for the thresholds column of `qtable.csv`.
    pub fn create(dir: &Path, gamma: [f64; LEVELS]) -> Result<Self, RecordError> {
        let events = dir.join("events.jsonl");
        let file = create_owner_only(&events).map_err(RecordError::at(&events))?;
        let mut record = SessionRecord {
            capture: None,
            qtable: dir.join(QTABLE),
            movements: Table::create(dir)?,
            segments: Table::create(dir)?,
            rewards: Table::create(dir)?,
            events: Events {
                path: events,
                out: BufWriter::with_capacity(64 * 1024, file),
            },
            gamma,
            qtable_text: None,
            syncer: Syncer::spawn(dir).map_err(RecordError::at(dir))?,
            reserve: Some(reserve(dir)?),
        };
        record.watch_files()?;
        // Every file with its header on disk from the start: a crash in the first second
        // leaves files a reader takes.
        record.flush()?;
        record.sync(None, true)?;
        Ok(record)
    }

    /// Reopens the record a crashed session left in `dir`, each file cut to its length in
    /// `lengths` (the last checkpoint's), to go on appending.
    pub fn reopen(
        dir: &Path,
        gamma: [f64; LEVELS],
        lengths: &FileLengths,
    ) -> Result<Self, RecordError> {
        let events = dir.join("events.jsonl");
        let file = reopen_at(&events, lengths.events)?;
        let record = SessionRecord {
            capture: None,
            qtable: dir.join(QTABLE),
            movements: Table::reopen(dir, lengths.movements)?,
            segments: Table::reopen(dir, lengths.segments)?,
            rewards: Table::reopen(dir, lengths.rewards)?,
            events: Events {
                path: events,
                out: BufWriter::with_capacity(64 * 1024, file),
            },
            gamma,
            qtable_text: None,
            syncer: Syncer::spawn(dir).map_err(RecordError::at(dir))?,
            reserve: Some(reserve(dir)?),
        };
        record.watch_files()?;
        Ok(record)
    }

    /// Every sync pushes the growing files to the disk.
    fn watch_files(&self) -> Result<(), RecordError> {
        self.movements.watch(&self.syncer)?;
        self.segments.watch(&self.syncer)?;
        self.rewards.watch(&self.syncer)?;
        let events = &self.events;
        self.syncer.watch(events.path.clone(), events.out.get_ref())
    }

    /// The files' lengths on disk: call after [`SessionRecord::flush`].
    pub fn lengths(&self) -> Result<FileLengths, RecordError> {
        let events = self.events.out.get_ref().metadata();
        Ok(FileLengths {
            movements: self.movements.len()?,
            segments: self.segments.len()?,
            rewards: self.rewards.len()?,
            events: events
                .map(|m| m.len())
                .map_err(RecordError::at(&self.events.path))?,
        })
    }

    /// Appends a row to `movements.csv`.
    pub fn movement(&mut self, row: &MovementRow) -> Result<(), RecordError> {
        self.movements.append(row)
    }

    /// Appends a row to `segments.csv`.
    pub fn segment(&mut self, row: &SegmentRow) -> Result<(), RecordError> {
        self.segments.append(row)
    }

    /// Appends a row to `rewards.csv`.
    pub fn reward(&mut self, row: &RewardRow) -> Result<(), RecordError> {
        self.rewards.append(row)
    }

    /// Appends an event to `events.jsonl`: `{"unix_us":..,"sensor_us":..,"event":..,...}`,
    /// with the fields of `detail` (an object) after those.
    pub fn event(
        &mut self,
        sensor_us: u64,
        event: &str,
        detail: serde_json::Value,
    ) -> Result<(), RecordError> {
        let mut line = serde_json::json!({
            "unix_us": unix_us(),
            "sensor_us": sensor_us,
            "event": event,
        });
        if let (Some(line), serde_json::Value::Object(more)) = (line.as_object_mut(), detail) {
            line.extend(more);
        }
        writeln!(self.events.out, "{line}").map_err(RecordError::at(&self.events.path))
    }

    /// Replaces `qtable.csv` with `table`.
    /// `qtable.csv` becomes `table` at the next sync.
    pub fn write_qtable(&mut self, table: &QTable) {
        self.qtable_text = Some(qtable::to_csv(table, &self.gamma));
    }

    /// Syncs the capture at `path` with the rows from now on (the driver writes it; a sync
    /// of any descriptor of a file pushes its data to disk); `captured` says how many
    /// samples the driver has passed to it.
    pub fn sync_capture(
        &mut self,
        path: &Path,
        captured: Arc<CaptureProgress>,
    ) -> Result<(), RecordError> {
        let file = File::open(path).map_err(RecordError::at(path))?;
        self.syncer.watch(path.to_owned(), &file)?;
        self.capture = Some(LiveCapture { captured });
        Ok(())
    }

    /// Whether the capture holds the first `samples` samples of this run (always, without a
    /// live capture): a checkpoint counting them may be written. If not, the driver is asked
    /// to pass its capture on.
    pub fn capture_holds(&self, samples: u64) -> bool {
        self.capture
            .as_ref()
            .is_none_or(|c| c.captured.holds(samples))
    }

    /// Hands the buffered rows to the system: [`SessionRecord::lengths`] then gives what a
    /// checkpoint may count once [`SessionRecord::sync`] has pushed them to the disk.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.movements.flush()?;
        self.segments.flush()?;
        self.rewards.flush()?;
        let events = &mut self.events;
        events.out.flush().map_err(RecordError::at(&events.path))
    }

    /// Pushes every file (the capture's too) to the disk on the syncing thread, then replaces
    /// `qtable.csv` if a segment ended and, last, `checkpoint.json` with `checkpoint`. With
    /// `wait`, returns once that is on the disk; otherwise at once, and a failure comes from
    /// [`SessionRecord::sync_failure`]. Call after [`SessionRecord::flush`].
    pub fn sync(&mut self, checkpoint: Option<Checkpoint>, wait: bool) -> Result<(), RecordError> {
        let mut replace = Vec::with_capacity(1);
        if let Some(text) = self.qtable_text.take() {
            replace.push((self.qtable.clone(), text));
        }
        self.syncer.sync(replace, checkpoint, wait)
    }

    /// Frees the space held for closing the record ([`manifest::RESERVE`]).
    pub fn release_reserve(&mut self) {
        if let Some(path) = self.reserve.take() {
            let _ = std::fs::remove_file(path);
        }
    }

    /// A sync handed over without waiting that failed, if any.
    pub fn sync_failure(&self) -> Option<RecordError> {
        self.syncer.failure()
    }
}

/// Holds [`manifest::RESERVE_BYTES`] of the disk in `dir` (written, so that the filesystem
/// has given them), for the last writes after a failure.
fn reserve(dir: &Path) -> Result<PathBuf, RecordError> {
    let path = dir.join(manifest::RESERVE);
    let mut file = create_owner_only(&path).map_err(RecordError::at(&path))?;
    let zeros = vec![0u8; 64 * 1024];
    let mut left = manifest::RESERVE_BYTES;
    while left > 0 {
        let n = zeros.len().min(left as usize);
        file.write_all(&zeros[..n])
            .map_err(RecordError::at(&path))?;
        left -= n as u64;
    }
    file.sync_data().map_err(RecordError::at(&path))?;
    Ok(path)
}

/// A live run's capture, as the record syncs it (the syncer pushes its data).
#[derive(Debug)]
struct LiveCapture {
    /// What the driver has passed to it.
    captured: Arc<CaptureProgress>,
}

/// `path` opened for appending, cut to `len` bytes first (it must be at least that long:
/// a shorter file is not the one the checkpoint describes).
fn reopen_at(path: &Path, len: u64) -> Result<File, RecordError> {
    let at = RecordError::at(path);
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .map_err(RecordError::at(path))?;
    let on_disk = file.metadata().map_err(RecordError::at(path))?.len();
    if on_disk < len {
        return Err(at(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{on_disk} bytes, shorter than the {len} its checkpoint says were synced"),
        )));
    }
    file.set_len(len)
        .and_then(|()| io::Seek::seek(&mut file, io::SeekFrom::End(0)).map(drop))
        .map_err(RecordError::at(path))?;
    Ok(file)
}

/// Wall-clock time, µs since the Unix epoch.
pub fn unix_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// A new directory name under `sessions/`: UTC date and time and the infant's id.
pub fn default_dir(infant: &str) -> PathBuf {
    let safe = crate::files::safe_name(infant);
    PathBuf::from("sessions").join(format!("{}-{safe}", utc_stamp(unix_us() / 1_000_000)))
}

/// `YYYYMMDD-HHMMSS` of a Unix time (UTC).
fn utc_stamp(unix_s: u64) -> String {
    let c = crate::civil::Civil::of_unix_s(unix_s);
    format!(
        "{:04}{:02}{:02}-{:02}{:02}{:02}",
        c.year, c.month, c.day, c.hour, c.minute, c.second
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_utc_calendar_dates() {
        assert_eq!(utc_stamp(0), "19700101-000000");
        assert_eq!(utc_stamp(1_767_225_600 + 3661), "20260101-010101");
        assert_eq!(utc_stamp(951_782_400), "20000229-000000");
    }
}
