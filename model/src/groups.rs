//! An infant's peaks as one right-skewed group, or as that group plus a group of hard kicks.
//!
//! Some infants' peaks are not one mode: U07's Table 1 row (median 6.53 but Q3 24.46 and mean
//! 18.56) cannot come from one floor-shifted family — every family fits its mean 17–33 % low —
//! and the paper notes its second group of very hard kicks. [`Peaks`] is what the simulated
//! infant draws from and what the documentation's expected rewards are computed on: the main
//! group, and optionally a [`HardGroup`] holding a share of the peaks.

use super::fit::{Family, FitError, PeakDistribution};
use super::summary::Summary;
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use rand::{Rng, RngExt};
use rand_distr::Distribution;

/// The group of hard kicks: a share of the peaks with a distribution of their own.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HardGroup {
    /// Share of all peaks in this group (0..1).
    pub share: f64,
    /// Their distribution (floor-shifted like the main group's).
    pub distribution: PeakDistribution,
}

/// An infant's peak distribution: the main group and, optionally, a group of hard kicks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peaks {
    /// The main group.
    pub main: PeakDistribution,
    /// The hard kicks, if the infant has a second group.
    pub hard: Option<HardGroup>,
}

impl Peaks {
    /// One group only.
    pub fn single(main: PeakDistribution) -> Peaks {
        Peaks { main, hard: None }
    }

    /// The detection floor where the peaks start.
    pub fn floor(&self) -> f64 {
        self.main.floor
    }

    /// The groups with their shares.
    fn groups(&self) -> impl Iterator<Item = (f64, &PeakDistribution)> {
        let hard_share = self.hard.map_or(0.0, |h| h.share);
        std::iter::once((1.0 - hard_share, &self.main))
            .chain(self.hard.as_ref().map(|h| (h.share, &h.distribution)))
    }

    /// Share of peaks at or below `x`.
    pub fn cdf(&self, x: f64) -> f64 {
        self.groups().map(|(w, d)| w * d.cdf(x)).sum()
    }

    /// Probability density at `x`, per m/s².
    pub fn density(&self, x: f64) -> f64 {
        self.groups().map(|(w, d)| w * d.density(x)).sum()
    }

