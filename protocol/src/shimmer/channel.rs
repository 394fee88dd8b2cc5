//! The channel ids a Shimmer3 lists in its inquiry, and how each value is encoded.
//!
//! The table is the firmware's (`Sensing/shimmer_sensing.h`) with the sizes and byte orders of
//! its drivers; `docs/shimmer-protocol.md` reproduces it. One id's encoding depends on the
//! board: the LSM303 magnetometer is big-endian on an LSM303DLHC and little-endian on an
//! LSM303AHTR ([`MagChip`]).

use core::fmt;

/// Byte order of a channel value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endian {
    /// Least significant byte first.
    Little,
    /// Most significant byte first.
    Big,
}

/// How one channel value sits in a packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Encoding {
    /// Bytes: 1, 2 or 3.
    pub size: u8,
    /// Byte order.
    pub endian: Endian,
    /// Two's complement (else unsigned).
    pub signed: bool,
}

impl Encoding {
    const fn new(size: u8, endian: Endian, signed: bool) -> Encoding {
        Encoding {
            size,
            endian,
            signed,
        }
    }

    /// The value in `bytes` (exactly `size` of them). Never panics: missing bytes read as 0.
    pub fn read(self, bytes: &[u8]) -> i32 {
        let n = usize::from(self.size);
        let mut v: u32 = 0;
        for i in 0..n {
            let b = match self.endian {
                Endian::Little => bytes.get(n - 1 - i),
                Endian::Big => bytes.get(i),
            };
            v = (v << 8) | u32::from(b.copied().unwrap_or(0));
        }
        let bits = 8 * n as u32;
        if self.signed && bits < 32 && v & (1 << (bits - 1)) != 0 {
            (v | !((1u32 << bits) - 1)) as i32
        } else {
            v as i32
        }
    }

    /// Writes `value` into `out` (exactly `size` bytes), truncated to the encoding's width.
    pub fn write(self, value: i32, out: &mut [u8]) {
        let n = usize::from(self.size).min(out.len());
        let v = value as u32;
        for i in 0..n {
            let byte = (v >> (8 * i)) as u8;
            match self.endian {
                Endian::Little => out[i] = byte,
                Endian::Big => out[n - 1 - i] = byte,
            }
        }
    }

    /// The values this encoding can hold, `(min, max)`.
    pub fn range(self) -> (i32, i32) {
        let bits = 8 * u32::from(self.size);
        if self.signed {
            (-(1 << (bits - 1)), (1 << (bits - 1)) - 1)
        } else {
            (0, ((1u64 << bits) - 1) as i32)
        }
    }
}

/// The magnetometer (and wide-range accelerometer) chip of a Shimmer3 board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MagChip {
    /// LSM303DLHC: the firmware lists the magnetometer X, Z, Y, each value big-endian.
    Dlhc,
    /// LSM303AHTR: X, Y, Z, little-endian (the board of pyshimmer's test recordings).
    #[default]
    Ahtr,
}

impl MagChip {
    /// The chip's name on the command line (`dlhc`, `ahtr`).
    pub fn name(self) -> &'static str {
        match self {
            MagChip::Dlhc => "dlhc",
            MagChip::Ahtr => "ahtr",
        }
    }

    /// The chip named `name` (`dlhc` or `ahtr`, case ignored).
    pub fn from_name(name: &str) -> Option<MagChip> {
        match name.to_ascii_lowercase().as_str() {
            "dlhc" | "lsm303dlhc" => Some(MagChip::Dlhc),
            "ahtr" | "lsm303ahtr" => Some(MagChip::Ahtr),
            _ => None,
        }
    }

    /// The magnetometer's channels in the order the firmware packs them.
    pub fn mag_order(self) -> [ChannelId; 3] {
        match self {
            MagChip::Dlhc => [ChannelId::MAG_X, ChannelId::MAG_Z, ChannelId::MAG_Y],
            MagChip::Ahtr => [ChannelId::MAG_X, ChannelId::MAG_Y, ChannelId::MAG_Z],
        }
    }
}

