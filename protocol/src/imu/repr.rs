//! Parsed frames: one `Repr` per frame kind, with `parse` and `emit`.

use super::error::{FieldProblem, FrameError};
use super::field::{self, Field, read};
use super::frame::{Frame, Header, check_crc, check_header};
use super::kind::Kind;
use super::list::{List, WireEntry};
use super::wire::MAX_SENSORS;

/// One parsed frame of any kind.
///
/// Lists borrow the bytes they were parsed from (see [`List`]), so parsing never allocates.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
pub enum Repr<'a> {
    /// See [`SampleRepr`].
    Sample(SampleRepr),
    /// See [`StatusRepr`].
    Status(StatusRepr),
    /// See [`ReplyRepr`].
    Reply(ReplyRepr),
    /// See [`IdentityRepr`].
    Identity(IdentityRepr),
    /// See [`DeviceListRepr`].
    DeviceList(DeviceListRepr<'a>),
    /// Asks for an [`IdentityRepr`].
    Identify {
        /// The host's sequence number, echoed by the answer.
        seq: u16,
    },
    /// Asks for a [`DeviceListRepr`].
    ListSensors {
        /// The host's sequence number, echoed by the answer.
        seq: u16,
    },
    /// See [`ConfigureRepr`].
    Configure(ConfigureRepr<'a>),
    /// Starts streaming sample frames of the configured sensors.
    Start {
        /// The host's sequence number, echoed by the reply.
        seq: u16,
    },
    /// Stops streaming.
    Stop {
        /// The host's sequence number, echoed by the reply.
        seq: u16,
    },
    /// Sets the sync clock: the next sample timestamps continue from `time_us`.
    TimeSync {
        /// The host's sequence number, echoed by the reply.
        seq: u16,
        /// The new sync time, microseconds.
        time_us: u64,
    },
}

impl<'a> Repr<'a> {
    /// Parses a frame, verifying its header and CRC first.
    pub fn parse(frame: &Frame<&'a [u8]>) -> Result<Repr<'a>, FrameError> {
        let bytes: &'a [u8] = frame.into_inner();
        Repr::parse_frame(check_header(bytes)?, bytes)
    }

    /// Parses the frame that `header` (already checked) opens at the start of `bytes`,
    /// verifying its CRC first. The decoder's entry point, so the header is read once; inlined
    /// so the decoder builds the frame in its return slot instead of copying it.
    #[inline(always)]
    pub(crate) fn parse_frame(header: Header, bytes: &'a [u8]) -> Result<Repr<'a>, FrameError> {
        check_crc(header, bytes)?;
        let payload = &bytes[field::payload(header.payload_len)];
        Repr::parse_payload(header.kind, payload)
    }

    /// Parses the frame at the start of `bytes`, returning it and the bytes it occupied.
    pub fn parse_bytes(bytes: &'a [u8]) -> Result<(Repr<'a>, usize), FrameError> {
        let frame = Frame::new_checked(bytes)?;
        Ok((Repr::parse(&frame)?, frame.frame_len()))
    }

    /// Parses a payload whose length already satisfies `kind`'s length rule.
    #[inline(always)]
    fn parse_payload(kind: Kind, p: &'a [u8]) -> Result<Repr<'a>, FrameError> {
        Ok(match kind {
            Kind::Sample => Repr::Sample(SampleRepr::parse(p)?),
            Kind::Status => Repr::Status(StatusRepr::parse(p)?),
            Kind::Reply => Repr::Reply(ReplyRepr::parse(p)?),
            Kind::Identity => Repr::Identity(IdentityRepr::parse(p)?),
            Kind::DeviceList => Repr::DeviceList(DeviceListRepr::parse(p)?),
            Kind::Identify => Repr::Identify { seq: seq(p) },
            Kind::ListSensors => Repr::ListSensors { seq: seq(p) },
            Kind::Configure => Repr::Configure(ConfigureRepr::parse(p)?),
            Kind::Start => Repr::Start { seq: seq(p) },
            Kind::Stop => Repr::Stop { seq: seq(p) },
            Kind::TimeSync => Repr::TimeSync {
                seq: seq(p),
                time_us: u64::from_le_bytes(read(p, field::time_sync::TIME)),
            },
        })
    }

    /// The frame kind.
    pub fn kind(&self) -> Kind {
        match self {
            Repr::Sample(_) => Kind::Sample,
            Repr::Status(_) => Kind::Status,
            Repr::Reply(_) => Kind::Reply,
            Repr::Identity(_) => Kind::Identity,
            Repr::DeviceList(_) => Kind::DeviceList,
            Repr::Identify { .. } => Kind::Identify,
            Repr::ListSensors { .. } => Kind::ListSensors,
            Repr::Configure(_) => Kind::Configure,
            Repr::Start { .. } => Kind::Start,
            Repr::Stop { .. } => Kind::Stop,
            Repr::TimeSync { .. } => Kind::TimeSync,
        }
    }

    /// The payload length this frame will have.
    pub fn payload_len(&self) -> usize {
        match self {
            Repr::DeviceList(list) => field::device_list::ENTRIES + list.sensors.wire_len(),
            Repr::Configure(config) => field::configure::SENSORS + config.sensors.wire_len(),
            _ => match self.kind().length_rule() {
                super::kind::LengthRule::Exactly(n) => n,
                super::kind::LengthRule::Entries { base, .. } => base,
            },
        }
    }

    /// The bytes the whole frame will occupy.
    pub fn buffer_len(&self) -> usize {
        field::crc(self.payload_len()).end
    }

    /// Writes the frame into the start of `buf` and returns its length.
    ///
    /// Fails if `buf` is shorter than [`Repr::buffer_len`] or a list has more entries than the
    /// kind allows. Field values are written as given: a caller may build a frame the receiver
    /// will refuse (non-finite floats, say), which fault injection relies on.
    pub fn emit(&self, buf: &mut [u8]) -> Result<usize, FrameError> {
        let kind = self.kind();
        let len = self.payload_len();
        if !kind.length_rule().accepts(len) {
            return Err(FrameError::BadLength {
                kind,
                expected: kind.length_rule(),
                got: len,
            });
        }
        let total = self.buffer_len();
        if buf.len() < total {
            return Err(FrameError::Truncated {
                expected: total,
                got: buf.len(),
            });
        }
        let mut frame = Frame::new_unchecked(&mut buf[..total]);
        frame.set_header(kind, len);
        let p = frame.payload_mut();
        match self {
            Repr::Sample(s) => s.emit(p),
            Repr::Status(s) => s.emit(p),
            Repr::Reply(r) => r.emit(p),
            Repr::Identity(i) => i.emit(p),
            Repr::DeviceList(d) => d.emit(p),
            Repr::Configure(c) => c.emit(p),
            Repr::Identify { seq }
            | Repr::ListSensors { seq }
            | Repr::Start { seq }
            | Repr::Stop { seq } => p[field::SEQ].copy_from_slice(&seq.to_le_bytes()),
            Repr::TimeSync { seq, time_us } => {
                p[field::SEQ].copy_from_slice(&seq.to_le_bytes());
                p[field::time_sync::TIME].copy_from_slice(&time_us.to_le_bytes());
            }
        }
        frame.fill_crc();
        Ok(total)
    }
}

fn seq(p: &[u8]) -> u16 {
    u16::from_le_bytes(read(p, field::SEQ))
}

fn invalid(kind: Kind, field: &'static str, problem: FieldProblem) -> FrameError {
    FrameError::InvalidField {
        kind,
        field,
        problem,
    }
}

/// Reads three little-endian `f32` starting at `at.start`.
#[inline(always)]
fn vec3(p: &[u8], at: Field) -> [f32; 3] {
    let s = at.start;
    [
        f32::from_le_bytes(read(p, s..s + 4)),
        f32::from_le_bytes(read(p, s + 4..s + 8)),
        f32::from_le_bytes(read(p, s + 8..s + 12)),
    ]
}

/// Whether all of `v` are finite, tested without a branch per value.
#[inline(always)]
fn all_finite(v: &[f32]) -> bool {
    let mut ok = true;
    for x in v {
        ok &= x.abs() < f32::INFINITY;
    }
    ok
}

fn write_vec3(p: &mut [u8], at: Field, v: [f32; 3]) {
    for (chunk, x) in p[at].chunks_exact_mut(4).zip(v) {
        chunk.copy_from_slice(&x.to_le_bytes());
    }
}

bitflags::bitflags! {
    /// Per-record status bits of a sample. Bits 6..15 are reserved: senders write 0, receivers
    /// keep them but give them no meaning.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub struct SampleStatus: u16 {
        /// An accelerometer axis hit its range limit.
        const ACCEL_CLIPPED = 1 << 0;
        /// A gyroscope axis hit its range limit.
        const GYRO_CLIPPED = 1 << 1;
        /// A magnetometer axis hit its range limit.
        const MAG_CLIPPED = 1 << 2;
        /// The sensor's battery is low.
        const LOW_BATTERY = 1 << 3;
        /// The record was lost on the radio and filled in by the access point.
        const RADIO_LOSS = 1 << 4;
        /// The sensor's button is pressed.
        const BUTTON = 1 << 5;
    }
}

bitflags::bitflags! {
    /// Per-sensor flags in a device list. Bits 3..7 are reserved.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub struct SensorFlags: u8 {
        /// The sensor is in radio contact.
        const ONLINE = 1 << 0;
        /// The sensor is selected for streaming.
        const STREAMING = 1 << 1;
        /// The sensor sits in its dock, charging.
        const CHARGING = 1 << 2;
    }
}

/// The names of the flags set in `flags`, in the lower-case spelling of the specification.
/// Reserved bits have no name and are left out.
pub fn flag_names<F: bitflags::Flags>(flags: &F) -> impl Iterator<Item = String> + '_ {
    flags
        .iter_names()
        .map(|(name, _)| name.to_ascii_lowercase())
}

#[cfg(feature = "serde")]
mod serde_names {
    //! Flags serialise as lists of names, enumerations as their names.
    use crate::imu::repr::{ApState, ReplyCode, SampleStatus, SensorFlags, flag_names};
    use serde::{Serialize, Serializer};

    fn names<F: bitflags::Flags, S: Serializer>(flags: &F, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(flag_names(flags))
    }

    impl Serialize for ApState {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            s.serialize_str(self.name())
        }
    }

    impl Serialize for ReplyCode {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            s.serialize_str(self.name())
        }
    }

    impl Serialize for SampleStatus {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            names(self, s)
        }
    }

    impl Serialize for SensorFlags {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            names(self, s)
        }
    }
}

