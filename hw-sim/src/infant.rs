//! The simulated infant on the fake access point's sensors: kicks of the right leg whose peaks
//! follow an infant's profile, at its movement rate, with an engagement that answers the
//! rewards the fake NAO actually performs.
//!
//! A kick is a half-sine burst of acceleration magnitude above gravity, 0.23 to 0.33 s long
//! (opal.md), along the sensor's gravity direction, so the movement signal |a| − g of the
//! noise-free samples is the burst itself and each kick's intended peak is what a detector
//! should find; the shank turns with it (angular velocity follows the burst's slope). Kicks
//! start as a Poisson process at the profile's rate × the engagement's rate factor, never
//! overlapping: after a kick the leg rests [`PAUSE_US`] and the process runs at a rate raised
//! to keep the profile's mean. A kick's peak is floor + vigour × (draw − floor), the draw from
//! the profile's peak distribution, at least [`MIN_EXCESS_MPS2`] above the floor.
//!
//! A kick counts as rewarded when the robot starts a motion between the kick's onset and
//! [`REWARD_WINDOW_US`] after its peak (infants learn a contingency only with prompt feedback,
//! opal.md), and before the next kick's onset (a motion answers the last kick begun before
//! it, as the gate rewards the movement it is in); the engagement hears each kick's outcome
//! once that window has closed. Until the
//! robot has moved at all (the baseline) the infant expects nothing of it, so its kicks are
//! neither rewards nor failures to it, as in the program's segment-level simulated infant.
//!
//! Time is the access point's powered time (µs of simulated time since power-on), so the
//! infant lives on while its link is unplugged; logged kicks carry the sync timestamps the
//! samples around them carried.

use contingency_model::engagement::{EngagementModel, ModelEngagement};
use contingency_model::groups::PeakSampler;
use contingency_model::infant::{Engagement, free_rate_per_s};
use contingency_model::profile::Profile;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::Distribution;
use std::collections::VecDeque;
use std::f64::consts::PI;

/// The leg rests at least this long between two kicks, µs: longer than the detector's pause,
/// so each kick is one movement.
pub const PAUSE_US: u64 = 150_000;
/// A robot motion that starts later than this after a kick's peak is not its reward, µs.
pub const REWARD_WINDOW_US: u64 = 1_000_000;
/// Shortest and longest kick, µs (reported infant movements last 0.23 to 0.33 s).
const DURATION_US: (u64, u64) = (230_000, 330_000);
/// The least a kick's peak lies above the floor, m/s²: twice the sensor noise, so the
/// detector finds every kick. A profile's peaks are those of detected movements; a kick drawn
/// a hair above the floor would otherwise be missed one time in ten, a failure to the infant
/// that no record holds.
pub const MIN_EXCESS_MPS2: f64 = 0.1;
/// The largest intended peak, m/s²: with gravity it stays inside a ±16 g accelerometer.
pub const MAX_PEAK_MPS2: f64 = 140.0;
/// Peak angular velocity of the shank per m/s² of kick, rad/s.
const TURN_PER_MPS2: f64 = 0.25;
/// Length of a segment in the profile's movement rate, s.
const SEGMENT_S: f64 = 40.0;

/// One kick the infant made, as logged for tests and the `--kick-log`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggedKick {
    /// The kicking sensor.
    pub sensor_id: u16,
    /// Onset, sync time µs.
    pub start_us: u64,
    /// Time of the burst's top, sync time µs.
    pub peak_us: u64,
    /// End, sync time µs.
    pub end_us: u64,
    /// The intended peak of |a| − g, m/s².
    pub peak_mps2: f64,
    /// Whether the robot answered it; `None` while its reward window is open.
    pub rewarded: Option<bool>,
}

/// A kick being made.
#[derive(Debug, Clone, Copy)]
struct Burst {
    start: u64,
    duration: u64,
    peak: f64,
}

impl Burst {
    /// The burst's phase in [0, 1] at powered time `t`, or `None` outside it.
    fn phase(&self, t: u64) -> Option<f64> {
        (t >= self.start && t <= self.start + self.duration)
            .then(|| (t - self.start) as f64 / self.duration as f64)
    }
}

