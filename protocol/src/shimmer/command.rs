//! Host commands of LogAndStream and the responses they are answered with.
//!
//! A command is its opcode and a fixed number of argument bytes (a length byte first for the
//! free-text ones); nothing frames it. A "get" is answered `FF <code> <payload>`, a "set" by
//! `FF` alone, a refusal by `FE`; status and battery come in-stream (`FF 8A 71 …`). The host
//! must know every length in advance: [`Command::reply`] says what follows the ACK.

use super::calibration::{BLOCK_LEN, Block, Sensor};
use super::crc::CrcMode;
use super::error::ShimmerError;
use super::sensors::SensorSet;

/// Opcodes, as the firmware numbers them.
pub mod op {
    #![allow(missing_docs)]
    pub const INQUIRY: u8 = 0x01;
    pub const INQUIRY_RESPONSE: u8 = 0x02;
    pub const GET_SAMPLING_RATE: u8 = 0x03;
    pub const SAMPLING_RATE_RESPONSE: u8 = 0x04;
    pub const SET_SAMPLING_RATE: u8 = 0x05;
    pub const START_STREAMING: u8 = 0x07;
    pub const SET_SENSORS: u8 = 0x08;
    pub const SET_WR_ACCEL_RANGE: u8 = 0x09;
    pub const WR_ACCEL_RANGE_RESPONSE: u8 = 0x0A;
    pub const GET_WR_ACCEL_RANGE: u8 = 0x0B;
    pub const SET_CONFIG_BYTES: u8 = 0x0E;
    pub const CONFIG_BYTES_RESPONSE: u8 = 0x0F;
    pub const GET_CONFIG_BYTES: u8 = 0x10;
    pub const SET_LN_ACCEL_CALIBRATION: u8 = 0x11;
    pub const LN_ACCEL_CALIBRATION_RESPONSE: u8 = 0x12;
    pub const GET_LN_ACCEL_CALIBRATION: u8 = 0x13;
    pub const SET_GYRO_CALIBRATION: u8 = 0x14;
    pub const GYRO_CALIBRATION_RESPONSE: u8 = 0x15;
    pub const GET_GYRO_CALIBRATION: u8 = 0x16;
    pub const SET_MAG_CALIBRATION: u8 = 0x17;
    pub const MAG_CALIBRATION_RESPONSE: u8 = 0x18;
    pub const GET_MAG_CALIBRATION: u8 = 0x19;
    pub const SET_WR_ACCEL_CALIBRATION: u8 = 0x1A;
    pub const WR_ACCEL_CALIBRATION_RESPONSE: u8 = 0x1B;
    pub const GET_WR_ACCEL_CALIBRATION: u8 = 0x1C;
    pub const STOP_STREAMING: u8 = 0x20;
    pub const HARDWARE_VERSION_RESPONSE: u8 = 0x25;
    pub const GET_ALL_CALIBRATION: u8 = 0x2C;
    pub const ALL_CALIBRATION_RESPONSE: u8 = 0x2D;
    pub const GET_FIRMWARE_VERSION: u8 = 0x2E;
    pub const FIRMWARE_VERSION_RESPONSE: u8 = 0x2F;
    pub const SET_MAG_GAIN: u8 = 0x37;
    pub const MAG_GAIN_RESPONSE: u8 = 0x38;
    pub const GET_MAG_GAIN: u8 = 0x39;
    pub const GET_HARDWARE_VERSION: u8 = 0x3F;
    pub const SET_GYRO_RANGE: u8 = 0x49;
    pub const GYRO_RANGE_RESPONSE: u8 = 0x4A;
    pub const GET_GYRO_RANGE: u8 = 0x4B;
    pub const RESET_CONFIGURATION: u8 = 0x5A;
    pub const GET_STATUS: u8 = 0x72;
    pub const SET_DEVICE_NAME: u8 = 0x79;
    pub const DEVICE_NAME_RESPONSE: u8 = 0x7A;
    pub const GET_DEVICE_NAME: u8 = 0x7B;
    pub const IN_STREAM: u8 = 0x8A;
    pub const SET_CRC_MODE: u8 = 0x8B;
    pub const SET_RWC: u8 = 0x8F;
    pub const RWC_RESPONSE: u8 = 0x90;
    pub const GET_RWC: u8 = 0x91;
    pub const START_LOGGING: u8 = 0x92;
    pub const STOP_LOGGING: u8 = 0x93;
    pub const BATTERY: u8 = 0x94;
    pub const GET_BATTERY: u8 = 0x95;
    pub const TEST_CONNECTION: u8 = 0x96;
    pub const STATUS_ACK_PREFIX: u8 = 0xA3;
    pub const STATUS: u8 = 0x71;
    pub const ACK: u8 = 0xFF;
    pub const NACK: u8 = 0xFE;
    pub const DATA: u8 = 0x00;
}

