//! The device's side of LogAndStream, sans-IO: commands in, the firmware's answers out, by its
//! rules (a "set" refused while sensing, unknown opcodes ignored, the ACK prefix and CRC mode
//! back to their defaults on a new connection). The simulator's fake Shimmer3 is this state
//! machine on a pty; the tests use it as the host decoder's peer.

use super::calibration::{BLOCK_LEN, Block, Sensor};
use super::channel::MagChip;
use super::command::{
    FirmwareVersion, Reply, argument_len, blocked_while_sensing, calibration_sensor, op, reply_of,
};
use super::crc::CrcMode;
use super::inquiry::{InquiryRepr, Variant};
use super::layout::Layout;
use super::sensors::SensorSet;

/// What a device is and holds.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceConfig {
    /// Its firmware.
    pub firmware: FirmwareVersion,
    /// Its magnetometer chip.
    pub chip: MagChip,
    /// Sampling-rate divider.
    pub divider: u16,
    /// Sensors sampled.
    pub sensors: SensorSet,
    /// Config setup bytes 0–3 (the ranges live in them).
    pub config: [u8; 4],
    /// Its name (`7B`).
    pub name: Vec<u8>,
    /// Its real-world clock's offset, ticks since 1970 at counter 0.
    pub rwc: u64,
    /// Calibration blocks, one per sensor per range index.
    pub calibration: Vec<(Sensor, u8, Block)>,
}

impl DeviceConfig {
    /// A LogAndStream 0.16.0 Shimmer3 at 51.2 Hz with the IMU sensors, ±2 g, 500 deg/s and the
    /// firmware's default calibration.
    pub fn new(chip: MagChip) -> DeviceConfig {
        DeviceConfig {
            firmware: FirmwareVersion {
                id: 3,
                major: 0,
                minor: 16,
                patch: 0,
            },
            chip,
            divider: 640,
            sensors: SensorSet::IMU,
            config: [0x00, 0x00, 0x01, 0x00],
            name: b"Shimmer_0000".to_vec(),
            rwc: 0,
            calibration: Vec::new(),
        }
    }

    /// The range index that selects `sensor`'s block.
    pub fn range(&self, sensor: Sensor) -> u8 {
        match sensor {
            Sensor::LnAccel => 0,
            Sensor::WrAccel => (self.config[0] >> 2) & 0x03,
            Sensor::Gyro => self.config[2] & 0x03,
            Sensor::Mag => self.config[2] >> 5,
        }
    }

    /// `sensor`'s block for its configured range: its own, else the firmware's default.
    pub fn block(&self, sensor: Sensor) -> Block {
        let range = self.range(sensor);
        self.calibration
            .iter()
            .find(|(s, r, _)| *s == sensor && *r == range)
            .map_or_else(|| Block::firmware_default(sensor, range), |(_, _, b)| *b)
    }

    /// Stores `block` for `sensor`'s configured range.
    pub fn set_block(&mut self, sensor: Sensor, block: Block) {
        let range = self.range(sensor);
        self.calibration
            .retain(|(s, r, _)| !(*s == sensor && *r == range));
        self.calibration.push((sensor, range, block));
    }

    /// The packet layout of its sensors.
    pub fn layout(&self) -> Layout {
        self.sensors.layout(self.chip)
    }

    /// The answer to "get" command `opcode`, as `(response code, payload)`; `None` for any
    /// other command.
    fn get(&self, opcode: u8) -> Option<(u8, Vec<u8>)> {
        let one = |code, v: u8| Some((code, vec![v]));
        match opcode {
            op::INQUIRY => Some((op::INQUIRY_RESPONSE, self.inquiry().emit())),
            op::GET_SAMPLING_RATE => Some((
                op::SAMPLING_RATE_RESPONSE,
                self.divider.to_le_bytes().to_vec(),
            )),
            op::GET_FIRMWARE_VERSION => {
                Some((op::FIRMWARE_VERSION_RESPONSE, self.firmware.emit().to_vec()))
            }
            op::GET_HARDWARE_VERSION => {
                one(op::HARDWARE_VERSION_RESPONSE, Variant::Shimmer3.hardware())
            }
            op::GET_ALL_CALIBRATION => {
                let mut all = Vec::with_capacity(4 * BLOCK_LEN);
                for s in [Sensor::LnAccel, Sensor::Gyro, Sensor::Mag, Sensor::WrAccel] {
                    all.extend_from_slice(&self.block(s).emit());
                }
                Some((op::ALL_CALIBRATION_RESPONSE, all))
            }
            op::GET_CONFIG_BYTES => Some((op::CONFIG_BYTES_RESPONSE, self.config.to_vec())),
            op::GET_WR_ACCEL_RANGE => one(op::WR_ACCEL_RANGE_RESPONSE, self.range(Sensor::WrAccel)),
            op::GET_GYRO_RANGE => one(op::GYRO_RANGE_RESPONSE, self.range(Sensor::Gyro)),
            op::GET_MAG_GAIN => one(op::MAG_GAIN_RESPONSE, self.range(Sensor::Mag)),
            op::GET_RWC => Some((op::RWC_RESPONSE, self.rwc.to_le_bytes().to_vec())),
            op::GET_DEVICE_NAME => {
                let name = &self.name[..self.name.len().min(255)];
                let mut payload = vec![name.len() as u8];
                payload.extend_from_slice(name);
                Some((op::DEVICE_NAME_RESPONSE, payload))
            }
            // Experiment id (none) and config time (0), as an unconfigured device holds them.
            0x7E => Some((0x7D, vec![0])),
            0x87 => Some((0x86, vec![1, b'0'])),
            o => match (calibration_sensor(o), reply_of(o)) {
                (Some(sensor), Reply::Fixed { code, .. }) => {
                    Some((code, self.block(sensor).emit().to_vec()))
                }
                _ => None,
            },
        }
    }

