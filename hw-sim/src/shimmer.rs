//! A fake Shimmer3 running LogAndStream, worn by the simulated infant: the protocol crate's
//! [`Device`] answers the host by the firmware's rules, and once streaming it sends a data
//! packet every divider ticks of its 32768 Hz counter, the values made from the leg's motion
//! through the device's own calibration (so that a host that calibrates as the vendor
//! describes reads back m/s² and deg/s).
//!
//! No I/O and no clock here: the caller feeds the host's bytes with [`FakeShimmer::receive`],
//! tells it the powered time with [`FakeShimmer::advance`] and sends
//! [`FakeShimmer::take_output`]. [`crate::shimmer_pty`] serves it on a pty.

use crate::access_point::{ACCEL_NOISE_SD, GYRO_NOISE_SD, perpendicular};
use crate::ap_device::SharedInfant;
use contingency_model::STANDARD_GRAVITY;
use contingency_protocol::shimmer::{
    Change, Device, DeviceConfig, Layout, MagChip, Sensor, Triads,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, UnitSphere};
use std::sync::PoisonError;

/// The counter's value at power-on: 20 s before its 24-bit timestamps wrap, so that every
/// session sees a wrap early.
pub const COUNTER_AT_POWER_ON: u64 = (1 << 24) - 20 * 32_768;
/// The unsolicited status packet comes this long after streaming starts, ticks (2 s).
const STATUS_AFTER_TICKS: u64 = 2 * 32_768;
/// The earth's field where the fake is worn, gauss.
const FIELD_GAUSS: [f64; 3] = [0.21, -0.045, 0.40];

/// A packet the fake sent: its 24-bit timestamp and raw values, in the layout's order.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct SentPacket {
    /// The timestamp (the counter's low 24 bits).
    pub timestamp: u32,
    /// The raw values.
    pub values: Vec<i32>,
    /// Where its bytes are in the output it was taken with, and how many.
    #[serde(skip)]
    pub bytes: std::ops::Range<usize>,
}

/// A fake Shimmer3 worn on one leg.
#[derive(Debug)]
pub struct FakeShimmer {
    device: Device,
    /// This device's id for the infant (the leg it is on).
    id: u16,
    /// Unit vector of gravity in the sensor's frame.
    down: [f64; 3],
    hinge: [f64; 3],
    rng: ChaCha8Rng,
    accel_noise: Normal<f64>,
    gyro_noise: Normal<f64>,
    infant: Option<SharedInfant>,
    /// Counter ticks since power-on, as of the last [`FakeShimmer::advance`].
    powered_ticks: u64,
    /// While streaming: the layout, the calibrations, and the counter of the next packet.
    stream: Option<Stream>,
    out: Vec<u8>,
    sent: Option<Vec<SentPacket>>,
}

#[derive(Debug)]
struct Stream {
    layout: Layout,
    /// The device's calibrations, run backwards: motion to raw values.
    triads: Triads,
    next_tick: u64,
    status_at: Option<u64>,
    row: Vec<i32>,
}

