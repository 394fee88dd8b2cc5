//! A fake IMU access point that answers a host (docs/imu-protocol.md, "Session flow"): it
//! decodes the host's commands with the protocol crate's decoder, answers each, and once
//! started streams sample frames of the configured sensors and a status frame every second.
//!
//! No I/O and no clock here: the caller feeds the host's bytes with [`ApDevice::receive`],
//! calls [`ApDevice::tick`] at the record rate (real time × speed) and writes
//! [`ApDevice::take_output`] to the link.

use crate::access_point::AccessPoint;
use crate::infant::KickingInfant;
use contingency_protocol::imu::{
    Decoder, DeviceListRepr, Event, IdentityRepr, Kind, List, MAX_FRAME_LEN, OutputRate, ReplyCode,
    ReplyRepr, Repr, SensorFlags, SensorInfo,
};
use std::sync::{Arc, Mutex, PoisonError};

/// What the access point is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ApMode {
    /// Not configured.
    Idle,
    /// Configured, not streaming.
    Configured,
    /// Streaming.
    Streaming,
}

/// A fake access point with a fixed set of paired sensors.
#[derive(Debug)]
pub struct ApDevice {
    paired: Vec<u16>,
    seed: u64,
    decoder: Decoder,
    mode: ApMode,
    rate: OutputRate,
    selected: Vec<u16>,
    /// Sync clock at power-on, µs.
    clock_us: u64,
    stream: Option<AccessPoint>,
    out: Vec<u8>,
    /// Simulated time since power-on, µs.
    powered_us: u64,
    /// The infant wearing the sensors, shared with whoever reads its kick log.
    infant: Option<SharedInfant>,
    /// The highest output rate it streams; a faster `configure` gets `unsupported_rate`.
    max_rate: OutputRate,
}

/// A simulated infant shared between the access point that streams its kicks and the
/// simulator that tells it of the robot's motions and reads its log.
pub type SharedInfant = Arc<Mutex<KickingInfant>>;

impl ApDevice {
    /// An access point paired with `sensors`, its sync clock at `clock_us` at power-on; sensor
    /// orientations and noise come from `seed`.
    pub fn new(sensors: &[u16], clock_us: u64, seed: u64) -> ApDevice {
        ApDevice {
            paired: sensors.to_vec(),
            seed,
            decoder: Decoder::new(),
            mode: ApMode::Idle,
            rate: OutputRate::Hz128,
            selected: Vec::new(),
            clock_us,
            stream: None,
            out: Vec::new(),
            powered_us: 0,
            infant: None,
            max_rate: OutputRate::Hz1280,
        }
    }

    /// The same access point streaming at most `rate`.
    pub fn with_max_rate(mut self, rate: OutputRate) -> ApDevice {
        self.max_rate = rate;
        self
    }

    /// The same access point with `infant` wearing its sensors.
    pub fn with_infant(mut self, infant: SharedInfant) -> ApDevice {
        self.infant = Some(infant);
        self
    }

    /// What it is doing.
    pub fn mode(&self) -> ApMode {
        self.mode
    }