    /// Takes "set" command `opcode` (a command this type does not hold, such as a logging
    /// command, is acknowledged and changes nothing); false if the firmware refuses it.
    fn set(&mut self, opcode: u8, args: &[u8]) -> bool {
        let arg = args.first().copied().unwrap_or(0);
        match opcode {
            op::SET_SAMPLING_RATE => {
                let divider = u16::from_le_bytes([arg, args.get(1).copied().unwrap_or(0)]);
                if divider == 0 {
                    return false;
                }
                self.divider = divider;
            }
            op::SET_SENSORS => {
                let mut set = [0u8; 3];
                set.iter_mut().zip(args).for_each(|(s, a)| *s = *a);
                self.sensors = SensorSet(set);
            }
            op::SET_CONFIG_BYTES => self.config.iter_mut().zip(args).for_each(|(c, a)| *c = *a),
            op::SET_WR_ACCEL_RANGE => {
                self.config[0] = (self.config[0] & !0x0C) | ((arg & 0x03) << 2)
            }
            op::SET_GYRO_RANGE => self.config[2] = (self.config[2] & !0x03) | (arg & 0x03),
            op::SET_MAG_GAIN => self.config[2] = (self.config[2] & 0x1F) | ((arg & 0x07) << 5),
            op::SET_RWC => self.rwc = u64::from_le_bytes(args.try_into().unwrap_or([0; 8])),
            op::SET_DEVICE_NAME => self.name = args.get(1..).unwrap_or_default().to_vec(),
            op::RESET_CONFIGURATION => {
                *self = DeviceConfig {
                    firmware: self.firmware,
                    ..DeviceConfig::new(self.chip)
                }
            }
            o => {
                if let (Some(sensor), Ok(block)) = (calibration_sensor(o), Block::parse(args)) {
                    self.set_block(sensor, block);
                }
            }
        }
        true
    }

    /// Its inquiry answer.
    pub fn inquiry(&self) -> InquiryRepr {
        let (ids, n) = self.sensors.channel_ids(self.chip);
        let mut config = [0; 7];
        config[..4].copy_from_slice(&self.config);
        InquiryRepr {
            variant: Variant::Shimmer3,
            divider: self.divider,
            config,
            buffer_size: 1,
            channels: ids[..n].to_vec(),
        }
    }
}

/// A change a command made that the device's owner acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// Streaming started (`07`).
    Started,
    /// Streaming stopped (`20`).
    Stopped,
    /// A command was refused (`FE`).
    Refused(u8),
}

/// The longest argument a command has (a free-text one's length byte and 255 bytes).
const MAX_ARGS: usize = 256;

/// The firmware's command handling.
#[derive(Debug, Clone)]
pub struct Device {
    /// What it is and holds.
    pub config: DeviceConfig,
    sensing: bool,
    crc: CrcMode,
    status_prefix: bool,
    input: Vec<u8>,
}

impl Device {
    /// A device, just connected.
    pub fn new(config: DeviceConfig) -> Device {
        Device {
            config,
            sensing: false,
            crc: CrcMode::Off,
            status_prefix: true,
            input: Vec::with_capacity(MAX_ARGS + 1),
        }
    }

    /// A new connection: streaming stops, CRC off and the status ACK prefix on again, as the
    /// firmware does at every disconnect.
    pub fn reconnect(&mut self) {
        self.sensing = false;
        self.crc = CrcMode::Off;
        self.status_prefix = true;
        self.input.clear();
    }

    /// Whether it is streaming.
    pub fn sensing(&self) -> bool {
        self.sensing
    }