/// One calibrated record of one sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct SampleRepr {
    /// The sensor's id (as in the device list).
    pub sensor_id: u16,
    /// Status bits of this record.
    pub status: SampleStatus,
    /// Counts records of this sensor at the output rate, wrapping; a jump means lost records.
    pub counter: u32,
    /// Sync time of the record, microseconds; all sensors of an access point share the clock.
    pub timestamp_us: u64,
    /// Acceleration, m/s², gravity included, sensor axes x, y, z.
    pub accel: [f32; 3],
    /// Angular velocity, rad/s.
    pub gyro: [f32; 3],
    /// Magnetic field, µT.
    pub mag: [f32; 3],
    /// Sensor temperature, hundredths of a degree Celsius.
    pub temperature_cdeg: i16,
    /// Time the access point held the record before sending it, µs (radio and buffering).
    pub latency_us: u32,
}

impl SampleRepr {
    #[inline(always)]
    fn parse(p: &[u8]) -> Result<SampleRepr, FrameError> {
        use field::sample as f;
        // A fixed-size view: the length rule guarantees it, and every field read below then
        // compiles without a bounds check.
        let p: &[u8; f::LEN] = p.try_into().map_err(|_| FrameError::BadLength {
            kind: Kind::Sample,
            expected: Kind::Sample.length_rule(),
            got: p.len(),
        })?;
        let (accel, gyro, mag) = (vec3(p, f::ACCEL), vec3(p, f::GYRO), vec3(p, f::MAG));
        // One branch for the nine floats on the way of every sample; names only on failure.
        let all = [accel, gyro, mag];
        if !all_finite(all.as_flattened()) {
            let field = ["accel", "gyro", "mag"]
                .into_iter()
                .zip(all)
                .find(|(_, v)| !all_finite(v))
                .map_or("accel", |(name, _)| name);
            return Err(invalid(Kind::Sample, field, FieldProblem::NotFinite));
        }
        Ok(SampleRepr {
            sensor_id: u16::from_le_bytes(read(p, f::SENSOR_ID)),
            status: SampleStatus::from_bits_retain(u16::from_le_bytes(read(p, f::STATUS))),
            counter: u32::from_le_bytes(read(p, f::COUNTER)),
            timestamp_us: u64::from_le_bytes(read(p, f::TIMESTAMP)),
            accel,
            gyro,
            mag,
            temperature_cdeg: i16::from_le_bytes(read(p, f::TEMPERATURE)),
            latency_us: u32::from_le_bytes(read(p, f::LATENCY)),
        })
    }

