//! `contingency monitor`: handshake with an IMU access point, stream, and show per sensor the
//! sample rate (from the sensors' own timestamps), the counters and the last sample.

use crate::cli::output::OutputError;
use contingency_drivers::ap_config::ApConfig;
use contingency_drivers::imu_ap::{AccessPointDriver, ApEvent, StartError, Totals};
use contingency_drivers::transport::{Address, AddressError};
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
    /// The address is not one.
    #[error(transparent)]
    Address(#[from] AddressError),
    /// The IMU options.
    #[error(transparent)]
    Imu(#[from] super::imu::ImuArgsError),
    /// LSL streams that cannot be read.
    #[error("cannot read the LSL streams {address}: {source}")]
    Lsl {
        /// Their address.
        address: String,
        /// Why.
        source: contingency_drivers::lsl::ap::LslStreamError,
    },
    /// No `--imu`.
    #[error("monitor needs the device: --imu ADDRESS")]
    NoImu,
    /// Nothing streamed in the time given.
    #[error("no sample from {address} in {seconds} s")]
    NoSamples {
        /// The device.
        address: String,
        /// How long it was given.
        seconds: f64,
    },
    /// The driver could not start.
    #[error(transparent)]
    Start(#[from] StartError),
    /// What the command writes could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// Stream from an IMU access point and show what arrives.
///
/// Handshakes (identify, list sensors, configure 128 Hz with every paired sensor, start),
/// then prints every second, per sensor, the sample rate measured on the sensors' own
/// timestamps, frames, gaps (records missing by the counter), the last counter and
/// acceleration, and the corrupt-candidate, skipped-byte and reconnect counts. A device
/// that vanishes is reopened with back-off until it returns.
#[derive(Debug, Clone, clap::Args)]
pub struct MonitorArgs {
    /// The IMU: serial:PATH[:BAUD] (`hw-sim devices` makes DIR/imu0), tcp://HOST:PORT, or
    /// LSL streams lsl:NAME (see `run --help`). A capture is not a device: `decode imu` or
    /// `replay` reads it.
    #[command(flatten)]
    pub imu: super::imu::ImuArgs,
    /// How long to stream, seconds of wall time (above 0, at most a day).
    #[arg(long, allow_negative_numbers = true, default_value_t = 10.0, value_parser = parse_seconds)]
    pub seconds: f64,
    /// Print only a final summary `{"sensors":[{"id":..,"rate_hz":..,"frames":..,
    /// "gaps":..}],"corrupt":..,"reconnects":..}`.
    #[arg(long)]
    pub json: bool,
}

/// A monitoring time: a number of seconds above 0 and at most a day.
fn parse_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s > 0.0 && s <= 86_400.0 => Ok(s),
        _ => Err(format!(
            "`{text}` is not a time above 0 and at most 86400 s"
        )),
    }
}

/// `contingency monitor`: the exit status, the error on standard error.
pub fn exec(args: &MonitorArgs) -> std::process::ExitCode {
    let mut stdout = io::stdout().lock();
    let result = args
        .imu
        .address()
        .map_err(MonitorError::from)
        .and_then(|a| a.ok_or(MonitorError::NoImu))
        .and_then(|a| a.parse::<Address>().map_err(MonitorError::from))
        .and_then(|address| run(address, args.seconds, args.json, &mut stdout));
    super::exit(result, |e| match e {
        MonitorError::Output(e) => Some(e),
        _ => None,
    })
}

/// What the driver's callbacks keep, shared with the printing loop.
#[derive(Debug, Default)]
struct Watched {
    seen: Mutex<BTreeMap<u16, Seen>>,
    events: Mutex<Vec<ApEvent>>,
}

impl Watched {
    fn seen(&self) -> std::sync::MutexGuard<'_, BTreeMap<u16, Seen>> {
        self.seen.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn note(&self, sample: &SampleRepr) {
        self.seen()
            .entry(sample.sensor_id)
            .and_modify(|x| {
                x.last = *sample;
                x.count += 1;
            })
            .or_insert(Seen {
                first_us: sample.timestamp_us,
                last: *sample,
                count: 1,
            });
    }

    /// Prints the connection events since the last call, then a line per sensor.
    fn print(&self, totals: &Totals, out: &mut dyn Write) -> io::Result<()> {
        let events: Vec<ApEvent> = self
            .events
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .drain(..)
            .collect();
        for event in events {
            print_event(&event, out)?;
        }
        let seen = self.seen();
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
        )
    }

    fn summary(&self, totals: &Totals) -> MonitorSummary {
        let seen = self.seen();
        MonitorSummary {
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
        }
    }
}

fn print_event(event: &ApEvent, out: &mut dyn Write) -> io::Result<()> {
    match event {
        ApEvent::Streaming {
            identity,
            sensors,
            reopened,
            adapter,
        } => writeln!(
            out,
            "{} access point {:08x} (protocol {}), streaming sensors {sensors:?}{}",
            if *reopened { "reopened:" } else { "connected:" },
            identity.serial_number,
            identity.protocol_version,
            adapter.as_ref().map(adapter_said).unwrap_or_default(),
        ),
        ApEvent::Lost { reason } => writeln!(out, "lost: {reason}"),
        ApEvent::Retrying { reason } => writeln!(out, "retrying: {reason}"),
    }
}

/// What the monitor says of a USB-serial adapter: its latency timer, found and now.
fn adapter_said(a: &contingency_drivers::usb_serial::UsbSerial) -> String {
    let timer = match (a.latency_timer_found_ms, a.latency_timer_ms) {
        (Some(found), Some(now)) if found != now => format!("latency timer {found} → {now} ms"),
        (_, Some(now)) => format!("latency timer {now} ms"),
        _ => "no latency timer".to_owned(),
    };
    let flag = if a.low_latency { ", low_latency" } else { "" };
    format!(
        "; USB-serial adapter {} ({}), {timer}{flag}",
        a.tty, a.driver
    )
}

/// Runs the monitor for `seconds` of wall time.
pub fn run(
    address: Address,
    seconds: f64,
    json: bool,
    out: &mut dyn Write,
) -> Result<MonitorSummary, MonitorError> {
    let mut config = ApConfig::default();
    if let Address::Lsl(source) = &address {
        // A stream that is not there, or not an IMU's, is said now, not retried.
        let wait = Duration::try_from_secs_f64(seconds.min(10.0)).unwrap_or(Duration::ZERO);
        contingency_drivers::lsl::ap::configure(source, wait, &mut config).map_err(|source| {
            MonitorError::Lsl {
                address: address.to_string(),
                source,
            }
        })?;
    }
    let name = address.to_string();
    let watched = Arc::new(Watched::default());
    let (on_sample, on_event) = (Arc::clone(&watched), Arc::clone(&watched));
    let driver = AccessPointDriver::start(
        address,
        config,
        move |sample: &SampleRepr| on_sample.note(sample),
        move |event| {
            let mut events = on_event
                .events
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            events.push(event);
        },
    )?;
    let end = Instant::now() + Duration::try_from_secs_f64(seconds).unwrap_or(Duration::ZERO);
    while Instant::now() < end {
        std::thread::sleep(
            Duration::from_secs(1).min(end.saturating_duration_since(Instant::now())),
        );
        if !json {
            watched.print(&driver.totals(), out)?;
        }
    }
    let totals = driver.totals();
    drop(driver);
    let summary = watched.summary(&totals);
    if summary.sensors.is_empty() {
        return Err(MonitorError::NoSamples {
            address: name,
            seconds,
        });
    }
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

crate::cli::output::stdout_error!(MonitorError);
