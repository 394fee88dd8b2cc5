//! `contingency infer` on the whole path: sessions recorded by `contingency run` on the
//! built-in simulator (through the drivers and the detector) with a profile whose
//! `[engagement]` sets known values, inferred back; the files it writes; the records it
//! refuses; `study --model` on its posterior.

mod common;

use common::{contingency, ok, said, tmp};
use std::path::{Path, PathBuf};

/// U05's profile with `vigour_gain` and `rate_gain` set.
fn profile(dir: &Path, vigour_gain: f64) -> PathBuf {
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants/U05.toml"),
    )
    .unwrap();
    let path = dir.join(format!("U05-{vigour_gain}.toml"));
    let text = format!("{base}\n[engagement]\nvigour_gain = {vigour_gain}\nrate_gain = 1.0\n");
    std::fs::write(&path, text).unwrap();
    path
}

/// Records three full sessions (12 × 40 s contingency) at 20× with `profile`, in parallel.
fn record(dir: &Path, profile: &Path, name: &str) -> Vec<PathBuf> {
    let runs: Vec<(PathBuf, std::process::Child)> = (1..=3)
        .map(|seed| {
            let out = dir.join(format!("{name}-{seed}"));
            let child = contingency()
                .args([
                    "run",
                    "--quiet",
                    "--speed",
                    "20",
                    "--seed",
                    &seed.to_string(),
                ])
                .arg("--profile")
                .arg(profile)
                .arg("--out")
                .arg(&out)
                .stdout(std::process::Stdio::null())
                .spawn()
                .unwrap();
            (out, child)
        })
        .collect();
    runs.into_iter()
        .map(|(out, mut child)| {
            let status = child.wait().unwrap();
            assert!(
                status.success() || status.code() == Some(3),
                "{}: {status}",
                out.display()
            );
            out
        })
        .collect()
}

fn infer(sessions: &[PathBuf], out: &Path) -> serde_json::Value {
    let output = contingency()
        .arg("infer")
        .args(sessions)
        .arg("--out")
        .arg(out)
        .arg("--json")
        .output()
        .unwrap();
    serde_json::from_str(&ok(&output)).unwrap()
}

fn interval(json: &serde_json::Value, name: &str) -> (f64, f64, f64) {
    let p = &json["parameters"][name];
    (
        p["median"].as_f64().unwrap(),
        p["ci90"][0].as_f64().unwrap(),
        p["ci90"][1].as_f64().unwrap(),
    )
}

