//! Shimmer3s as an access point: a link that answers the access-point protocol's commands (by
//! the protocol crate's [`DeviceSide`], as the LSL bridge does) and streams sample frames
//! made from the Shimmers' packets, one sensor per device.
//!
//! So a Shimmer goes through everything an access point's sensor does, unchanged: the
//! driver's handshake, its counters and gap counts, silence and reopening (a lost Bluetooth
//! link ends the read; the driver opens the address again, and every device is handshaken
//! again), the capture (which then holds exactly the frames the session read: `replay` and
//! `verify` read a Shimmer session as any other), the ring, the detector and the gate.
//!
//! Each frame is one packet, calibrated by the device's own blocks: the acceleration
//! (m/s²) and the angular velocity (rad/s); its time the device's 32768 Hz counter,
//! unwrapped, put on this machine's clock at the connection's first packet; its counter the
//! sample periods since that packet, so a lost packet is a jump in the counter as on the
//! radio.

use super::address::{MAX_DEVICES, ShimmerSource};
use super::device::{Connection, Packet, ShimmerLinkError};
use crate::ap_config::ApConfig;
use crate::link::{Link, READ_TIMEOUT};
use contingency_protocol::imu::{
    ApMode, DeviceSide, IdentityRepr, Repr, SampleRepr, SampleStatus, SensorFlags, SensorInfo,
};
use contingency_protocol::shimmer::clock::{TICKS_PER_S, WRAP, ticks_to_us};
use std::collections::{BTreeMap, VecDeque};
use std::io::{self, Read};
use std::os::fd::OwnedFd;
use std::sync::Mutex;
use std::sync::mpsc;
use std::time::Instant;

/// Two devices of one session at different rates.
#[derive(Debug, thiserror::Error)]
#[error(
    "shimmer:{path} streams at {hz} Hz, the device before at {before} Hz: one session reads one rate (set rate= on the address)"
)]
pub struct RatesDiffer {
    /// The second device's port.
    pub path: String,
    /// Its rate.
    pub hz: f64,
    /// The first's.
    pub before: f64,
}

