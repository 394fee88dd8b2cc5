//! `contingency decode imu` as a user runs it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn contingency(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_contingency"))
        .args(args)
        .output()
        .expect("run contingency")
}

fn json_lines(text: &str) -> Vec<serde_json::Value> {
    text.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

fn scratch(name: &str) -> PathBuf {
    let dir = root().join("target/test-scratch");
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir.join(name)
}

#[test]
fn json_output_of_the_golden_capture_is_the_spec_encoders_expected_decode() {
    let capture = root().join("fixtures/imu/all_kinds.bin");
    let out = contingency(&["decode", "imu", capture.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let expected = std::fs::read_to_string(root().join("fixtures/imu/all_kinds.jsonl")).unwrap();
    assert_eq!(
        json_lines(&String::from_utf8(out.stdout).unwrap()),
        json_lines(&expected)
    );
}

#[test]
fn a_damaged_capture_is_decoded_to_its_end_with_the_damage_counted() {
    let golden = std::fs::read(root().join("fixtures/imu/all_kinds.bin")).unwrap();
    let mut damaged = b"noise".to_vec();
    damaged.extend_from_slice(&golden);
    damaged[5 + 140] ^= 0x10; // inside the sample frame (offset 133 of the golden stream)
    let path = scratch("damaged.bin");
    std::fs::write(&path, &damaged).unwrap();

    let out = contingency(&["decode", "imu", path.to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let lines = json_lines(&String::from_utf8(out.stdout).unwrap());
    let summary = &lines.last().unwrap()["summary"];
    assert_eq!(
        summary["frames"].get("sample"),
        None,
        "the damaged sample is refused"
    );
    assert_eq!(summary["frames"]["reply"], 2);
    assert_eq!(summary["corrupt"], 1);
    assert_eq!(summary["skipped_bytes"], 5 + 68);
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        stderr.contains("offset 138: corrupt candidate: CRC mismatch"),
        "{stderr}"
    );

    let table = contingency(&["decode", "imu", path.to_str().unwrap()]);
    let text = String::from_utf8(table.stdout).unwrap();
    assert!(
        text.contains("       138  CORRUPT       CRC mismatch"),
        "{text}"
    );
    assert!(text.contains("11 frames"), "{text}");
}

#[test]
fn a_missing_capture_fails_naming_the_path() {
    let out = contingency(&["decode", "imu", "/nonexistent/capture.bin"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        stderr.contains("cannot read capture /nonexistent/capture.bin"),
        "{stderr}"
    );
}

#[test]
fn the_golden_fixtures_are_what_the_spec_encoder_writes() {
    let out_dir = scratch("golden");
    let status = Command::new("python3")
        .arg(root().join("fixtures/imu/make_golden.py"))
        .arg(&out_dir)
        .output()
        .expect("python3 runs the spec encoder");
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let committed = root().join("fixtures/imu");
    for entry in std::fs::read_dir(&out_dir).unwrap() {
        let name = entry.unwrap().file_name();
        let fresh = std::fs::read(out_dir.join(&name)).unwrap();
        let kept = std::fs::read(Path::new(&committed).join(&name)).unwrap();
        assert_eq!(
            fresh, kept,
            "{name:?} differs from what the spec encoder writes"
        );
    }
}

#[test]
fn a_capture_cut_mid_block_decodes_up_to_the_cut_and_says_where() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("decode-cut");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let whole = std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("fixtures/sessions/format1-U07/imu.pcapng"),
    )
    .unwrap();
    let cut = dir.join("cut.pcapng");
    // Cut an arbitrary byte into a block, as a killed process leaves it.
    std::fs::write(&cut, &whole[..whole.len() * 2 / 3 + 13]).unwrap();
    for command in [vec!["decode", "imu"], vec!["replay"]] {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_contingency"));
        c.args(&command).arg(&cut);
        if command[0] == "replay" {
            c.arg("--out").arg(dir.join("replay"));
        }
        let out = c.output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{command:?}: {stderr}");
        assert!(
            stderr.contains("the capture is cut at byte"),
            "{command:?}: {stderr}"
        );
    }
}
