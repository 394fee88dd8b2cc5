//! Hostile values on every command: each exits non-zero with the field named, never panics,
//! aborts or hangs, and writes nothing. One row per case of the integrity review.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("hostile")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `program args`, killed if it runs past a minute (a hang is one of the defects).
fn output(program: &str, args: &[String]) -> Output {
    let mut child = Command::new(program)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("{args:?} hangs");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// A case: the command, what its error must name, and paths it must not have written.
struct Case {
    program: &'static str,
    args: Vec<String>,
    names: String,
    unwritten: Vec<PathBuf>,
}

fn check(case: &Case) {
    let out = output(case.program, &case.args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let what = format!("{:?}", case.args);
    assert!(!out.status.success(), "{what} succeeded");
    assert!(
        out.status.code().is_some(),
        "{what} died of a signal: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{what} panicked: {stderr}");
    assert!(
        stderr.contains(&case.names),
        "{what}: {stderr} lacks {:?}",
        case.names
    );
    for path in &case.unwritten {
        assert!(!path.exists(), "{what} wrote {}", path.display());
    }
}

const CONTINGENCY: &str = env!("CARGO_BIN_EXE_contingency");

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|a| (*a).to_owned()).collect()
}

fn case(args: &[&str], names: &str, unwritten: Vec<PathBuf>) -> Case {
    Case {
        program: CONTINGENCY,
        args: strings(args),
        names: names.to_owned(),
        unwritten,
    }
}

/// U05's profile with `from` replaced by `to`, written to `dir/name`.
fn spoiled_profile(dir: &Path, name: &str, from: &str, to: &str) -> PathBuf {
    let good = std::fs::read_to_string(fixtures().join("infants/U05.toml")).unwrap();
    let line = good
        .lines()
        .find(|l| l.starts_with(from))
        .unwrap_or_else(|| panic!("U05 has no line {from}"));
    let path = dir.join(name);
    std::fs::write(&path, good.replacen(line, to, 1)).unwrap();
    path
}

#[test]
fn training_options_outside_their_ranges_are_refused_by_name() {
    let dir = tmp("train");
    let profile = fixtures().join("infants/U05.toml");
    let profile = profile.to_str().unwrap();
    let out = dir.to_str().unwrap();
    let table = vec![dir.join("qtable.csv")];
    for (option, value) in [
        ("--epsilon", "NaN"),
        ("--alpha", "NaN"),
        ("--alpha", "inf"),
        ("--alpha", "1.5"),
        ("--alpha", "-1"),
        ("--gamma", "1"),
        ("--gamma", "NaN"),
        ("--gamma", "-0.5"),
        ("--optimism", "inf"),
        ("--optimism", "-1"),
        ("--epsilon-decay", "0"),
    ] {
        let args = ["train", "--profile", profile, "--out", out, option, value];
        check(&case(&args, option, table.clone()));
    }
    let args = [
        "train",
        "--profile",
        profile,
        "--out",
        out,
        "--episodes",
        "100000",
        "--steps",
        "100",
    ];
    check(&case(&args, "--episodes × --steps", table.clone()));
    let sim_out = dir.join("sim");
    let args = [
        "sim",
        "--seeds",
        "4294967295",
        "--out",
        sim_out.to_str().unwrap(),
    ];
    check(&case(&args, "--seeds", vec![sim_out.clone()]));
}

