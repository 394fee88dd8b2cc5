//! The first-visit policy: θ for an infant never recorded before, from its own baseline and
//! what it does in the session, with the population as prior.
//!
//! Every other policy over levels needs Γ from past peaks. Here Γ is the exact k-means of
//! the baseline's movements (the robot inactive, so the peaks are the infant's own), shrunk
//! towards the population's typical Γ by weight n ÷ (n + [`SHRINK_MOVEMENTS`]) for n baseline
//! movements: a baseline of 20 movements counts half, one with fewer than 5 distinct peaks
//! not at all.
//!
//! The level of each contingency segment is then chosen by Thompson sampling on the
//! objective **Eq. 3's expected reward of a segment at the level**, p·m, where p is the
//! share of movements beating θ and m the mean peak of those that do. Per level, p has a
//! Beta posterior and m a normal one (variance known from the baseline); both priors are the
//! baseline's tail above the level, worth [`PRIOR_MOVEMENTS`] movements, itself shrunk
//! towards the population's. After each segment the posterior of its level is updated with
//! every movement the segment held (conjugate, so a segment's counts are the same update as
//! its movements one by one), one draw of (p, m) is taken for the level and its neighbours,
//! and the best draw is the next level: one step at most, as the paper's agent moves. The
//! draws come from the policy's own seeded stream.

use super::agent::{Action, State};
use crate::pipeline::ThresholdPolicy;
use contingency_model::LEVELS;
use contingency_model::kmeans::kmeans_1d;
use contingency_model::segment::SegmentRecord;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Beta, Distribution, Normal};

/// Baseline movements at which the infant's own Γ and the population's weigh the same.
pub const SHRINK_MOVEMENTS: f64 = 20.0;

/// The prior's worth, in movements, at each level.
pub const PRIOR_MOVEMENTS: f64 = 1.0;

/// What an infant of the population looks like before its own data: what the first-visit
/// policy shrinks an infant's few baseline movements towards.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Typical {
    /// Median of the virtual infants' Γ, level by level, m/s².
    pub gamma: [f64; LEVELS],
    /// Median share of peaks above each level.
    pub above: [f64; LEVELS],
    /// Median mean peak of the peaks above each level, m/s².
    pub mean_above: [f64; LEVELS],
}

/// The built-in population (`fixtures/population.toml`): the paper's 8 infants with the
/// default response priors, what `contingency population` writes with its defaults.
pub const BUILT_IN_POPULATION: &str = include_str!("../../fixtures/population.toml");

impl Typical {
    /// The `[typical]` table of a population file (`contingency population --out`): all of
    /// it the policy uses. `name` says where the text came from in errors.
    pub fn of_population(text: &str, name: &str) -> Result<Typical, String> {
        #[derive(serde::Deserialize)]
        struct File {
            typical: Typical,
        }
        let invalid = |e: &dyn std::fmt::Display| format!("population {name} is not valid: {e}");
        let file: File = toml::from_str(text).map_err(|e| invalid(&e))?;
        file.typical.check().map_err(|e| invalid(&e))?;
        Ok(file.typical)
    }

    /// The rules a typical infant meets, naming the key.
    pub fn check(&self) -> Result<(), String> {
        let finite = self
            .gamma
            .iter()
            .chain(&self.above)
            .chain(&self.mean_above)
            .all(|v| v.is_finite());
        if !finite || self.gamma.windows(2).any(|w| w[0] >= w[1]) || self.gamma[0] <= 0.0 {
            return Err(
                "typical.gamma must be increasing thresholds above 0, every value finite".into(),
            );
        }
        Ok(())
    }

    /// The built-in population's (checked by a test, so a broken one cannot ship).
    pub fn built_in() -> Typical {
        Typical::of_population(BUILT_IN_POPULATION, "built-in").unwrap_or_else(|e| panic!("{e}"))
    }
}

