//! LSL streams as an access point: a link that answers the access-point protocol's commands
//! (by the protocol crate's [`DeviceSide`], the simulator's access point's rules too) and
//! streams sample frames made from what the LSL inlets deliver.
//!
//! So an LSL sensor goes through everything a serial one does, unchanged: the driver's
//! handshake, its counters and gap counts, silence and reopening, the capture (which then
//! holds exactly the frames the session read: `replay` reads an LSL session as any other),
//! the ring, the detector and the gate.
//!
//! Each sample frame is one LSL sample: its timestamp plus the inlet's time correction (so on
//! this machine's LSL clock), in µs; the acceleration (and angular velocity) channels mapped
//! and scaled ([`super::channels`]); a counter that steps by the samples the nominal rate
//! says passed since the one before, so a gap in the stream is a jump in the counter as on
//! the radio; and the latency from that time to the frame's making.

use super::address::{LslSource, Query};
use super::channels::{ChannelMeta, Mapping, MappingError, mapping};
use crate::ap_config::ApConfig;
use crate::link::{Link, READ_TIMEOUT};
use contingency_lsl::{ChannelFormat, Element, Inlet, LslError, StreamInfo};
use contingency_protocol::imu::{
    ApMode, DeviceSide, IdentityRepr, Repr, SampleRepr, SampleStatus, SensorFlags, SensorInfo,
};
use std::collections::VecDeque;
use std::io::{self, Read};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Seconds of samples an inlet keeps when the session falls behind.
const INLET_BUFFER_S: u32 = 60;
/// The time correction is asked for again this often (liblsl refreshes it in the background).
const CORRECTION_EVERY: Duration = Duration::from_secs(1);
/// Channels a stream may have (the sample buffer's size).
const MAX_CHANNELS: usize = 256;

/// Why LSL streams cannot be read as an access point's sensors.
#[derive(Debug, thiserror::Error)]
pub enum LslStreamError {
    /// No stream answers the query.
    #[error("no LSL stream {query} on the network (scope: lsl_api.cfg's ResolveScope)")]
    NotFound {
        /// The query.
        query: String,
    },
    /// liblsl failed (loading it, resolving, opening, a time correction).
    #[error("{query}: {source}")]
    Lsl {
        /// The query.
        query: String,
        /// What liblsl said.
        source: LslError,
    },
    /// The stream's channels are not numbers.
    #[error("{query}: {format:?} channels are not an IMU's")]
    Format {
        /// The query.
        query: String,
        /// Its channel format.
        format: ChannelFormat,
    },
    /// A stream without a nominal rate.
    #[error("{query}: an irregular stream (no nominal rate) is not an IMU's")]
    Irregular {
        /// The query.
        query: String,
    },
    /// The channels cannot be mapped to an accelerometer's (and a gyroscope's).
    #[error("{query}: {source}")]
    Channels {
        /// The query.
        query: String,
        /// Why.
        source: MappingError,
    },
    /// Two streams of one session at different rates.
    #[error(
        "{query}: it streams at {hz} Hz, the stream before at {before} Hz: one session reads one rate"
    )]
    Rates {
        /// The query.
        query: String,
        /// Its rate.
        hz: f64,
        /// The stream before's.
        before: f64,
    },
    /// An address that names no stream.
    #[error("no LSL stream named")]
    NoStream,
}

impl From<LslStreamError> for io::Error {
    /// For the link's opener, which speaks `io::Error` as every transport's does.
    fn from(e: LslStreamError) -> io::Error {
        let kind = match &e {
            LslStreamError::NotFound { .. } => io::ErrorKind::NotFound,
            LslStreamError::Lsl {
                source: LslError::Timeout,
                ..
            } => io::ErrorKind::TimedOut,
            LslStreamError::Lsl {
                source: LslError::Load(_),
                ..
            } => io::ErrorKind::Unsupported,
            LslStreamError::Lsl { .. } => io::ErrorKind::Other,
            LslStreamError::NoStream => io::ErrorKind::InvalidInput,
            _ => io::ErrorKind::InvalidData,
        };
        io::Error::new(kind, e)
    }
}

/// One stream, open.
struct Stream {
    inlet: Inlet,
    mapping: Mapping,
    /// Channels per sample.
    channels: usize,
    /// Samples per second it declares.
    rate_hz: f64,
    /// Added to its timestamps to put them on this machine's LSL clock, s.
    correction_s: f64,
    corrected_at: Instant,
    /// The counter and time of its last sample.
    last: Option<(u32, f64)>,
}

