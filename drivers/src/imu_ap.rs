//! The IMU access-point driver: open the link, identify, list sensors, configure, start; then a
//! dedicated reader thread decodes with the protocol crate's decoder and hands every sample to
//! the caller (who pushes it into the pipeline's SPSC ring) without blocking. It counts
//! frames and sample gaps per sensor, corrupt candidates and skipped bytes, detects a vanished
//! device (read error, end of stream, silence), reports it, and reopens with back-off until
//! the device returns, then handshakes again — without the program restarting.
//!
//! The reader's counters are atomics, so the sample path takes no lock.

use crate::ap_config::ApConfig;
use crate::capture::CaptureWriter;
use crate::link::Link;
use crate::transport::Address;
use contingency_protocol::imu::{
    AckRead, ConfigureRepr, CounterStep, Decoder, Event, FrameError, IdentityRepr, Kind, List,
    MAX_FRAME_LEN, MAX_SENSORS, OutputRate, ReplyCode, Repr, SAMPLE_FRAME_LEN, SampleRepr,
    SensorInfo, StreamFlow,
};
use std::io::{self, Read, Write};
use std::os::fd::AsFd;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The sequence number of the handshake's `start`.
const START_SEQ: u16 = 5;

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
    /// Whether nothing the consumer must answer quickly is under way (for a session: the legs
    /// are still), so that the reader may let a few records gather before it reads again
    /// ([`QUIET_READ_PAUSE`]).
    fn unhurried(&self) -> bool {
        false
    }
    /// A link was opened and streams: bytes arriving on `ready` are what the reader will
    /// read next (for a consumer that waits together with the reader; see [`crate::wake`]).
    fn streaming_on(&mut self, _ready: std::os::fd::BorrowedFd<'_>) {}
}

impl<F: FnMut(&SampleRepr) + Send + 'static> SampleSink for F {
    fn sample(&mut self, sample: &SampleRepr) {
        self(sample);
    }
}

/// Why the driver could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The capture file could not be created.
    #[error("cannot create the capture {path}: {source}")]
    CaptureFile {
        /// The file.
        path: std::path::PathBuf,
        /// What the system said.
        source: io::Error,
    },
    /// The reader thread could not be started.
    #[error("cannot start the access-point reader: {0}")]
    Thread(#[source] io::Error),
}

/// Why a link that was streaming (or answering the handshake) ended.
#[derive(Debug, thiserror::Error)]
pub enum LinkLost {
    /// The device closed the link.
    #[error("end of stream")]
    EndOfStream,
    /// A read failed.
    #[error("read failed: {0}")]
    Read(#[source] io::Error),
    /// No sample frame for this long while streaming.
    #[error("no sample for {0:?}")]
    Silent(Duration),
}

/// Why the handshake failed.
#[derive(Debug, thiserror::Error)]
pub enum HandshakeError {
    /// The link could not be opened.
    #[error("cannot open {address}: {source}")]
    Open {
        /// The device.
        address: String,
        /// What the system said.
        source: io::Error,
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
    /// An answer of the wrong kind to a command.
    #[error("{address}: unexpected answer to {command}")]
    Unexpected {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
    },
    /// An access point speaking a protocol version below 1.
    #[error("{address}: protocol version {version} is below 1")]
    Version {
        /// The device.
        address: String,
        /// Its version.
        version: u8,
    },
    /// A command could not be encoded (a sensor selection longer than the protocol allows).
    #[error("{address}: cannot encode {command}: {source}")]
    Emit {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
        /// What the encoder said.
        source: FrameError,
    },
    /// Writing a command failed.
    #[error("{address}: cannot send {command}: {source}")]
    Write {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
        /// What the system said.
        source: io::Error,
    },
    /// The link went away while waiting for an answer.
    #[error("{address}: lost while waiting for the answer to {command}: {source}")]
    Lost {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
        /// What ended the link.
        source: LinkLost,
    },
}

/// A connection change, for the caller's event log.
#[derive(Debug)]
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
        reason: LinkLost,
    },
    /// A reopen attempt failed (the device is still away).
    Retrying {
        /// Why it failed.
        reason: HandshakeError,
    },
}

