//! `contingency population`, `plan` and `merge` as a lab planning a study uses them: the
//! population reproduces the profiles, the test's error rate under the null is α within its
//! interval, shards merge into the unsharded run's bytes, and misfit options are refused by
//! name.

mod common;

use common::{contingency, ok, said, tmp};
use std::path::{Path, PathBuf};

fn profiles() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants")
}

fn plan(out: &Path, extra: &[&str]) -> std::process::Output {
    contingency()
        .args(["plan", "--out", out.to_str().unwrap()])
        .args(extra)
        .output()
        .expect("run contingency plan")
}

#[test]
fn the_population_reproduces_the_profiles_and_is_the_built_in_one() {
    let dir = tmp("population");
    let pop = dir.join("pop.toml");
    let json = ok(&contingency()
        .args(["population", "--profiles", profiles().to_str().unwrap()])
        .args(["--out", pop.to_str().unwrap(), "--json"])
        .output()
        .unwrap());
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    let check = report["check"].as_array().unwrap();
    assert_eq!(check.len(), 7, "Table 1's N, mean, sd, quartiles and max");
    for stat in check {
        // The population is fitted to these 8: most of them lie in its central 90 %.
        assert!(stat["inside"].as_u64().unwrap() >= 7, "{stat}");
    }
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&pop).unwrap().permissions().mode();
    assert_eq!(mode & 0o077, 0, "owner-only");
    let built_in = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/population.toml"),
    )
    .unwrap();
    assert_eq!(
        std::fs::read_to_string(&pop).unwrap(),
        built_in,
        "fixtures/population.toml is what `population` writes"
    );
}

