//! How many infants does a study need? Many simulated studies of N virtual infants each,
//! run through whole sessions under two policies, each analysed with the test a lab would
//! apply; the power at each N is the share of studies that reject at α.
//!
//! A study is one unit of work, seeded by (seed, N, study), so that any partition of the
//! units ([`crate::shard`]) gives the same results, and the report is made from the units'
//! results alone: a sharded run merged and an unsharded one write the same bytes.
//!
//! Within infants, each infant has a session under each policy, in counterbalanced order
//! (the even-numbered infants the first policy first). The model implies no carry-over:
//! each session starts a new simulated infant of the same profile (engagement, vigour and
//! reward memory as new), as a visit on another day would under the model, so the order is
//! recorded for the lab's design but changes no outcome. Between infants, N infants per arm.

use super::hypothesis::{self, Test};
use super::population::{Population, PopulationError};
use crate::adaptation::interval::wilson95;
use crate::adaptation::optimal::horizon_optimum;
use crate::adaptation::per_infant::join_all;
use crate::adaptation::settings::{RewardModel, TrainSettings};
use crate::adaptation::study::{Outcome, Policy, SessionOutcome, StudyPlan, one_session};
use contingency_model::profile::Profile;
use serde::{Deserialize, Serialize};

/// Within or between infants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Design {
    /// Every infant under both policies: N infants, 2N sessions.
    Within,
    /// N infants per policy, one session each: 2N infants.
    Between,
}

/// What a study compares, per session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
#[clap(rename_all = "snake_case")]
pub enum PlanOutcome {
    /// Movements per segment, contingency ÷ baseline.
    LearningRatio,
    /// Mean peak of the contingency's movements, m/s².
    MeanPeak,
    /// Whether the session met the learning criterion (ratio ≥ `--learned-ratio`).
    LearnedShare,
    /// Share of contingency segments engaged.
    EngagedShare,
    /// Eq. 3 summed over the contingency.
    Eq3Return,
    /// Movements per segment, extinction ÷ baseline.
    ExtinctionRatio,
}

impl PlanOutcome {
    /// Its name on the command line and in `plan.json`.
    pub const fn key(self) -> &'static str {
        match self {
            PlanOutcome::LearningRatio => "learning_ratio",
            PlanOutcome::MeanPeak => "mean_peak",
            PlanOutcome::LearnedShare => "learned_share",
            PlanOutcome::EngagedShare => "engaged_share",
            PlanOutcome::Eq3Return => "eq3_return",
            PlanOutcome::ExtinctionRatio => "extinction_ratio",
        }
    }

    /// Whether it is yes/no.
    pub const fn binary(self) -> bool {
        matches!(self, PlanOutcome::LearnedShare)
    }

    /// The test a lab would apply unless told.
    pub const fn default_test(self, design: Design) -> Test {
        match (self.binary(), design) {
            (true, Design::Within) => Test::Mcnemar,
            (true, Design::Between) => Test::Fisher,
            (false, Design::Within) => Test::PairedT,
            (false, Design::Between) => Test::Welch,
        }
    }

    /// Its value in one session (1 or 0 for a yes/no), if defined.
    fn value(self, seen: &SessionOutcome, learned_ratio: f64) -> Option<f64> {
        let at = |o: Outcome| seen[o.index()];
        match self {
            PlanOutcome::LearningRatio => at(Outcome::KickRateRatio),
            PlanOutcome::MeanPeak => at(Outcome::MeanPeak),
            PlanOutcome::LearnedShare => {
                at(Outcome::KickRateRatio).map(|r| f64::from(u8::from(r >= learned_ratio)))
            }
            PlanOutcome::EngagedShare => at(Outcome::EngagedShare),
            PlanOutcome::Eq3Return => at(Outcome::Eq3Return),
            PlanOutcome::ExtinctionRatio => at(Outcome::ExtinctionRateRatio),
        }
    }
}

