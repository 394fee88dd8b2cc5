//! `contingency calibrate`: simulation-based calibration of `infer` as a command, on the
//! segment-level simulated infant and on records `contingency run` makes; its shards merge
//! into the unsharded run byte for byte; a prior that reaches profiles `run` refuses, and
//! options out of range, are refused by name.

mod common;

use common::{contingency, ok, said, tmp};
use std::path::Path;

fn calibrate(out: &Path, extra: &[&str]) -> std::process::Output {
    contingency()
        .arg("calibrate")
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

const MODEL: [&str; 8] = [
    "--source",
    "model",
    "--datasets",
    "4",
    "--particles",
    "100",
    "--prior",
    "vigour_gain=uniform:0:2",
];

#[test]
fn shards_merge_into_the_unsharded_calibration_byte_for_byte() {
    let dir = tmp("calibrate-shards");
    let whole = dir.join("whole");
    let json: serde_json::Value =
        serde_json::from_str(&ok(&calibrate(&whole, &[&MODEL[..], &["--json"]].concat()))).unwrap();
    // Every estimated parameter is reported, with the prior given.
    let summary = &json["summary"];
    for name in ["base_rate", "peak_shape_step", "vigour_gain", "patience"] {
        let s = &summary[name];
        let coverage = s["coverage90"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&coverage), "{name}: {s}");
        assert!(s["rank_chi2"].as_f64().unwrap() >= 0.0, "{name}: {s}");
        assert!(
            s["coverage90_ci95"][0].as_f64().unwrap() <= coverage,
            "{name}: {s}"
        );
    }
    let vigour = json["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "vigour_gain")
        .unwrap();
    assert_eq!(vigour["prior"]["hi"], 2.0);
    let rows = std::fs::read_to_string(whole.join("calibrate.csv")).unwrap();
    assert_eq!(rows.lines().count(), 1 + 4 * 8, "{rows}");
    let parts = dir.join("parts");
    for k in ["0/2", "1/2"] {
        let said = ok(&calibrate(&parts, &[&MODEL[..], &["--shard", k]].concat()));
        assert!(said.contains("calibrate-shard-"), "{said}");
    }
    let merged = dir.join("merged");
    let out = contingency()
        .arg("merge")
        .arg(&parts)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap();
    ok(&out);
    for file in ["calibrate.json", "calibrate.csv"] {
        assert_eq!(
            std::fs::read(whole.join(file)).unwrap(),
            std::fs::read(merged.join(file)).unwrap(),
            "{file}"
        );
    }
}

#[test]
fn sessions_recorded_by_run_are_inferred_and_their_records_removed() {
    let dir = tmp("calibrate-run");
    let config = dir.join("short.toml");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        &config,
        "[phases]\nbaseline_s = 20.0\ndemonstration_kicks = 1\nsegments = 3\nsegment_s = 10.0\n\
         extinction_s = 10.0\n",
    )
    .unwrap();
    let out = dir.join("out");
    let table = ok(&calibrate(
        &out,
        &[
            "--datasets",
            "2",
            "--particles",
            "100",
            "--speed",
            "10",
            "--config",
            config.to_str().unwrap(),
        ],
    ));
    assert!(
        table.contains("records of `run` on the hardware simulator at 10×"),
        "{table}"
    );
    assert!(table.contains("patience"), "{table}");
    let rows = std::fs::read_to_string(out.join("calibrate.csv")).unwrap();
    assert_eq!(rows.lines().count(), 1 + 2 * 8, "{rows}");
    // The records went once inferred; θ*'s profiles stay beside the results.
    let left: Vec<String> = std::fs::read_dir(out.join("records"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(left.iter().all(|name| name.ends_with(".toml")), "{left:?}");
    assert_eq!(left.len(), 2, "{left:?}");
}

#[test]
fn a_prior_that_reaches_profiles_run_refuses_and_options_out_of_range_are_named() {
    let dir = tmp("calibrate-refusals");
    let out = calibrate(
        &dir.join("heavy"),
        &[
            "--datasets",
            "1",
            "--prior",
            "peak_shape_step=uniform:-1.5:-1.4",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    let text = said(&out);
    assert!(
        text.contains("dataset 0") && text.contains("peak_shape_step = -1.4"),
        "{text}"
    );
    assert!(text.contains("narrow the prior"), "{text}");
    for (args, expected) in [
        (vec!["--datasets", "0"], "--datasets 0"),
        (vec!["--sessions", "21"], "--sessions 21"),
        (vec!["--speed", "100"], "--speed 100"),
        (vec!["--particles", "10"], "--particles 10"),
        (
            vec!["--prior", "rest_s=uniform:1:10"],
            "rest_s: not estimated here",
        ),
    ] {
        let out = calibrate(&dir.join("bad"), &args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(said(&out).contains(expected), "{args:?}: {}", said(&out));
    }
}
