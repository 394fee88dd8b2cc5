//! The IMU stream decoder on arbitrary bytes in arbitrary chunks.
//!
//! Oracles beyond "does not panic": the events do not depend on the chunking (the input is
//! decoded whole and in content-driven chunks, and both must agree), every byte is accounted
//! for, and nothing stays buffered after the end of the stream.
#![no_main]

use contingency_protocol::imu::{Decoder, Event, FrameError};
use libfuzzer_sys::fuzz_target;

/// An event without its borrow: a frame is named by where it stood and how long it was.
#[derive(Debug, PartialEq)]
enum Seen {
    Frame(u64, usize),
    Corrupt(u64, FrameError),
    Skipped(u64, u64),
}

fn events(data: &[u8], chunked: bool) -> (Vec<Seen>, u64, u64) {
    let mut decoder = Decoder::with_capacity(0);
    let mut seen = Vec::new();
    let mut on_event = |event: Event<'_>| {
        seen.push(match event {
            Event::Frame { offset, repr } => Seen::Frame(offset, repr.buffer_len()),
            Event::Corrupt { offset, error } => Seen::Corrupt(offset, error),
            Event::Skipped { offset, len } => Seen::Skipped(offset, len),
        })
    };
    let mut at = 0;
    while at < data.len() {
        // Chunk sizes 1..=67 taken from the data itself, so the seeds stay plain captures.
        let size = if chunked {
            1 + (usize::from(data[at]) * 7 + at) % 67
        } else {
            data.len()
        };
        let end = (at + size).min(data.len());
        decoder.feed(&data[at..end], &mut on_event);
        at = end;
    }
    decoder.finish();
    decoder.drain(&mut on_event);
    assert_eq!(decoder.buffered(), 0);
    let stats = *decoder.stats();
    (seen, stats.frame_bytes, stats.skipped_bytes)
}

fuzz_target!(|data: &[u8]| {
    let whole = events(data, false);
    assert_eq!(
        whole.1 + whole.2,
        data.len() as u64,
        "bytes unaccounted for"
    );
    assert_eq!(events(data, true), whole, "chunking changed the events");
});
