//! Peak distributions fitted to summary statistics, for infants whose raw peaks are not at
//! hand (the paper's Table 1 gives N, mean, sd, min, quartiles and max only).
//!
//! Peaks below the detection floor are never seen, so every family is shifted to start at the
//! floor: peak = floor + Y. A fit has two stages:
//!
//! 1. a closed-form start from the quartiles: log-normal σ from the inter-quartile ratio and μ
//!    from the median; Weibull shape from the quartiles and scale from the median; gamma shape
//!    from the quartile ratio (bisection: the ratio falls as the shape grows), rate from the
//!    median;
//! 2. least squares from there (Nelder–Mead on the log-parameters, `argmin`) over the relative
//!    errors of mean, sd, the three quartiles and the typical maximum of N peaks, so the fit
//!    matches every statistic of the summary as well as the family can.

use super::limits::Invalid;
use super::summary::Summary;
use rand::Rng;
use rand_distr::Distribution;
use statrs::distribution::{Continuous, ContinuousCDF, Gamma, LogNormal, Weibull};
use statrs::statistics::Distribution as Moments;

/// A family of right-skewed distributions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Family {
    /// Log-normal.
    #[serde(rename = "lognormal")]
    LogNormal,
    /// Gamma.
    #[serde(rename = "gamma")]
    Gamma,
    /// Weibull.
    #[serde(rename = "weibull")]
    Weibull,
}

impl Family {
    /// Every family compared.
    pub const ALL: [Family; 3] = [Family::LogNormal, Family::Gamma, Family::Weibull];

    /// The spelling in profiles and reports.
    pub const fn name(self) -> &'static str {
        match self {
            Family::LogNormal => "lognormal",
            Family::Gamma => "gamma",
            Family::Weibull => "weibull",
        }
    }
}

/// Why a summary cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// The fit is no distribution its family has (a summary only a degenerate one fits).
    #[error("the fitted profile is not valid: {0}")]
    Invalid(#[from] Invalid),
    /// The quartiles are not above the floor and increasing.
    #[error("need floor {floor} < q1 {q1} < median {median} < q3 {q3}")]
    BadQuartiles {
        /// Detection floor.
        floor: f64,
        /// First quartile.
        q1: f64,
        /// Median.
        median: f64,
        /// Third quartile.
        q3: f64,
    },
}

/// A fitted, floor-shifted distribution of peaks. Outside this crate one is made only by
/// [`PeakDistribution::new`] or a fit, both checked ([`PeakDistribution::check`]); a
/// profile's is checked when the profile is read, so drawing from any never meets
/// parameters its family does not take.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeakDistribution {
    /// The family.
    pub(crate) family: Family,
    /// Where the distribution starts: the detection floor, m/s².
    pub(crate) floor: f64,
    /// The family's two parameters: (μ, σ) for log-normal, (shape, rate) for gamma,
    /// (shape, scale) for Weibull.
    #[serde(deserialize_with = "crate::exact_array")]
    pub(crate) params: [f64; 2],
}

impl PeakDistribution {
    /// A distribution of `family` from `floor` with `params`, checked as a profile's
    /// `distribution` is.
    pub fn new(family: Family, floor: f64, params: [f64; 2]) -> Result<PeakDistribution, Invalid> {
        let d = PeakDistribution {
            family,
            floor,
            params,
        };
        d.check("distribution")?;
        Ok(d)
    }

    /// The family.
    pub fn family(&self) -> Family {
        self.family
    }

    /// Where the distribution starts: the detection floor, m/s².
    pub fn floor(&self) -> f64 {
        self.floor
    }

    /// The family's two parameters.
    pub fn params(&self) -> [f64; 2] {
        self.params
    }

