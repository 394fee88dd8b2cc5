//! The field table: where each field sits, as byte ranges.
//!
//! Frame-level offsets count from the first sync byte; payload offsets count from the first
//! payload byte. Every accessor in this module tree reads through these ranges, so the table
//! here and the byte tables in `docs/imu-protocol.md` are the single source of layout.

use core::ops::Range;

/// A byte range inside a frame or a payload.
pub type Field = Range<usize>;

pub const SYNC: Field = 0..2;
pub const VERSION: usize = 2;
pub const KIND: usize = 3;
pub const LENGTH: Field = 4..6;
/// The bytes the CRC covers, for a payload of `len` bytes: every byte before the CRC.
pub const fn crc_covered(len: usize) -> Field {
    0..super::wire::HEADER_LEN + len
}
/// The payload, for a payload of `len` bytes.
pub const fn payload(len: usize) -> Field {
    super::wire::HEADER_LEN..super::wire::HEADER_LEN + len
}
/// The CRC, for a payload of `len` bytes.
pub const fn crc(len: usize) -> Field {
    super::wire::HEADER_LEN + len..super::wire::HEADER_LEN + len + super::wire::CRC_LEN
}

/// Every command and command answer starts with the host's sequence number.
pub const SEQ: Field = 0..2;

pub mod sample {
    use crate::imu::field::Field;
    pub const SENSOR_ID: Field = 0..2;
    pub const STATUS: Field = 2..4;
    pub const COUNTER: Field = 4..8;
    pub const TIMESTAMP: Field = 8..16;
    pub const ACCEL: Field = 16..28;
    pub const GYRO: Field = 28..40;
    pub const MAG: Field = 40..52;
    pub const TEMPERATURE: Field = 52..54;
    pub const LATENCY: Field = 54..58;
    /// 58 bytes, so that header and payload make 64 bytes: whole 16-byte blocks of a
    /// slice-by-16 CRC, which checks them faster than 56 (see BENCHMARKS.md), and whole
    /// 8-byte words of the hardware CRC instruction.
    pub const LEN: usize = 58;
}

pub mod status {
    use crate::imu::field::Field;
    pub const AP_TIME: Field = 0..8;
    pub const STATE: usize = 8;
    pub const SENSORS_ONLINE: usize = 9;
    pub const RATE: Field = 10..12;
    pub const DROPPED: Field = 12..16;
    pub const LEN: usize = 16;
}

pub mod reply {
    pub const COMMAND: usize = 2;
    pub const CODE: usize = 3;
    pub const LEN: usize = 4;
}

pub mod identity {
    use crate::imu::field::Field;
    pub const PROTOCOL_VERSION: usize = 2;
    pub const FIRMWARE: Field = 3..6;
    pub const SERIAL_NUMBER: Field = 6..10;
    pub const MAX_SENSORS: usize = 10;
    pub const LEN: usize = 11;
}

pub mod device_list {
    pub const COUNT: usize = 2;
    pub const ENTRIES: usize = 3;
    /// One entry: sensor id (0..2), flags (2), battery percent (3), RSSI dBm (4).
    pub const ENTRY_LEN: usize = 5;
}

pub mod configure {
    use crate::imu::field::Field;
    pub const RATE: Field = 2..4;
    pub const COUNT: usize = 4;
    pub const SENSORS: usize = 5;
    pub const ENTRY_LEN: usize = 2;
}

pub mod time_sync {
    use crate::imu::field::Field;
    pub const TIME: Field = 2..10;
    pub const LEN: usize = 10;
}

/// Reads the `N` bytes of `field` out of `bytes`.
///
/// Callers have checked `bytes` against the frame kind's length rule first, so the range is
/// always inside; `field.len() == N` holds by construction of the table above.
#[inline(always)]
pub fn read<const N: usize>(bytes: &[u8], field: Field) -> [u8; N] {
    let mut out = [0u8; N];
    out.copy_from_slice(&bytes[field]);
    out
}
