//! The golden frames under `fixtures/imu/`, written by an encoder made from the specification
//! alone (`fixtures/imu/make_golden.py`), against our parser and emitter.

use contingency_protocol::imu::{
    ApState, ConfigureRepr, Decoder, DeviceListRepr, Event, FrameError, IdentityRepr, Kind, List,
    OutputRate, ReplyCode, ReplyRepr, Repr, SampleRepr, SampleStatus, SensorFlags, SensorInfo,
    StatusRepr,
};
use std::path::PathBuf;

fn fixture(name: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../fixtures/imu")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

const SENSORS: [SensorInfo; 2] = [
    SensorInfo {
        sensor_id: 1201,
        flags: SensorFlags::ONLINE.union(SensorFlags::STREAMING),
        battery_pct: 87,
        rssi_dbm: -48,
    },
    SensorInfo {
        sensor_id: 1202,
        flags: SensorFlags::ONLINE,
        battery_pct: 100,
        rssi_dbm: -61,
    },
];
const CONFIGURED: [u16; 2] = [1201, 1202];

/// The specification's worked examples, in the order of `all_kinds.bin`.
fn examples() -> Vec<(&'static str, Repr<'static>)> {
    vec![
        ("identify", Repr::Identify { seq: 1 }),
        (
            "identity",
            Repr::Identity(IdentityRepr {
                seq: 1,
                protocol_version: 1,
                firmware: [2, 4, 1],
                serial_number: 123_456,
                max_sensors: 6,
            }),
        ),
        ("list_sensors", Repr::ListSensors { seq: 2 }),
        (
            "device_list",
            Repr::DeviceList(DeviceListRepr {
                seq: 2,
                sensors: List::Items(&SENSORS),
            }),
        ),
        (
            "configure",
            Repr::Configure(ConfigureRepr {
                seq: 3,
                rate: OutputRate::Hz128,
                sensors: List::Items(&CONFIGURED),
            }),
        ),
        (
            "reply",
            Repr::Reply(ReplyRepr {
                seq: 3,
                command: Kind::Configure,
                code: ReplyCode::Ack,
            }),
        ),
        (
            "time_sync",
            Repr::TimeSync {
                seq: 4,
                time_us: 1_700_000_000_000_000,
            },
        ),
        ("start", Repr::Start { seq: 5 }),
        (
            "sample",
            Repr::Sample(SampleRepr {
                sensor_id: 1201,
                status: SampleStatus::LOW_BATTERY,
                counter: 42,
                timestamp_us: 1_700_000_000_328_125,
                accel: [0.25, -9.8125, 1.5],
                gyro: [0.125, -0.0625, 2.0],
                mag: [21.5, -4.25, 40.0],
                temperature_cdeg: 3312,
                latency_us: 2750,
            }),
        ),
        (
            "status",
            Repr::Status(StatusRepr {
                ap_time_us: 1_700_000_001_000_000,
                state: ApState::Streaming,
                sensors_online: 2,
                rate: Some(OutputRate::Hz128),
                dropped_records: 3,
            }),
        ),
        (
            "reply_nack",
            Repr::Reply(ReplyRepr {
                seq: 6,
                command: Kind::Configure,
                code: ReplyCode::BadState,
            }),
        ),
        ("stop", Repr::Stop { seq: 7 }),
    ]
}

#[test]
fn every_golden_frame_parses_to_its_example_and_emits_its_bytes() {
    for (name, expected) in examples() {
        let bytes = fixture(&format!("{name}.bin"));
        let (parsed, used) = Repr::parse_bytes(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(parsed, expected, "{name}");
        assert_eq!(used, bytes.len(), "{name}");
        assert_eq!(expected.buffer_len(), bytes.len(), "{name}");
        let mut out = vec![0u8; expected.buffer_len()];
        assert_eq!(expected.emit(&mut out), Ok(bytes.len()));
        assert_eq!(out, bytes, "{name}");
    }
}

#[test]
fn the_fixtures_cover_every_frame_kind() {
    let mut kinds: Vec<Kind> = examples().iter().map(|(_, r)| r.kind()).collect();
    kinds.sort();
    kinds.dedup();
    assert_eq!(kinds, Kind::ALL.to_vec());
}

/// Frames (offset, re-emitted bytes) and the other events, in the order they came.
type Seen = (Vec<(u64, Vec<u8>)>, Vec<String>);

fn record(seen: &mut Seen, event: Event<'_>) {
    match event {
        Event::Frame { offset, repr } => {
            let mut out = vec![0u8; repr.buffer_len()];
            repr.emit(&mut out).expect("emit a parsed frame");
            seen.0.push((offset, out));
        }
        other => seen.1.push(format!("{other:?}")),
    }
}

/// Decodes `stream` fed in chunks of `chunk` bytes through `feed`.
fn decode_chunked(stream: &[u8], chunk: usize) -> Seen {
    let mut decoder = Decoder::new();
    let mut seen = Seen::default();
    for piece in stream.chunks(chunk) {
        decoder.feed(piece, |e| record(&mut seen, e));
    }
    decoder.finish();
    decoder.drain(|e| record(&mut seen, e));
    seen
}

/// The same through `push` and `next_event`, with the smallest buffer allowed.
fn decode_pushed(stream: &[u8], chunk: usize) -> Seen {
    let mut decoder = Decoder::with_capacity(0);
    let mut seen = Seen::default();
    for piece in stream.chunks(chunk) {
        let mut rest = piece;
        while !rest.is_empty() {
            let n = decoder.push(rest);
            rest = &rest[n..];
            while let Some(e) = decoder.next_event() {
                record(&mut seen, e);
            }
        }
    }
    decoder.finish();
    while let Some(e) = decoder.next_event() {
        record(&mut seen, e);
    }
    seen
}

#[test]
fn every_chunk_size_from_one_to_the_stream_length_gives_the_same_frames() {
    let stream = fixture("all_kinds.bin");
    let (whole, whole_events) = decode_chunked(&stream, stream.len());
    assert_eq!(whole.len(), examples().len());
    assert!(whole_events.is_empty(), "{whole_events:?}");
    let rebuilt: Vec<u8> = whole.iter().flat_map(|(_, b)| b.clone()).collect();
    assert_eq!(rebuilt, stream);
    for chunk in 1..=stream.len() {
        assert_eq!(
            decode_chunked(&stream, chunk),
            (whole.clone(), vec![]),
            "chunk {chunk}"
        );
    }
}

#[test]
fn a_frame_inside_a_refused_candidate_is_found() {
    // The specification's example: a sample header with 20 payload bytes, then `identify`.
    let identify = fixture("identify.bin");
    let sample = fixture("sample.bin");
    let mut stream = sample[..26].to_vec();
    stream.extend_from_slice(&identify);
    stream.extend_from_slice(&sample);
    stream.extend_from_slice(&sample);
    for chunk in 1..=stream.len() {
        assert_eq!(
            decode_pushed(&stream, chunk),
            decode_chunked(&stream, chunk)
        );
        let (frames, events) = decode_chunked(&stream, chunk);
        let offsets: Vec<u64> = frames.iter().map(|(o, _)| *o).collect();
        assert_eq!(offsets, vec![26, 38, 106], "chunk {chunk}");
        assert_eq!(frames[0].1, identify);
        assert_eq!(events.len(), 2, "chunk {chunk}: {events:?}");
        assert!(
            events[0].starts_with("Corrupt { offset: 0, error: BadCrc"),
            "{events:?}"
        );
        assert_eq!(events[1], "Skipped { offset: 0, len: 26 }");
    }
}

#[test]
fn every_single_bit_flip_of_every_golden_frame_is_refused() {
    for (name, _) in examples() {
        let bytes = fixture(&format!("{name}.bin"));
        for bit in 0..bytes.len() * 8 {
            let mut damaged = bytes.clone();
            damaged[bit / 8] ^= 1 << (bit % 8);
            let (frames, _) = decode_chunked(&damaged, damaged.len());
            assert!(frames.is_empty(), "{name}: bit {bit} flipped was accepted");
        }
    }
}

#[test]
fn a_truncated_stream_reports_the_truncation_at_the_end() {
    let sample = fixture("sample.bin");
    let mut decoder = Decoder::new();
    decoder.push(&sample[..40]);
    assert_eq!(decoder.next_event(), None);
    decoder.finish();
    assert_eq!(
        decoder.next_event(),
        Some(Event::Corrupt {
            offset: 0,
            error: FrameError::Truncated {
                expected: 68,
                got: 40
            }
        })
    );
    assert_eq!(
        decoder.next_event(),
        Some(Event::Skipped { offset: 0, len: 40 })
    );
    assert_eq!(decoder.next_event(), None);
    assert_eq!(decoder.stats().skipped_bytes, 40);
}

#[test]
fn the_specifications_worked_examples_are_the_golden_frames() {
    let spec_path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/imu-protocol.md");
    let spec = std::fs::read_to_string(spec_path).expect("read the specification");
    let start = spec.find("## 6. Worked examples").expect("section 6");
    let end = spec
        .find("### A refused candidate")
        .expect("end of the examples");
    let blocks: Vec<Vec<u8>> = spec[start..end]
        .split("```")
        .skip(1)
        .step_by(2)
        .map(|block| {
            block
                .split(|c: char| c.is_whitespace() || c == '|')
                .filter(|t| !t.is_empty())
                .map(|t| u8::from_str_radix(t, 16).unwrap_or_else(|_| panic!("hex byte {t:?}")))
                .collect()
        })
        .collect();
    let names: Vec<&str> = examples().iter().map(|(name, _)| *name).collect();
    assert_eq!(blocks.len(), names.len());
    for (block, name) in blocks.iter().zip(names) {
        assert_eq!(*block, fixture(&format!("{name}.bin")), "{name}");
    }
}
