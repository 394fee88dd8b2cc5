//! `contingency sim` as a user runs it: the paper's simulation evaluation, its files and
//! figures, and the calibration that docs/adaptation.md reports.

mod common;

use common::{ok, tmp};
use std::path::{Path, PathBuf};
use std::process::Output;

fn sim(out: &Path, extra: &[&str]) -> Output {
    common::on_profiles("sim", out, extra)
}

#[test]
fn the_default_calibration_reproduces_the_documented_seed_sweep() {
    // The frequencies of docs/adaptation.md ("Seed sweep"), seeds 1..=20 with every default.
    // A change that moves them must update the documentation.
    let json = ok(&sim(&tmp("sim-calibration"), &["--no-plots", "--json"]));
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(report["seeds"], serde_json::json!([1, 20]));
    let f = |i: usize, key: &str| report["infants"][i]["frequencies"][key].clone();
    assert_eq!(report["infants"][0]["infant"], "U05");
    assert_eq!(report["infants"][1]["infant"], "U07");
    assert_eq!(f(0, "settles_low"), 20, "U05 settles at low");
    assert_eq!(f(1, "climbs_to_mid_low_or_mid"), 15, "U07 climbs");
    assert_eq!(f(0, "disengaged_only_high"), 17);
    assert_eq!(f(1, "disengaged_only_high"), 19);
    assert_eq!(f(0, "q_near_paper"), 20);
    assert_eq!(f(1, "q_near_paper"), 20);
    let mean_q = |i: usize| f(i, "mean_best_q")[0].as_f64().unwrap();
    assert!((86.0..=92.0).contains(&mean_q(0)), "{}", mean_q(0));
    assert!((320.0..=350.0).contains(&mean_q(1)), "{}", mean_q(1));
}

#[test]
fn tables_sweep_and_summary_are_written_owner_only_and_reproducibly() {
    let (a, b) = (tmp("sim-a"), tmp("sim-b"));
    for d in [&a, &b] {
        let text = ok(&sim(d, &["--seeds", "3", "--seed", "7", "--no-plots"]));
        assert!(text.contains("Seed sweep (3 seeds)"), "{text}");
        assert!(text.contains("S9 disengaged high"), "{text}");
    }
    for file in [
        "qtable-U05.csv",
        "qtable-U07.csv",
        "sweep.csv",
        "summary.json",
    ] {
        let read = |d: &PathBuf| std::fs::read(d.join(file)).unwrap();
        assert!(read(&a) == read(&b), "{file} differs between equal runs");
    }
    let sweep = std::fs::read_to_string(a.join("sweep.csv")).unwrap();
    let mut lines = sweep.lines();
    assert_eq!(
        lines.next(),
        Some(
            "infant,seed,path_from_low,settles_low,climbs_to_mid_low_or_mid,disengaged_levels,q_s0,q_s1,q_s2"
        )
    );
    assert_eq!(lines.count(), 6, "3 seeds × 2 infants");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&a).unwrap().permissions().mode();
        assert_eq!(mode & 0o077, 0, "results directory is {mode:o}");
    }
}

#[test]
fn figures_are_written_as_png_and_svg_for_each_infant() {
    let font_known = std::env::var_os("CONTINGENCY_FONT").is_some()
        || Path::new("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf").exists();
    assert!(
        font_known,
        "the figures need a TrueType font: install fonts-dejavu-core (as .ci/run does) or set CONTINGENCY_FONT"
    );
    let dir = tmp("sim-figures");
    let text = ok(&sim(&dir, &["--seeds", "1"]));
    assert!(text.contains("wrote 11 files"), "{text}");
    for id in ["U05", "U07"] {
        for figure in ["peaks", "qtable"] {
            let png = std::fs::read(dir.join(format!("{figure}-{id}.png"))).unwrap();
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{figure}-{id}.png");
            let svg = std::fs::read_to_string(dir.join(format!("{figure}-{id}.svg"))).unwrap();
            assert!(svg.starts_with("<svg"), "{figure}-{id}.svg");
            assert!(svg.contains(id), "{figure}-{id}.svg names the infant");
        }
    }
}

#[test]
fn a_missing_font_names_the_remedy() {
    let out = common::contingency()
        .args(["sim", "--seeds", "1", "--out"])
        .arg(tmp("sim-nofont"))
        .arg("--profiles")
        .arg(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants"))
        .env("CONTINGENCY_FONT", "/nonexistent/font.ttf")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("CONTINGENCY_FONT"), "{err}");
    assert!(err.contains("--no-plots"), "{err}");
}