    fn emit(&self, p: &mut [u8]) {
        use field::sample as f;
        p[f::SENSOR_ID].copy_from_slice(&self.sensor_id.to_le_bytes());
        p[f::STATUS].copy_from_slice(&self.status.bits().to_le_bytes());
        p[f::COUNTER].copy_from_slice(&self.counter.to_le_bytes());
        p[f::TIMESTAMP].copy_from_slice(&self.timestamp_us.to_le_bytes());
        write_vec3(p, f::ACCEL, self.accel);
        write_vec3(p, f::GYRO, self.gyro);
        write_vec3(p, f::MAG, self.mag);
        p[f::TEMPERATURE].copy_from_slice(&self.temperature_cdeg.to_le_bytes());
        p[f::LATENCY].copy_from_slice(&self.latency_us.to_le_bytes());
    }
}

/// The output rates of the Opal SDK, in Hz.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[allow(missing_docs)]
pub enum OutputRate {
    Hz20,
    Hz32,
    Hz40,
    Hz64,
    Hz80,
    Hz128,
    Hz256,
    Hz512,
    Hz640,
    Hz1280,
}

impl OutputRate {
    /// Every rate, slowest first.
    pub const ALL: [OutputRate; 10] = [
        OutputRate::Hz20,
        OutputRate::Hz32,
        OutputRate::Hz40,
        OutputRate::Hz64,
        OutputRate::Hz80,
        OutputRate::Hz128,
        OutputRate::Hz256,
        OutputRate::Hz512,
        OutputRate::Hz640,
        OutputRate::Hz1280,
    ];
    /// The allowed values, as error messages state them.
    pub const ALLOWED: &'static str = "20, 32, 40, 64, 80, 128, 256, 512, 640 or 1280 Hz";

