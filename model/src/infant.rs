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

/// A movement rate that rises under contingent reward and falls back, gradually, without it:
/// the mobile paradigm's central effect (kicking climbs to two or three times its baseline
/// rate over minutes of contingent reward, and declines over minutes in extinction).
///
/// Each rewarded movement moves a reward memory m towards 1 by `step`; m decays with time
/// constant `memory_s`; the rate factor is `1 + gain · m`. Between movements the factor is
/// held for at most a second at a time ([`Engagement::steady_for_s`]), so the decay is
/// followed in steps of a second. With `gain` 0 the model is inert.
#[derive(Debug, Clone, Copy)]
pub struct Contingent {
    /// Extra rate at full reward memory (1.5: up to 2.5 × the base rate).
    pub gain: f64,
    /// Share of the way to full memory one reward moves it.
    pub step: f64,
    /// Time constant of the memory's decay, s.
    pub memory_s: f64,
    memory: f64,
}

impl Contingent {
    /// Nothing remembered yet.
    pub fn new(gain: f64, step: f64, memory_s: f64) -> Contingent {
        Contingent {
            gain,
            step,
            memory_s,
            memory: 0.0,
        }
    }

    /// The rate factor's integral over the next `seconds` if no movement comes, s: the
    /// memory decays continuously, so this is exact (the simulated infant follows it in
    /// steps of a second).
    pub fn integral(&self, seconds: f64) -> f64 {
        let tau = self.memory_s.max(1e-9);
        seconds + self.gain * self.memory * tau * (1.0 - (-seconds / tau).exp())
    }
}

impl Engagement for Contingent {
    #[inline]
    fn rate_factor(&self) -> f64 {
        1.0 + self.gain * self.memory
    }
    #[inline]
    fn movement(&mut self, rewarded: bool) {
        if rewarded {
            self.memory += self.step * (1.0 - self.memory);
        }
    }
    #[inline]
    fn steady_for_s(&self) -> f64 {
        if self.gain > 0.0 && self.memory > 1e-4 {
            1.0
        } else {
            f64::INFINITY
        }
    }
    #[inline]
    fn elapsed(&mut self, seconds: f64) {
        if self.memory > 0.0 {
            self.memory *= (-seconds / self.memory_s.max(1e-9)).exp();
        }
    }
    #[inline]
    fn reset(&mut self) {
        self.memory = 0.0;
    }
}

/// One movement of a simulated session, as a session's record holds it: what inference from
/// records needs of the simulated infant ([`SimulatedInfant::with_log`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Movement {
    /// Time since the session's start (its first segment's), s.
    pub t_s: f64,
    /// Its peak, m/s².
    pub peak: f64,
    /// Whether it was an outcome to the infant (not in a baseline).
    pub told: bool,
    /// Whether it was rewarded.
    pub rewarded: bool,
}

/// The rate at which a leg that is free to move starts movements, per s, for an infant that
/// makes `counted_per_s` movements per second counted over all time (a profile's
/// `movements_per_segment` ÷ 40) with `busy_s` after each movement in which it cannot move.
///
/// One definition for every simulated infant and for `infer`: a profile's rate is what a
/// session counts at rate factor 1 (what `fit` measures), so a leg busy for `busy_s` after
/// each movement moves faster while free: 1/free = 1/counted − busy. The free share of the
/// time is kept at least a fifth (a rate that leaves the leg no free time is not one a leg
/// with that dead time can make).
pub fn free_rate_per_s(counted_per_s: f64, busy_s: f64) -> f64 {
    if counted_per_s.is_nan() || counted_per_s <= 0.0 {
        return 0.0;
    }
    let gap = 1.0 / counted_per_s;
    let busy = busy_s.max(0.0);
    1.0 / (gap - busy).max(busy / 4.0).max(f64::MIN_POSITIVE)
}

/// A simulated infant.
#[derive(Debug, Clone)]
pub struct SimulatedInfant<P, E> {
    /// Movements per second counted over all time, at rate factor 1.
    counted_per_s: f64,
    /// Movements per second of the time the leg is free to move, at rate factor 1.
    rate_per_s: f64,
    peaks: P,
    floor: f64,
    engagement: E,
    rng: ChaCha8Rng,
    segment_us: u64,
    index: u32,
    /// The largest peak the infant's body allows, m/s² (none: no cap).
    ceiling: Option<f64>,
    /// How long the robot's reward kick keeps it busy, s: a movement beating θ meanwhile is
    /// counted as the live gate counts it, but not rewarded.
    robot_busy_s: f64,
    /// What of the robot's last kick runs into the next segment, s.
    busy_left_s: f64,
    /// How long the leg cannot move after a movement, s (0: a plain Poisson process).
    dead_s: f64,
    /// What of the last movement's dead time runs into the next segment, s.
    dead_left_s: f64,
    /// Every movement since the last [`SimulatedInfant::take_log`], if asked for.
    log: Option<Vec<Movement>>,
}