impl core::str::FromStr for MagChip {
    type Err = String;

    /// `dlhc` or `ahtr` (case ignored), as the command line takes them.
    fn from_str(name: &str) -> Result<MagChip, String> {
        MagChip::from_name(name).ok_or_else(|| format!("`{name}` is neither ahtr nor dlhc"))
    }
}

/// A channel id of the inquiry's list (`0x00`–`0x28`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ChannelId(u8);

/// One row of the channel table: the Consensys column stem and the encoding.
struct Row {
    name: &'static str,
    encoding: Encoding,
}

const fn row(name: &'static str, size: u8, endian: Endian, signed: bool) -> Row {
    Row {
        name,
        encoding: Encoding::new(size, endian, signed),
    }
}

use Endian::{Big as BE, Little as LE};

/// Every channel id, indexed by id. The names are Consensys' CSV column stems.
const TABLE: [Row; 0x29] = [
    row("Accel_LN_X", 2, LE, false),
    row("Accel_LN_Y", 2, LE, false),
    row("Accel_LN_Z", 2, LE, false),
    row("Battery", 2, LE, false),
    row("Accel_WR_X", 2, LE, true),
    row("Accel_WR_Y", 2, LE, true),
    row("Accel_WR_Z", 2, LE, true),
    row("Mag_X", 2, LE, true),
    row("Mag_Y", 2, LE, true),
    row("Mag_Z", 2, LE, true),
    row("Gyro_X", 2, BE, true),
    row("Gyro_Y", 2, BE, true),
    row("Gyro_Z", 2, BE, true),
    row("Ext_Exp_A7", 2, LE, false),
    row("Ext_Exp_A6", 2, LE, false),
    row("Ext_Exp_A15", 2, LE, false),
    row("Int_Exp_A1", 2, LE, false),
    row("Int_Exp_A12", 2, LE, false),
    row("Int_Exp_A13", 2, LE, false),
    row("Int_Exp_A14", 2, LE, false),
    row("Accel_MPU_X", 2, BE, true),
    row("Accel_MPU_Y", 2, BE, true),
    row("Accel_MPU_Z", 2, BE, true),
    row("Mag_MPU_X", 2, LE, true),
    row("Mag_MPU_Y", 2, LE, true),
    row("Mag_MPU_Z", 2, LE, true),
    row("Temperature_BMP", 2, BE, false),
    row("Pressure_BMP", 3, BE, false),
    row("GSR", 2, LE, false),
    row("ECG_EMG_Status1", 1, LE, false),
    row("EXG1_CH1_24BIT", 3, BE, true),
    row("EXG1_CH2_24BIT", 3, BE, true),
    row("ECG_EMG_Status2", 1, LE, false),
    row("EXG2_CH1_24BIT", 3, BE, true),
    row("EXG2_CH2_24BIT", 3, BE, true),
    row("EXG1_CH1_16BIT", 2, BE, true),
    row("EXG1_CH2_16BIT", 2, BE, true),
    row("EXG2_CH1_16BIT", 2, BE, true),
    row("EXG2_CH2_16BIT", 2, BE, true),
    row("Bridge_Amplifier_High", 2, LE, false),
    row("Bridge_Amplifier_Low", 2, LE, false),
];