    /// The peak below which a share `p` of peaks lie. With two groups it lies between the
    /// groups' own quantiles and is found by bisection of the distribution function.
    pub fn quantile(&self, p: f64) -> f64 {
        let Some(hard) = self.hard else {
            return self.main.quantile(p);
        };
        let (a, b) = (self.main.quantile(p), hard.distribution.quantile(p));
        let (mut lo, mut hi) = (a.min(b), a.max(b));
        if !(lo.is_finite() && hi.is_finite()) {
            return f64::NAN;
        }
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if self.cdf(mid) < p {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// Mean peak.
    pub fn mean(&self) -> f64 {
        self.groups().map(|(w, d)| w * d.mean()).sum()
    }

    /// Standard deviation of the peaks (from the groups' second moments).
    pub fn sd(&self) -> f64 {
        let second: f64 = self
            .groups()
            .map(|(w, d)| w * (d.sd().powi(2) + d.mean().powi(2)))
            .sum();
        (second - self.mean().powi(2)).max(0.0).sqrt()
    }

    /// The typical largest of `n` peaks: the quantile at n / (n + 1).
    pub fn typical_max(&self, n: u32) -> f64 {
        self.quantile(f64::from(n) / (f64::from(n) + 1.0))
    }

    /// The Eq. 3 reward a segment at threshold θ earns on average, in the limit of many
    /// movements per segment: E[peak · 1(peak > θ)] (avgSuccAcc · countSuccHits / countHits
    /// tends to it), from the groups' closed forms.
    pub fn expected_eq3_reward(&self, theta: f64) -> f64 {
        self.groups().map(|(w, d)| w * d.mean_above(theta)).sum()
    }

    /// Relative errors against `summary`: mean, sd, q1, median, q3, max.
    pub fn errors(&self, summary: &Summary) -> [f64; 6] {
        let rel = |fit: f64, want: f64| (fit - want) / want;
        [
            rel(self.mean(), summary.mean),
            rel(self.sd(), summary.sd),
            rel(self.quantile(0.25), summary.q1),
            rel(self.quantile(0.5), summary.median),
            rel(self.quantile(0.75), summary.q3),
            rel(self.typical_max(summary.n), summary.max),
        ]
    }

    /// Fits a main group and a hard group, both of `family` and starting at `floor`, to
    /// `summary` by least squares over the same six statistics as a one-group fit. Nelder–Mead
    /// runs from a few starting splits (hard share 15 %, 30 %, 45 %); the best result is kept,
    /// and the one-group fit is returned instead if no split beats it.
    pub fn fit_two_groups(
        summary: &Summary,
        family: Family,
        floor: f64,
    ) -> Result<Peaks, FitError> {
        let one = Peaks::single(PeakDistribution::fit(summary, family, floor)?);
        // The hard group starts as the family's quartile fit to the peaks from Q3 up.
        let upper = summary.max - summary.q3;
        let hard_summary = Summary {
            q1: summary.q3,
            median: summary.q3 + 0.25 * upper,
            q3: summary.q3 + 0.5 * upper,
            ..*summary
        };
        let Ok(hard_start) = PeakDistribution::fit_quartiles(&hard_summary, family, floor) else {
            return Ok(one);
        };
        let light_summary = Summary {
            q3: summary.median + 0.5 * (summary.q3 - summary.median).min(summary.median - floor),
            ..*summary
        };
        let main_start =
            PeakDistribution::fit_quartiles(&light_summary, family, floor).unwrap_or(one.main);
        let mut best = one;
        for share in [0.15, 0.3, 0.45] {
            let start = Peaks {
                main: main_start,
                hard: Some(HardGroup {
                    share,
                    distribution: hard_start,
                }),
            };
            let candidate = least_squares(start, summary, 5, 0.2, 4000, moved_two);
            if squared_error(&candidate, summary) < squared_error(&best, summary) {
                best = candidate;
            }
        }
        best.main.check("fitted distribution")?;
        if let Some(hard) = &best.hard {
            hard.distribution.check("fitted hard group")?;
        }
        Ok(best)
    }
}

/// The fits' objective: the summed squared relative errors of [`Peaks::errors`]; infinite
/// where the parameters make no distribution or its moments do not exist.
pub(super) fn squared_error(peaks: &Peaks, summary: &Summary) -> f64 {
    let valid = |d: &PeakDistribution| {
        d.params[1].is_finite()
            && d.params[1] > 0.0
            && d.params[0].is_finite()
            && (d.family == Family::LogNormal || d.params[0] > 0.0)
    };
    let ok = valid(&peaks.main)
        && peaks
            .hard
            .is_none_or(|h| valid(&h.distribution) && h.share > 0.0 && h.share < 1.0);
    if !ok {
        return f64::INFINITY;
    }
    let e: f64 = peaks.errors(summary).iter().map(|x| x * x).sum();
    if e.is_finite() { e } else { f64::INFINITY }
}

/// `start` moved by `step`: [logit shift of the share, main group step, hard group step].
fn moved_two(start: &Peaks, step: &[f64]) -> Peaks {
    let hard = start.hard.map(|h| {
        let logit = (h.share / (1.0 - h.share)).ln() + step[0];
        HardGroup {
            share: 1.0 / (1.0 + (-logit).exp()),
            distribution: h.distribution.moved(&step[3..5]),
        }
    });
    Peaks {
        main: start.main.moved(&step[1..3]),
        hard,
    }
}

/// The least-squares problem for `argmin`: steps from `start`, applied by `moved`.
struct Squares {
    start: Peaks,
    summary: Summary,
    moved: fn(&Peaks, &[f64]) -> Peaks,
}

impl CostFunction for Squares {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, step: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok(squared_error(
            &(self.moved)(&self.start, step),
            &self.summary,
        ))
    }
}

/// The one-group fit: the quartile start refined by the least squares the two-group fit
/// uses too.
impl PeakDistribution {
    /// Fits `family` to `summary`, starting at `floor`: the quartile fit, refined by least
    /// squares over all the summary's statistics.
    pub fn fit(
        summary: &Summary,
        family: Family,
        floor: f64,
    ) -> Result<PeakDistribution, FitError> {
        let start = PeakDistribution::fit_quartiles(summary, family, floor)?;
        let fitted = start.refined(summary);
        // A degenerate fit is refused before anything is drawn from it.
        fitted.check("fitted distribution")?;
        Ok(fitted)
    }