#[test]
fn a_profile_no_distribution_can_have_is_refused_by_every_command_that_loads_it() {
    let dir = tmp("profile");
    let bad = spoiled_profile(&dir, "U05.toml", "params = ", "params = [-0.66, 2.17]");
    let b = bad.to_str().unwrap();
    // sim reads U05 and U07 from a directory.
    std::fs::copy(fixtures().join("infants/U07.toml"), dir.join("U07.toml")).unwrap();
    let names = "distribution.params[0] = -0.66";
    let (record, replayed) = (dir.join("run"), dir.join("replay"));
    let fixture_capture = fixtures().join("sessions/format1-U07/imu.pcapng");
    let cases = [
        case(
            &["train", "--profile", b, "--out", dir.to_str().unwrap()],
            names,
            vec![dir.join("qtable.csv")],
        ),
        case(
            &[
                "sim",
                "--profiles",
                dir.to_str().unwrap(),
                "--out",
                dir.join("sim").to_str().unwrap(),
            ],
            names,
            vec![dir.join("sim")],
        ),
        case(
            &["run", "--profile", b, "--out", record.to_str().unwrap()],
            names,
            vec![record.clone()],
        ),
        case(
            &[
                "replay",
                fixture_capture.to_str().unwrap(),
                "--profile",
                b,
                "--out",
                replayed.to_str().unwrap(),
            ],
            names,
            vec![replayed.clone()],
        ),
    ];
    for c in &cases {
        check(c);
    }
    for (from, to, names) in [
        (
            "movements_per_segment = ",
            "movements_per_segment = 1e308",
            "movements_per_segment = 1e308",
        ),
        ("floor = ", "floor = nan", "distribution.floor = NaN"),
        (
            "params = ",
            "params = [0.66, 2.17, 9.0]",
            "3 values where 2 belong",
        ),
        (
            "values = ",
            "values = [3.41, 4.97, 7.88, 12.21, 20.87, 30.0]",
            "6 values where 5 belong",
        ),
    ] {
        let bad = spoiled_profile(&dir, "spoiled.toml", from, to);
        let args = [
            "train",
            "--profile",
            bad.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ];
        check(&case(&args, names, vec![dir.join("qtable.csv")]));
        let args = [
            "run",
            "--profile",
            bad.to_str().unwrap(),
            "--out",
            record.to_str().unwrap(),
        ];
        check(&case(&args, names, vec![record.clone()]));
    }
}

#[test]
fn fit_refuses_what_train_would_and_never_samples_without_bound() {
    let dir = tmp("fit");
    let profile = dir.join("p.toml");
    let p = profile.to_str().unwrap();
    let summary = |s: &'static str| vec!["fit", "--infant", "U99", "--out", p, "--summary", s];
    for (s, names) in [
        (
            "1e308,5.95,4.2,3.1,3.6,4.38,6.44,38.11",
            "--summary N = 1e308",
        ),
        (
            "1e8,5.95,4.2,3.1,3.6,4.38,6.44,38.11",
            "--summary N = 100000000.0",
        ),
        ("NaN,5.95,4.2,3.1,3.6,4.38,6.44,38.11", "--summary N = NaN"),
        ("0,5.95,4.2,3.1,3.6,4.38,6.44,38.11", "--summary N = 0.0"),
        ("-5,5.95,4.2,3.1,3.6,4.38,6.44,38.11", "--summary N = -5.0"),
        ("1.5,5.95,4.2,3.1,3.6,4.38,6.44,38.11", "--summary N = 1.5"),
        (
            "311,NaN,4.2,3.1,3.6,4.38,6.44,38.11",
            "--summary.mean = NaN",
        ),
        ("311,5.95,inf,3.1,3.6,4.38,6.44,38.11", "--summary.sd = inf"),
        ("311,5.95,0,3.1,3.6,4.38,6.44,38.11", "--summary.sd = 0.0"),
        (
            "311,5.95,-4.2,3.1,3.6,4.38,6.44,38.11",
            "--summary.sd = -4.2",
        ),
        (
            "311,5.95,4.2,3.1,3.6,4.38,6.44,5.0",
            "Q1 ≤ median ≤ Q3 ≤ max",
        ),
    ] {
        check(&case(&summary(s), names, vec![profile.clone()]));
    }
    let args = [
        "fit",
        "--infant",
        "U99",
        "--out",
        p,
        "--summary",
        "311,5.95,4.2,3.1,3.6,4.38,6.44,38.11",
        "--thresholds",
        "5,4,3,2,1",
    ];
    check(&case(&args, "--thresholds", vec![profile.clone()]));
    let peaks = dir.join("peaks.csv");
    let mut text = String::from("peak_mps2\n");
    for i in 0..50 {
        text.push_str(&format!("{}\n", 3.5 + f64::from(i) * 0.3));
    }
    text.push_str("1e308\n");
    std::fs::write(&peaks, text).unwrap();
    let args = [
        "fit",
        "--infant",
        "U99",
        "--out",
        p,
        "--peaks",
        peaks.to_str().unwrap(),
    ];
    check(&case(
        &args,
        "peak_mps2 is \"1e308\"",
        vec![profile.clone()],
    ));
}