/// Why Shimmers cannot be read as an access point's sensors.
#[derive(Debug, thiserror::Error)]
pub enum ShimmerStreamError {
    /// One device.
    #[error(transparent)]
    Device(#[from] ShimmerLinkError),
    /// Their rates.
    #[error(transparent)]
    Rates(#[from] RatesDiffer),
}

/// Handshakes every device of `source` (setting what it asks for), checks that their
/// streams fit their links and share one rate, sets `config` for it and returns the rate, Hz.
/// The driver is asked for the access-point rate nearest to it; the devices stream at their
/// own, and the session is told that rate.
pub fn configure(source: &ShimmerSource, config: &mut ApConfig) -> Result<f64, ShimmerStreamError> {
    let mut rate: Option<f64> = None;
    for path in &source.paths {
        let hz = Connection::open(path, source)?.info.rate_hz();
        if let Some(before) = rate.filter(|r| *r != hz) {
            return Err(RatesDiffer {
                path: path.clone(),
                hz,
                before,
            }
            .into());
        }
        rate = Some(hz);
    }
    let hz = rate.unwrap_or(f64::from(config.rate.hz()));
    config.rate = crate::bridge::nearest_rate(hz);
    Ok(hz)
}

/// Opens the devices of `source` as an access point's link.
pub fn open(source: &ShimmerSource) -> io::Result<Link> {
    let mut devices = Vec::new();
    for path in &source.paths {
        let connection = Connection::open(path, source)?;
        let ready = match &connection.link().ready {
            Some(fd) => fd.try_clone()?,
            None => {
                return Err(io::Error::other(format!(
                    "shimmer:{path}: a link with no descriptor to wait on"
                )));
            }
        };
        devices.push(Device {
            connection,
            ready,
            clock: DeviceClock::of(path),
        });
    }
    let serial = contingency_protocol::imu::crc32c(source.paths.join("+").as_bytes());
    let identity = IdentityRepr {
        seq: 0,
        protocol_version: 1,
        firmware: [0, 0, 0],
        serial_number: serial,
        max_sensors: u8::try_from(devices.len()).unwrap_or(u8::MAX),
    };
    let paired = devices
        .iter()
        .enumerate()
        .map(|(i, d)| SensorInfo {
            sensor_id: (i + 1) as u16,
            flags: SensorFlags::ONLINE,
            battery_pct: d
                .connection
                .info
                .battery
                .map_or(0, |b| battery_pct(b.volts())),
            rssi_dbm: 0,
        })
        .collect();
    // The processing thread watches the first device: the rewarded leg's.
    let ready = match devices
        .first()
        .and_then(|d| d.connection.link().ready.as_ref())
    {
        Some(fd) => Some(fd.try_clone()?),
        None => None,
    };
    let (commands, heard) = crate::bridge::commands();
    let reader = Reader {
        devices,
        heard,
        device: DeviceSide::new(identity, paired),
        streaming: false,
        out: VecDeque::with_capacity(1 << 12),
        answers: Vec::new(),
    };
    Ok(Link {
        reader: Box::new(reader),
        writer: Some(Box::new(commands)),
        close: Box::new(|| {}),
        ready,
        adapter: None,
    })
}

/// A LiPo cell's charge from its voltage, roughly (3.2 V empty, 4.17 V full).
fn battery_pct(volts: f64) -> u8 {
    ((volts - 3.2) / (4.17 - 3.2) * 100.0).clamp(0.0, 100.0) as u8
}

/// One device, the descriptor its bytes are waited on, and its clock.
struct Device {
    connection: Connection,
    ready: OwnedFd,
    clock: DeviceClock,
}

/// A device's counter on this machine's clock, kept for the program's life: a device stays
/// powered while its Bluetooth link comes and goes, and its counter runs on, so the packets
/// after a reconnect go on from where the counter is (the gap is the time the link was
/// away), not from a new start. Keyed by port; the driver opens a new link at every
/// reconnect, so the clock cannot live in the link.
static CLOCKS: Mutex<BTreeMap<String, DeviceClock>> = Mutex::new(BTreeMap::new());

/// One device's counter, unwrapped, and where it sits on this machine's clock.
#[derive(Debug, Clone, Copy, Default)]
struct DeviceClock {
    /// The first packet's unwrapped counter and this machine's time then, µs since 1970.
    anchor: Option<(u64, u64)>,
    /// The last packet's unwrapped counter, and when it came.
    last: Option<(u64, Instant)>,
}

impl DeviceClock {
    /// The clock of the device at `path`, as the program last saw it.
    fn of(path: &str) -> DeviceClock {
        CLOCKS
            .lock()
            .map(|c| c.get(path).copied().unwrap_or_default())
            .unwrap_or_default()
    }

    /// Keeps it for the next connection.
    fn keep(&self, path: &str) {
        if let Ok(mut c) = CLOCKS.lock() {
            c.insert(path.to_owned(), *self);
        }
    }

    /// The packet with timestamp `ts`'s counter (sample periods since the device's first
    /// packet) and time. The 24-bit timestamp is placed on the unwrapped count nearest to
    /// where the last one and the time since then say the counter is: a step back is a wrap
    /// within a connection, and any gap a reconnect left (shorter than 256 s off) is found.
    fn at(&mut self, ts: u32, divider: u16) -> (u32, u64) {
        let ts = u64::from(ts & 0xFF_FFFF);
        let ticks = match self.last {
            None => ts,
            Some((last, when)) => {
                let expected = last + (when.elapsed().as_secs_f64() * TICKS_PER_S as f64) as u64;
                nearest(expected.max(last + 1), ts)
            }
        };
        self.last = Some((ticks, Instant::now()));
        let (first, t0) = *self.anchor.get_or_insert_with(|| (ticks, now_us()));
        let since = ticks.saturating_sub(first);
        let counter = (since / u64::from(divider.max(1))) as u32;
        (counter, t0 + ticks_to_us(since))
    }
}

/// The count nearest `expected` whose low 24 bits are `ts`, not before `expected`'s wrap
/// period (the counter does not run backwards).
fn nearest(expected: u64, ts: u64) -> u64 {
    let base = expected & !(WRAP - 1);
    [base.saturating_sub(WRAP) + ts, base + ts, base + WRAP + ts]
        .into_iter()
        .min_by_key(|&c| c.abs_diff(expected))
        .unwrap_or(base + ts)
}

fn now_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// The reading half: the access point's answers, then the devices' packets as frames.
struct Reader {
    devices: Vec<Device>,
    heard: mpsc::Receiver<Vec<u8>>,
    device: DeviceSide,
    /// Whether the devices were told to stream.
    streaming: bool,
    out: VecDeque<u8>,
    answers: Vec<u8>,
}

impl Read for Reader {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        while let Ok(bytes) = self.heard.try_recv() {
            self.reply(&bytes)?;
        }
        if self.out.is_empty() && self.streaming {
            self.pull()?;
        } else if self.out.is_empty() {
            match self.heard.recv_timeout(READ_TIMEOUT) {
                Ok(bytes) => self.reply(&bytes)?,
                Err(_) => return Err(io::ErrorKind::TimedOut.into()),
            }
        }
        crate::bridge::hand_out(&mut self.out, buf)
    }
}

impl Drop for Reader {
    /// The devices' clocks kept for the next connection (off the packets' way: the link ends
    /// here).
    fn drop(&mut self) {
        for d in &self.devices {
            d.clock.keep(d.connection.path());
        }
    }
}

impl Reader {
    /// The access point's answers to the driver's `bytes`; the devices started or stopped
    /// as the driver's start and stop ask.
    fn reply(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.answers.clear();
        self.device.receive(bytes, &mut self.answers, |_| {});
        self.out.extend(&self.answers);
        let streaming = self.device.mode() == ApMode::Streaming;
        if streaming != self.streaming {
            self.streaming = streaming;
            for d in &mut self.devices {
                if streaming {
                    d.connection.start()?;
                } else {
                    d.connection.stop()?;
                }
            }
        }
        Ok(())
    }

