//! Simulated infants at the level of acceleration peaks: what the agent trains against before
//! a real infant ever sits in front of the robot.
//!
//! An infant moves as a Poisson process at its profile's rate (movements per 40 s segment),
//! with peaks drawn from its fitted peak distribution. An [`Engagement`] model hears the
//! outcome of every movement (did it beat the segment's θ, i.e. did the robot answer?) and
//! answers with the rate and the vigour of what follows, so an infant reacts to the threshold
//! in force within the segment, as a real one does to the robot's kicks. Models may remember
//! across segments (frustration, learning) until [`Engagement::reset`] starts a new session.
//! Segments are tallied by the same code as a live session ([`SegmentTally`]), so Eq. 1 and
//! Eq. 3 mean the same in simulation and in the lab.

use crate::segment::{SegmentRecord, SegmentTally};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp1};

/// The shortest stretch of time a simulated infant is advanced by, s: a model that says it
/// will change sooner is followed to within this.
pub const MIN_STEP_S: f64 = 1e-3;

/// How an infant's engagement responds to the outcomes of its movements.
///
/// Between two movements the infant's rate is constant, so movements form a Poisson process
/// whose rate may change at each movement. A learning infant, whose kicks grow when harder
/// kicks are rewarded, raises [`Engagement::vigor`].
pub trait Engagement {
    /// Factor on the base movement rate from now until the next movement (0: stops moving).
    fn rate_factor(&self) -> f64;
    /// Factor on the next peak's excess over the detection floor (1 for infants that do not
    /// learn).
    fn vigor(&self) -> f64 {
        1.0
    }
    /// A movement happened; `rewarded` when its peak beat θ and the robot answered.
    fn movement(&mut self, rewarded: bool);
    /// How long the model stays as it is if no movement happens, s (infinite for models that
    /// change only at movements). The infant's rate is constant until then.
    fn steady_for_s(&self) -> f64 {
        f64::INFINITY
    }
    /// `seconds` passed without a movement (never more than [`Engagement::steady_for_s`]).
    fn elapsed(&mut self, _seconds: f64) {}
    /// Forgets everything: a new session.
    fn reset(&mut self);
}

impl<E: Engagement + ?Sized> Engagement for Box<E> {
    #[inline]
    fn rate_factor(&self) -> f64 {
        (**self).rate_factor()
    }
    #[inline]
    fn vigor(&self) -> f64 {
        (**self).vigor()
    }
    #[inline]
    fn movement(&mut self, rewarded: bool) {
        (**self).movement(rewarded)
    }
    #[inline]
    fn steady_for_s(&self) -> f64 {
        (**self).steady_for_s()
    }
    #[inline]
    fn elapsed(&mut self, seconds: f64) {
        (**self).elapsed(seconds)
    }
    #[inline]
    fn reset(&mut self) {
        (**self).reset()
    }
}

/// Two models at once: rates and vigours multiply, both hear every movement.
impl<A: Engagement, B: Engagement> Engagement for (A, B) {
    #[inline]
    fn rate_factor(&self) -> f64 {
        self.0.rate_factor() * self.1.rate_factor()
    }
    #[inline]
    fn vigor(&self) -> f64 {
        self.0.vigor() * self.1.vigor()
    }
    #[inline]
    fn movement(&mut self, rewarded: bool) {
        self.0.movement(rewarded);
        self.1.movement(rewarded);
    }
    #[inline]
    fn steady_for_s(&self) -> f64 {
        self.0.steady_for_s().min(self.1.steady_for_s())
    }
    #[inline]
    fn elapsed(&mut self, seconds: f64) {
        self.0.elapsed(seconds);
        self.1.elapsed(seconds);
    }
    #[inline]
    fn reset(&mut self) {
        self.0.reset();
        self.1.reset();
    }
}

/// Engagement that never changes.
#[derive(Debug, Clone, Copy, Default)]
pub struct Steady;

impl Engagement for Steady {
    #[inline]
    fn rate_factor(&self) -> f64 {
        1.0
    }
    #[inline]
    fn movement(&mut self, _: bool) {}
    #[inline]
    fn reset(&mut self) {}
}

/// Gives up when the threshold is rarely exceeded, and tries again after a rest.
///
/// After `patience` unrewarded movements in a row the infant gives up: it moves at
/// `low_factor` of its rate. A rewarded movement ends that at once; otherwise, after `rest_s`
/// seconds given up, interest returns and the infant tries again with its patience renewed.
/// The run of failures carries over segment ends, so an infant that gave up late in one
/// segment starts the next one given up; the rest keeps it from staying given up for good
/// once the threshold is lowered.
#[derive(Debug, Clone, Copy)]
pub struct RarelyRewarded {
    /// Unrewarded movements in a row after which the infant gives up.
    pub patience: u32,
    /// Rate factor while given up.
    pub low_factor: f64,
    /// Seconds given up before the infant tries again.
    pub rest_s: f64,
    failures: u32,
    rested_s: f64,
}