#[test]
fn detect_refuses_settings_and_readings_no_detector_or_sensor_has() {
    let dir = tmp("detect");
    let samples = dir.join("s.csv");
    let mut text = String::from("t_us,ax,ay,az,gx,gy,gz\n");
    for i in 0..256u64 {
        text.push_str(&format!("{},0,0,9.8,0,0,0\n", i * 7812));
    }
    std::fs::write(&samples, &text).unwrap();
    let s = samples.to_str().unwrap();
    for (option, value) in [
        ("--floor", "NaN"),
        ("--floor", "inf"),
        ("--floor", "-1"),
        ("--hysteresis", "-1"),
        ("--hysteresis", "3"),
        ("--lowpass-hz", "NaN"),
        ("--lowpass-hz", "-5"),
        ("--lowpass-hz", "100"),
        ("--onset-gyro", "NaN"),
    ] {
        check(&case(
            &["detect", "--samples", s, option, value],
            option,
            vec![],
        ));
    }
    for huge in ["1e39", "1e308"] {
        let spoiled = dir.join(format!("huge-{huge}.csv"));
        std::fs::write(
            &spoiled,
            text.replacen("\n7812,0,", &format!("\n7812,{huge},"), 1),
        )
        .unwrap();
        let args = ["detect", "--samples", spoiled.to_str().unwrap(), "--json"];
        check(&case(&args, &format!("column `ax` is \"{huge}\""), vec![]));
    }
}

#[test]
fn monitor_times_are_checked_and_a_device_that_never_streams_fails() {
    for seconds in ["inf", "1e308", "-1", "NaN", "0"] {
        let args = [
            "monitor",
            "--imu",
            "serial:/nonexistent",
            "--seconds",
            seconds,
        ];
        check(&case(&args, "--seconds", vec![]));
    }
    let args = [
        "monitor",
        "--imu",
        "serial:/nonexistent/imu0",
        "--seconds",
        "1",
        "--json",
    ];
    check(&case(
        &args,
        "no sample from serial:/nonexistent/imu0",
        vec![],
    ));
}

#[test]
fn a_config_whose_movements_would_never_end_is_refused() {
    let dir = tmp("config");
    let config = dir.join("c.toml");
    std::fs::write(&config, "[detector]\nhysteresis_mps2 = 3.5\n").unwrap();
    let record = dir.join("run");
    let args = [
        "run",
        "--config",
        config.to_str().unwrap(),
        "--out",
        record.to_str().unwrap(),
    ];
    check(&case(
        &args,
        "detector.hysteresis_mps2 = 3.5",
        vec![record.clone()],
    ));
}

/// The format-1 fixture copied into `dir/name`, with `edit` applied to its file `file`.
fn spoiled_record(dir: &Path, name: &str, file: &str, edit: impl Fn(String) -> String) -> PathBuf {
    spoiled_record_of("format1-U07", dir, name, file, edit)
}

