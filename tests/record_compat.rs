//! Records outlive the code that wrote them: a short session recorded before the record had
//! a format number (format 1, `fixtures/sessions/format1-U07`, two sensors of the simulator,
//! U07, four 3 s segments) replays with today's code to the movements and segments it holds,
//! byte for byte.

use std::path::{Path, PathBuf};
use std::process::Command;

#[test]
fn a_format_1_record_replays_to_its_own_movements_and_segments() {
    let record = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/sessions/format1-U07");
    let again = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("format1-replay");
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
    for file in ["movements.csv", "segments.csv"] {
        let (recorded, replayed) = (
            std::fs::read_to_string(record.join(file)).unwrap(),
            std::fs::read_to_string(again.join(file)).unwrap(),
        );
        assert_eq!(recorded, replayed, "{file} differs in the replay");
    }
}
