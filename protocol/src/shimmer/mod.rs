//! Shimmer3's LogAndStream firmware: its Bluetooth serial protocol and its SD-log files.
//!
//! A Shimmer3 streams over Bluetooth SPP (on Linux `/dev/rfcommN`) in an unframed byte
//! stream whose units are known by their first byte and by what the host asked;
//! `docs/shimmer-protocol.md` sets out what this module relies on, from the vendor's
//! firmware and the vendor software's files. In short:
//!
//! ```text
//! host → device   <opcode> <fixed argument bytes>
//! device → host   FF                        ACK of a "set" or an action
//!                 FF <code> <payload>       ACK and response of a "get"
//!                 FE                        NACK (a "set" while sensing, …)
//!                 00 <ts u24 LE> <values>   data packet, values in the inquiry's order
//!                 8A 71 <status>            in-stream status (with FF before it unless A3 00)
//!                 … then 1 or 2 CRC bytes per unit in CRC mode (8B)
//! ```
//!
//! - [`channel`]: channel ids, their encodings, the magnetometer chips.
//! - [`Layout`]: a packet's values by position, built from a channel list.
//! - [`SensorSet`]: the sensor bitmask and the firmware's packing order.
//! - [`Command`], [`Reply`]: host commands and what answers each.
//! - [`InquiryRepr`]: the inquiry's answer.
//! - [`Block`], [`Calibration`]: the 21-byte calibration block and c = (K·A)⁻¹(u − b);
//!   [`Triads`]: a layout's sensors calibrated, and the motion a detector takes.
//! - [`CrcMode`]: the optional CRC (CRC-16/CCITT seeded `0xB0CA`).
//! - [`Decoder`]: the host's streaming decoder; [`Device`]: the device's command handling.
//! - [`SdLog`], [`SdHeader`]: SD-log files; [`clock`]: the 32768 Hz counter and its unwrap.

pub mod calibration;
pub mod channel;
pub mod clock;
mod command;
mod crc;
mod device;
mod error;
mod inquiry;
mod layout;
mod sdlog;
mod sensors;
mod stream;
mod triads;

pub use calibration::{Block, Calibration, Sensor};
pub use channel::{ChannelId, Encoding, Endian, MagChip};
pub use command::{
    Battery, Command, FirmwareVersion, MAX_COMMAND_LEN, Reply, argument_len, blocked_while_sensing,
    op, parse_all_calibration, reply_of,
};
pub use crc::{CrcMode, SHIMMER_CRC};
pub use device::{Change, Device, DeviceConfig};
pub use error::ShimmerError;
pub use inquiry::{InquiryRepr, Variant};
pub use layout::{Layout, MAX_CHANNELS, TIMESTAMP_LEN};
pub use sdlog::{BUFFER_LEN, HEADER_LEN, SYNC_LEN, SdHeader, SdLog, SyncRecord};
pub use sensors::{SENSOR_NAMES, SensorSet};
pub use stream::{Corruption, Decoder, Event, MAX_GAP_TICKS, Stats};
pub use triads::{TRIADS, Triad, Triads};
