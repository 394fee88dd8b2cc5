//! `hw-sim capture` as a user runs it: the capture it writes decodes to exactly the stream it
//! describes, and `--corrupt` damages the same stream reproducibly.

use contingency_protocol::imu::{Decoder, Event, Kind, Repr};
use std::path::PathBuf;
use std::process::Command;

fn capture(name: &str, extra: &[&str]) -> Vec<u8> {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join(name);
    let out = Command::new(env!("CARGO_BIN_EXE_hw-sim"))
        .args(["capture", "--out", path.to_str().unwrap(), "--seconds", "5"])
        .args(extra)
        .output()
        .expect("run hw-sim");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::read(path).expect("read the capture")
}

#[test]
fn a_clean_capture_holds_the_handshake_and_every_record_at_the_rate() {
    let bytes = capture("clean.bin", &["--sensors", "4", "--rate", "128"]);
    let mut decoder = Decoder::new();
    let mut samples: Vec<(u16, u32, u64)> = Vec::new();
    decoder.feed(&bytes, |e| {
        if let Event::Frame {
            repr: Repr::Sample(s),
            ..
        } = e
        {
            samples.push((s.sensor_id, s.counter, s.timestamp_us));
        }
    });
    decoder.finish();
    decoder.drain(|_| {});
    let stats = decoder.stats();
    assert_eq!(stats.corrupt, 0);
    assert_eq!(stats.skipped_bytes, 0);
    assert_eq!(stats.frames_of(Kind::Sample), 4 * 128 * 5);
    assert_eq!(stats.frames_of(Kind::Status), 5);
    assert_eq!(stats.frames_of(Kind::Identity), 1);
    assert_eq!(stats.frames_of(Kind::DeviceList), 1);
    assert_eq!(stats.frames_of(Kind::Reply), 3);
    for id in 1201..=1204u16 {
        let mine: Vec<_> = samples.iter().filter(|s| s.0 == id).collect();
        assert_eq!(mine.len(), 640);
        for (i, pair) in mine.windows(2).enumerate() {
            assert_eq!(pair[1].1, pair[0].1 + 1, "sensor {id} counter at {i}");
            let step = pair[1].2 - pair[0].2;
            assert!(
                step == 7812 || step == 7813,
                "sensor {id}: step {step} µs at {i}"
            );
        }
    }
}

#[test]
fn corruption_flips_about_the_asked_share_of_the_same_stream() {
    let clean = capture("same.bin", &["--seed", "5"]);
    let damaged = capture("damaged.bin", &["--seed", "5", "--corrupt", "0.01"]);
    let again = capture("damaged-again.bin", &["--seed", "5", "--corrupt", "0.01"]);
    assert_eq!(damaged, again, "the same seed damages the same bytes");
    assert_eq!(clean.len(), damaged.len());
    let flipped = clean.iter().zip(&damaged).filter(|(a, b)| a != b).count();
    let share = flipped as f64 / clean.len() as f64;
    assert!((0.008..0.012).contains(&share), "{share}");
}