#[test]
fn bad_options_fail_clearly() {
    let out = sim(&tmp("sim-bad"), &["--seeds", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--seeds"));
    let out = common::contingency()
        .args(["sim", "--profiles", "/nonexistent/profiles", "--out"])
        .arg(tmp("sim-missing"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/profiles/U05.toml"), "{err}");
}

#[test]
fn the_optimum_by_value_iteration_is_stay_low_for_an_infant_that_does_not_react() {
    // Eq. 3 pays E[peak · 1(peak > θ)] per movement, which falls as θ rises: for an infant
    // whose movements do not answer reward (`none`) the best policy lowers θ to the low
    // level and stays there, from every state.
    let json = ok(&sim(
        &tmp("sim-optimal-none"),
        &[
            "--no-plots",
            "--json",
            "--optimal",
            "--optimal-sessions",
            "2000",
            "--engagement",
            "none",
            "--seeds",
            "10",
        ],
    ));
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    for infant in report["infants"].as_array().unwrap() {
        let o = &infant["optimal"];
        let policy: Vec<&str> = o["policy"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_str().unwrap())
            .collect();
        let expected = ["stay", "down", "down", "down", "down"].repeat(2);
        assert_eq!(policy, expected, "{}", infant["infant"]);
        let v: Vec<f64> = o["v_star"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(v.len(), 10);
        // From mid-low the first segment is already played low: V*(S1) = V*(S0), up to the
        // Monte Carlo noise; above, each level costs a segment at a higher θ.
        assert!((v[0] - v[1]).abs() < 0.01 * v[0], "{v:?}");
        assert!(v[1] > v[2] && v[2] > v[3] && v[3] > v[4], "{v:?}");
        // Far-sighted, as γ = 0.93 makes it: from high the optimum loses only the few
        // segments it takes to come down (a myopic, γ = 0 optimum would value high at a
        // single segment there, a fraction of low's).
        assert!(v[4] > 0.8 * v[0], "{v:?}");
        assert_eq!(o["segments"], 2000 * 20);
        let c = &infant["q_learning_vs_optimal"];
        let share = c["policy_match_share"].as_f64().unwrap();
        let [lo, hi] = [
            c["ci95"][0].as_f64().unwrap(),
            c["ci95"][1].as_f64().unwrap(),
        ];
        assert!(lo <= share && share <= hi && hi - lo > 0.0, "{c}");
        assert_eq!(c["seeds"], 10);
        assert!(c["regret_mean"].as_f64().unwrap() >= -1e-6, "{c}");
    }
}

#[test]
fn the_optimum_is_left_out_unless_asked_for() {
    let json = ok(&sim(
        &tmp("sim-no-optimal"),
        &["--no-plots", "--json", "--seeds", "1"],
    ));
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(report["infants"][0].get("optimal").is_none());
    let out = sim(&tmp("sim-bad-optimal"), &["--optimal-sessions", "5"]);
    assert!(!out.status.success());
}

#[test]
fn evaluation_seeds_are_held_out_and_every_share_has_its_interval() {
    let json = ok(&sim(
        &tmp("sim-eval-seeds"),
        &["--no-plots", "--json", "--eval-seeds", "1001..1010"],
    ));
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(report["seeds"], serde_json::json!([1001, 1010]));
    assert_eq!(report["held_out"], true);
    assert_eq!(
        report["calibration_seeds"],
        serde_json::json!([[1, 20], [1, 600]])
    );
    for infant in report["infants"].as_array().unwrap() {
        let f = &infant["frequencies"];
        assert_eq!(f["seeds"], 10);
        for share in [
            "settles_low",
            "climbs_to_mid_low_or_mid",
            "disengaged_only_high",
            "q_near_paper",
        ] {
            let p = f[share].as_f64().unwrap() / 10.0;
            let (lo, hi) = (
                f["ci95"][share][0].as_f64().unwrap(),
                f["ci95"][share][1].as_f64().unwrap(),
            );
            assert!(
                lo <= p && p <= hi && lo < hi,
                "{share}: {p} not in {lo}..{hi}"
            );
        }
        assert_eq!(f["disengaged_seeds_per_level"].as_array().unwrap().len(), 5);
        // The untrained table's prior already sits in the paper's best-Q range: that check
        // cannot tell a trained table from an untrained one, and the report says so.
        assert_eq!(
            infant["untrained"]["near_paper"], true,
            "{}",
            infant["infant"]
        );
    }
    let calibration = ok(&sim(
        &tmp("sim-eval-calibration"),
        &["--no-plots", "--json", "--seeds", "2"],
    ));
    let report: serde_json::Value = serde_json::from_str(&calibration).unwrap();
    assert_eq!(report["held_out"], false);
    for bad in [
        vec!["--eval-seeds", "9..3"],
        vec!["--eval-seeds", "1..5", "--seeds", "3"],
        vec!["--eval-seeds", "0..20000"],
    ] {
        let out = sim(&tmp("sim-eval-bad"), &bad);
        assert!(!out.status.success(), "{bad:?}");
    }
}