    /// Takes host bytes, writes the answers to `out`, and says what changed (at most one
    /// change per command; a `Vec` because a chunk may hold several commands).
    pub fn feed(&mut self, bytes: &[u8], out: &mut Vec<u8>) -> Vec<Change> {
        self.input.extend_from_slice(bytes);
        let mut changes = Vec::new();
        let mut at = 0;
        while let Some(&opcode) = self.input.get(at) {
            let Some(args) = self.argument_len(at) else {
                at += 1; // an opcode the firmware does not know: ignored, no answer
                continue;
            };
            let Some(argument) = self.input.get(at + 1..at + 1 + args) else {
                break;
            };
            let argument = argument.to_vec();
            at += 1 + args;
            if let Some(change) = self.command(opcode, &argument, out) {
                changes.push(change);
            }
        }
        self.input.drain(..at);
        changes
    }

    /// Argument bytes of the command at `at`, `None` if unknown (free-text ones counted by
    /// their length byte, once it is there).
    fn argument_len(&self, at: usize) -> Option<usize> {
        match self.input[at] {
            op::SET_DEVICE_NAME => {
                Some(1 + usize::from(self.input.get(at + 1).copied().unwrap_or(0)))
            }
            o => argument_len(o),
        }
    }

    /// One command: refused while sensing if it is a "set"; the device's own state
    /// (streaming, the status prefix, CRC mode, in-stream answers); a "get" of the
    /// configuration answered; a "set" taken.
    fn command(&mut self, opcode: u8, args: &[u8], out: &mut Vec<u8>) -> Option<Change> {
        if self.sensing && blocked_while_sensing(opcode) {
            out.push(op::NACK);
            return Some(Change::Refused(opcode));
        }
        let arg = args.first().copied().unwrap_or(0);
        match opcode {
            op::START_STREAMING | op::STOP_STREAMING => {
                self.sensing = opcode == op::START_STREAMING;
                out.push(op::ACK);
                return Some(if self.sensing {
                    Change::Started
                } else {
                    Change::Stopped
                });
            }
            op::STATUS_ACK_PREFIX => self.status_prefix = arg != 0,
            op::SET_CRC_MODE => {
                // The ACK goes in the old mode; what follows in the new.
                out.push(op::ACK);
                self.crc = CrcMode::from_code(arg).unwrap_or(CrcMode::Off);
                return None;
            }
            op::GET_STATUS => {
                self.unit(&[op::ACK, op::IN_STREAM, op::STATUS, self.status()], out);
                return None;
            }
            op::GET_BATTERY => {
                self.unit(
                    &[op::ACK, op::IN_STREAM, op::BATTERY, 0x6D, 0x0A, 0x40],
                    out,
                );
                return None;
            }
            _ => {}
        }
        if let Some((code, payload)) = self.config.get(opcode) {
            let mut unit = vec![op::ACK, code];
            unit.extend_from_slice(&payload);
            self.unit(&unit, out);
            return None;
        }
        if self.config.set(opcode, args) {
            out.push(op::ACK);
            None
        } else {
            out.push(op::NACK);
            Some(Change::Refused(opcode))
        }
    }

    /// `unit` and its CRC, if the mode has one.
    fn unit(&self, unit: &[u8], out: &mut Vec<u8>) {
        out.extend_from_slice(unit);
        let mut crc = [0; 2];
        let n = self.crc.append(unit, &mut crc);
        out.extend_from_slice(&crc[..n]);
    }

    /// The status byte: sensing, streaming, RTC set, SD card in.
    pub fn status(&self) -> u8 {
        let mut s = 0x20;
        if self.sensing {
            s |= 0x02 | 0x10;
        }
        if self.config.rwc != 0 {
            s |= 0x04;
        }
        s
    }

    /// An unsolicited status packet, with the ACK prefix if it is still on.
    pub fn status_packet(&self, out: &mut Vec<u8>) {
        if self.status_prefix {
            out.push(op::ACK);
        }
        self.unit(&[op::IN_STREAM, op::STATUS, self.status()], out);
    }

    /// A data packet: `00`, the timestamp's low 24 bits, `values` in the layout's order, and
    /// the CRC if the mode has one.
    pub fn packet(&self, layout: &Layout, timestamp: u32, values: &[i32], out: &mut Vec<u8>) {
        let from = out.len();
        out.push(op::DATA);
        out.resize(from + 1 + layout.sample_len(), 0);
        if layout
            .write(timestamp, values, &mut out[from + 1..])
            .is_err()
        {
            out.truncate(from);
            return;
        }
        let mut crc = [0; 2];
        let n = self.crc.append(&out[from..], &mut crc);
        out.extend_from_slice(&crc[..n]);
    }
}
