//! `hw-sim devices` and `hw-sim capture` as a user runs them: a kick log that cannot be
//! opened stops the simulator at once, a regular file where a device link belongs is left
//! alone, SIGTERM removes the links, and a capture is owner-only whatever the umask.

use std::io::{BufRead, BufReader};
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("hw-sim-cli")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn hw_sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hw-sim"))
}

#[test]
fn a_kick_log_that_cannot_be_opened_stops_the_devices_at_once() {
    let dir = tmp("kick-log");
    let profile = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/infants/U05.toml");
    let out = hw_sim()
        .args([
            "devices",
            "--profile",
            profile,
            "--kick-log",
            "/nonexistent/dir/kicks.csv",
            "--dir",
        ])
        .arg(dir.join("dev"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("cannot open the kick log"), "{stderr}");
}

#[test]
fn a_regular_file_where_a_device_link_belongs_is_refused_and_kept() {
    let dir = tmp("regular");
    std::fs::write(dir.join("imu0"), "my notes").unwrap();
    let out = hw_sim()
        .arg("devices")
        .arg("--dir")
        .arg(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("is not a device link"), "{stderr}");
    assert_eq!(
        std::fs::read_to_string(dir.join("imu0")).unwrap(),
        "my notes"
    );
}

#[test]
fn sigterm_removes_the_device_links() {
    let dir = tmp("sigterm");
    let mut child = hw_sim()
        .arg("devices")
        .arg("--dir")
        .arg(&dir)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    assert!(lines.next().unwrap().unwrap().starts_with("imu0 "));
    assert!(lines.next().unwrap().unwrap().starts_with("nao0 "));
    assert!(dir.join("imu0").symlink_metadata().is_ok());
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let deadline = Instant::now() + Duration::from_secs(10);
    while child.try_wait().unwrap().is_none() {
        assert!(Instant::now() < deadline, "hw-sim devices ignored SIGTERM");
        std::thread::sleep(Duration::from_millis(20));
    }
    for link in ["imu0", "nao0"] {
        assert!(
            dir.join(link).symlink_metadata().is_err(),
            "{link} left behind"
        );
    }
}

#[test]
fn a_capture_is_owner_only_under_umask_000() {
    let dir = tmp("capture");
    let out = dir.join("cap.bin");
    let status = Command::new("sh")
        .arg("-c")
        .arg("umask 000; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_hw-sim"))
        .args(["capture", "--seconds", "1", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let mode = std::fs::metadata(&out).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
}
