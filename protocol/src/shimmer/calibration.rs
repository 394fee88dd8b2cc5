//! The 21-byte calibration block of a Shimmer3 inertial sensor, and raw values to units with
//! it: c = (K·A)⁻¹ (u − b).
//!
//! The same block is in the `FF 2D` answer (4 of them: low-noise accelerometer, gyroscope,
//! magnetometer, wide-range accelerometer), in the single-sensor answers, in the calibration
//! dump and in an SD log's header. The offsets b and sensitivities k are big-endian `i16`; the
//! alignment A is nine `i8`, row-major, in hundredths; the gyroscope's sensitivity is in
//! hundredths too. The unit follows from the sensitivity: LSB per m/s² for the accelerometers,
//! per deg/s for the gyroscope, per gauss for the magnetometer.

use super::error::ShimmerError;
use nalgebra::{Matrix3, Vector3};

/// Bytes of one block.
pub const BLOCK_LEN: usize = 21;

/// Which inertial sensor a block calibrates; it decides the sensitivity's scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sensor {
    /// The low-noise accelerometer (m/s²).
    LnAccel,
    /// The wide-range accelerometer (m/s²).
    WrAccel,
    /// The gyroscope (deg/s); its sensitivity is stored ×100.
    Gyro,
    /// The magnetometer (local flux, gauss).
    Mag,
}

impl Sensor {
    /// The name errors and CSV headers use.
    pub fn name(self) -> &'static str {
        match self {
            Sensor::LnAccel => "low-noise accelerometer",
            Sensor::WrAccel => "wide-range accelerometer",
            Sensor::Gyro => "gyroscope",
            Sensor::Mag => "magnetometer",
        }
    }

    /// The unit of a calibrated value, as Consensys writes it.
    pub fn unit(self) -> &'static str {
        match self {
            Sensor::LnAccel | Sensor::WrAccel => "m/(s^2)",
            Sensor::Gyro => "deg/s",
            Sensor::Mag => "local_flux",
        }
    }

    fn sensitivity_scale(self) -> f64 {
        match self {
            Sensor::Gyro => 0.01,
            _ => 1.0,
        }
    }
}

/// One calibration block as stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Block {
    /// Offset b, raw units.
    pub offset: [i16; 3],
    /// Sensitivity k (hundredths for the gyroscope).
    pub sensitivity: [i16; 3],
    /// Alignment A, row-major, hundredths.
    pub alignment: [i8; 9],
}

impl Block {
    /// The block in `bytes` (at least 21).
    pub fn parse(bytes: &[u8]) -> Result<Block, ShimmerError> {
        let b = bytes.get(..BLOCK_LEN).ok_or(ShimmerError::Short {
            what: "calibration block",
            needed: BLOCK_LEN,
            got: bytes.len(),
        })?;
        let be = |i: usize| i16::from_be_bytes([b[i], b[i + 1]]);
        Ok(Block {
            offset: [be(0), be(2), be(4)],
            sensitivity: [be(6), be(8), be(10)],
            alignment: core::array::from_fn(|i| b[12 + i] as i8),
        })
    }

    /// The block's 21 bytes.
    pub fn emit(&self) -> [u8; BLOCK_LEN] {
        let mut out = [0u8; BLOCK_LEN];
        for i in 0..3 {
            out[2 * i..2 * i + 2].copy_from_slice(&self.offset[i].to_be_bytes());
            out[6 + 2 * i..8 + 2 * i].copy_from_slice(&self.sensitivity[i].to_be_bytes());
        }
        for (o, a) in out[12..].iter_mut().zip(self.alignment) {
            *o = a as u8;
        }
        out
    }

    /// The firmware's default block for `sensor` at range index `range` (the cfg bits: the
    /// accelerometer's ±2/4/8/16 g, the gyroscope's 250/500/1000/2000 deg/s, the
    /// magnetometer's gain 1..7), used by a device that holds no calibration of its own.
    pub fn firmware_default(sensor: Sensor, range: u8) -> Block {
        const LN_GYRO: [i8; 9] = [0, -100, 0, -100, 0, 0, 0, 0, -100];
        const WR_MAG: [i8; 9] = [-100, 0, 0, 0, 100, 0, 0, 0, -100];
        let r = usize::from(range);
        let (offset, sensitivity, alignment) = match sensor {
            Sensor::LnAccel => (2047, [83; 3], LN_GYRO),
            Sensor::Gyro => (0, [[13100, 6550, 3280, 1640][r.min(3)]; 3], LN_GYRO),
            Sensor::WrAccel => (0, [[1631, 815, 408, 135][r.min(3)]; 3], WR_MAG),
            Sensor::Mag => {
                const GAINS: [[i16; 3]; 7] = [
                    [1100, 1100, 980],
                    [855, 855, 760],
                    [670, 670, 600],
                    [450, 450, 400],
                    [400, 400, 355],
                    [330, 330, 295],
                    [230, 230, 205],
                ];
                (0, GAINS[r.saturating_sub(1).min(6)], WR_MAG)
            }
        };
        Block {
            offset: [offset; 3],
            sensitivity,
            alignment,
        }
    }
}