/// A host command this crate speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// `01`: the rate, config bytes and channel list.
    Inquiry,
    /// `03`.
    GetSamplingRate,
    /// `05 <divider u16 LE>`.
    SetSamplingRate(u16),
    /// `08 <3 bytes>`.
    SetSensors(SensorSet),
    /// `07`.
    StartStreaming,
    /// `20`.
    StopStreaming,
    /// `2E`.
    GetFirmwareVersion,
    /// `3F`.
    GetHardwareVersion,
    /// `72`: answered in-stream, `8A 71 <status>`.
    GetStatus,
    /// `95`: answered in-stream, `8A 94 <adc lsb> <adc msb> <charger>`.
    GetBattery,
    /// `2C`: the four blocks (low-noise accelerometer, gyroscope, magnetometer, wide-range).
    GetAllCalibration,
    /// `13` / `16` / `19` / `1C`: one sensor's block.
    GetCalibration(Sensor),
    /// `11` / `14` / `17` / `1A` + 21 bytes.
    SetCalibration(Sensor, Block),
    /// `10`: config setup bytes 0–3.
    GetConfigBytes,
    /// `0E` + 4 bytes.
    SetConfigBytes([u8; 4]),
    /// `0B`.
    GetWrAccelRange,
    /// `09 <range>`.
    SetWrAccelRange(u8),
    /// `4B`.
    GetGyroRange,
    /// `49 <range>`.
    SetGyroRange(u8),
    /// `39`.
    GetMagGain,
    /// `37 <gain>`.
    SetMagGain(u8),
    /// `91`: the real-world clock.
    GetRwc,
    /// `8F <ticks since 1970 u64 LE>`.
    SetRwc(u64),
    /// `A3 <0|1>`: the ACK in front of unsolicited status packets, off or on.
    StatusAckPrefix(bool),
    /// `8B <mode>`.
    SetCrcMode(CrcMode),
    /// `96`.
    TestConnection,
    /// `5A`: the default configuration back.
    ResetConfiguration,
    /// `92`.
    StartLogging,
    /// `93`.
    StopLogging,
}

/// What follows a command's ACK.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reply {
    /// Nothing: a "set" or an action.
    AckOnly,
    /// `<code>` and a payload of fixed length.
    Fixed {
        /// The response code.
        code: u8,
        /// Payload bytes after the code.
        len: usize,
    },
    /// `02`: the inquiry, whose length its channel count gives.
    Inquiry,
    /// `<code> <len u8>` and `len` bytes (names and other text).
    LengthPrefixed {
        /// The response code.
        code: u8,
    },
    /// `8A <code>` and a payload of fixed length.
    InStream {
        /// The in-stream code (`71`, `94`).
        code: u8,
        /// Payload bytes after the code.
        len: usize,
    },
}

