//! `tokio_util::codec` codecs for both protocols (feature `tokio`), on `bytes::BytesMut`:
//! thin shells over the same sans-IO decoders the threaded reader, the fuzz targets and the
//! replay use, so an async reader sees exactly the events they see. A corrupt candidate or a
//! skipped run is an item, not an error: the stream goes on.

use crate::imu::{self, Repr};
use crate::qi::{self, HeaderRepr};
use bytes::{BufMut, Bytes, BytesMut};
use tokio_util::codec::{Decoder, Encoder};

/// What the IMU codec yields: [`imu::Event`], owned.
#[derive(Debug, Clone, PartialEq)]
pub enum ImuItem {
    /// A valid frame, its bytes as received.
    Frame {
        /// Offset of its first sync byte in the stream.
        offset: u64,
        /// The frame's bytes (view them with [`ImuItem::repr`]).
        bytes: Bytes,
    },
    /// A candidate refused.
    Corrupt {
        /// Its offset.
        offset: u64,
        /// Why.
        error: imu::FrameError,
    },
    /// Bytes that belong to no frame.
    Skipped {
        /// Offset of the first.
        offset: u64,
        /// How many.
        len: u64,
    },
}

impl ImuItem {
    /// The frame's fields, for a frame.
    pub fn repr(&self) -> Option<Repr<'_>> {
        match self {
            ImuItem::Frame { bytes, .. } => Repr::parse_bytes(bytes).ok().map(|(r, _)| r),
            _ => None,
        }
    }
}

/// The IMU access point's frames over an async byte stream.
#[derive(Debug, Default)]
pub struct ImuCodec {
    decoder: imu::Decoder,
}

impl ImuCodec {
    /// A codec with a fresh decoder.
    pub fn new() -> ImuCodec {
        ImuCodec::default()
    }

    /// The decoder's totals.
    pub fn stats(&self) -> &imu::DecodeStats {
        self.decoder.stats()
    }

    fn owned(event: imu::Event<'_>) -> Result<ImuItem, std::io::Error> {
        Ok(match event {
            imu::Event::Frame { offset, repr } => {
                let mut bytes = BytesMut::zeroed(repr.buffer_len());
                let n = repr.emit(&mut bytes).map_err(std::io::Error::other)?;
                bytes.truncate(n);
                ImuItem::Frame {
                    offset,
                    bytes: bytes.freeze(),
                }
            }
            imu::Event::Corrupt { offset, error } => ImuItem::Corrupt { offset, error },
            imu::Event::Skipped { offset, len } => ImuItem::Skipped { offset, len },
        })
    }
}

impl Decoder for ImuCodec {
    type Item = ImuItem;
    type Error = std::io::Error;

    fn decode(&mut self, src: &mut BytesMut) -> Result<Option<ImuItem>, std::io::Error> {
        loop {
            if let Some(event) = self.decoder.next_event() {
                return ImuCodec::owned(event).map(Some);
            }
            if src.is_empty() {
                return Ok(None);
            }
            // The decoder's buffer takes what it has room for; the rest waits in `src`.
            let taken = self.decoder.push(src);
            let _ = src.split_to(taken);
        }
    }

    fn decode_eof(&mut self, src: &mut BytesMut) -> Result<Option<ImuItem>, std::io::Error> {
        if let Some(item) = self.decode(src)? {
            return Ok(Some(item));
        }
        self.decoder.finish();
        self.decoder.next_event().map(ImuCodec::owned).transpose()
    }
}

impl Encoder<&Repr<'_>> for ImuCodec {
    type Error = std::io::Error;

    fn encode(&mut self, repr: &Repr<'_>, dst: &mut BytesMut) -> Result<(), std::io::Error> {
        let start = dst.len();
        dst.resize(start + repr.buffer_len(), 0);
        let n = repr
            .emit(&mut dst[start..])
            .map_err(std::io::Error::other)?;
        dst.truncate(start + n);
        Ok(())
    }
}

/// What the qi codec yields: [`qi::Event`], owned.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum QiItem {
    /// A message.
    Message {
        /// Offset of its magic.
        offset: u64,
        /// Its header.
        header: HeaderRepr,
        /// Its payload.
        payload: Bytes,
    },
    /// A candidate refused.
    Corrupt {
        /// Its offset.
        offset: u64,
        /// Why.
        error: qi::CandidateError,
    },
    /// Bytes that belong to no message.
    Skipped {
        /// Offset of the first.
        offset: u64,
        /// How many.
        len: u64,
    },
}

impl QiItem {
    /// The decoder's event this item owns.
    pub fn as_event(&self) -> qi::Event<'_> {
        match self {
            QiItem::Message {
                offset,
                header,
                payload,
            } => qi::Event::Message {
                offset: *offset,
                header: *header,
                payload,
            },
            QiItem::Corrupt { offset, error } => qi::Event::Corrupt {
                offset: *offset,
                error: *error,
            },
            QiItem::Skipped { offset, len } => qi::Event::Skipped {
                offset: *offset,
                len: *len,
            },
        }
    }
}

/// qi messages (the NAO's protocol) over an async byte stream.
#[derive(Debug)]
pub struct QiCodec {
    decoder: qi::MessageDecoder,
}

impl QiCodec {
    /// A codec refusing payloads over `max_payload` bytes.
    pub fn new(max_payload: u32) -> QiCodec {
        QiCodec {
            decoder: qi::MessageDecoder::new(max_payload),
        }
    }

    /// The decoder's totals.
    pub fn stats(&self) -> qi::DecodeStats {
        self.decoder.stats()
    }

    fn next(&mut self) -> Option<QiItem> {
        Some(match self.decoder.next_event()? {
            qi::Event::Message {
                offset,
                header,
                payload,
            } => QiItem::Message {
                offset,
                header,
                payload: Bytes::copy_from_slice(payload),
            },
            qi::Event::Corrupt { offset, error } => QiItem::Corrupt { offset, error },
            qi::Event::Skipped { offset, len } => QiItem::Skipped { offset, len },
        })
    }
}

impl Decoder for QiCodec {
    type Item = QiItem;
    type Error = std::io::Error;

    fn decode(&mut self, src: &mut BytesMut) -> Result<Option<QiItem>, std::io::Error> {
        if !src.is_empty() {
            self.decoder.push(src);
            src.clear();
        }
        Ok(self.next())
    }

    fn decode_eof(&mut self, src: &mut BytesMut) -> Result<Option<QiItem>, std::io::Error> {
        if let Some(item) = self.decode(src)? {
            return Ok(Some(item));
        }
        self.decoder.finish();
        Ok(self.next())
    }
}

impl Encoder<(&HeaderRepr, &[u8])> for QiCodec {
    type Error = std::io::Error;

    fn encode(
        &mut self,
        (header, payload): (&HeaderRepr, &[u8]),
        dst: &mut BytesMut,
    ) -> Result<(), std::io::Error> {
        dst.put_slice(&header.to_bytes());
        dst.put_slice(payload);
        Ok(())
    }
}