impl<P: Distribution<f64>, E: Engagement> SimulatedInfant<P, E> {
    /// An infant making `movements_per_segment` movements per 40 s segment on average, with
    /// peaks from `peaks` (which start at the detection floor `floor`), engagement
    /// `engagement`, and its own random stream seeded by `seed`.
    pub fn new(movements_per_segment: f64, peaks: P, floor: f64, engagement: E, seed: u64) -> Self {
        let segment_us = 40_000_000;
        let counted_per_s = movements_per_segment.max(0.0) / (segment_us as f64 * 1e-6);
        SimulatedInfant {
            counted_per_s,
            rate_per_s: counted_per_s,
            peaks,
            floor,
            engagement,
            rng: ChaCha8Rng::seed_from_u64(seed),
            segment_us,
            index: 0,
            ceiling: None,
            robot_busy_s: 0.0,
            busy_left_s: 0.0,
            dead_s: 0.0,
            dead_left_s: 0.0,
            log: None,
        }
    }

    /// After each movement the leg cannot move for `seconds` (a real leg's kick and rest, or a
    /// detector's pause): the engagement lives on meanwhile, but no movement starts. The leg
    /// moves faster while free ([`free_rate_per_s`]), so the movements counted over all time
    /// at rate factor 1 are still the profile's.
    pub fn with_dead_time(mut self, seconds: f64) -> Self {
        self.dead_s = seconds.max(0.0);
        self.rate_per_s = free_rate_per_s(self.counted_per_s, self.dead_s);
        self
    }

    /// Keeps every movement, to be taken with [`SimulatedInfant::take_log`].
    pub fn with_log(mut self) -> Self {
        self.log = Some(Vec::new());
        self
    }

