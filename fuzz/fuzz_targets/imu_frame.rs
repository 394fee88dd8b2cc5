//! The frame parser on arbitrary bytes: never panics, and whatever it accepts re-emits to a
//! frame that parses back to the same value.
#![no_main]

use contingency_protocol::imu::Repr;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok((repr, used)) = Repr::parse_bytes(data) {
        assert!(used <= data.len());
        let mut out = vec![0u8; repr.buffer_len()];
        let n = repr.emit(&mut out).expect("a parsed frame emits");
        let (again, _) = Repr::parse_bytes(&out[..n]).expect("an emitted frame parses");
        assert_eq!(again, repr);
    }
});