/// How a simulated infant is set up.
#[derive(Debug, Clone, PartialEq)]
pub struct InfantSetup {
    /// Its profile: peak distribution, floor, movement rate.
    pub profile: Profile,
    /// How it responds to rewards.
    pub engagement: EngagementModel,
}

/// The simulated infant.
#[derive(Debug)]
pub struct KickingInfant {
    leg: u16,
    sampler: PeakSampler,
    floor: f64,
    /// Kick starts per µs of free time, at rate factor 1.
    rate_per_us: f64,
    engagement: ModelEngagement,
    rng: ChaCha8Rng,
    /// Powered time the infant has lived to, µs.
    now: u64,
    burst: Option<Burst>,
    /// No kick starts before this.
    rested_at: u64,
    /// Robot motion starts not yet matched to a kick, powered µs.
    motions: VecDeque<u64>,
    /// Whether the robot has moved at all: before that no outcome is one to the infant.
    robot_seen: bool,
    /// Kicks whose outcome is still open: index in `log`, onset and peak in powered time
    /// (the sync clock may be set again meanwhile).
    open: VecDeque<(usize, u64, u64)>,
    /// Sync time minus powered time, as of the last sample.
    clock_offset: u64,
    log: Vec<LoggedKick>,
}

/// The infant's life goes in steps of this many µs (about a 128 Hz record).
const STEP_US: u64 = 7_812;

impl KickingInfant {
    /// An infant kicking with sensor `leg`, from powered time 0, seeded by `seed`.
    pub fn new(setup: &InfantSetup, leg: u16, seed: u64) -> KickingInfant {
        let peaks = setup.profile.peaks();
        // The leg is busy for a kick and its pause; the free time between kicks makes up the
        // rest of the profile's mean gap.
        let busy_s = ((DURATION_US.0 + DURATION_US.1) as f64 / 2.0 + PAUSE_US as f64) * 1e-6;
        let counted_per_s = setup.profile.movements_per_segment.max(0.0) / SEGMENT_S;
        let free_per_s = free_rate_per_s(counted_per_s, busy_s);
        KickingInfant {
            leg,
            floor: peaks.floor(),
            sampler: PeakSampler::new(peaks),
            rate_per_us: free_per_s * 1e-6,
            engagement: setup.engagement.build(&setup.profile.engagement()),
            rng: ChaCha8Rng::seed_from_u64(seed),
            now: 0,
            burst: None,
            rested_at: 0,
            motions: VecDeque::new(),
            robot_seen: false,
            open: VecDeque::new(),
            clock_offset: 0,
            log: Vec::new(),
        }
    }

    /// The kicking sensor.
    pub fn leg(&self) -> u16 {
        self.leg
    }

    /// Every kick so far, in time order.
    pub fn kicks(&self) -> &[LoggedKick] {
        &self.log
    }

    /// The robot started a motion at powered time `at_us`.
    pub fn robot_moved(&mut self, at_us: u64) {
        self.robot_seen = true;
        self.motions.push_back(at_us);
    }

    /// The robot started a motion now, in the infant's own time: the time of the last
    /// sample its leg made. A simulator thread that falls behind the clock makes its
    /// samples late and then in a burst; the robot answers what the session has read of
    /// them, so in the infant's time it moves when the infant has got to, not when the
    /// wall clock says (which would put a prompt answer after the reward window of a kick
    /// the infant has not yet finished making).
    pub fn robot_moved_now(&mut self) {
        self.robot_moved(self.now);
    }

    /// Lives up to powered time `powered_us` (sync time `powered_us + clock_offset`), then
    /// returns the movement the leg adds at that instant: acceleration above gravity along
    /// gravity, m/s², and the shank's angular velocity, rad/s.
    pub fn at(&mut self, powered_us: u64, clock_offset: u64) -> (f32, f32) {
        self.clock_offset = clock_offset;
        // The infant lives on its own grid of steps, so what it does does not depend on when
        // it is asked.
        while self.now + STEP_US <= powered_us {
            self.live(STEP_US);
        }
        let Some(burst) = self.burst else {
            return (0.0, 0.0);
        };
        match burst.phase(powered_us) {
            Some(phase) => {
                let lift = burst.peak * (PI * phase).sin();
                let turn = burst.peak * TURN_PER_MPS2 * (PI * phase).cos();
                (lift as f32, turn as f32)
            }
            None => (0.0, 0.0),
        }
    }