/// The fixture record `fixture` copied into `dir/name`, with `edit` applied to its `file`.
fn spoiled_record_of(
    fixture: &str,
    dir: &Path,
    name: &str,
    file: &str,
    edit: impl Fn(String) -> String,
) -> PathBuf {
    let from = fixtures().join("sessions").join(fixture);
    let to = dir.join(name);
    std::fs::create_dir_all(&to).unwrap();
    for entry in std::fs::read_dir(&from).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
    }
    let text = std::fs::read_to_string(to.join(file)).unwrap();
    std::fs::write(to.join(file), edit(text)).unwrap();
    to
}

#[test]
fn replay_of_a_record_makes_the_checks_the_live_run_makes() {
    let dir = tmp("replay");
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let record = fixtures().join("sessions/format1-U07");
    let r = record.to_str().unwrap();
    for option in ["--seed", "--config", "--profile", "--policy"] {
        let value = if option == "--seed" { "3" } else { "x.toml" };
        check(&case(
            &["replay", r, option, value, "--out", o],
            option,
            vec![out.clone()],
        ));
    }
    let unordered = spoiled_record(&dir, "unordered", "session.toml", |t| {
        t.replacen("values = [3.82, 7.58,", "values = [7.58, 3.82,", 1)
    });
    let target = spoiled_record(&dir, "target", "session.toml", |t| {
        t.replace("target_sensor = 1201", "target_sensor = 9999")
    });
    let empty = spoiled_record(&dir, "empty", "rewards.csv", |_| String::new());
    // Past the verification (which refuses all three), the replay's own checks refuse them.
    for (rec, names) in [
        (&unordered, "thresholds.values"),
        (&target, "target_sensor 9999 is not streaming"),
        (&empty, "rewards.csv"),
    ] {
        check(&case(
            &[
                "replay",
                rec.to_str().unwrap(),
                "--accept-damaged",
                "--out",
                o,
            ],
            names,
            vec![out.clone()],
        ));
    }
}

