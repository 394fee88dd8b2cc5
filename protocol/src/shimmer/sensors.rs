//! The sensor bitmask (the `08` command's 3 bytes, an SD header's bytes 3–5) and the channel
//! order the firmware packs a bitmask's sensors in.

use super::channel::MagChip;
use super::error::ShimmerError;
use super::layout::{Layout, MAX_CHANNELS};

/// One sensor of the bitmask: its name, its byte and bit, and its channel ids.
struct Sensor {
    name: &'static str,
    byte: usize,
    bit: u8,
}

const fn sensor(name: &'static str, byte: usize, bit: u8) -> Sensor {
    Sensor { name, byte, bit }
}

/// Every sensor of the bitmask, by the name `--shimmer-sensors` takes.
const SENSORS: [Sensor; 23] = [
    sensor("ln_accel", 0, 0x80),
    sensor("gyro", 0, 0x40),
    sensor("mag", 0, 0x20),
    sensor("exg1_24bit", 0, 0x10),
    sensor("exg2_24bit", 0, 0x08),
    sensor("gsr", 0, 0x04),
    sensor("ext_a7", 0, 0x02),
    sensor("ext_a6", 0, 0x01),
    sensor("strain", 1, 0x80),
    sensor("vbatt", 1, 0x20),
    sensor("wr_accel", 1, 0x10),
    sensor("ext_a15", 1, 0x08),
    sensor("int_a1", 1, 0x04),
    sensor("int_a12", 1, 0x02),
    sensor("int_a13", 1, 0x01),
    sensor("int_a14", 2, 0x80),
    sensor("mpu_accel", 2, 0x40),
    sensor("mpu_mag", 2, 0x20),
    sensor("exg1_16bit", 2, 0x10),
    sensor("exg2_16bit", 2, 0x08),
    sensor("bmp", 2, 0x04),
    sensor("mpu_temp", 2, 0x02),
    sensor("unused", 2, 0x01),
];

/// The names `--shimmer-sensors` takes.
pub const SENSOR_NAMES: [&str; 22] = {
    let mut names = [""; 22];
    let mut i = 0;
    while i < 22 {
        names[i] = SENSORS[i].name;
        i += 1;
    }
    names
};

fn unknown(name: &str) -> ShimmerError {
    ShimmerError::UnknownSensor {
        name: name.to_owned(),
        known: &SENSOR_NAMES,
    }
}

/// The sensors a Shimmer3 samples: the 3 bytes of its bitmask, byte 0 first on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct SensorSet(pub [u8; 3]);

impl SensorSet {
    /// The accelerometers and gyroscope a movement study needs: low-noise and wide-range
    /// accelerometer and gyroscope (`C0 10 00`).
    pub const IMU: SensorSet = SensorSet([0xC0, 0x10, 0x00]);