    /// The rules a stored distribution must meet before anything is drawn from it, each
    /// naming the key under `key` (e.g. `distribution`): a floor that is a peak (0 to
    /// 2000 m/s²); for log-normal a finite μ and a positive σ, for gamma and Weibull two
    /// positive parameters; and a 99.9th percentile of at most 2000 m/s².
    pub fn check(&self, key: &str) -> Result<(), Invalid> {
        crate::limits::check_peak(&format!("{key}.floor"), self.floor)?;
        let [p, q] = self.params;
        let (first, second) = match self.family {
            Family::LogNormal => ("μ", "σ"),
            Family::Gamma => ("shape", "rate"),
            Family::Weibull => ("shape", "scale"),
        };
        let first_ok = match self.family {
            Family::LogNormal => p.is_finite(),
            Family::Gamma | Family::Weibull => p.is_finite() && p > 0.0,
        };
        if !first_ok {
            let must = match self.family {
                Family::LogNormal => "finite",
                Family::Gamma | Family::Weibull => "finite and positive",
            };
            return Err(Invalid::Parameter {
                key: key.to_owned(),
                index: 0,
                value: p,
                family: self.family.name(),
                name: first,
                must,
            });
        }
        if !(q.is_finite() && q > 0.0) {
            return Err(Invalid::Parameter {
                key: key.to_owned(),
                index: 1,
                value: q,
                family: self.family.name(),
                name: second,
                must: "finite and positive",
            });
        }
        // A tail no infant kicks: nine peaks in ten thousand above what any sensor reads.
        let tail = self.quantile(0.999);
        if !(tail.is_finite() && tail <= crate::limits::MAX_PEAK_MPS2) {
            return Err(Invalid::Tail {
                key: key.to_owned(),
                params: self.params,
                tail,
            });
        }
        Ok(())
    }
}

/// The family's distribution of Y = peak − floor.
enum Shape {
    LogNormal(LogNormal),
    Gamma(Gamma),
    Weibull(Weibull),
}

impl Shape {
    fn inverse_cdf(&self, p: f64) -> f64 {
        match self {
            Shape::LogNormal(d) => d.inverse_cdf(p),
            Shape::Gamma(d) => d.inverse_cdf(p),
            Shape::Weibull(d) => d.inverse_cdf(p),
        }
    }
}

/// Standard normal quantile at 0.75.
const Z75: f64 = 0.674_489_750_196_081_7;

