//! A fake IMU access point that answers a host (docs/imu-protocol.md, "Session flow"): the
//! protocol crate's [`DeviceSide`] answers the host's commands, and once started it streams
//! sample frames of the configured sensors and a status frame every second.
//!
//! No I/O and no clock here: the caller feeds the host's bytes with [`ApDevice::receive`],
//! calls [`ApDevice::tick`] at the record rate (real time × speed) and writes
//! [`ApDevice::take_output`] to the link.

use crate::access_point::AccessPoint;
use crate::infant::KickingInfant;
use contingency_protocol::imu::{
    ApMode, Change, DeviceSide, IdentityRepr, OutputRate, SensorFlags, SensorInfo,
};
use std::sync::{Arc, Mutex, PoisonError};

/// A fake access point with a fixed set of paired sensors.
#[derive(Debug)]
pub struct ApDevice {
    seed: u64,
    /// The session flow's answers and mode.
    device: DeviceSide,
    /// Sync clock at power-on, µs.
    clock_us: u64,
    stream: Option<AccessPoint>,
    out: Vec<u8>,
    /// Simulated time since power-on, µs.
    powered_us: u64,
    /// The infant wearing the sensors, shared with whoever reads its kick log.
    infant: Option<SharedInfant>,
}

/// A simulated infant shared between the access point that streams its kicks and the
/// simulator that tells it of the robot's motions and reads its log.
pub type SharedInfant = Arc<Mutex<KickingInfant>>;

impl ApDevice {
    /// An access point paired with `sensors`, its sync clock at `clock_us` at power-on; sensor
    /// orientations and noise come from `seed`.
    pub fn new(sensors: &[u16], clock_us: u64, seed: u64) -> ApDevice {
        let identity = IdentityRepr {
            seq: 0,
            protocol_version: 1,
            firmware: [1, 0, 0],
            serial_number: 0x5100_0001,
            max_sensors: 32,
        };
        let paired = sensors
            .iter()
            .map(|&sensor_id| SensorInfo {
                sensor_id,
                flags: SensorFlags::ONLINE,
                battery_pct: 90,
                rssi_dbm: -50,
            })
            .collect();
        ApDevice {
            seed,
            device: DeviceSide::new(identity, paired),
            clock_us,
            stream: None,
            out: Vec::new(),
            powered_us: 0,
            infant: None,
        }
    }

    /// The same access point streaming at most `rate`.
    pub fn with_max_rate(mut self, rate: OutputRate) -> ApDevice {
        self.device = self.device.with_max_rate(rate);
        self
    }

    /// The same access point with `infant` wearing its sensors.
    pub fn with_infant(mut self, infant: SharedInfant) -> ApDevice {
        self.infant = Some(infant);
        self
    }

    /// What it is doing.
    pub fn mode(&self) -> ApMode {
        self.device.mode()
    }

    /// The configured rate.
    pub fn rate(&self) -> OutputRate {
        self.device.rate()
    }

    /// Sets how long the device has been powered, µs of simulated time: a stream started
    /// now begins at that record tick, so its sync clock goes on across a lost link (a host
    /// that reconnects sees the records it missed as a gap in the sync times; the counters
    /// begin at 0 at every `start`).
    pub fn set_powered_us(&mut self, us: u64) {
        self.powered_us = us;
    }

    /// Takes the host's bytes and answers every complete command.
    pub fn receive(&mut self, bytes: &[u8]) {
        let mut changes = Vec::new();
        self.device
            .receive(bytes, &mut self.out, |change| changes.push(change));
        for change in changes {
            match change {
                Change::Started => {
                    let rate = self.device.rate();
                    let first_tick = self.powered_us * u64::from(rate.hz()) / 1_000_000;
                    self.stream = Some(AccessPoint::resumed(
                        self.device.selected(),
                        rate,
                        self.clock_us,
                        self.seed,
                        first_tick,
                    ));
                }
                Change::Stopped => self.stream = None,
                Change::TimeSynced(time_us) => {
                    self.clock_us = time_us.saturating_sub(self.powered_us);
                }
            }
        }
    }

    /// The bytes to send, taken.
    pub fn take_output(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.out)
    }

    /// One record tick: when streaming, appends every selected sensor's sample (and a status
    /// frame each second). Returns the tick's sync time, or `None` when not streaming.
    pub fn tick(&mut self) -> Option<u64> {
        let stream = self.stream.as_mut()?;
        let mut infant = self
            .infant
            .as_ref()
            .map(|i| i.lock().unwrap_or_else(PoisonError::into_inner));
        Some(stream.next_tick(&mut self.out, infant.as_deref_mut()))
    }

    /// The sync time of the next record tick when streaming, µs.
    pub fn next_tick_us(&self) -> Option<u64> {
        self.stream.as_ref().map(AccessPoint::next_time_us)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use contingency_protocol::imu::{ConfigureRepr, Decoder, Event, List, MAX_FRAME_LEN, Repr};

    fn frame(repr: &Repr<'_>) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = repr.emit(&mut buf).unwrap();
        buf[..n].to_vec()
    }

    fn answers(ap: &mut ApDevice) -> Vec<String> {
        let mut d = Decoder::new();
        let mut out = Vec::new();
        d.feed(&ap.take_output(), |e| {
            if let Event::Frame { repr, .. } = e {
                out.push(format!("{repr:?}"));
            }
        });
        out
    }

    #[test]
    fn streaming_follows_start_with_the_configured_sensors_and_ends_at_stop() {
        // The session flow's rules are protocol::imu::DeviceSide's (tested there): here, what
        // the fake access point streams on them.
        let mut ap = ApDevice::new(&[1201, 1202], 1_000_000, 1);
        let ids = [1202u16];
        let mut bytes = frame(&Repr::Configure(ConfigureRepr {
            seq: 3,
            rate: OutputRate::Hz64,
            sensors: List::Items(&ids),
        }));
        bytes.extend(frame(&Repr::Start { seq: 4 }));
        ap.receive(&bytes);
        assert_eq!(answers(&mut ap).len(), 2);
        assert_eq!(
            (ap.mode(), ap.rate()),
            (ApMode::Streaming, OutputRate::Hz64)
        );
        assert_eq!(ap.tick(), Some(1_000_000));
        let a = answers(&mut ap);
        assert!(a.iter().any(|f| f.contains("sensor_id: 1202")), "{a:?}");
        assert!(!a.iter().any(|f| f.contains("sensor_id: 1201")));
        ap.receive(&frame(&Repr::Stop { seq: 5 }));
        assert_eq!(ap.tick(), None);
    }

    #[test]
    fn counters_begin_at_0_at_start_while_the_sync_clock_runs_from_power_on() {
        let mut ap = ApDevice::new(&[1201], 1_000_000, 1);
        let ids = [1201u16];
        let mut bytes = frame(&Repr::Configure(ConfigureRepr {
            seq: 1,
            rate: OutputRate::Hz128,
            sensors: List::Items(&ids),
        }));
        bytes.extend(frame(&Repr::Start { seq: 2 }));
        // The host's handshake took 30 ms of the device's powered time: streaming begins with
        // its clock's tick then (the fourth, at 23.4 ms), counted 0.
        ap.set_powered_us(30_000);
        ap.receive(&bytes);
        let _ = answers(&mut ap);
        assert_eq!(ap.tick(), Some(1_000_000 + 23_437));
        let first = answers(&mut ap);
        assert!(first.iter().any(|f| f.contains("counter: 0,")), "{first:?}");
    }
}