#[test]
fn the_vigour_gain_a_profile_sets_is_inferred_back_from_recorded_sessions() {
    let dir = tmp("infer-whole-path");
    let (low, high) = (0.2, 1.5);
    let low_sessions = record(&dir, &profile(&dir, low), "low");
    let high_sessions = record(&dir, &profile(&dir, high), "high");
    let low_json = infer(&low_sessions, &dir.join("post-low"));
    let high_json = infer(&high_sessions, &dir.join("post-high"));
    for (json, truth) in [(&low_json, low), (&high_json, high)] {
        let (median, lo, hi) = interval(json, "vigour_gain");
        assert!(
            lo <= truth && truth <= hi,
            "{truth} outside [{lo}, {hi}] (median {median})"
        );
        let (_, lo, hi) = interval(json, "rate_gain");
        assert!(lo <= 1.0 && 1.0 <= hi, "rate gain 1.0 outside [{lo}, {hi}]");
        assert_eq!(json["infant"], "U05");
        assert_eq!(json["sessions"].as_array().unwrap().len(), 3);
        assert_eq!(json["draws"], 1000);
        for key in [
            "baseline_rate",
            "learning_ratio",
            "peak_q50",
            "success_share_0",
        ] {
            // The model reproduces what it was recorded with: no summary lies in the
            // predictive distribution's extreme percent (a wrong schedule or phase layout in
            // the check puts the rates there).
            let check = &json["ppc"][key];
            let p = check["p"].as_f64().unwrap();
            assert!((0.01..=0.99).contains(&p), "{key}: {check}");
        }
    }
    let (low_median, _, _) = interval(&low_json, "vigour_gain");
    let (high_median, _, _) = interval(&high_json, "vigour_gain");
    assert!(low_median < high_median, "{low_median} vs {high_median}");
    // The draws: a header of the parameters' names, one row per draw, owner-only.
    let csv = std::fs::read_to_string(dir.join("post-high/posterior.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert!(
        header.contains(&"vigour_gain") && header.contains(&"base_rate"),
        "{header:?}"
    );
    assert_eq!(lines.count(), 1000);
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(dir.join("post-high/posterior.csv"))
        .unwrap()
        .permissions()
        .mode();
    assert_eq!(mode & 0o077, 0, "owner-only");
    study_runs_from(&dir.join("post-high"), &dir);
    another_infant_is_refused(&low_sessions[0]);
}

/// The study runs U05's sessions from the posterior in `model`, and says so.
fn study_runs_from(model: &Path, dir: &Path) {
    let out = contingency()
        .args([
            "study",
            "--seeds",
            "10",
            "--no-plots",
            "--json",
            "--policies",
            "fixed-floor,staircase",
        ])
        .arg("--profiles")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants"))
        .arg("--model")
        .arg(model)
        .arg("--out")
        .arg(dir.join("study"))
        .arg("--sessions-csv")
        .arg(dir.join("sessions.csv"))
        .output()
        .unwrap();
    let report: serde_json::Value = serde_json::from_str(&ok(&out)).unwrap();
    assert_eq!(report["models"][0]["infant"], "U05");
    let sessions = std::fs::read_to_string(dir.join("sessions.csv")).unwrap();
    let u05: Vec<&str> = sessions.lines().filter(|l| l.starts_with("U05,")).collect();
    assert_eq!(u05.len(), 2 * 10);
    assert!(
        u05.iter()
            .all(|l| l.split(',').nth(3).is_some_and(|d| !d.is_empty())),
        "a draw per session"
    );
}

/// A record of another infant beside `session` is refused, by name.
fn another_infant_is_refused(session: &Path) {
    let other = tmp("infer-other-infant");
    let mut args = vec!["run", "--quiet", "--profile"];
    let u07 = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants/U07.toml");
    args.push(u07.to_str().unwrap());
    args.extend(common::SHORT_SESSION);
    let run = contingency()
        .args(&args)
        .arg("--out")
        .arg(other.join("s"))
        .output()
        .unwrap();
    assert!(
        run.status.code().is_some_and(|c| c == 0 || c == 3),
        "{}",
        said(&run)
    );
    let mixed = contingency()
        .arg("infer")
        .arg(session)
        .arg(other.join("s"))
        .arg("--out")
        .arg(other.join("post"))
        .output()
        .unwrap();
    assert_eq!(mixed.status.code(), Some(2));
    let text = said(&mixed);
    assert!(text.contains("infant U07, not U05"), "{text}");
}

#[test]
fn options_that_make_no_sense_are_refused_by_name() {
    let dir = tmp("infer-bad-options");
    for (args, expected) in [
        (vec!["--params", "vigour"], "`vigour` is not a parameter"),
        (vec!["--prior", "vigour_gain=uniform:2:1"], "LO < HI"),
        (
            vec!["--prior", "vigour_gain=normal:0:1"],
            "neither uniform nor log-uniform",
        ),
        (
            vec!["--prior", "rate_memory_s=log-uniform:0:10"],
            "not above 0",
        ),
        (vec!["--particles", "10"], "--particles 10"),
    ] {
        let out = contingency()
            .arg("infer")
            .arg(dir.join("nowhere"))
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let text = said(&out);
        assert!(text.contains(expected), "{args:?}: {text}");
    }
}

/// A short session on the simulator into `record`, of `segments` 3 s segments.
fn short_record(record: &Path, segments: &str) {
    let out = contingency()
        .args(["run", "--quiet", "--baseline-s", "2", "--segment-s", "3"])
        .args([
            "--extinction-s",
            "1",
            "--speed",
            "10",
            "--segments",
            segments,
        ])
        .arg("--out")
        .arg(record)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", said(&out));
}

/// `contingency infer RECORDS… EXTRA…` into `out`, refused: what it said.
fn refused(records: &[&Path], extra: &[&str], out: &Path) -> String {
    let run = contingency()
        .arg("infer")
        .args(records)
        .args(extra)
        .args(["--particles", "100", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2), "{}", said(&run));
    assert!(!out.exists(), "a refused infer wrote {}", out.display());
    said(&run)
}

#[test]
fn a_record_twice_one_that_rewarded_nothing_and_priors_never_used_are_refused() {
    let dir = tmp("infer-refusals");
    let record = dir.join("session");
    short_record(&record, "2");
    // The same record under two paths is one session, not two.
    let copy = dir.join("copy");
    std::fs::create_dir_all(&copy).unwrap();
    for entry in std::fs::read_dir(&record).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), copy.join(entry.file_name())).unwrap();
    }
    let out = dir.join("out");
    let text = refused(&[&record, &record], &[], &out);
    assert!(text.contains("each session counts once"), "{text}");
    let text = refused(&[&record, &copy], &[], &out);
    assert!(text.contains("is the record"), "{text}");
    // A protocol of no segment: its contingency phase began and ended at once.
    let none = dir.join("no-segments");
    short_record(&none, "0");
    let text = refused(&[&none], &[], &out);
    assert!(text.contains("has no contingency phase"), "{text}");
    // A prior for a parameter not estimated would be ignored; two for one, one of them.
    let text = refused(&[&record], &["--prior", "rest_s=uniform:0:10"], &out);
    assert!(text.contains("rest_s: not estimated here"), "{text}");
    let twice = [
        "--prior",
        "patience=uniform:2:50",
        "--prior",
        "patience=uniform:3:40",
    ];
    let text = refused(&[&record], &twice, &out);
    assert!(text.contains("a second prior for patience"), "{text}");
}