impl PeakDistribution {
    /// Fits `family` to the quartiles of `summary` alone (closed form, or bisection for gamma).
    pub fn fit_quartiles(
        summary: &Summary,
        family: Family,
        floor: f64,
    ) -> Result<PeakDistribution, FitError> {
        let (a, m, b) = (
            summary.q1 - floor,
            summary.median - floor,
            summary.q3 - floor,
        );
        if !(a > 0.0 && m > a && b > m) {
            return Err(FitError::BadQuartiles {
                floor,
                q1: summary.q1,
                median: summary.median,
                q3: summary.q3,
            });
        }
        let params = match family {
            Family::LogNormal => [m.ln(), (b.ln() - a.ln()) / (2.0 * Z75)],
            Family::Weibull => {
                // F(x) = 1 − exp(−(x/λ)^k): ln(−ln(1 − p)) = k·ln x − k·ln λ.
                let log_hazard = |p: f64| (-(1.0 - p).ln()).ln();
                let k = (log_hazard(0.75) - log_hazard(0.25)) / (b.ln() - a.ln());
                [k, m / 2f64.ln().powf(1.0 / k)]
            }
            Family::Gamma => {
                let ratio = |shape: f64| {
                    let g = Gamma::new(shape, 1.0).expect("positive shape");
                    g.inverse_cdf(0.75) / g.inverse_cdf(0.25)
                };
                let target = b / a;
                let (mut lo, mut hi) = (0.02f64, 500.0f64);
                for _ in 0..200 {
                    let mid = (lo * hi).sqrt();
                    if ratio(mid) > target {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                let shape = (lo * hi).sqrt();
                let unit = Gamma::new(shape, 1.0).expect("positive shape");
                [shape, unit.inverse_cdf(0.5) / m]
            }
        };
        Ok(PeakDistribution {
            family,
            floor,
            params,
        })
    }

    /// The family's distribution. Its parameters were checked: every distribution made
    /// outside this crate is ([`PeakDistribution::new`], the fits, a profile's when read), and
    /// the least-squares search's trial points are validated before anything is drawn from
    /// them ([`crate::groups`]'s `squared_error`).
    fn shape(&self) -> Shape {
        let [p, q] = self.params;
        match self.family {
            Family::LogNormal => Shape::LogNormal(LogNormal::new(p, q).expect("fitted σ > 0")),
            Family::Gamma => Shape::Gamma(Gamma::new(p, q).expect("fitted parameters > 0")),
            Family::Weibull => Shape::Weibull(Weibull::new(p, q).expect("fitted parameters > 0")),
        }
    }

    /// The peak below which a share `p` of peaks lie.
    pub fn quantile(&self, p: f64) -> f64 {
        self.floor + self.shape().inverse_cdf(p)
    }

    /// Mean peak.
    pub fn mean(&self) -> f64 {
        let m = match self.shape() {
            Shape::LogNormal(d) => d.mean(),
            Shape::Gamma(d) => d.mean(),
            Shape::Weibull(d) => d.mean(),
        };
        self.floor + m.unwrap_or(f64::NAN)
    }

    /// Standard deviation of the peaks.
    pub fn sd(&self) -> f64 {
        let s = match self.shape() {
            Shape::LogNormal(d) => d.std_dev(),
            Shape::Gamma(d) => d.std_dev(),
            Shape::Weibull(d) => d.std_dev(),
        };
        s.unwrap_or(f64::NAN)
    }

    /// E[peak · 1(peak > θ)], in closed form: floor · P(Y > t) + E[Y · 1(Y > t)] with
    /// t = θ − floor, where the partial mean is λ Γ(1 + 1/k) Q(1 + 1/k, (t/λ)^k) for Weibull,
    /// (shape / rate) Q(shape + 1, rate · t) for gamma (Q the regularised upper incomplete
    /// gamma function) and e^(μ + σ²/2) Φ((μ + σ² − ln t) / σ) for log-normal.
    pub fn mean_above(&self, theta: f64) -> f64 {
        use statrs::function::erf::erfc;
        use statrs::function::gamma::{checked_gamma_ur, gamma};
        let t = theta - self.floor;
        if t <= 0.0 {
            return self.mean();
        }
        let upper = |a: f64, x: f64| checked_gamma_ur(a, x).unwrap_or(0.0);
        let [p, q] = self.params;
        let (share, partial) = match self.family {
            Family::Weibull => {
                let z = (t / q).powf(p);
                let a = 1.0 + 1.0 / p;
                ((-z).exp(), q * gamma(a) * upper(a, z))
            }
            Family::Gamma => (upper(p, q * t), p / q * upper(p + 1.0, q * t)),
            Family::LogNormal => {
                let z = (t.ln() - p) / q;
                let tail = |x: f64| 0.5 * erfc(x / std::f64::consts::SQRT_2);
                (tail(z), (p + q * q / 2.0).exp() * tail(z - q))
            }
        };
        self.floor * share + partial
    }

    /// Share of peaks at or below `x`.
    pub fn cdf(&self, x: f64) -> f64 {
        let y = x - self.floor;
        if y <= 0.0 {
            return 0.0;
        }
        match self.shape() {
            Shape::LogNormal(d) => d.cdf(y),
            Shape::Gamma(d) => d.cdf(y),
            Shape::Weibull(d) => d.cdf(y),
        }
    }

    /// Probability density at `x`, per m/s².
    pub fn density(&self, x: f64) -> f64 {
        let y = x - self.floor;
        if y <= 0.0 {
            return 0.0;
        }
        match self.shape() {
            Shape::LogNormal(d) => d.pdf(y),
            Shape::Gamma(d) => d.pdf(y),
            Shape::Weibull(d) => d.pdf(y),
        }
    }
}

impl PeakDistribution {
    /// The distribution `step` away from this one: each parameter scaled by e^step, but the
    /// log-normal μ shifted by step, since it may be of any sign.
    pub fn moved(&self, step: &[f64]) -> PeakDistribution {
        let mut params = self.params;
        for (i, (p, s)) in params.iter_mut().zip(step).enumerate() {
            if self.family == Family::LogNormal && i == 0 {
                *p += s;
            } else {
                *p *= s.exp();
            }
        }
        PeakDistribution { params, ..*self }
    }
}

impl Distribution<f64> for PeakDistribution {
    /// Draws with `rand_distr`'s samplers (statrs parameterises alike: log-normal (μ, σ),
    /// gamma (shape, rate)); a parameter set no sampler accepts draws the floor. Weibull is
    /// drawn as λ · E^(1/k) with E standard exponential (ziggurat), computed as
    /// λ · exp(ln E / k): the same distribution as `rand_distr::Weibull`'s
    /// λ · (−ln U)^(1/k), without its `powf`, which dominated the simulated infant's time.
    fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let [p, q] = self.params;
        let y = match self.family {
            Family::LogNormal => rand_distr::LogNormal::new(p, q)
                .map(|d| d.sample(rng))
                .map_err(|_| ()),
            Family::Gamma => rand_distr::Gamma::new(p, 1.0 / q)
                .map(|d| d.sample(rng))
                .map_err(|_| ()),
            Family::Weibull if p > 0.0 && q > 0.0 => {
                let e: f64 = rand_distr::Exp1.sample(rng);
                Ok(q * (e.ln() / p).exp())
            }
            Family::Weibull => Err(()),
        };
        self.floor + y.unwrap_or(0.0)
    }
}

/// U07's row of Table 1, for the tests of the fits.
#[cfg(test)]
pub(super) const U07_ROW: Summary = Summary {
    n: 273,
    mean: 18.56,
    sd: 22.72,
    q1: 4.12,
    median: 6.53,
    q3: 24.46,
    max: 94.92,
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::groups::Peaks;

    /// The summary a distribution has exactly (mean and sd from the distribution).
    fn exact_summary(d: &PeakDistribution) -> Summary {
        Summary {
            n: 300,
            mean: d.mean(),
            sd: d.sd(),
            q1: d.quantile(0.25),
            median: d.quantile(0.5),
            q3: d.quantile(0.75),
            max: Peaks::single(*d).typical_max(300),
        }
    }

    #[test]
    fn each_family_recovers_its_own_parameters_from_its_quartiles() {
        let truths = [
            PeakDistribution {
                family: Family::LogNormal,
                floor: 3.0,
                params: [1.0, 0.9],
            },
            PeakDistribution {
                family: Family::Gamma,
                floor: 3.0,
                params: [0.8, 0.2],
            },
            PeakDistribution {
                family: Family::Weibull,
                floor: 3.0,
                params: [0.9, 5.0],
            },
        ];
        for truth in truths {
            let fitted = PeakDistribution::fit(&exact_summary(&truth), truth.family, 3.0).unwrap();
            for (f, t) in fitted.params.iter().zip(truth.params) {
                assert!(
                    (f - t).abs() / t < 1e-6,
                    "{:?}: {:?}",
                    truth.family,
                    fitted.params
                );
            }
            assert!(
                Peaks::single(fitted)
                    .errors(&exact_summary(&truth))
                    .iter()
                    .all(|e| e.abs() < 1e-6)
            );
        }
    }

    #[test]
    fn the_quartile_start_meets_the_median_and_quartile_ratio_in_every_family() {
        // U05 of the paper's Table 1.
        let u05 = Summary {
            n: 311,
            mean: 5.95,
            sd: 4.20,
            q1: 3.60,
            median: 4.38,
            q3: 6.44,
            max: 38.11,
        };
        let ratio = (u05.q3 - 3.0) / (u05.q1 - 3.0);
        for family in Family::ALL {
            let d = PeakDistribution::fit_quartiles(&u05, family, 3.0).unwrap();
            assert!((d.quantile(0.5) - u05.median).abs() < 1e-9, "{family:?}");
            let fitted = (d.quantile(0.75) - 3.0) / (d.quantile(0.25) - 3.0);
            assert!(
                (fitted - ratio).abs() / ratio < 1e-6,
                "{family:?}: {fitted} vs {ratio}"
            );
        }
    }

    #[test]
    fn least_squares_improves_on_the_quartile_start() {
        let u07 = U07_ROW;
        for family in Family::ALL {
            let start = PeakDistribution::fit_quartiles(&u07, family, 3.0).unwrap();
            let fitted = PeakDistribution::fit(&u07, family, 3.0).unwrap();
            let sq = |d: &PeakDistribution| {
                Peaks::single(*d)
                    .errors(&u07)
                    .iter()
                    .map(|e| e * e)
                    .sum::<f64>()
            };
            assert!(
                sq(&fitted) < 0.5 * sq(&start),
                "{family:?}: {} vs {}",
                sq(&fitted),
                sq(&start)
            );
        }
    }

    #[test]
    fn u01s_published_thresholds_are_recovered_from_its_table_1_row() {
        // The paper: U01's Γ comes back within a few percent from a distribution fitted to
        // its summary. k-means over 655 evenly spaced quantiles (U01's N) of the fit.
        let u01 = Summary {
            n: 655,
            mean: 11.20,
            sd: 9.65,
            q1: 4.98,
            median: 8.53,
            q3: 13.77,
            max: 87.39,
        };
        // Measured for the three families (centres of the quartile fit, then of least
        // squares): gamma [5.16 10.96 18.55 29.25 47.17] / [5.06 11.93 21.26 34.64 57.20],
        // Weibull [5.24 11.28 19.27 30.67 50.06] / [5.21 12.19 21.97 36.52 62.06], log-normal
        // far off in both. The gamma quartile fit comes closest: every centre within 11 %,
        // shares within 2 points.
        let d = PeakDistribution::fit_quartiles(&u01, Family::Gamma, 3.0).unwrap();
        let n = 655;
        let grid: Vec<f64> = (0..n)
            .map(|i| d.quantile((i as f64 + 0.5) / n as f64))
            .collect();
        let clusters = crate::kmeans::kmeans_1d(&grid, 5).unwrap();
        let published = [4.97, 10.81, 17.32, 28.89, 52.56];
        let shares = [0.47, 0.29, 0.15, 0.06, 0.02];
        for (got, want) in clusters.centers.iter().zip(published) {
            assert!((got - want).abs() / want < 0.11, "{:?}", clusters.centers);
        }
        for (got, want) in clusters.shares().iter().zip(shares) {
            assert!((got - want).abs() < 0.02, "{:?}", clusters.shares());
        }
    }

    #[test]
    fn samples_follow_the_fitted_quartiles() {
        let d = PeakDistribution {
            family: Family::Gamma,
            floor: 3.0,
            params: [0.8, 0.2],
        };
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
        let mut xs: Vec<f64> = (0..20_000).map(|_| d.sample(&mut rng)).collect();
        xs.sort_by(f64::total_cmp);
        assert!(xs[0] >= 3.0);
        let q = |p: f64| xs[(p * xs.len() as f64) as usize];
        for p in [0.25, 0.5, 0.75] {
            assert!((q(p) - d.quantile(p)).abs() / d.quantile(p) < 0.03, "{p}");
        }
    }

    #[test]
    fn the_closed_form_reward_matches_integration_over_quantiles() {
        let families = [
            (Family::LogNormal, [1.0, 0.9]),
            (Family::Gamma, [0.8, 0.2]),
            (Family::Weibull, [0.66, 2.17]),
        ];
        for (family, params) in families {
            let d = PeakDistribution {
                family,
                floor: 3.0,
                params,
            };
            const N: usize = 200_000;
            for theta in [2.0, 3.41, 4.97, 7.88, 12.21, 20.87] {
                let numeric = (0..N)
                    .map(|i| d.quantile((i as f64 + 0.5) / N as f64))
                    .filter(|x| *x > theta)
                    .sum::<f64>()
                    / N as f64;
                let closed = d.mean_above(theta);
                assert!(
                    (closed - numeric).abs() / numeric < 2e-3,
                    "{family:?} θ {theta}: {closed} vs {numeric}"
                );
            }
        }
    }

    #[test]
    fn quartiles_at_or_below_the_floor_are_refused() {
        let bad = Summary {
            n: 10,
            mean: 4.0,
            sd: 1.0,
            q1: 2.9,
            median: 3.5,
            q3: 4.0,
            max: 9.0,
        };
        assert!(matches!(
            PeakDistribution::fit(&bad, Family::Gamma, 3.0),
            Err(FitError::BadQuartiles { .. })
        ));
    }
}

#[cfg(test)]
mod table1 {
    use super::*;
    use crate::groups::Peaks;

