//! Simulation-based calibration of `infer` (Talts et al. 2018): θ* drawn from the prior,
//! data made with it, the posterior from the data; over many datasets θ*'s rank among the
//! posterior's draws is uniform, and a 90 % interval holds θ* nine times in ten, exactly when
//! the inference is right for that prior. `contingency calibrate` and the bench
//! `infer_calibration` both count with this module.

use super::Posterior;
use super::params::{Prior, PriorKind, Space};
use crate::adaptation::interval::wilson95;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Posterior draws θ*'s rank is taken among.
pub const RANK_DRAWS: usize = 99;
/// Bins of the ranks for the χ² test.
const RANK_BINS: usize = 10;
/// The 95 % point of χ² with 9 degrees of freedom: rank χ² above it says the ranks are not
/// uniform.
pub const CHI2_95_9DF: f64 = 16.919;

/// θ* for dataset `seed`: uniform shares of each prior's mass, as the infant uses the
/// values (patience whole).
pub fn truth(space: &Space, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7A17_0E5D);
    let z: Vec<f64> = space
        .priors
        .iter()
        .map(|_| {
            let u: f64 = rng.random_range(1e-9..1.0 - 1e-9);
            (u / (1.0 - u)).ln()
        })
        .collect();
    space.values(&z)
}

/// What one dataset's posterior said of one parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParamOutcome {
    /// θ*.
    pub truth: f64,
    /// The posterior median.
    pub median: f64,
    /// The central 90 % interval.
    pub ci90: [f64; 2],
    /// θ*'s rank among [`RANK_DRAWS`] draws taken evenly (ties split at random).
    pub rank: u32,
    /// Whether `infer` would call the parameter informed by these data.
    pub informed: bool,
}

impl ParamOutcome {
    /// Whether the 90 % interval holds θ*.
    pub fn covered(&self) -> bool {
        self.ci90[0] <= self.truth && self.truth <= self.ci90[1]
    }
}

/// Each parameter's outcome for `truth` under `posterior`, in the space's order; ties of a
/// whole-number parameter are split by `seed`'s stream, as SBC prescribes.
pub fn outcomes(posterior: &Posterior, truth: &[f64], seed: u64) -> Vec<ParamOutcome> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5BC0_4A4C);
    let every = (posterior.draws.len() / RANK_DRAWS).max(1);
    posterior
        .estimates()
        .iter()
        .enumerate()
        .map(|(j, (_, estimate))| {
            let t = truth[j];
            let ranked: Vec<f64> = posterior
                .draws
                .iter()
                .step_by(every)
                .take(RANK_DRAWS)
                .map(|d| d[j])
                .collect();
            let below = ranked.iter().filter(|v| **v < t).count();
            let ties = ranked.iter().filter(|v| **v == t).count();
            let rank = below
                + if ties > 0 {
                    rng.random_range(0..=ties)
                } else {
                    0
                };
            ParamOutcome {
                truth: t,
                median: estimate.median,
                ci90: estimate.ci90,
                rank: rank as u32,
                informed: estimate.informed,
            }
        })
        .collect()
}

/// One parameter over every dataset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParamSummary {
    /// Share of datasets whose 90 % interval held θ*.
    pub coverage90: f64,
    /// Its Wilson 95 % interval.
    pub coverage90_ci95: [f64; 2],
    /// χ² of the ranks in 10 bins (9 df; [`CHI2_95_9DF`] its 95 % point).
    pub rank_chi2: f64,
    /// Whether the ranks pass: χ² below its 95 % point.
    pub ranks_uniform: bool,
    /// Mean of median − θ*, on the prior's scale (`bias_scale`).
    pub bias: f64,
    /// Its standard error.
    pub bias_se: f64,
    /// `log` (a log-uniform prior: ln median − ln θ*) or `linear`.
    pub bias_scale: &'static str,
    /// Share of datasets in which `infer` called it informed.
    pub informed_share: f64,
    /// The 90 % coverage among those datasets (none if none): the "informed" rule's check.
    pub coverage90_informed: Option<f64>,
}