/// A block made ready to apply: b, K·A and (K·A)⁻¹.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    offset: Vector3<f64>,
    forward: Matrix3<f64>,
    inverse: Matrix3<f64>,
}

impl Calibration {
    /// `block` for `sensor`; refuses a block whose K·A cannot be inverted (an all-zero
    /// alignment, say), naming the sensor.
    pub fn new(sensor: Sensor, block: &Block) -> Result<Calibration, ShimmerError> {
        let scale = sensor.sensitivity_scale();
        let k = Matrix3::from_diagonal(&Vector3::from_fn(|i, _| {
            f64::from(block.sensitivity[i]) * scale
        }));
        let a = Matrix3::from_fn(|r, c| f64::from(block.alignment[3 * r + c]) / 100.0);
        let singular = || ShimmerError::SingularCalibration {
            sensor: sensor.name(),
            sensitivity: block.sensitivity,
            alignment: block.alignment,
        };
        let forward = k * a;
        let inverse = forward.try_inverse().ok_or_else(singular)?;
        if !inverse.iter().all(|v| v.is_finite()) {
            return Err(singular());
        }
        Ok(Calibration {
            offset: Vector3::from_fn(|i, _| f64::from(block.offset[i])),
            forward,
            inverse,
        })
    }

    /// Raw `u` (x, y, z) in the sensor's unit.
    pub fn apply(&self, u: [f64; 3]) -> [f64; 3] {
        let c = self.inverse * (Vector3::from(u) - self.offset);
        [c.x, c.y, c.z]
    }

    /// The raw reading that calibrates to `c`: u = K·A·c + b (the fake device's side of
    /// [`Calibration::apply`]; the caller rounds it to the register's integer).
    pub fn raw(&self, c: [f64; 3]) -> [f64; 3] {
        let u = self.forward * Vector3::from(c) + self.offset;
        [u.x, u.y, u.z]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// triaxcal_sample.bin's low-noise accelerometer block, and its first sample's reading.
    #[test]
    fn a_recordings_block_calibrates_as_the_vendor_software_did() {
        let block = Block {
            offset: [2045, 2071, 2033],
            sensitivity: [83, 83, 83],
            alignment: [0, 100, 0, 100, 0, 2, 2, -1, -100],
        };
        let bytes = block.emit();
        assert_eq!(Block::parse(&bytes).unwrap(), block);
        let cal = Calibration::new(Sensor::LnAccel, &block).unwrap();
        let c = cal.apply([1953.0, 1925.0, 1904.0]);
        // Consensys' first row of triaxcal_calibrated.csv.gz.
        let expected = [-1.7896263181474399, -1.108433734939759, 1.5295086784563283];
        for (got, want) in c.iter().zip(expected) {
            assert!((got - want).abs() <= 1e-12 * want.abs(), "{got} vs {want}");
        }
        let u = cal.raw(c);
        assert!((u[2] - 1904.0).abs() < 1e-9);
    }

    #[test]
    fn a_singular_block_is_refused_by_sensor() {
        let block = Block {
            sensitivity: [6550; 3],
            ..Block::default()
        };
        let e = Calibration::new(Sensor::Gyro, &block).unwrap_err();
        assert!(e.to_string().starts_with("gyroscope calibration"), "{e}");
        assert!(matches!(
            Block::parse(&[0; 20]),
            Err(ShimmerError::Short { got: 20, .. })
        ));
    }

    #[test]
    fn firmware_defaults_invert() {
        for sensor in [Sensor::LnAccel, Sensor::WrAccel, Sensor::Gyro, Sensor::Mag] {
            for range in 0..8 {
                let block = Block::firmware_default(sensor, range);
                assert!(
                    Calibration::new(sensor, &block).is_ok(),
                    "{sensor:?} {range}"
                );
            }
        }
        let gyro = Block::firmware_default(Sensor::Gyro, 1);
        let cal = Calibration::new(Sensor::Gyro, &gyro).unwrap();
        // 65.5 LSB per deg/s, axes swapped and negated as the default alignment says.
        let c = cal.apply([655.0, 0.0, 0.0]);
        assert!(c[0].abs() < 1e-12 && (c[1] + 10.0).abs() < 1e-12 && c[2].abs() < 1e-12);
    }
}
