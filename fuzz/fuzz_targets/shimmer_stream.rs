//! The Shimmer3 stream decoder on arbitrary bytes in arbitrary chunks, with a layout, a CRC
//! mode and pending commands taken from the data's first bytes.
//!
//! Oracles beyond "does not panic": every byte is accounted for (in a unit or skipped), the
//! events do not depend on the chunking, and the decoder ends with nothing held.
#![no_main]

use contingency_protocol::shimmer::{CrcMode, Decoder, MagChip, SensorSet};
use libfuzzer_sys::fuzz_target;

fn events(setup: &[u8], data: &[u8], chunked: bool) -> (Vec<String>, u64, u64) {
    let mut decoder = Decoder::new();
    let sensors = SensorSet([setup[0], setup[1], setup[2]]);
    let chip = if setup[3] & 1 == 0 { MagChip::Ahtr } else { MagChip::Dlhc };
    decoder.set_layout(sensors.layout(chip), u16::from_le_bytes([setup[4], setup[5]]));
    decoder.set_crc(CrcMode::from_code(setup[6] % 3).unwrap_or_default());
    for &op in &setup[7..] {
        decoder.expect(op);
    }
    let mut seen = Vec::new();
    let mut at = 0;
    while at < data.len() {
        let size = if chunked { 1 + (usize::from(data[at]) * 7 + at) % 67 } else { data.len() };
        let end = (at + size).min(data.len());
        let mut chunk = &data[at..end];
        while !chunk.is_empty() {
            let n = decoder.push(chunk);
            chunk = &chunk[n..];
            while let Some(e) = decoder.next_event() {
                seen.push(format!("{e:?}"));
            }
        }
        at = end;
    }
    decoder.finish();
    while let Some(e) = decoder.next_event() {
        seen.push(format!("{e:?}"));
    }
    let stats = decoder.stats();
    (seen, stats.unit_bytes, stats.skipped_bytes)
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 10 {
        return;
    }
    let (setup, data) = data.split_at(10);
    let whole = events(setup, data, false);
    assert_eq!(whole.1 + whole.2, data.len() as u64, "bytes unaccounted for");
    assert_eq!(events(setup, data, true), whole, "chunking changed the events");
});
