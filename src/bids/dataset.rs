//! The dataset's root and its tables: `dataset_description.json`, `participants.tsv` and
//! its sidecar, the README, `.bidsignore`, the events' column descriptions, and each
//! subject's `sub-<label>_sessions.tsv`. An export adds to a root; it never rewrites what a
//! researcher may have edited (a README, the description), only the tables it adds rows to.

use super::error::BidsError;
use super::events::INSTRUMENT_EVENTS;
use super::labels::Label;
use crate::files;
use serde_json::json;
use std::path::{Path, PathBuf};

/// Columns of a subject's `sessions.tsv`.
const SESSION_COLUMNS: &str = "session_id\tacq_time\tended\truns\tresumes";

/// A dataset root that is being added to.
#[derive(Debug)]
pub struct Root {
    /// The directory.
    pub dir: PathBuf,
    participants: Vec<String>,
}

impl Root {
    /// Opens `dir` as a BIDS root: made owner-only if missing; an existing one must be empty
    /// or have a `dataset_description.json`.
    pub fn open(dir: &Path) -> Result<Root, BidsError> {
        let io = BidsError::io(dir);
        if !dir.exists() {
            files::create_private_dir(dir).map_err(io)?;
        } else if !dir.join("dataset_description.json").exists()
            && std::fs::read_dir(dir).map_err(io)?.next().is_some()
        {
            return Err(BidsError::NotBids(dir.to_owned()));
        }
        let table = Table::read(&dir.join("participants.tsv"), "participant_id")?;
        Ok(Root {
            dir: dir.to_owned(),
            participants: table.column(0),
        })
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
";
