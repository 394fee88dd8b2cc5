//! pyshimmer 1.0.0, the vendor-independent Python client, as the client of `hw-sim
//! shimmer` over a pty: firmware version, set rate, set sensors, inquiry, start streaming,
//! packets, stop streaming, at two sensor sets and rates. Every packet it decodes must be
//! one the fake logged, timestamp and raw values alike.

mod common;

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};

/// `hw-sim shimmer` with one device and a packet log, killed when dropped.
struct Fake {
    child: Child,
}

impl Drop for Fake {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_fake(dir: &Path, log: &Path) -> Fake {
    let mut child = Command::new(common::hw_sim())
        .args(["shimmer", "--count", "1", "--seed", "5", "--dir"])
        .arg(dir)
        .arg("--packet-log")
        .arg(log)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    // The paths are printed once the devices are up.
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    assert!(first.starts_with("shimmer0 "), "{first}");
    Fake { child }
}

/// The packets the fake logged, by timestamp.
fn logged(log: &Path) -> HashMap<u64, Vec<i64>> {
    std::fs::read_to_string(log)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .map(|v| {
            let values = v["values"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_i64().unwrap())
                .collect();
            (v["timestamp"].as_u64().unwrap(), values)
        })
        .collect()
}

fn client(pythonpath: &Path, port: &Path, rate: &str, sensors: &str) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/pyshimmer_client.py");
    let out = Command::new("python3")
        .arg(script)
        .arg(port)
        .args([rate, sensors, "120"])
        .env("PYTHONPATH", pythonpath)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // pyshimmer prints a line of its own when its read loop ends: the JSON is the last line.
    let stdout = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(stdout.lines().last().unwrap_or_default()).unwrap()
}

#[test]
fn pyshimmer_streams_from_the_fake_shimmer_what_the_fake_sent() {
    let python = common::pip_package("pyshimmer", "pyshimmer", "pyshimmer==1.0.0");
    let dir = common::tmp("shimmer-pyshimmer");
    let log = dir.join("packets.jsonl");
    let _fake = start_fake(&dir.join("devices"), &log);
    let port = dir.join("devices/shimmer0");
    for (rate, sensors, channels, divider) in [
        ("51.2", "ACCEL_LN,GYRO,MAG,BATTERY,ACCEL_WR", 13, 640),
        ("128", "ACCEL_WR,GYRO", 6, 256),
    ] {
        let got = client(&python, &port, rate, sensors);
        assert_eq!(
            got["firmware"],
            serde_json::json!(["LogAndStream", 0, 16, 0])
        );
        assert_eq!(got["rate"].as_f64(), rate.parse().ok(), "{got}");
        assert_eq!(got["inquiry_rate"].as_f64(), rate.parse().ok());
        assert_eq!(got["channels"].as_array().unwrap().len(), channels, "{got}");
        let packets = got["packets"].as_array().unwrap();
        assert!(packets.len() >= 100, "{} packets", packets.len());
        // The log is written every 50 ms: let it catch up with the last packet.
        std::thread::sleep(std::time::Duration::from_millis(300));
        let sent = logged(&log);
        let mut last: Option<u64> = None;
        for p in packets {
            let p: Vec<i64> = p
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_i64().unwrap())
                .collect();
            let ts = p[0] as u64;
            assert_eq!(
                sent.get(&ts).map(Vec::as_slice),
                Some(&p[1..]),
                "packet at {ts}"
            );
            if let Some(before) = last {
                assert_eq!(
                    (ts + (1 << 24) - before) % (1 << 24),
                    divider,
                    "timestamp steps"
                );
            }
            last = Some(ts);
        }
    }
}
