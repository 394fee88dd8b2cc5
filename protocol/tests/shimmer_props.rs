//! Property tests of the Shimmer3 protocol: every layout, inquiry, calibration block and SD
//! log round-trips through emit and parse; the stream decoder reads what the device side
//! wrote in any chunking, never panics on garbage, and loses only damaged packets.

use contingency_protocol::shimmer::{
    Block, Calibration, Command, CrcMode, Decoder, Device, DeviceConfig, Event, InquiryRepr,
    Layout, MAX_CHANNELS, MagChip, SdHeader, SdLog, Sensor, SensorSet, SyncRecord, Variant,
};
use proptest::prelude::*;

fn chip() -> impl Strategy<Value = MagChip> {
    prop_oneof![Just(MagChip::Ahtr), Just(MagChip::Dlhc)]
}

/// A channel list: distinct ids of the table in any order.
fn channel_ids() -> impl Strategy<Value = Vec<u8>> {
    Just((0..=0x28u8).collect::<Vec<_>>())
        .prop_shuffle()
        .prop_flat_map(|ids| (0..=ids.len()).prop_map(move |n| ids[..n].to_vec()))
}

/// Values each within its channel's range.
fn values_for(layout: &Layout, seed: &[u32]) -> Vec<i32> {
    layout
        .channels()
        .iter()
        .zip(seed.iter().cycle())
        .map(|(c, &s)| {
            let (lo, hi) = c.encoding(layout.chip()).range();
            let span = (i64::from(hi) - i64::from(lo) + 1) as u64;
            (i64::from(lo) + (u64::from(s) % span) as i64) as i32
        })
        .collect()
}