impl Stream {
    /// Resolves `query` within `timeout`, opens an inlet, reads the channel meta-data and
    /// subscribes (waiting for the first time correction, so that every sample is on this
    /// machine's clock from the first).
    fn open(
        query: &Query,
        source: &LslSource,
        timeout: Duration,
    ) -> Result<(Stream, StreamInfo), LslStreamError> {
        let wait = timeout.as_secs_f64();
        let (mut inlet, mut info) = described(query, wait)?;
        let count = info.channel_count() as usize;
        let rate_hz = info.nominal_srate();
        let meta = channel_meta(info.desc());
        let mapping =
            mapping(count, &meta, source.channels, source.units).map_err(|e| channels(query, e))?;
        inlet.open(wait).map_err(|e| lsl(query, e))?;
        let correction_s = inlet.time_correction(wait).map_err(|e| lsl(query, e))?;
        let stream = Stream {
            inlet,
            mapping,
            channels: count,
            rate_hz,
            correction_s,
            corrected_at: Instant::now(),
            last: None,
        };
        Ok((stream, info))
    }

    /// The next sample as a frame's fields, waiting up to `timeout_s`.
    fn next(
        &mut self,
        sensor_id: u16,
        values: &mut [f64],
        timeout_s: f64,
    ) -> io::Result<Option<SampleRepr>> {
        let values = &mut values[..self.channels];
        let t = match self.inlet.pull(values, timeout_s) {
            Ok(Some(t)) => t,
            Ok(None) => return Ok(None),
            Err(LslError::Lost) => {
                return Err(io::Error::new(
                    io::ErrorKind::ConnectionAborted,
                    "the LSL outlet went away",
                ));
            }
            Err(e) => return Err(io::Error::other(e)),
        };
        if self.corrected_at.elapsed() >= CORRECTION_EVERY {
            self.corrected_at = Instant::now();
            if let Ok(c) = self.inlet.time_correction(0.0) {
                self.correction_s = c;
            }
        }
        // A new time correction may move the clock back a little: sensor time never does.
        let local_s = match self.last {
            Some((_, before)) => (t + self.correction_s).max(before + 1e-6),
            None => t + self.correction_s,
        };
        let counter = match self.last {
            None => 0,
            Some((counter, before)) => {
                let steps = ((local_s - before) * self.rate_hz).round().max(1.0);
                counter.wrapping_add(steps.min(f64::from(u32::MAX)) as u32)
            }
        };
        self.last = Some((counter, local_s));
        let (accel, gyro) = self.mapping.apply(values);
        let now = contingency_lsl::local_clock().unwrap_or(local_s);
        Ok(Some(SampleRepr {
            sensor_id,
            status: SampleStatus::empty(),
            counter,
            timestamp_us: (local_s.max(0.0) * 1e6).round() as u64,
            accel,
            gyro,
            mag: [0.0; 3],
            temperature_cdeg: 0,
            latency_us: ((now - local_s).max(0.0) * 1e6).min(f64::from(u32::MAX)) as u32,
        }))
    }
}

/// The stream `query` names, resolved within `wait_s`: an inlet on it (not yet subscribed)
/// and its full description, checked to be a numeric stream at a regular rate.
fn described(query: &Query, wait_s: f64) -> Result<(Inlet, StreamInfo), LslStreamError> {
    let found = contingency_lsl::resolve(query.property.key(), &query.value, wait_s)
        .map_err(|e| lsl(query, e))?;
    let Some(first) = found.into_iter().next() else {
        return Err(LslStreamError::NotFound {
            query: query.to_string(),
        });
    };
    let mut inlet = Inlet::new(&first, INLET_BUFFER_S, false).map_err(|e| lsl(query, e))?;
    let info = inlet.full_info(wait_s).map_err(|e| lsl(query, e))?;
    let format = info.channel_format();
    if !format.is_numeric() || info.channel_count() as usize > MAX_CHANNELS {
        return Err(LslStreamError::Format {
            query: query.to_string(),
            format,
        });
    }
    let rate = info.nominal_srate();
    if !(rate.is_finite() && rate > 0.0) {
        return Err(LslStreamError::Irregular {
            query: query.to_string(),
        });
    }
    Ok((inlet, info))
}

fn lsl(query: &Query, source: LslError) -> LslStreamError {
    LslStreamError::Lsl {
        query: query.to_string(),
        source,
    }
}

fn channels(query: &Query, source: MappingError) -> LslStreamError {
    LslStreamError::Channels {
        query: query.to_string(),
        source,
    }
}

/// `desc/channels/channel` of a stream's meta-data.
fn channel_meta(desc: Element<'_>) -> Vec<ChannelMeta> {
    desc.child("channels")
        .children("channel")
        .iter()
        .map(|c| ChannelMeta {
            label: c.child_value("label"),
            unit: c.child_value("unit"),
            kind: c.child_value("type"),
        })
        .collect()
}

/// The nominal rate the streams of `source` share, resolving them within `timeout` and
/// checking that their channels can be read (so that a stream that is not an IMU's is said
/// at once, not retried).
pub fn nominal_rate(source: &LslSource, timeout: Duration) -> Result<f64, LslStreamError> {
    let mut rate: Option<f64> = None;
    for query in &source.streams {
        let (_, mut info) = described(query, timeout.as_secs_f64())?;
        let meta = channel_meta(info.desc());
        mapping(
            info.channel_count() as usize,
            &meta,
            source.channels,
            source.units,
        )
        .map_err(|e| channels(query, e))?;
        let hz = info.nominal_srate();
        if let Some(before) = rate.filter(|r| *r != hz) {
            return Err(LslStreamError::Rates {
                query: query.to_string(),
                hz,
                before,
            });
        }
        rate = Some(hz);
    }
    rate.ok_or(LslStreamError::NoStream)
}

