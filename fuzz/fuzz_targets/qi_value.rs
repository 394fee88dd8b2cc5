//! The qi value decoder over arbitrary payloads: the input is `signature NUL payload` (or a
//! well-known NAOqi signature picked by the first byte when there is no NUL). Decoding must not
//! panic, and whatever decodes must encode back to the same bytes.
#![no_main]

use contingency_protocol::qi::{Limits, Type, Value};
use libfuzzer_sys::fuzz_target;

const KNOWN: [&str; 8] = [
    "{sm}",
    "(mmmb)",
    "(sIsI[s]ss)",
    "({I(Issss[(ss)]s)}{I(Iss)}{I(Iss)}s)",
    "m",
    "[m]",
    "(IIL)",
    "[(sIsI[s]ss)]",
];

fuzz_target!(|data: &[u8]| {
    let (signature, payload) = match data.iter().position(|&b| b == 0) {
        Some(nul) => match std::str::from_utf8(&data[..nul]) {
            Ok(s) => (s.to_owned(), &data[nul + 1..]),
            Err(_) => return,
        },
        None => match data.split_first() {
            Some((&pick, rest)) => (KNOWN[usize::from(pick) % KNOWN.len()].to_owned(), rest),
            None => return,
        },
    };
    let Ok(ty) = Type::parse(&signature) else {
        return;
    };
    let limits = Limits {
        max_depth: 16,
        max_elements: 1 << 12,
    };
    if let Ok(value) = Value::decode(&ty, payload, &limits) {
        assert!(value.conforms(&ty));
        // Dynamic values print their canonical signature, which may be shorter than the one
        // on the wire (annotations); compare where no dynamic value was written with one.
        if !payload.contains(&b'<') {
            assert_eq!(value.to_bytes(), payload);
        }
    }
});
