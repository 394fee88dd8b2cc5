//! qi messaging's fixed numbers: the magic, the header's length, the payload cap.

/// The first four bytes of every message.
pub const MAGIC: [u8; 4] = [0x42, 0xde, 0xad, 0x42];

/// Header length.
pub const HEADER_LEN: usize = 28;

/// The payload cap used unless configured otherwise: libqi's default is about 50 MB; nothing
/// a NAO sends for motion comes near 1 MiB, so a smaller cap keeps a bad size from holding
/// the decoder's memory.
pub const DEFAULT_MAX_PAYLOAD: u32 = 16 << 20;
