//! `contingency study` as a user runs it: every infant under every policy with its
//! intervals, the files it writes, the same files for the same seeds, and options refused by
//! name.

mod common;

use common::{ok, tmp};
use std::path::Path;
use std::process::Output;

fn study(out: &Path, extra: &[&str]) -> Output {
    common::on_profiles("study", out, extra)
}

const OUTCOMES: [&str; 7] = [
    "kick_rate_ratio",
    "mean_peak_mps2",
    "engaged_share",
    "eq3_return",
    "final_level",
    "final_threshold_mps2",
    "extinction_rate_ratio",
];

#[test]
fn a_hundred_seeds_give_every_infant_and_policy_with_an_interval_for_every_outcome() {
    let dir = tmp("study-100");
    let json = ok(&study(&dir, &["--seeds", "100", "--json", "--no-plots"]));
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(report["seeds"], serde_json::json!([1001, 1100]));
    assert_eq!(report["held_out"], true);
    let rows = report["rows"].as_array().unwrap();
    let policies = report["policies"].as_array().unwrap();
    assert_eq!(policies.len(), 6);
    assert_eq!(rows.len(), 8 * 6, "8 infants × 6 policies");
    for row in rows {
        assert_eq!(row["sessions"], 100);
        for key in OUTCOMES {
            let e = &row[key];
            if key == "final_level" && row["policy"] == "fixed-floor" {
                assert!(e.is_null(), "3.0 m/s² is no infant's level: {row}");
                continue;
            }
            let (mean, lo, hi) = (
                e["mean"].as_f64().unwrap(),
                e["ci95"][0].as_f64().unwrap(),
                e["ci95"][1].as_f64().unwrap(),
            );
            assert!(lo <= mean && mean <= hi, "{key}: {row}");
            assert!(e["n"].as_u64().unwrap() <= 100);
        }
        let engaged = row["engaged_share"]["mean"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&engaged));
    }
    // What the study is for, under the default (`learning`) infant: a fixed floor rewards
    // every kick, so it never teaches harder kicks; any selective policy does.
    let mean = |infant: &str, policy: &str, key: &str| {
        rows.iter()
            .find(|r| r["infant"] == infant && r["policy"] == policy)
            .map(|r| r[key]["mean"].as_f64().unwrap())
            .unwrap()
    };
    for infant in ["U05", "U07"] {
        assert!(
            mean(infant, "staircase", "mean_peak_mps2")
                > mean(infant, "fixed-floor", "mean_peak_mps2"),
            "{infant}"
        );
    }
    // Paired with the reference (fixed-floor) seed by seed: itself at 0, the staircase's
    // harder kicks beyond the paired interval; the learned share within its Wilson interval,
    // which is a proper one (not [0, 1]).
    for row in rows {
        let vs = &row["vs_reference"]["mean_peak_mps2"];
        if row["policy"] == "fixed-floor" {
            assert_eq!(vs["mean"], 0.0, "{row}");
            assert_eq!(vs["p_beats"], 0.5, "{row}");
        }
        if row["policy"] == "staircase" {
            assert!(vs["ci95"][0].as_f64().unwrap() > 0.0, "{row}");
        }
        let learned = &row["learned_share"];
        let (share, lo, hi) = (
            learned["share"].as_f64().unwrap(),
            learned["ci95"][0].as_f64().unwrap(),
            learned["ci95"][1].as_f64().unwrap(),
        );
        assert!(lo <= share && share <= hi && hi - lo < 0.25, "{row}");
    }
    // No policy over the levels beats the optimum, for any infant.
    let optimum = report["optimum"].as_array().unwrap();
    assert_eq!(optimum.len(), 8);
    assert!(
        optimum
            .iter()
            .all(|o| o["beaten_by"].as_array().unwrap().is_empty()),
        "{optimum:?}"
    );
    let csv = std::fs::read_to_string(dir.join("study.csv")).unwrap();
    assert!(csv.starts_with("infant,policy,outcome,mean,ci95_lo,ci95_hi,n\n"));
    assert_eq!(csv.lines().count(), 1 + 8 * 6 * OUTCOMES.len() - 8, "{csv}");
    let on_disk = std::fs::read_to_string(dir.join("study.json")).unwrap();
    assert_eq!(on_disk.trim_end(), json.trim_end());
}

