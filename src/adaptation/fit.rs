//! Peak distributions fitted to summary statistics, for infants whose raw peaks are not at
//! hand (the paper's Table 1 gives N, mean, sd, min, quartiles and max only).
//!
//! Peaks below the detection floor are never seen, so every family is shifted to start at the
//! floor: peak = floor + Y. Each family is fitted to the quartiles, which a right-skewed,
//! heavy-tailed sample pins down far better than its mean and sd; how well the fit then
//! reproduces the mean, sd and max is what tells the families apart.
//!
//! - log-normal: σ from the inter-quartile ratio, μ from the median (closed form);
//! - Weibull: shape k from the quartiles, scale from the median (closed form);
//! - gamma: shape from the quartile ratio (bisection: the ratio falls as the shape grows),
//!   rate from the median.

use rand::Rng;
use rand_distr::Distribution;
use statrs::distribution::{ContinuousCDF, Gamma, LogNormal, Weibull};
use statrs::statistics::Distribution as Moments;

/// The summary statistics of a sample of peaks, as in Table 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Number of peaks.
    pub n: u32,
    /// Mean, m/s².
    pub mean: f64,
    /// Standard deviation, m/s².
    pub sd: f64,
    /// First quartile, m/s².
    pub q1: f64,
    /// Median, m/s².
    pub median: f64,
    /// Third quartile, m/s².
    pub q3: f64,
    /// Largest peak, m/s².
    pub max: f64,
}

/// A family of right-skewed distributions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Family {
    /// Log-normal.
    LogNormal,
    /// Gamma.
    Gamma,
    /// Weibull.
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

/// A fitted, floor-shifted distribution of peaks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakDistribution {
    /// The family.
    pub family: Family,
    /// Where the distribution starts: the detection floor, m/s².
    pub floor: f64,
    /// The family's two parameters: (μ, σ) for log-normal, (shape, rate) for gamma,
    /// (shape, scale) for Weibull.
    pub params: [f64; 2],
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
    /// Fits `family` to the quartiles of `summary`, starting at `floor`.
    pub fn fit(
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

    /// The typical largest of `n` peaks: the quantile at n / (n + 1).
    pub fn typical_max(&self, n: u32) -> f64 {
        self.quantile(f64::from(n) / (f64::from(n) + 1.0))
    }

    /// Relative errors of the fit against `summary`: mean, sd, q1, median, q3, max.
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
}

impl Distribution<f64> for PeakDistribution {
    fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        // Inverse-transform sampling keeps one code path for every family.
        let u: f64 = rand::RngExt::random_range(rng, f64::EPSILON..1.0);
        self.quantile(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The summary a distribution has exactly (mean and sd from the distribution).
    fn exact_summary(d: &PeakDistribution) -> Summary {
        Summary {
            n: 300,
            mean: d.mean(),
            sd: d.sd(),
            q1: d.quantile(0.25),
            median: d.quantile(0.5),
            q3: d.quantile(0.75),
            max: d.typical_max(300),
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
                fitted
                    .errors(&exact_summary(&truth))
                    .iter()
                    .all(|e| e.abs() < 1e-6)
            );
        }
    }

    #[test]
    fn a_table_1_row_is_fitted_at_its_median_and_quartile_ratio_in_every_family() {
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
            let d = PeakDistribution::fit(&u05, family, 3.0).unwrap();
            assert!((d.quantile(0.5) - u05.median).abs() < 1e-9, "{family:?}");
            let fitted = (d.quantile(0.75) - 3.0) / (d.quantile(0.25) - 3.0);
            assert!(
                (fitted - ratio).abs() / ratio < 1e-6,
                "{family:?}: {fitted} vs {ratio}"
            );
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