    /// Least squares from this fit over the relative errors of [`Peaks::errors`]. Keeps this
    /// fit if the search does not improve on it.
    fn refined(self, summary: &Summary) -> PeakDistribution {
        least_squares(Peaks::single(self), summary, 2, 0.1, 2000, |p, step| {
            Peaks::single(p.main.moved(step))
        })
        .main
    }
}

/// Nelder–Mead over `dimensions` step parameters from `start` (simplex edges of `edge`, at
/// most `max_iters` iterations), the step applied by `moved`. Returns the best found, or
/// `start` if the search fails or finds nothing better: the one least-squares refinement of
/// one- and two-group fits.
pub(super) fn least_squares(
    start: Peaks,
    summary: &Summary,
    dimensions: usize,
    edge: f64,
    max_iters: u64,
    moved: fn(&Peaks, &[f64]) -> Peaks,
) -> Peaks {
    let mut simplex = vec![vec![0.0; dimensions]];
    for i in 0..dimensions {
        let mut v = vec![0.0; dimensions];
        v[i] = edge;
        simplex.push(v);
    }
    let problem = Squares {
        start,
        summary: *summary,
        moved,
    };
    let Ok(solver) = NelderMead::new(simplex).with_sd_tolerance(1e-12) else {
        return start;
    };
    let best = Executor::new(problem, solver)
        .configure(|state| state.max_iters(max_iters))
        .run()
        .ok()
        .and_then(|result| result.state().get_best_param().cloned());
    match best.map(|step| moved(&start, &step)) {
        Some(c) if squared_error(&c, summary) < squared_error(&start, summary) => c,
        _ => start,
    }
}

/// Cells of a [`PeakSampler`]'s quantile table per group.
const SAMPLER_CELLS: usize = 1024;

/// Draws from a [`Peaks`] fast: each group's quantile function is tabulated at
/// [`SAMPLER_CELLS`] equal steps of probability and read linearly between them, except in the
/// top cell, where the exact quantile keeps the tail (the hardest kicks) exact. One uniform
/// draw and a table read per peak, instead of a logarithm and an exponential: the simulated
/// infant spends most of its time drawing peaks.
#[derive(Debug, Clone)]
pub struct PeakSampler {
    peaks: Peaks,
    main: Vec<f64>,
    hard: Vec<f64>,
}

impl PeakSampler {
    /// Tabulates `peaks`.
    pub fn new(peaks: Peaks) -> PeakSampler {
        let table = |d: &PeakDistribution| {
            (0..=SAMPLER_CELLS)
                .map(|i| d.quantile(i as f64 / SAMPLER_CELLS as f64))
                .collect()
        };
        PeakSampler {
            main: table(&peaks.main),
            hard: peaks.hard.map_or_else(Vec::new, |h| table(&h.distribution)),
            peaks,
        }
    }
}

/// A draw at probability `u` from `table`, the tabulated quantiles of `d`.
fn tabulated(table: &[f64], d: &PeakDistribution, u: f64) -> f64 {
    let x = u * SAMPLER_CELLS as f64;
    let i = x as usize;
    match (table.get(i), table.get(i + 1)) {
        (Some(lo), Some(hi)) if i + 1 < SAMPLER_CELLS => lo + (x - i as f64) * (hi - lo),
        _ => d.quantile(u),
    }
}

impl Distribution<f64> for PeakSampler {
    fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let u: f64 = rng.random();
        match self.peaks.hard {
            Some(h) if rng.random_bool(h.share.clamp(0.0, 1.0)) => {
                tabulated(&self.hard, &h.distribution, u)
            }
            _ => tabulated(&self.main, &self.peaks.main, u),
        }
    }
}

impl Distribution<f64> for Peaks {
    fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        match self.hard {
            Some(h) if rng.random_bool(h.share.clamp(0.0, 1.0)) => h.distribution.sample(rng),
            _ => self.main.sample(rng),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const U07: Summary = crate::fit::U07_ROW;

    #[test]
    fn two_groups_fit_u07_far_better_than_one() {
        let one = Peaks::single(PeakDistribution::fit(&U07, Family::Weibull, 3.0).unwrap());
        let two = Peaks::fit_two_groups(&U07, Family::Weibull, 3.0).unwrap();
        let worst = |p: &Peaks| p.errors(&U07).iter().fold(0.0f64, |a, e| a.max(e.abs()));
        assert!(two.hard.is_some());
        assert!(worst(&two) < 0.1, "{:?}", two.errors(&U07));
        assert!(worst(&one) > 0.2, "{:?}", one.errors(&U07));
    }

    #[test]
    fn the_two_group_quantile_inverts_the_distribution_function() {
        let two = Peaks::fit_two_groups(&U07, Family::Weibull, 3.0).unwrap();
        for p in [0.01, 0.25, 0.5, 0.75, 0.99] {
            assert!((two.cdf(two.quantile(p)) - p).abs() < 1e-9, "{p}");
        }
    }

    #[test]
    fn the_fast_sampler_keeps_every_levels_expected_reward() {
        let two = Peaks::fit_two_groups(&U07, Family::Weibull, 3.0).unwrap();
        let one = Peaks::single(PeakDistribution {
            family: Family::Weibull,
            floor: 3.0,
            params: [0.66, 2.17],
        });
        for (peaks, gamma) in [
            (two, [3.82, 7.58, 16.55, 31.77, 56.99]),
            (one, [3.41, 4.97, 7.88, 12.21, 20.87]),
        ] {
            let sampler = PeakSampler::new(peaks);
            let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(5);
            let xs: Vec<f64> = (0..1_000_000).map(|_| sampler.sample(&mut rng)).collect();
            assert!(xs.iter().all(|x| *x >= 3.0));
            for theta in gamma {
                let drawn = xs.iter().filter(|x| **x > theta).sum::<f64>() / xs.len() as f64;
                let exact = peaks.expected_eq3_reward(theta);
                assert!(
                    (drawn - exact).abs() / exact < 0.01,
                    "θ {theta}: {drawn} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn samples_follow_both_groups() {
        let two = Peaks::fit_two_groups(&U07, Family::Weibull, 3.0).unwrap();
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
        let mut xs: Vec<f64> = (0..40_000).map(|_| two.sample(&mut rng)).collect();
        xs.sort_by(f64::total_cmp);
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!((mean - two.mean()).abs() / two.mean() < 0.03, "{mean}");
        for p in [0.25, 0.5, 0.75] {
            let q = xs[(p * xs.len() as f64) as usize];
            assert!(
                (q - two.quantile(p)).abs() / two.quantile(p) < 0.04,
                "{p}: {q}"
            );
        }
    }
}
