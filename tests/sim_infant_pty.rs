//! The simulated infant through the real devices: the program's access-point driver reads the
//! fake access point on a pty, the movement detector finds the infant's logged kicks in it,
//! and the reward kicks the robot driver sends over the fake NAO's pty reach the infant.

use contingency::pipeline::{
    DetectorConfig, Movement, MovementDetector, SignalConfig, SignalFilter, Step, gyro_magnitude,
};
use contingency_drivers::ap_config::ApConfig;
use contingency_drivers::imu_ap::AccessPointDriver;
use contingency_drivers::nao::{KickTrajectory, Timeouts};
use contingency_drivers::supervisor::RobotLink;
use contingency_model::engagement::EngagementModel;
use contingency_model::profile::Profile;
use contingency_protocol::imu::SampleRepr;
use hw_sim::devices::ImuSetup;
use hw_sim::infant::LoggedKick;
use hw_sim::world::SimWorld;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Simulated time runs this much faster than real time.
const SPEED: f64 = 10.0;

fn world(name: &str, engagement: EngagementModel) -> SimWorld {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let profile = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants/U05.toml");
    SimWorld::start(
        &dir,
        ImuSetup::new(vec![1201, 1202], SPEED, 21)
            .worn_by(Profile::load(&profile).unwrap(), engagement),
    )
    .unwrap()
}

/// Streams the world's access point for `wall` through the driver and the detector; every
/// movement of the leg goes to `on_movement`. Returns the first sample's time and the
/// movements.
fn detect(
    world: &SimWorld,
    wall: Duration,
    mut on_movement: impl FnMut(&Movement),
) -> (u64, Vec<Movement>) {
    let (tx, rx) = mpsc::channel();
    let address = format!("serial:{}", world.imu.path().display());
    let driver = AccessPointDriver::start(
        address.parse().unwrap(),
        ApConfig::default(),
        move |s: &SampleRepr| {
            let _ = tx.send(*s);
        },
        |_| {},
    )
    .unwrap();
    let mut filter = SignalFilter::new(&SignalConfig::default(), 128.0);
    let mut detector = MovementDetector::new(1201, DetectorConfig::default());
    let (mut first, mut found) = (None, Vec::new());
    let end = Instant::now() + wall;
    while Instant::now() < end {
        let Ok(s) = rx.recv_timeout(Duration::from_millis(50)) else {
            continue;
        };
        if s.sensor_id != 1201 {
            continue;
        }
        first.get_or_insert(s.timestamp_us);
        let signal = filter.accel_signal(s.accel);
        if let Step::Ended(m) = detector.step(s.timestamp_us, signal, gyro_magnitude(s.gyro)) {
            on_movement(&m);
            found.push(m);
        }
    }
    drop(driver);
    (first.unwrap_or(0), found)
}

#[test]
fn the_detector_recovers_the_simulated_infants_logged_kicks() {
    let world = world("infant-kicks", EngagementModel::None);
    let (first, found) = detect(&world, Duration::from_secs(8), |_| {});
    let last = found.last().map_or(0, |m| m.end_us);
    // Kicks wholly inside the streamed stretch and clearly above the detection floor.
    let all = world.imu.kicks();
    let logged: Vec<LoggedKick> = all
        .iter()
        .copied()
        .filter(|k| k.start_us > first && k.end_us < last)
        .collect();
    let clear: Vec<&LoggedKick> = logged.iter().filter(|k| k.peak_mps2 > 3.5).collect();
    assert!(
        clear.len() >= 20,
        "{} kicks in 80 s of simulated time",
        clear.len()
    );
    let near = |m: &Movement, k: &LoggedKick| m.peak_us.abs_diff(k.peak_us) <= 20_000;
    for k in &clear {
        let m = found
            .iter()
            .find(|m| near(m, k))
            .unwrap_or_else(|| panic!("kick {k:?} not detected"));
        let error = (f64::from(m.peak_mps2) - k.peak_mps2).abs();
        assert!(
            error <= 0.2 + 0.01 * k.peak_mps2,
            "kick of {} m/s² detected as {}",
            k.peak_mps2,
            m.peak_mps2
        );
    }
    // Nothing is detected that the infant did not do (a kick begun before the first sample
    // read shows as a movement of its later part only).
    for m in found
        .iter()
        .filter(|m| m.start_us > first && m.end_us < last)
    {
        assert!(
            all.iter()
                .any(|k| m.start_us <= k.end_us && m.end_us >= k.start_us),
            "movement {m:?} matches no kick"
        );
    }
    eprintln!(
        "{} of {} logged kicks above 3.5 m/s² detected, {} movements",
        clear.len(),
        logged.len(),
        found.len()
    );
}

#[test]
fn the_robots_reward_kicks_reach_the_infant() {
    let world = world("infant-rewards", EngagementModel::RarelyRewarded);
    let (kick, done) = (mpsc::channel::<()>(), mpsc::channel::<()>());
    let robot = format!("serial:{}", world.nao.path().display());
    let (kick_rx, done_tx) = (kick.1, done.0);
    let robot_thread = std::thread::spawn(move || {
        let mut link = RobotLink::new(&robot, KickTrajectory::default(), Timeouts::default());
        link.wait_ready(Duration::from_secs(5)).unwrap();
        let _ = done_tx.send(());
        let mut kicks = 0;
        while kick_rx.recv().is_ok() {
            link.reward_kick().unwrap();
            kicks += 1;
            let _ = done_tx.send(());
        }
        kicks
    });
    let idle = done.1;
    idle.recv().unwrap();
    let mut busy = false;
    detect(&world, Duration::from_secs(5), |_| {
        // Reward every movement the robot is free for.
        if busy && idle.try_recv().is_ok() {
            busy = false;
        }
        if !busy {
            kick.0.send(()).unwrap();
            busy = true;
        }
    });
    drop(kick.0);
    let kicks = robot_thread.join().unwrap();
    // Let the last reward windows close (1 s of simulated time).
    std::thread::sleep(Duration::from_secs_f64(1.5 / SPEED));
    let logged = world.imu.kicks();
    let rewarded = logged.iter().filter(|k| k.rewarded == Some(true)).count();
    assert!(kicks >= 5, "{kicks} reward kicks");
    assert_eq!(
        rewarded, kicks,
        "each reward kick answered one of the infant's kicks"
    );
    assert!(
        logged.iter().any(|k| k.rewarded == Some(false)),
        "movements made while the robot moved went unrewarded"
    );
}