impl RarelyRewarded {
    /// A model that has not failed yet.
    pub fn new(patience: u32, low_factor: f64, rest_s: f64) -> RarelyRewarded {
        RarelyRewarded {
            patience,
            low_factor,
            rest_s,
            failures: 0,
            rested_s: 0.0,
        }
    }

    fn given_up(&self) -> bool {
        self.failures >= self.patience
    }
}

impl Engagement for RarelyRewarded {
    #[inline]
    fn rate_factor(&self) -> f64 {
        if self.given_up() {
            self.low_factor
        } else {
            1.0
        }
    }
    #[inline]
    fn movement(&mut self, rewarded: bool) {
        self.failures = if rewarded { 0 } else { self.failures + 1 };
        self.rested_s = 0.0;
    }
    #[inline]
    fn steady_for_s(&self) -> f64 {
        if self.given_up() {
            (self.rest_s - self.rested_s).max(0.0)
        } else {
            f64::INFINITY
        }
    }
    #[inline]
    fn elapsed(&mut self, seconds: f64) {
        if self.given_up() {
            self.rested_s += seconds;
            if self.rested_s >= self.rest_s {
                self.failures = 0;
                self.rested_s = 0.0;
            }
        }
    }
    #[inline]
    fn reset(&mut self) {
        self.failures = 0;
        self.rested_s = 0.0;
    }
}

/// Frustration that builds with every unrewarded movement (`build`) and eases with every
/// rewarded one (`relief`); the rate factor is `1 − frustration`, never below `floor`.
#[derive(Debug, Clone, Copy)]
pub struct Frustration {
    /// Frustration added by an unrewarded movement.
    pub build: f64,
    /// Frustration removed by a rewarded movement.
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
    #[inline]
    fn rate_factor(&self) -> f64 {
        (1.0 - self.level).max(self.floor)
    }
    #[inline]
    fn movement(&mut self, rewarded: bool) {
        let step = if rewarded { -self.relief } else { self.build };
        self.level = (self.level + step).clamp(0.0, 1.0);
    }
    #[inline]
    fn reset(&mut self) {
        self.level = 0.0;
    }
}

/// An infant that learns to kick harder when harder kicks are rewarded (operant learning).
///
/// Reward is selective when some movements are rewarded and some are not; when every kick is
/// rewarded (θ too low) or none is (θ too high) nothing tells the infant that harder kicks
/// pay. The model keeps a running success share s (exponential average over movements, weight
/// `rate`) and moves its vigour, by the same weight, towards `1 + gain · 4 s (1 − s)`: full
/// gain when half the movements are rewarded, none at either extreme.
#[derive(Debug, Clone, Copy)]
pub struct Learning {
    /// Extra vigour at the most selective reward (0.5 = peaks' excess over the floor grows by
    /// half).
    pub gain: f64,
    /// Weight of each movement in the running averages (0..1).
    pub rate: f64,
    success: f64,
    vigor: f64,
}

impl Learning {
    /// A learner that has not been rewarded yet and kicks as its profile says.
    pub fn new(gain: f64, rate: f64) -> Learning {
        Learning {
            gain,
            rate,
            success: 1.0,
            vigor: 1.0,
        }
    }
}

impl Engagement for Learning {
    #[inline]
    fn rate_factor(&self) -> f64 {
        1.0
    }
    #[inline]
    fn vigor(&self) -> f64 {
        self.vigor
    }
    #[inline]
    fn movement(&mut self, rewarded: bool) {
        let outcome = if rewarded { 1.0 } else { 0.0 };
        self.success += self.rate * (outcome - self.success);
        let target = 1.0 + self.gain * 4.0 * self.success * (1.0 - self.success);
        self.vigor += self.rate * (target - self.vigor);
    }
    #[inline]
    fn reset(&mut self) {
        *self = Learning::new(self.gain, self.rate);
    }
}

/// A simulated infant.
#[derive(Debug, Clone)]
pub struct SimulatedInfant<P, E> {
    /// Base movements per second.
    rate_per_s: f64,
    peaks: P,
    floor: f64,
    engagement: E,
    rng: ChaCha8Rng,
    segment_us: u64,
    index: u32,
}

impl<P: Distribution<f64>, E: Engagement> SimulatedInfant<P, E> {
    /// An infant making `movements_per_segment` movements per 40 s segment on average, with
    /// peaks from `peaks` (which start at the detection floor `floor`), engagement
    /// `engagement`, and its own random stream seeded by `seed`.
    pub fn new(movements_per_segment: f64, peaks: P, floor: f64, engagement: E, seed: u64) -> Self {
        let segment_us = 40_000_000;
        SimulatedInfant {
            rate_per_s: movements_per_segment.max(0.0) / (segment_us as f64 * 1e-6),
            peaks,
            floor,
            engagement,
            rng: ChaCha8Rng::seed_from_u64(seed),
            segment_us,
            index: 0,
        }
    }