/// What the policy believes of one level.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LevelBelief {
    /// Beta's α: successes, prior included.
    pub alpha: f64,
    /// Beta's β: failures, prior included.
    pub beta: f64,
    /// Posterior mean of m, m/s².
    pub mean: f64,
    /// Posterior precision of m (1/m/s²²).
    pub precision: f64,
    /// Variance of one successful movement's peak, m/s²².
    pub peak_var: f64,
}

impl LevelBelief {
    /// The posterior after `hits` movements of which `succ` beat θ, with mean peak `avg_succ`.
    fn update(&mut self, hits: u32, succ: u32, avg_succ: f64) {
        self.alpha += f64::from(succ);
        self.beta += f64::from(hits - succ.min(hits));
        if succ > 0 && avg_succ.is_finite() {
            let data = f64::from(succ) / self.peak_var;
            self.mean = (self.precision * self.mean + data * avg_succ) / (self.precision + data);
            self.precision += data;
        }
    }

    /// One draw of p·m.
    fn draw(&self, rng: &mut ChaCha8Rng) -> f64 {
        let p = Beta::new(self.alpha, self.beta).map_or(0.5, |b| b.sample(rng));
        let m = Normal::new(self.mean, self.precision.recip().sqrt())
            .map_or(self.mean, |n| n.sample(rng));
        p * m.max(0.0)
    }
}

/// The first-visit policy over the Γ its baseline gave.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct FirstVisit {
    gamma: [f32; LEVELS],
    beliefs: [LevelBelief; LEVELS],
    level: usize,
    rng: ChaCha8Rng,
    /// The move that chose the segment running now.
    last: Option<(State, Action)>,
}

/// Γ from `baseline` peaks, shrunk towards `typical`, and each level's share of the
/// baseline above it and mean peak there (shrunk likewise): what the policy starts from.
pub fn baseline_levels(
    baseline: &[f64],
    typical: &Typical,
) -> ([f64; LEVELS], [f64; LEVELS], [f64; LEVELS]) {
    let own = kmeans_1d(baseline, LEVELS).ok();
    let n = baseline.len() as f64;
    let w = if own.is_some() {
        n / (n + SHRINK_MOVEMENTS)
    } else {
        0.0
    };
    let gamma: [f64; LEVELS] = std::array::from_fn(|l| {
        let own = own.as_ref().map_or(typical.gamma[l], |c| c.centers[l]);
        w * own + (1.0 - w) * typical.gamma[l]
    });
    let tail = |l: usize| -> (f64, f64) {
        let above: Vec<f64> = baseline.iter().copied().filter(|p| *p > gamma[l]).collect();
        let k = above.len() as f64;
        // Pseudo-movements of the population where the baseline has few.
        let share = (k + SHRINK_MOVEMENTS * typical.above[l]) / (n + SHRINK_MOVEMENTS);
        let own_mean = if k > 0.0 {
            above.iter().sum::<f64>() / k
        } else {
            0.0
        };
        let mean =
            (own_mean * k + typical.mean_above[l] * SHRINK_MOVEMENTS) / (k + SHRINK_MOVEMENTS);
        (share.clamp(0.01, 0.99), mean.max(gamma[l]))
    };
    let tails: [(f64, f64); LEVELS] = std::array::from_fn(tail);
    (gamma, tails.map(|t| t.0), tails.map(|t| t.1))
}

