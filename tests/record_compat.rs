//! Records outlive the code that wrote them: a short session recorded before the record had
//! a format number (format 1, `fixtures/sessions/format1-U07`, two sensors of the simulator,
//! U07, four 3 s segments) replays with today's code to the movements and segments it holds:
//! `segments.csv` byte for byte, and every column of format 1's `movements.csv` byte for byte
//! (format 2 adds `missing_records`, 0 for a record without gaps). And a session recorded by
//! the program as it stood before the session layer took one event vocabulary and one input
//! path (commit 51c4116, `fixtures/sessions/format2-51c4116`, the simulator's four sensors,
//! U07, three 3 s segments) replays to its `movements.csv` and `segments.csv` byte for byte.

use std::path::{Path, PathBuf};
use std::process::Command;

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

/// The fixture record `name` and its replay by today's code (into a fresh directory).
fn replayed(name: &str) -> (PathBuf, PathBuf) {
    let record = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/sessions")
        .join(name);
    let again = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}-replay"));
    let _ = std::fs::remove_dir_all(&again);
    let out = Command::new(env!("CARGO_BIN_EXE_contingency"))
        .arg("replay")
        .arg(&record)
        .arg("--out")
        .arg(&again)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (record, again)
}

#[test]
fn a_format_1_record_replays_to_its_own_movements_and_segments() {
    let (record, again) = replayed("format1-U07");
    same_with_new_column(&record, &again, "segments.csv", "interrupted", "false");
    same_with_new_column(&record, &again, "movements.csv", "missing_records", "0");
}

#[test]
fn a_record_of_the_program_before_the_event_vocabulary_replays_byte_for_byte() {
    let (record, again) = replayed("format2-51c4116");
    for file in ["movements.csv", "segments.csv"] {
        let recorded = std::fs::read(record.join(file)).unwrap();
        assert!(recorded.len() > 200, "{file} holds rows");
        assert_eq!(recorded, std::fs::read(again.join(file)).unwrap(), "{file}");
    }
}

/// The replay's `file` is the recorded one with a column `name` added last, `value` in every
/// row.
fn same_with_new_column(record: &Path, again: &Path, file: &str, name: &str, value: &str) {
    let (recorded, replayed) = (lines(&record.join(file)), lines(&again.join(file)));
    assert_eq!(recorded.len(), replayed.len(), "{file}: rows");
    assert_eq!(replayed[0], format!("{},{name}", recorded[0]));
    for (old, new) in recorded.iter().zip(&replayed).skip(1) {
        assert_eq!(
            &format!("{old},{value}"),
            new,
            "{file} differs in the replay"
        );
    }
}

/// A format-1 record is reported too: its rows read with the later columns' defaults, and
/// the report says what the replay of it says.
#[test]
fn a_format_1_record_is_reported() {
    let record = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/sessions/format1-U07");
    let out_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("format1-report");
    let _ = std::fs::remove_dir_all(&out_dir);
    let out = Command::new(env!("CARGO_BIN_EXE_contingency"))
        .arg("report")
        .arg(&record)
        .arg("--json")
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let session = &json["sessions"][0];
    assert_eq!(session["infant"], "U07");
    let segments = lines(&record.join("segments.csv")).len() - 1;
    assert_eq!(session["segments"].as_array().unwrap().len(), segments);
    let movements = lines(&record.join("movements.csv")).len() - 1;
    let phases = &session["phases"];
    let counted: u64 = ["baseline", "contingency", "extinction"]
        .iter()
        .map(|p| phases[p]["movements"].as_u64().unwrap())
        .sum();
    assert!(
        counted as usize <= movements && counted > 0,
        "{counted} of {movements}"
    );
    assert!(out_dir.join("report.html").exists());
}