    /// Starts a new session: engagement as new, segment numbers from 0. The random stream goes
    /// on, so sessions differ.
    pub fn reset(&mut self) {
        self.engagement.reset();
        self.index = 0;
    }

    /// The engagement model, as it stands.
    pub fn engagement(&self) -> &E {
        &self.engagement
    }

    /// Lives one segment at threshold `threshold` and returns its record.
    pub fn segment(&mut self, threshold: f32) -> SegmentRecord {
        let mut tally = SegmentTally::new(threshold);
        let end = self.segment_us as f64 * 1e-6;
        let mut t = 0.0;
        while t < end {
            let rate = self.rate_per_s * self.engagement.rate_factor();
            // The rate holds until the model changes or the segment ends; a movement drawn
            // past that is not made, and the draw starts afresh from there (memoryless).
            let horizon = (end - t).min(self.engagement.steady_for_s().max(MIN_STEP_S));
            let gap = if rate > 0.0 {
                <Exp1 as Distribution<f64>>::sample(&Exp1, &mut self.rng) / rate
            } else {
                f64::INFINITY
            };
            if gap >= horizon {
                self.engagement.elapsed(horizon);
                t += horizon;
                continue;
            }
            self.engagement.elapsed(gap);
            t += gap;
            let drawn = self.peaks.sample(&mut self.rng);
            let peak = self.floor + self.engagement.vigor() * (drawn - self.floor);
            let rewarded = tally.add(peak as f32);
            self.engagement.movement(rewarded);
        }
        let start = u64::from(self.index) * self.segment_us;
        let record = tally.close(self.index, start, start + self.segment_us);
        self.index += 1;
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
            let mut infant = SimulatedInfant::new(8.0, peaks(), 3.0, Steady, seed);
            (0..20).map(|_| infant.segment(6.0)).collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }

    #[test]
    fn the_movement_rate_is_the_profiles_on_average() {
        let mut infant = SimulatedInfant::new(8.0, peaks(), 3.0, Steady, 1);
        let n = 2000;
        let hits: u32 = (0..n).map(|_| infant.segment(6.0).count_hits).sum();
        let mean = f64::from(hits) / f64::from(n);
        assert!((mean - 8.0).abs() < 0.3, "{mean}");
    }

    #[test]
    fn a_rarely_rewarded_infant_gives_up_at_a_high_threshold_and_tries_again_after_rest() {
        let model = RarelyRewarded::new(8, 0.02, 60.0);
        let mut infant = SimulatedInfant::new(16.0, peaks(), 3.0, model, 2);
        let mut mean_hits = |theta: f32| {
            let hits: u32 = (0..200).map(|_| infant.segment(theta).count_hits).sum();
            f64::from(hits) / 200.0
        };
        // Peaks uniform on 3..13: 2 % beat 12.8, 90 % beat 4.
        let high = mean_hits(12.8);
        let low = mean_hits(4.0);
        assert!(high < 0.5 * low, "{high} vs {low}");
        assert!((low - 16.0).abs() < 1.0, "{low}");
        let mut m = RarelyRewarded::new(2, 0.1, 30.0);
        m.movement(false);
        m.movement(false);
        assert_eq!(m.rate_factor(), 0.1);
        m.elapsed(29.0);
        assert_eq!(m.rate_factor(), 0.1);
        m.elapsed(1.0);
        assert_eq!(m.rate_factor(), 1.0, "rested");
        m.movement(false);
        m.movement(false);
        m.movement(true);
        assert_eq!(m.rate_factor(), 1.0, "a reward ends giving up");
    }

    #[test]
    fn frustration_builds_with_failures_eases_with_rewards_and_a_reset_calms_it() {
        let mut f = Frustration::new(0.2, 0.3, 0.1);
        let factors: Vec<f64> = (0..6)
            .map(|_| {
                f.movement(false);
                f.rate_factor()
            })
            .collect();
        assert!(factors.windows(2).all(|w| w[1] <= w[0]));
        assert!((factors[5] - 0.1).abs() < 1e-12, "{factors:?}");
        f.movement(true);
        assert!((f.rate_factor() - 0.3).abs() < 1e-12);
        f.reset();
        assert_eq!(f.rate_factor(), 1.0);
    }

    #[test]
    fn a_learner_kicks_harder_only_when_reward_is_selective() {
        let vigor_after = |theta: f32| {
            let mut infant = SimulatedInfant::new(16.0, peaks(), 3.0, Learning::new(0.5, 0.05), 4);
            for _ in 0..20 {
                infant.segment(theta);
            }
            infant.engagement().vigor()
        };
        // Peaks uniform on 3..13 scaled by the vigour: at θ = 2 every kick is rewarded, at
        // θ = 9 about half are.
        assert!((vigor_after(2.0) - 1.0).abs() < 1e-9);
        let selective = vigor_after(9.0);
        assert!(selective > 1.3 && selective <= 1.5, "{selective}");
    }
}
