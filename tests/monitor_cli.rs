//! `contingency monitor` against the simulator's fake access point on a pty (the device
//! `hw-sim devices` makes as DIR/imu0).

use hw_sim::devices::{ImuDevice, ImuSetup};
use std::path::PathBuf;
use std::process::Command;

#[test]
fn monitor_reports_128_hz_per_sensor() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("monitor-devices");
    std::fs::create_dir_all(&dir).unwrap();
    let dev = ImuDevice::start(
        &dir.join("imu0"),
        ImuSetup::new(vec![1201, 1202, 1203, 1204], 1.0, 1),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_contingency"))
        .args(["monitor", "--seconds", "3", "--json", "--imu"])
        .arg(format!("serial:{}", dev.path().display()))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let sensors = summary["sensors"].as_array().unwrap();
    assert_eq!(sensors.len(), 4, "{summary}");
    for s in sensors {
        let rate = s["rate_hz"].as_f64().unwrap();
        assert!((rate - 128.0).abs() < 1.28, "{s}");
        assert_eq!(s["gaps"], 0, "{s}");
    }
    assert_eq!(
        (summary["corrupt"].clone(), summary["reconnects"].clone()),
        (0.into(), 0.into())
    );
}

#[test]
fn a_bad_address_is_refused_with_the_forms_that_work() {
    let out = Command::new(env!("CARGO_BIN_EXE_contingency"))
        .args(["monitor", "--imu", "/dev/ttyUSB0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("serial:PATH[:BAUD]"));
}

/// Runs `contingency monitor ARGS`, killing it if it has not exited after `limit` (a hang is
/// the defect some of these tests guard against; the limit is far above the time asked for).
fn monitor_within(args: &[&str], limit: std::time::Duration) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_contingency"))
        .arg("monitor")
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + limit;
    while child.try_wait().unwrap().is_none() {
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("monitor {args:?} still running after {limit:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn a_tcp_peer_that_accepts_and_never_answers_does_not_hang_the_monitor() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = format!("tcp://{}", listener.local_addr().unwrap());
    // Accept every connection and hold it open without a byte.
    std::thread::spawn(move || {
        let mut held = Vec::new();
        for stream in listener.incoming() {
            held.push(stream);
        }
    });
    let out = monitor_within(
        &["--imu", &address, "--seconds", "3"],
        std::time::Duration::from_secs(30),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("no answer to identify"), "{stdout}");
}

#[test]
fn a_capture_is_not_offered_as_an_access_point() {
    let out = monitor_within(
        &["--imu", "file:capture.pcapng", "--seconds", "1"],
        std::time::Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("is a capture, not an access point") && stderr.contains("replay"),
        "{stderr}"
    );
}
