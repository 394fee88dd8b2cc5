//! The IMU access-point driver: open the link, identify, list sensors, configure, start; then a
//! dedicated reader thread decodes with the protocol crate's decoder and hands every sample to
//! the caller (who pushes it into the pipeline's SPSC ring) without blocking. It counts
//! frames and sample gaps per sensor, corrupt candidates and skipped bytes, detects a vanished
//! device (read error, end of stream, silence), reports it, and reopens with back-off until
//! the device returns, then handshakes again — without the program restarting.
//!
//! The reader's counters are atomics, so the sample path takes no lock.

use crate::capture::CaptureWriter;
use crate::transport::{Address, Link};
use contingency_protocol::imu::{
    ConfigureRepr, Decoder, Event, IdentityRepr, Kind, List, MAX_FRAME_LEN, OutputRate, ReplyCode,
    Repr, SampleRepr,
};
use std::io::{self, Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The most sensors an access point streams (docs/imu-protocol.md).
pub const MAX_SENSORS: usize = 32;
/// First wait before reopening a vanished device.
pub const FIRST_BACKOFF: Duration = Duration::from_millis(50);
/// Longest wait between reopen attempts.
pub const MAX_BACKOFF: Duration = Duration::from_millis(400);

/// Where the reader thread hands on samples: every sample as it is decoded, and a call after
/// each read that delivered samples (a consumer can be woken once per burst, not once per
/// sample). Any `FnMut(&SampleRepr)` is one that ignores the ends of reads.
pub trait SampleSink: Send + 'static {
    /// A sample frame, decoded.
    fn sample(&mut self, sample: &SampleRepr);
    /// The samples of one read have all been handed on.
    fn end_of_read(&mut self) {}
}

impl<F: FnMut(&SampleRepr) + Send + 'static> SampleSink for F {
    fn sample(&mut self, sample: &SampleRepr) {
        self(sample);
    }
}

/// What to ask the access point for.
#[derive(Debug, Clone, PartialEq)]
pub struct ApConfig {
    /// Output rate.
    pub rate: OutputRate,
    /// Sensors to stream; every paired one when `None`.
    pub sensors: Option<Vec<u16>>,
    /// No sample for this long while streaming means the device vanished.
    pub silence: Duration,
    /// How long to wait for the answer to a command before repeating it.
    pub answer_timeout: Duration,
    /// How often a command is sent before the handshake gives up.
    pub attempts: u32,
    /// Record every byte read, with its arrival time, into this pcapng capture.
    pub capture: Option<std::path::PathBuf>,
}

impl Default for ApConfig {
    fn default() -> ApConfig {
        ApConfig {
            rate: OutputRate::Hz128,
            sensors: None,
            silence: Duration::from_secs(1),
            answer_timeout: Duration::from_millis(300),
            attempts: 3,
            capture: None,
        }
    }
}

/// Why the handshake failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HandshakeError {
    /// The link could not be opened.
    #[error("cannot open {address}: {reason}")]
    Open {
        /// The device.
        address: String,
        /// What the system said.
        reason: String,
    },
    /// No answer to a command after every attempt.
    #[error("{address}: no answer to {command} after {attempts} attempts")]
    NoAnswer {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
        /// Attempts made.
        attempts: u32,
    },
    /// The access point refused a command.
    #[error("{address}: {command} refused: {code:?}")]
    Refused {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
        /// Its reply code.
        code: ReplyCode,
    },
    /// An access point speaking a protocol version below 1.
    #[error("{address}: protocol version {0} is below 1", .version)]
    Version {
        /// The device.
        address: String,
        /// Its version.
        version: u8,
    },
    /// Reading or writing failed.
    #[error("{address}: {reason}")]
    Io {
        /// The device.
        address: String,
        /// What failed.
        reason: String,
    },
}