#[test]
fn a_bare_capture_is_replayed_at_the_rate_its_timestamps_show() {
    use contingency_protocol::imu::OutputRate;
    use hw_sim::access_point::AccessPoint;
    let dir = tmp("rate");
    let mut ap = AccessPoint::new(&[1201], OutputRate::Hz1280, hw_sim::devices::POWER_ON_US, 1);
    let mut bytes = Vec::new();
    ap.handshake(&mut bytes);
    for _ in 0..2 * 1280 {
        ap.next_tick(&mut bytes, None);
    }
    let capture = dir.join("fast.bin");
    std::fs::write(&capture, bytes).unwrap();
    let out = dir.join("out");
    let args = [
        "replay",
        capture.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let run = output(CONTINGENCY, &strings(&args));
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let info = std::fs::read_to_string(out.join("session.toml")).unwrap();
    assert!(info.contains("rate_hz = 1280.0"), "{info}");
}

/// What a value in a record's row may be at its most hostile: the largest integer, zero, not a
/// number, negative.
const EXTREMES: [&str; 4] = ["18446744073709551615", "0", "NaN", "-1"];

/// The address space every command gets here: 1 GiB (`prlimit --as`).
const ADDRESS_SPACE: &str = "--as=1073741824";

/// `text` (a CSV file) with column `column` of its first row set to `value`.
fn with_cell(text: &str, column: usize, value: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let mut cells: Vec<&str> = lines[1].split(',').collect();
    cells[column] = value;
    lines[1] = cells.join(",");
    lines.join("\n") + "\n"
}

/// Runs the commands that read a record on `record` (`--accept-damaged`: past `verify`, to
/// what each reads), all at once, each under the address-space limit and killed if it runs
/// past a minute; each must exit with a status of its own (no signal, no abort, no panic),
/// and one that refuses names what it refused.
fn read_within_limits(record: &Path, scratch: &Path, what: &str) {
    let r = record.to_str().unwrap();
    let out = |name: &str| scratch.join(name).to_str().unwrap().to_owned();
    let commands: [Vec<String>; 4] = [
        strings(&["infer", r, "--particles", "100", "--out", &out("infer")]),
        strings(&["report", r, "--out", &out("report")]),
        strings(&["replay", r, "--out", &out("replay")]),
        strings(&["export", "bids", r, "--out", &out("bids")]),
    ];
    let children: Vec<_> = commands
        .iter()
        .map(|args| {
            let child = Command::new("prlimit")
                .args([ADDRESS_SPACE, "--", CONTINGENCY])
                .args(args)
                .arg("--accept-damaged")
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            (args, child)
        })
        .collect();
    let deadline = Instant::now() + Duration::from_secs(60);
    for (args, mut child) in children {
        while child.try_wait().unwrap().is_none() {
            if Instant::now() > deadline {
                let _ = child.kill();
                panic!("{what}: {args:?} hangs");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let done = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&done.stderr);
        let code = done.status.code();
        assert!(
            code.is_some_and(|c| (0..=4).contains(&c)),
            "{what}: {args:?} ended {:?}: {stderr}",
            done.status
        );
        assert!(
            !stderr.contains("panicked"),
            "{what}: {args:?} panicked: {stderr}"
        );
        if code != Some(0) {
            assert!(
                stderr.contains("error"),
                "{what}: {args:?} said nothing: {stderr}"
            );
        }
    }
}

#[test]
fn extreme_values_in_any_column_are_read_or_refused_within_a_gigabyte_never_aborted() {
    let dir = tmp("extremes");
    let fixture = "format2-51c4116";
    for file in ["movements.csv", "segments.csv", "rewards.csv"] {
        let text =
            std::fs::read_to_string(fixtures().join("sessions").join(fixture).join(file)).unwrap();
        let columns: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        for (i, column) in columns.iter().enumerate() {
            for value in EXTREMES {
                let name = format!("{file}-{column}-{value}");
                let record =
                    spoiled_record_of(fixture, &dir, &name, file, |t| with_cell(&t, i, value));
                let scratch = dir.join(format!("{name}-out"));
                read_within_limits(&record, &scratch, &format!("{file} {column} = {value}"));
                let _ = std::fs::remove_dir_all(&scratch);
                let _ = std::fs::remove_dir_all(&record);
            }
        }
    }
    // The events' times: the contingency phase's start.
    for key in ["sensor_us", "unix_us"] {
        for value in EXTREMES {
            let name = format!("events-{key}-{value}");
            let record = spoiled_record_of(fixture, &dir, &name, "events.jsonl", |t| {
                let at = t.find("\"phase\":\"contingency\"").unwrap();
                let line = t[..at].rfind('\n').unwrap() + 1;
                let field = line + t[line..].find(&format!("\"{key}\":")).unwrap() + key.len() + 3;
                let end = field + t[field..].find(',').unwrap();
                format!("{}{value}{}", &t[..field], &t[end..])
            });
            let scratch = dir.join(format!("{name}-out"));
            read_within_limits(&record, &scratch, &format!("events.jsonl {key} = {value}"));
        }
    }
}

#[test]
fn a_population_whose_infants_differ_beyond_any_infant_is_refused_naming_the_entry() {
    let dir = tmp("population");
    let text = std::fs::read_to_string(fixtures().join("population.toml")).unwrap();
    let at = text.find("cov_log = [[").unwrap() + "cov_log = [[".len();
    let end = at + text[at..].find(',').unwrap();
    let spoiled = dir.join("population.toml");
    std::fs::write(&spoiled, format!("{}1e300{}", &text[..at], &text[end..])).unwrap();
    let out = dir.join("plan");
    check(&case(
        &[
            "plan",
            "--population",
            spoiled.to_str().unwrap(),
            "--policies",
            "fixed-floor,q-eq3",
            "--n",
            "4",
            "--studies",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
        "between.cov_log[0][0] = 1e300",
        vec![out.clone()],
    ));
}

/// `contingency ARGS…` with `env` set: its output.
fn with_env(args: &[&str], env: (&str, &str)) -> Output {
    Command::new(CONTINGENCY)
        .args(args)
        .env(env.0, env.1)
        .output()
        .unwrap()
}

#[test]
fn each_misuse_is_told_what_was_done_and_what_to_do() {
    let dir = tmp("misuse");
    let record = fixtures().join("sessions/format2-51c4116");
    let r = record.to_str().unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    // A replay's pace, refused before the dashboard opens (no URL, no token printed).
    for speed in ["0", "NaN"] {
        let args = ["replay", r, "--dashboard", "--speed", speed, "--out", o];
        let run = output(CONTINGENCY, &strings(&args));
        let said = String::from_utf8_lossy(&run.stderr);
        assert!(said.contains("must be above 0 and at most 1000"), "{said}");
        assert!(!said.contains("http://") && run.stdout.is_empty(), "{said}");
        assert!(!out.exists());
    }
    // A report's --out that is a file, or another session's record.
    let file = dir.join("a-file");
    std::fs::write(&file, "mine").unwrap();
    let f = file.to_str().unwrap();
    check(&case(
        &["report", r, "--out", f],
        "it is a file, not a directory",
        vec![],
    ));
    let other = fixtures().join("sessions/format1-U07");
    let before = std::fs::read_dir(&other).unwrap().count();
    check(&case(
        &["report", r, "--out", other.to_str().unwrap()],
        "it is a session record",
        vec![],
    ));
    assert_eq!(std::fs::read_dir(&other).unwrap().count(), before);
    // Resuming a directory that holds no record.
    let missing = dir.join("never-recorded");
    check(&case(
        &["run", "--resume", missing.to_str().unwrap()],
        "holds no session record (no session.toml): nothing to resume",
        vec![missing.join("session.lock")],
    ));
    // A BIDS label longer than a file name can hold.
    let long = "a".repeat(300);
    check(&case(
        &["export", "bids", r, "--out", o, "--subject", &long],
        "at most 64 letters and digits",
        vec![],
    ));
    // CONTINGENCY_KNOWN_ROBOTS empty, or in a directory that does not exist.
    let robot = ["robot", "check", "--robot", "tcps://127.0.0.1:9"];
    let empty = with_env(&robot, ("CONTINGENCY_KNOWN_ROBOTS", ""));
    assert!(
        said_err(&empty).contains("CONTINGENCY_KNOWN_ROBOTS=: empty"),
        "{}",
        said_err(&empty)
    );
    let nowhere = dir.join("no-such-dir/known_robots");
    let lost = with_env(
        &robot,
        ("CONTINGENCY_KNOWN_ROBOTS", nowhere.to_str().unwrap()),
    );
    assert!(
        said_err(&lost).contains("its directory does not exist"),
        "{}",
        said_err(&lost)
    );
    assert!(!nowhere.parent().unwrap().exists());
}

#[test]
fn tls_to_a_server_that_never_answers_says_the_handshake_failed() {
    let silent = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = silent.local_addr().unwrap().port();
    let holder = std::thread::spawn(move || {
        let held = silent.accept();
        std::thread::sleep(Duration::from_secs(8));
        drop(held);
    });
    let dir = tmp("tls-silent");
    let known = dir.join("known_robots");
    let address = format!("tcps://127.0.0.1:{port}");
    let run = with_env(
        &["robot", "check", "--robot", &address],
        ("CONTINGENCY_KNOWN_ROBOTS", known.to_str().unwrap()),
    );
    let said = said_err(&run);
    assert!(!run.status.success());
    assert!(said.contains("TLS handshake with 127.0.0.1:"), "{said}");
    assert!(said.contains("no answer within"), "{said}");
    assert!(said.contains("tcp://HOST:9559"), "{said}");
    assert!(!known.exists(), "nothing is pinned");
    holder.join().unwrap();
}

fn said_err(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}
