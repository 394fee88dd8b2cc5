//! The access-point driver against the simulator's fake access point on a real pty, opened
//! through the same serial code as hardware.

use contingency_drivers::ap_config::ApConfig;
use contingency_drivers::imu_ap::{AccessPointDriver, ApEvent};
use contingency_drivers::transport::Address;
use contingency_protocol::imu::SampleRepr;
use hw_sim::devices::{ImuDevice, ImuSetup};
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

fn device(name: &str, sensors: u16) -> ImuDevice {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    ImuDevice::start(
        &dir.join("imu0"),
        ImuSetup::new((0..sensors).map(|i| 1201 + i).collect(), 1.0, 3),
    )
    .unwrap()
}

fn address(d: &ImuDevice) -> Address {
    format!("serial:{}", d.path().display()).parse().unwrap()
}

#[test]
fn every_sensor_streams_within_1_percent_of_128_hz_over_5_s() {
    let dev = device("imu-rate", 4);
    let (tx, rx) = mpsc::channel();
    let driver = AccessPointDriver::start(
        address(&dev),
        ApConfig::default(),
        move |s: &SampleRepr| {
            let _ = tx.send((s.sensor_id, s.timestamp_us));
        },
        |_| {},
    )
    .unwrap();
    std::thread::sleep(Duration::from_secs(6));
    drop(driver);
    let mut per: std::collections::BTreeMap<u16, Vec<u64>> = Default::default();
    for (id, t) in rx.try_iter() {
        per.entry(id).or_default().push(t);
    }
    assert_eq!(per.len(), 4);
    for (id, ts) in per {
        // The last 5 s of sensor time: records per second of sensor time, and of wall time
        // (the device paces in real time).
        let end = *ts.last().unwrap();
        let window: Vec<&u64> = ts.iter().filter(|t| **t + 5_000_000 > end).collect();
        let rate = (window.len() - 1) as f64 / ((end - *window[0]) as f64 / 1e6);
        assert!(
            (rate - 128.0).abs() / 128.0 < 0.01,
            "sensor {id}: {rate} Hz"
        );
        assert!(
            ts.len() as f64 > 128.0 * 5.5,
            "sensor {id}: {} records in 6 s",
            ts.len()
        );
    }
}

#[test]
fn three_unplug_replug_cycles_reconnect_within_a_second_and_report_the_gaps() {
    let mut dev = device("imu-unplug", 2);
    let (tx, rx) = mpsc::channel();
    let driver = AccessPointDriver::start(
        address(&dev),
        ApConfig::default(),
        |_: &SampleRepr| {},
        move |e| {
            let _ = tx.send((Instant::now(), e));
        },
    )
    .unwrap();
    let streaming = |rx: &mpsc::Receiver<(Instant, ApEvent)>, within: Duration| -> Instant {
        let deadline = Instant::now() + within;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match rx.recv_timeout(left) {
                Ok((at, ApEvent::Streaming { .. })) => return at,
                Ok(_) => continue,
                Err(_) => panic!("not streaming within {within:?}"),
            }
        }
    };
    streaming(&rx, Duration::from_secs(3));
    std::thread::sleep(Duration::from_millis(500));
    let mut reconnect_ms = Vec::new();
    for cycle in 0..3 {
        let before = driver.totals();
        dev.unplug();
        std::thread::sleep(Duration::from_millis(700));
        dev.plug().unwrap();
        let back = Instant::now();
        let at = streaming(&rx, Duration::from_secs(3));
        let took = at.saturating_duration_since(back);
        assert!(
            took < Duration::from_secs(1),
            "cycle {cycle}: reconnected after {took:?}"
        );
        reconnect_ms.push(took.as_millis());
        std::thread::sleep(Duration::from_millis(300));
        let after = driver.totals();
        assert_eq!(after.reconnects, before.reconnects + 1, "cycle {cycle}");
        for (b, a) in before.sensors.iter().zip(&after.sensors) {
            // About 0.7 s + the time to reconnect at 128 Hz went missing, and is counted.
            let lost = a.gaps - b.gaps;
            assert!(
                (80..=300).contains(&lost),
                "cycle {cycle}, sensor {}: {lost} records",
                a.id
            );
            assert!(a.frames > b.frames, "streaming again");
        }
    }
    eprintln!(
        "reconnect after replug: {reconnect_ms:?} ms; totals {:?}",
        driver.totals()
    );
}

#[test]
fn a_recorded_capture_replayed_into_a_pty_yields_the_live_runs_samples() {
    use hw_sim::devices::ReplayDevice;
    let dev = device("imu-live", 2);
    let capture = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("imu-live.pcapng");
    let run = |address: Address, capture: Option<PathBuf>, seconds: f64| {
        let (tx, rx) = mpsc::channel();
        let config = ApConfig {
            capture,
            ..ApConfig::default()
        };
        let driver = AccessPointDriver::start(
            address,
            config,
            move |s: &SampleRepr| {
                let _ = tx.send(*s);
            },
            |_| {},
        )
        .unwrap();
        std::thread::sleep(Duration::from_secs_f64(seconds));
        drop(driver);
        rx.try_iter().collect::<Vec<_>>()
    };
    let live = run(address(&dev), Some(capture.clone()), 1.5);
    drop(dev);
    assert!(live.len() > 300, "{} samples", live.len());
    // The capture decodes to the same samples.
    let chunks = contingency_drivers::capture::read_capture(&capture)
        .unwrap()
        .chunks;
    assert!(chunks.iter().all(|c| c.arrival.is_some()));
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("imu-replay");
    std::fs::create_dir_all(&dir).unwrap();
    let replay = ReplayDevice::start(&dir.join("imu0"), &capture, 4.0).unwrap();
    let address: Address = format!("serial:{}", replay.path().display())
        .parse()
        .unwrap();
    let replayed = run(address, None, 1.5);
    assert!(replay.finished());
    assert_eq!(replayed.len(), live.len());
    assert!(replayed == live, "the replay differs from the live run");
}

