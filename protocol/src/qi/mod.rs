//! The qi messaging protocol that NAOqi speaks on TCP 9559 (`../shared/reference/naoqi.md`):
//! the 28-byte header, type signatures, the value codec and a streaming message decoder. The
//! conformance peer is Aldebaran's libqi; `fixtures/qi/` holds traffic recorded from it.
//!
//! - [`header`]: field table, checked view, [`HeaderRepr`] parse/emit, message types, flags.
//! - [`signature`]: signatures (`(mmmb)`, `{sm}`, ...) parsed into [`Type`]s.
//! - [`value`]: [`Value`]s decoded from a payload by a signature and encoded back, with every
//!   count checked against the remaining bytes and shared element and depth limits.
//! - [`decoder`]: [`MessageDecoder`], bytes in any chunking to messages, resync on the magic.

pub mod decoder;
pub mod error;
pub mod header;
pub mod signature;
pub mod value;

pub use decoder::{CandidateError, DecodeStats, Event, MessageDecoder};
pub use error::{HeaderError, SignatureError, ValueError};
pub use header::{Flags, Header, HeaderRepr, MessageType};
pub use signature::Type;
pub use value::{Limits, Value};

/// The first four bytes of every message.
pub const MAGIC: [u8; 4] = [0x42, 0xde, 0xad, 0x42];

/// Header length.
pub const HEADER_LEN: usize = 28;

/// The payload cap used unless configured otherwise: libqi's default is about 50 MB; nothing
/// a NAO sends for motion comes near 1 MiB, so a smaller cap keeps a bad size from holding
/// the decoder's memory.
pub const DEFAULT_MAX_PAYLOAD: u32 = 16 << 20;