    /// One step of `dt` µs: outcomes whose window closed, the burst's end, maybe a new kick.
    fn live(&mut self, dt: u64) {
        self.now += dt;
        self.engagement.elapsed(dt as f64 * 1e-6);
        self.settle_outcomes();
        if let Some(b) = self.burst
            && self.now > b.start + b.duration
        {
            self.burst = None;
            self.rested_at = b.start + b.duration + PAUSE_US;
        }
        if self.burst.is_some() || self.now < self.rested_at {
            return;
        }
        let p = self.rate_per_us * self.engagement.rate_factor() * dt as f64;
        if self.rng.random::<f64>() < p {
            self.kick();
        }
    }

    /// Starts a kick now.
    fn kick(&mut self) {
        let duration = self.rng.random_range(DURATION_US.0..=DURATION_US.1);
        let drawn = self.sampler.sample(&mut self.rng);
        let peak = (self.floor + self.engagement.vigor() * (drawn - self.floor))
            .max(self.floor + MIN_EXCESS_MPS2)
            .clamp(0.0, MAX_PEAK_MPS2);
        let start = self.now;
        self.burst = Some(Burst {
            start,
            duration,
            peak,
        });
        let sync = |t: u64| t + self.clock_offset;
        self.open
            .push_back((self.log.len(), start, start + duration / 2));
        self.log.push(LoggedKick {
            sensor_id: self.leg,
            start_us: sync(start),
            peak_us: sync(start + duration / 2),
            end_us: sync(start + duration),
            peak_mps2: peak,
            rewarded: None,
        });
    }