    /// The set named by `list`: sensor names separated by commas (`ln_accel,gyro`), or a hex
    /// bitmask of 6 digits (`E03000`). Names the first unknown one.
    pub fn parse(list: &str) -> Result<SensorSet, ShimmerError> {
        let list = list.trim();
        if list.len() == 6 && list.bytes().all(|b| b.is_ascii_hexdigit()) {
            let v = u32::from_str_radix(list, 16).map_err(|_| unknown(list))?;
            return Ok(SensorSet([(v >> 16) as u8, (v >> 8) as u8, v as u8]));
        }
        let mut set = SensorSet::default();
        for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            let s = SENSORS[..SENSOR_NAMES.len()]
                .iter()
                .find(|s| s.name.eq_ignore_ascii_case(name))
                .ok_or_else(|| unknown(name))?;
            set.0[s.byte] |= s.bit;
        }
        Ok(set)
    }

    /// Whether the sensor named `name` is in the set (false for an unknown name).
    pub fn has(self, name: &str) -> bool {
        SENSORS
            .iter()
            .any(|s| s.name == name && self.0[s.byte] & s.bit != 0)
    }

    /// The set's sensor names, in bitmask order.
    pub fn names(self) -> Vec<&'static str> {
        SENSORS
            .iter()
            .filter(|s| self.0[s.byte] & s.bit != 0)
            .map(|s| s.name)
            .collect()
    }

    /// The channel ids of the set in the order the firmware packs them, on a board with
    /// magnetometer `chip`: the MCU's ADC channels, then the I²C sensors, then the ExG chips.
    pub fn channel_ids(self, chip: MagChip) -> ([u8; MAX_CHANNELS], usize) {
        let mut ids = [0u8; MAX_CHANNELS];
        let mut n = 0;
        let mut push = |list: &[u8]| {
            for &id in list {
                ids[n] = id;
                n += 1;
            }
        };
        let strain = self.has("strain");
        let mag = chip.mag_order().map(|c| c.id());
        let order: [(&str, &[u8]); 22] = [
            ("ln_accel", &[0x00, 0x01, 0x02]),
            ("vbatt", &[0x03]),
            ("ext_a7", &[0x0D]),
            ("ext_a6", &[0x0E]),
            ("ext_a15", &[0x0F]),
            ("int_a12", &[0x11]),
            ("strain", &[0x27, 0x28]),
            ("int_a13", if strain { &[] } else { &[0x12] }),
            ("int_a14", if strain { &[] } else { &[0x13] }),
            ("gsr", &[0x1C]),
            ("int_a1", &[0x10]),
            ("gyro", &[0x0A, 0x0B, 0x0C]),
            ("wr_accel", &[0x04, 0x05, 0x06]),
            ("mag", &mag),
            ("mpu_accel", &[0x14, 0x15, 0x16]),
            ("mpu_mag", &[0x17, 0x18, 0x19]),
            ("bmp", &[0x1A, 0x1B]),
            ("exg1_24bit", &[0x1D, 0x1E, 0x1F]),
            ("exg1_16bit", &[0x1D, 0x23, 0x24]),
            ("exg2_24bit", &[0x20, 0x21, 0x22]),
            ("exg2_16bit", &[0x20, 0x25, 0x26]),
            ("mpu_temp", &[]),
        ];
        let mut exg_status = [false; 2];
        for (name, list) in order {
            if !self.has(name) {
                continue;
            }
            // A chip's status byte goes once, even if both its resolutions are set.
            let chip_of = match list.first() {
                Some(0x1D) => Some(0),
                Some(0x20) => Some(1),
                _ => None,
            };
            match chip_of {
                Some(c) if exg_status[c] => push(&list[1..]),
                Some(c) => {
                    exg_status[c] = true;
                    push(list);
                }
                None => push(list),
            }
        }
        (ids, n)
    }

    /// The packet layout of the set on a board with magnetometer `chip`.
    pub fn layout(self, chip: MagChip) -> Layout {
        let (ids, n) = self.channel_ids(chip);
        Layout::new(&ids[..n], chip).expect("a sensor set's ids are the table's, each once")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_recordings_sensor_set_packs_as_the_firmware_does() {
        // triaxcal_sample.bin: LN accel, gyro, mag, VBATT, WR accel = E0 30 00; 29-byte samples.
        let set = SensorSet([0xE0, 0x30, 0x00]);
        let (ids, n) = set.channel_ids(MagChip::Ahtr);
        assert_eq!(&ids[..n], &[0, 1, 2, 3, 0x0A, 0x0B, 0x0C, 4, 5, 6, 7, 8, 9]);
        assert_eq!(set.layout(MagChip::Ahtr).sample_len(), 29);
        let (ids, n) = set.channel_ids(MagChip::Dlhc);
        assert_eq!(&ids[10..n], &[7, 9, 8]);
    }

    #[test]
    fn names_and_hex_both_name_a_set() {
        assert_eq!(
            SensorSet::parse("ln_accel, gyro,mag,vbatt,wr_accel").unwrap(),
            SensorSet([0xE0, 0x30, 0x00])
        );
        assert_eq!(
            SensorSet::parse("400104").unwrap(),
            SensorSet([0x40, 0x01, 0x04])
        );
        let e = SensorSet::parse("gyro,ecg").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("unknown Shimmer3 sensor \"ecg\" (known: ln_accel, gyro,"),
            "{e}"
        );
        assert_eq!(SensorSet::IMU.names(), ["ln_accel", "gyro", "wr_accel"]);
    }

    #[test]
    fn strain_leaves_a13_and_a14_out() {
        let set = SensorSet::parse("strain,int_a13,int_a14").unwrap();
        let (ids, n) = set.channel_ids(MagChip::Ahtr);
        assert_eq!(&ids[..n], &[0x27, 0x28]);
    }
}