#[test]
fn under_the_null_the_rejection_rate_is_alpha_within_its_interval() {
    for (design, outcome) in [("within", "mean_peak"), ("between", "learning_ratio")] {
        let dir = tmp(&format!("plan-null-{design}"));
        let json = ok(&plan(
            &dir,
            &[
                "--policies",
                "fixed-floor,fixed-floor",
                "--design",
                design,
                "--outcome",
                outcome,
                "--n",
                "8,16",
                "--studies",
                "400",
                "--json",
                "--no-plots",
            ],
        ));
        let report: serde_json::Value = serde_json::from_str(&json).unwrap();
        for row in report["rows"].as_array().unwrap() {
            assert_eq!(row["alpha_inside"], true, "{design}: {row}");
            let effect = &row["effect"];
            assert!(
                effect["ci95"][0].as_f64().unwrap() < 0.0
                    && effect["ci95"][1].as_f64().unwrap() > 0.0,
                "{row}"
            );
        }
    }
    // The learned share between infants: Fisher's mid-p holds α where the exact test,
    // conservative by construction, rejects less often than α allows.
    let rates = |test: &str| -> Vec<(f64, bool)> {
        let dir = tmp(&format!("plan-null-{test}"));
        let json = ok(&plan(
            &dir,
            &[
                "--policies",
                "fixed-floor,fixed-floor",
                "--design",
                "between",
                "--outcome",
                "learned_share",
                "--test",
                test,
                "--n",
                "16,32",
                "--studies",
                "400",
                "--json",
                "--no-plots",
            ],
        ));
        let report: serde_json::Value = serde_json::from_str(&json).unwrap();
        report["rows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| (r["power"].as_f64().unwrap(), r["alpha_inside"] == true))
            .collect()
    };
    let (exact, midp) = (rates("fisher"), rates("fisher-midp"));
    for ((e, _), (m, inside)) in exact.iter().zip(&midp) {
        assert!(*inside, "fisher-midp under the null: {m}");
        assert!(e <= m, "exact {e} above mid-p {m}");
    }
    // The table says what the same policy twice is for, not a power missed.
    let dir = tmp("plan-null-table");
    let table = ok(&plan(
        &dir,
        &[
            "--policies",
            "q-eq3,q-eq3",
            "--n",
            "4",
            "--studies",
            "4",
            "--no-plots",
        ],
    ));
    assert!(
        table.contains("the same policy in both arms: the null") && !table.contains("not reached"),
        "{table}"
    );
}

#[test]
fn an_effect_the_model_implies_is_found_and_the_smallest_n_named() {
    let dir = tmp("plan-effect");
    let json = ok(&plan(
        &dir,
        &[
            "--policies",
            "fixed-floor,q-eq3",
            "--outcome",
            "mean_peak",
            "--n",
            "4,8",
            "--studies",
            "60",
            "--json",
        ],
    ));
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(report["test"], "paired-t");
    assert_eq!(report["design"], "within");
    let rows = report["rows"].as_array().unwrap();
    assert!(rows[1]["power"].as_f64().unwrap() >= 0.8, "{rows:?}");
    assert!(
        rows[1]["effect"]["mean"].as_f64().unwrap() > 0.5,
        "harder kicks under the agent"
    );
    assert!(report["n_for_power"].as_u64().unwrap() <= 8);
    for f in ["plan.json", "plan-power.png", "plan-power.svg"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    // The pairing is what a within design buys: the same N between infants (per arm) has
    // far less power, the infants' own differences in the way. A broken pairing would lose it.
    let between = ok(&plan(
        &tmp("plan-between"),
        &[
            "--policies",
            "fixed-floor,q-eq3",
            "--design",
            "between",
            "--outcome",
            "mean_peak",
            "--n",
            "4",
            "--studies",
            "60",
            "--json",
            "--no-plots",
        ],
    ));
    let between: serde_json::Value = serde_json::from_str(&between).unwrap();
    let (within_power, between_power) = (
        rows[0]["power"].as_f64().unwrap(),
        between["rows"][0]["power"].as_f64().unwrap(),
    );
    assert!(
        within_power > between_power + 0.25,
        "within {within_power}, between {between_power}"
    );
    let learned = ok(&plan(
        &tmp("plan-learned"),
        &[
            "--policies",
            "fixed-floor,q-eq3",
            "--outcome",
            "learned_share",
            "--n",
            "8",
            "--studies",
            "20",
            "--json",
            "--no-plots",
        ],
    ));
    assert!(learned.contains("\"test\": \"mcnemar\""), "{learned}");
}

#[test]
fn four_shards_merge_into_the_unsharded_run_byte_for_byte() {
    let args = [
        "--policies",
        "fixed-floor,first-visit",
        "--n",
        "6,10",
        "--studies",
        "30",
    ];
    let whole = tmp("plan-whole");
    ok(&plan(&whole, &args));
    let shards = tmp("plan-shards");
    for k in 0..4 {
        ok(&plan(
            &shards,
            &[&args[..], &["--shard", &format!("{k}/4"), "--threads", "1"]].concat(),
        ));
    }
    let merged = tmp("plan-merged");
    common::merge(&shards, &merged);
    for f in ["plan.json", "plan-power.png", "plan-power.svg"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
            "{f}"
        );
    }
    // A shard missing, or one of another run, is refused by name.
    std::fs::remove_file(shards.join("plan-shard-2-of-4.json")).unwrap();
    let out = contingency()
        .args([
            "merge",
            shards.to_str().unwrap(),
            "--out",
            tmp("plan-m2").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        !out.status.success() && said(&out).contains("shards 2 of 4 are missing"),
        "{}",
        said(&out)
    );
    ok(&plan(
        &shards,
        &[&args[..], &["--shard", "2/4", "--seed", "2"]].concat(),
    ));
    let out = contingency()
        .args([
            "merge",
            shards.to_str().unwrap(),
            "--out",
            tmp("plan-m3").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        !out.status.success() && said(&out).contains("different runs"),
        "{}",
        said(&out)
    );
}

#[test]
fn a_test_that_does_not_fit_the_design_or_outcome_is_refused_by_name() {
    let dir = tmp("plan-refused");
    for (extra, want) in [
        (
            &["--test", "welch"][..],
            "--test welch does not fit the within design; paired-t does",
        ),
        (
            &["--outcome", "learned_share", "--test", "paired-t"][..],
            "--test paired-t does not fit the outcome",
        ),
        (
            &["--policies", "fixed-floor,optimal"][..],
            "--policies optimal",
        ),
        (&["--policies", "q-eq3"][..], "a plan compares two"),
        (&["--shard", "4/4"][..], "not K/N"),
    ] {
        let out = plan(&dir, extra);
        assert!(
            !out.status.success() && said(&out).contains(want),
            "{extra:?}: {}",
            said(&out)
        );
    }
}

/// Every file in `a` is in `b` with the same bytes, and the other way round.
fn same_files(a: &Path, b: &Path) {
    let names = |d: &Path| {
        let mut v: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names(a), names(b));
    for name in names(a) {
        assert_eq!(
            std::fs::read(a.join(&name)).unwrap(),
            std::fs::read(b.join(&name)).unwrap(),
            "{name:?}"
        );
    }
}

#[test]
fn study_and_sim_shards_merge_into_the_unsharded_runs_byte_for_byte() {
    let profiles = profiles();
    let profiles = profiles.to_str().unwrap();
    let study = [
        "study",
        "--profiles",
        profiles,
        "--seeds",
        "12",
        "--policies",
        "fixed-floor,q-eq3,first-visit,optimal",
        "--optimal-sessions",
        "200",
    ];
    let sim = [
        "sim",
        "--profiles",
        profiles,
        "--seeds",
        "9",
        "--optimal",
        "--optimal-sessions",
        "200",
    ];
    for (name, args) in [("study", &study[..]), ("sim", &sim[..])] {
        let whole = tmp(&format!("{name}-whole"));
        ok(&contingency()
            .args(args)
            .arg("--out")
            .arg(&whole)
            .output()
            .unwrap());
        let shards = tmp(&format!("{name}-shards"));
        for k in 0..3 {
            ok(&contingency()
                .args(args)
                .args(["--shard", &format!("{k}/3"), "--out"])
                .arg(&shards)
                .output()
                .unwrap());
        }
        let merged = tmp(&format!("{name}-merged"));
        common::merge(&shards, &merged);
        same_files(&whole, &merged);
    }
}

/// A shard's text with its first result's `effect` written as `value`.
fn first_effect_as(text: &str, value: &str) -> String {
    let at = text.find("\"effect\":").unwrap() + "\"effect\":".len();
    let end = at + text[at..].find('}').unwrap();
    format!("{}{value}{}", &text[..at], &text[end..])
}

/// A shard's text with its `sha256` made again over the rest, as `merge` computes it: the
/// JSON of everything before the digests.
fn resealed(text: &str) -> String {
    use sha2::Digest;
    let body = &text[..text.find(",\"spec_sha256\"").unwrap()];
    let digest = format!("{:x}", sha2::Sha256::digest(format!("{body}}}").as_bytes()));
    let spec_digest = &text[text.find("\"spec_sha256\":").unwrap()..];
    let spec_digest = &spec_digest[..spec_digest.find(',').unwrap()];
    format!("{body},{spec_digest},\"sha256\":\"{digest}\"}}\n")
}

#[test]
fn a_shard_file_cut_short_or_edited_is_refused_naming_it() {
    let shards = tmp("plan-hostile");
    let args = [
        "--policies",
        "fixed-floor,fixed-floor",
        "--n",
        "4",
        "--studies",
        "6",
        "--no-plots",
    ];
    for k in 0..2 {
        ok(&plan(
            &shards,
            &[&args[..], &["--shard", &format!("{k}/2")]].concat(),
        ));
    }
    let file = shards.join("plan-shard-1-of-2.json");
    let text = std::fs::read_to_string(&file).unwrap();
    for (bad, want) in [
        (text[..text.len() / 2].to_owned(), "is not a shard"),
        (text.replace("\"k\":1", "\"k\":7"), "is not a shard"),
        // A result edited (2.02 → 2.52 in the review): the digest of the whole disagrees.
        (
            first_effect_as(&text, "2.52"),
            "its results are not what the shard wrote",
        ),
        (
            text.replace("\"study\":1,", "\"study\":2,"),
            "its results are not what the shard wrote",
        ),
        // The parameters edited, and the digest of the whole made again to match.
        (
            resealed(&text.replace("\"studies\":6", "\"studies\":7")),
            "the run's parameters are not what the shard wrote",
        ),
        (
            text[..text.find(",\"spec_sha256\"").unwrap()].to_owned() + "}",
            "carries no digest",
        ),
    ] {
        std::fs::write(&file, bad).unwrap();
        let out = contingency()
            .arg("merge")
            .arg(&shards)
            .arg("--out")
            .arg(tmp("plan-hostile-out"))
            .output()
            .unwrap();
        assert!(
            !out.status.success()
                && said(&out).contains(want)
                && said(&out).contains("plan-shard-1-of-2.json"),
            "{}",
            said(&out)
        );
    }
}