/// A connection change, for the caller's event log.
#[derive(Debug, Clone, PartialEq)]
pub enum ApEvent {
    /// Handshake done, streaming.
    Streaming {
        /// The access point's identity.
        identity: IdentityRepr,
        /// The sensors streaming.
        sensors: Vec<u16>,
        /// Whether this is a reopening after a loss.
        reopened: bool,
    },
    /// The device vanished.
    Lost {
        /// Why.
        reason: String,
    },
    /// A reopen attempt failed (the device is still away).
    Retrying {
        /// Why it failed.
        reason: String,
    },
}

/// Per-sensor counters, lock-free.
#[derive(Debug, Default)]
pub struct SensorCounters {
    id: AtomicU32,
    frames: AtomicU64,
    gaps: AtomicU64,
    last_counter: AtomicU64,
}

/// The reader's counters, shared with the caller.
#[derive(Debug)]
pub struct Counters {
    sensors: [SensorCounters; MAX_SENSORS],
    corrupt: AtomicU64,
    skipped_bytes: AtomicU64,
    reconnects: AtomicU64,
}

/// One sensor's totals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SensorTotals {
    /// Sensor id.
    pub id: u16,
    /// Sample frames received.
    pub frames: u64,
    /// Records missing by the counter (lost in the link or while the device was away).
    pub gaps: u64,
}

/// A snapshot of the counters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Totals {
    /// Per sensor, in the order first seen.
    pub sensors: Vec<SensorTotals>,
    /// Corrupt candidates.
    pub corrupt: u64,
    /// Bytes in no frame.
    pub skipped_bytes: u64,
    /// Times the device was reopened after vanishing.
    pub reconnects: u64,
}

/// `last_counter` holds counter + 1, so 0 means "none yet".
const NO_COUNTER: u64 = 0;

impl Counters {
    fn new() -> Counters {
        Counters {
            sensors: std::array::from_fn(|_| SensorCounters::default()),
            corrupt: AtomicU64::new(0),
            skipped_bytes: AtomicU64::new(0),
            reconnects: AtomicU64::new(0),
        }
    }

    /// The slot of sensor `id`, claiming a free one the first time.
    fn slot(&self, id: u16) -> Option<&SensorCounters> {
        let want = u32::from(id) + 1;
        for s in &self.sensors {
            let cur = s.id.load(Ordering::Relaxed);
            if cur == want {
                return Some(s);
            }
            if cur == 0
                && s.id
                    .compare_exchange(0, want, Ordering::Relaxed, Ordering::Relaxed)
                    .is_ok()
            {
                return Some(s);
            }
        }
        None
    }

    fn sample(&self, s: &SampleRepr) {
        let Some(slot) = self.slot(s.sensor_id) else {
            return;
        };
        slot.frames.fetch_add(1, Ordering::Relaxed);
        let last = slot
            .last_counter
            .swap(u64::from(s.counter) + 1, Ordering::Relaxed);
        if last != NO_COUNTER {
            // `last` is the previous counter + 1: the counter expected now.
            let expected = last & 0xffff_ffff;
            let missing = (u64::from(s.counter).wrapping_sub(expected)) & 0xffff_ffff;
            // A counter that went back (a restarted stream) is not a gap.
            if missing < 1 << 31 {
                slot.gaps.fetch_add(missing, Ordering::Relaxed);
            }
        }
    }

    /// The counters now.
    pub fn totals(&self) -> Totals {
        Totals {
            sensors: self
                .sensors
                .iter()
                .filter_map(|s| {
                    let id = s.id.load(Ordering::Relaxed);
                    (id != 0).then(|| SensorTotals {
                        id: (id - 1) as u16,
                        frames: s.frames.load(Ordering::Relaxed),
                        gaps: s.gaps.load(Ordering::Relaxed),
                    })
                })
                .collect(),
            corrupt: self.corrupt.load(Ordering::Relaxed),
            skipped_bytes: self.skipped_bytes.load(Ordering::Relaxed),
            reconnects: self.reconnects.load(Ordering::Relaxed),
        }
    }
}