impl ChannelId {
    /// Low-noise accelerometer X (Kionix, 12-bit ADC).
    pub const LN_ACCEL_X: ChannelId = ChannelId(0x00);
    /// Low-noise accelerometer Y.
    pub const LN_ACCEL_Y: ChannelId = ChannelId(0x01);
    /// Low-noise accelerometer Z.
    pub const LN_ACCEL_Z: ChannelId = ChannelId(0x02);
    /// Battery voltage (ADC).
    pub const VBATT: ChannelId = ChannelId(0x03);
    /// Wide-range accelerometer X (LSM303).
    pub const WR_ACCEL_X: ChannelId = ChannelId(0x04);
    /// Wide-range accelerometer Y.
    pub const WR_ACCEL_Y: ChannelId = ChannelId(0x05);
    /// Wide-range accelerometer Z.
    pub const WR_ACCEL_Z: ChannelId = ChannelId(0x06);
    /// Magnetometer X (LSM303).
    pub const MAG_X: ChannelId = ChannelId(0x07);
    /// Magnetometer Y.
    pub const MAG_Y: ChannelId = ChannelId(0x08);
    /// Magnetometer Z.
    pub const MAG_Z: ChannelId = ChannelId(0x09);
    /// Gyroscope X (MPU9x50 / ICM-20948).
    pub const GYRO_X: ChannelId = ChannelId(0x0A);
    /// Gyroscope Y.
    pub const GYRO_Y: ChannelId = ChannelId(0x0B);
    /// Gyroscope Z.
    pub const GYRO_Z: ChannelId = ChannelId(0x0C);
    /// The highest id of the table.
    pub const MAX: u8 = 0x28;

    /// The channel with id `id`, if the table has it.
    pub fn new(id: u8) -> Option<ChannelId> {
        (id <= Self::MAX).then_some(ChannelId(id))
    }

    /// The id byte.
    pub fn id(self) -> u8 {
        self.0
    }

    /// Consensys' column stem (`Accel_LN_X`, `Gyro_Z`, …).
    pub fn name(self) -> &'static str {
        TABLE[usize::from(self.0)].name
    }

    /// The value's encoding on a board with magnetometer `chip`.
    pub fn encoding(self, chip: MagChip) -> Encoding {
        let mag = (Self::MAG_X.0..=Self::MAG_Z.0).contains(&self.0);
        match (mag, chip) {
            (true, MagChip::Dlhc) => Encoding::new(2, BE, true),
            _ => TABLE[usize::from(self.0)].encoding,
        }
    }
}

impl fmt::Display for ChannelId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (0x{:02X})", self.name(), self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_read_in_each_byte_order_and_sign() {
        let be16 = ChannelId::GYRO_X.encoding(MagChip::Ahtr);
        assert_eq!(be16.read(&[0x80, 0x00]), -32768);
        assert_eq!(be16.read(&[0x1F, 0x80]), 8064);
        let le_u12 = ChannelId::LN_ACCEL_X.encoding(MagChip::Ahtr);
        assert_eq!(le_u12.read(&[0xA1, 0x07]), 1953);
        let i24 = ChannelId::new(0x1E).unwrap().encoding(MagChip::Ahtr);
        assert_eq!(i24.read(&[0xFF, 0xFF, 0xFE]), -2);
        assert_eq!(i24.read(&[0x01, 0x1D, 0x75]), 73077);
        let u24 = ChannelId::new(0x1B).unwrap().encoding(MagChip::Ahtr);
        assert_eq!(u24.read(&[0xFF, 0xFF, 0xFE]), 0xFF_FFFE);
    }

    #[test]
    fn the_dlhc_magnetometer_is_big_endian_and_the_ahtr_little() {
        assert_eq!(
            ChannelId::MAG_Y.encoding(MagChip::Dlhc).read(&[0x01, 0x02]),
            0x0102
        );
        assert_eq!(
            ChannelId::MAG_Y.encoding(MagChip::Ahtr).read(&[0x01, 0x02]),
            0x0201
        );
        assert_eq!(MagChip::Dlhc.mag_order()[1], ChannelId::MAG_Z);
    }

    #[test]
    fn every_id_of_the_table_writes_back_what_it_read() {
        for id in 0..=ChannelId::MAX {
            let c = ChannelId::new(id).unwrap();
            for chip in [MagChip::Dlhc, MagChip::Ahtr] {
                let e = c.encoding(chip);
                let (lo, hi) = e.range();
                for v in [lo, hi, lo / 2 + hi / 2] {
                    let mut out = [0u8; 3];
                    e.write(v, &mut out);
                    assert_eq!(e.read(&out), v, "{c} {chip:?}");
                }
            }
        }
        assert!(ChannelId::new(0x29).is_none());
    }
}
