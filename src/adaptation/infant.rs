//! Simulated infants at the level of acceleration peaks: what the agent trains against before
//! a real infant ever sits in front of the robot.
//!
//! Per 40 s segment an infant makes a Poisson number of movements at its rate, with peaks
//! drawn from its fitted peak distribution; an [`Engagement`] model changes the rate from what
//! the last segment was like. Segments are tallied by the same code as a live session
//! ([`SegmentTally`]), so Eq. 1 and Eq. 3 mean the same in simulation and in the lab.

use crate::pipeline::{SegmentRecord, SegmentTally};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson};

/// How an infant's engagement responds to the segments it lives through.
///
/// The model sees each closed segment and answers with a factor on the infant's base
/// movement rate for the next one. Models with memory keep it in `self`; [`Engagement::reset`]
/// starts a new session. A learning infant, whose kicks grow when harder kicks are rewarded,
/// also scales its peaks through [`Engagement::peak_factor`].
pub trait Engagement {
    /// Rate factor for the next segment, after `last`.
    fn rate_factor(&mut self, last: &SegmentRecord) -> f64;
    /// Factor on the peaks of the next segment (1 for infants that do not learn).
    fn peak_factor(&self) -> f64 {
        1.0
    }
    /// Forgets everything: a new session.
    fn reset(&mut self);
}

impl<E: Engagement + ?Sized> Engagement for Box<E> {
    fn rate_factor(&mut self, last: &SegmentRecord) -> f64 {
        (**self).rate_factor(last)
    }
    fn peak_factor(&self) -> f64 {
        (**self).peak_factor()
    }
    fn reset(&mut self) {
        (**self).reset()
    }
}

/// Engagement that never changes.
#[derive(Debug, Clone, Copy, Default)]
pub struct Steady;

impl Engagement for Steady {
    fn rate_factor(&mut self, _: &SegmentRecord) -> f64 {
        1.0
    }
    fn reset(&mut self) {}
}

/// The rate drops when the threshold is rarely exceeded: when fewer than `min_success` of a
/// segment's movements beat θ, the next segment runs at `low_factor` of the base rate.
#[derive(Debug, Clone, Copy)]
pub struct RarelyRewarded {
    /// Share of successful movements below which the infant loses interest.
    pub min_success: f64,
    /// Rate factor after such a segment.
    pub low_factor: f64,
}

impl Engagement for RarelyRewarded {
    fn rate_factor(&mut self, last: &SegmentRecord) -> f64 {
        if success_share(last) < self.min_success {
            self.low_factor
        } else {
            1.0
        }
    }
    fn reset(&mut self) {}
}

/// Frustration that builds over segments: each segment adds `build · (1 − success share)`
/// and removes `relief · success share`; the rate factor is `1 − frustration`, never below
/// `floor`.
#[derive(Debug, Clone, Copy)]
pub struct Frustration {
    /// Frustration added by a segment without success.
    pub build: f64,
    /// Frustration removed by a segment of all successes.
    pub relief: f64,
    /// Lowest rate factor.
    pub floor: f64,
    level: f64,
}

impl Frustration {
    /// A frustration model starting calm.
    pub fn new(build: f64, relief: f64, floor: f64) -> Frustration {
        Frustration {
            build,
            relief,
            floor,
            level: 0.0,
        }
    }
}

impl Engagement for Frustration {
    fn rate_factor(&mut self, last: &SegmentRecord) -> f64 {
        let share = success_share(last);
        self.level =
            (self.level + self.build * (1.0 - share) - self.relief * share).clamp(0.0, 1.0);
        (1.0 - self.level).max(self.floor)
    }
    fn reset(&mut self) {
        self.level = 0.0;
    }
}

/// Share of a segment's movements above θ; a segment without movements had no success.
fn success_share(record: &SegmentRecord) -> f64 {
    if record.count_hits == 0 {
        0.0
    } else {
        f64::from(record.count_succ_hits) / f64::from(record.count_hits)
    }
}