    /// The rate in Hz.
    pub const fn hz(self) -> u16 {
        match self {
            OutputRate::Hz20 => 20,
            OutputRate::Hz32 => 32,
            OutputRate::Hz40 => 40,
            OutputRate::Hz64 => 64,
            OutputRate::Hz80 => 80,
            OutputRate::Hz128 => 128,
            OutputRate::Hz256 => 256,
            OutputRate::Hz512 => 512,
            OutputRate::Hz640 => 640,
            OutputRate::Hz1280 => 1280,
        }
    }

    /// The rate of `hz`, if the SDK offers it.
    pub fn from_hz(hz: u16) -> Option<OutputRate> {
        OutputRate::ALL.into_iter().find(|r| r.hz() == hz)
    }

    fn parse(hz: u16, kind: Kind, field: &'static str) -> Result<OutputRate, FrameError> {
        OutputRate::from_hz(hz).ok_or(invalid(
            kind,
            field,
            FieldProblem::NotAllowed {
                got: hz.into(),
                allowed: OutputRate::ALLOWED,
            },
        ))
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for OutputRate {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u16(self.hz())
    }
}

/// What the access point is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ApState {
    /// Not streaming.
    Idle = 0,
    /// Streaming sample frames.
    Streaming = 1,
}

impl ApState {
    /// The name the specification and the JSON output use.
    pub const fn name(self) -> &'static str {
        match self {
            ApState::Idle => "idle",
            ApState::Streaming => "streaming",
        }
    }
}

