//! The robot driver against the simulator's fake NAO over TCP loopback: a kick, a refused
//! kick, and a robot unplugged and plugged back in mid-session.

use contingency_drivers::nao::{KickTrajectory, Nao, NaoError, Timeouts};
use contingency_drivers::qi::connection::CallError;
use contingency_drivers::supervisor::RobotLink;
use hw_sim::devices::NaoDevice;
use hw_sim::nao::{Robot, SharedRobot, serve};
use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A fake NAO on a free loopback port, running `speed` times real time.
fn fake_nao(speed: f64) -> (String, SharedRobot) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let endpoint = format!("tcp://{}", listener.local_addr().unwrap());
    let robot = Arc::new(Mutex::new(Robot::new(&endpoint, speed)));
    let served = Arc::clone(&robot);
    std::thread::spawn(move || serve(listener, served));
    (endpoint, robot)
}

fn calls(robot: &SharedRobot) -> Vec<String> {
    robot
        .lock()
        .unwrap()
        .log()
        .iter()
        .map(|c| c.call.clone())
        .collect()
}

#[test]
fn a_reward_kick_returns_when_the_motion_ends() {
    let (endpoint, robot) = fake_nao(4.0);
    let nao = Nao::connect(&endpoint, Timeouts::default()).unwrap();
    assert_eq!(nao.services().unwrap(), ["ServiceDirectory", "ALMotion"]);
    let ready = nao.prepare(KickTrajectory::default()).unwrap();
    let limits = ready.limits()[0].1;
    assert_eq!((limits.min, limits.max), (-0.103083, 2.120198));
    let timing = ready.reward_kick().unwrap();
    // 1.2 s of motion at 4× speed.
    assert!(timing.elapsed >= Duration::from_millis(290), "{timing:?}");
    // (An upper bound only against a reply that does not wait at all; a loaded machine is slow.)
    assert!(timing.elapsed < Duration::from_secs(3), "{timing:?}");
    assert_eq!(robot.lock().unwrap().angle("RKneePitch"), Some(0.0));
    ready.rest().unwrap();
    let log = calls(&robot);
    let kick = log
        .iter()
        .find(|c| c.starts_with("ALMotion.angleInterpolation"))
        .unwrap();
    assert!(
        kick.contains(r#"(["RKneePitch"], [[1.2, 0]], [[0.4, 1.2]], true)"#),
        "{kick}"
    );
    assert!(log.last().unwrap().starts_with("ALMotion.rest"));
}

#[test]
fn a_kick_outside_the_limits_read_from_the_robot_is_refused_before_it_is_sent() {
    let (endpoint, robot) = fake_nao(4.0);
    let nao = Nao::connect(&endpoint, Timeouts::default()).unwrap();
    let mut kick = KickTrajectory::default();
    kick.joints[0].angles = vec![2.5, 0.0];
    let err = nao.prepare(kick).unwrap_err();
    assert_eq!(
        err.to_string(),
        "kick refused: RKneePitch step 1: angle 2.5 is outside the robot's limit 2.120198"
    );
    let log = calls(&robot);
    assert!(
        log.iter().any(|c| c.starts_with("ALMotion.getLimits")),
        "{log:?}"
    );
    assert!(
        !log.iter()
            .any(|c| c.contains("angleInterpolation") || c.contains("wakeUp")),
        "{log:?}"
    );
}

/// A TCP relay that can be unplugged (its connections cut, its port closed) and plugged back
/// in at the same port.
struct Plug {
    port: u16,
    target: String,
    on: Arc<AtomicBool>,
    streams: Arc<Mutex<Vec<TcpStream>>>,
}

impl Plug {
    fn new(target: &str) -> Plug {
        let port = TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let plug = Plug {
            port,
            target: target.trim_start_matches("tcp://").to_owned(),
            on: Arc::new(AtomicBool::new(false)),
            streams: Arc::new(Mutex::new(Vec::new())),
        };
        plug.plug_in();
        plug
    }

    fn plug_in(&self) {
        let listener = TcpListener::bind(("127.0.0.1", self.port)).unwrap();
        listener.set_nonblocking(true).unwrap();
        self.on.store(true, Ordering::SeqCst);
        let (on, streams, target) = (
            Arc::clone(&self.on),
            Arc::clone(&self.streams),
            self.target.clone(),
        );
        std::thread::spawn(move || {
            while on.load(Ordering::SeqCst) {
                match listener.accept() {
                    Ok((client, _)) => {
                        client.set_nonblocking(false).unwrap();
                        let upstream = TcpStream::connect(&target).unwrap();
                        for (from, to) in [(&client, &upstream), (&upstream, &client)] {
                            let (mut from, mut to) =
                                (from.try_clone().unwrap(), to.try_clone().unwrap());
                            std::thread::spawn(move || {
                                let mut buf = [0u8; 4096];
                                while let Ok(n) = from.read(&mut buf) {
                                    if n == 0 || to.write_all(&buf[..n]).is_err() {
                                        break;
                                    }
                                }
                                let _ = to.shutdown(Shutdown::Both);
                            });
                        }
                        streams.lock().unwrap().extend([client, upstream]);
                    }
                    Err(_) => std::thread::sleep(Duration::from_millis(5)),
                }
            }
            // The listener is dropped here: the port refuses connections.
        });
    }

    fn unplug(&self) {
        self.on.store(false, Ordering::SeqCst);
        for s in self.streams.lock().unwrap().drain(..) {
            let _ = s.shutdown(Shutdown::Both);
        }
        std::thread::sleep(Duration::from_millis(50));
    }

    fn endpoint(&self) -> String {
        format!("tcp://127.0.0.1:{}", self.port)
    }
}

#[test]
fn an_unplugged_robot_fails_the_pending_kick_clearly_and_is_reconnected_when_it_returns() {
    // At 2× speed: a 0.6 s kick, a 0.5 s wake-up in each reconnection's prepare.
    let (endpoint, _robot) = fake_nao(2.0);
    let plug = Plug::new(&endpoint);
    let mut link = RobotLink::new(
        &plug.endpoint(),
        KickTrajectory::default(),
        Timeouts::default(),
    );
    link.wait_ready(Duration::from_secs(5)).unwrap();
    for cycle in 0..2 {
        // Unplug 0.2 s into the 0.6 s kick.
        let started = Instant::now();
        std::thread::scope(|s| {
            s.spawn(|| {
                std::thread::sleep(Duration::from_millis(200));
                plug.unplug();
            });
            let err = link.reward_kick().unwrap_err();
            assert!(
                started.elapsed() < Duration::from_millis(550),
                "failed fast, not by timeout"
            );
            match &err {
                NaoError::Call(CallError::Disconnected { what, endpoint, .. }) => {
                    assert_eq!(what, "ALMotion.angleInterpolation(mmmb)");
                    assert_eq!(endpoint, &plug.endpoint());
                }
                other => panic!("cycle {cycle}: {other}"),
            }
        });
        assert!(!link.is_ready());
        assert!(
            link.wait_ready(Duration::from_millis(500)).is_err(),
            "still unplugged"
        );
        plug.plug_in();
        let back = Instant::now();
        link.wait_ready(Duration::from_secs(5)).unwrap();
        let took = back.elapsed();
        assert!(took < Duration::from_secs(2), "reconnected in {took:?}");
        eprintln!("cycle {cycle}: the robot was ready again {took:?} after its port reopened");
        link.reward_kick().unwrap();
    }
    link.rest().unwrap();
}

#[test]
fn the_same_driver_works_over_a_pty_as_over_tcp_and_reconnects_when_the_pty_returns() {
    let dir = std::env::temp_dir().join(format!("contingency-nao-pty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut nao = NaoDevice::start(&dir.join("nao0"), 4.0).unwrap();
    let address = format!("serial:{}", nao.path().display());
    let mut link = RobotLink::new(&address, KickTrajectory::default(), Timeouts::default());
    link.wait_ready(Duration::from_secs(5)).unwrap();
    link.reward_kick().unwrap();
    // The simulator's robot-link drop: the pty vanishes and comes back at the same path.
    nao.unplug();
    assert!(
        link.reward_kick().is_err(),
        "a kick on a vanished link fails"
    );
    nao.plug().unwrap();
    let back = Instant::now();
    link.wait_ready(Duration::from_secs(5)).unwrap();
    eprintln!(
        "ready again {:?} after the robot's pty returned",
        back.elapsed()
    );
    link.reward_kick().unwrap();
    link.rest().unwrap();
    let kicks = calls(nao.robot())
        .iter()
        .filter(|c| c.starts_with("ALMotion.angleInterpolation"))
        .count();
    assert_eq!(kicks, 2);
    drop(nao);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_stalled_robot_times_the_kick_out_naming_the_call() {
    let (endpoint, robot) = fake_nao(4.0);
    let timeouts = Timeouts {
        motion_margin: Duration::from_millis(300),
        ..Timeouts::default()
    };
    let ready = Nao::connect(&endpoint, timeouts)
        .unwrap()
        .prepare(KickTrajectory::default())
        .unwrap();
    robot.lock().unwrap().stall_after(Some(0));
    let started = Instant::now();
    match ready.reward_kick() {
        Err(NaoError::Call(CallError::Timeout { what, timeout })) => {
            assert_eq!(what, "ALMotion.angleInterpolation(mmmb)");
            // The 1.2 s kick plus the 0.3 s margin.
            assert!((timeout.as_secs_f64() - 1.5).abs() < 1e-6, "{timeout:?}");
        }
        other => panic!("{other:?}"),
    }
    assert!(started.elapsed() < Duration::from_secs(3));
    let log = calls(&robot);
    assert!(log.last().unwrap().contains("stalled"), "{log:?}");
}