/// Each parameter summarised over `datasets` (each one's outcomes in the order of
/// `priors`, the estimated parameters' priors).
pub fn summarise(priors: &[Prior], datasets: &[Vec<ParamOutcome>]) -> Vec<ParamSummary> {
    priors
        .iter()
        .enumerate()
        .map(|(j, prior)| {
            let of: Vec<ParamOutcome> = datasets.iter().filter_map(|d| d.get(j).copied()).collect();
            summary(&of, prior.kind == PriorKind::LogUniform)
        })
        .collect()
}

/// One parameter's summary over its outcomes `of`; `log`: bias on the log scale.
fn summary(of: &[ParamOutcome], log: bool) -> ParamSummary {
    let n = of.len().max(1) as f64;
    let covered = of.iter().filter(|o| o.covered()).count() as u64;
    let errors: Vec<f64> = of
        .iter()
        .map(|o| {
            if log {
                (o.median / o.truth).ln()
            } else {
                o.median - o.truth
            }
        })
        .collect();
    let bias = errors.iter().sum::<f64>() / n;
    let var = errors.iter().map(|e| (e - bias).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let informed: Vec<&ParamOutcome> = of.iter().filter(|o| o.informed).collect();
    let rank_chi2 = chi2(of);
    ParamSummary {
        coverage90: covered as f64 / n,
        coverage90_ci95: wilson95(covered, of.len() as u64),
        rank_chi2,
        ranks_uniform: rank_chi2 < CHI2_95_9DF,
        bias,
        bias_se: (var / n).sqrt(),
        bias_scale: if log { "log" } else { "linear" },
        informed_share: informed.len() as f64 / n,
        coverage90_informed: (!informed.is_empty()).then(|| {
            informed.iter().filter(|o| o.covered()).count() as f64 / informed.len() as f64
        }),
    }
}

/// χ² of the ranks in [`RANK_BINS`] equal bins against the uniform.
fn chi2(of: &[ParamOutcome]) -> f64 {
    let mut bins = [0usize; RANK_BINS];
    for o in of {
        bins[(o.rank as usize * RANK_BINS / (RANK_DRAWS + 1)).min(RANK_BINS - 1)] += 1;
    }
    let expected = of.len().max(1) as f64 / RANK_BINS as f64;
    bins.iter()
        .map(|&o| (o as f64 - expected).powi(2) / expected)
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(truth: f64, median: f64, rank: u32) -> ParamOutcome {
        ParamOutcome {
            truth,
            median,
            ci90: [median - 1.0, median + 1.0],
            rank,
            informed: rank.is_multiple_of(2),
        }
    }

    #[test]
    fn uniform_ranks_and_a_centred_median_pass_and_a_biased_one_does_not() {
        // Ranks 0..=99 once each: every bin holds 10 of 100, χ² 0.
        let fair: Vec<ParamOutcome> = (0..100).map(|r| outcome(5.0, 5.0, r)).collect();
        let s = summary(&fair, false);
        assert_eq!(s.rank_chi2, 0.0);
        assert!(s.ranks_uniform && s.coverage90 == 1.0 && s.bias == 0.0);
        assert_eq!(s.informed_share, 0.5);
        // Every rank in the bottom bin, θ* outside every interval, the medians 2 high.
        let low: Vec<ParamOutcome> = (0..100).map(|r| outcome(5.0, 7.0, r % 10)).collect();
        let s = summary(&low, false);
        assert!(!s.ranks_uniform && s.rank_chi2 > 800.0, "{s:?}");
        assert_eq!(s.coverage90, 0.0);
        assert!((s.bias - 2.0).abs() < 1e-12 && s.bias_se < 1e-12);
        assert!(s.coverage90_ci95[1] < 0.05);
        // On the log scale, a median e times θ* is a bias of 1.
        let log: Vec<ParamOutcome> = (0..10)
            .map(|r| outcome(2.0, 2.0 * std::f64::consts::E, r))
            .collect();
        assert!((summary(&log, true).bias - 1.0).abs() < 1e-12);
    }
}
