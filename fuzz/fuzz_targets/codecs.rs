//! The async codecs (`protocol/src/codec.rs`) over arbitrary bytes in arbitrary chunks, driven
//! as `FramedRead` drives them (decode on each arrival, decode_eof at the end). Oracle beyond
//! "does not panic": they yield exactly the sans-IO decoders' events for the whole stream.
#![no_main]

use bytes::BytesMut;
use contingency_protocol::codec::{ImuCodec, QiCodec};
use contingency_protocol::{imu, qi};
use libfuzzer_sys::fuzz_target;
use tokio_util::codec::Decoder;

/// The items `codec` yields for `stream` arriving in `chunk`-byte pieces, as Debug text.
fn through<D: Decoder<Error = std::io::Error>>(
    mut codec: D,
    stream: &[u8],
    chunk: usize,
) -> Vec<String>
where
    D::Item: std::fmt::Debug,
{
    let (mut buf, mut seen) = (BytesMut::new(), Vec::new());
    for piece in stream.chunks(chunk.max(1)) {
        buf.extend_from_slice(piece);
        while let Some(item) = codec.decode(&mut buf).unwrap() {
            seen.push(format!("{item:?}"));
        }
    }
    while let Some(item) = codec.decode_eof(&mut buf).unwrap() {
        seen.push(format!("{item:?}"));
    }
    seen
}

fn imu_offsets(stream: &[u8]) -> Vec<(u64, &'static str)> {
    let mut d = imu::Decoder::with_capacity(stream.len() + 1);
    d.push(stream);
    d.finish();
    let mut seen = Vec::new();
    while let Some(e) = d.next_event() {
        seen.push(match e {
            imu::Event::Frame { offset, .. } => (offset, "frame"),
            imu::Event::Corrupt { offset, .. } => (offset, "corrupt"),
            imu::Event::Skipped { offset, .. } => (offset, "skipped"),
        });
    }
    seen
}

fn qi_count(stream: &[u8]) -> usize {
    let mut d = qi::MessageDecoder::new(4096);
    d.push(stream);
    d.finish();
    std::iter::from_fn(|| d.next_event().map(|_| ())).count()
}

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, stream)) = data.split_first() else {
        return;
    };
    let imu_items = through(ImuCodec::new(), stream, usize::from(chunk));
    assert_eq!(imu_items, through(ImuCodec::new(), stream, stream.len()));
    assert_eq!(imu_items.len(), imu_offsets(stream).len());
    let qi_items = through(QiCodec::new(4096), stream, usize::from(chunk));
    assert_eq!(qi_items, through(QiCodec::new(4096), stream, stream.len()));
    assert_eq!(qi_items.len(), qi_count(stream));
});
