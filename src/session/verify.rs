//! `contingency verify`: whether a session record is what the session wrote.
//!
//! A record is checked against its own account of itself: the manifest (a closed record's
//! files byte for byte; a crashed one's as far as its last checkpoint trusts them), the
//! totals of `session.toml` against the rows, every file read, every capture decoded, the
//! checkpoint against the rows it counts. What a crash leaves (rows or capture bytes after
//! the last checkpoint, which `run --resume` drops) is a note, not damage; anything else that
//! does not hold is a finding, naming the file. `report` and `replay` refuse a record with
//! findings unless told to go on.

use super::checkpoint::{self, Checkpoint};
use super::info::{Ended, SessionInfo};
use super::manifest::{self, FileEntry};
use super::record::{FIRST_CAPTURE, QTABLE};
use super::rows::{MovementRow, RewardRow, Row, SegmentRow, read_rows_within};
use contingency_drivers::capture::{CaptureDamage, read_capture};
use contingency_protocol::imu::AckRead;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One thing found wrong (or, as a note, expected) in a file of the record.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Finding {
    /// The file, in the session directory.
    pub file: String,
    /// What is wrong with it.
    pub problem: String,
}

impl std::fmt::Display for Finding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.file, self.problem)
    }
}

/// What checking a record found.
#[derive(Debug, Clone, Serialize)]
pub struct Verification {
    /// The record's directory.
    pub dir: PathBuf,
    /// How it ended, if `session.toml` reads.
    pub ended: Option<Ended>,
    /// Whether every check held.
    pub verified: bool,
    /// What does not hold.
    pub findings: Vec<Finding>,
    /// What was expected and is fine: a crash's torn tail, a record older than manifests.
    pub notes: Vec<Finding>,
}

impl Verification {
    /// The findings, one a line, for an error message.
    pub fn listed(&self) -> String {
        self.findings
            .iter()
            .map(|f| format!("  {f}"))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

/// A record that did not verify, refused.
#[derive(Debug, thiserror::Error)]
#[error(
    "{} does not verify, so it is not used (--accept-damaged uses it anyway, marked):\n{}",
    .0.dir.display(),
    .0.listed()
)]
pub struct Damaged(pub Box<Verification>);

/// Verifies the record in `dir`: what it found, or the refusal of a damaged record unless
/// `accept` (a tool reading a record verifies it first: report, replay).
pub fn verified_first(dir: &Path, accept: bool) -> Result<Verification, Damaged> {
    let verification = verify(dir);
    if verification.verified || accept {
        Ok(verification)
    } else {
        Err(Damaged(Box::new(verification)))
    }
}

/// Checks the record in `dir`.
pub fn verify(dir: &Path) -> Verification {
    let mut check = Check {
        dir: dir.to_owned(),
        findings: Vec::new(),
        notes: Vec::new(),
    };
    let info = match SessionInfo::load(dir) {
        Ok(info) => Some(info),
        Err(e) => {
            check.finding("session.toml", e.to_string());
            None
        }
    };
    let checkpoint = check.checkpoint(info.as_ref());
    check.files(info.as_ref(), checkpoint.as_ref());
    if let Some(info) = &info {
        check.rows(info, checkpoint.as_ref());
        check.captures(info, checkpoint.as_ref());
    }
    Verification {
        dir: dir.to_owned(),
        ended: info.map(|i| i.ended),
        verified: check.findings.is_empty(),
        findings: check.findings,
        notes: check.notes,
    }
}

/// The checks' state: what they found so far.
struct Check {
    dir: PathBuf,
    findings: Vec<Finding>,
    notes: Vec<Finding>,
}

impl Check {
    fn finding(&mut self, file: &str, problem: impl Into<String>) {
        self.findings.push(Finding {
            file: file.to_owned(),
            problem: problem.into(),
        });
    }

    fn note(&mut self, file: &str, problem: impl Into<String>) {
        self.notes.push(Finding {
            file: file.to_owned(),
            problem: problem.into(),
        });
    }