/// The access point's heartbeat, sent once a second in every state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct StatusRepr {
    /// The access point's sync clock, microseconds.
    pub ap_time_us: u64,
    /// Idle or streaming.
    pub state: ApState,
    /// Sensors in radio contact.
    pub sensors_online: u8,
    /// The configured output rate; `None` (0 on the wire) before any configuration.
    #[cfg_attr(feature = "serde", serde(rename = "rate_hz"))]
    pub rate: Option<OutputRate>,
    /// Records lost since streaming started (radio or buffer), all sensors together.
    pub dropped_records: u32,
}

impl StatusRepr {
    fn parse(p: &[u8]) -> Result<StatusRepr, FrameError> {
        use field::status as f;
        let state = match p[f::STATE] {
            0 => ApState::Idle,
            1 => ApState::Streaming,
            got => {
                return Err(invalid(
                    Kind::Status,
                    "state",
                    FieldProblem::NotAllowed {
                        got: got.into(),
                        allowed: "0 (idle) or 1 (streaming)",
                    },
                ));
            }
        };
        let rate = match u16::from_le_bytes(read(p, f::RATE)) {
            0 => None,
            hz => Some(OutputRate::parse(hz, Kind::Status, "rate_hz")?),
        };
        Ok(StatusRepr {
            ap_time_us: u64::from_le_bytes(read(p, f::AP_TIME)),
            state,
            sensors_online: p[f::SENSORS_ONLINE],
            rate,
            dropped_records: u32::from_le_bytes(read(p, f::DROPPED)),
        })
    }

    fn emit(&self, p: &mut [u8]) {
        use field::status as f;
        p[f::AP_TIME].copy_from_slice(&self.ap_time_us.to_le_bytes());
        p[f::STATE] = self.state as u8;
        p[f::SENSORS_ONLINE] = self.sensors_online;
        let hz = self.rate.map_or(0, OutputRate::hz);
        p[f::RATE].copy_from_slice(&hz.to_le_bytes());
        p[f::DROPPED].copy_from_slice(&self.dropped_records.to_le_bytes());
    }
}

/// The outcome of a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplyCode {
    /// Done.
    Ack = 0,
    /// Not allowed now (configure or time sync while streaming, start before configure).
    BadState = 1,
    /// A configured sensor id is not paired with this access point.
    UnknownSensor = 2,
    /// The rate is valid but this access point cannot stream it for these sensors.
    UnsupportedRate = 3,
    /// The access point is busy (pairing, firmware update); retry later.
    Busy = 4,
}

impl ReplyCode {
    /// The name the specification and the JSON output use.
    pub const fn name(self) -> &'static str {
        match self {
            ReplyCode::Ack => "ack",
            ReplyCode::BadState => "bad_state",
            ReplyCode::UnknownSensor => "unknown_sensor",
            ReplyCode::UnsupportedRate => "unsupported_rate",
            ReplyCode::Busy => "busy",
        }
    }

    /// Every code, in wire order.
    pub const ALL: [ReplyCode; 5] = [
        ReplyCode::Ack,
        ReplyCode::BadState,
        ReplyCode::UnknownSensor,
        ReplyCode::UnsupportedRate,
        ReplyCode::Busy,
    ];
}

