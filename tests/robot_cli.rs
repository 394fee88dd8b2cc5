//! `contingency robot check` against the simulator's fake NAO, over TCP and over TLS: a
//! robot's certificate trusted on first use and pinned, a changed one refused, credentials
//! over TLS only.

mod common;

use hw_sim::nao::{Robot, SharedRobot, serve};
use std::net::TcpListener;
use std::process::{Command, Output};
use std::sync::{Arc, Mutex};

fn fake_nao() -> (String, SharedRobot) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let endpoint = format!("tcp://{}", listener.local_addr().unwrap());
    let robot = Arc::new(Mutex::new(Robot::new(&endpoint, 4.0)));
    let served = Arc::clone(&robot);
    std::thread::spawn(move || serve(listener, served));
    (endpoint, robot)
}

fn check(endpoint: &str, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_contingency"))
        .args(["robot", "check", "--robot", endpoint])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn a_check_kicks_once_rests_and_reports_each_step() {
    let (endpoint, robot) = fake_nao();
    let out = check(&endpoint, &[]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for expected in [
        "services (2): ServiceDirectory, ALMotion",
        "RKneePitch    -0.103083  2.120198  6.40239",
        "kick performed",
        "rest: done",
    ] {
        assert!(text.contains(expected), "{expected:?} missing from\n{text}");
    }
    assert!(text.ends_with("ok\n"), "{text}");
    let log = robot.lock().unwrap().log().to_vec();
    assert_eq!(
        log.iter()
            .filter(|c| c.call.starts_with("ALMotion.angleInterpolation"))
            .count(),
        1
    );
    assert!(log.last().unwrap().call.starts_with("ALMotion.rest"));
}

#[test]
fn a_dry_run_does_not_move_the_robot() {
    let (endpoint, robot) = fake_nao();
    let out = check(&endpoint, &["--dry-run"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("not performed (--dry-run)"));
    let log = robot.lock().unwrap().log().to_vec();
    assert!(
        log.iter().all(|c| c.call.starts_with("ALMotion.getLimits")),
        "{log:?}"
    );
}

#[test]
fn an_unreachable_robot_fails_naming_the_endpoint() {
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp://127.0.0.1:{port}");
    let out = check(&endpoint, &[]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("cannot connect to {endpoint}")),
        "{err}"
    );
}

/// `hw-sim robot --listen tcps://ADDRESS` (a new certificate each start): the process, its
/// endpoint and its certificate's fingerprint, as it prints them.
fn tls_fake_nao(address: &str) -> (common::Reaped, String, String) {
    let mut child = Command::new(common::hw_sim())
        .args(["robot", "--speed", "20", "--listen"])
        .arg(format!("tcps://{address}"))
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufRead::lines(std::io::BufReader::new(child.stdout.take().unwrap()));
    let mut next = || lines.next().unwrap().unwrap();
    let endpoint = next().rsplit(' ').next().unwrap().to_owned();
    let fingerprint = next().rsplit(' ').next().unwrap().to_owned();
    (common::Reaped(child), endpoint, fingerprint)
}

#[test]
fn a_tls_robot_is_trusted_on_first_use_and_a_changed_certificate_is_refused() {
    let dir = common::tmp("robot-tls");
    let known = dir.join("known_robots");
    let check_tls = |endpoint: &str, extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_contingency"))
            .args(["robot", "check", "--dry-run", "--robot", endpoint])
            .args(extra)
            .env("CONTINGENCY_KNOWN_ROBOTS", &known)
            .output()
            .unwrap()
    };
    let (robot, endpoint, first) = tls_fake_nao("127.0.0.1:0");
    let out = check_tls(&endpoint, &[]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains(&format!("TLS certificate SHA-256 {first}")),
        "{text}"
    );
    let hostport = endpoint.trim_start_matches("tcps://");
    assert_eq!(
        std::fs::read_to_string(&known).unwrap(),
        format!("{hostport} {first}\n")
    );
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(
        std::fs::metadata(&known).unwrap().permissions().mode() & 0o777,
        0o600
    );
    assert!(
        check_tls(&endpoint, &[]).status.success(),
        "pinned, and the same"
    );

    // The robot starts again with a new certificate: refused, both fingerprints and the file.
    drop(robot);
    let (_robot, _, second) = tls_fake_nao(hostport);
    let out = check_tls(&endpoint, &[]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    for part in [
        &first,
        &second,
        &format!("delete line 1 of {}", known.display()),
    ] {
        assert!(err.contains(part.as_str()), "{part} missing from {err}");
    }
    // Given on the command line, the new one is accepted; a wrong one is not.
    assert!(
        check_tls(&endpoint, &["--robot-cert-sha256", &second])
            .status
            .success()
    );
    let out = check_tls(&endpoint, &["--robot-cert-sha256", &first]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("--robot-cert-sha256 pins"));
    let out = check_tls(&endpoint, &["--robot-cert-sha256", "abc"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("is not a SHA-256 fingerprint"));
}

#[test]
fn credentials_go_over_tls_only_unless_plain_ones_are_allowed() {
    let dir = common::tmp("robot-credentials");
    let with_credentials = |endpoint: &str, extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_contingency"))
            .args(["robot", "check", "--dry-run", "--robot", endpoint])
            .args(extra)
            .env("CONTINGENCY_NAO_USER", "nao")
            .env("CONTINGENCY_NAO_TOKEN", "secret-token")
            .env("CONTINGENCY_KNOWN_ROBOTS", dir.join("known_robots"))
            .output()
            .unwrap()
    };
    let (plain, _) = fake_nao();
    let out = with_credentials(&plain, &[]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--allow-plain-credentials") && err.contains("tcps://"),
        "{err}"
    );
    assert!(!err.contains("secret-token"), "{err}");
    assert!(
        with_credentials(&plain, &["--allow-plain-credentials"])
            .status
            .success()
    );
    let (_robot, tls, _) = tls_fake_nao("127.0.0.1:0");
    let out = with_credentials(&tls, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