/// The calibration opcodes of a sensor: (set, response, get).
fn calibration_ops(sensor: Sensor) -> (u8, u8, u8) {
    match sensor {
        Sensor::LnAccel => (0x11, 0x12, 0x13),
        Sensor::Gyro => (0x14, 0x15, 0x16),
        Sensor::Mag => (0x17, 0x18, 0x19),
        Sensor::WrAccel => (0x1A, 0x1B, 0x1C),
    }
}

/// The sensor whose calibration `op` gets, sets or answers.
pub fn calibration_sensor(op: u8) -> Option<Sensor> {
    [Sensor::LnAccel, Sensor::Gyro, Sensor::Mag, Sensor::WrAccel]
        .into_iter()
        .find(|&s| {
            let (a, b, c) = calibration_ops(s);
            op == a || op == b || op == c
        })
}

/// The longest command this crate emits (a calibration block's set).
pub const MAX_COMMAND_LEN: usize = 1 + BLOCK_LEN;

impl Command {
    /// The opcode.
    pub fn opcode(&self) -> u8 {
        use Command::*;
        match *self {
            Inquiry => op::INQUIRY,
            GetSamplingRate => op::GET_SAMPLING_RATE,
            SetSamplingRate(_) => op::SET_SAMPLING_RATE,
            SetSensors(_) => op::SET_SENSORS,
            StartStreaming => op::START_STREAMING,
            StopStreaming => op::STOP_STREAMING,
            GetFirmwareVersion => op::GET_FIRMWARE_VERSION,
            GetHardwareVersion => op::GET_HARDWARE_VERSION,
            GetStatus => op::GET_STATUS,
            GetBattery => op::GET_BATTERY,
            GetAllCalibration => op::GET_ALL_CALIBRATION,
            GetCalibration(s) => calibration_ops(s).2,
            SetCalibration(s, _) => calibration_ops(s).0,
            GetConfigBytes => op::GET_CONFIG_BYTES,
            SetConfigBytes(_) => op::SET_CONFIG_BYTES,
            GetWrAccelRange => op::GET_WR_ACCEL_RANGE,
            SetWrAccelRange(_) => op::SET_WR_ACCEL_RANGE,
            GetGyroRange => op::GET_GYRO_RANGE,
            SetGyroRange(_) => op::SET_GYRO_RANGE,
            GetMagGain => op::GET_MAG_GAIN,
            SetMagGain(_) => op::SET_MAG_GAIN,
            GetRwc => op::GET_RWC,
            SetRwc(_) => op::SET_RWC,
            StatusAckPrefix(_) => op::STATUS_ACK_PREFIX,
            SetCrcMode(_) => op::SET_CRC_MODE,
            TestConnection => op::TEST_CONNECTION,
            ResetConfiguration => op::RESET_CONFIGURATION,
            StartLogging => op::START_LOGGING,
            StopLogging => op::STOP_LOGGING,
        }
    }

