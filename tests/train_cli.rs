//! `contingency train` as a user runs it.

mod common;

use std::path::PathBuf;
use std::process::Output;

fn train(out: &PathBuf, extra: &[&str]) -> Output {
    let profile = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants/U05.toml");
    train_profile(&profile, out, extra)
}

#[test]
fn the_same_seed_writes_the_same_table_byte_for_byte() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let (a, b, c) = (
        dir.join("train-a"),
        dir.join("train-b"),
        dir.join("train-c"),
    );
    for (d, seed) in [(&a, "4"), (&b, "4"), (&c, "5")] {
        let out = train(d, &["--seed", seed, "--episodes", "80"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let read = |d: &PathBuf| std::fs::read(d.join("qtable.csv")).unwrap();
    assert_eq!(read(&a), read(&b));
    assert_ne!(read(&a), read(&c));
    let text = String::from_utf8(read(&a)).unwrap();
    assert!(
        text.starts_with("state,disengaged,level,threshold,up,stay,down,visits\nS0,false,0,3.41,")
    );
    assert_eq!(text.lines().count(), 11);
}

#[test]
fn json_lists_the_states_in_order_with_zero_for_impossible_moves() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("train-json");
    let out = train(&dir, &["--json", "--seed", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let states = v["states"].as_array().unwrap();
    assert_eq!(states.len(), 10);
    for (i, s) in states.iter().enumerate() {
        assert_eq!(s["state"], format!("S{i}"));
        assert_eq!(s["disengaged"], i >= 5);
        assert_eq!(s["level"], i % 5);
    }
    for low in [0, 5] {
        assert_eq!(states[low]["down"], 0.0);
    }
    for high in [4, 9] {
        assert_eq!(states[high]["up"], 0.0);
    }
    let policy = v["policy"].as_array().unwrap();
    assert_eq!(policy.len(), 10);
    assert_ne!(policy[0], "down");
    assert_ne!(policy[4], "up");
    assert!(states[0]["visits"].as_u64().unwrap() > 0);
}

#[test]
fn a_missing_profile_or_bad_option_fails_clearly() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("train-bad");
    std::fs::create_dir_all(&dir).unwrap();
    let out = common::contingency()
        .args([
            "train",
            "--profile",
            "/nonexistent.toml",
            "--out",
            dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read profile /nonexistent.toml"));
    let out = train(&dir, &["--start-level", "7"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("--start-level = 7 is not a level"));
    let out = train(&dir, &["--engagement", "bored"]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("invalid value 'bored' for '--engagement")
    );
}

#[test]
fn a_profile_whose_distribution_cannot_exist_is_refused_by_key_not_a_panic() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("train-bad-params");
    std::fs::create_dir_all(&dir).unwrap();
    let good = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants/U05.toml"),
    )
    .unwrap();
    let line = good
        .lines()
        .find(|l| l.starts_with("params = "))
        .expect("U05 has distribution.params");
    let profile = dir.join("bad.toml");
    std::fs::write(&profile, good.replacen(line, "params = [-0.66, 2.17]", 1)).unwrap();
    let out = common::contingency()
        .args(["train", "--profile", profile.to_str().unwrap(), "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("distribution.params[0] = -0.66"),
        "{stderr}"
    );
    assert!(!dir.join("qtable.csv").exists());
}

/// Trains `profile` with `extra` options into `dir`.
fn train_profile(profile: &std::path::Path, dir: &PathBuf, extra: &[&str]) -> Output {
    std::fs::create_dir_all(dir).unwrap();
    common::contingency()
        .args(["train", "--profile", profile.to_str().unwrap(), "--out"])
        .arg(dir)
        .args(extra)
        .output()
        .expect("run contingency")
}

/// Trains `profile` with `extra` options into `dir`; the table written.
fn table_of(profile: &std::path::Path, dir: &PathBuf, extra: &[&str]) -> Vec<u8> {
    common::ok(&train_profile(profile, dir, extra));
    std::fs::read(dir.join("qtable.csv")).unwrap()
}

#[test]
fn engagement_parameters_are_options_and_profile_fields_and_bad_ones_are_named() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("train-engagement");
    let u07 = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants/U07.toml");
    let plain = table_of(&u07, &dir.join("plain"), &[]);
    // The calibrated value given explicitly changes nothing; another value does.
    assert_eq!(
        table_of(&u07, &dir.join("same"), &["--vigour-gain", "0.6"]),
        plain
    );
    let flat = table_of(&u07, &dir.join("flat"), &["--vigour-gain", "0"]);
    assert_ne!(flat, plain);
    // The same parameter as the profile's own field, then overridden from the command line.
    let text = std::fs::read_to_string(&u07).unwrap();
    let own = dir.join("U07-flat.toml");
    std::fs::write(&own, format!("{text}\n[engagement]\nvigour_gain = 0.0\n")).unwrap();
    assert_eq!(table_of(&own, &dir.join("own"), &[]), flat);
    assert_eq!(
        table_of(&own, &dir.join("over"), &["--vigour-gain", "0.6"]),
        plain
    );
    for (extra, says) in [
        (&["--patience", "0"][..], "--patience = 0"),
        (&["--vigour-rate", "1.5"][..], "--vigour-rate = 1.5"),
    ] {
        let out = train(&dir.join("bad"), extra);
        assert_eq!(out.status.code(), Some(2));
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(says),
            "{extra:?}"
        );
    }
    for (field, says) in [
        ("rest_s = -1.0", "engagement.rest_s = -1.0"),
        ("patients = 3", "patients"),
    ] {
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, format!("{text}\n[engagement]\n{field}\n")).unwrap();
        let out = train_profile(&bad, &dir.join("bad"), &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.code() == Some(2) && stderr.contains(says),
            "{stderr}"
        );
    }
}

#[test]
fn an_out_directory_that_does_not_exist_is_made_owner_only() {
    use std::os::unix::fs::PermissionsExt;
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("train-new/infant");
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
    let out = train(&dir, &["--episodes", "20"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.join("qtable.csv").is_file());
    let mode = std::fs::metadata(&dir).unwrap().permissions().mode();
    assert_eq!(mode & 0o777, 0o700, "{mode:o}");
}
