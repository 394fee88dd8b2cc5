//! One Shimmer3 on its serial port: the host's handshake (status prefix off, hardware and
//! firmware version, streaming stopped, rate and sensors set if asked, inquiry, calibration,
//! CRC mode), every command with a timeout and a NACK named; then the packets decoded and
//! calibrated as they arrive.

use super::address::ShimmerSource;
use crate::link::{Link, serial_link};
use contingency_protocol::shimmer::{
    Battery, Command, CrcMode, Decoder, Event, FirmwareVersion, InquiryRepr, Layout, ShimmerError,
    Triads, Variant, clock, parse_all_calibration,
};
use std::io::{self, Read, Write};
use std::time::{Duration, Instant};

/// The port's baud rate: RFCOMM ignores it (the radio sets the pace); 115200 as the vendor's
/// tools open it, and what a dock's USB serial port takes.
const BAUD: u32 = 115_200;
/// How long a command's answer may take.
pub const COMMAND_TIMEOUT: Duration = Duration::from_millis(1500);
/// How long packets may still arrive after a stop's ACK (a radio's buffer).
const STOP_SETTLE: Duration = Duration::from_millis(60);
/// What the link carries, bytes a second: an RN42's default 115200-baud UART (the radio's
/// own rate is higher; the UART between it and the MCU is the narrow part).
pub const LINK_BYTES_PER_S: f64 = 11_520.0;
/// The share of it a stream may take: the rest is headroom for a radio that retries.
pub const LINK_SHARE: f64 = 0.9;

/// Why a Shimmer could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ShimmerLinkError {
    /// The port would not open.
    #[error("shimmer:{path}: cannot open: {source}")]
    Open {
        /// The port.
        path: String,
        /// What the system said.
        source: io::Error,
    },
    /// The link failed while a command was under way.
    #[error("shimmer:{path}: the link failed during {command}: {source}")]
    Link {
        /// The port.
        path: String,
        /// The command.
        command: &'static str,
        /// What the system said.
        source: io::Error,
    },
    /// No answer within the timeout.
    #[error(
        "shimmer:{path}: no answer to {command} (0x{opcode:02X}) within {timeout_ms} ms: is it a Shimmer3 running LogAndStream, switched on and paired?"
    )]
    Silent {
        /// The port.
        path: String,
        /// The command.
        command: &'static str,
        /// Its opcode.
        opcode: u8,
        /// The timeout.
        timeout_ms: u128,
    },
    /// The device refused a command.
    #[error(
        "shimmer:{path}: the device refused {command} (0x{opcode:02X}) with a NACK: it refuses settings while it is sensing or in SD-sync mode (stop its logging, or undock and power-cycle it)"
    )]
    Refused {
        /// The port.
        path: String,
        /// The command.
        command: &'static str,
        /// Its opcode.
        opcode: u8,
    },
    /// An answer that cannot be read.
    #[error("shimmer:{path}: the answer to {command}: {source}")]
    Answer {
        /// The port.
        path: String,
        /// The command.
        command: &'static str,
        /// What is wrong with it.
        source: ShimmerError,
    },
    /// Hardware this driver does not read.
    #[error(
        "shimmer:{path}: {what} is not supported: this driver reads Shimmer3 (hardware version 3) only"
    )]
    Hardware {
        /// The port.
        path: String,
        /// What it is.
        what: String,
    },
    /// Firmware that does not stream.
    #[error(
        "shimmer:{path}: {firmware} does not stream over Bluetooth: flash LogAndStream (or BtStream) with Consensys"
    )]
    Firmware {
        /// The port.
        path: String,
        /// The firmware.
        firmware: FirmwareVersion,
    },
    /// A sensor set without an accelerometer.
    #[error(
        "shimmer:{path}: its sensors ({sensors}) include no accelerometer: set `sensors=wr_accel,gyro` (or ln_accel)"
    )]
    NoAccelerometer {
        /// The port.
        path: String,
        /// The channels it streams.
        sensors: String,
    },
    /// More bytes a second than the link carries.
    #[error(
        "shimmer:{path}: {packet} bytes a packet at {rate_hz:.1} Hz is {need:.0} bytes/s, above the {share:.0} % of the link's {capacity:.0} bytes/s a stream may take: lower the rate or stream fewer sensors"
    )]
    Budget {
        /// The port.
        path: String,
        /// Bytes a packet.
        packet: usize,
        /// Packets a second.
        rate_hz: f64,
        /// Bytes a second.
        need: f64,
        /// The link's capacity, bytes a second.
        capacity: f64,
        /// The share allowed, %.
        share: f64,
    },
}

