//! The qi messaging protocol that NAOqi speaks on TCP 9559 (docs/robot.md, "The wire"):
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
mod wire;

pub use decoder::{CandidateError, DecodeStats, Event, MessageDecoder};
pub use error::{HeaderError, SignatureError, ValueError};
pub use header::{Flags, Header, HeaderRepr, MessageType};
pub use signature::Type;
pub use value::{Limits, Value};
pub use wire::{DEFAULT_MAX_PAYLOAD, HEADER_LEN, MAGIC};

/// The text an Error message carries: its payload is a dynamic value holding a string. A
/// payload that is not one is described instead, so an error is never lost for its form.
pub fn error_message(payload: &[u8]) -> String {
    match Value::decode(&Type::Dynamic, payload, &Limits::default()) {
        Ok(v) => v
            .as_str()
            .map(str::to_owned)
            .unwrap_or_else(|| format!("(error value of type {}: {v})", v.signature())),
        Err(e) => format!("(undecodable error payload: {e})"),
    }
}
