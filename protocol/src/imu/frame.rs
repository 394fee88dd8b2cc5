//! The zero-copy frame view and the frame check sequence.

use super::error::FrameError;
use super::field::{self, read};
use super::kind::Kind;
use super::wire::{HEADER_LEN, SYNC, VERSION};

/// The frame check: CRC-32C (Castagnoli; catalogue name CRC-32/ISCSI), polynomial 0x1EDC6F41
/// (reflected 0x82F63B78), init and xorout 0xFFFFFFFF, reflected in and out, check value
/// 0xE3069283 over the ASCII bytes `123456789`. Chosen over the IEEE CRC-32 because it keeps
/// Hamming distance 6 up to 5243 data bits, beyond our longest frame, and because x86-64
/// (SSE 4.2) and AArch64 compute it in hardware: the `crc32c` crate does so, with a software
/// fallback. A table in software (the `crc` crate's slice-by-16, 16 KiB) is read from a cold
/// cache at each of a session's 128 reads a second, and was 7 % of the reader thread's time
/// (BENCHMARKS.md, issue 19).
pub fn crc32c(bytes: &[u8]) -> u32 {
    ::crc32c::crc32c(bytes)
}

/// What a valid header says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// The frame kind.
    pub kind: Kind,
    /// The payload length, within the kind's length rule.
    pub payload_len: usize,
}

impl Header {
    /// Header, payload and CRC: the bytes the whole frame occupies.
    pub const fn frame_len(self) -> usize {
        field::crc(self.payload_len).end
    }
}

/// Checks the six header bytes at the start of `bytes`.
///
/// Only the header is needed: the length rule of the kind is applied here, so a corrupt length
/// is refused at once instead of making a reader wait for bytes that cannot form a frame.
#[inline]
pub fn check_header(bytes: &[u8]) -> Result<Header, FrameError> {
    if bytes.len() < HEADER_LEN {
        return Err(FrameError::Truncated {
            expected: HEADER_LEN,
            got: bytes.len(),
        });
    }
    let sync: [u8; 2] = read(bytes, field::SYNC);
    if sync != SYNC {
        return Err(FrameError::BadSync {
            expected: SYNC,
            got: sync,
        });
    }
    let version = bytes[field::VERSION];
    if version != VERSION {
        return Err(FrameError::UnsupportedVersion {
            expected: VERSION,
            got: version,
        });
    }
    let code = bytes[field::KIND];
    let kind = Kind::from_code(code).ok_or(FrameError::UnknownKind { got: code })?;
    let len = usize::from(u16::from_le_bytes(read(bytes, field::LENGTH)));
    let rule = kind.length_rule();
    if !rule.accepts(len) {
        return Err(FrameError::BadLength {
            kind,
            expected: rule,
            got: len,
        });
    }
    Ok(Header {
        kind,
        payload_len: len,
    })
}

/// Checks the CRC of a frame with a valid `header` at the start of `bytes`. Under
/// `cfg(fuzzing)` every CRC matches, so a fuzzer reaches the payload parsers instead of
/// stopping at the check.
#[inline]
pub(crate) fn check_crc(header: Header, bytes: &[u8]) -> Result<(), FrameError> {
    let covered = field::crc_covered(header.payload_len);
    let (Some(data), Some(carried)) = (
        bytes.get(covered),
        bytes.get(field::crc(header.payload_len)),
    ) else {
        return Err(FrameError::Truncated {
            expected: header.frame_len(),
            got: bytes.len(),
        });
    };
    let got = u32::from_le_bytes(read(carried, 0..4));
    if cfg!(fuzzing) {
        return Ok(());
    }
    let expected = crc32c(data);
    if expected == got {
        Ok(())
    } else {
        Err(FrameError::BadCrc { expected, got })
    }
}

