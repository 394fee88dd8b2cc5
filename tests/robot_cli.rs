//! `contingency robot check` against the simulator's fake NAO.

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