impl From<ShimmerLinkError> for io::Error {
    /// For the link's opener, which speaks `io::Error` as every transport's does.
    fn from(e: ShimmerLinkError) -> io::Error {
        let kind = match &e {
            ShimmerLinkError::Open { source, .. } | ShimmerLinkError::Link { source, .. } => {
                source.kind()
            }
            ShimmerLinkError::Silent { .. } => io::ErrorKind::TimedOut,
            _ => io::ErrorKind::InvalidData,
        };
        io::Error::new(kind, e)
    }
}

/// What a command was answered with.
enum Answer {
    Ack,
    Response(Vec<u8>),
}

/// A data packet, decoded and calibrated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Packet {
    /// The 24-bit timestamp.
    pub timestamp: u32,
    /// Acceleration, m/s² (gravity included).
    pub accel: [f64; 3],
    /// Angular velocity, deg/s.
    pub gyro: [f64; 3],
}

/// What the handshake learnt of a device.
#[derive(Debug, Clone)]
pub struct DeviceInfo {
    /// Its firmware.
    pub firmware: FirmwareVersion,
    /// The packets' layout.
    pub layout: Layout,
    /// The sampling-rate divider.
    pub divider: u16,
    /// Its calibrations for the configured ranges.
    pub triads: Triads,
    /// The CRC mode in force.
    pub crc: CrcMode,
    /// Its battery, as it answered.
    pub battery: Option<Battery>,
}

impl DeviceInfo {
    /// Packets a second.
    pub fn rate_hz(&self) -> f64 {
        clock::rate_of(self.divider).unwrap_or(0.0)
    }

    /// Bytes of one packet on the wire.
    pub fn packet_len(&self) -> usize {
        1 + self.layout.sample_len() + self.crc.bytes()
    }
}

/// One Shimmer3, handshaken.
pub struct Connection {
    port: Port,
    /// What the handshake learnt.
    pub info: DeviceInfo,
}

impl std::fmt::Debug for Connection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Connection")
            .field("path", &self.port.path)
            .finish_non_exhaustive()
    }
}

/// A device's link and its decoder.
struct Port {
    path: String,
    link: Link,
    decoder: Decoder,
    buf: Box<[u8; 1024]>,
}

impl Port {
    /// Writes `command`, and tells the decoder its answer is due.
    fn send(&mut self, command: Command) -> io::Result<()> {
        let writer = self
            .link
            .writer
            .as_mut()
            .ok_or(io::ErrorKind::Unsupported)?;
        writer.write_all(&command.to_bytes())?;
        self.decoder.expect(command.opcode());
        Ok(())
    }