impl FakeShimmer {
    /// A device with `config`, worn on the leg with id `id` (the infant kicks with its own
    /// leg's), its orientation and noise from `seed`.
    pub fn new(config: DeviceConfig, id: u16, seed: u64, infant: Option<SharedInfant>) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let down: [f64; 3] = UnitSphere.sample(&mut rng);
        let hinge = perpendicular(down.map(|d| d as f32)).map(f64::from);
        FakeShimmer {
            device: Device::new(config),
            id,
            down,
            hinge,
            rng,
            accel_noise: Normal::new(0.0, f64::from(ACCEL_NOISE_SD)).expect("valid sd"),
            gyro_noise: Normal::new(0.0, f64::from(GYRO_NOISE_SD).to_degrees()).expect("valid sd"),
            infant,
            powered_ticks: 0,
            stream: None,
            out: Vec::new(),
            sent: None,
        }
    }

    /// Keeps every packet sent, for [`FakeShimmer::take_sent`].
    pub fn log_packets(&mut self) {
        self.sent = Some(Vec::new());
    }

    /// The packets sent since the last [`FakeShimmer::take_output`], to be taken with it
    /// (none unless logging).
    pub fn take_sent(&mut self) -> Vec<SentPacket> {
        self.sent.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// The firmware state machine.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// A new connection (the firmware's reset of CRC mode and the status prefix).
    pub fn reconnect(&mut self) {
        self.device.reconnect();
        self.stream = None;
    }

    /// Takes the host's bytes.
    pub fn receive(&mut self, bytes: &[u8]) {
        for change in self.device.feed(bytes, &mut self.out) {
            match change {
                Change::Started => self.start(),
                Change::Stopped => self.stream = None,
                Change::Refused(_) => {}
            }
        }
    }

    fn start(&mut self) {
        let config = &self.device.config;
        let layout = config.layout();
        // A block that cannot be inverted leaves its sensor's channels at mid-scale.
        let triads = Triads::new(&layout, |s| config.block(s)).unwrap_or_default();
        let divider = u64::from(config.divider.max(1));
        let now = COUNTER_AT_POWER_ON + self.powered_ticks;
        self.stream = Some(Stream {
            row: vec![0; layout.channels().len()],
            layout,
            triads,
            next_tick: now + divider,
            status_at: Some(now + STATUS_AFTER_TICKS),
        });
    }

    /// Lives to `powered_ticks` (counter ticks since power-on), writing every packet due.
    pub fn advance(&mut self, powered_ticks: u64) {
        self.powered_ticks = powered_ticks;
        let now = COUNTER_AT_POWER_ON + powered_ticks;
        let divider = u64::from(self.device.config.divider.max(1));
        while let Some(tick) = self
            .stream
            .as_ref()
            .map(|s| s.next_tick)
            .filter(|&t| t <= now)
        {
            self.packet(tick);
            if let Some(s) = self.stream.as_mut() {
                s.next_tick += divider;
            }
        }
        if let Some(s) = self.stream.as_mut()
            && s.status_at.is_some_and(|t| t <= now)
        {
            s.status_at = None;
            self.device.status_packet(&mut self.out);
        }
    }

    /// One packet at counter `tick`.
    fn packet(&mut self, tick: u64) {
        let powered_us = (tick - COUNTER_AT_POWER_ON) * 1_000_000 / 32_768;
        let (lift, turn) = match &self.infant {
            Some(infant) => {
                let mut infant = infant.lock().unwrap_or_else(PoisonError::into_inner);
                if infant.leg() == self.id {
                    infant.at(powered_us, crate::devices::POWER_ON_US)
                } else {
                    (0.0, 0.0)
                }
            }
            None => (0.0, 0.0),
        };
        let accel = self.down.map(|d| {
            d * (f64::from(STANDARD_GRAVITY) + f64::from(lift))
                + self.accel_noise.sample(&mut self.rng)
        });
        let gyro = self
            .hinge
            .map(|h| (h * f64::from(turn)).to_degrees() + self.gyro_noise.sample(&mut self.rng));
        let mag = FIELD_GAUSS.map(|f| f + self.rng.random_range(-0.005..0.005));
        let Some(s) = self.stream.as_mut() else {
            return;
        };
        s.row.fill(2048);
        for t in s.triads.all() {
            let physical = match t.sensor {
                Sensor::LnAccel | Sensor::WrAccel => accel,
                Sensor::Gyro => gyro,
                Sensor::Mag => mag,
            };
            let raw = t.calibration.raw(physical);
            for (axis, &p) in t.at.iter().enumerate() {
                let (lo, hi) = s.layout.channels()[p].encoding(s.layout.chip()).range();
                s.row[p] = raw[axis].round().clamp(f64::from(lo), f64::from(hi)) as i32;
            }
        }
        let timestamp = (tick & 0xFF_FFFF) as u32;
        let from = self.out.len();
        self.device
            .packet(&s.layout, timestamp, &s.row, &mut self.out);
        if let Some(sent) = self.sent.as_mut() {
            sent.push(SentPacket {
                timestamp,
                values: s.row.clone(),
                bytes: from..self.out.len(),
            });
        }
    }

    /// The bytes to send, taken.
    pub fn take_output(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.out)
    }
}

/// The fake's configuration: LogAndStream 0.16.0 at 128 Hz with the wide-range
/// accelerometer at ±16 g and the gyroscope at 2000 deg/s (an infant's kick reaches
/// 140 m/s²), magnetometer chip `chip`, named after `index`.
pub fn default_config(chip: MagChip, index: usize) -> DeviceConfig {
    let mut config = DeviceConfig::new(chip);
    config.divider = 256;
    config.config = [0x03 << 2, 0x00, 0x03 | (1 << 5), 0x00];
    config.name = format!("Shimmer_FA{index:02X}").into_bytes();
    config
}

#[cfg(test)]
mod tests {
    use super::*;
    use contingency_protocol::shimmer::{Command, Decoder, Event, Triads};

    #[test]
    fn a_host_that_calibrates_reads_gravity_back() {
        let mut fake = FakeShimmer::new(default_config(MagChip::Dlhc, 0), 0, 7, None);
        let mut decoder = Decoder::new();
        for c in [Command::StatusAckPrefix(false), Command::StartStreaming] {
            fake.receive(&c.to_bytes());
            decoder.expect(c.opcode());
        }
        let config = fake.device().config.clone();
        let layout = config.layout();
        decoder.set_layout(layout, config.divider);
        let triads = Triads::new(&layout, |s| config.block(s)).unwrap();
        fake.advance(32_768 * 3);
        let bytes = fake.take_output();
        let (mut packets, mut statuses) = (0, 0);
        for (i, chunk) in bytes.chunks(1024).enumerate() {
            decoder.push(chunk);
            if (i + 1) * 1024 >= bytes.len() {
                decoder.finish();
            }
            while let Some(e) = decoder.next_event() {
                match e {
                    Event::Packet { values, .. } => {
                        packets += 1;
                        let (a, _) = triads.motion(values).unwrap();
                        let g = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                        assert!((g - f64::from(STANDARD_GRAVITY)).abs() < 0.5, "|a| = {g}");
                    }
                    Event::Status { .. } => statuses += 1,
                    _ => {}
                }
            }
        }
        assert_eq!((packets, statuses), (3 * 128, 1));
    }
}