    /// The configured rate.
    pub fn rate(&self) -> OutputRate {
        self.rate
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
        let mut commands = Vec::new();
        self.decoder.feed(bytes, |event| {
            if let Event::Frame { repr, .. } = event {
                commands.push(Command::of(&repr));
            }
        });
        for c in commands.into_iter().flatten() {
            self.answer(c);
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

    fn emit(&mut self, repr: &Repr<'_>) {
        let mut buf = [0u8; MAX_FRAME_LEN];
        if let Ok(n) = repr.emit(&mut buf) {
            self.out.extend_from_slice(&buf[..n]);
        }
    }

    fn reply(&mut self, seq: u16, command: Kind, code: ReplyCode) {
        self.emit(&Repr::Reply(ReplyRepr { seq, command, code }));
    }

    fn answer(&mut self, command: Command) {
        match command {
            Command::Identify(seq) => self.emit(&Repr::Identity(IdentityRepr {
                seq,
                protocol_version: 1,
                firmware: [1, 0, 0],
                serial_number: 0x5100_0001,
                max_sensors: 32,
            })),
            Command::ListSensors(seq) => {
                let infos: Vec<SensorInfo> = self
                    .paired
                    .iter()
                    .map(|&id| SensorInfo {
                        sensor_id: id,
                        flags: if self.selected.contains(&id) {
                            SensorFlags::ONLINE | SensorFlags::STREAMING
                        } else {
                            SensorFlags::ONLINE
                        },
                        battery_pct: 90,
                        rssi_dbm: -50,
                    })
                    .collect();
                self.emit(&Repr::DeviceList(DeviceListRepr {
                    seq,
                    sensors: List::Items(&infos),
                }));
            }
            Command::Configure(seq, rate, ids) => {
                let code = if self.mode == ApMode::Streaming {
                    ReplyCode::BadState
                } else if ids.iter().any(|id| !self.paired.contains(id)) {
                    ReplyCode::UnknownSensor
                } else if rate.hz() > self.max_rate.hz() {
                    ReplyCode::UnsupportedRate
                } else {
                    self.rate = rate;
                    self.selected = ids;
                    self.mode = ApMode::Configured;
                    ReplyCode::Ack
                };
                self.reply(seq, Kind::Configure, code);
            }
            Command::TimeSync(seq, time_us) => {
                let code = if self.mode == ApMode::Streaming {
                    ReplyCode::BadState
                } else {
                    self.clock_us = time_us.saturating_sub(self.powered_us);
                    ReplyCode::Ack
                };
                self.reply(seq, Kind::TimeSync, code);
            }
            Command::Start(seq) => {
                let code = match self.mode {
                    ApMode::Idle => ReplyCode::BadState,
                    ApMode::Streaming => ReplyCode::Ack,
                    ApMode::Configured => {
                        let first_tick = self.powered_us * u64::from(self.rate.hz()) / 1_000_000;
                        self.stream = Some(AccessPoint::resumed(
                            &self.selected,
                            self.rate,
                            self.clock_us,
                            self.seed,
                            first_tick,
                        ));
                        self.mode = ApMode::Streaming;
                        ReplyCode::Ack
                    }
                };
                self.reply(seq, Kind::Start, code);
            }
            Command::Stop(seq) => {
                if self.mode == ApMode::Streaming {
                    self.mode = ApMode::Configured;
                    self.stream = None;
                }
                self.reply(seq, Kind::Stop, ReplyCode::Ack);
            }
        }
    }
}

/// A host command, owned.
enum Command {
    Identify(u16),
    ListSensors(u16),
    Configure(u16, OutputRate, Vec<u16>),
    TimeSync(u16, u64),
    Start(u16),
    Stop(u16),
}

impl Command {
    fn of(repr: &Repr<'_>) -> Option<Command> {
        Some(match *repr {
            Repr::Identify { seq } => Command::Identify(seq),
            Repr::ListSensors { seq } => Command::ListSensors(seq),
            Repr::Configure(c) => Command::Configure(c.seq, c.rate, c.sensors.iter().collect()),
            Repr::TimeSync { seq, time_us } => Command::TimeSync(seq, time_us),
            Repr::Start { seq } => Command::Start(seq),
            Repr::Stop { seq } => Command::Stop(seq),
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use contingency_protocol::imu::ConfigureRepr;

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
    fn the_session_flow_is_answered_and_streaming_follows_start() {
        let mut ap = ApDevice::new(&[1201, 1202], 1_000_000, 1);
        ap.receive(&frame(&Repr::Start { seq: 1 }));
        assert!(
            answers(&mut ap)[0].contains("BadState"),
            "start before configure"
        );
        let ids = [1202u16];
        let mut bytes = frame(&Repr::Identify { seq: 2 });
        bytes.extend(frame(&Repr::Configure(ConfigureRepr {
            seq: 3,
            rate: OutputRate::Hz64,
            sensors: List::Items(&ids),
        })));
        bytes.extend(frame(&Repr::Start { seq: 4 }));
        // Cut anywhere: commands are decoded across chunks.
        ap.receive(&bytes[..7]);
        ap.receive(&bytes[7..]);
        let a = answers(&mut ap);
        assert_eq!(a.len(), 3, "{a:?}");
        assert!(a[0].starts_with("Identity"));
        assert!(a[2].contains("Ack"));
        assert_eq!(ap.mode(), ApMode::Streaming);
        assert_eq!(ap.tick(), Some(1_000_000));
        let a = answers(&mut ap);
        assert!(a.iter().any(|f| f.contains("sensor_id: 1202")), "{a:?}");
        assert!(!a.iter().any(|f| f.contains("sensor_id: 1201")));
        let unknown = [9999u16];
        ap.receive(&frame(&Repr::Stop { seq: 5 }));
        ap.receive(&frame(&Repr::Configure(ConfigureRepr {
            seq: 6,
            rate: OutputRate::Hz64,
            sensors: List::Items(&unknown),
        })));
        let a = answers(&mut ap);
        assert!(a[1].contains("UnknownSensor"), "{a:?}");
        assert_eq!(ap.tick(), None);
        let mut slow = ApDevice::new(&[1201], 0, 1).with_max_rate(OutputRate::Hz128);
        slow.receive(&frame(&Repr::Configure(ConfigureRepr {
            seq: 7,
            rate: OutputRate::Hz256,
            sensors: List::Items(&[1201]),
        })));
        assert!(answers(&mut slow)[0].contains("UnsupportedRate"));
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