/// A simulated infant.
#[derive(Debug, Clone)]
pub struct SimulatedInfant<P, E> {
    movements_per_segment: f64,
    peaks: P,
    engagement: E,
    rate_factor: f64,
    /// The movement-count distribution for the current rate, rebuilt only when it changes.
    count: Option<(f64, Poisson<f64>)>,
    rng: ChaCha8Rng,
    segment_us: u64,
    index: u32,
}

impl<P: Distribution<f64>, E: Engagement> SimulatedInfant<P, E> {
    /// An infant making `movements_per_segment` movements per segment on average, with peaks
    /// from `peaks`, engagement `engagement`, and its own random stream seeded by `seed`.
    pub fn new(movements_per_segment: f64, peaks: P, engagement: E, seed: u64) -> Self {
        SimulatedInfant {
            movements_per_segment: movements_per_segment.max(0.0),
            peaks,
            engagement,
            rate_factor: 1.0,
            count: None,
            rng: ChaCha8Rng::seed_from_u64(seed),
            segment_us: 40_000_000,
            index: 0,
        }
    }

    /// Starts a new session: engagement calm, segment numbers from 0. The random stream goes
    /// on, so sessions differ.
    pub fn reset(&mut self) {
        self.engagement.reset();
        self.rate_factor = 1.0;
        self.index = 0;
    }

    /// Lives one segment at threshold `threshold` and returns its record.
    pub fn segment(&mut self, threshold: f32) -> SegmentRecord {
        let mean = self.movements_per_segment * self.rate_factor;
        if self.count.is_none_or(|(m, _)| m != mean) {
            self.count = Poisson::new(mean).ok().map(|p| (mean, p));
        }
        let count = self
            .count
            .map_or(0, |(_, p)| p.sample(&mut self.rng) as u64);
        let scale = self.engagement.peak_factor();
        let mut tally = SegmentTally::new(threshold);
        for _ in 0..count {
            tally.add((self.peaks.sample(&mut self.rng) * scale) as f32);
        }
        let start = u64::from(self.index) * self.segment_us;
        let record = tally.close(self.index, start, start + self.segment_us);
        self.index += 1;
        self.rate_factor = self.engagement.rate_factor(&record);
        record
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::Uniform;

    fn peaks() -> Uniform<f64> {
        Uniform::new(3.0, 13.0).expect("valid range")
    }

    #[test]
    fn the_same_seed_lives_the_same_segments() {
        let run = |seed| {
            let mut infant = SimulatedInfant::new(8.0, peaks(), Steady, seed);
            (0..20).map(|_| infant.segment(6.0)).collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }

    #[test]
    fn the_movement_rate_is_the_profiles_on_average() {
        let mut infant = SimulatedInfant::new(8.0, peaks(), Steady, 1);
        let n = 2000;
        let hits: u32 = (0..n).map(|_| infant.segment(6.0).count_hits).sum();
        let mean = f64::from(hits) / f64::from(n);
        assert!((mean - 8.0).abs() < 0.3, "{mean}");
    }

    #[test]
    fn a_rarely_rewarded_infant_moves_less_at_a_high_threshold() {
        let model = RarelyRewarded {
            min_success: 0.2,
            low_factor: 0.1,
        };
        let mean_hits = |theta: f32| {
            let mut infant = SimulatedInfant::new(8.0, peaks(), model, 2);
            let hits: u32 = (0..500).map(|_| infant.segment(theta).count_hits).sum();
            f64::from(hits) / 500.0
        };
        assert!(mean_hits(12.5) < 0.5 * mean_hits(4.0));
    }

    #[test]
    fn frustration_builds_over_segments_and_a_reset_calms_it() {
        let mut f = Frustration::new(0.2, 0.3, 0.1);
        let failing = SegmentTally::new(100.0).close(0, 0, 1);
        let factors: Vec<f64> = (0..6).map(|_| f.rate_factor(&failing)).collect();
        assert!(factors.windows(2).all(|w| w[1] <= w[0]));
        assert!((factors[5] - 0.1).abs() < 1e-12, "{factors:?}");
        f.reset();
        assert!((f.rate_factor(&failing) - 0.8).abs() < 1e-12);
    }
}