/// Per-sensor counters, lock-free.
#[derive(Debug, Default)]
pub struct SensorCounters {
    id: AtomicU32,
    frames: AtomicU64,
    gaps: AtomicU64,
    last_counter: AtomicU64,
    last_us: AtomicU64,
    /// Battery and signal from the access point's last sensor list: bit 16 set when known,
    /// battery percent in bits 8..16, RSSI (i8 as u8) in bits 0..8.
    link: AtomicU32,
}

/// The reader's counters, shared with the caller.
#[derive(Debug)]
pub struct Counters {
    sensors: [SensorCounters; MAX_SENSORS],
    corrupt: AtomicU64,
    skipped_bytes: AtomicU64,
    reconnects: AtomicU64,
    /// The configured output rate (a restart's loss is counted from the sync times).
    rate_hz: u16,
    /// Samples handed on.
    handed: AtomicU64,
    /// How much of the stream the capture holds.
    captured: Arc<CaptureProgress>,
}

/// How much of what the reader handed on its capture has passed to the system, shared with
/// the session: a checkpoint may count a sample once it is there. The reader passes its
/// capture on every second, and after the next read whenever a checkpoint asks.
#[derive(Debug)]
pub struct CaptureProgress {
    /// Samples handed on whose bytes are in the file (`u64::MAX` without a capture).
    held: AtomicU64,
    /// A checkpoint waits for the capture.
    wanted: AtomicBool,
}

