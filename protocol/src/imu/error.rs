//! Why a candidate frame was rejected.

use super::kind::{Kind, LengthRule};

/// Why bytes that began with the sync word are not a valid frame. Each variant carries what
/// was expected and what came, so a report names the exact problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Fewer bytes than the frame needs (at end of stream, or a buffer given to `emit`).
    #[error("truncated: needs {expected} bytes, {got} available")]
    Truncated {
        /// Bytes needed.
        expected: usize,
        /// Bytes available.
        got: usize,
    },
    /// The first two bytes are not the sync word.
    #[error("bad sync: expected {expected:02X?}, got {got:02X?}")]
    BadSync {
        /// The sync word.
        expected: [u8; 2],
        /// What stood there.
        got: [u8; 2],
    },
    /// A protocol version this crate does not speak.
    #[error("unsupported protocol version: expected {expected}, got {got}")]
    UnsupportedVersion {
        /// The version spoken here.
        expected: u8,
        /// The version in the frame.
        got: u8,
    },
    /// A kind byte that names no frame kind.
    #[error("unknown frame kind 0x{got:02X}")]
    UnknownKind {
        /// The kind byte.
        got: u8,
    },
    /// A payload length the kind does not allow.
    #[error("bad payload length for {kind}: expected {expected}, got {got}")]
    BadLength {
        /// The frame's kind.
        kind: Kind,
        /// What the kind allows.
        expected: LengthRule,
        /// The declared length.
        got: usize,
    },
    /// The CRC in the frame differs from the CRC of its bytes.
    #[error("CRC mismatch: computed 0x{expected:08X}, frame carries 0x{got:08X}")]
    BadCrc {
        /// The CRC-32C computed over the covered bytes.
        expected: u32,
        /// The CRC the frame carries.
        got: u32,
    },
    /// The frame is intact but a field holds a value the protocol does not allow.
    #[error("invalid {kind} frame: field `{field}` {problem}")]
    InvalidField {
        /// The frame's kind.
        kind: Kind,
        /// The field, as named in the specification.
        field: &'static str,
        /// What is wrong with it.
        problem: FieldProblem,
    },
}

/// What is wrong with a field of an otherwise intact frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FieldProblem {
    /// A float that is NaN or infinite.
    #[error("is not a finite number")]
    NotFinite,
    /// A value outside the allowed set or range.
    #[error("is {got}, allowed: {allowed}")]
    NotAllowed {
        /// The value found.
        got: u64,
        /// The allowed values, as the specification states them.
        allowed: &'static str,
    },
    /// A count that disagrees with the number of entries the length implies.
    #[error("says {count} entries but the payload holds {entries}")]
    CountMismatch {
        /// The count field.
        count: u8,
        /// Entries implied by the payload length.
        entries: usize,
    },
}
