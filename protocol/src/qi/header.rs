//! The 28-byte qi message header: field table, checked view and `HeaderRepr`.

use super::error::HeaderError;
use super::wire::{HEADER_LEN, MAGIC};

/// Byte ranges of the header fields (naoqi.md, "Message header").
mod field {
    use core::ops::Range;
    pub const MAGIC: Range<usize> = 0..4;
    pub const ID: Range<usize> = 4..8;
    pub const SIZE: Range<usize> = 8..12;
    pub const VERSION: Range<usize> = 12..14;
    pub const TYPE: usize = 14;
    pub const FLAGS: usize = 15;
    pub const SERVICE: Range<usize> = 16..20;
    pub const OBJECT: Range<usize> = 20..24;
    pub const ACTION: Range<usize> = 24..28;
}

/// The only protocol version on the wire.
pub const VERSION: u16 = 0;

/// What a message is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum MessageType {
    /// 0: no type.
    None,
    /// 1: a method call that expects a Reply, Error or Canceled with the same id.
    Call,
    /// 2: the return value of a Call.
    Reply,
    /// 3: a Call failed; the payload is an `m` holding the message.
    Error,
    /// 4: a call without reply.
    Post,
    /// 5: a signal.
    Event,
    /// 6: capabilities.
    Capability,
    /// 7: asks to cancel a call.
    Cancel,
    /// 8: a call was cancelled.
    Canceled,
}

impl MessageType {
    /// Every type, in wire order.
    pub const ALL: [MessageType; 9] = [
        MessageType::None,
        MessageType::Call,
        MessageType::Reply,
        MessageType::Error,
        MessageType::Post,
        MessageType::Event,
        MessageType::Capability,
        MessageType::Cancel,
        MessageType::Canceled,
    ];

    /// The type with wire value `byte`.
    pub fn from_byte(byte: u8) -> Option<MessageType> {
        MessageType::ALL.get(usize::from(byte)).copied()
    }

    /// The wire value.
    pub const fn byte(self) -> u8 {
        self as u8
    }

    /// The lower-case name, as `decode qi --json` prints it.
    pub const fn name(self) -> &'static str {
        match self {
            MessageType::None => "none",
            MessageType::Call => "call",
            MessageType::Reply => "reply",
            MessageType::Error => "error",
            MessageType::Post => "post",
            MessageType::Event => "event",
            MessageType::Capability => "capability",
            MessageType::Cancel => "cancel",
            MessageType::Canceled => "canceled",
        }
    }
}

bitflags::bitflags! {
    /// Header flags.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub struct Flags: u8 {
        /// The payload is a dynamic value (`m`).
        const DYNAMIC_PAYLOAD = 0x01;
        /// The payload carries its return type.
        const RETURN_TYPE = 0x02;
    }
}

/// A checked view of a header: `new_checked` guarantees 28 bytes and the magic, so no
/// accessor panics.
#[derive(Debug, Clone, Copy)]
pub struct Header<T: AsRef<[u8]>> {
    buffer: T,
}

fn u32_at(bytes: &[u8], range: core::ops::Range<usize>) -> u32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&bytes[range]);
    u32::from_le_bytes(b)
}

impl<T: AsRef<[u8]>> Header<T> {
    /// Checks that `buffer` holds at least a header that starts with the magic.
    pub fn new_checked(buffer: T) -> Result<Header<T>, HeaderError> {
        let bytes = buffer.as_ref();
        if bytes.len() < HEADER_LEN {
            return Err(HeaderError::Truncated { have: bytes.len() });
        }
        if bytes[field::MAGIC] != MAGIC {
            return Err(HeaderError::BadMagic);
        }
        Ok(Header { buffer })
    }

    /// Message id.
    pub fn id(&self) -> u32 {
        u32_at(self.buffer.as_ref(), field::ID)
    }
    /// Payload length.
    pub fn size(&self) -> u32 {
        u32_at(self.buffer.as_ref(), field::SIZE)
    }
    /// Protocol version.
    pub fn version(&self) -> u16 {
        let b = &self.buffer.as_ref()[field::VERSION];
        u16::from_le_bytes([b[0], b[1]])
    }
    /// Raw type byte.
    pub fn type_byte(&self) -> u8 {
        self.buffer.as_ref()[field::TYPE]
    }
    /// Raw flags byte.
    pub fn flags_byte(&self) -> u8 {
        self.buffer.as_ref()[field::FLAGS]
    }
    /// Service id.
    pub fn service(&self) -> u32 {
        u32_at(self.buffer.as_ref(), field::SERVICE)
    }
    /// Object id.
    pub fn object(&self) -> u32 {
        u32_at(self.buffer.as_ref(), field::OBJECT)
    }
    /// Action id (method, signal or property).
    pub fn action(&self) -> u32 {
        u32_at(self.buffer.as_ref(), field::ACTION)
    }
}

/// A parsed header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct HeaderRepr {
    /// Message id; a Reply, Error or Canceled carries its Call's.
    pub id: u32,
    /// Payload length.
    pub size: u32,
    /// Message type.
    pub kind: MessageType,
    /// Flags.
    pub flags: Flags,
    /// Service id.
    pub service: u32,
    /// Object id.
    pub object: u32,
    /// Action id.
    pub action: u32,
}

impl HeaderRepr {
    /// Parses a header, refusing a version other than 0, an unknown type, unknown flags and a
    /// payload larger than `max_payload`.
    pub fn parse<T: AsRef<[u8]>>(
        header: &Header<T>,
        max_payload: u32,
    ) -> Result<HeaderRepr, HeaderError> {
        let version = header.version();
        if version != VERSION {
            return Err(HeaderError::Version(version));
        }
        let kind = MessageType::from_byte(header.type_byte())
            .ok_or(HeaderError::Type(header.type_byte()))?;
        let flags =
            Flags::from_bits(header.flags_byte()).ok_or(HeaderError::Flags(header.flags_byte()))?;
        let size = header.size();
        if size > max_payload {
            return Err(HeaderError::Oversize {
                size,
                max: max_payload,
            });
        }
        Ok(HeaderRepr {
            id: header.id(),
            size,
            kind,
            flags,
            service: header.service(),
            object: header.object(),
            action: header.action(),
        })
    }

    /// Writes the header into the first 28 bytes of `out`.
    pub fn emit(&self, out: &mut [u8]) -> Result<(), HeaderError> {
        let Some(out) = out.get_mut(..HEADER_LEN) else {
            return Err(HeaderError::Truncated { have: out.len() });
        };
        out[field::MAGIC].copy_from_slice(&MAGIC);
        out[field::ID].copy_from_slice(&self.id.to_le_bytes());
        out[field::SIZE].copy_from_slice(&self.size.to_le_bytes());
        out[field::VERSION].copy_from_slice(&VERSION.to_le_bytes());
        out[field::TYPE] = self.kind.byte();
        out[field::FLAGS] = self.flags.bits();
        out[field::SERVICE].copy_from_slice(&self.service.to_le_bytes());
        out[field::OBJECT].copy_from_slice(&self.object.to_le_bytes());
        out[field::ACTION].copy_from_slice(&self.action.to_le_bytes());
        Ok(())
    }

    /// The header as bytes.
    pub fn to_bytes(&self) -> [u8; HEADER_LEN] {
        let mut out = [0u8; HEADER_LEN];
        // 28 bytes is exactly a header.
        let _ = self.emit(&mut out);
        out
    }
}
