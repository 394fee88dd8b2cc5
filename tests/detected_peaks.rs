//! What detection does to a kick's peak, measured on the hardware simulator's own bytes:
//! the fake access point's frames (its infant's kicks, gravity and sensor noise) decoded by
//! the protocol crate and run through the movement signal and detector as a session runs
//! them. `infer` reads recorded peaks through `PeakReading::RECORD` (its offset, and the
//! censoring below floor + 0.3 m/s²); this test holds those constants to what the simulator
//! does. `cargo test --test detected_peaks -- --nocapture` prints the table docs/inference.md
//! quotes.

use contingency::inference::sessions::PeakReading;
use contingency::pipeline::{DetectorConfig, MovementDetector, SignalConfig, SignalFilter, Step};
use contingency_model::engagement::EngagementModel;
use contingency_model::profile::Profile;
use contingency_protocol::imu::{Decoder, Event, OutputRate, Repr};
use hw_sim::access_point::AccessPoint;
use hw_sim::infant::{InfantSetup, KickingInfant};
use std::path::Path;

/// Each kick's intended peak above the floor and its detected peak less the intended, from
/// `seconds` of one simulated leg (U05, engagement none) at 128 Hz.
fn kicks_and_offsets(seconds: u64, seed: u64) -> (usize, Vec<(f64, f64)>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants/U05.toml");
    let profile = Profile::load(&path).unwrap();
    let floor = profile.peaks().floor();
    let setup = InfantSetup {
        profile,
        engagement: EngagementModel::None,
    };
    let mut infant = KickingInfant::new(&setup, 1, seed);
    let mut ap = AccessPoint::new(&[1], OutputRate::Hz128, 0, seed);
    let mut filter = SignalFilter::new(&SignalConfig::default(), 128.0);
    let mut detector = MovementDetector::new(1, DetectorConfig::default());
    let (mut decoder, mut bytes, mut found) = (Decoder::new(), Vec::new(), Vec::new());
    for _ in 0..seconds * 128 {
        bytes.clear();
        ap.next_tick(&mut bytes, Some(&mut infant));
        decoder.feed(&bytes, |event| {
            if let Event::Frame {
                repr: Repr::Sample(s),
                ..
            } = event
            {
                let signal = filter.accel_signal(s.accel);
                if let Step::Ended(m) = detector.step(s.timestamp_us, signal, 1.0) {
                    found.push(m);
                }
            }
        });
    }
    let kicks = infant.kicks();
    let mut pairs = Vec::new();
    for kick in kicks {
        if let Some(m) = found
            .iter()
            .find(|m| m.peak_us.abs_diff(kick.peak_us) < 100_000)
        {
            pairs.push((
                kick.peak_mps2 - floor,
                f64::from(m.peak_mps2) - kick.peak_mps2,
            ));
        }
    }
    (kicks.len(), pairs)
}

#[test]
fn detected_peaks_lie_the_documented_offset_above_the_kicks_own() {
    let (kicks, pairs) = kicks_and_offsets(1500, 11);
    // Every kick is found, each once.
    assert!(kicks > 500, "{kicks} kicks");
    assert_eq!(pairs.len(), kicks, "kicks not found by the detector");
    let reading = PeakReading::RECORD;
    println!("| intended peak above the floor, m/s² | kicks | detected − intended: mean | sd |");
    println!("|---|---:|---:|---:|");
    let mut bands = Vec::new();
    for (lo, hi) in [
        (0.0, 0.3),
        (0.3, 1.0),
        (1.0, 3.0),
        (3.0, 10.0),
        (10.0, 200.0),
    ] {
        let d: Vec<f64> = pairs
            .iter()
            .filter(|(e, _)| (lo..hi).contains(e))
            .map(|(_, d)| *d)
            .collect();
        let n = d.len().max(1) as f64;
        let mean = d.iter().sum::<f64>() / n;
        let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        println!("| {lo}–{hi} | {} | {mean:+.4} | {sd:.4} |", d.len());
        bands.push((lo, mean, sd, d.len()));
    }
    // Where the offset matters, 0.3 to 3 m/s² above the floor (beyond, it is under 1 % of
    // the excess), the offset infer takes off is the detector's within 0.015 m/s², and the
    // noise about it under a tenth of the excess.
    for &(lo, mean, sd, n) in &bands {
        if (0.3..3.0).contains(&lo) && n > 30 {
            assert!(
                (mean - reading.offset_mps2).abs() < 0.015,
                "band from {lo}: mean offset {mean:.4} against {}",
                reading.offset_mps2
            );
            assert!(
                sd < 0.1 * reading.censor_mps2 + 0.01,
                "band from {lo}: sd {sd:.4}"
            );
        }
    }
}
