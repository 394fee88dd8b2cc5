//! The access point's side of the session flow (docs/imu-protocol.md, "Session flow"): the
//! host's commands decoded, each answered, and the mode they lead to. Sans-IO: the caller
//! feeds the host's bytes, writes the answer bytes to its link, and starts or stops its own
//! stream of samples on the [`Change`]s. The simulator's fake access point and the LSL
//! bridge both answer through it, so both keep the same rules.

use super::decoder::{Decoder, Event};
use super::kind::Kind;
use super::list::List;
use super::repr::{
    DeviceListRepr, IdentityRepr, OutputRate, ReplyCode, ReplyRepr, Repr, SensorFlags, SensorInfo,
};
use super::wire::{MAX_FRAME_LEN, MAX_SENSORS};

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

/// What a command changed, for the caller's stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// `start` began streaming the configured sensors at the configured rate.
    Started,
    /// `stop` ended the stream.
    Stopped,
    /// `time_sync` set the sync clock to this time, µs.
    TimeSynced(u64),
}

/// A host command, owned (the decoder's frames borrow the bytes).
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

/// The access point's side of the session flow.
#[derive(Debug)]
pub struct DeviceSide {
    decoder: Decoder,
    /// Its answer to `identify` (the `seq` is the command's).
    identity: IdentityRepr,
    /// The paired sensors (their flags are made from the mode).
    paired: Vec<SensorInfo>,
    mode: ApMode,
    rate: OutputRate,
    selected: Vec<u16>,
    /// The highest rate it streams; a faster `configure` gets `unsupported_rate`.
    max_rate: OutputRate,
}

impl DeviceSide {
    /// An access point that identifies as `identity` with the sensors `paired`, streaming
    /// up to the protocol's highest rate.
    pub fn new(identity: IdentityRepr, paired: Vec<SensorInfo>) -> DeviceSide {
        DeviceSide {
            decoder: Decoder::new(),
            identity,
            paired,
            mode: ApMode::Idle,
            rate: OutputRate::Hz128,
            selected: Vec::new(),
            max_rate: OutputRate::Hz1280,
        }
    }