    /// What the command does, for messages ("set sampling rate").
    pub fn name(&self) -> &'static str {
        use Command::*;
        match self {
            Inquiry => "inquiry",
            GetSamplingRate => "get sampling rate",
            SetSamplingRate(_) => "set sampling rate",
            SetSensors(_) => "set sensors",
            StartStreaming => "start streaming",
            StopStreaming => "stop streaming",
            GetFirmwareVersion => "get firmware version",
            GetHardwareVersion => "get hardware version",
            GetStatus => "get status",
            GetBattery => "get battery",
            GetAllCalibration => "get calibration",
            GetCalibration(_) => "get one calibration block",
            SetCalibration(..) => "set one calibration block",
            GetConfigBytes => "get config bytes",
            SetConfigBytes(_) => "set config bytes",
            GetWrAccelRange => "get accelerometer range",
            SetWrAccelRange(_) => "set accelerometer range",
            GetGyroRange => "get gyroscope range",
            SetGyroRange(_) => "set gyroscope range",
            GetMagGain => "get magnetometer gain",
            SetMagGain(_) => "set magnetometer gain",
            GetRwc => "get real-world clock",
            SetRwc(_) => "set real-world clock",
            StatusAckPrefix(_) => "status ACK prefix",
            SetCrcMode(_) => "set CRC mode",
            TestConnection => "test connection",
            ResetConfiguration => "reset configuration",
            StartLogging => "start logging",
            StopLogging => "stop logging",
        }
    }

    /// The command's bytes, written into `out`; returns how many.
    pub fn emit(&self, out: &mut [u8; MAX_COMMAND_LEN]) -> usize {
        use Command::*;
        out[0] = self.opcode();
        let args: &[u8] = match self {
            SetSamplingRate(d) => &d.to_le_bytes(),
            SetSensors(s) => &s.0,
            SetCalibration(_, b) => &b.emit(),
            SetConfigBytes(c) => c,
            SetWrAccelRange(v) | SetGyroRange(v) | SetMagGain(v) => &[*v],
            SetRwc(t) => &t.to_le_bytes(),
            StatusAckPrefix(on) => &[u8::from(*on)],
            SetCrcMode(m) => &[m.code()],
            _ => &[],
        };
        out[1..1 + args.len()].copy_from_slice(args);
        1 + args.len()
    }

    /// The command's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = [0; MAX_COMMAND_LEN];
        let n = self.emit(&mut out);
        out[..n].to_vec()
    }

    /// What the device sends after its ACK.
    pub fn reply(&self) -> Reply {
        reply_of(self.opcode())
    }
}

/// What follows the ACK of the command with opcode `opcode` (the device's side uses it too).
pub fn reply_of(opcode: u8) -> Reply {
    let fixed = |code, len| Reply::Fixed { code, len };
    match opcode {
        op::INQUIRY => Reply::Inquiry,
        op::GET_SAMPLING_RATE => fixed(op::SAMPLING_RATE_RESPONSE, 2),
        op::GET_FIRMWARE_VERSION => fixed(op::FIRMWARE_VERSION_RESPONSE, 6),
        op::GET_HARDWARE_VERSION => fixed(op::HARDWARE_VERSION_RESPONSE, 1),
        op::GET_ALL_CALIBRATION => fixed(op::ALL_CALIBRATION_RESPONSE, 4 * BLOCK_LEN),
        op::GET_CONFIG_BYTES => fixed(op::CONFIG_BYTES_RESPONSE, 4),
        op::GET_WR_ACCEL_RANGE => fixed(op::WR_ACCEL_RANGE_RESPONSE, 1),
        op::GET_GYRO_RANGE => fixed(op::GYRO_RANGE_RESPONSE, 1),
        op::GET_MAG_GAIN => fixed(op::MAG_GAIN_RESPONSE, 1),
        op::GET_RWC => fixed(op::RWC_RESPONSE, 8),
        op::GET_DEVICE_NAME => Reply::LengthPrefixed {
            code: op::DEVICE_NAME_RESPONSE,
        },
        0x7E => Reply::LengthPrefixed { code: 0x7D },
        0x87 => Reply::LengthPrefixed { code: 0x86 },
        op::GET_STATUS => Reply::InStream {
            code: op::STATUS,
            len: 1,
        },
        op::GET_BATTERY => Reply::InStream {
            code: op::BATTERY,
            len: 3,
        },
        o => match calibration_sensor(o) {
            Some(s) if calibration_ops(s).2 == o => fixed(calibration_ops(s).1, BLOCK_LEN),
            _ => Reply::AckOnly,
        },
    }
}

