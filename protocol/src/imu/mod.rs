//! The Opal-style IMU access-point protocol (version 1).
//!
//! The APDM Opal's own USB and radio formats are not public, so this crate defines the format
//! spoken between the host and a sensor access point; `docs/imu-protocol.md` is its normative
//! specification, complete enough to write an encoder from. In short:
//!
//! ```text
//! offset  size  field
//! 0       2     sync 0xA7 0x4F
//! 2       1     protocol version (1)
//! 3       1     frame kind
//! 4       2     payload length N (u16 LE, bounded per kind, never above 256)
//! 6       N     payload (little-endian fields)
//! 6+N     4     CRC-32C (Castagnoli) of bytes 0 .. 6+N, u32 LE
//! ```
//!
//! - [`Frame`] is the checked zero-copy view over one frame's bytes.
//! - [`Repr`] is the parsed frame; [`Repr::parse`] and [`Repr::emit`] convert.
//! - [`Decoder`] turns an arbitrary chunked byte stream into [`Event`]s, resynchronising one
//!   byte after every bad candidate so a frame hidden inside damage is still found.
//! - [`DeviceSide`] is the access point's side of the session flow: commands in, answers
//!   out, the mode they lead to (the simulator's fake access point and the LSL bridge).
//! - [`StreamFlow`] says which decoded samples belong to the stream the host started: the
//!   driver's rule live, and a replay's of the driver's capture.

mod counter;
mod decoder;
mod device;
mod error;
mod field;
mod flow;
mod frame;
mod kind;
mod list;
mod repr;
mod wire;

pub use counter::CounterStep;
pub use decoder::{DecodeStats, Decoder, Event};
pub use device::{ApMode, Change, DeviceSide};
pub use error::{FieldProblem, FrameError};
pub use flow::{AckRead, ReadEnd, StreamFlow};
pub use frame::{Frame, Header, check_header, crc32c};
pub use kind::{Kind, LengthRule};
pub use list::{List, WireEntry};
pub use repr::{
    ApState, ConfigureRepr, DeviceListRepr, IdentityRepr, OutputRate, ReplyCode, ReplyRepr, Repr,
    SampleRepr, SampleStatus, SensorFlags, SensorInfo, StatusRepr, flag_names,
};
pub use wire::{CRC_LEN, HEADER_LEN, MAX_FRAME_LEN, MAX_PAYLOAD_LEN, MAX_SENSORS, SYNC, VERSION};

/// A sample frame's length (68 bytes).
pub const SAMPLE_FRAME_LEN: usize = HEADER_LEN + field::sample::LEN + CRC_LEN;
