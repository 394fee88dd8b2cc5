//! The dataset's root and its tables: `dataset_description.json`, `participants.tsv` and
//! its sidecar, the README, `.bidsignore`, the events' column descriptions, and each
//! subject's `sub-<label>_sessions.tsv`. An export adds to a root; it never rewrites what a
//! researcher may have edited (a README, the description), only the tables it adds rows to.

use super::error::BidsError;
use super::events::INSTRUMENT_EVENTS;
use super::labels::Label;
use crate::files;
use crate::session::dir_lock::{Taken, take_lock};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Columns of a subject's `sessions.tsv`.
const SESSION_COLUMNS: &str = "session_id\tacq_time\tended\truns\tresumes";

/// The lock an export holds on the root (`flock`), so that two exports never add to one
/// root at once: they would take the same session label and write into each other's files.
pub(crate) const LOCK: &str = ".contingency-export.lock";

/// The session an export is adding, written before its first file and removed after its
/// row: an export that stopped in between (a crash, a failed write) is finished or undone by
/// the next one ([`Root::open`]).
pub(crate) const PENDING: &str = ".contingency-export-pending.json";

/// What [`PENDING`] says: the session's subject and label, and its `sessions.tsv` row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Pending {
    /// The subject's label.
    pub(crate) subject: String,
    /// The session's label.
    pub(crate) session: String,
    /// The row's cells after `session_id`: `acq_time`, `ended`, `runs`, `resumes`.
    pub(crate) cells: [String; 4],
}

/// A dataset root that is being added to, locked for this export.
#[derive(Debug)]
pub struct Root {
    /// The directory.
    pub dir: PathBuf,
    participants: Vec<String>,
    _lock: std::fs::File,
}

impl Root {
    /// Opens `dir` as a BIDS root and locks it: made owner-only if missing; an existing one
    /// must be empty or have a `dataset_description.json`. One that another export holds is
    /// refused naming its process. What an export that stopped left half done is finished
    /// (its session in place: the row added) or undone (not in place: its source data
    /// removed).
    pub fn open(dir: &Path) -> Result<Root, BidsError> {
        let io = BidsError::io(dir);
        if !dir.exists() {
            files::create_private_dir(dir).map_err(io)?;
        }
        // An export's root is locked before it is looked at (another may be adding to it);
        // any other directory is looked at first, so that no lock file is left in it.
        if !dir.join(LOCK).exists() {
            refuse_other_dirs(dir)?;
        }
        let lock = lock_root(dir)?;
        refuse_other_dirs(dir)?;
        let table = Table::read(&dir.join("participants.tsv"), "participant_id")?;
        let mut root = Root {
            dir: dir.to_owned(),
            participants: table.column(0),
            _lock: lock,
        };
        root.recover()?;
        Ok(root)
    }

    /// Records that `pending` is being added ([`PENDING`]).
    pub(crate) fn begin(&self, pending: &Pending) -> Result<(), BidsError> {
        let path = self.dir.join(PENDING);
        let text = serde_json::to_string_pretty(pending).map_err(std::io::Error::from);
        text.and_then(|text| files::replace_owner_only(&path, &text))
            .map_err(BidsError::io(&path))
    }

    /// Records that the session begun is in place with its row.
    pub(crate) fn done(&self) -> Result<(), BidsError> {
        let path = self.dir.join(PENDING);
        std::fs::remove_file(&path).map_err(BidsError::io(&path))
    }

