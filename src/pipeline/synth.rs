//! Synthetic leg movements with known answers, for tests, benchmarks and demonstrations.
//!
//! A kick is a half-sine bump of the acceleration magnitude above gravity, applied along the
//! sensor's gravity direction, so the movement signal |a| − g of the noise-free samples is the
//! bump itself and each kick's true peak is known exactly.

use super::sample::ImuSample;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// One synthetic kick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kick {
    /// Onset, µs of sensor time.
    pub start_us: u64,
    /// Duration of the bump, µs (infant kicks last about 0.23 to 0.33 s).
    pub duration_us: u64,
    /// Height of the bump above gravity, m/s².
    pub peak_mps2: f32,
}

impl Kick {
    /// The bump's height at `t_us` (0 outside the kick).
    pub fn signal_at(&self, t_us: u64) -> f32 {
        if t_us < self.start_us || t_us > self.start_us + self.duration_us {
            return 0.0;
        }
        let phase = (t_us - self.start_us) as f64 / self.duration_us as f64;
        (f64::from(self.peak_mps2) * (std::f64::consts::PI * phase).sin()) as f32
    }
}

/// One sensor on a leg: gravity in a fixed orientation, white noise on every axis, and kicks.
#[derive(Debug, Clone)]
pub struct SyntheticLeg {
    sensor_id: u16,
    rate_hz: u32,
    t0_us: u64,
    gravity: Vector3<f32>,
    noise: Option<Normal<f32>>,
    rng: ChaCha8Rng,
    kicks: Vec<Kick>,
}

impl SyntheticLeg {
    /// A leg whose gravity points along `gravity_dir` (any non-zero vector), with noise of
    /// standard deviation `noise_sd` m/s² per axis, seeded by `seed`.
    pub fn new(
        sensor_id: u16,
        rate_hz: u32,
        gravity_dir: [f32; 3],
        noise_sd: f32,
        seed: u64,
    ) -> SyntheticLeg {
        let dir = Vector3::from(gravity_dir);
        let dir = if dir.norm() > 0.0 {
            dir.normalize()
        } else {
            Vector3::z()
        };
        SyntheticLeg {
            sensor_id,
            rate_hz: rate_hz.max(1),
            t0_us: 0,
            gravity: dir * contingency_model::STANDARD_GRAVITY,
            noise: Normal::new(0.0, noise_sd).ok().filter(|_| noise_sd > 0.0),
            rng: ChaCha8Rng::seed_from_u64(seed),
            kicks: Vec::new(),
        }
    }

    /// Adds a kick; kicks may be given in any order but should not overlap.
    pub fn kick(&mut self, kick: Kick) -> &mut SyntheticLeg {
        self.kicks.push(kick);
        self.kicks.sort_by_key(|k| k.start_us);
        self
    }

    /// The kicks, in time order.
    pub fn kicks(&self) -> &[Kick] {
        &self.kicks
    }

    /// Sensor time of record `counter`, µs.
    pub fn time_of(&self, counter: u32) -> u64 {
        self.t0_us + u64::from(counter) * 1_000_000 / u64::from(self.rate_hz)
    }

    /// The largest noise-free signal of `kick` over the sample times: the peak a perfect
    /// detector reports.
    pub fn sampled_peak(&self, kick: &Kick) -> f32 {
        let first = (kick.start_us * u64::from(self.rate_hz)).div_ceil(1_000_000);
        (first..)
            .map(|c| self.time_of(c as u32))
            .take_while(|t| *t <= kick.start_us + kick.duration_us)
            .map(|t| kick.signal_at(t))
            .fold(0.0, f32::max)
    }

    /// Record `counter`.
    pub fn sample(&mut self, counter: u32) -> ImuSample {
        let t_us = self.time_of(counter);
        // Kicks are sorted and short: look at the last one that started.
        let idx = self.kicks.partition_point(|k| k.start_us <= t_us);
        let (bump, rising) = idx
            .checked_sub(1)
            .map(|i| self.kicks[i])
            .map_or((0.0, 0.0), |k| {
                let s = k.signal_at(t_us);
                let slope = k.signal_at(t_us + 1000) - s;
                (s, slope)
            });
        let dir = self.gravity.normalize();
        let mut accel = dir * (contingency_model::STANDARD_GRAVITY + bump);
        if let Some(noise) = &self.noise {
            for x in accel.iter_mut() {
                *x += noise.sample(&mut self.rng);
            }
        }
        // A kick turns the shank: angular velocity follows the bump's slope.
        let gyro = dir.cross(&Vector3::x()) * (rising * 2.0);
        ImuSample {
            sensor_id: self.sensor_id,
            counter,
            t_us,
            accel: accel.into(),
            gyro: gyro.into(),
        }
    }
}

/// `sensors` legs (ids 0, 1, ...) at 128 Hz for `seconds`, each kicking every 1.5 s with peaks
/// cycling from 4 to 28 m/s², their samples interleaved as an access point sends them: the
/// standard load of the pipeline's benchmark and allocation test.
pub fn kicking_session(sensors: u16, seconds: u32) -> Vec<ImuSample> {
    const RATE: u32 = 128;
    let mut legs: Vec<SyntheticLeg> = (0..sensors)
        .map(|id| SyntheticLeg::new(id, RATE, [0.2, 0.3, 0.9], 0.05, u64::from(id)))
        .collect();
    let kicks = u64::from(seconds) * 2 / 3;
    for (n, leg) in legs.iter_mut().enumerate() {
        for i in 0..kicks {
            leg.kick(Kick {
                start_us: 500_000 + i * 1_500_000 + n as u64 * 100_000,
                duration_us: 280_000,
                peak_mps2: 4.0 + (i % 9) as f32 * 3.0,
            });
        }
    }
    let mut samples = Vec::with_capacity((seconds * RATE) as usize * legs.len());
    for counter in 0..seconds * RATE {
        samples.extend(legs.iter_mut().map(|leg| leg.sample(counter)));
    }
    samples
}