    /// The same access point streaming at most `rate`.
    pub fn with_max_rate(mut self, rate: OutputRate) -> DeviceSide {
        self.max_rate = rate;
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

    /// The configured sensors.
    pub fn selected(&self) -> &[u16] {
        &self.selected
    }

    /// Takes the host's bytes (in any chunking): each complete command's answer is appended
    /// to `out`, and what it changed told to `changed`.
    pub fn receive(&mut self, bytes: &[u8], out: &mut Vec<u8>, mut changed: impl FnMut(Change)) {
        let mut commands = Vec::new();
        self.decoder.feed(bytes, |event| {
            if let Event::Frame { repr, .. } = event {
                commands.extend(Command::of(&repr));
            }
        });
        for command in commands {
            if let Some(change) = self.answer(command, out) {
                changed(change);
            }
        }
    }

    fn answer(&mut self, command: Command, out: &mut Vec<u8>) -> Option<Change> {
        let (seq, kind, code, change) = match command {
            Command::Identify(seq) => {
                emit(
                    &Repr::Identity(IdentityRepr {
                        seq,
                        ..self.identity
                    }),
                    out,
                );
                return None;
            }
            Command::ListSensors(seq) => {
                self.list(seq, out);
                return None;
            }
            Command::Configure(seq, rate, ids) => {
                let code = self.configure(rate, ids);
                (seq, Kind::Configure, code, None)
            }
            Command::TimeSync(seq, time_us) => match self.mode {
                ApMode::Streaming => (seq, Kind::TimeSync, ReplyCode::BadState, None),
                _ => (
                    seq,
                    Kind::TimeSync,
                    ReplyCode::Ack,
                    Some(Change::TimeSynced(time_us)),
                ),
            },
            Command::Start(seq) => match self.mode {
                ApMode::Idle => (seq, Kind::Start, ReplyCode::BadState, None),
                ApMode::Streaming => (seq, Kind::Start, ReplyCode::Ack, None),
                ApMode::Configured => {
                    self.mode = ApMode::Streaming;
                    (seq, Kind::Start, ReplyCode::Ack, Some(Change::Started))
                }
            },
            Command::Stop(seq) => {
                // Idempotent: only a stream is stopped (and leaves the access point configured).
                let streaming = self.mode == ApMode::Streaming;
                if streaming {
                    self.mode = ApMode::Configured;
                }
                let change = streaming.then_some(Change::Stopped);
                (seq, Kind::Stop, ReplyCode::Ack, change)
            }
        };
        emit(
            &Repr::Reply(ReplyRepr {
                seq,
                command: kind,
                code,
            }),
            out,
        );
        change
    }

    /// `configure`: refused while streaming, for a sensor not paired, or above the rate.
    fn configure(&mut self, rate: OutputRate, ids: Vec<u16>) -> ReplyCode {
        if self.mode == ApMode::Streaming {
            ReplyCode::BadState
        } else if ids
            .iter()
            .any(|id| !self.paired.iter().any(|s| s.sensor_id == *id))
        {
            ReplyCode::UnknownSensor
        } else if rate.hz() > self.max_rate.hz() {
            ReplyCode::UnsupportedRate
        } else {
            self.rate = rate;
            self.selected = ids;
            self.mode = ApMode::Configured;
            ReplyCode::Ack
        }
    }

    /// `device_list`: the paired sensors, online, and streaming if configured.
    fn list(&self, seq: u16, out: &mut Vec<u8>) {
        let infos: Vec<SensorInfo> = self
            .paired
            .iter()
            .take(MAX_SENSORS)
            .map(|s| SensorInfo {
                flags: if self.selected.contains(&s.sensor_id) {
                    SensorFlags::ONLINE | SensorFlags::STREAMING
                } else {
                    SensorFlags::ONLINE
                },
                ..*s
            })
            .collect();
        emit(
            &Repr::DeviceList(DeviceListRepr {
                seq,
                sensors: List::Items(&infos),
            }),
            out,
        );
    }
}

/// Appends `repr`'s frame to `out`.
fn emit(repr: &Repr<'_>, out: &mut Vec<u8>) {
    let mut frame = [0u8; MAX_FRAME_LEN];
    if let Ok(n) = repr.emit(&mut frame) {
        out.extend_from_slice(&frame[..n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imu::ConfigureRepr;

    fn frame(repr: &Repr<'_>) -> Vec<u8> {
        let mut out = Vec::new();
        emit(repr, &mut out);
        out
    }

    fn device() -> DeviceSide {
        let identity = IdentityRepr {
            seq: 0,
            protocol_version: 1,
            firmware: [1, 0, 0],
            serial_number: 7,
            max_sensors: 32,
        };
        let sensor = |sensor_id| SensorInfo {
            sensor_id,
            flags: SensorFlags::empty(),
            battery_pct: 90,
            rssi_dbm: -50,
        };
        DeviceSide::new(identity, vec![sensor(1201), sensor(1202)])
    }

    /// The answers to `bytes`, each as the decoder's `Debug` of it, and the changes.
    fn answer(d: &mut DeviceSide, bytes: &[u8]) -> (Vec<String>, Vec<Change>) {
        let (mut out, mut changes) = (Vec::new(), Vec::new());
        d.receive(bytes, &mut out, |c| changes.push(c));
        let mut answers = Vec::new();
        Decoder::new().feed(&out, |e| {
            if let Event::Frame { repr, .. } = e {
                answers.push(format!("{repr:?}"));
            }
        });
        (answers, changes)
    }

    #[test]
    fn start_needs_configure_and_stop_ends_the_stream() {
        let mut d = device();
        let (a, c) = answer(&mut d, &frame(&Repr::Start { seq: 1 }));
        assert!(a[0].contains("BadState") && c.is_empty(), "{a:?}");
        let ids = [1202u16];
        let mut bytes = frame(&Repr::Identify { seq: 2 });
        bytes.extend(frame(&Repr::Configure(ConfigureRepr {
            seq: 3,
            rate: OutputRate::Hz64,
            sensors: List::Items(&ids),
        })));
        bytes.extend(frame(&Repr::Start { seq: 4 }));
        // Cut anywhere: commands are decoded across chunks.
        answer(&mut d, &bytes[..7]);
        let (a, c) = answer(&mut d, &bytes[7..]);
        assert_eq!(a.len(), 3, "{a:?}");
        assert!(a[0].starts_with("Identity") && a[0].contains("serial_number: 7"));
        assert_eq!(c, [Change::Started]);
        assert_eq!(
            (d.mode(), d.rate(), d.selected()),
            (ApMode::Streaming, OutputRate::Hz64, &ids[..])
        );
        let (a, _) = answer(&mut d, &frame(&Repr::ListSensors { seq: 5 }));
        assert!(a[0].contains("STREAMING"), "{a:?}");
        let (a, _) = answer(&mut d, &frame(&Repr::TimeSync { seq: 6, time_us: 9 }));
        assert!(a[0].contains("BadState"), "no sync while streaming: {a:?}");
        let (_, c) = answer(&mut d, &frame(&Repr::Stop { seq: 7 }));
        assert_eq!(c, [Change::Stopped]);
        let (_, c) = answer(&mut d, &frame(&Repr::TimeSync { seq: 8, time_us: 9 }));
        assert_eq!(c, [Change::TimeSynced(9)]);
    }

    #[test]
    fn configure_refuses_unknown_sensors_and_rates_above_the_devices() {
        let mut d = device().with_max_rate(OutputRate::Hz128);
        for (ids, rate, code) in [
            (&[9999u16][..], OutputRate::Hz64, "UnknownSensor"),
            (&[1201u16][..], OutputRate::Hz256, "UnsupportedRate"),
        ] {
            let (a, _) = answer(
                &mut d,
                &frame(&Repr::Configure(ConfigureRepr {
                    seq: 1,
                    rate,
                    sensors: List::Items(ids),
                })),
            );
            assert!(a[0].contains(code), "{a:?}");
        }
        assert_eq!(d.mode(), ApMode::Idle);
    }
}