    /// Finishes or undoes the session a stopped export left pending.
    fn recover(&mut self) -> Result<(), BidsError> {
        let path = self.dir.join(PENDING);
        let text = match contingency_drivers::regular::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(BidsError::io(&path)(e)),
        };
        let pending: Pending = serde_json::from_str(&text).map_err(|e| BidsError::Table {
            path: path.clone(),
            problem: format!("not what an export writes ({e}); remove it if no export runs"),
        })?;
        let subject = Label::new(PENDING, &pending.subject)?;
        let session = Label::new(PENDING, &pending.session)?;
        let mut sessions = self.subject(&subject)?;
        let placed = sessions.dir.join(format!("ses-{session}"));
        if placed.is_dir() {
            if sessions.exported_at(&pending.cells[0]).is_none() {
                sessions.add(&session, pending.cells.clone())?;
            }
            self.add_participant(&subject)?;
            tracing::warn!(session = %placed.display(), "an earlier export stopped before this session's row: added now");
        } else {
            let sources = self.dir.join("sourcedata").join(format!("sub-{subject}"));
            let half_done = [
                sources.join(format!("ses-{session}")),
                sources.join(format!(".ses-{session}.partial")),
                sessions.dir.join(format!(".ses-{session}.partial")),
            ];
            for dir in half_done.iter().filter(|d| d.exists()) {
                std::fs::remove_dir_all(dir).map_err(BidsError::io(dir))?;
            }
            tracing::warn!(session = %placed.display(), "an earlier export stopped before this session was in place: undone");
        }
        self.done()
    }

    /// The subject `label`'s sessions so far.
    pub fn subject(&self, label: &Label) -> Result<Subject, BidsError> {
        let dir = self.dir.join(format!("sub-{label}"));
        let path = dir.join(format!("sub-{label}_sessions.tsv"));
        let table = Table::read(&path, SESSION_COLUMNS)?;
        let mut labels: Vec<String> = (table.column(0).iter())
            .map(|id| id.trim_start_matches("ses-").to_owned())
            .collect();
        if let Ok(entries) = std::fs::read_dir(&dir) {
            for entry in entries.flatten() {
                if let Some(name) = entry
                    .file_name()
                    .to_str()
                    .and_then(|n| n.strip_prefix("ses-"))
                {
                    labels.push(name.to_owned());
                }
            }
        }
        Ok(Subject {
            dir,
            path,
            table,
            labels,
        })
    }

    /// Adds `label` to `participants.tsv` if it is not there.
    pub fn add_participant(&mut self, label: &Label) -> Result<(), BidsError> {
        if self
            .participants
            .iter()
            .any(|p| p == &format!("sub-{label}"))
        {
            return Ok(());
        }
        self.participants.push(format!("sub-{label}"));
        self.participants.sort();
        let mut text = String::from("participant_id\n");
        for p in &self.participants {
            text.push_str(p);
            text.push('\n');
        }
        let path = self.dir.join("participants.tsv");
        files::replace_owner_only(&path, &text).map_err(BidsError::io(&path))
    }

    /// Writes the root's own files that are missing: the description, the README, the
    /// participants' and the events' column descriptions, `.bidsignore`.
    pub fn complete(&self, task: &Label) -> Result<(), BidsError> {
        let description = json!({
            "Name": "Infant-robot movement contingency sessions",
            "BIDSVersion": "1.10.0",
            "DatasetType": "raw",
            "GeneratedBy": [{
                "Name": "contingency",
                "Version": env!("CARGO_PKG_VERSION"),
                "Description": "contingency export bids: session records as motion data",
            }],
        });
        let files: [(String, String); 6] = [
            ("dataset_description.json".into(), pretty(&description)),
            ("README".into(), README.to_owned()),
            ("participants.json".into(), pretty(&participants_sidecar())),
            ("sessions.json".into(), pretty(&sessions_sidecar())),
            (
                format!("task-{task}_events.json"),
                pretty(&events_sidecar()),
            ),
            (".bidsignore".into(), BIDSIGNORE.to_owned()),
        ];
        for (name, text) in files {
            let path = self.dir.join(name);
            if !path.exists() {
                files::write_owner_only(&path, &text).map_err(BidsError::io(&path))?;
            }
        }
        Ok(())
    }
}

/// One subject's sessions in the dataset.
#[derive(Debug)]
pub struct Subject {
    /// `sub-<label>`.
    pub dir: PathBuf,
    path: PathBuf,
    table: Table,
    /// Session labels in use: the table's and the directories'.
    labels: Vec<String>,
}

