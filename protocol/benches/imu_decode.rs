//! Decode throughput of the IMU stream decoder over a stream of sample frames, against a CRC
//! alone over the same bytes: the `crc` crate's slice-by-16 table and the hardware CRC-32C the
//! decoder uses. Figures are recorded in `BENCHMARKS.md`.
//!
//! `cargo bench -p contingency-protocol --bench imu_decode`

use contingency_protocol::imu::{Decoder, Event, Repr, SampleRepr, SampleStatus};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

/// The `crc` crate's fastest software form of the same CRC-32C.
static TABLE16: crc::Crc<u32, crc::Table<16>> =
    crc::Crc::<u32, crc::Table<16>>::new(&crc::CRC_32_ISCSI);

/// 170 000 sample frames of 68 bytes: 11.6 MB, four sensors interleaved at 128 Hz.
const FRAMES: u32 = 170_000;

fn stream() -> Vec<u8> {
    let mut out = Vec::with_capacity(FRAMES as usize * 68);
    let mut buf = [0u8; 68];
    for i in 0..FRAMES {
        let wobble = (i % 97) as f32 * 0.01;
        let repr = Repr::Sample(SampleRepr {
            sensor_id: 1201 + (i % 4) as u16,
            status: SampleStatus::empty(),
            counter: i / 4,
            timestamp_us: 1_700_000_000_000_000 + u64::from(i / 4) * 1_000_000 / 128,
            accel: [0.1 + wobble, -9.81 + wobble, 0.3],
            gyro: [wobble, 0.02, -0.01],
            mag: [21.0, -4.0, 40.0 + wobble],
            temperature_cdeg: 3300,
            latency_us: 2500,
        });
        let n = repr.emit(&mut buf).expect("emit a sample");
        out.extend_from_slice(&buf[..n]);
    }
    out
}

fn decode(stream: &[u8], decoder: &mut Decoder) -> u64 {
    let mut frames = 0u64;
    for chunk in stream.chunks(4096) {
        decoder.feed(chunk, |event| {
            if let Event::Frame { repr, .. } = event {
                black_box(&repr);
                frames += 1;
            }
        });
    }
    frames
}

fn bench(c: &mut Criterion) {
    let stream = stream();
    let mut group = c.benchmark_group("imu_stream_10MB");
    group.throughput(Throughput::Bytes(stream.len() as u64));
    group.sample_size(30);
    group.bench_function("decoder", |b| {
        b.iter(|| {
            let mut decoder = Decoder::new();
            assert_eq!(decode(black_box(&stream), &mut decoder), u64::from(FRAMES));
        })
    });
    group.bench_function("crc_whole_stream", |b| {
        b.iter(|| TABLE16.checksum(black_box(&stream)))
    });
    group.bench_function("crc_per_frame", |b| {
        b.iter(|| {
            let mut acc = 0u32;
            for frame in black_box(&stream).chunks_exact(68) {
                acc ^= TABLE16.checksum(&frame[..64]);
            }
            acc
        })
    });
    group.bench_function("crc_hardware_per_frame", |b| {
        b.iter(|| {
            let mut acc = 0u32;
            for frame in black_box(&stream).chunks_exact(68) {
                acc ^= contingency_protocol::imu::crc32c(&frame[..64]);
            }
            acc
        })
    });
    // Why the sample payload is 58 bytes: with 56 covered bytes (a 52-byte payload) the
    // table's last 8 bytes run bytewise, so the check is slower although it covers fewer bytes.
    group.bench_function("crc_per_frame_if_56_bytes", |b| {
        b.iter(|| {
            let mut acc = 0u32;
            for frame in black_box(&stream).chunks_exact(68) {
                acc ^= TABLE16.checksum(&frame[..56]);
            }
            acc
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
