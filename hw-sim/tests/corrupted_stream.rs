//! A simulated access point's stream with 1 % of its bytes flipped, through the decoder: every
//! frame the damage missed is recovered, and no damaged frame is accepted.

use contingency_protocol::imu::{Decoder, Event, OutputRate};
use hw_sim::access_point::AccessPoint;
use hw_sim::faults::ByteCorruptor;

#[test]
fn one_percent_byte_corruption_loses_no_undamaged_frame_and_accepts_no_damaged_one() {
    let ids = [1201, 1202, 1203, 1204];
    let mut ap = AccessPoint::new(&ids, OutputRate::Hz128, 1_767_225_600_000_000, 9);
    let mut clean = Vec::new();
    ap.handshake(&mut clean);
    for _ in 0..128 * 30 {
        ap.next_tick(&mut clean, None);
    }
    // Where each clean frame stands, from the decoder itself on the clean stream.
    let mut clean_decoder = Decoder::new();
    let mut ranges = Vec::new();
    clean_decoder.feed(&clean, |e| {
        if let Event::Frame { offset, repr } = e {
            ranges.push(offset as usize..offset as usize + repr.buffer_len());
        }
    });
    assert_eq!(clean_decoder.stats().skipped_bytes, 0);
    assert_eq!(ranges.last().map(|r| r.end), Some(clean.len()));

    let mut damaged = clean.clone();
    let mut corruptor = ByteCorruptor::new(0.01, 42);
    corruptor.apply(&mut damaged);
    assert!(corruptor.hits() > 1000);

    let mut accepted = Vec::new();
    let mut decoder = Decoder::new();
    for chunk in damaged.chunks(1000) {
        decoder.feed(chunk, |e| {
            if let Event::Frame { offset, repr } = e {
                accepted.push((offset as usize, repr.buffer_len()));
            }
        });
    }
    decoder.finish();
    decoder.drain(|_| {});

    // No byte is inserted or removed, so an accepted frame must stand exactly where a clean
    // frame stood, with bytes equal to it.
    let intact: Vec<bool> = ranges
        .iter()
        .map(|r| clean[r.clone()] == damaged[r.clone()])
        .collect();
    for (offset, len) in &accepted {
        let i = ranges
            .iter()
            .position(|r| r.start == *offset && r.len() == *len)
            .unwrap_or_else(|| panic!("accepted a frame at {offset} where none was sent"));
        assert!(intact[i], "accepted the damaged frame at {offset}");
    }
    let intact_count = intact.iter().filter(|x| **x).count();
    assert_eq!(accepted.len(), intact_count, "an undamaged frame was lost");
    assert!(
        intact_count < ranges.len() * 2 / 3,
        "the damage should hit many frames"
    );
}