impl Subject {
    /// The session recorded at `acq_time`, if it was exported before.
    pub fn exported_at(&self, acq_time: &str) -> Option<&str> {
        self.table
            .rows
            .iter()
            .find(|r| r.get(1).is_some_and(|t| t == acq_time))
            .map(|r| r[0].trim_start_matches("ses-"))
    }

    /// Whether `label` is taken.
    pub fn has(&self, label: &Label) -> bool {
        self.labels.iter().any(|l| l == label.as_str())
    }

    /// The next numbered label: one past the highest number in use.
    pub fn next_label(&self) -> Label {
        let highest = self
            .labels
            .iter()
            .filter_map(|l| l.parse::<u32>().ok())
            .max()
            .unwrap_or(0);
        Label::numbered(highest + 1)
    }

    /// Adds a session's row to `sub-<label>_sessions.tsv`.
    pub fn add(&mut self, label: &Label, cells: [String; 4]) -> Result<(), BidsError> {
        let mut row = vec![format!("ses-{label}")];
        row.extend(cells);
        self.table.rows.push(row);
        self.labels.push(label.as_str().to_owned());
        files::replace_owner_only(&self.path, &self.table.text()).map_err(BidsError::io(&self.path))
    }
}

/// A TSV table of the dataset: its header and rows.
#[derive(Debug)]
struct Table {
    header: String,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// The table at `path`; an empty one with `header` if there is none. A table whose
    /// header is not `header` is refused (someone else's file).
    fn read(path: &Path, header: &str) -> Result<Table, BidsError> {
        let text = match std::fs::read_to_string(path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(BidsError::io(path)(e)),
        };
        let mut lines = text.lines();
        match lines.next() {
            None => {}
            Some(first) if first == header => {}
            Some(first) => {
                return Err(BidsError::Table {
                    path: path.to_owned(),
                    problem: format!("its header is `{first}`, not `{header}`"),
                });
            }
        }
        Ok(Table {
            header: header.to_owned(),
            rows: lines
                .filter(|l| !l.is_empty())
                .map(|l| l.split('\t').map(str::to_owned).collect())
                .collect(),
        })
    }

    fn column(&self, i: usize) -> Vec<String> {
        self.rows.iter().filter_map(|r| r.get(i).cloned()).collect()
    }

    fn text(&self) -> String {
        let mut text = format!("{}\n", self.header);
        for row in &self.rows {
            text.push_str(&row.join("\t"));
            text.push('\n');
        }
        text
    }
}

/// The export's lock on the root `dir`, or the refusal naming the export that holds it.
fn lock_root(dir: &Path) -> Result<std::fs::File, BidsError> {
    let path = dir.join(LOCK);
    take_lock(&path).map_err(|taken| match taken {
        Taken::Held { holder } => BidsError::Busy {
            dir: dir.to_owned(),
            lock: path.clone(),
            holder,
        },
        Taken::Io(e) => BidsError::io(&path)(e),
    })
}

/// Refuses a directory that is not empty and not a BIDS dataset (an export's own lock and
/// pending note aside: another export may just have made the root).
fn refuse_other_dirs(dir: &Path) -> Result<(), BidsError> {
    if dir.join("dataset_description.json").exists() {
        return Ok(());
    }
    for entry in std::fs::read_dir(dir).map_err(BidsError::io(dir))? {
        let name = entry.map_err(BidsError::io(dir))?.file_name();
        if name != LOCK && name != PENDING {
            return Err(BidsError::NotBids(dir.to_owned()));
        }
    }
    Ok(())
}

fn pretty(value: &serde_json::Value) -> String {
    let mut text = serde_json::to_string_pretty(value).unwrap_or_default();
    text.push('\n');
    text
}

fn participants_sidecar() -> serde_json::Value {
    json!({
        "participant_id": {
            "Description": "The infant's pseudonymous id, as the session records name it \
                (or as given with --subject). Nothing else about the infant is exported."
        }
    })
}