proptest! {
    #[test]
    fn every_layout_writes_and_reads_back(ids in channel_ids(), chip in chip(), ts in 0u32..1 << 24, seed in prop::collection::vec(any::<u32>(), 1..8)) {
        let layout = Layout::new(&ids, chip).unwrap();
        let values = values_for(&layout, &seed);
        let mut bytes = vec![0u8; layout.sample_len()];
        layout.write(ts, &values, &mut bytes).unwrap();
        let mut back = [0i32; MAX_CHANNELS];
        prop_assert_eq!(layout.read(&bytes, &mut back), Some(ts));
        prop_assert_eq!(&back[..values.len()], &values[..]);
    }

    #[test]
    fn inquiries_round_trip(ids in channel_ids(), divider in 1u16.., config in any::<[u8; 7]>(), buffer in any::<u8>(), r in any::<bool>()) {
        let variant = if r { Variant::Shimmer3R } else { Variant::Shimmer3 };
        let mut config = config;
        config[variant.config_len()..].fill(0);
        let repr = InquiryRepr { variant, divider, config, buffer_size: buffer, channels: ids };
        let bytes = repr.emit();
        prop_assert_eq!(InquiryRepr::payload_len(variant, &bytes), Some(bytes.len()));
        prop_assert_eq!(InquiryRepr::parse(variant, &bytes).unwrap(), repr);
    }

    #[test]
    fn calibration_blocks_round_trip_and_invert(bytes in any::<[u8; 21]>(), u in prop::array::uniform3(-4096.0f64..4096.0)) {
        let block = Block::parse(&bytes).unwrap();
        prop_assert_eq!(block.emit(), bytes);
        if let Ok(c) = Calibration::new(Sensor::WrAccel, &block) {
            let back = c.raw(c.apply(u));
            let scale = u.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for (b, x) in back.iter().zip(u) {
                prop_assert!((b - x).abs() <= 1e-6 * scale, "{back:?} vs {u:?}");
            }
        }
    }

    #[test]
    fn sd_logs_round_trip(sensors in any::<[u8; 3]>(), chip in chip(), sync in any::<bool>(), n in 0usize..120, seed in prop::collection::vec(any::<u32>(), 1..16), start in 0u32..1 << 24) {
        let set = SensorSet(sensors);
        let layout = set.layout(chip);
        let header = SdHeader {
            divider: 256,
            buffer_size: 1,
            sensors: set,
            config: [0; 4],
            trial_config: [if sync { 0x04 } else { 0 }, 0],
            mac: [0; 6],
            hardware: 3,
            firmware: (3, 0, 16, 0),
            rtc_diff: 0,
            config_time: 0,
            calibration: [Sensor::WrAccel, Sensor::Gyro, Sensor::Mag, Sensor::LnAccel].map(|s| (s, Block::firmware_default(s, 0))),
            initial_ts: u64::from(start) + (5 << 24),
        };
        let ts: Vec<u32> = (0..n as u32).map(|i| (start + 256 * i) & 0xFF_FFFF).collect();
        let mut values = Vec::new();
        for k in 0..n {
            let rotated: Vec<u32> = seed.iter().map(|s| s.wrapping_add(k as u32 * 977)).collect();
            values.extend(values_for(&layout, &rotated));
        }
        let records: Vec<Option<SyncRecord>> = (0..8).map(|k| (k % 3 != 1).then_some(SyncRecord { flag: (k % 2) as u8, magnitude: 300 + k })).collect();
        let bytes = SdLog::write(&header, chip, &ts, &values, &records).unwrap();
        let log = SdLog::parse(&bytes, chip).unwrap();
        prop_assert_eq!(&log.timestamps, &ts);
        prop_assert_eq!(&log.values, &values);
        prop_assert_eq!(log.trailing, 0);
        let ticks = log.ticks(false);
        for w in ticks.windows(2) {
            prop_assert_eq!(w[1] - w[0], 256.0);
        }
    }

    #[test]
    fn the_decoder_reads_what_the_device_wrote_in_any_chunking(
        sensors in any::<[u8; 3]>(),
        chip in chip(),
        crc in 0u8..3,
        packets in 1usize..40,
        status_at in prop::collection::vec(0usize..40, 0..4),
        cuts in prop::collection::vec(1usize..50, 1..10),
    ) {
        let mut config = DeviceConfig::new(chip);
        config.sensors = SensorSet(sensors);
        let mut device = Device::new(config);
        let mut decoder = Decoder::new();
        let mut wire = Vec::new();
        let mode = CrcMode::from_code(crc).unwrap();
        for command in [Command::StatusAckPrefix(false), Command::SetCrcMode(mode), Command::Inquiry, Command::StartStreaming] {
            device.feed(&command.to_bytes(), &mut wire);
            decoder.expect(command.opcode());
        }
        let layout = device.config.layout();
        let mut sent = Vec::new();
        for k in 0..packets {
            if status_at.contains(&k) {
                device.status_packet(&mut wire);
            }
            let values = values_for(&layout, &[k as u32 * 7919, 13, 4_000_000_000]);
            let ts = (k as u32 * 640 + 0xFF_0000) & 0xFF_FFFF;
            device.packet(&layout, ts, &values, &mut wire);
            sent.push((ts, values));
        }
        let mut got = Vec::new();
        let (mut at, mut i) = (0, 0);
        while at < wire.len() {
            let end = (at + cuts[i % cuts.len()]).min(wire.len());
            i += 1;
            let mut chunk = &wire[at..end];
            while !chunk.is_empty() {
                let n = decoder.push(chunk);
                chunk = &chunk[n..];
                while let Some(e) = decoder.next_event() {
                    match e {
                        Event::Response { command: 0x01, payload, .. } => {
                            let inquiry = InquiryRepr::parse(Variant::Shimmer3, payload).unwrap();
                            decoder.set_layout(inquiry.layout(MagChip::Ahtr).unwrap(), inquiry.divider);
                        }
                        Event::Ack { command: 0x8B } => decoder.set_crc(mode),
                        Event::Packet { timestamp, values, .. } => got.push((timestamp, values.to_vec())),
                        Event::Corrupt { .. } | Event::Skipped { .. } => prop_assert!(false, "{e:?}"),
                        _ => {}
                    }
                }
            }
            at = end;
        }
        decoder.finish();
        while let Some(e) = decoder.next_event() {
            if let Event::Packet { timestamp, values, .. } = e {
                got.push((timestamp, values.to_vec()));
            }
        }
        prop_assert_eq!(got, sent);
        prop_assert_eq!(decoder.stats().statuses as usize, status_at.iter().filter(|&&k| k < packets).collect::<std::collections::HashSet<_>>().len());
    }

    #[test]
    fn garbage_never_panics_and_every_byte_is_counted(bytes in prop::collection::vec(any::<u8>(), 0..2000), sensors in any::<[u8; 3]>(), crc in 0u8..3, pending in prop::collection::vec(any::<u8>(), 0..20)) {
        let mut decoder = Decoder::new();
        decoder.set_layout(SensorSet(sensors).layout(MagChip::Ahtr), 640);
        decoder.set_crc(CrcMode::from_code(crc).unwrap());
        for op in pending {
            decoder.expect(op);
        }
        let mut rest = &bytes[..];
        while !rest.is_empty() {
            let n = decoder.push(rest);
            rest = &rest[n..];
            while decoder.next_event().is_some() {}
        }
        decoder.finish();
        while decoder.next_event().is_some() {}
        let s = decoder.stats();
        prop_assert_eq!(s.unit_bytes + s.skipped_bytes, bytes.len() as u64);
    }

    #[test]
    fn in_crc_mode_damage_costs_at_most_the_packets_it_touches(flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..), 1..4)) {
        let mut config = DeviceConfig::new(MagChip::Ahtr);
        config.sensors = SensorSet([0xE0, 0x30, 0x00]);
        let mut device = Device::new(config);
        let mut wire = Vec::new();
        device.feed(&Command::SetCrcMode(CrcMode::Two).to_bytes(), &mut wire);
        let layout = device.config.layout();
        let mut stream = Vec::new();
        let n = 60;
        for k in 0..n {
            device.packet(&layout, k * 640, &values_for(&layout, &[k, 99]), &mut stream);
        }
        let len = stream.len() / n as usize;
        let mut touched = std::collections::HashSet::new();
        for (at, x) in &flips {
            let i = at.index(stream.len());
            stream[i] ^= x;
            touched.insert(i / len);
        }
        let mut decoder = Decoder::new();
        decoder.set_layout(layout, 640);
        decoder.set_crc(CrcMode::Two);
        let mut good = 0;
        let mut rest = &stream[..];
        while !rest.is_empty() {
            let k = decoder.push(rest);
            rest = &rest[k..];
            while let Some(e) = decoder.next_event() {
                if matches!(e, Event::Packet { .. }) {
                    good += 1;
                }
            }
        }
        decoder.finish();
        while let Some(e) = decoder.next_event() {
            if matches!(e, Event::Packet { .. }) {
                good += 1;
            }
        }
        prop_assert!(good >= n as usize - touched.len(), "{good} of {n}, {} touched", touched.len());
    }
}