    /// Sends `command` and waits for its ACK (and response) up to [`COMMAND_TIMEOUT`].
    fn command(&mut self, command: Command) -> Result<Answer, ShimmerLinkError> {
        let name = command.name();
        let link_error = |path: &str, source| ShimmerLinkError::Link {
            path: path.to_owned(),
            command: name,
            source,
        };
        self.send(command).map_err(|e| link_error(&self.path, e))?;
        let deadline = Instant::now() + COMMAND_TIMEOUT;
        loop {
            while let Some(event) = self.decoder.next_event() {
                match event {
                    Event::Ack { command: c } if c == command.opcode() => return Ok(Answer::Ack),
                    Event::Response {
                        command: c,
                        payload,
                        ..
                    } if c == command.opcode() => {
                        return Ok(Answer::Response(payload.to_vec()));
                    }
                    Event::Nack { command: c } if c == command.opcode() => {
                        return Err(ShimmerLinkError::Refused {
                            path: self.path.to_owned(),
                            command: name,
                            opcode: c,
                        });
                    }
                    _ => {}
                }
            }
            if Instant::now() >= deadline {
                self.decoder.forget_pending();
                return Err(ShimmerLinkError::Silent {
                    path: self.path.to_owned(),
                    command: name,
                    opcode: command.opcode(),
                    timeout_ms: COMMAND_TIMEOUT.as_millis(),
                });
            }
            match self.link.reader.read(&mut self.buf[..]) {
                Ok(n) => {
                    let mut rest = &self.buf[..n];
                    while !rest.is_empty() {
                        let taken = self.decoder.push(rest);
                        rest = &rest[taken..];
                        while taken == 0 && self.decoder.next_event().is_some() {}
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::TimedOut => {}
                Err(e) => return Err(link_error(&self.path, e)),
            }
        }
    }

    /// Reads and drops what comes within `wait`, and starts the decoder afresh.
    fn drain(&mut self, wait: Duration) -> io::Result<()> {
        let until = Instant::now() + wait;
        while Instant::now() < until {
            match self.link.reader.read(&mut self.buf[..]) {
                Ok(_) => {}
                Err(e) if e.kind() == io::ErrorKind::TimedOut => {}
                Err(e) => return Err(e),
            }
        }
        self.decoder = Decoder::new();
        Ok(())
    }

    /// `command`'s response payload (an ACK alone is an answer that cannot be read).
    fn get(&mut self, command: Command) -> Result<Vec<u8>, ShimmerLinkError> {
        match self.command(command)? {
            Answer::Response(p) => Ok(p),
            Answer::Ack => Err(self.answer(
                command,
                ShimmerError::Short {
                    what: "response",
                    needed: 1,
                    got: 0,
                },
            )),
        }
    }

    fn answer(&self, command: Command, source: ShimmerError) -> ShimmerLinkError {
        ShimmerLinkError::Answer {
            path: self.path.to_owned(),
            command: command.name(),
            source,
        }
    }
}

impl Connection {
    /// Opens the device at `path` and runs the handshake for `source`'s settings.
    pub fn open(path: &str, source: &ShimmerSource) -> Result<Connection, ShimmerLinkError> {
        let link = serial_link(path, BAUD).map_err(|source| ShimmerLinkError::Open {
            path: path.to_owned(),
            source,
        })?;
        let mut port = Port {
            path: path.to_owned(),
            link,
            decoder: Decoder::new(),
            buf: Box::new([0; 1024]),
        };
        let info = handshake(&mut port, source)?;
        Ok(Connection { port, info })
    }

    /// The port.
    pub fn path(&self) -> &str {
        &self.port.path
    }

    /// The link (its descriptor, for a reader that polls several).
    pub fn link(&self) -> &Link {
        &self.port.link
    }

    /// Starts streaming: `07` written; its ACK is read with the packets.
    pub fn start(&mut self) -> io::Result<()> {
        self.port.send(Command::StartStreaming)
    }

    /// Stops streaming: `20` written; its ACK is read with the packets.
    pub fn stop(&mut self) -> io::Result<()> {
        self.port.send(Command::StopStreaming)
    }

    /// Reads what the link has (waiting up to its read timeout) and hands each packet to
    /// `on_packet`, calibrated. A read error is the link's end.
    pub fn read(&mut self, on_packet: &mut dyn FnMut(Packet)) -> io::Result<()> {
        let port = &mut self.port;
        let n = match port.link.reader.read(&mut port.buf[..]) {
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::TimedOut => return Ok(()),
            Err(e) => return Err(e),
        };
        let mut rest = &port.buf[..n];
        loop {
            let taken = port.decoder.push(rest);
            rest = &rest[taken..];
            while let Some(event) = port.decoder.next_event() {
                match event {
                    Event::Packet {
                        timestamp, values, ..
                    } => {
                        if let Some((accel, gyro)) = self.info.triads.motion(values) {
                            on_packet(Packet {
                                timestamp,
                                accel,
                                gyro,
                            });
                        }
                    }
                    Event::Corrupt { offset, reason } => {
                        tracing::debug!(path = %port.path, offset, %reason, "Shimmer bytes refused");
                    }
                    Event::Status { status } => {
                        tracing::info!(path = %port.path, status = format!("{status:08b}"), "Shimmer status");
                    }
                    _ => {}
                }
            }
            if rest.is_empty() {
                return Ok(());
            }
        }
    }
}

/// The host's side, command by command (see the module's doc).
fn handshake(port: &mut Port, source: &ShimmerSource) -> Result<DeviceInfo, ShimmerLinkError> {
    quiet(port)?;
    let firmware = identify(port)?;
    if let Some(divider) = source.divider {
        port.command(Command::SetSamplingRate(divider))?;
    }
    if let Some(sensors) = source.sensors {
        port.command(Command::SetSensors(sensors))?;
    }
    let (layout, divider, triads) = stream_layout(port, source)?;
    let battery = match port.get(Command::GetBattery) {
        Ok(p) => Battery::parse(&p).ok(),
        Err(ShimmerLinkError::Silent { .. }) => None,
        Err(e) => return Err(e),
    };
    let crc = crc_mode(port, source)?;
    let info = DeviceInfo {
        firmware,
        layout,
        divider,
        triads,
        crc,
        battery,
    };
    check_budget(&port.path, &info)?;
    Ok(info)
}

/// First of all, quiet: a device another host left streaming refuses every setting, and
/// until the inquiry says how long its packets are, their bytes cannot be told from answers.
/// Its packets still on the way (and any byte taken for the ACK) are read and dropped. Then
/// the status prefix off: it is back on after every disconnect; firmware before 0.15.4
/// ignores the command (no answer), and then keeps it.
fn quiet(port: &mut Port) -> Result<(), ShimmerLinkError> {
    port.command(Command::StopStreaming)?;
    port.drain(STOP_SETTLE)
        .map_err(|source| ShimmerLinkError::Link {
            path: port.path.to_owned(),
            command: Command::StopStreaming.name(),
            source,
        })?;
    match port.command(Command::StatusAckPrefix(false)) {
        Ok(_) => Ok(()),
        Err(ShimmerLinkError::Silent { .. }) => {
            tracing::warn!(path = %port.path, "no answer to A3 (status ACK prefix off): an old firmware's unsolicited status may be mistaken for an answer");
            Ok(())
        }
        Err(other) => Err(other),
    }
}

/// The hardware (a Shimmer3, else refused by name) and its firmware (one that streams).
fn identify(port: &mut Port) -> Result<FirmwareVersion, ShimmerLinkError> {
    let path = port.path.to_owned();
    let hw = port.get(Command::GetHardwareVersion)?;
    let what = match hw.first().copied().and_then(Variant::from_hardware) {
        Some(Variant::Shimmer3) => None,
        Some(v) => Some(format!("{} (hardware version {})", v.name(), v.hardware())),
        None => Some(format!("hardware version {hw:?}")),
    };
    if let Some(what) = what {
        return Err(ShimmerLinkError::Hardware { path, what });
    }
    let fw = port.get(Command::GetFirmwareVersion)?;
    let firmware =
        FirmwareVersion::parse(&fw).map_err(|e| port.answer(Command::GetFirmwareVersion, e))?;
    if firmware.id == 2 {
        return Err(ShimmerLinkError::Firmware { path, firmware });
    }
    Ok(firmware)
}

/// The packets' layout and rate (the inquiry) and the calibration of the configured ranges;
/// a set without an accelerometer is refused.
fn stream_layout(
    port: &mut Port,
    source: &ShimmerSource,
) -> Result<(Layout, u16, Triads), ShimmerLinkError> {
    let inquiry = port.get(Command::Inquiry)?;
    let inquiry = InquiryRepr::parse(Variant::Shimmer3, &inquiry)
        .map_err(|e| port.answer(Command::Inquiry, e))?;
    let layout = inquiry
        .layout(source.chip)
        .map_err(|e| port.answer(Command::Inquiry, e))?;
    port.decoder.set_layout(layout, inquiry.divider);
    let blocks = port.get(Command::GetAllCalibration)?;
    let blocks =
        parse_all_calibration(&blocks).map_err(|e| port.answer(Command::GetAllCalibration, e))?;
    let block = |s| {
        blocks
            .iter()
            .find(|(b, _)| *b == s)
            .map(|(_, b)| *b)
            .unwrap_or_default()
    };
    let triads =
        Triads::new(&layout, block).map_err(|e| port.answer(Command::GetAllCalibration, e))?;
    if triads.accel().is_none() {
        let sensors: Vec<&str> = layout.channels().iter().map(|c| c.name()).collect();
        return Err(ShimmerLinkError::NoAccelerometer {
            path: port.path.to_owned(),
            sensors: sensors.join(", "),
        });
    }
    Ok((layout, inquiry.divider, triads))
}

/// Turns CRC mode on if asked and taken: a firmware without it ignores `8B` (no answer) or
/// refuses it, and the stream goes on without.
fn crc_mode(port: &mut Port, source: &ShimmerSource) -> Result<CrcMode, ShimmerLinkError> {
    if !source.crc {
        return Ok(CrcMode::Off);
    }
    match port.command(Command::SetCrcMode(CrcMode::Two)) {
        Ok(_) => {
            port.decoder.set_crc(CrcMode::Two);
            Ok(CrcMode::Two)
        }
        Err(ShimmerLinkError::Silent { .. } | ShimmerLinkError::Refused { .. }) => {
            tracing::warn!(path = %port.path, "the firmware takes no CRC mode: damaged packets can be found by their timestamps only");
            Ok(CrcMode::Off)
        }
        Err(e) => Err(e),
    }
}

/// Refuses a stream the link cannot carry.
fn check_budget(path: &str, info: &DeviceInfo) -> Result<(), ShimmerLinkError> {
    let need = info.packet_len() as f64 * info.rate_hz();
    if need > LINK_BYTES_PER_S * LINK_SHARE {
        return Err(ShimmerLinkError::Budget {
            path: path.to_owned(),
            packet: info.packet_len(),
            rate_hz: info.rate_hz(),
            need,
            capacity: LINK_BYTES_PER_S,
            share: LINK_SHARE * 100.0,
        });
    }
    Ok(())
}