impl FirstVisit {
    /// The policy for an infant whose baseline peaks were `baseline`, starting at
    /// `start_level`, drawing from a stream seeded by `seed`.
    pub fn new(baseline: &[f64], typical: &Typical, start_level: usize, seed: u64) -> FirstVisit {
        let (gamma, above, mean_above) = baseline_levels(baseline, typical);
        // The spread of one successful peak: about its excess over θ (an exponential tail's).
        let beliefs = std::array::from_fn(|l| {
            let excess = (mean_above[l] - gamma[l]).max(0.5);
            let peak_var = excess * excess;
            LevelBelief {
                alpha: PRIOR_MOVEMENTS * above[l],
                beta: PRIOR_MOVEMENTS * (1.0 - above[l]),
                mean: mean_above[l],
                precision: PRIOR_MOVEMENTS / peak_var,
                peak_var,
            }
        });
        FirstVisit {
            gamma: gamma.map(|g| g as f32),
            beliefs,
            level: start_level.min(LEVELS - 1),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0xF1A5_7000_0000_0000),
            last: None,
        }
    }

    /// Γ as the baseline gave it.
    pub fn gamma(&self) -> [f32; LEVELS] {
        self.gamma
    }

    /// θ of the segment running now.
    pub fn threshold(&self) -> f32 {
        self.gamma[self.level]
    }

    /// The level of the segment running now.
    pub fn level(&self) -> usize {
        self.level
    }

    /// The move that chose the segment running now, with the state it was made in.
    pub fn last_decision(&self) -> Option<(State, Action)> {
        self.last
    }
}

impl ThresholdPolicy for FirstVisit {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        self.beliefs[self.level].update(
            closed.count_hits,
            closed.count_succ_hits,
            closed.avg_succ_acc,
        );
        let state = State {
            disengaged: closed.disengaged,
            level: self.level,
        };
        let mut best = (f64::NEG_INFINITY, Action::Stay);
        for action in state.actions() {
            let Some(level) = action.apply(self.level) else {
                continue;
            };
            let value = self.beliefs[level].draw(&mut self.rng);
            if value > best.0 {
                best = (value, action);
            }
        }
        self.level = best.1.apply(self.level).unwrap_or(self.level);
        self.last = Some((state, best.1));
        self.threshold()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adaptation::closed_segment as closed;

    const TYPICAL: Typical = Typical {
        gamma: [3.5, 5.0, 7.5, 11.0, 18.0],
        above: [0.55, 0.3, 0.15, 0.06, 0.02],
        mean_above: [6.0, 8.0, 11.0, 15.0, 23.0],
    };

    #[test]
    fn few_baseline_movements_give_the_population_and_many_the_infants_own() {
        let (gamma, ..) = baseline_levels(&[4.0, 5.0], &TYPICAL);
        assert_eq!(gamma, TYPICAL.gamma);
        let many: Vec<f64> = (0..2000).map(|i| 3.0 + f64::from(i % 100) * 0.3).collect();
        let (gamma, ..) = baseline_levels(&many, &TYPICAL);
        let own = kmeans_1d(&many, LEVELS).unwrap().centers;
        for l in 0..LEVELS {
            assert!(
                (gamma[l] - own[l]).abs() < 0.02 * (own[l] - TYPICAL.gamma[l]).abs().max(1.0),
                "{gamma:?}"
            );
            assert!(l == 0 || gamma[l] > gamma[l - 1]);
        }
    }

    /// The levels of 40 segments with an infant whose every movement beats θ by half of θ:
    /// the higher the level, the more Eq. 3 pays.
    fn levels(seed: u64) -> Vec<usize> {
        let baseline: Vec<f64> = (0..60).map(|i| 3.0 + f64::from(i % 20) * 0.6).collect();
        let mut policy = FirstVisit::new(&baseline, &TYPICAL, 0, seed);
        let mut levels = vec![policy.level()];
        for _ in 0..40 {
            let theta = policy.threshold();
            policy.next_threshold(&closed(theta, &[1.5 * theta; 12]));
            levels.push(policy.level());
        }
        levels
    }

    #[test]
    fn it_climbs_where_eq3_pays_one_step_at_a_time_and_the_same_seed_draws_the_same() {
        let runs: Vec<Vec<usize>> = (1..=20).map(levels).collect();
        for levels in &runs {
            assert!(
                levels.windows(2).all(|w| w[0].abs_diff(w[1]) <= 1),
                "{levels:?}"
            );
        }
        let high_at_end = runs
            .iter()
            .filter(|l| l[30..].iter().all(|l| *l >= 3))
            .count();
        assert!(high_at_end >= 15, "{runs:?}");
        assert_eq!(levels(3), levels(3));
    }
}
