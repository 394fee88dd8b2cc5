//! The movement signal: acceleration magnitude minus gravity, optionally low-pass filtered.

use contingency_model::STANDARD_GRAVITY;
use nalgebra::Vector3;

/// How samples become the movement signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalConfig {
    /// Gravity subtracted from the magnitude, m/s².
    pub gravity_mps2: f32,
    /// Cut-off of a second-order Butterworth low-pass on each accelerometer axis, Hz; `None`
    /// leaves the axes as they come. The earlier study filtered its axes; our default does not,
    /// so peaks are those of the raw data.
    pub lowpass_hz: Option<f32>,
}

impl Default for SignalConfig {
    fn default() -> SignalConfig {
        SignalConfig {
            gravity_mps2: STANDARD_GRAVITY,
            lowpass_hz: None,
        }
    }
}

/// Turns one sensor's samples into its movement signal. Keeps the filter state of that sensor.
#[derive(Debug, Clone)]
pub struct SignalFilter {
    gravity: f32,
    lowpass: Option<[Biquad; 3]>,
    primed: bool,
}

impl SignalFilter {
    /// A filter for samples arriving at `rate_hz`. A cut-off at or above the Nyquist
    /// frequency, or not positive, is no filter at all.
    pub fn new(config: &SignalConfig, rate_hz: f32) -> SignalFilter {
        let lowpass = config
            .lowpass_hz
            .filter(|fc| *fc > 0.0 && *fc < rate_hz / 2.0)
            .map(|fc| [Biquad::butterworth_lowpass(fc, rate_hz); 3]);
        SignalFilter {
            gravity: config.gravity_mps2,
            lowpass,
            primed: false,
        }
    }

    /// The movement signal of one sample: |a| − g, m/s² (negative when |a| < g).
    #[inline]
    pub fn accel_signal(&mut self, accel: [f32; 3]) -> f32 {
        let mut a = Vector3::from(accel);
        if let Some(filters) = &mut self.lowpass {
            if !self.primed {
                // Start in the steady state of the first sample, so gravity does not ring in
                // as a false movement.
                for (f, x) in filters.iter_mut().zip(a.iter()) {
                    f.settle(*x);
                }
                self.primed = true;
            }
            for (f, x) in filters.iter_mut().zip(a.iter_mut()) {
                *x = f.step(*x);
            }
        }
        raw_signal(a.into(), self.gravity)
    }

    /// Forgets the filter state, as after a gap in the samples.
    pub fn reset(&mut self) {
        self.primed = false;
    }
}

/// The unfiltered movement signal of `accel`: |a| − `gravity`, m/s². The one computation of
/// it, so that whoever computes it from the same sample gets the same bits.
#[inline]
fn raw_signal(accel: [f32; 3], gravity: f32) -> f32 {
    Vector3::from(accel).norm() - gravity
}

/// The angular-velocity magnitude, rad/s, for movement onset.
#[inline]
pub fn gyro_magnitude(gyro: [f32; 3]) -> f32 {
    Vector3::from(gyro).norm()
}

/// A second-order IIR section (transposed direct form II).
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b: [f32; 3],
    a: [f32; 2],
    z: [f32; 2],
}

impl Biquad {
    /// The bilinear-transform Butterworth low-pass (Q = 1/√2) of the audio-EQ cookbook.
    fn butterworth_lowpass(fc: f32, fs: f32) -> Biquad {
        let w0 = 2.0 * std::f32::consts::PI * fc / fs;
        let alpha = w0.sin() / (2.0 * std::f32::consts::FRAC_1_SQRT_2);
        let cos = w0.cos();
        let a0 = 1.0 + alpha;
        let b1 = (1.0 - cos) / a0;
        Biquad {
            b: [b1 / 2.0, b1, b1 / 2.0],
            a: [-2.0 * cos / a0, (1.0 - alpha) / a0],
            z: [0.0; 2],
        }
    }

    /// Sets the state to the steady state of a constant input `x` (unit DC gain).
    fn settle(&mut self, x: f32) {
        self.z = [x - self.b[0] * x, self.b[2] * x - self.a[1] * x];
    }

    #[inline]
    fn step(&mut self, x: f32) -> f32 {
        let y = self.b[0] * x + self.z[0];
        self.z[0] = self.b[1] * x - self.a[0] * y + self.z[1];
        self.z[1] = self.b[2] * x - self.a[1] * y;
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gravity_alone_gives_no_signal_in_any_orientation() {
        let mut f = SignalFilter::new(&SignalConfig::default(), 128.0);
        for g in [
            [0.0, 0.0, 9.80665],
            [6.934, 6.934, 0.0],
            [-5.662, 5.662, -5.662],
        ] {
            assert!(f.accel_signal(g).abs() < 1e-3, "{g:?}");
        }
    }

    #[test]
    fn the_low_pass_starts_settled_and_passes_dc() {
        let config = SignalConfig {
            lowpass_hz: Some(10.0),
            ..SignalConfig::default()
        };
        let mut f = SignalFilter::new(&config, 128.0);
        for _ in 0..200 {
            assert!(f.accel_signal([0.0, 9.80665, 0.0]).abs() < 1e-3);
        }
    }

    #[test]
    fn the_low_pass_attenuates_fast_noise() {
        let config = SignalConfig {
            lowpass_hz: Some(5.0),
            ..SignalConfig::default()
        };
        let mut f = SignalFilter::new(&config, 128.0);
        let mut worst = 0f32;
        for i in 0..512 {
            // 50 Hz, 2 m/s² on one axis: far above the cut-off.
            let wobble = 2.0 * (2.0 * std::f32::consts::PI * 50.0 * i as f32 / 128.0).sin();
            let s = f.accel_signal([wobble, 0.0, 9.80665]);
            if i > 64 {
                worst = worst.max(s.abs());
            }
        }
        assert!(worst < 0.1, "{worst}");
    }
}