/// Streams 4 s through a link with these per-byte fault rates and checks every accepted
/// sample against the device's log: accepted ones were sent undamaged, byte for byte, and
/// no undamaged frame sent while the driver read was lost.
fn through_a_faulty_link(name: &str, flip: f64, lose: f64, insert: f64) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let dev = ImuDevice::start(
        &dir.join("imu0"),
        ImuSetup {
            sensors: vec![1201, 1202],
            speed: 1.0,
            seed: 11,
            max_rate: contingency_protocol::imu::OutputRate::Hz128,
            corrupt: flip,
            drop: lose,
            insert,
            log_samples: true,
            infant: None,
        },
    )
    .unwrap();
    let (tx, rx) = mpsc::channel();
    let driver = AccessPointDriver::start(
        address(&dev),
        ApConfig::default(),
        move |s: &SampleRepr| {
            let _ = tx.send(*s);
        },
        |_| {},
    )
    .unwrap();
    std::thread::sleep(Duration::from_secs(4));
    drop(driver);
    let faults = dev.faults();
    let sent = dev.sent();
    drop(dev);
    let received: Vec<_> = rx.try_iter().collect();
    // Half of the 68-byte frames survive 1 % of damaged bytes (0.99^68).
    assert!(received.len() > 300, "{} samples", received.len());
    let key = |s: &contingency_protocol::imu::SampleRepr| (s.sensor_id, s.counter);
    let truth: std::collections::HashMap<_, _> =
        sent.iter().map(|s| (key(&s.sample), *s)).collect();
    // Every accepted sample is a sample the device sent, undamaged, exactly.
    for r in &received {
        let sent = truth.get(&key(r)).expect("a sample the device never sent");
        assert!(!sent.damaged, "a damaged frame was accepted: {r:?}");
        assert_eq!(&sent.sample, r);
    }
    // Every undamaged frame sent while the driver read is received (the first and last
    // counters received bound that window).
    let got: std::collections::HashSet<_> = received.iter().map(key).collect();
    for id in [1201u16, 1202] {
        let counters: Vec<u32> = received
            .iter()
            .filter(|s| s.sensor_id == id)
            .map(|s| s.counter)
            .collect();
        let (lo, hi) = (
            *counters.iter().min().unwrap(),
            *counters.iter().max().unwrap(),
        );
        let window: Vec<&hw_sim::devices::SentSample> = sent
            .iter()
            .filter(|s| s.sample.sensor_id == id && (lo..=hi).contains(&s.sample.counter))
            .collect();
        let damaged = window.iter().filter(|s| s.damaged).count();
        let lost_clean = window
            .iter()
            .filter(|s| !s.damaged && !got.contains(&key(&s.sample)))
            .count();
        assert_eq!(lost_clean, 0, "sensor {id}: undamaged frames lost");
        assert!(
            damaged > 10,
            "sensor {id}: only {damaged} damaged frames in the window"
        );
    }
    assert!(
        faults.flipped + faults.dropped + faults.inserted > 100,
        "{faults:?}"
    );
}

#[test]
fn one_percent_byte_corruption_loses_no_undamaged_frame_and_accepts_no_damaged_one() {
    through_a_faulty_link("imu-flips", 0.01, 0.0, 0.0);
}

#[test]
fn dropped_and_inserted_bytes_lose_no_undamaged_frame_and_pass_no_damaged_one() {
    through_a_faulty_link("imu-drops", 0.0, 0.005, 0.005);
}

#[test]
fn a_command_that_cannot_be_encoded_is_reported_as_such_not_as_no_answer() {
    use contingency_drivers::imu_ap::HandshakeError;
    use contingency_protocol::imu::Kind;
    let dev = device("imu-emit", 2);
    let (tx, rx) = mpsc::channel();
    // More sensors than a configure frame can carry (32).
    let config = ApConfig {
        sensors: Some((0..40).map(|i| 1201 + i).collect()),
        ..ApConfig::default()
    };
    let driver = AccessPointDriver::start(
        address(&dev),
        config,
        |_: &SampleRepr| {},
        move |e| {
            let _ = tx.send(e);
        },
    )
    .unwrap();
    let event = rx.recv_timeout(Duration::from_secs(10)).unwrap();
    drop(driver);
    let ApEvent::Retrying { reason } = event else {
        panic!("{event:?}");
    };
    assert!(
        matches!(
            reason,
            HandshakeError::Emit {
                command: Kind::Configure,
                ..
            }
        ),
        "{reason}"
    );
    assert!(
        reason.to_string().contains("cannot encode configure"),
        "{reason}"
    );
}