impl CaptureProgress {
    /// Whether the capture holds the first `samples` samples handed on; if not, the reader
    /// is asked to pass it on after its next read.
    pub fn holds(&self, samples: u64) -> bool {
        let held = self.held.load(Ordering::Acquire) >= samples;
        if !held {
            self.wanted.store(true, Ordering::Release);
        }
        held
    }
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
    /// Battery, percent, as the access point's sensor list gave it at the last handshake.
    pub battery_pct: Option<u8>,
    /// Signal strength at the access point then, dBm.
    pub rssi_dbm: Option<i8>,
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

/// The capture passes its bytes to the system at least this often.
const CAPTURE_FLUSH_EVERY: Duration = Duration::from_secs(1);

/// ... and whenever it holds this much: a flush is a write of a few µs between reads rather
/// than one of tens of kB that a reward arriving meanwhile would wait for (the bench's
/// stream is 150 kB/s).
const CAPTURE_FLUSH_BYTES: usize = 8 * 1024;

/// How long the reader waits before its next read while its sink is unhurried
/// ([`SampleSink::unhurried`]) and the last read was no backlog: at 4 × 128 Hz two or three
/// records' worth of bytes then come in one read instead of one in each, and the reader,
/// whose wake-ups were most of a session's CPU, is woken a third as often. The first record
/// that moves after the still time is up to that much later, as is its reward if it crosses
/// θ at once (BENCHMARKS.md, issue 19).
pub const QUIET_READ_PAUSE: Duration = Duration::from_millis(20);

/// The most bytes a pause lets gather: half of Linux's 4 KiB terminal read buffer, so no
/// serial link's bytes are lost to a pause however fast it streams.
const QUIET_PAUSE_BYTES: usize = 2048;

/// The pause before the next read while the sink is unhurried, for `sensors` at `rate`: at
/// most [`QUIET_READ_PAUSE`], and short enough that the link's bytes stay under
/// [`QUIET_PAUSE_BYTES`]; zero when the pause would be under a millisecond.
fn quiet_pause(sensors: usize, rate: OutputRate) -> Duration {
    let bytes_per_s = (sensors.max(1) * SAMPLE_FRAME_LEN) as f64 * f64::from(rate.hz());
    let pause =
        Duration::from_secs_f64(QUIET_PAUSE_BYTES as f64 / bytes_per_s).min(QUIET_READ_PAUSE);
    if pause < Duration::from_millis(1) {
        Duration::ZERO
    } else {
        pause
    }
}

/// `last_counter` holds counter + 1, so 0 means "none yet".
const NO_COUNTER: u64 = 0;

impl Counters {
    fn new(rate_hz: u16, capturing: bool) -> Counters {
        Counters {
            rate_hz,
            handed: AtomicU64::new(0),
            captured: Arc::new(CaptureProgress {
                held: AtomicU64::new(if capturing { 0 } else { u64::MAX }),
                wanted: AtomicBool::new(false),
            }),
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

    /// Keeps what the access point's sensor list says of each sensor's battery and signal.
    fn note_link(&self, paired: &[SensorInfo]) {
        for info in paired {
            if let Some(slot) = self.slot(info.sensor_id) {
                let link = 1 << 16
                    | u32::from(info.battery_pct) << 8
                    | u32::from(info.rssi_dbm.to_le_bytes()[0]);
                slot.link.store(link, Ordering::Relaxed);
            }
        }
    }

    fn sample(&self, s: &SampleRepr) {
        self.handed.fetch_add(1, Ordering::Relaxed);
        let Some(slot) = self.slot(s.sensor_id) else {
            return;
        };
        slot.frames.fetch_add(1, Ordering::Relaxed);
        let last = slot
            .last_counter
            .swap(u64::from(s.counter) + 1, Ordering::Relaxed);
        if last != NO_COUNTER {
            let previous = (last - 1) as u32;
            let previous_us = slot.last_us.load(Ordering::Relaxed);
            let lost = CounterStep::between(previous, s.counter).lost_at(
                previous_us,
                s.timestamp_us,
                self.rate_hz,
            );
            slot.gaps.fetch_add(u64::from(lost), Ordering::Relaxed);
        }
        slot.last_us.store(s.timestamp_us, Ordering::Relaxed);
    }

    /// Passes what the capture holds to the system, after the samples were handed on (the
    /// flush is off the sample's way), and says up to which sample it holds them. A capture
    /// that cannot be written is dropped: the session goes on without it.
    fn flush_capture(&self, capture: &mut Option<CaptureWriter>) {
        let handed = self.handed.load(Ordering::Relaxed);
        let Some(writer) = capture.as_mut() else {
            return;
        };
        let held = match writer.flush() {
            Ok(()) => handed,
            Err(_) => {
                *capture = None;
                u64::MAX
            }
        };
        self.captured.held.store(held, Ordering::Release);
    }

    /// The counters now.
    pub fn totals(&self) -> Totals {
        Totals {
            sensors: self
                .sensors
                .iter()
                .filter_map(|s| {
                    let id = s.id.load(Ordering::Relaxed);
                    let link = s.link.load(Ordering::Relaxed);
                    let known = link & (1 << 16) != 0;
                    (id != 0).then(|| SensorTotals {
                        id: (id - 1) as u16,
                        frames: s.frames.load(Ordering::Relaxed),
                        gaps: s.gaps.load(Ordering::Relaxed),
                        battery_pct: known.then_some((link >> 8) as u8),
                        rssi_dbm: known.then_some(link as u8 as i8),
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
    /// (it must not block: push into a ring), `on_event` every connection change. A `file:`
    /// address is refused (a capture has no one to answer the handshake), and so is a capture
    /// file that cannot be created.
    pub fn start(
        address: Address,
        config: ApConfig,
        mut on_sample: impl SampleSink,
        mut on_event: impl FnMut(ApEvent) + Send + 'static,
    ) -> Result<AccessPointDriver, StartError> {
        let mut capture = match &config.capture {
            Some(path) => Some(CaptureWriter::create(path, &address.to_string()).map_err(
                |source| StartError::CaptureFile {
                    path: path.clone(),
                    source,
                },
            )?),
            None => None,
        };
        let counters = Arc::new(Counters::new(config.rate.hz(), config.capture.is_some()));
        let stop = Arc::new(AtomicBool::new(false));
        let (c, s) = (Arc::clone(&counters), Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name("imu-ap-reader".into())
            .spawn(move || {
                let mut reader = Reader {
                    address: &address,
                    config: &config,
                    counters: &c,
                    stop: &s,
                    on_sample: &mut on_sample,
                    capture: &mut capture,
                };
                reader.run(&mut on_event);
            })
            .map_err(StartError::Thread)?;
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

    /// How much of what was handed on the capture holds ([`CaptureProgress`]).
    pub fn captured(&self) -> Arc<CaptureProgress> {
        Arc::clone(&self.counters.captured)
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

/// The reader thread's state: what it reads from, where samples and bytes go.
struct Reader<'a> {
    address: &'a Address,
    config: &'a ApConfig,
    counters: &'a Counters,
    stop: &'a AtomicBool,
    on_sample: &'a mut dyn SampleSink,
    capture: &'a mut Option<CaptureWriter>,
}

impl Reader<'_> {
    fn stopped(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// Handshakes and streams, reopening with back-off, until the driver stops.
    fn run(&mut self, on_event: &mut dyn FnMut(ApEvent)) {
        let mut backoff = FIRST_BACKOFF;
        let mut reopened = false;
        while !self.stopped() {
            match handshake(self.address, self.config, self.capture) {
                Ok(Streaming {
                    mut link,
                    identity,
                    sensors,
                    paired,
                    mut decoder,
                    mut flow,
                    early,
                }) => {
                    // LSL streams tell nothing of batteries or radio.
                    if !matches!(self.address, Address::Lsl(_)) {
                        self.counters.note_link(&paired);
                    }
                    if reopened {
                        self.counters.reconnects.fetch_add(1, Ordering::Relaxed);
                    }
                    let pause = quiet_pause(sensors.len(), self.config.rate);
                    on_event(ApEvent::Streaming {
                        identity,
                        sensors,
                        reopened,
                    });
                    backoff = FIRST_BACKOFF;
                    if let Some(ready) = &link.ready {
                        self.on_sample.streaming_on(ready.as_fd());
                    }
                    for s in &early {
                        self.counters.sample(s);
                        self.on_sample.sample(s);
                    }
                    if !early.is_empty() {
                        self.on_sample.end_of_read();
                    }
                    self.counters.flush_capture(self.capture);
                    let lost = self.until_lost(&mut link, &mut decoder, &mut flow, pause);
                    self.counters.flush_capture(self.capture);
                    match lost {
                        Some(reason) => on_event(ApEvent::Lost { reason }),
                        None => return,
                    }
                    reopened = true;
                }
                Err(reason) => {
                    on_event(ApEvent::Retrying { reason });
                    reopened = true;
                    let until = Instant::now() + backoff;
                    while Instant::now() < until && !self.stopped() {
                        std::thread::sleep(Duration::from_millis(10));
                    }
                    backoff = (backoff * 2).min(MAX_BACKOFF);
                }
            }
        }
    }

    /// Reads until the device vanishes (returns why) or the driver stops (`None`: the device
    /// is told to stop, best effort, so the next host finds it idle).
    fn until_lost(
        &mut self,
        link: &mut Link,
        decoder: &mut Decoder,
        flow: &mut StreamFlow,
        pause: Duration,
    ) -> Option<LinkLost> {
        let mut buf = [0u8; 4096];
        // One clock read a read (the read's return) serves the capture, the silence and the
        // flush: each read of the clock was a few % of the reader's time.
        let mut now = Instant::now();
        let (mut last_sample, mut last_flush) = (now, now);
        let mut seen = (0u64, 0u64);
        loop {
            if self.stopped() {
                if let (Some(w), Ok(bytes)) = (link.writer.as_mut(), frame(&Repr::Stop { seq: 6 }))
                {
                    let _ = w.write_all(&bytes).and_then(|()| w.flush());
                }
                (link.close)();
                return None;
            }
            if now.saturating_duration_since(last_sample) > self.config.silence {
                (link.close)();
                return Some(LinkLost::Silent(self.config.silence));
            }
            let n = match read_recorded(link, &mut buf, self.capture) {
                Ok(Some((n, at))) => {
                    now = at;
                    n
                }
                Ok(None) => {
                    now = Instant::now();
                    continue;
                }
                Err(lost) => return Some(lost),
            };
            if self.hand_on(decoder, flow, &buf[..n]) {
                last_sample = now;
            }
            // After the samples went on, off the reward's way; not after every read (a write
            // per read is a system call a read more, for nothing a checkpoint needs).
            let wanted = self.counters.captured.wanted.swap(false, Ordering::AcqRel);
            let full = self
                .capture
                .as_ref()
                .is_some_and(|c| c.buffered() >= CAPTURE_FLUSH_BYTES);
            if wanted || full || now.saturating_duration_since(last_flush) > CAPTURE_FLUSH_EVERY {
                self.counters.flush_capture(self.capture);
                last_flush = now;
            }
            let stats = decoder.stats();
            let counters = self.counters;
            counters
                .corrupt
                .fetch_add(stats.corrupt - seen.0, Ordering::Relaxed);
            counters
                .skipped_bytes
                .fetch_add(stats.skipped_bytes - seen.1, Ordering::Relaxed);
            seen = (stats.corrupt, stats.skipped_bytes);
            // A read of more than a pause gathers is a backlog (after a reconnect, say):
            // read on without pausing until it is drained.
            if !pause.is_zero() && n < QUIET_PAUSE_BYTES && self.on_sample.unhurried() {
                std::thread::sleep(pause);
            }
        }
    }

    /// Decodes one read's bytes and hands on the stream's samples; whether there were any.
    fn hand_on(&mut self, decoder: &mut Decoder, flow: &mut StreamFlow, bytes: &[u8]) -> bool {
        let (counters, on_sample) = (self.counters, &mut *self.on_sample);
        let mut got_sample = false;
        decoder.feed(bytes, |event| {
            let Event::Frame { repr, .. } = event else {
                return;
            };
            if let (true, Repr::Sample(s)) = (flow.frame(&repr), &repr) {
                counters.sample(s);
                on_sample.sample(s);
                got_sample = true;
            }
        });
        if got_sample {
            on_sample.end_of_read();
        }
        got_sample
    }
}

/// One read from the device, recorded into the capture if there is one: `Ok(Some((n, at)))`
/// for `n` bytes that came at `at`, `Ok(None)` for a read that timed out or was interrupted
/// (try again), `Err` when the device is gone.
fn read_recorded(
    link: &mut Link,
    buf: &mut [u8],
    capture: &mut Option<CaptureWriter>,
) -> Result<Option<(usize, Instant)>, LinkLost> {
    match link.reader.read(buf) {
        Ok(0) => Err(LinkLost::EndOfStream),
        Ok(n) => {
            let at = Instant::now();
            // A capture that cannot be written must not stop the session: it is dropped.
            if capture
                .as_mut()
                .is_some_and(|c| c.write_at(at, &buf[..n]).is_err())
            {
                *capture = None;
            }
            Ok(Some((n, at)))
        }
        Err(e)
            if matches!(
                e.kind(),
                io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
            ) =>
        {
            Ok(None)
        }
        Err(e) => Err(LinkLost::Read(e)),
    }
}

/// A command's bytes.
fn frame(repr: &Repr<'_>) -> Result<Vec<u8>, FrameError> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = repr.emit(&mut buf)?;
    Ok(buf[..n].to_vec())
}

/// The host's side of the session flow on one open link: each command sent and its answer
/// awaited, repeated up to the configured attempts.
struct Handshake<'a> {
    address: String,
    link: Link,
    decoder: Decoder,
    /// Samples of the stream that came in the same read as the acknowledgement of `start`.
    early: Vec<SampleRepr>,
    /// Which samples are the stream's.
    flow: StreamFlow,
    config: &'a ApConfig,
    capture: &'a mut Option<CaptureWriter>,
}

/// A link that answered the handshake and streams: the decoder goes on from the handshake's
/// (a frame cut by the last read is completed by the next), and the samples that came in the
/// same read as the acknowledgement of `start` are handed on first.
struct Streaming {
    link: Link,
    identity: IdentityRepr,
    sensors: Vec<u16>,
    /// What the access point's sensor list said of each paired sensor.
    paired: Vec<SensorInfo>,
    decoder: Decoder,
    flow: StreamFlow,
    early: Vec<SampleRepr>,
}

/// Opens the device and runs the session flow up to `start`: identify, list the sensors,
/// stop (a device another host left streaming; stop is idempotent), configure, start.
fn handshake(
    address: &Address,
    config: &ApConfig,
    capture: &mut Option<CaptureWriter>,
) -> Result<Streaming, HandshakeError> {
    let link = address
        .open(Duration::from_secs(2))
        .map_err(|source| HandshakeError::Open {
            address: address.to_string(),
            source,
        })?;
    let mut h = Handshake {
        address: address.to_string(),
        link,
        decoder: Decoder::new(),
        early: Vec::new(),
        flow: StreamFlow::new(Some(START_SEQ), AckRead::HandsOn),
        config,
        capture,
    };
    let identity = match h.exchange(&Repr::Identify { seq: 1 }, 1)? {
        Answer::Identity(i) => i,
        other => return Err(h.wrong(Kind::Identify, other)),
    };
    if identity.protocol_version < 1 {
        return Err(HandshakeError::Version {
            address: h.address,
            version: identity.protocol_version,
        });
    }
    let paired = match h.exchange(&Repr::ListSensors { seq: 2 }, 2)? {
        Answer::Sensors(infos) => infos,
        other => return Err(h.wrong(Kind::ListSensors, other)),
    };
    let ids = paired.iter().map(|s| s.sensor_id).collect();
    let sensors = config.sensors.clone().unwrap_or(ids);
    let configure = Repr::Configure(ConfigureRepr {
        seq: 4,
        rate: config.rate,
        sensors: List::Items(&sensors),
    });
    for (command, seq) in [
        (Repr::Stop { seq: 3 }, 3),
        (configure, 4),
        (Repr::Start { seq: START_SEQ }, START_SEQ),
    ] {
        match h.exchange(&command, seq)? {
            Answer::Reply(ReplyCode::Ack) => {}
            other => return Err(h.wrong(command.kind(), other)),
        }
    }
    // The acknowledgement's read is over: the link streams.
    h.flow.end_of_read();
    Ok(Streaming {
        link: h.link,
        identity,
        sensors,
        paired,
        decoder: h.decoder,
        flow: h.flow,
        early: h.early,
    })
}

impl Handshake<'_> {
    /// Sends `command` (sequence number `seq`) and waits for its answer, up to the configured
    /// attempts.
    fn exchange(&mut self, command: &Repr<'_>, seq: u16) -> Result<Answer, HandshakeError> {
        let kind = command.kind();
        let bytes = frame(command).map_err(|source| HandshakeError::Emit {
            address: self.address.clone(),
            command: kind,
            source,
        })?;
        for _ in 0..self.config.attempts {
            self.send(kind, &bytes)?;
            if let Some(answer) = self.await_answer(kind, seq)? {
                return Ok(answer);
            }
        }
        Err(HandshakeError::NoAnswer {
            address: self.address.clone(),
            command: kind,
            attempts: self.config.attempts,
        })
    }

    fn send(&mut self, command: Kind, bytes: &[u8]) -> Result<(), HandshakeError> {
        let failed = |source| HandshakeError::Write {
            address: self.address.clone(),
            command,
            source,
        };
        let writer = self.link.writer.as_mut().ok_or_else(|| {
            failed(io::Error::new(
                io::ErrorKind::Unsupported,
                "the link cannot be written",
            ))
        })?;
        writer
            .write_all(bytes)
            .and_then(|()| writer.flush())
            .map_err(failed)
    }

    /// Reads until the answer to `command` with `seq` comes or the answer timeout passes.
    fn await_answer(&mut self, command: Kind, seq: u16) -> Result<Option<Answer>, HandshakeError> {
        let deadline = Instant::now() + self.config.answer_timeout;
        let mut buf = [0u8; 1024];
        while Instant::now() < deadline {
            let n = match read_recorded(&mut self.link, &mut buf, self.capture) {
                Ok(Some((n, _))) => n,
                Ok(None) => continue,
                Err(source) => {
                    return Err(HandshakeError::Lost {
                        address: self.address.clone(),
                        command,
                        source,
                    });
                }
            };
            let (mut answer, early, flow) = (None, &mut self.early, &mut self.flow);
            self.decoder.feed(&buf[..n], |event| {
                let Event::Frame { repr, .. } = event else {
                    return;
                };
                // Only the samples after the acknowledgement of `start` are the stream's:
                // any before are a previous host's, before our `stop`.
                if let (true, Repr::Sample(s)) = (flow.frame(&repr), &repr) {
                    early.push(*s);
                } else if answer.is_none() {
                    answer = Answer::of(&repr, seq, command);
                }
            });
            if answer.is_some() {
                return Ok(answer);
            }
        }
        Ok(None)
    }

    /// The error for an answer to `command` that is not the one it needs.
    fn wrong(&self, command: Kind, answer: Answer) -> HandshakeError {
        match answer {
            Answer::Reply(code) => HandshakeError::Refused {
                address: self.address.clone(),
                command,
                code,
            },
            Answer::Identity(_) | Answer::Sensors(_) => HandshakeError::Unexpected {
                address: self.address.clone(),
                command,
            },
        }
    }
}

enum Answer {
    Identity(IdentityRepr),
    Sensors(Vec<SensorInfo>),
    Reply(ReplyCode),
}

impl Answer {
    /// The answer to command `kind` with `seq`, if `repr` is it.
    fn of(repr: &Repr<'_>, seq: u16, kind: Kind) -> Option<Answer> {
        match (repr, kind) {
            (Repr::Identity(i), Kind::Identify) if i.seq == seq => Some(Answer::Identity(*i)),
            (Repr::DeviceList(d), Kind::ListSensors) if d.seq == seq => {
                Some(Answer::Sensors(d.sensors.iter().collect()))
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quiet_pause_never_lets_more_than_half_the_terminal_buffer_gather() {
        // 4 × 128 Hz: 34.8 kB/s, so the whole 20 ms (696 bytes).
        assert_eq!(quiet_pause(4, OutputRate::Hz128), QUIET_READ_PAUSE);
        // 32 × 128 Hz: 278.5 kB/s, 2048 bytes in 7.35 ms.
        let pause = quiet_pause(32, OutputRate::Hz128);
        assert!(
            pause > Duration::from_millis(7) && pause < Duration::from_millis(8),
            "{pause:?}"
        );
        // 32 × 1280 Hz: under a millisecond, so no pause at all.
        assert_eq!(quiet_pause(32, OutputRate::Hz1280), Duration::ZERO);
        for rate in OutputRate::ALL {
            for sensors in 1..=MAX_SENSORS {
                let bytes = quiet_pause(sensors, rate).as_secs_f64()
                    * (sensors * SAMPLE_FRAME_LEN) as f64
                    * f64::from(rate.hz());
                assert!(
                    bytes <= QUIET_PAUSE_BYTES as f64 + 0.01,
                    "{sensors} at {rate:?}: {bytes}"
                );
            }
        }
    }
}