/// Everything that decides a plan's results: what a shard carries, so that only shards of
/// one plan merge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanSpec {
    /// The population file, as given.
    pub population: String,
    /// SHA-256 of its text.
    pub population_sha256: String,
    /// The two policies, the effect being the second's value minus the first's.
    pub policies: [Policy; 2],
    /// Within or between.
    pub design: Design,
    /// The outcome.
    pub outcome: PlanOutcome,
    /// The test.
    pub test: Test,
    /// Significance level.
    pub alpha: f64,
    /// The numbers of infants (per arm, between).
    pub n: Vec<u32>,
    /// Studies per N.
    pub studies: u32,
    /// The plan's seed.
    pub seed: u64,
    /// The power sought.
    pub power: f64,
    /// The learning criterion, contingency ÷ baseline kick rate.
    pub learned_ratio: f64,
}

/// Why a plan cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// A test that does not fit the design or outcome.
    #[error("--test {test} does not fit {what}; {fits} does")]
    Test {
        /// The test.
        test: &'static str,
        /// The design or outcome it does not fit.
        what: String,
        /// A test that does.
        fits: &'static str,
    },
    /// A policy plan cannot simulate.
    #[error(
        "--policies {0}: the optimum needs an estimate of each virtual infant's MDP (10 000 sessions each); use it in `study`"
    )]
    Policy(&'static str),
    /// The population.
    #[error(transparent)]
    Population(#[from] PopulationError),
}

impl PlanSpec {
    /// Checks that the test fits the design and outcome, and that the policies can be run.
    pub fn check(&self) -> Result<(), PlanError> {
        let fits = self.outcome.default_test(self.design);
        if self.test.paired() != (self.design == Design::Within) {
            return Err(PlanError::Test {
                test: self.test.name(),
                what: format!("the {:?} design", self.design).to_lowercase(),
                fits: fits.name(),
            });
        }
        if self.test.binary() != self.outcome.binary() {
            return Err(PlanError::Test {
                test: self.test.name(),
                what: format!("the outcome {}", self.outcome.key()),
                fits: fits.name(),
            });
        }
        if let Some(p) = self.policies.iter().find(|p| **p == Policy::Optimal) {
            return Err(PlanError::Policy(p.name()));
        }
        Ok(())
    }

    /// Every unit of work, in order: (index into `n`, study).
    pub fn units(&self) -> impl Iterator<Item = (usize, u32)> + '_ {
        (0..self.n.len()).flat_map(move |i| (0..self.studies).map(move |s| (i, s)))
    }

    /// The seed of infant `j` (and its session `k`) of study `study` at N = `n`.
    fn seed_of(&self, n: u32, study: u32, j: u32, k: u32) -> u64 {
        let mut h = self.seed ^ 0x504C_414E_0000_0000;
        for v in [u64::from(n), u64::from(study), u64::from(j), u64::from(k)] {
            h = (h ^ v).wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(29);
        }
        h
    }
}

/// One simulated study's result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StudyResult {
    /// Infants (per arm, between).
    pub n: u32,
    /// The study's number at this N.
    pub study: u32,
    /// The test's p.
    pub p: f64,
    /// The effect seen: the second policy's mean minus the first's (of the differences,
    /// within), if any pair or arm had the outcome defined.
    pub effect: Option<f64>,
}