/// Sets `config` for the streams of `source` (checked within `timeout`, see
/// [`nominal_rate`]) and returns their nominal rate. The driver is asked for the access-point
/// rate nearest to it; the streams stream at their own rate whatever is configured, and the
/// session is told that rate.
pub fn configure(
    source: &LslSource,
    timeout: Duration,
    config: &mut ApConfig,
) -> Result<f64, LslStreamError> {
    let hz = nominal_rate(source, timeout)?;
    config.rate = crate::bridge::nearest_rate(hz);
    Ok(hz)
}

/// Opens the streams of `source` as an access point's link.
pub fn open(source: &LslSource, timeout: Duration) -> io::Result<Link> {
    let mut streams = Vec::new();
    let mut serial = 0u32;
    for query in &source.streams {
        let (stream, info) = Stream::open(query, source, timeout)?;
        serial =
            contingency_protocol::imu::crc32c(format!("{serial}{}", info.source_id()).as_bytes());
        streams.push(stream);
    }
    let (commands, heard) = crate::bridge::commands();
    let identity = IdentityRepr {
        seq: 0,
        protocol_version: 1,
        firmware: [0, 0, 0],
        serial_number: serial,
        max_sensors: u8::try_from(streams.len()).unwrap_or(u8::MAX),
    };
    // LSL streams tell nothing of batteries or radio: the driver does not count them.
    let paired = (1..=streams.len())
        .map(|id| SensorInfo {
            sensor_id: id as u16,
            flags: SensorFlags::ONLINE,
            battery_pct: 0,
            rssi_dbm: 0,
        })
        .collect();
    let reader = Reader {
        streams,
        heard,
        device: DeviceSide::new(identity, paired),
        out: VecDeque::with_capacity(1 << 12),
        answers: Vec::new(),
        values: vec![0.0; MAX_CHANNELS],
    };
    Ok(Link {
        reader: Box::new(reader),
        writer: Some(Box::new(commands)),
        close: Box::new(|| {}),
        ready: None,
        adapter: None,
    })
}

/// The reading half: the access point's answers (the protocol's [`DeviceSide`]), then the
/// streams' samples as frames.
struct Reader {
    streams: Vec<Stream>,
    heard: mpsc::Receiver<Vec<u8>>,
    device: DeviceSide,
    /// Bytes made and not yet read.
    out: VecDeque<u8>,
    /// The device side's answers to the last bytes heard.
    answers: Vec<u8>,
    values: Vec<f64>,
}

impl Read for Reader {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.out.is_empty() {
            self.answer();
        }
        if self.out.is_empty() && self.device.mode() == ApMode::Streaming {
            self.pull(buf.len())?;
        } else if self.out.is_empty() {
            match self.heard.recv_timeout(READ_TIMEOUT) {
                Ok(bytes) => self.reply(&bytes),
                Err(_) => return Err(io::ErrorKind::TimedOut.into()),
            }
        }
        crate::bridge::hand_out(&mut self.out, buf)
    }
}

impl Reader {
    fn answer(&mut self) {
        while let Ok(bytes) = self.heard.try_recv() {
            self.reply(&bytes);
        }
    }

    fn emit(&mut self, repr: &Repr<'_>) {
        let mut frame = [0u8; 512];
        if let Ok(n) = repr.emit(&mut frame) {
            self.out.extend(&frame[..n]);
        }
    }

    /// The access point's answers to the driver's `bytes` (the streams stream whatever is
    /// configured: their own rate).
    fn reply(&mut self, bytes: &[u8]) {
        self.answers.clear();
        self.device.receive(bytes, &mut self.answers, |_| {});
        self.out.extend(&self.answers);
    }

    /// Samples as frames, at most about `room` bytes: waits up to the read timeout for the
    /// first (one stream: in liblsl; several: polled every millisecond).
    fn pull(&mut self, room: usize) -> io::Result<()> {
        let deadline = Instant::now() + READ_TIMEOUT;
        let wait_s = if self.streams.len() == 1 {
            READ_TIMEOUT.as_secs_f64()
        } else {
            0.0
        };
        loop {
            for i in 0..self.streams.len() {
                let mut timeout = if self.out.is_empty() { wait_s } else { 0.0 };
                while self.out.is_empty() || self.out.len() + 128 <= room {
                    let id = (i + 1) as u16;
                    let Some(sample) = self.streams[i].next(id, &mut self.values, timeout)? else {
                        break;
                    };
                    self.emit(&Repr::Sample(sample));
                    timeout = 0.0;
                }
            }
            if !self.out.is_empty() || Instant::now() >= deadline {
                return Ok(());
            }
            if self.streams.len() > 1 {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
}