    #[test]
    #[ignore = "prints the fit errors of Table 1 for the documentation"]
    fn print_fit_errors() {
        let rows = [
            ("U01", 655, 11.20, 9.65, 4.98, 8.53, 13.77, 87.39),
            ("U02", 417, 9.77, 8.06, 4.30, 6.31, 12.51, 45.66),
            ("U03", 166, 6.63, 7.01, 3.47, 4.57, 7.056, 55.74),
            ("U04", 326, 9.51, 8.61, 4.21, 5.87, 11.15, 63.49),
            ("U05", 311, 5.95, 4.20, 3.60, 4.38, 6.44, 38.11),
            ("U06", 499, 8.98, 8.69, 4.20, 5.78, 9.38, 72.41),
            ("U07", 273, 18.56, 22.72, 4.12, 6.53, 24.46, 94.92),
            ("U08", 359, 7.11, 6.16, 3.85, 4.98, 7.88, 48.26),
        ];
        let summaries = rows.map(|(id, n, mean, sd, q1, median, q3, max)| {
            let s = Summary {
                n,
                mean,
                sd,
                q1,
                median,
                q3,
                max,
            };
            (id, s)
        });
        for family in Family::ALL {
            let mut sum = [0.0f64; 6];
            for (id, s) in &summaries {
                let d = PeakDistribution::fit(s, family, 3.0).unwrap();
                let e = Peaks::single(d).errors(s);
                println!(
                    "{} {id} params {:.4?} mean {:+.1}% sd {:+.1}% q1 {:+.1}% med {:+.1}% q3 {:+.1}% max {:+.1}%",
                    family.name(),
                    d.params,
                    e[0] * 100.0,
                    e[1] * 100.0,
                    e[2] * 100.0,
                    e[3] * 100.0,
                    e[4] * 100.0,
                    e[5] * 100.0
                );
                for (a, x) in sum.iter_mut().zip(e) {
                    *a += x.abs() / 8.0;
                }
            }
            println!(
                "{} mean |error| {:.1?}",
                family.name(),
                sum.map(|x| x * 100.0)
            );
        }
        for (id, s) in &summaries {
            let two = Peaks::fit_two_groups(s, Family::Weibull, 3.0).unwrap();
            let e = two.errors(s).map(|x| x * 100.0);
            println!(
                "two groups {id}: hard share {:?} errors mean {:+.1}% sd {:+.1}% q1 {:+.1}% med {:+.1}% q3 {:+.1}% max {:+.1}%",
                two.hard.map(|h| (h.share, h.distribution.params)),
                e[0],
                e[1],
                e[2],
                e[3],
                e[4],
                e[5]
            );
        }
        let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/infants");
        for i in 1..=8 {
            let p = crate::profile::Profile::load(&dir.join(format!("U0{i}.toml"))).unwrap();
            let r = p
                .thresholds
                .values
                .map(|t| p.peaks().expected_eq3_reward(t));
            println!(
                "expected Eq.3 reward U0{i} at {:?}: {:.2?}",
                p.thresholds.values, r
            );
        }
    }
}
