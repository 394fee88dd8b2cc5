//! `contingency fit` as a user runs it, and the shipped profiles.

use contingency_model::profile::{Origin, Profile};
use std::path::PathBuf;
use std::process::{Command, Output};

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
}

fn fit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_contingency"))
        .arg("fit")
        .args(args)
        .output()
        .expect("run contingency")
}

#[test]
fn peaks_give_the_minimum_sse_thresholds_as_json() {
    // Three tight groups and two lone peaks: the optimum puts each group and each lone peak in
    // its own cluster.
    let peaks = [3.1, 3.2, 3.3, 6.0, 6.2, 6.4, 12.0, 12.5, 25.0, 50.0];
    let mut csv = String::from("t_peak_us,peak_mps2\n");
    for (i, p) in peaks.iter().enumerate() {
        csv.push_str(&format!("{},{p}\n", i * 1000));
    }
    let path = dir().join("peaks.csv");
    std::fs::write(&path, csv).unwrap();
    let out = fit(&[
        "--peaks",
        path.to_str().unwrap(),
        "--infant",
        "T01",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["infant"], "T01");
    assert_eq!(v["n"], 10);
    let t: Vec<f64> = v["thresholds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let want = [3.2, 6.2, 12.25, 25.0, 50.0];
    for (a, b) in t.iter().zip(want) {
        assert!((a - b).abs() < 1e-9, "{t:?}");
    }
    let sse = v["sse"].as_f64().unwrap();
    assert!((sse - (0.02 + 0.08 + 0.125)).abs() < 1e-9, "{sse}");
}

#[test]
fn bad_peaks_fail_by_name_and_write_nothing() {
    let cases = [
        ("t,peak\n0,4\n", "no column `peak_mps2`"),
        ("peak_mps2\n4\nfour\n", ":3: peak_mps2 is \"four\""),
        ("peak_mps2\n4\n-1\n", ":3: peak_mps2 is \"-1\""),
        (
            "peak_mps2\n4\n4\n5\n6\n7\n",
            "5 clusters need at least 5 distinct values; there are 4",
        ),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let path = dir().join(format!("bad{i}.csv"));
        std::fs::write(&path, text).unwrap();
        let profile = dir().join(format!("bad{i}.toml"));
        let _ = std::fs::remove_file(&profile);
        let out = fit(&[
            "--peaks",
            path.to_str().unwrap(),
            "--infant",
            "T02",
            "--out",
            profile.to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(2), "case {i}");
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert!(stderr.contains(expected), "case {i}: {stderr}");
        assert!(!profile.exists(), "case {i}: a profile was written");
    }
}

#[test]
fn a_summary_gives_a_profile_that_loads_back() {
    let path = dir().join("U05-fit.toml");
    let out = fit(&[
        "--summary",
        "311,5.95,4.20,3.00,3.60,4.38,6.44,38.11",
        "--infant",
        "U05",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let profile = Profile::load(&path).unwrap();
    assert_eq!(profile.infant, "U05");
    assert_eq!(profile.thresholds.origin, Origin::Kmeans);
    assert!((profile.movements_per_segment - 311.0 / 18.0).abs() < 1e-9);
    assert!(profile.thresholds.values[0] > 3.0);
}

#[test]
fn the_shipped_profiles_load_and_carry_the_published_thresholds() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants");
    let published = [
        ("U01", [4.97, 10.81, 17.32, 28.89, 52.56]),
        ("U05", [3.41, 4.97, 7.88, 12.21, 20.87]),
        ("U07", [3.82, 7.58, 16.55, 31.77, 56.99]),
    ];
    for i in 1..=8 {
        let id = format!("U0{i}");
        let profile = Profile::load(&root.join(format!("{id}.toml"))).unwrap();
        assert_eq!(profile.infant, id);
        match published.iter().find(|(p, _)| *p == id) {
            Some((_, values)) => {
                assert_eq!(profile.thresholds.values, *values);
                assert_eq!(profile.thresholds.origin, Origin::Published);
            }
            None => assert_eq!(profile.thresholds.origin, Origin::Kmeans),
        }
    }
}

#[test]
fn a_session_directory_gives_the_peaks_of_its_movements() {
    // A format-1 record: its movements.csv has no missing_records column, and is read as the
    // record's own rows.
    let record = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/sessions/format1-U07");
    let json = |args: &[&str]| -> serde_json::Value {
        let out = fit(args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let from_dir = json(&[
        "--peaks",
        record.to_str().unwrap(),
        "--infant",
        "U07",
        "--json",
    ]);
    let text = std::fs::read_to_string(record.join("movements.csv")).unwrap();
    let column = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "peak_mps2");
    let mut csv = String::from("peak_mps2\n");
    for line in text.lines().skip(1) {
        csv.push_str(line.split(',').nth(column.unwrap()).unwrap());
        csv.push('\n');
    }
    let path = dir().join("format1-peaks.csv");
    std::fs::write(&path, csv).unwrap();
    let from_csv = json(&[
        "--peaks",
        path.to_str().unwrap(),
        "--infant",
        "U07",
        "--json",
    ]);
    assert_eq!(from_dir["n"], text.lines().count() - 1);
    let thresholds = |v: &serde_json::Value| -> Vec<f64> {
        v["thresholds"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    for (a, b) in thresholds(&from_dir).iter().zip(thresholds(&from_csv)) {
        assert!((a - b).abs() < 1e-5, "{a} against {b}");
    }
}
