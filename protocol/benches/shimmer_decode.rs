//! Decode throughput of the Shimmer3 stream decoder over a stream of data packets: the
//! simulator's layout (both accelerometers and the gyroscope, 22 bytes) and the vendor's full
//! inertial set (13 channels, 30 bytes), without CRC and in CRC mode 2, and the packets also
//! calibrated (the driver's work per packet). Figures are recorded in `BENCHMARKS.md`.
//!
//! `cargo bench -p contingency-protocol --bench shimmer_decode`

use contingency_protocol::shimmer::{
    CrcMode, Decoder, Device, DeviceConfig, Event, MagChip, SensorSet, Triads,
};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

/// Packets per stream: about 2.2 h of one sensor at 128 Hz.
const PACKETS: u32 = 1_000_000;

/// A stream of `PACKETS` packets of `sensors` at 128 Hz in `crc` mode, and the device's
/// configuration.
fn stream(sensors: SensorSet, crc: CrcMode) -> (Vec<u8>, DeviceConfig) {
    let mut config = DeviceConfig::new(MagChip::Ahtr);
    config.sensors = sensors;
    config.divider = 256;
    let mut device = Device::new(config.clone());
    let mut ack = Vec::new();
    device.feed(
        &contingency_protocol::shimmer::Command::SetCrcMode(crc).to_bytes(),
        &mut ack,
    );
    let layout = config.layout();
    let mut out = Vec::with_capacity(PACKETS as usize * 32);
    let mut row = vec![0i32; layout.channels().len()];
    for i in 0..PACKETS {
        for (c, v) in row.iter_mut().enumerate() {
            *v = 1000 + ((i as i32 * 7 + c as i32 * 13) % 900);
        }
        device.packet(&layout, (i * 256) & 0xFF_FFFF, &row, &mut out);
    }
    (out, config)
}

fn decode(stream: &[u8], config: &DeviceConfig, crc: CrcMode, calibrate: Option<&Triads>) -> u64 {
    let mut decoder = Decoder::new();
    decoder.set_layout(config.layout(), config.divider);
    decoder.set_crc(crc);
    let mut packets = 0u64;
    for chunk in stream.chunks(1024) {
        let mut rest = chunk;
        while !rest.is_empty() {
            let n = decoder.push(rest);
            rest = &rest[n..];
            while let Some(event) = decoder.next_event() {
                if let Event::Packet { values, .. } = event {
                    match calibrate {
                        Some(t) => drop(black_box(t.motion(values))),
                        None => drop(black_box(values)),
                    }
                    packets += 1;
                }
            }
        }
    }
    decoder.finish();
    while let Some(event) = decoder.next_event() {
        if matches!(event, Event::Packet { .. }) {
            packets += 1;
        }
    }
    packets
}

fn bench(c: &mut Criterion) {
    let sets = [
        ("imu_22B", SensorSet::IMU),
        ("full_imu_30B", SensorSet([0xE0, 0x30, 0x00])),
    ];
    for (name, sensors) in sets {
        for crc in [CrcMode::Off, CrcMode::Two] {
            let (stream, config) = stream(sensors, crc);
            let triads = Triads::new(&config.layout(), |s| config.block(s)).expect("defaults");
            let mut group = c.benchmark_group(format!("shimmer_{name}_crc{}", crc.bytes()));
            group.throughput(Throughput::Bytes(stream.len() as u64));
            group.sample_size(20);
            group.bench_function("decoder", |b| {
                b.iter(|| {
                    assert_eq!(
                        decode(black_box(&stream), &config, crc, None),
                        u64::from(PACKETS)
                    )
                })
            });
            group.bench_function("decoder_and_calibration", |b| {
                b.iter(|| {
                    assert_eq!(
                        decode(black_box(&stream), &config, crc, Some(&triads)),
                        u64::from(PACKETS)
                    )
                })
            });
            group.finish();
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