    /// The movements kept since the last call (none unless [`SimulatedInfant::with_log`]).
    pub fn take_log(&mut self) -> Vec<Movement> {
        self.log.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Caps every peak at `ceiling` (the largest the infant was seen to make, say).
    pub fn with_ceiling(mut self, ceiling: Option<f64>) -> Self {
        self.ceiling = ceiling;
        self
    }

    /// Each reward keeps the robot busy for `seconds` (its kick), as in a live session.
    pub fn with_robot_busy(mut self, seconds: f64) -> Self {
        self.robot_busy_s = seconds.max(0.0);
        self
    }

    /// Starts a new session: engagement as new, segment numbers from 0. The random stream goes
    /// on, so sessions differ.
    pub fn reset(&mut self) {
        self.engagement.reset();
        self.index = 0;
        self.busy_left_s = 0.0;
        self.dead_left_s = 0.0;
    }

    /// The engagement model, as it stands.
    pub fn engagement(&self) -> &E {
        &self.engagement
    }

    /// Lives one segment at threshold `threshold` and returns its record.
    pub fn segment(&mut self, threshold: f32) -> SegmentRecord {
        self.live(threshold, true)
    }

    /// Lives one segment before any contingency (a baseline): the infant moves, but nothing
    /// it does is an outcome to it — no reward and no failure, since it expects none yet.
    pub fn segment_before_contingency(&mut self) -> SegmentRecord {
        self.live(f32::INFINITY, false)
    }

    /// One segment at `threshold`; the engagement hears each movement's outcome if `told`.
    fn live(&mut self, threshold: f32, told: bool) -> SegmentRecord {
        let mut tally = SegmentTally::new(threshold);
        let end = self.segment_us as f64 * 1e-6;
        let mut t = 0.0;
        let mut busy_until = self.busy_left_s;
        let mut free_at = self.dead_left_s;
        while t < end {
            let rate = self.rate_per_s * self.engagement.rate_factor();
            // The rate holds until the model changes or the segment ends; a movement drawn
            // past that is not made, and the draw starts afresh from there (memoryless).
            let horizon = (end - t).min(self.engagement.steady_for_s().max(MIN_STEP_S));
            if t < free_at {
                let rest = horizon.min(free_at - t);
                self.engagement.elapsed(rest);
                t += rest;
                continue;
            }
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
            let mut peak = self.floor + self.engagement.vigor() * (drawn - self.floor);
            if let Some(ceiling) = self.ceiling {
                peak = peak.min(ceiling);
            }
            // Counted as the live gate counts it; rewarded only if the robot is free.
            let rewarded = tally.add(peak as f32) && t >= busy_until;
            if rewarded {
                busy_until = t + self.robot_busy_s;
            }
            free_at = t + self.dead_s;
            if told {
                self.engagement.movement(rewarded);
            }
            if let Some(log) = &mut self.log {
                log.push(Movement {
                    t_s: f64::from(self.index) * end + t,
                    peak,
                    told,
                    rewarded,
                });
            }
        }
        self.busy_left_s = (busy_until - end).max(0.0);
        self.dead_left_s = (free_at - end).max(0.0);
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

    #[test]
    fn contingent_reward_raises_the_rate_and_extinction_lowers_it_gradually() {
        let model = Contingent::new(1.5, 0.1, 60.0);
        let mut infant = SimulatedInfant::new(8.0, peaks(), 3.0, model, 5);
        let hits = |infant: &mut SimulatedInfant<_, _>, theta: f32, n: u32| {
            (0..n)
                .map(|_| infant.segment(theta).count_hits)
                .sum::<u32>() as f64
                / f64::from(n)
        };
        let before = hits(&mut infant, f32::INFINITY, 50);
        assert!((before - 8.0).abs() < 1.0, "no reward, no change: {before}");
        infant.reset();
        // Every kick rewarded: the memory fills and the rate heads for 2.5 × the base.
        let rewarded = hits(&mut infant, 2.0, 20);
        assert!(rewarded > 1.8 * before, "{rewarded} vs {before}");
        // Extinction: the first segment still high, then back towards the base (20
        // sessions, each rewarded for 10 segments first).
        let (mut first, mut later) = (0.0, 0.0);
        for _ in 0..20 {
            infant.reset();
            hits(&mut infant, 2.0, 10);
            first += hits(&mut infant, f32::INFINITY, 1) / 20.0;
            hits(&mut infant, f32::INFINITY, 10);
            later += hits(&mut infant, f32::INFINITY, 5) / 20.0;
        }
        assert!(
            first > 1.5 * before && later < 1.2 * before,
            "{first} then {later}"
        );
        let inert = Contingent::new(0.0, 0.1, 60.0);
        assert_eq!(inert.steady_for_s(), f64::INFINITY);
    }

    #[test]
    fn peaks_stop_at_the_ceiling_and_a_busy_robot_rewards_nothing_meanwhile() {
        let mut capped =
            SimulatedInfant::new(30.0, peaks(), 3.0, Steady, 6).with_ceiling(Some(5.0));
        let record = capped.segment(4.0);
        assert!(
            record.avg_succ_acc <= 5.0 && record.count_succ_hits > 0,
            "{record:?}"
        );
        // 30 movements in 40 s, all above θ: with the robot busy 10 s after each reward, at
        // most 4 or 5 are rewarded, but the segment counts every success as the gate does.
        let mut rewards = 0;
        struct Count<'a>(&'a mut u32);
        impl Engagement for Count<'_> {
            fn rate_factor(&self) -> f64 {
                1.0
            }
            fn movement(&mut self, rewarded: bool) {
                *self.0 += u32::from(rewarded);
            }
            fn reset(&mut self) {}
        }
        let mut busy =
            SimulatedInfant::new(30.0, peaks(), 3.0, Count(&mut rewards), 7).with_robot_busy(10.0);
        let record = busy.segment(2.0);
        drop(busy);
        assert_eq!(record.count_succ_hits, record.count_hits);
        assert!(
            (1..=5).contains(&rewards),
            "{rewards} of {}",
            record.count_hits
        );
    }

    #[test]
    fn a_baseline_tells_the_infant_nothing() {
        let model = RarelyRewarded::new(3, 0.0, 1e6);
        let mut infant = SimulatedInfant::new(20.0, peaks(), 3.0, model, 8);
        // Unrewarded as every baseline movement is, it would give up after 3; it does not.
        let hits: u32 = (0..5)
            .map(|_| infant.segment_before_contingency().count_hits)
            .sum();
        assert!(hits > 60, "{hits}");
        assert_eq!(infant.engagement().rate_factor(), 1.0);
    }
}