/// A running access-point driver; stops (and closes the device) when dropped.
#[derive(Debug)]
pub struct AccessPointDriver {
    counters: Arc<Counters>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl AccessPointDriver {
    /// Starts the reader thread on `address`: it handshakes, streams, and reopens the device
    /// whenever it vanishes, until the driver is dropped. `on_sample` gets every sample frame
    /// (it must not block: push into a ring), `on_event` every connection change.
    pub fn start(
        address: Address,
        config: ApConfig,
        mut on_sample: impl SampleSink,
        mut on_event: impl FnMut(ApEvent) + Send + 'static,
    ) -> io::Result<AccessPointDriver> {
        let counters = Arc::new(Counters::new());
        let stop = Arc::new(AtomicBool::new(false));
        let (c, s) = (Arc::clone(&counters), Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name("imu-ap-reader".into())
            .spawn(move || run(&address, &config, &c, &s, &mut on_sample, &mut on_event))?;
        Ok(AccessPointDriver {
            counters,
            stop,
            thread: Some(thread),
        })
    }

    /// The counters now.
    pub fn totals(&self) -> Totals {
        self.counters.totals()
    }
}

impl Drop for AccessPointDriver {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn run(
    address: &Address,
    config: &ApConfig,
    counters: &Counters,
    stop: &AtomicBool,
    on_sample: &mut dyn SampleSink,
    on_event: &mut dyn FnMut(ApEvent),
) {
    let mut backoff = FIRST_BACKOFF;
    let mut reopened = false;
    let mut capture = match &config.capture {
        Some(path) => match CaptureWriter::create(path, &address.to_string()) {
            Ok(w) => Some(w),
            Err(e) => {
                on_event(ApEvent::Lost {
                    reason: format!("cannot create capture {}: {e}", path.display()),
                });
                return;
            }
        },
        None => None,
    };
    while !stop.load(Ordering::SeqCst) {
        match handshake(address, config, &mut capture) {
            Ok((link, identity, sensors)) => {
                if reopened {
                    counters.reconnects.fetch_add(1, Ordering::Relaxed);
                }
                on_event(ApEvent::Streaming {
                    identity,
                    sensors,
                    reopened,
                });
                backoff = FIRST_BACKOFF;
                let reason = stream(link, config, counters, stop, on_sample, &mut capture);
                if stop.load(Ordering::SeqCst) {
                    return;
                }
                on_event(ApEvent::Lost { reason });
                reopened = true;
            }
            Err(e) => {
                on_event(ApEvent::Retrying {
                    reason: e.to_string(),
                });
                reopened = true;
                let until = Instant::now() + backoff;
                while Instant::now() < until && !stop.load(Ordering::SeqCst) {
                    std::thread::sleep(Duration::from_millis(10));
                }
                backoff = (backoff * 2).min(MAX_BACKOFF);
            }
        }
    }
}

/// What the reader streams with.
struct Streaming<'a> {
    config: &'a ApConfig,
    counters: &'a Counters,
    stop: &'a AtomicBool,
    on_sample: &'a mut dyn SampleSink,
    capture: &'a mut Option<CaptureWriter>,
}

/// Reads until the device vanishes or the driver stops; returns why it ended. The capture is
/// flushed at the end, whatever ended it.
fn stream(
    mut link: Link,
    config: &ApConfig,
    counters: &Counters,
    stop: &AtomicBool,
    on_sample: &mut dyn SampleSink,
    capture: &mut Option<CaptureWriter>,
) -> String {
    let mut s = Streaming {
        config,
        counters,
        stop,
        on_sample,
        capture,
    };
    let reason = s.until_lost(&mut link);
    if let Some(c) = s.capture.as_mut() {
        let _ = c.flush();
    }
    reason
}

impl Streaming<'_> {
    fn until_lost(&mut self, link: &mut Link) -> String {
        let (config, counters, stop) = (self.config, self.counters, self.stop);
        let on_sample = &mut *self.on_sample;
        let capture = &mut *self.capture;
        let mut last_flush = Instant::now();
        let mut decoder = Decoder::new();
        let mut buf = [0u8; 4096];
        let mut last_sample = Instant::now();
        let mut seen = (0u64, 0u64);
        loop {
            if stop.load(Ordering::SeqCst) {
                // Leave the device idle for the next host; best effort.
                if let Some(w) = link.writer.as_mut() {
                    let _ = w
                        .write_all(&frame(&Repr::Stop { seq: 6 }))
                        .and_then(|()| w.flush());
                }
                (link.close)();
                return "stopped".into();
            }
            if last_sample.elapsed() > config.silence {
                (link.close)();
                return format!("no sample for {:?}", config.silence);
            }
            let n = match read_recorded(link, &mut buf, capture) {
                Ok(Some(n)) => n,
                Ok(None) => continue,
                Err(reason) => return reason,
            };
            if last_flush.elapsed() > Duration::from_secs(1) {
                if let Some(c) = capture.as_mut() {
                    let _ = c.flush();
                }
                last_flush = Instant::now();
            }
            let mut got_sample = false;
            decoder.feed(&buf[..n], |event| {
                if let Event::Frame {
                    repr: Repr::Sample(s),
                    ..
                } = event
                {
                    counters.sample(&s);
                    on_sample.sample(&s);
                    got_sample = true;
                }
            });
            if got_sample {
                last_sample = Instant::now();
                on_sample.end_of_read();
            }
            let stats = decoder.stats();
            counters
                .corrupt
                .fetch_add(stats.corrupt - seen.0, Ordering::Relaxed);
            counters
                .skipped_bytes
                .fetch_add(stats.skipped_bytes - seen.1, Ordering::Relaxed);
            seen = (stats.corrupt, stats.skipped_bytes);
        }
    }
}

/// One read from the device, recorded into the capture if there is one: `Ok(Some(n))` for
/// bytes, `Ok(None)` for a read that timed out or was interrupted (try again), `Err` with
/// the reason when the device is gone.
fn read_recorded(
    link: &mut Link,
    buf: &mut [u8],
    capture: &mut Option<CaptureWriter>,
) -> Result<Option<usize>, String> {
    match link.reader.read(buf) {
        Ok(0) => Err("end of stream".into()),
        Ok(n) => {
            // A capture that cannot be written must not stop the session: it is dropped.
            if capture
                .as_mut()
                .is_some_and(|c| c.write(std::time::SystemTime::now(), &buf[..n]).is_err())
            {
                *capture = None;
            }
            Ok(Some(n))
        }
        Err(e)
            if matches!(
                e.kind(),
                io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
            ) =>
        {
            Ok(None)
        }
        Err(e) => Err(format!("read failed: {e}")),
    }
}

fn frame(repr: &Repr<'_>) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = repr.emit(&mut buf).unwrap_or(0);
    buf[..n].to_vec()
}

/// Opens the device and runs the session flow up to `start`.
fn handshake(
    address: &Address,
    config: &ApConfig,
    capture: &mut Option<CaptureWriter>,
) -> Result<(Link, IdentityRepr, Vec<u16>), HandshakeError> {
    let name = address.to_string();
    let mut link = address
        .open(Duration::from_secs(2))
        .map_err(|e| HandshakeError::Open {
            address: name.clone(),
            reason: e.to_string(),
        })?;
    let mut decoder = Decoder::new();
    let mut exchange =
        |link: &mut Link, command: &Repr<'_>, seq: u16| -> Result<Answer, HandshakeError> {
            let kind = command.kind();
            let bytes = frame(command);
            for _ in 0..config.attempts {
                let writer = link.writer.as_mut().ok_or_else(|| HandshakeError::Io {
                    address: name.clone(),
                    reason: "the link cannot be written".into(),
                })?;
                writer
                    .write_all(&bytes)
                    .and_then(|()| writer.flush())
                    .map_err(|e| HandshakeError::Io {
                        address: name.clone(),
                        reason: format!("write failed: {e}"),
                    })?;
                let deadline = Instant::now() + config.answer_timeout;
                let mut buf = [0u8; 1024];
                while Instant::now() < deadline {
                    let n = match read_recorded(link, &mut buf, capture) {
                        Ok(Some(n)) => n,
                        Ok(None) => continue,
                        Err(reason) => {
                            return Err(HandshakeError::Io {
                                address: name.clone(),
                                reason,
                            });
                        }
                    };
                    let mut answer = None;
                    decoder.feed(&buf[..n], |event| {
                        if let Event::Frame { repr, .. } = event {
                            answer = answer.take().or_else(|| Answer::of(&repr, seq, kind));
                        }
                    });
                    if let Some(a) = answer {
                        return Ok(a);
                    }
                }
            }
            Err(HandshakeError::NoAnswer {
                address: name.clone(),
                command: kind,
                attempts: config.attempts,
            })
        };
    let refused = |command, code| HandshakeError::Refused {
        address: address.to_string(),
        command,
        code,
    };
    let unexpected = |command: Kind| HandshakeError::Io {
        address: address.to_string(),
        reason: format!("unexpected answer to {command}"),
    };
    let identity = match exchange(&mut link, &Repr::Identify { seq: 1 }, 1)? {
        Answer::Identity(i) => i,
        Answer::Reply(code) => return Err(refused(Kind::Identify, code)),
        Answer::Sensors(_) => return Err(unexpected(Kind::Identify)),
    };
    if identity.protocol_version < 1 {
        return Err(HandshakeError::Version {
            address: address.to_string(),
            version: identity.protocol_version,
        });
    }
    let paired = match exchange(&mut link, &Repr::ListSensors { seq: 2 }, 2)? {
        Answer::Sensors(ids) => ids,
        Answer::Reply(code) => return Err(refused(Kind::ListSensors, code)),
        Answer::Identity(_) => return Err(unexpected(Kind::ListSensors)),
    };
    let sensors = config.sensors.clone().unwrap_or(paired);
    let configure = Repr::Configure(ConfigureRepr {
        seq: 4,
        rate: config.rate,
        sensors: List::Items(&sensors),
    });
    // A device another host left streaming is stopped first (stop is idempotent).
    let steps = [
        (Repr::Stop { seq: 3 }, 3u16),
        (configure, 4),
        (Repr::Start { seq: 5 }, 5),
    ];
    for (command, seq) in steps {
        let kind = command.kind();
        match exchange(&mut link, &command, seq)? {
            Answer::Reply(ReplyCode::Ack) => {}
            Answer::Reply(code) => return Err(refused(kind, code)),
            _ => return Err(unexpected(kind)),
        }
    }
    Ok((link, identity, sensors))
}

enum Answer {
    Identity(IdentityRepr),
    Sensors(Vec<u16>),
    Reply(ReplyCode),
}

impl Answer {
    /// The answer to command `kind` with `seq`, if `repr` is it.
    fn of(repr: &Repr<'_>, seq: u16, kind: Kind) -> Option<Answer> {
        match (repr, kind) {
            (Repr::Identity(i), Kind::Identify) if i.seq == seq => Some(Answer::Identity(*i)),
            (Repr::DeviceList(d), Kind::ListSensors) if d.seq == seq => Some(Answer::Sensors(
                d.sensors.iter().map(|s| s.sensor_id).collect(),
            )),
            (Repr::Reply(r), _) if r.seq == seq && r.command == kind => {
                // A nack to identify or list_sensors is a reply too.
                if matches!(kind, Kind::Identify | Kind::ListSensors) && r.code == ReplyCode::Ack {
                    None
                } else {
                    Some(Answer::Reply(r.code))
                }
            }
            _ => None,
        }
    }
}