/// A read/write view over the bytes of one frame.
///
/// After [`Frame::new_checked`] succeeds no accessor panics: the header is valid and the buffer
/// holds the whole frame. The CRC is checked separately by [`Frame::check_crc`], so a view can
/// also be used to build a frame whose CRC is filled in last.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> Frame<T> {
    /// Wraps `buffer` without any check; accessors may panic if it is not a valid frame.
    pub const fn new_unchecked(buffer: T) -> Frame<T> {
        Frame { buffer }
    }

    /// Wraps `buffer` after checking its header and that it holds the whole frame.
    /// Bytes beyond the frame are allowed and ignored.
    pub fn new_checked(buffer: T) -> Result<Frame<T>, FrameError> {
        let bytes = buffer.as_ref();
        let frame_len = check_header(bytes)?.frame_len();
        if bytes.len() < frame_len {
            return Err(FrameError::Truncated {
                expected: frame_len,
                got: bytes.len(),
            });
        }
        Ok(Frame { buffer })
    }

    /// The underlying buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }

    /// The protocol version byte.
    pub fn version(&self) -> u8 {
        self.buffer.as_ref()[field::VERSION]
    }

    /// The raw kind byte.
    pub fn kind_code(&self) -> u8 {
        self.buffer.as_ref()[field::KIND]
    }

    /// The frame kind; `None` only on an unchecked view of an unknown kind.
    pub fn kind(&self) -> Option<Kind> {
        Kind::from_code(self.kind_code())
    }

    /// The declared payload length.
    pub fn payload_len(&self) -> usize {
        usize::from(u16::from_le_bytes(read(
            self.buffer.as_ref(),
            field::LENGTH,
        )))
    }

    /// Header, payload and CRC: the bytes this frame occupies.
    pub fn frame_len(&self) -> usize {
        field::crc(self.payload_len()).end
    }

    /// The payload bytes.
    pub fn payload(&self) -> &[u8] {
        &self.buffer.as_ref()[field::payload(self.payload_len())]
    }

    /// The CRC the frame carries.
    pub fn crc(&self) -> u32 {
        u32::from_le_bytes(read(self.buffer.as_ref(), field::crc(self.payload_len())))
    }

    /// The CRC of the bytes the frame check covers.
    pub fn compute_crc(&self) -> u32 {
        crc32c(&self.buffer.as_ref()[field::crc_covered(self.payload_len())])
    }

    /// Whether the header is valid and the carried CRC matches the bytes (always, under
    /// `cfg(fuzzing)`).
    pub fn check_crc(&self) -> Result<(), FrameError> {
        let bytes = self.buffer.as_ref();
        check_crc(check_header(bytes)?, bytes)
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> Frame<T> {
    /// Writes sync, version, kind and payload length.
    pub fn set_header(&mut self, kind: Kind, payload_len: usize) {
        let bytes = self.buffer.as_mut();
        bytes[field::SYNC].copy_from_slice(&SYNC);
        bytes[field::VERSION] = VERSION;
        bytes[field::KIND] = kind.code();
        let len = u16::try_from(payload_len).unwrap_or(u16::MAX);
        bytes[field::LENGTH].copy_from_slice(&len.to_le_bytes());
    }

    /// The payload bytes, for writing.
    pub fn payload_mut(&mut self) -> &mut [u8] {
        let range = field::payload(self.payload_len());
        &mut self.buffer.as_mut()[range]
    }

    /// Computes the CRC over the header and payload and writes it.
    pub fn fill_crc(&mut self) {
        let crc = self.compute_crc().to_le_bytes();
        let range = field::crc(self.payload_len());
        self.buffer.as_mut()[range].copy_from_slice(&crc);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_is_crc32c_with_its_catalogue_check_value() {
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
    }

    proptest::proptest! {
        /// The hardware CRC is the catalogue's CRC-32/ISCSI as an independent implementation
        /// (the `crc` crate's, from the catalogue's parameters) computes it, at every length
        /// and alignment.
        #[test]
        fn crc_matches_the_catalogue_algorithm(bytes in proptest::collection::vec(0u8.., 0..600), skip in 0usize..8) {
            let bytes = &bytes[skip.min(bytes.len())..];
            let catalogue = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);
            proptest::prop_assert_eq!(crc32c(bytes), catalogue.checksum(bytes));
        }
    }

    #[test]
    fn header_errors_name_what_was_expected_and_what_came() {
        assert_eq!(
            check_header(&[0xA7, 0x4F, 1]),
            Err(FrameError::Truncated {
                expected: 6,
                got: 3
            })
        );
        assert_eq!(
            check_header(&[0xA7, 0x00, 1, 1, 58, 0]),
            Err(FrameError::BadSync {
                expected: SYNC,
                got: [0xA7, 0x00]
            })
        );
        assert_eq!(
            check_header(&[0xA7, 0x4F, 2, 1, 58, 0]),
            Err(FrameError::UnsupportedVersion {
                expected: 1,
                got: 2
            })
        );
        assert_eq!(
            check_header(&[0xA7, 0x4F, 1, 0x7F, 58, 0]),
            Err(FrameError::UnknownKind { got: 0x7F })
        );
        assert_eq!(
            check_header(&[0xA7, 0x4F, 1, 1, 0xFF, 0xFF]),
            Err(FrameError::BadLength {
                kind: Kind::Sample,
                expected: Kind::Sample.length_rule(),
                got: 0xFFFF
            })
        );
        assert_eq!(
            check_header(&[0xA7, 0x4F, 1, 1, 58, 0]).map(Header::frame_len),
            Ok(68)
        );
    }

    #[test]
    fn a_view_of_a_short_buffer_is_refused() {
        let mut bytes = [0u8; 67];
        bytes[..6].copy_from_slice(&[0xA7, 0x4F, 1, 1, 58, 0]);
        assert_eq!(
            Frame::new_checked(&bytes[..]),
            Err(FrameError::Truncated {
                expected: 68,
                got: 67
            })
        );
    }
}