/// Argument bytes that follow opcode `opcode` on the wire, as the firmware counts them;
/// `None` for an opcode it ignores. The device side reads commands with it.
pub fn argument_len(opcode: u8) -> Option<usize> {
    Some(match opcode {
        op::SET_SAMPLING_RATE => 2,
        op::SET_SENSORS => 3,
        op::SET_CONFIG_BYTES => 4,
        op::SET_WR_ACCEL_RANGE | op::SET_GYRO_RANGE | op::SET_MAG_GAIN => 1,
        op::SET_RWC => 8,
        op::STATUS_ACK_PREFIX | op::SET_CRC_MODE => 1,
        0x3A | 0x40 | 0x4C => 1,
        o if calibration_sensor(o).is_some_and(|s| calibration_ops(s).0 == o) => BLOCK_LEN,
        op::INQUIRY
        | op::GET_SAMPLING_RATE
        | op::START_STREAMING
        | op::STOP_STREAMING
        | op::GET_FIRMWARE_VERSION
        | op::GET_HARDWARE_VERSION
        | op::GET_STATUS
        | op::GET_BATTERY
        | op::GET_ALL_CALIBRATION
        | op::GET_CONFIG_BYTES
        | op::GET_WR_ACCEL_RANGE
        | op::GET_GYRO_RANGE
        | op::GET_MAG_GAIN
        | op::GET_RWC
        | op::GET_LN_ACCEL_CALIBRATION
        | op::GET_GYRO_CALIBRATION
        | op::GET_MAG_CALIBRATION
        | op::GET_WR_ACCEL_CALIBRATION
        | op::GET_DEVICE_NAME
        | op::TEST_CONNECTION
        | op::RESET_CONFIGURATION
        | op::START_LOGGING
        | op::STOP_LOGGING
        | 0x70
        | 0x97
        | 0x3C
        | 0x42
        | 0x4E
        | 0x7E
        | 0x87 => 0,
        _ => return None,
    })
}

/// Whether the firmware refuses `opcode` while sensing (its "set" commands).
pub fn blocked_while_sensing(opcode: u8) -> bool {
    matches!(
        opcode,
        op::SET_SAMPLING_RATE
            | op::SET_SENSORS
            | op::SET_CONFIG_BYTES
            | op::SET_WR_ACCEL_RANGE
            | op::SET_GYRO_RANGE
            | op::SET_MAG_GAIN
            | op::RESET_CONFIGURATION
            | 0x3A
            | 0x40
            | 0x4C
    ) || calibration_sensor(opcode).is_some_and(|s| calibration_ops(s).0 == opcode)
}

/// The firmware's version, `FF 2F <fw_id u16> <major u16> <minor u8> <patch u8>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FirmwareVersion {
    /// 1 BtStream, 2 SDLog, 3 LogAndStream.
    pub id: u16,
    /// Major.
    pub major: u16,
    /// Minor.
    pub minor: u8,
    /// Patch (internal).
    pub patch: u8,
}

impl FirmwareVersion {
    /// The response payload (6 bytes after the code).
    pub fn parse(payload: &[u8]) -> Result<FirmwareVersion, ShimmerError> {
        let p = need(payload, 6, "firmware version")?;
        Ok(FirmwareVersion {
            id: u16::from_le_bytes([p[0], p[1]]),
            major: u16::from_le_bytes([p[2], p[3]]),
            minor: p[4],
            patch: p[5],
        })
    }

    /// The 6 payload bytes.
    pub fn emit(&self) -> [u8; 6] {
        let [a, b] = self.id.to_le_bytes();
        let [c, d] = self.major.to_le_bytes();
        [a, b, c, d, self.minor, self.patch]
    }

    /// The firmware's name ("LogAndStream", …).
    pub fn name(&self) -> &'static str {
        match self.id {
            1 => "BtStream",
            2 => "SDLog",
            3 => "LogAndStream",
            _ => "unknown firmware",
        }
    }
}

impl core::fmt::Display for FirmwareVersion {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} {}.{}.{}",
            self.name(),
            self.major,
            self.minor,
            self.patch
        )
    }
}

/// The battery's in-stream answer, `8A 94 <adc lsb> <adc msb> <charger>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Battery {
    /// The 12-bit ADC reading.
    pub adc: u16,
    /// The charger's status bits (bit 7 STAT2, bit 6 STAT1).
    pub charger: u8,
}