#[test]
fn the_same_seeds_write_the_same_files_owner_only_with_a_figure_per_outcome() {
    let (a, b) = (tmp("study-a"), tmp("study-b"));
    for d in [&a, &b] {
        let text = ok(&study(
            d,
            &["--seeds", "3", "--policies", "fixed-floor,staircase,q-eq3"],
        ));
        assert!(text.contains("held out"), "{text}");
        assert!(text.contains("U07     staircase"), "{text}");
    }
    for file in ["study.csv", "study.json"] {
        let bytes = |d: &Path| std::fs::read(d.join(file)).unwrap();
        assert_eq!(bytes(&a), bytes(&b), "{file}");
    }
    use std::os::unix::fs::PermissionsExt;
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&a), 0o700);
    for key in OUTCOMES {
        let png = std::fs::read(a.join(format!("study-{key}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{key}");
        let svg = std::fs::read_to_string(a.join(format!("study-{key}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("U07") && svg.contains("staircase"));
        assert_eq!(mode(&a.join(format!("study-{key}.png"))), 0o600);
    }
    assert_eq!(mode(&a.join("study.csv")), 0o600);
}

#[test]
fn bad_options_are_refused_by_name() {
    let dir = tmp("study-bad");
    for (args, says) in [
        (
            &["--staircase-down", "0.9", "--staircase-up", "0.5"][..],
            "--staircase-down 0.9 and --staircase-up 0.5",
        ),
        (
            &["--policies", "q-eq3,q-eq3"][..],
            "--policies names q-eq3 twice",
        ),
        (
            &["--policies", "always-high"][..],
            "`always-high` is not a policy",
        ),
        (&["--floor-threshold", "0"][..], "--floor-threshold 0"),
        (&["--fixed-level", "5"][..], "--fixed-level"),
        (&["--seeds", "0"][..], "--seeds"),
        (
            &["--policies", "q-eq3,staircase"][..],
            "--reference fixed-floor is not one of --policies",
        ),
        (&["--learned-ratio", "0"][..], "--learned-ratio 0"),
        (
            &["--model", "/nowhere"][..],
            "--model /nowhere: cannot read",
        ),
    ] {
        let out = study(&dir, args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let empty = tmp("study-no-profiles");
    std::fs::create_dir_all(&empty).unwrap();
    let out = common::contingency()
        .args(["study", "--no-plots", "--profiles", empty.to_str().unwrap()])
        .args(["--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("no profiles (*.toml)"));
}

#[test]
fn first_visit_stands_beside_the_oracle_and_the_floor_with_paired_gaps_for_every_infant() {
    let dir = tmp("study-first-visit");
    let json = ok(&study(
        &dir,
        &[
            "--policies",
            "fixed-floor,q-eq3,first-visit",
            "--seeds",
            "100",
            "--json",
            "--no-plots",
        ],
    ));
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    let rows = report["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 8 * 3);
    for row in rows.iter().filter(|r| r["policy"] == "first-visit") {
        let gaps = &row["gaps"];
        let (oracle, floor) = (
            &gaps["q-eq3"]["mean_peak_mps2"],
            &gaps["fixed-floor"]["mean_peak_mps2"],
        );
        assert_eq!(oracle["n"], 100, "{row}");
        // Harder kicks than the floor teaches, from no past data at all …
        assert!(
            floor["ci95"][0].as_f64().unwrap() > 0.5,
            "{}: {floor}",
            row["infant"]
        );
        // … and within 1 m/s² of the agent trained on the infant's own past peaks.
        assert!(
            oracle["mean"].as_f64().unwrap().abs() < 1.0,
            "{}: {oracle}",
            row["infant"]
        );
    }
    for row in rows.iter().filter(|r| r["policy"] != "first-visit") {
        assert_eq!(row["gaps"], serde_json::json!({}), "{row}");
    }
}