    /// `checkpoint.json`, if the record has one that reads (a record from before the
    /// checkpoint, format 1, has none); its lengths must be within the files.
    fn checkpoint(&mut self, info: Option<&SessionInfo>) -> Option<Checkpoint> {
        let path = self.dir.join(checkpoint::FILE);
        if !path.exists() {
            if info.is_some_and(|i| i.format >= 2) {
                self.finding(checkpoint::FILE, "missing");
            }
            return None;
        }
        let loaded = Checkpoint::load(&path);
        let checkpoint = match loaded {
            Ok(c) => c,
            Err(e) => {
                self.finding(checkpoint::FILE, e.to_string());
                return None;
            }
        };
        let l = checkpoint.lengths;
        let growing = [
            (MovementRow::FILE, l.movements),
            (SegmentRow::FILE, l.segments),
            (RewardRow::FILE, l.rewards),
            ("events.jsonl", l.events),
        ];
        for (file, bytes) in growing {
            let on_disk = std::fs::metadata(self.dir.join(file)).map_or(0, |m| m.len());
            if on_disk < bytes {
                let problem = format!(
                    "{on_disk} bytes, shorter than the {bytes} the checkpoint says were synced"
                );
                self.finding(file, problem);
            }
        }
        Some(checkpoint)
    }

    /// The files against the manifest (a closed record) or the checkpoint's list (one that
    /// stopped without closing).
    fn files(&mut self, info: Option<&SessionInfo>, checkpoint: Option<&Checkpoint>) {
        let closed = info.is_some_and(|i| i.ended != Ended::Running);
        let listed = self.dir.join(manifest::FILE);
        if closed && listed.exists() {
            self.against_manifest(&listed);
        } else if let Some(c) = checkpoint.filter(|c| !c.files.is_empty()) {
            for entry in &c.files {
                self.against_entry(entry, closed);
            }
        } else if info.is_some_and(|i| i.format < 3) {
            let format = info.map_or(0, |i| i.format);
            self.note(
                manifest::FILE,
                format!("a format-{format} record, from before manifests: no hashes to check"),
            );
        } else {
            self.finding(manifest::FILE, "missing, and the checkpoint lists no files");
        }
    }

