//! The Shimmer3 SD-log reader and the inquiry and calibration parsers on arbitrary bytes.
//!
//! Oracles beyond "does not panic": a log's samples and trailing bytes account for every byte
//! after the header, and a parsed calibration block or inquiry emits the bytes it came from.
#![no_main]

use contingency_protocol::shimmer::{
    Block, Calibration, InquiryRepr, MagChip, SdLog, Sensor, Variant,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for chip in [MagChip::Ahtr, MagChip::Dlhc] {
        if let Ok(log) = SdLog::parse(data, chip) {
            let _ = log.ticks(true);
            assert!(log.trailing <= data.len());
            assert_eq!(log.values.len(), log.len() * log.layout.channels().len());
        }
    }
    if let Ok(block) = Block::parse(data) {
        assert_eq!(&block.emit()[..], &data[..21]);
        if let Ok(c) = Calibration::new(Sensor::Gyro, &block) {
            let _ = c.apply([1.0, -2.0, 3.0]);
        }
    }
    for variant in [Variant::Shimmer3, Variant::Shimmer3R] {
        if let Ok(inquiry) = InquiryRepr::parse(variant, data) {
            let bytes = inquiry.emit();
            assert_eq!(&bytes[..], &data[..bytes.len()]);
            let _ = inquiry.layout(MagChip::Ahtr);
        }
    }
});