/// Ack or nack of a `configure`, `start`, `stop` or `time_sync` command, or a nack of any
/// other command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct ReplyRepr {
    /// The command's sequence number.
    pub seq: u16,
    /// The command's kind.
    pub command: Kind,
    /// The outcome.
    pub code: ReplyCode,
}

impl ReplyRepr {
    fn parse(p: &[u8]) -> Result<ReplyRepr, FrameError> {
        use field::reply as f;
        let command = Kind::from_code(p[f::COMMAND])
            .filter(|k| k.is_command())
            .ok_or(invalid(
                Kind::Reply,
                "command",
                FieldProblem::NotAllowed {
                    got: p[f::COMMAND].into(),
                    allowed: "a command kind, 0x81 to 0x86",
                },
            ))?;
        let code = ReplyCode::ALL
            .into_iter()
            .find(|c| *c as u8 == p[f::CODE])
            .ok_or(invalid(
                Kind::Reply,
                "code",
                FieldProblem::NotAllowed {
                    got: p[f::CODE].into(),
                    allowed: "0 to 4",
                },
            ))?;
        Ok(ReplyRepr {
            seq: seq(p),
            command,
            code,
        })
    }

    fn emit(&self, p: &mut [u8]) {
        use field::reply as f;
        p[field::SEQ].copy_from_slice(&self.seq.to_le_bytes());
        p[f::COMMAND] = self.command.code();
        p[f::CODE] = self.code as u8;
    }
}

/// The access point's identity, the answer to `identify`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct IdentityRepr {
    /// The `identify` command's sequence number.
    pub seq: u16,
    /// Highest protocol version the access point speaks.
    pub protocol_version: u8,
    /// Firmware version: major, minor, patch.
    pub firmware: [u8; 3],
    /// The access point's serial number.
    pub serial_number: u32,
    /// How many sensors it can stream at once, 1 to 32.
    pub max_sensors: u8,
}

impl IdentityRepr {
    fn parse(p: &[u8]) -> Result<IdentityRepr, FrameError> {
        use field::identity as f;
        let max_sensors = p[f::MAX_SENSORS];
        if max_sensors == 0 || usize::from(max_sensors) > MAX_SENSORS {
            return Err(invalid(
                Kind::Identity,
                "max_sensors",
                FieldProblem::NotAllowed {
                    got: max_sensors.into(),
                    allowed: "1 to 32",
                },
            ));
        }
        Ok(IdentityRepr {
            seq: seq(p),
            protocol_version: p[f::PROTOCOL_VERSION],
            firmware: read(p, f::FIRMWARE),
            serial_number: u32::from_le_bytes(read(p, f::SERIAL_NUMBER)),
            max_sensors,
        })
    }

    fn emit(&self, p: &mut [u8]) {
        use field::identity as f;
        p[field::SEQ].copy_from_slice(&self.seq.to_le_bytes());
        p[f::PROTOCOL_VERSION] = self.protocol_version;
        p[f::FIRMWARE].copy_from_slice(&self.firmware);
        p[f::SERIAL_NUMBER].copy_from_slice(&self.serial_number.to_le_bytes());
        p[f::MAX_SENSORS] = self.max_sensors;
    }
}

/// One sensor in a device list.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct SensorInfo {
    /// The sensor's id.
    pub sensor_id: u16,
    /// Online, streaming, charging.
    pub flags: SensorFlags,
    /// Battery charge, percent, 0 to 100.
    pub battery_pct: u8,
    /// Radio signal strength at the access point, dBm.
    pub rssi_dbm: i8,
}