    /// Every file the manifest lists has its hash, and every file of the record is listed.
    fn against_manifest(&mut self, path: &Path) {
        let lines = match std::fs::read_to_string(path).map(|t| manifest::parse(&t)) {
            Ok(Ok(lines)) => lines,
            Ok(Err(bad)) => return self.finding(manifest::FILE, bad.to_string()),
            Err(e) => return self.finding(manifest::FILE, e.to_string()),
        };
        for (hash, name) in &lines {
            match manifest::hash_whole(&self.dir.join(name)) {
                Ok(entry) if &entry.sha256 == hash => {}
                Ok(entry) => self.finding(
                    name,
                    format!(
                        "its SHA-256 is not the manifest's ({} bytes now): changed or damaged \
                         since the session closed",
                        entry.bytes
                    ),
                ),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    self.finding(name, "missing (the manifest lists it)");
                }
                Err(e) => self.finding(name, e.to_string()),
            }
        }
        for name in manifest::record_files(&self.dir).unwrap_or_default() {
            if !lines.iter().any(|(_, listed)| *listed == name) {
                self.note(&name, "not in the manifest: added after the session closed");
            }
        }
    }

    /// A file holds the bytes the checkpoint trusts; what follows them is a crash's tail.
    fn against_entry(&mut self, entry: &FileEntry, closed: bool) {
        let path = self.dir.join(&entry.path);
        let Ok(meta) = std::fs::metadata(&path) else {
            return self.finding(&entry.path, "missing (the checkpoint lists it)");
        };
        if meta.len() < entry.bytes {
            let problem = format!(
                "{} bytes, shorter than the {} the checkpoint trusts",
                meta.len(),
                entry.bytes
            );
            return self.finding(&entry.path, problem);
        }
        match manifest::hash_prefix(&path, entry.bytes) {
            Ok(hash) if hash == entry.sha256 => {}
            // Replaced whole at each segment's sync, just before the checkpoint: a crash
            // between the two leaves it a segment ahead (a resume rewrites it).
            Ok(_) if !closed && entry.path == QTABLE => self.note(
                QTABLE,
                "replaced after the last checkpoint (a crash between the two); a resume \
                 writes it again",
            ),
            Ok(_) => self.finding(
                &entry.path,
                format!(
                    "its first {} bytes are not what the checkpoint hashed: damaged",
                    entry.bytes
                ),
            ),
            Err(e) => self.finding(&entry.path, e.to_string()),
        }
        let tail = meta.len() - entry.bytes;
        if tail > 0 && !closed {
            let problem = format!(
                "{tail} bytes after the last checkpoint: what the crash left; `run --resume` \
                 drops them"
            );
            self.note(&entry.path, problem);
        }
    }

    /// Every row file reads; the totals and the checkpoint count what the rows hold.
    fn rows(&mut self, info: &SessionInfo, checkpoint: Option<&Checkpoint>) {
        // A failed session's last rows may be torn, as a crashed one's: it was not finished.
        let closed = settled(info.ended);
        let movements = self.read::<MovementRow>(None, closed);
        self.read::<SegmentRow>(None, closed);
        self.read::<RewardRow>(None, closed);
        let leg = |rows: &[MovementRow]| {
            rows.iter()
                .filter(|m| m.sensor == info.target_sensor)
                .count() as u64
        };
        if let Some(rows) = &movements
            && closed
            && leg(rows) != info.totals.movements
        {
            let problem = format!(
                "{} rows of the rewarded leg, but session.toml counts {} movements",
                leg(rows),
                info.totals.movements
            );
            self.finding(MovementRow::FILE, problem);
        }
        if let Some(c) = checkpoint {
            let within = self.read::<MovementRow>(Some(c.lengths.movements), false);
            if let Some(rows) = within.filter(|rows| leg(rows) != c.movements) {
                let problem = format!(
                    "{} rows of the rewarded leg in the bytes the checkpoint trusts, but it \
                     counts {} movements",
                    leg(&rows),
                    c.movements
                );
                self.finding(checkpoint::FILE, problem);
            }
        }
    }

    /// The rows of `R`'s file within `bytes`; a closed record's file must end with a whole
    /// row.
    fn read<R: Row>(&mut self, bytes: Option<u64>, closed: bool) -> Option<Vec<R>> {
        let path = self.dir.join(R::FILE);
        let whole = std::fs::read(&path).ok()?;
        if closed && bytes.is_none() && whole.last().is_some_and(|b| *b != b'\n') {
            let at = whole.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
            self.finding(R::FILE, format!("its last row is cut off at byte {at}"));
        }
        match read_rows_within::<R>(&self.dir, bytes) {
            Ok(rows) => Some(rows),
            Err(e) => {
                self.finding(R::FILE, e.to_string());
                None
            }
        }
    }

    /// Each run's capture reads without damage, and they hold the samples the record
    /// processed (a replay's record has none).
    fn captures(&mut self, info: &SessionInfo, checkpoint: Option<&Checkpoint>) {
        if info.speed == 0.0 {
            return;
        }
        let closed = settled(info.ended);
        let rule = info.capture_rule();
        let names = info.captures();
        let mut samples = 0u64;
        for (i, name) in names.iter().enumerate() {
            // A run that a resume went on from was killed or failed: its capture may be cut.
            let whole = closed && i + 1 == names.len();
            samples += self.capture(name, whole, rule);
        }
        let processed = if closed {
            info.totals.samples
        } else {
            checkpoint.map_or(0, |c| c.earlier_samples + c.samples)
        };
        if samples < processed {
            let problem = format!(
                "the captures decode to {samples} samples, fewer than the {processed} the \
                 session processed"
            );
            self.finding(FIRST_CAPTURE, problem);
        }
    }

    /// The samples frames of one capture decode to (0 if it is missing or unreadable); one
    /// that should be `whole` may not be cut.
    fn capture(&mut self, name: &str, whole: bool, rule: AckRead) -> u64 {
        let path = self.dir.join(name);
        let capture = match read_capture(&path) {
            Ok(capture) => capture,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && !whole => return 0,
            Err(e) => {
                self.finding(name, e.to_string());
                return 0;
            }
        };
        for damage in &capture.damage {
            match damage {
                CaptureDamage::Cut { .. } if !whole => self.note(name, damage.to_string()),
                _ => self.finding(name, damage.to_string()),
            }
        }
        let mut samples = 0;
        super::replay::capture_samples(&capture.chunks, rule, |_| samples += 1);
        samples
    }
}

/// Whether a session ended so that every file is whole: completed or interrupted (a failed
/// one was not finished, a running one not closed).
fn settled(ended: Ended) -> bool {
    matches!(ended, Ended::Completed | Ended::Interrupted)
}