fn sessions_sidecar() -> serde_json::Value {
    json!({
        "acq_time": {"Description": "When the session began (UTC)."},
        "ended": {
            "Description": "How the session ended.",
            "Levels": {
                "completed": "It ran its whole protocol.",
                "interrupted": "The experimenter ended it early.",
                "failed": "A device or the disk failed.",
                "running": "It stopped without closing (killed, a power loss) and was not resumed.",
            }
        },
        "runs": {"Description": "Its recordings: one, and one more for each resume."},
        "resumes": {"Description": "Times it went on after it stopped without ending (run --resume)."},
    })
}

fn events_sidecar() -> serde_json::Value {
    let mut levels = json!({
        "phase": "A phase of the protocol (column phase), from its start to the next.",
        "pause": "The experimenter paused the session.",
        "mark": "The experimenter's mark (column note).",
        "movement": "A leg movement at its acceleration peak.",
        "segment": "A segment of the contingency phase and its activation threshold.",
        "reward_kick": "The robot's kick earned by a movement, from the gate firing to its end.",
        "demonstration_kick": "A kick of the demonstration phase.",
        "instrument": "Another event of the devices or the session (its name in column note).",
    });
    for (name, meaning) in INSTRUMENT_EVENTS {
        levels[name] = json!(meaning);
    }
    json!({
        "StimulusPresentation": {
            "SoftwareName": "contingency",
            "SoftwareVersion": env!("CARGO_PKG_VERSION"),
        },
        "trial_type": {"Description": "What happened.", "Levels": levels},
        "phase": {"Description": "The protocol's phase: waiting (no sample yet), baseline, demonstration, contingency, extinction or done (the protocol over, the recording going on until the session closed)."},
        "sensor": {"Description": "The movement's sensor (tracked point sensor<id> of the motion file)."},
        "peak_mps2": {"Description": "The movement's peak of acceleration magnitude, gravity removed.", "Units": "m/s^2"},
        "outcome": {
            "Description": "The contingency gate's decision on the movement.",
            "Levels": {
                "rewarded": "It crossed the threshold and the robot kicked.",
                "below_threshold": "Its peak stayed under the threshold.",
                "robot_busy": "It crossed while the robot was still kicking.",
                "outside_contingency": "It came outside the contingency phase.",
                "paused": "It came while the session was paused.",
            }
        },
        "segment": {"Description": "The contingency phase's segment, from 0."},
        "threshold_mps2": {"Description": "The activation threshold in force.", "Units": "m/s^2"},
        "level": {"Description": "The threshold's level, 0 (low) to 4 (high)."},
        "action": {"Description": "The agent's action at the segment's end: up, stay or down."},
        "hits": {"Description": "Movements of the rewarded leg in the segment."},
        "rewarded": {"Description": "Movements of the segment that crossed the threshold."},
        "kick": {"Description": "The kick's number in the session."},
        "sent": {"Description": "When the kick's command was written to the robot, from the recording's start.", "Units": "s"},
        "latency_ms": {"Description": "From the gate firing to the kick's command written.", "Units": "ms"},
        "result": {"Description": "How the kick went: ok, simulated, or the robot's error."},
        "missing_records": {"Description": "Records lost inside the movement, in gaps the detector bridged."},
        "note": {"Description": "A mark's note, or the name of an instrument event."},
    })
}

const README: &str = "\
Infant-robot movement contingency sessions, exported by `contingency export bids`.

Each session of an infant is a session of its subject (ses-01, ses-02, ... in order of
recording); a session that was interrupted and resumed has one run per recording. The
motion files hold every sample of every sensor the access point streamed, a row per tick
of the output rate, n/a where a record was lost; *_channels.tsv names the columns. The
events give the protocol's phases, the experimenter's pauses and marks, every movement
with its peak and the gate's outcome, every kick with when it was sent and ended, and
every segment with its activation threshold.

sourcedata/ holds, per session, the raw captures of the access point's bytes (pcapng),
the starting and final Q-tables of the threshold's agent, and the population a first
visit's policy came from: what BIDS has no place for.
";

const BIDSIGNORE: &str = "\
# What BIDS has no place for is under sourcedata/ (captures, Q-tables).
sourcedata/
# The export's lock, and its note of a session it is adding.
.contingency-export*
";
