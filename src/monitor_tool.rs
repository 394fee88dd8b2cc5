//! `contingency monitor`: handshake with an IMU access point, stream, and show per sensor the
//! sample rate (from the sensors' own timestamps), the counters and the last sample.

use contingency_drivers::imu_ap::{AccessPointDriver, ApConfig, ApEvent, StartError};
use contingency_drivers::transport::Address;
use contingency_protocol::imu::SampleRepr;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{self, Write};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// One sensor's line of the `--json` summary.
#[derive(Debug, Serialize)]
pub struct SensorSummary {
    /// Sensor id.
    pub id: u16,
    /// Records per second of sensor time over the run.
    pub rate_hz: f64,
    /// Sample frames received.
    pub frames: u64,
    /// Records missing by the counter.
    pub gaps: u64,
}

/// The `--json` summary.
#[derive(Debug, Serialize)]
pub struct MonitorSummary {
    /// Per sensor.
    pub sensors: Vec<SensorSummary>,
    /// Corrupt candidates.
    pub corrupt: u64,
    /// Times the device was reopened.
    pub reconnects: u64,
}

/// What the sample callback keeps per sensor: first and last timestamp, the last sample.
#[derive(Debug, Clone, Copy)]
struct Seen {
    first_us: u64,
    last: SampleRepr,
    count: u64,
}

/// Why the monitor stopped early.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    /// The driver could not start.
    #[error(transparent)]
    Start(#[from] StartError),
    /// Standard output failed.
    #[error("cannot write output: {0}")]
    Output(#[from] io::Error),
}

/// Runs the monitor for `seconds` of wall time.
pub fn run(
    address: Address,
    seconds: f64,
    json: bool,
    out: &mut dyn Write,
) -> Result<MonitorSummary, MonitorError> {
    let seen: Arc<Mutex<BTreeMap<u16, Seen>>> = Arc::default();
    let events: Arc<Mutex<Vec<ApEvent>>> = Arc::default();
    let (s, e) = (Arc::clone(&seen), Arc::clone(&events));
    let driver = AccessPointDriver::start(
        address,
        ApConfig::default(),
        move |sample: &SampleRepr| {
            let mut seen = s.lock().unwrap_or_else(PoisonError::into_inner);
            seen.entry(sample.sensor_id)
                .and_modify(|x| {
                    x.last = *sample;
                    x.count += 1;
                })
                .or_insert(Seen {
                    first_us: sample.timestamp_us,
                    last: *sample,
                    count: 1,
                });
        },
        move |event| e.lock().unwrap_or_else(PoisonError::into_inner).push(event),
    )
    .map_err(MonitorError::Start)?;
    let end = Instant::now() + Duration::from_secs_f64(seconds.max(0.0));
    while Instant::now() < end {
        std::thread::sleep(
            Duration::from_secs(1).min(end.saturating_duration_since(Instant::now())),
        );
        if json {
            continue;
        }
        for event in events
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .drain(..)
        {
            match event {
                ApEvent::Streaming {
                    identity,
                    sensors,
                    reopened,
                } => writeln!(
                    out,
                    "{} access point {:08x} (protocol {}), streaming sensors {sensors:?}",
                    if reopened { "reopened:" } else { "connected:" },
                    identity.serial_number,
                    identity.protocol_version
                )?,
                ApEvent::Lost { reason } => writeln!(out, "lost: {reason}")?,
                ApEvent::Retrying { reason } => writeln!(out, "retrying: {reason}")?,
            }
        }
        let totals = driver.totals();
        let seen = seen.lock().unwrap_or_else(PoisonError::into_inner);
        for t in &totals.sensors {
            if let Some(x) = seen.get(&t.id) {
                writeln!(
                    out,
                    "sensor {:>5}  {:>7.2} Hz  frames {:>7}  gaps {:>5}  counter {:>8}  accel [{:>7.2} {:>7.2} {:>7.2}] m/s²",
                    t.id,
                    rate(x),
                    t.frames,
                    t.gaps,
                    x.last.counter,
                    x.last.accel[0],
                    x.last.accel[1],
                    x.last.accel[2]
                )?;
            }
        }
        writeln!(
            out,
            "corrupt {}  skipped bytes {}  reconnects {}",
            totals.corrupt, totals.skipped_bytes, totals.reconnects
        )?;
    }
    let totals = driver.totals();
    drop(driver);
    let seen = seen.lock().unwrap_or_else(PoisonError::into_inner);
    let summary = MonitorSummary {
        sensors: totals
            .sensors
            .iter()
            .map(|t| SensorSummary {
                id: t.id,
                rate_hz: seen.get(&t.id).map_or(0.0, rate),
                frames: t.frames,
                gaps: t.gaps,
            })
            .collect(),
        corrupt: totals.corrupt,
        reconnects: totals.reconnects,
    };
    if json {
        serde_json::to_writer(&mut *out, &summary).map_err(io::Error::from)?;
        writeln!(out)?;
    }
    out.flush()?;
    Ok(summary)
}

/// Records per second of sensor time: (count − 1) intervals over the time they span.
fn rate(x: &Seen) -> f64 {
    let span = x.last.timestamp_us.saturating_sub(x.first_us);
    if span == 0 {
        0.0
    } else {
        (x.count - 1) as f64 * 1e6 / span as f64
    }
}
