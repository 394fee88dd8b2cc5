//! The qi message decoder over arbitrary bytes in arbitrary chunks. Oracles beyond "does not
//! panic": the events do not depend on the chunking (whole and chunked runs must agree), every
//! byte is accounted for, and every message's payload is as long as its header says.
#![no_main]

use contingency_protocol::qi::{Event, MessageDecoder};
use libfuzzer_sys::fuzz_target;

fn events(stream: &[u8], chunk: usize) -> Vec<String> {
    let mut decoder = MessageDecoder::new(4096);
    let mut seen = Vec::new();
    let drain = |decoder: &mut MessageDecoder, seen: &mut Vec<String>| {
        while let Some(event) = decoder.next_event() {
            if let Event::Message {
                header, payload, ..
            } = event
            {
                assert_eq!(payload.len(), header.size as usize);
            }
            seen.push(format!("{event:?}"));
        }
    };
    for piece in stream.chunks(chunk.max(1)) {
        decoder.push(piece);
        drain(&mut decoder, &mut seen);
    }
    decoder.finish();
    drain(&mut decoder, &mut seen);
    let stats = decoder.stats();
    assert_eq!(
        stats.message_bytes + stats.skipped_bytes,
        stream.len() as u64
    );
    seen
}

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, stream)) = data.split_first() else {
        return;
    };
    assert_eq!(
        events(stream, stream.len()),
        events(stream, usize::from(chunk))
    );
});