    /// The packets the devices have, as frames: waits up to the read timeout for any.
    fn pull(&mut self) -> io::Result<()> {
        let mut readable = [false; MAX_DEVICES];
        {
            use rustix::event::{PollFd, PollFlags, Timespec, poll};
            let n = self.devices.len();
            // Every device's link has a descriptor (`open` refuses one without); slots past
            // the devices repeat the last, and are not polled.
            let devices = &self.devices;
            let mut fds: [PollFd<'_>; MAX_DEVICES] =
                std::array::from_fn(|i| PollFd::new(&devices[i.min(n - 1)].ready, PollFlags::IN));
            let timeout = Timespec {
                tv_sec: 0,
                tv_nsec: READ_TIMEOUT.as_nanos() as i64,
            };
            poll(&mut fds[..n], Some(&timeout)).map_err(io::Error::from)?;
            for (r, f) in readable.iter_mut().zip(&fds[..n]) {
                *r = !f.revents().is_empty();
            }
        }
        for (i, d) in self.devices.iter_mut().enumerate() {
            if !readable[i] {
                continue;
            }
            let divider = d.connection.info.divider;
            let (clock, out) = (&mut d.clock, &mut self.out);
            d.connection.read(&mut |p: Packet| {
                let (counter, t_us) = clock.at(p.timestamp, divider);
                emit(out, &sample((i + 1) as u16, counter, t_us, &p));
            })?;
        }
        Ok(())
    }
}

/// One packet as an access point's sample.
fn sample(sensor_id: u16, counter: u32, t_us: u64, p: &Packet) -> SampleRepr {
    SampleRepr {
        sensor_id,
        status: SampleStatus::empty(),
        counter,
        timestamp_us: t_us,
        accel: p.accel.map(|v| v as f32),
        gyro: p.gyro.map(|v| v.to_radians() as f32),
        mag: [0.0; 3],
        temperature_cdeg: 0,
        latency_us: now_us().saturating_sub(t_us).min(u64::from(u32::MAX)) as u32,
    }
}

fn emit(out: &mut VecDeque<u8>, sample: &SampleRepr) {
    let mut frame = [0u8; 128];
    if let Ok(n) = Repr::Sample(*sample).emit(&mut frame) {
        out.extend(&frame[..n]);
    }
}