/// Runs `unit` of `spec` over `population` with the sessions of `study`.
pub fn run_unit(
    spec: &PlanSpec,
    population: &Population,
    study: &StudyPlan,
    unit: (usize, u32),
) -> Result<StudyResult, PlanError> {
    let (n, s) = (spec.n[unit.0], unit.1);
    let infant = |j: u32| population.infant(spec.seed_of(n, s, j, 0), &format!("V{j}"));
    let value = |profile: &Profile, j: u32, k: u32, policy: Policy| {
        let optimal = || {
            let settings = TrainSettings {
                reward: RewardModel::Eq3,
                ..study.train
            };
            horizon_optimum(
                &settings,
                profile,
                study.phases.contingency,
                study.optimal_sessions,
            )
        };
        let seed = spec.seed_of(n, s, j, k + 1);
        let seen = one_session(study, profile, None, policy, seed, &optimal);
        spec.outcome.value(&seen.outcome, spec.learned_ratio)
    };
    let [a, b] = spec.policies;
    let (p, effect) = match spec.design {
        Design::Within => {
            let mut pairs = Vec::with_capacity(n as usize);
            for j in 0..n {
                // Counterbalanced: the even infants meet the first policy first.
                let (first, second) = if j % 2 == 0 { (a, b) } else { (b, a) };
                let profile = infant(j)?;
                let (x, y) = (value(&profile, j, 0, first), value(&profile, j, 1, second));
                let (va, vb) = if j % 2 == 0 { (x, y) } else { (y, x) };
                if let (Some(va), Some(vb)) = (va, vb) {
                    pairs.push((va, vb));
                }
            }
            within(spec.test, &pairs)
        }
        Design::Between => {
            let arm = |policy, offset| -> Result<Vec<f64>, PlanError> {
                let mut values = Vec::with_capacity(n as usize);
                for j in offset..offset + n {
                    values.extend(value(&infant(j)?, j, 0, policy));
                }
                Ok(values)
            };
            let (xa, xb) = (arm(a, 0)?, arm(b, n)?);
            between(spec.test, &xa, &xb)
        }
    };
    Ok(StudyResult {
        n,
        study: s,
        p,
        effect,
    })
}

/// The within test of `pairs` (first policy, second) and the mean difference.
fn within(test: Test, pairs: &[(f64, f64)]) -> (f64, Option<f64>) {
    let d: Vec<f64> = pairs.iter().map(|(a, b)| b - a).collect();
    let effect = (!d.is_empty()).then(|| d.iter().sum::<f64>() / d.len() as f64);
    let p = match test {
        Test::Wilcoxon => hypothesis::wilcoxon(&d),
        Test::Mcnemar | Test::McnemarMidp => {
            let yes_no = pairs.iter().filter(|(a, b)| *a > 0.5 && *b < 0.5).count() as u64;
            let no_yes = pairs.iter().filter(|(a, b)| *a < 0.5 && *b > 0.5).count() as u64;
            if test == Test::Mcnemar {
                hypothesis::mcnemar(yes_no, no_yes)
            } else {
                hypothesis::mcnemar_midp(yes_no, no_yes)
            }
        }
        _ => hypothesis::paired_t(&d),
    };
    (p, effect)
}

/// The between test of arms `a` and `b` and the difference of their means.
fn between(test: Test, a: &[f64], b: &[f64]) -> (f64, Option<f64>) {
    let mean = |x: &[f64]| (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64);
    let effect = mean(a).zip(mean(b)).map(|(ma, mb)| mb - ma);
    let p = match test {
        Test::MannWhitney => hypothesis::mann_whitney(a, b),
        Test::Fisher | Test::FisherMidp => {
            let yes = |x: &[f64]| x.iter().filter(|v| **v > 0.5).count() as u64;
            let (ya, na, yb, nb) = (yes(a), a.len() as u64, yes(b), b.len() as u64);
            if test == Test::Fisher {
                hypothesis::fisher(ya, na, yb, nb)
            } else {
                hypothesis::fisher_midp(ya, na, yb, nb)
            }
        }
        _ => hypothesis::welch(a, b),
    };
    (p, effect)
}

/// Runs `units` on `threads` threads; the results in the units' order whatever the threads.
pub fn run_units(
    spec: &PlanSpec,
    population: &Population,
    study: &StudyPlan,
    units: &[(usize, u32)],
    threads: usize,
) -> Result<Vec<StudyResult>, PlanError> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let work = || -> Result<Vec<(usize, StudyResult)>, PlanError> {
        let mut done = Vec::new();
        loop {
            let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let Some(&unit) = units.get(i) else {
                return Ok(done);
            };
            done.push((i, run_unit(spec, population, study, unit)?));
        }
    };
    let parts: Vec<Result<Vec<(usize, StudyResult)>, PlanError>> = std::thread::scope(|scope| {
        let running: Vec<_> = (0..threads.max(1)).map(|_| scope.spawn(work)).collect();
        join_all(running)
    });
    let mut all = Vec::with_capacity(units.len());
    for part in parts {
        all.extend(part?);
    }
    all.sort_by_key(|(i, _)| *i);
    Ok(all.into_iter().map(|(_, r)| r).collect())
}

