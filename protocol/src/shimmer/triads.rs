//! A layout's inertial sensors with their calibrations: raw rows to m/s², deg/s and local
//! flux, and the motion a movement detector takes (acceleration and angular velocity).
//!
//! Built once per layout (the only allocation); applying it to a row allocates nothing, so
//! the live reader uses it on every packet as the SD-log reader does on every sample.

use super::calibration::{Block, Calibration, Sensor};
use super::channel::ChannelId;
use super::error::ShimmerError;
use super::layout::Layout;

/// The triaxial sensors and their channel ids (x, y, z), in the order calibrated values go.
pub const TRIADS: [(Sensor, [ChannelId; 3]); 4] = [
    (
        Sensor::LnAccel,
        [
            ChannelId::LN_ACCEL_X,
            ChannelId::LN_ACCEL_Y,
            ChannelId::LN_ACCEL_Z,
        ],
    ),
    (
        Sensor::WrAccel,
        [
            ChannelId::WR_ACCEL_X,
            ChannelId::WR_ACCEL_Y,
            ChannelId::WR_ACCEL_Z,
        ],
    ),
    (
        Sensor::Gyro,
        [ChannelId::GYRO_X, ChannelId::GYRO_Y, ChannelId::GYRO_Z],
    ),
    (
        Sensor::Mag,
        [ChannelId::MAG_X, ChannelId::MAG_Y, ChannelId::MAG_Z],
    ),
];

/// One calibrated sensor of a layout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triad {
    /// The sensor.
    pub sensor: Sensor,
    /// Its calibration.
    pub calibration: Calibration,
    /// Where its x, y, z are in a row.
    pub at: [usize; 3],
}

impl Triad {
    /// The sensor's calibrated reading in `row`.
    pub fn apply(&self, row: &[i32]) -> [f64; 3] {
        let u = self.at.map(|p| row.get(p).map_or(0.0, |&v| f64::from(v)));
        self.calibration.apply(u)
    }
}

/// The calibrated sensors of a layout (by default none).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Triads {
    triads: Vec<Triad>,
    accel: Option<usize>,
    gyro: Option<usize>,
}

impl Triads {
    /// Every sensor of `layout` whose three axes it holds, calibrated by `block(sensor)`.
    /// Refuses a block that cannot be inverted, naming the sensor.
    pub fn new(layout: &Layout, block: impl Fn(Sensor) -> Block) -> Result<Triads, ShimmerError> {
        let mut triads = Vec::new();
        for (sensor, ids) in TRIADS {
            let [Some(x), Some(y), Some(z)] = ids.map(|c| layout.position(c)) else {
                continue;
            };
            triads.push(Triad {
                sensor,
                calibration: Calibration::new(sensor, &block(sensor))?,
                at: [x, y, z],
            });
        }
        let find = |s: Sensor| triads.iter().position(|t| t.sensor == s);
        // The wide-range accelerometer first: a kick saturates the low-noise one's ±2 g.
        let accel = find(Sensor::WrAccel).or_else(|| find(Sensor::LnAccel));
        let gyro = find(Sensor::Gyro);
        Ok(Triads {
            triads,
            accel,
            gyro,
        })
    }

    /// The calibrated sensors, in [`TRIADS`] order.
    pub fn all(&self) -> &[Triad] {
        &self.triads
    }

    /// The accelerometer the motion is read from: the wide-range one if the layout has it,
    /// else the low-noise one.
    pub fn accel(&self) -> Option<&Triad> {
        self.accel.map(|i| &self.triads[i])
    }

    /// The gyroscope, if the layout has it.
    pub fn gyro(&self) -> Option<&Triad> {
        self.gyro.map(|i| &self.triads[i])
    }

    /// The motion in `row`: acceleration (m/s², gravity included) and angular velocity
    /// (deg/s; zero without a gyroscope). `None` without an accelerometer.
    pub fn motion(&self, row: &[i32]) -> Option<([f64; 3], [f64; 3])> {
        let accel = self.accel()?.apply(row);
        let gyro = self.gyro().map_or([0.0; 3], |g| g.apply(row));
        Some((accel, gyro))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shimmer::{MagChip, SensorSet};

    #[test]
    fn the_wide_range_accelerometer_is_preferred_and_the_gyro_is_optional() {
        let defaults = |s| Block::firmware_default(s, 0);
        let both = SensorSet::parse("ln_accel,wr_accel,gyro")
            .unwrap()
            .layout(MagChip::Ahtr);
        let t = Triads::new(&both, defaults).unwrap();
        assert_eq!(t.accel().unwrap().sensor, Sensor::WrAccel);
        assert_eq!(t.all().len(), 3);
        let ln = SensorSet::parse("ln_accel").unwrap().layout(MagChip::Ahtr);
        let t = Triads::new(&ln, defaults).unwrap();
        assert_eq!(t.accel().unwrap().sensor, Sensor::LnAccel);
        let (a, g) = t.motion(&[2047, 2047, 2047 + 83]).unwrap();
        assert!((a[2] + 1.0).abs() < 1e-12 && g == [0.0; 3], "{a:?}");
        let none = SensorSet::parse("vbatt").unwrap().layout(MagChip::Ahtr);
        assert!(Triads::new(&none, defaults).unwrap().motion(&[0]).is_none());
    }
}
