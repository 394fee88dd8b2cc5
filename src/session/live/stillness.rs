//! When the processing thread may sleep through arriving samples: while the legs are still.
//!
//! Woken for every read (128 a second with four sensors at 128 Hz), the processing thread
//! cost as much CPU as the reader, and a real-time session more than 1 % of a core on the
//! project's 2-CPU machine (BENCHMARKS.md, issue 19). Yet a still leg asks nothing of it
//! quickly: no movement can begin, so no reward can be due. So once no sample of any sensor
//! has risen above the *wake floor* (half the detector's floor, on the raw |a| − g, which a
//! rising kick passes before its low-passed signal reaches the detector's floor) for
//! [`STILL_AFTER_US`] of sensor time, the reader, which sees every sample first, says the
//! processing thread may be quiet ([`Wake::set_quiet`]): it then takes the samples at its
//! idle timeout (50 ms), and the reader wakes it at once for a read with a sample above the
//! wake floor, after which it is woken for every read again. The robot thread wakes it for a kick's
//! end, and the experimenter's commands do too, so neither waits.

use crate::pipeline::ImuSample;
use contingency_drivers::wake::Wake;
use contingency_model::STANDARD_GRAVITY;

/// Sensor time without a sample above the wake floor after which the legs count as still.
pub const STILL_AFTER_US: u64 = 1_000_000;

/// The wake floor's share of the detector's floor.
const WAKE_FLOOR_SHARE: f32 = 0.5;

/// Whether a sample could be part of a movement: |a| − g above `floor_mps2` (squares
/// compared: no square root per sample).
#[derive(Debug, Clone, Copy)]
pub struct WakeFloor {
    /// (g + floor)², m²/s⁴.
    above_sq: f32,
    /// (g − floor)², m²/s⁴ (a fall below g by as much counts too), 0 if the floor exceeds g.
    below_sq: f32,
}

impl WakeFloor {
    /// The wake floor for a detector whose floor is `detector_floor_mps2`.
    pub fn for_detector(detector_floor_mps2: f32) -> WakeFloor {
        let floor = detector_floor_mps2 * WAKE_FLOOR_SHARE;
        let below = (STANDARD_GRAVITY - floor).max(0.0);
        WakeFloor {
            above_sq: (STANDARD_GRAVITY + floor).powi(2),
            below_sq: below * below,
        }
    }

    /// Whether `sample` rises above the floor.
    #[inline]
    pub fn moving(&self, sample: &ImuSample) -> bool {
        let [x, y, z] = sample.accel;
        let sq = x * x + y * y + z * z;
        sq > self.above_sq || sq < self.below_sq
    }
}

/// The reader's view, as it hands samples on: when a sample last rose above the wake floor.
#[derive(Debug)]
pub struct Stillness {
    floor: WakeFloor,
    last_moving_us: Option<u64>,
    last_us: u64,
}

impl Stillness {
    /// Nothing seen yet: not still (the first samples are followed closely).
    pub fn new(floor: WakeFloor) -> Stillness {
        Stillness {
            floor,
            last_moving_us: None,
            last_us: 0,
        }
    }

    /// Takes in a sample handed on; whether it rises above the wake floor.
    #[inline]
    pub fn note(&mut self, sample: &ImuSample) -> bool {
        self.last_us = self.last_us.max(sample.t_us);
        let moving = self.floor.moving(sample);
        if moving || self.last_moving_us.is_none() {
            self.last_moving_us = Some(sample.t_us);
        }
        moving
    }

    /// Tells `wake` whether the legs are still now (after the samples of a read).
    pub fn tell(&self, wake: &Wake) {
        let still = self
            .last_moving_us
            .is_some_and(|t| self.last_us.saturating_sub(t) >= STILL_AFTER_US);
        wake.set_quiet(still);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_us: u64, lift: f32) -> ImuSample {
        ImuSample {
            sensor_id: 1,
            counter: 0,
            t_us,
            accel: [0.0, 0.0, STANDARD_GRAVITY + lift],
            gyro: [0.0; 3],
        }
    }

    #[test]
    fn the_legs_are_still_a_second_after_the_last_sample_above_half_the_floor() {
        let wake = Wake::new().unwrap();
        let floor = WakeFloor::for_detector(3.0);
        assert!(!floor.moving(&sample(0, 1.4)));
        assert!(floor.moving(&sample(0, 1.6)));
        assert!(floor.moving(&sample(0, -1.6)));
        let mut stillness = Stillness::new(floor);
        stillness.note(&sample(0, 0.0));
        stillness.tell(&wake);
        assert!(!wake.quiet());
        stillness.note(&sample(999_999, 0.0));
        stillness.tell(&wake);
        assert!(!wake.quiet());
        stillness.note(&sample(1_000_000, 0.0));
        stillness.tell(&wake);
        assert!(wake.quiet());
        assert!(stillness.note(&sample(1_000_008, 5.0)));
        stillness.tell(&wake);
        assert!(!wake.quiet());
    }
}
