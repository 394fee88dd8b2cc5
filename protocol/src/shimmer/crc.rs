//! LogAndStream's optional CRC mode (`8B <mode>`): CRC-16/CCITT (polynomial 0x1021,
//! MSB-first) seeded `0xB0CA`, appended low byte first to every data packet and every
//! response.
//!
//! What the CRC covers is our reading of the firmware: every byte of the unit, from its
//! first (`00` of a packet, `FF` of a response) to the last before the CRC. No device has
//! confirmed it; `docs/shimmer-protocol.md` says so.

/// The algorithm, in the `crc` crate's catalogue form.
pub const SHIMMER_CRC: crc::Algorithm<u16> = crc::Algorithm {
    width: 16,
    poly: 0x1021,
    init: 0xB0CA,
    refin: false,
    refout: false,
    xorout: 0x0000,
    check: 0xE05E,
    residue: 0x0000,
};

const CRC: crc::Crc<u16> = crc::Crc::<u16>::new(&SHIMMER_CRC);

/// CRC bytes after every unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub enum CrcMode {
    /// No CRC (the firmware's default, and after every disconnect).
    #[default]
    Off,
    /// The CRC's low byte.
    One,
    /// Low byte, then high byte.
    Two,
}

impl CrcMode {
    /// The mode of `8B`'s argument.
    pub fn from_code(code: u8) -> Option<CrcMode> {
        match code {
            0 => Some(CrcMode::Off),
            1 => Some(CrcMode::One),
            2 => Some(CrcMode::Two),
            _ => None,
        }
    }

    /// `8B`'s argument.
    pub fn code(self) -> u8 {
        match self {
            CrcMode::Off => 0,
            CrcMode::One => 1,
            CrcMode::Two => 2,
        }
    }

    /// Bytes appended.
    pub fn bytes(self) -> usize {
        usize::from(self.code())
    }

    /// Whether no bytes are appended.
    pub fn is_off(self) -> bool {
        self == CrcMode::Off
    }

    /// The CRC bytes of `unit` in this mode, written to `out`; returns how many.
    pub fn append(self, unit: &[u8], out: &mut [u8; 2]) -> usize {
        let [lo, hi] = CRC.checksum(unit).to_le_bytes();
        *out = [lo, hi];
        self.bytes()
    }

    /// Whether `crc` (this mode's length of bytes) is the CRC of `unit`.
    pub fn check(self, unit: &[u8], crc: &[u8]) -> bool {
        let mut expected = [0; 2];
        let n = self.append(unit, &mut expected);
        crc.len() == n && crc == &expected[..n]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_catalogue_check_value_is_the_algorithms() {
        assert_eq!(CRC.checksum(b"123456789"), SHIMMER_CRC.check);
    }

    #[test]
    fn the_low_byte_goes_first() {
        let unit = [0x00, 0x01, 0x02, 0x03];
        let crc = CRC.checksum(&unit).to_le_bytes();
        assert!(CrcMode::Two.check(&unit, &crc));
        assert!(CrcMode::One.check(&unit, &crc[..1]));
        assert!(!CrcMode::Two.check(&unit, &[crc[1], crc[0]]));
        assert!(CrcMode::Off.check(&unit, &[]));
    }
}
