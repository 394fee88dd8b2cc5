//! The async codecs (feature `tokio`) yield the sans-IO decoders' events, whatever the
//! chunking: every golden fixture of both protocols, read through `tokio_test`'s mock I/O
//! cut at every byte boundary into two reads and into reads of 1, 2, 3, 7 and 64 bytes,
//! with a corrupt byte in front (an item, the stream goes on).
#![cfg(feature = "tokio")]

use contingency_protocol::codec::{ImuCodec, ImuItem, QiCodec, QiItem};
use contingency_protocol::{imu, qi};
use std::path::Path;
use tokio_stream::StreamExt;
use tokio_util::codec::{Decoder, FramedRead};

fn fixture(name: &str) -> Vec<u8> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fixtures")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The items of `bytes` read in `chunks` through `codec`.
fn read_all<D>(chunks: &[&[u8]], codec: D) -> Vec<D::Item>
where
    D: Decoder<Error = std::io::Error> + Unpin,
    D::Item: Unpin,
{
    let mut mock = tokio_test::io::Builder::new();
    for c in chunks {
        mock.read(c);
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .build()
        .unwrap();
    runtime.block_on(async {
        let mut framed = FramedRead::new(mock.build(), codec);
        let mut items = Vec::new();
        while let Some(item) = framed.next().await {
            items.push(item.unwrap());
        }
        items
    })
}

/// Every chunking of `bytes` a test tries.
fn chunkings(bytes: &[u8]) -> Vec<Vec<&[u8]>> {
    let mut all: Vec<Vec<&[u8]>> = (1..bytes.len())
        .map(|cut| vec![&bytes[..cut], &bytes[cut..]])
        .collect();
    for size in [1, 2, 3, 7, 64] {
        all.push(bytes.chunks(size).collect());
    }
    all
}

fn imu_expected(bytes: &[u8]) -> Vec<ImuItem> {
    let mut decoder = imu::Decoder::new();
    let mut items = Vec::new();
    let mut rest = bytes;
    let mut take = |d: &mut imu::Decoder| {
        while let Some(e) = d.next_event() {
            items.push(match e {
                imu::Event::Frame { offset, repr } => {
                    let mut buf = vec![0; repr.buffer_len()];
                    let n = repr.emit(&mut buf).unwrap();
                    buf.truncate(n);
                    ImuItem::Frame {
                        offset,
                        bytes: buf.into(),
                    }
                }
                imu::Event::Corrupt { offset, error } => ImuItem::Corrupt { offset, error },
                imu::Event::Skipped { offset, len } => ImuItem::Skipped { offset, len },
            });
        }
    };
    while !rest.is_empty() {
        let n = decoder.push(rest);
        rest = &rest[n..];
        take(&mut decoder);
    }
    decoder.finish();
    take(&mut decoder);
    items
}

#[test]
fn the_imu_codec_yields_the_decoders_events_in_every_chunking() {
    for name in ["imu/all_kinds.bin", "imu/sample.bin", "imu/device_list.bin"] {
        let mut bytes = vec![0xAB, 0x55];
        bytes.extend(fixture(name));
        let expected = imu_expected(&bytes);
        assert!(
            expected.iter().any(|i| i.repr().is_some()),
            "{name} has frames"
        );
        for chunks in chunkings(&bytes) {
            assert_eq!(
                read_all(&chunks, ImuCodec::new()),
                expected,
                "{name} in {} reads",
                chunks.len()
            );
        }
    }
}

fn qi_expected(bytes: &[u8]) -> Vec<QiItem> {
    let mut decoder = qi::MessageDecoder::new(qi::DEFAULT_MAX_PAYLOAD);
    decoder.push(bytes);
    decoder.finish();
    let mut items = Vec::new();
    while let Some(e) = decoder.next_event() {
        items.push(match e {
            qi::Event::Message {
                offset,
                header,
                payload,
            } => QiItem::Message {
                offset,
                header,
                payload: payload.to_vec().into(),
            },
            qi::Event::Corrupt { offset, error } => QiItem::Corrupt { offset, error },
            qi::Event::Skipped { offset, len } => QiItem::Skipped { offset, len },
        });
    }
    items
}

#[test]
fn the_qi_codec_yields_the_decoders_events_in_every_chunking() {
    for name in ["qi/libqi_client.bin", "qi/libqi_server.bin"] {
        let mut bytes = vec![0x42, 0xde, 0xad];
        // Only the first kilobytes: every cut of the whole capture would take long.
        bytes.extend(fixture(name).into_iter().take(2048));
        let expected = qi_expected(&bytes);
        assert!(
            expected.iter().any(|i| matches!(i, QiItem::Message { .. })),
            "{name}"
        );
        for chunks in chunkings(&bytes) {
            assert_eq!(
                read_all(&chunks, QiCodec::new(qi::DEFAULT_MAX_PAYLOAD)),
                expected,
                "{name}"
            );
        }
    }
}

#[test]
fn encoded_frames_decode_to_themselves() {
    use tokio_util::codec::Encoder;
    let bytes = fixture("imu/all_kinds.bin");
    let frames: Vec<ImuItem> = imu_expected(&bytes)
        .into_iter()
        .filter(|i| i.repr().is_some())
        .collect();
    let mut codec = ImuCodec::new();
    let mut out = bytes::BytesMut::new();
    for f in &frames {
        codec.encode(&f.repr().unwrap(), &mut out).unwrap();
    }
    let again: Vec<ImuItem> = read_all(&[&out[..]], ImuCodec::new());
    assert_eq!(again, frames);
}

proptest::proptest! {
    /// Noise and golden frames mixed, cut anywhere: the codecs yield the decoders' events.
    #[test]
    fn any_bytes_in_any_chunks_give_the_decoders_events(
        noise in proptest::collection::vec(proptest::num::u8::ANY, 0..200),
        at in 0usize..200,
        cuts in proptest::collection::vec(1usize..300, 1..8),
    ) {
        let mut bytes = noise;
        let at = at.min(bytes.len());
        let golden = fixture("imu/all_kinds.bin");
        bytes.splice(at..at, golden.iter().copied());
        let mut chunks = Vec::new();
        let mut rest = &bytes[..];
        for cut in cuts.iter().cycle() {
            if rest.is_empty() {
                break;
            }
            let (head, tail) = rest.split_at((*cut).min(rest.len()));
            chunks.push(head);
            rest = tail;
        }
        proptest::prop_assert_eq!(read_all(&chunks, ImuCodec::new()), imu_expected(&bytes));
        proptest::prop_assert_eq!(
            read_all(&chunks, QiCodec::new(qi::DEFAULT_MAX_PAYLOAD)),
            qi_expected(&bytes)
        );
    }
}
