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
