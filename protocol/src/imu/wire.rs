//! The frame's fixed numbers (docs/imu-protocol.md, section 2): the sync bytes, the version,
//! the header's and the CRC's lengths, the largest payload and frame, the most sensors.

/// The two bytes that open every frame.
pub const SYNC: [u8; 2] = [0xA7, 0x4F];
/// The protocol version this crate speaks; frames of any other version are rejected.
pub const VERSION: u8 = 1;
/// Bytes before the payload: sync (2), version (1), kind (1), length (2).
pub const HEADER_LEN: usize = 6;
/// Bytes after the payload: the CRC-32C.
pub const CRC_LEN: usize = 4;
/// The largest payload length any frame kind may declare.
pub const MAX_PAYLOAD_LEN: usize = 256;
/// The largest possible frame, header and CRC included.
pub const MAX_FRAME_LEN: usize = HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN;
/// The most sensors one access point serves, so the longest device list or sensor selection.
pub const MAX_SENSORS: usize = 32;