/// A prior inside the default's range for each parameter docs/inference.md's table names.
fn prior_for(name: &str) -> Option<&'static str> {
    Some(match name {
        "base_rate" => "log-uniform:5:50",
        "peak_shape_step" | "peak_scale_step" | "hard_shape_step" | "hard_scale_step" => {
            "uniform:-1:1"
        }
        "hard_share" => "uniform:0:0.5",
        "vigour_gain" | "rate_gain" => "uniform:0:2",
        "vigour_rate" | "rate_step" => "log-uniform:0.02:0.4",
        "rate_memory_s" => "log-uniform:20:500",
        "patience" => "uniform:5:60",
        "give_up_factor" => "uniform:0:0.4",
        "rest_s" => "log-uniform:10:300",
        _ => return None,
    })
}

/// The parameter names in the first column of docs/inference.md's table of priors.
fn documented_parameters() -> Vec<String> {
    let docs =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/inference.md"))
            .unwrap();
    let table = docs
        .split("## What is estimated")
        .nth(1)
        .and_then(|rest| rest.split("\n\n").find(|block| block.starts_with("| name")))
        .expect("the table of priors");
    table
        .lines()
        .skip(2)
        .flat_map(|row| {
            let first = row.split('|').nth(1).unwrap_or_default();
            first
                .split('`')
                .skip(1)
                .step_by(2)
                .map(str::to_owned)
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn every_parameter_the_docs_list_takes_a_prior() {
    // All of them at once, on a profile with a hard group (U07) and every engagement
    // parameter estimated: each prior is the one infer.json reports.
    let names = documented_parameters();
    assert!(names.len() >= 14, "{names:?}");
    let dir = tmp("infer-every-prior");
    let record = dir.join("session");
    short_record(&record, "2");
    let mut run = contingency();
    run.arg("infer").arg(&record);
    run.arg("--profile")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants/U07.toml"));
    run.args([
        "--params",
        "vigour_gain,vigour_rate,rate_gain,rate_step,rate_memory_s,patience,give_up_factor,rest_s",
        "--particles",
        "100",
        "--json",
    ]);
    for name in &names {
        let prior = prior_for(name).unwrap_or_else(|| panic!("no test prior for `{name}`"));
        run.args(["--prior", &format!("{name}={prior}")]);
    }
    let out = run.arg("--out").arg(dir.join("post")).output().unwrap();
    let json: serde_json::Value = serde_json::from_str(&ok(&out)).unwrap();
    for name in &names {
        let reported = &json["parameters"][name.as_str()]["prior"];
        let [kind, lo, hi]: [&str; 3] = prior_for(name)
            .unwrap()
            .splitn(3, ':')
            .collect::<Vec<_>>()
            .try_into()
            .unwrap();
        assert_eq!(reported["kind"], kind, "{name}: {reported}");
        assert_eq!(reported["lo"].as_f64(), lo.parse().ok(), "{name}");
        assert_eq!(reported["hi"].as_f64(), hi.parse().ok(), "{name}");
    }
}