    /// Tells the engagement the outcome of every kick whose reward window has closed.
    fn settle_outcomes(&mut self) {
        while let Some(&(i, start, peak)) = self.open.front() {
            let closes = peak + REWARD_WINDOW_US;
            if self.now < closes {
                return;
            }
            // Motions before this kick's onset answered nothing the infant did.
            while self.motions.front().is_some_and(|&m| m < start) {
                self.motions.pop_front();
            }
            // A motion answers the last kick begun before it: one that started after the
            // next kick's onset is that kick's, though this one's window is still open.
            let next_onset = self.open.get(1).map_or(u64::MAX, |&(_, onset, _)| onset);
            let rewarded = self
                .motions
                .front()
                .is_some_and(|&m| m <= closes && m < next_onset);
            if rewarded {
                self.motions.pop_front();
            }
            self.log[i].rewarded = Some(rewarded);
            if self.robot_seen {
                self.engagement.movement(rewarded);
            }
            self.open.pop_front();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn setup(name: &str) -> InfantSetup {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../fixtures/infants")
            .join(format!("{name}.toml"));
        InfantSetup {
            profile: Profile::load(&path).unwrap(),
            engagement: EngagementModel::None,
        }
    }

    /// Lives `seconds` at 128 Hz, the robot answering every kick 200 ms after its onset when
    /// `answered`; returns the largest signal seen during each logged kick.
    fn live_answered(infant: &mut KickingInfant, seconds: u64, answered: bool) -> Vec<f32> {
        let mut seen = Vec::new();
        let mut current: Option<(usize, f32)> = None;
        let mut answers = 0;
        for tick in 0..seconds * 128 {
            let t = tick * 1_000_000 / 128;
            let (lift, _) = infant.at(t, 0);
            let n = infant.kicks().len();
            if answered && answers < n && t >= infant.kicks()[answers].start_us + 200_000 {
                infant.robot_moved(t);
                answers += 1;
            }
            if lift > 0.0 {
                match &mut current {
                    Some((i, top)) if *i == n => *top = top.max(lift),
                    _ => {
                        if let Some((_, top)) = current.take() {
                            seen.push(top);
                        }
                        current = Some((n, lift));
                    }
                }
            }
        }
        seen.extend(current.map(|(_, top)| top));
        seen
    }

    fn live(infant: &mut KickingInfant, seconds: u64) -> Vec<f32> {
        live_answered(infant, seconds, false)
    }

    #[test]
    fn kicks_come_at_the_profiles_rate_and_reach_their_logged_peaks() {
        let s = setup("U05");
        let mut infant = KickingInfant::new(&s, 1201, 7);
        let seen = live(&mut infant, 8000);
        let per_segment = infant.kicks().len() as f64 / 200.0;
        let expected = s.profile.movements_per_segment;
        assert!(
            (per_segment - expected).abs() < 0.06 * expected,
            "{per_segment} per segment, profile {expected}"
        );
        assert_eq!(seen.len(), infant.kicks().len());
        for (k, top) in infant.kicks().iter().zip(&seen) {
            // Sampled at 128 Hz, a 0.23 s half-sine is caught within 0.4 % of its top.
            assert!(f64::from(*top) <= k.peak_mps2 + 1e-3);
            assert!(f64::from(*top) >= k.peak_mps2 * 0.995, "{top} vs {k:?}");
        }
        let mean = infant.kicks().iter().map(|k| k.peak_mps2).sum::<f64>() / seen.len() as f64;
        let profile_mean = s.profile.peaks().mean();
        assert!(
            (mean - profile_mean).abs() < 0.1 * profile_mean,
            "{mean} {profile_mean}"
        );
    }

    #[test]
    fn a_kick_answered_by_the_robot_in_time_is_rewarded_and_a_late_answer_is_not() {
        let mut infant = KickingInfant::new(&setup("U05"), 1201, 3);
        let mut t = 0;
        while infant.kicks().len() < 2 {
            t += STEP_US;
            infant.at(t, 0);
            if infant.kicks().len() == 1 && infant.motions.is_empty() {
                // The robot answers the first kick 300 ms after its onset.
                let k = infant.kicks()[0];
                infant.robot_moved(k.start_us + 300_000);
            }
        }
        let second = infant.kicks()[1];
        infant.robot_moved(second.peak_us + REWARD_WINDOW_US + 10_000);
        infant.at(second.peak_us + 2 * REWARD_WINDOW_US, 0);
        assert_eq!(infant.kicks()[0].rewarded, Some(true));
        assert_eq!(infant.kicks()[1].rewarded, Some(false));
    }

    #[test]
    fn a_motion_answers_the_last_kick_begun_before_it_not_an_earlier_one_still_open() {
        // Two kicks within a reward window of each other; the robot answers the second
        // (after its onset, inside the first's window too): the second is the rewarded one.
        let mut infant = KickingInfant::new(&setup("U05"), 1201, 3);
        let mut t = 0;
        loop {
            t += STEP_US;
            infant.at(t, 0);
            let kicks = infant.kicks();
            if kicks.len() == 2 && kicks[1].start_us < kicks[0].peak_us + REWARD_WINDOW_US {
                break;
            }
            if kicks.len() >= 2 {
                // Not close enough: start again from the next pair.
                infant = KickingInfant::new(&setup("U05"), 1201, t);
                t = 0;
            }
        }
        let second = infant.kicks()[1];
        infant.robot_moved(second.start_us + 50_000);
        infant.at(second.peak_us + 2 * REWARD_WINDOW_US, 0);
        assert_eq!(infant.kicks()[0].rewarded, Some(false));
        assert_eq!(infant.kicks()[1].rewarded, Some(true));
    }

    #[test]
    fn the_same_seed_kicks_the_same_way_however_time_is_stepped() {
        let s = setup("U07");
        let mut a = KickingInfant::new(&s, 1201, 11);
        let mut b = KickingInfant::new(&s, 1201, 11);
        live(&mut a, 300);
        b.at(300_000_000 - 1_000_000 / 128, 0);
        assert_eq!(a.kicks(), b.kicks());
    }

    #[test]
    fn the_robots_answers_keep_an_infant_kicking_that_gives_up_without_them() {
        let mut s = setup("U05");
        s.engagement = EngagementModel::RarelyRewarded;
        let expected = s.profile.movements_per_segment * 15.0;
        let mut answered = KickingInfant::new(&s, 1201, 5);
        live_answered(&mut answered, 600, true);
        assert!(answered.kicks().iter().all(|k| k.rewarded != Some(false)));
        let mut ignored = KickingInfant::new(&s, 1201, 5);
        // The robot shows itself once, then never answers.
        ignored.robot_moved(0);
        live(&mut ignored, 600);
        let (a, i) = (answered.kicks().len() as f64, ignored.kicks().len() as f64);
        assert!(a > 0.85 * expected, "answered {a}, expected {expected}");
        assert!(i < 0.7 * expected, "ignored {i}, expected {expected}");
    }
}