/// An effect across studies: its mean and the central 95 % of the studies' values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Effect {
    /// Mean over the studies.
    pub mean: f64,
    /// 2.5th and 97.5th percentiles over the studies: the range a lab would see.
    pub ci95: [f64; 2],
}

/// The power at one N.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PowerRow {
    /// Infants (per arm, between).
    pub n: u32,
    /// Share of studies rejecting at α.
    pub power: f64,
    /// Its Wilson 95 % interval.
    pub ci95: [f64; 2],
    /// The effect seen, where defined.
    pub effect: Option<Effect>,
    /// Studies run.
    pub studies: u32,
    /// With both arms the same policy: whether α lies inside the interval (the test's error
    /// rate under the null, shown rather than assumed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha_inside: Option<bool>,
}

/// A plan's report (`plan.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanReport {
    /// Within or between.
    pub design: Design,
    /// The outcome.
    pub outcome: PlanOutcome,
    /// The test.
    pub test: Test,
    /// Significance level.
    pub alpha: f64,
    /// The policies, effect = second − first.
    pub policies: [Policy; 2],
    /// The population, as given.
    pub population: String,
    /// Studies per N.
    pub studies: u32,
    /// The seed.
    pub seed: u64,
    /// The power sought.
    pub power_target: f64,
    /// One row per N.
    pub rows: Vec<PowerRow>,
    /// The smallest N whose power reaches the target; none if no N does.
    pub n_for_power: Option<u32>,
}

/// The report of `results` (every unit of `spec`, in order).
pub fn report(spec: &PlanSpec, results: &[StudyResult]) -> PlanReport {
    let same = spec.policies[0] == spec.policies[1];
    let rows: Vec<PowerRow> = spec
        .n
        .iter()
        .map(|&n| {
            let these: Vec<&StudyResult> = results.iter().filter(|r| r.n == n).collect();
            let rejected = these.iter().filter(|r| r.p < spec.alpha).count() as u64;
            let total = these.len() as u64;
            let ci95 = wilson95(rejected, total);
            let mut effects: Vec<f64> = these.iter().filter_map(|r| r.effect).collect();
            effects.sort_by(f64::total_cmp);
            PowerRow {
                n,
                power: rejected as f64 / total.max(1) as f64,
                ci95,
                effect: effect_of(&effects),
                studies: total as u32,
                alpha_inside: same.then(|| ci95[0] <= spec.alpha && spec.alpha <= ci95[1]),
            }
        })
        .collect();
    PlanReport {
        design: spec.design,
        outcome: spec.outcome,
        test: spec.test,
        alpha: spec.alpha,
        policies: spec.policies,
        population: spec.population.clone(),
        studies: spec.studies,
        seed: spec.seed,
        power_target: spec.power,
        n_for_power: rows.iter().find(|r| r.power >= spec.power).map(|r| r.n),
        rows,
    }
}

/// The mean and central 95 % of sorted `effects`.
fn effect_of(sorted: &[f64]) -> Option<Effect> {
    let q = |p: f64| sorted[((sorted.len() - 1) as f64 * p).round() as usize];
    (!sorted.is_empty()).then(|| Effect {
        mean: sorted.iter().sum::<f64>() / sorted.len() as f64,
        ci95: [q(0.025), q(0.975)],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_outcome_s_key_is_its_spelling_in_the_files_and_on_the_command_line() {
        use clap::ValueEnum;
        for o in PlanOutcome::value_variants() {
            let json = serde_json::to_value(o).unwrap();
            assert_eq!(json.as_str(), Some(o.key()));
            assert_eq!(o.to_possible_value().unwrap().get_name(), o.key());
        }
    }
}
