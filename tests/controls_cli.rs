//! `contingency ctl` against a simulated session: pause, mark and resume during the
//! contingency phase, what the record makes of them, and the replay of a paused session.

mod common;

use common::{contingency, ctl, replays_the_same, said, tmp, wait_for};
use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

/// The events of `dir` named `name`, as JSON.
fn events(dir: &Path, name: &str) -> Vec<serde_json::Value> {
    let mut all = common::events(dir);
    all.retain(|e| e["event"] == name);
    all
}

/// Whether the session in `dir` has entered its contingency phase.
fn in_contingency(dir: &Path) -> bool {
    events(dir, "phase")
        .iter()
        .any(|e| e["phase"] == "contingency")
}

fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

#[test]
fn pause_mark_resume_through_ctl_hold_rewards_and_keep_the_complete_segments() {
    let dir = tmp("ctl-session");
    let record = dir.join("session");
    let mut child = contingency()
        .args([
            "run",
            "--quiet",
            "--baseline-s",
            "1",
            "--demonstration-kicks",
            "0",
        ])
        .args(["--segments", "3", "--segment-s", "4", "--extinction-s", "1"])
        .args(["--speed", "5", "--out"])
        .arg(&record)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for("the contingency phase", || in_contingency(&record));
    std::thread::sleep(Duration::from_millis(300));
    let out = ctl(&record, &["pause"]);
    assert!(out.status.success(), "{}", said(&out));
    assert!(said(&out).starts_with("ok: pause"), "{}", said(&out));
    let again = ctl(&record, &["pause"]);
    assert_eq!(again.status.code(), Some(1), "{}", said(&again));
    assert!(said(&again).contains("already paused"), "{}", said(&again));
    let out = ctl(&record, &["mark", "infant", "fed"]);
    assert!(out.status.success(), "{}", said(&out));
    // 15 s of the simulated infant's time: long enough that it moves while paused (U05
    // moves about every 2.3 s; 7.5 s, as this waited before, left it still in about one
    // run in twenty).
    std::thread::sleep(Duration::from_millis(3000));
    let out = ctl(&record, &["resume"]);
    assert!(out.status.success(), "{}", said(&out));
    assert!(child.wait().unwrap().success());

    assert!(
        !record.join("control.sock").exists(),
        "the socket is removed"
    );
    let gone = ctl(&record, &["pause"]);
    assert_eq!(gone.status.code(), Some(2));
    assert!(said(&gone).contains("no session runs"), "{}", said(&gone));

    let at = |name: &str| events(&record, name)[0]["sensor_us"].as_u64().unwrap();
    let (paused, resumed) = (at("pause"), at("resume"));
    assert!(resumed > paused);
    assert_eq!(events(&record, "mark")[0]["text"], "infant fed");
    let rewards = csv_rows(&record.join("rewards.csv"));
    let triggers: Vec<u64> = rewards.iter().map(|r| r[2].parse().unwrap()).collect();
    assert!(
        triggers.iter().all(|t| *t <= paused || *t > resumed),
        "no reward while paused ({paused}..{resumed}): {triggers:?}"
    );
    let segments = csv_rows(&record.join("segments.csv"));
    let interrupted = segments.iter().filter(|r| r[12] == "true").count();
    assert_eq!(segments.len() - interrupted, 3, "{segments:?}");
    assert!(interrupted >= 1, "{segments:?}");
    let movements = csv_rows(&record.join("movements.csv"));
    assert!(movements.iter().any(|r| r[6] == "paused"));

    replays_the_same(&record, &dir.join("replay"), "a paused session");
}

#[test]
fn ctl_refuses_what_is_no_command_and_a_directory_without_a_session() {
    let dir = tmp("ctl-none");
    let out = ctl(&dir, &["pause"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(said(&out).contains("no session runs in"), "{}", said(&out));
    // Refused before anything is sent: 1, as a refusal.
    let out = ctl(&dir, &["jump"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        said(&out).contains("unknown command \"jump\""),
        "{}",
        said(&out)
    );
    let out = ctl(&dir, &["mark"]);
    assert!(said(&out).contains("mark needs a note"), "{}", said(&out));
}

#[test]
fn single_keys_on_the_run_terminal_pause_mark_and_resume() {
    use nix::fcntl::OFlag;
    use nix::pty::{grantpt, posix_openpt, ptsname_r, unlockpt};
    use std::io::Write;

    let dir = tmp("ctl-keys");
    let record = dir.join("session");
    let mut terminal = posix_openpt(OFlag::O_RDWR | OFlag::O_NOCTTY).unwrap();
    grantpt(&terminal).unwrap();
    unlockpt(&terminal).unwrap();
    let keyboard = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(ptsname_r(&terminal).unwrap())
        .unwrap();
    let mut child = contingency()
        .args(["run", "--baseline-s", "1", "--demonstration-kicks", "0"])
        .args(["--segments", "3", "--segment-s", "4", "--extinction-s", "1"])
        .args(["--speed", "5", "--out"])
        .arg(&record)
        .stdin(keyboard)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for("the contingency phase", || in_contingency(&record));
    terminal.write_all(b"p").unwrap();
    wait_for("the pause", || !events(&record, "pause").is_empty());
    terminal.write_all(b"mcrying\n").unwrap();
    wait_for("the mark", || !events(&record, "mark").is_empty());
    terminal.write_all(b"r").unwrap();
    assert!(child.wait().unwrap().success());
    assert_eq!(events(&record, "mark")[0]["text"], "crying");
    assert_eq!(events(&record, "resume").len(), 1);
    let segments = csv_rows(&record.join("segments.csv"));
    assert_eq!(segments.iter().filter(|r| r[12] == "false").count(), 3);
}