impl WireEntry for SensorInfo {
    const LEN: usize = field::device_list::ENTRY_LEN;
    fn read(b: &[u8]) -> SensorInfo {
        SensorInfo {
            sensor_id: u16::from_le_bytes([b[0], b[1]]),
            flags: SensorFlags::from_bits_retain(b[2]),
            battery_pct: b[3],
            rssi_dbm: i8::from_le_bytes([b[4]]),
        }
    }
    fn write(&self, b: &mut [u8]) {
        b[0..2].copy_from_slice(&self.sensor_id.to_le_bytes());
        b[2] = self.flags.bits();
        b[3] = self.battery_pct;
        b[4] = self.rssi_dbm.to_le_bytes()[0];
    }
}

/// The sensors in radio range or paired, the answer to `list_sensors`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct DeviceListRepr<'a> {
    /// The `list_sensors` command's sequence number.
    pub seq: u16,
    /// Up to 32 sensors.
    pub sensors: List<'a, SensorInfo>,
}

/// Checks an entry-count byte against the number of entries the length implies.
fn check_count(kind: Kind, count: u8, entries: usize) -> Result<(), FrameError> {
    if usize::from(count) == entries {
        Ok(())
    } else {
        Err(invalid(
            kind,
            "count",
            FieldProblem::CountMismatch { count, entries },
        ))
    }
}

/// The count byte of a list that `emit` has already bounded to [`MAX_SENSORS`].
fn count_byte(len: usize) -> u8 {
    u8::try_from(len).unwrap_or(u8::MAX)
}

impl<'a> DeviceListRepr<'a> {
    fn parse(p: &'a [u8]) -> Result<DeviceListRepr<'a>, FrameError> {
        use field::device_list as f;
        let sensors: List<'a, SensorInfo> = List::Wire(&p[f::ENTRIES..]);
        check_count(Kind::DeviceList, p[f::COUNT], sensors.len())?;
        if let Some(bad) = sensors.iter().find(|s| s.battery_pct > 100) {
            return Err(invalid(
                Kind::DeviceList,
                "battery_pct",
                FieldProblem::NotAllowed {
                    got: bad.battery_pct.into(),
                    allowed: "0 to 100",
                },
            ));
        }
        Ok(DeviceListRepr {
            seq: seq(p),
            sensors,
        })
    }

    fn emit(&self, p: &mut [u8]) {
        use field::device_list as f;
        p[field::SEQ].copy_from_slice(&self.seq.to_le_bytes());
        p[f::COUNT] = count_byte(self.sensors.len());
        self.sensors.write(&mut p[f::ENTRIES..]);
    }
}

/// Selects the output rate and the sensors to stream (1 to 32 sensor ids).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct ConfigureRepr<'a> {
    /// The host's sequence number, echoed by the reply.
    pub seq: u16,
    /// The output rate of every selected sensor.
    #[cfg_attr(feature = "serde", serde(rename = "rate_hz"))]
    pub rate: OutputRate,
    /// The sensor ids to stream.
    pub sensors: List<'a, u16>,
}

impl<'a> ConfigureRepr<'a> {
    fn parse(p: &'a [u8]) -> Result<ConfigureRepr<'a>, FrameError> {
        use field::configure as f;
        let sensors: List<'a, u16> = List::Wire(&p[f::SENSORS..]);
        check_count(Kind::Configure, p[f::COUNT], sensors.len())?;
        let hz = u16::from_le_bytes(read(p, f::RATE));
        Ok(ConfigureRepr {
            seq: seq(p),
            rate: OutputRate::parse(hz, Kind::Configure, "rate_hz")?,
            sensors,
        })
    }

    fn emit(&self, p: &mut [u8]) {
        use field::configure as f;
        p[field::SEQ].copy_from_slice(&self.seq.to_le_bytes());
        p[f::RATE].copy_from_slice(&self.rate.hz().to_le_bytes());
        p[f::COUNT] = count_byte(self.sensors.len());
        self.sensors.write(&mut p[f::SENSORS..]);
    }
}