impl Battery {
    /// From the 3 payload bytes.
    pub fn parse(payload: &[u8]) -> Result<Battery, ShimmerError> {
        let p = need(payload, 3, "battery")?;
        Ok(Battery {
            adc: u16::from_le_bytes([p[0], p[1]]),
            charger: p[2],
        })
    }

    /// Volts at the battery, by the divider the vendor's data channel uses (× 2).
    pub fn volts(&self) -> f64 {
        f64::from(self.adc) * 3.0 / 4095.0 * 2.0
    }
}

/// The four blocks of `FF 2D`, in its order.
pub fn parse_all_calibration(payload: &[u8]) -> Result<[(Sensor, Block); 4], ShimmerError> {
    let p = need(payload, 4 * BLOCK_LEN, "calibration (2D)")?;
    let order = [Sensor::LnAccel, Sensor::Gyro, Sensor::Mag, Sensor::WrAccel];
    let mut out = [(Sensor::LnAccel, Block::default()); 4];
    for (i, s) in order.into_iter().enumerate() {
        out[i] = (s, Block::parse(&p[i * BLOCK_LEN..])?);
    }
    Ok(out)
}

fn need<'a>(payload: &'a [u8], n: usize, what: &'static str) -> Result<&'a [u8], ShimmerError> {
    payload.get(..n).ok_or(ShimmerError::Short {
        what,
        needed: n,
        got: payload.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_are_the_bytes_the_reference_gives() {
        assert_eq!(Command::SetSamplingRate(640).to_bytes(), [0x05, 0x80, 0x02]);
        assert_eq!(
            Command::SetSensors(SensorSet([0xE0, 0x30, 0x00])).to_bytes(),
            [0x08, 0xE0, 0x30, 0x00]
        );
        assert_eq!(
            Command::SetRwc(1_700_000_000 * 32768).to_bytes(),
            [0x8F, 0x00, 0x00, 0x80, 0xF8, 0xA9, 0x32, 0x00, 0x00]
        );
        assert_eq!(Command::StatusAckPrefix(false).to_bytes(), [0xA3, 0x00]);
    }

    #[test]
    fn every_emitted_command_has_the_argument_count_the_device_reads() {
        let block = Block::default();
        let all = [
            Command::Inquiry,
            Command::GetSamplingRate,
            Command::SetSamplingRate(1),
            Command::SetSensors(SensorSet::IMU),
            Command::StartStreaming,
            Command::StopStreaming,
            Command::GetFirmwareVersion,
            Command::GetHardwareVersion,
            Command::GetStatus,
            Command::GetBattery,
            Command::GetAllCalibration,
            Command::GetCalibration(Sensor::Gyro),
            Command::SetCalibration(Sensor::WrAccel, block),
            Command::GetConfigBytes,
            Command::SetConfigBytes([1, 2, 3, 4]),
            Command::GetWrAccelRange,
            Command::SetWrAccelRange(1),
            Command::GetGyroRange,
            Command::SetGyroRange(1),
            Command::GetMagGain,
            Command::SetMagGain(1),
            Command::GetRwc,
            Command::SetRwc(5),
            Command::StatusAckPrefix(true),
            Command::SetCrcMode(CrcMode::Two),
            Command::TestConnection,
            Command::ResetConfiguration,
            Command::StartLogging,
            Command::StopLogging,
        ];
        for c in all {
            let bytes = c.to_bytes();
            assert_eq!(argument_len(bytes[0]), Some(bytes.len() - 1), "{c:?}");
        }
        assert_eq!(
            Command::GetCalibration(Sensor::Mag).reply(),
            Reply::Fixed {
                code: 0x18,
                len: 21
            }
        );
        assert_eq!(argument_len(0xB5), None);
        assert!(blocked_while_sensing(0x1A) && !blocked_while_sensing(0x1C));
    }
}
