//! Why qi bytes were refused; every error names the field or the byte offset.

/// A header that is not a valid qi header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum HeaderError {
    /// Fewer than 28 bytes.
    #[error("header truncated: {have} of 28 bytes")]
    Truncated {
        /// Bytes present.
        have: usize,
    },
    /// The first four bytes are not `42 de ad 42`.
    #[error("magic is not 42 de ad 42")]
    BadMagic,
    /// A version other than 0.
    #[error("version is {0}, expected 0")]
    Version(u16),
    /// An unknown message type.
    #[error("type is {0}, not a message type (0..=8)")]
    Type(u8),
    /// Flags outside DynamicPayload | ReturnType.
    #[error("flags are {0:#04x}, only 0x01 and 0x02 are defined")]
    Flags(u8),
    /// A payload larger than the configured cap.
    #[error("size is {size} bytes, above the cap of {max}")]
    Oversize {
        /// Announced payload length.
        size: u32,
        /// The cap.
        max: u32,
    },
}

/// A signature that cannot be parsed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SignatureError {
    /// A character that starts no type.
    #[error("signature {signature:?}: {found:?} at offset {offset} is not a type")]
    Unknown {
        /// The signature.
        signature: String,
        /// Offset of the character.
        offset: usize,
        /// The character.
        found: char,
    },
    /// The signature ended inside a list, map, tuple or annotation.
    #[error("signature {signature:?}: ends before {expected:?} at offset {offset}")]
    Unclosed {
        /// The signature.
        signature: String,
        /// Where it ended.
        offset: usize,
        /// The closing character missing.
        expected: char,
    },
    /// Characters after one complete type.
    #[error("signature {signature:?}: {trailing:?} after the type at offset {offset}")]
    Trailing {
        /// The signature.
        signature: String,
        /// Offset of the first extra character.
        offset: usize,
        /// What follows.
        trailing: String,
    },
    /// Nested deeper than the configured limit.
    #[error("signature {signature:?}: nested deeper than {max} at offset {offset}")]
    TooDeep {
        /// The signature.
        signature: String,
        /// Offset where the limit was passed.
        offset: usize,
        /// The limit.
        max: usize,
    },
    /// An empty signature where one type was expected.
    #[error("empty signature")]
    Empty,
}

/// A value that cannot be decoded from (or encoded to) its signature.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ValueError {
    /// The bytes end before the value does.
    #[error("at byte {offset}: {what} needs {need} bytes, {have} remain")]
    Truncated {
        /// Offset in the payload.
        offset: usize,
        /// What was being read.
        what: &'static str,
        /// Bytes needed.
        need: usize,
        /// Bytes remaining.
        have: usize,
    },
    /// A count that the remaining bytes cannot hold, or above the element cap.
    #[error("at byte {offset}: {what} count {count} is more than {max} that can follow")]
    Count {
        /// Offset of the count.
        offset: usize,
        /// List, map or string.
        what: &'static str,
        /// The count read.
        count: u32,
        /// The most the bytes or the cap allow.
        max: usize,
    },
    /// A dynamic value's signature that is not UTF-8.
    #[error("at byte {offset}: signature is not UTF-8")]
    Utf8 {
        /// Offset of the string's bytes.
        offset: usize,
    },
    /// A boolean byte other than 0 or 1.
    #[error("at byte {offset}: bool is {byte}, not 0 or 1")]
    Bool {
        /// Offset.
        offset: usize,
        /// The byte.
        byte: u8,
    },
    /// A dynamic value's signature that does not parse.
    #[error("at byte {offset}: dynamic value: {error}")]
    Signature {
        /// Offset of the signature string.
        offset: usize,
        /// Why it does not parse.
        error: SignatureError,
    },
    /// Values nested deeper than the limit (dynamic values inside dynamic values).
    #[error("at byte {offset}: nested deeper than {max}")]
    TooDeep {
        /// Offset.
        offset: usize,
        /// The limit.
        max: usize,
    },
    /// Bytes left after the value.
    #[error("{extra} bytes after the value at byte {offset}")]
    Trailing {
        /// Where the value ended.
        offset: usize,
        /// Bytes left over.
        extra: usize,
    },
    /// A value that does not have the type it is encoded as.
    #[error("value of type {found} where {expected} is expected")]
    Mismatch {
        /// The expected signature.
        expected: String,
        /// The value's own signature.
        found: String,
    },
}
