//! `contingency detect` as a user runs it.

use contingency::pipeline::synth::{Kick, SyntheticLeg};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::{Command, Output};

fn scratch(name: &str, text: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write the CSV");
    path
}

fn detect(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_contingency"))
        .arg("detect")
        .args(args)
        .output()
        .expect("run contingency")
}

#[test]
fn json_lines_give_each_synthetic_kick_with_its_peak() {
    let mut leg = SyntheticLeg::new(0, 128, [0.0, -0.7, 0.7], 0.02, 3);
    let peaks = [5.0f32, 12.0, 30.0];
    for (i, p) in peaks.iter().enumerate() {
        leg.kick(Kick {
            start_us: 1_000_000 + i as u64 * 2_000_000,
            duration_us: 300_000,
            peak_mps2: *p,
        });
    }
    let mut csv = String::from("t_us,ax,ay,az,gx,gy,gz\n");
    for c in 0..8 * 128 {
        let s = leg.sample(c);
        let (a, g) = (s.accel, s.gyro);
        writeln!(
            csv,
            "{},{},{},{},{},{},{}",
            s.t_us, a[0], a[1], a[2], g[0], g[1], g[2]
        )
        .unwrap();
    }
    let path = scratch("kicks.csv", &csv);
    let out = detect(&["--samples", path.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    for ((line, k), p) in lines.iter().zip(leg.kicks()).zip(peaks) {
        let peak = line["peak_mps2"].as_f64().unwrap() as f32;
        assert!((peak - leg.sampled_peak(k)).abs() / p < 0.02, "{line}");
        let (start, peak_t, end) = (
            line["start_us"].as_u64().unwrap(),
            line["peak_us"].as_u64().unwrap(),
            line["end_us"].as_u64().unwrap(),
        );
        assert!(
            k.start_us <= start && start < peak_t && peak_t < end,
            "{line}"
        );
        assert!(end <= k.start_us + k.duration_us, "{line}");
    }
    // A higher floor drops the smallest kick.
    let out = detect(&[
        "--samples",
        path.to_str().unwrap(),
        "--json",
        "--floor",
        "8",
    ]);
    assert_eq!(String::from_utf8(out.stdout).unwrap().lines().count(), 2);
}

#[test]
fn bad_files_fail_naming_the_column_or_line_and_print_nothing() {
    let cases = [
        (
            "t_us,ax,ay,az,gx,gy\n0,0,0,9.8,0,0\n",
            "the header has no column `gz`",
        ),
        (
            "t_us,ax,ay,az,gx,gy,gz\n0,0,0,9.8,0,0,0\n7812,0,x,9.8,0,0,0\n",
            ":3: column `ay` is \"x\", not a number",
        ),
        (
            "t_us,ax,ay,az,gx,gy,gz\n100,0,0,9.8,0,0,0\n50,0,0,9.8,0,0,0\n",
            ":3: t_us 50 does not come after 100",
        ),
        (
            "t_us,ax,ay,az,gx,gy,gz\n-5,0,0,9.8,0,0,0\n",
            ":2: column `t_us` is \"-5\", not a number",
        ),
        (
            "t_us,ax,ay,az,gx,gy,gz\n0,0,0,9.8,0,0,0\n",
            "1 samples; at least 2",
        ),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let path = scratch(&format!("bad{i}.csv"), text);
        let out = detect(&["--samples", path.to_str().unwrap(), "--json"]);
        assert_eq!(out.status.code(), Some(2), "case {i}");
        assert!(out.stdout.is_empty(), "case {i}");
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert!(stderr.contains(expected), "case {i}: {stderr}");
    }
    let out = detect(&["--samples", "/nonexistent.csv"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read /nonexistent.csv"));
}
