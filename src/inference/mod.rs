//! The simulated infant's parameters measured from recorded sessions (`contingency infer`):
//! an exact likelihood ([`likelihood`]), named priors ([`params`]), a tempered sequential
//! Monte Carlo sampler ([`smc`]), and a posterior predictive check ([`ppc`]) on sessions the
//! simulated infant lives with the posterior's values ([`simulate`]). docs/inference.md says
//! why this method, and how well it is calibrated.

pub mod calibration;
pub mod likelihood;
pub mod params;
pub mod ppc;
pub mod sessions;
pub mod simulate;
pub mod smc;

use params::{Param, Prior, Space, whole_number};
use serde::Serialize;
use sessions::Session;

/// Posterior draws simulated for the predictive check.
const PPC_DRAWS: usize = 200;

/// A parameter whose posterior 90 % interval holds at least this share of the prior's 90 %
/// (in prior mass) is reported as not informed by the data.
pub const UNINFORMED_SHARE: f64 = 0.75;

/// The posterior of one infant's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Posterior {
    /// What was estimated, over which profile.
    pub space: Space,
    /// The dead time after each movement the data show, s.
    pub dead_s: f64,
    /// Each draw's values, in `space.params`' order.
    pub draws: Vec<Vec<f64>>,
    /// Share of the sampler's moves accepted.
    pub acceptance: f64,
    /// Tempering steps from prior to posterior.
    pub steps: usize,
}

/// Why a posterior directory (what `infer --out` wrote) cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The base profile.
    #[error(transparent)]
    Profile(#[from] contingency_model::profile::ProfileError),
    /// A line of posterior.csv.
    #[error("{path}:{line}: {reason}")]
    Draws {
        /// The file.
        path: std::path::PathBuf,
        /// Line, from 1.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// The files of a posterior directory.
pub const POSTERIOR_CSV: &str = "posterior.csv";
/// The base profile the draws are steps from and whose `[engagement]` holds the rest.
pub const BASE_PROFILE: &str = "profile.toml";
/// The summary.
pub const INFER_JSON: &str = "infer.json";
/// The infant at the posterior medians: a profile `run --profile` lives.
pub const ESTIMATE_PROFILE: &str = "estimate.toml";

impl Posterior {
    /// The posterior `infer --out DIR` wrote.
    pub fn load(dir: &std::path::Path) -> Result<Posterior, ModelError> {
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read_to_string(&path).map_err(|source| ModelError::Read { path, source })
        };
        let profile = contingency_model::profile::Profile::load(&dir.join(BASE_PROFILE))?;
        let path = dir.join(POSTERIOR_CSV);
        let bad = |line: usize, reason: String| ModelError::Draws {
            path: path.clone(),
            line,
            reason,
        };
        let text = read(POSTERIOR_CSV)?;
        let mut lines = text.lines();
        let params = lines
            .next()
            .unwrap_or_default()
            .split(',')
            .map(|name| {
                Param::named(name).ok_or_else(|| bad(1, format!("`{name}` is no parameter")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut draws = Vec::new();
        for (i, line) in lines.enumerate() {
            let values = line
                .split(',')
                .map(|v| v.parse::<f64>().ok().filter(|v| v.is_finite()))
                .collect::<Option<Vec<f64>>>()
                .filter(|v| v.len() == params.len())
                .ok_or_else(|| bad(i + 2, format!("not {} numbers", params.len())))?;
            draws.push(values);
        }
        if draws.is_empty() {
            return Err(bad(1, "no draws".to_owned()));
        }
        let summary: serde_json::Value =
            serde_json::from_str(&read(INFER_JSON)?).unwrap_or_default();
        let dead_s = summary["dead_time_s"]
            .as_f64()
            .unwrap_or(0.0)
            .clamp(0.0, 1.0);
        let space = Space::new(profile, &[], &[]);
        let space = Space {
            priors: params
                .iter()
                .map(|p| p.default_prior(&space.profile))
                .collect(),
            params,
            ..space
        };
        Ok(Posterior {
            space,
            dead_s,
            acceptance: summary["acceptance"].as_f64().unwrap_or(f64::NAN),
            steps: summary["tempering_steps"].as_u64().unwrap_or(0) as usize,
            draws,
        })
    }

    /// The infant as `study --model` runs it: its profile at every draw.
    pub fn model(&self) -> crate::adaptation::study::InfantModel {
        crate::adaptation::study::InfantModel {
            infant: self.infant().to_owned(),
            draws: self
                .draws
                .iter()
                .map(|d| self.space.profile_for(d))
                .collect(),
            dead_s: self.dead_s,
        }
    }

    /// The infant.
    pub fn infant(&self) -> &str {
        &self.space.profile.infant
    }
}

/// The log prior density of coordinates `z`: the logistic density on each (a uniform share
/// of the prior's mass).
pub fn log_prior(z: &[f64]) -> f64 {
    z.iter()
        .map(|&z| {
            let s = params::logistic(z);
            (s * (1.0 - s)).ln()
        })
        .sum()
}

/// The log-likelihood of coordinates `z` given `sessions`.
pub fn log_likelihood(space: &Space, sessions: &[Session], dead_s: f64, z: &[f64]) -> f64 {
    let infant = space.infant(&space.values(z));
    sessions
        .iter()
        .map(|s| likelihood::log_likelihood(&infant, s, dead_s))
        .sum()
}

/// The posterior of `space` given `sessions`.
pub fn posterior(space: Space, sessions: &[Session], settings: &smc::Settings) -> Posterior {
    let dead_s = sessions::dead_time_s(sessions);
    let like = |z: &[f64]| log_likelihood(&space, sessions, dead_s, z);
    let dim = space.params.len();
    let prior_draw = |rng: &mut rand_chacha::ChaCha8Rng| {
        use rand::RngExt;
        (0..dim)
            .map(|_| {
                let u: f64 = rng.random_range(1e-12..1.0 - 1e-12);
                (u / (1.0 - u)).ln()
            })
            .collect()
    };
    let patience = space.whole();
    let number = |z: f64| patience.map_or(0, |(_, prior)| whole_number(prior.to_value(z)));
    let bin = |n: i64| {
        patience.map_or((0.0, 0.0), |(_, prior)| {
            let n = n as f64;
            (prior.cdf(n - 0.5), prior.cdf(n + 0.5))
        })
    };
    let target = smc::Target {
        log_prior: &log_prior,
        log_likelihood: &like,
        prior_draw: &prior_draw,
        whole: patience.map(|(index, _)| smc::Whole {
            index,
            number: &number,
            bin: &bin,
        }),
    };
    let draws = smc::sample(dim, &target, settings);
    Posterior {
        draws: draws.z.iter().map(|z| space.values(z)).collect(),
        space,
        dead_s,
        acceptance: draws.acceptance,
        steps: draws.steps,
    }
}

/// One parameter's posterior, as the JSON reports it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// The posterior median.
    pub median: f64,
    /// The central 90 % interval.
    pub ci90: [f64; 2],
    /// The prior.
    pub prior: Prior,
    /// The prior's mass inside the 90 % interval ÷ 0.9: near 1 when the data left the prior
    /// as it was, small when they pinned the parameter down.
    pub prior_share: f64,
    /// Whether the data narrowed it ([`UNINFORMED_SHARE`]): a parameter they do not inform
    /// is its prior, not a finding.
    pub informed: bool,
}

impl Posterior {
    /// Each parameter's estimate, by name.
    pub fn estimates(&self) -> Vec<(Param, Estimate)> {
        self.space
            .params
            .iter()
            .zip(&self.space.priors)
            .enumerate()
            .map(|(j, (&param, &prior))| {
                let mut values: Vec<f64> = self.draws.iter().map(|d| d[j]).collect();
                values.sort_by(f64::total_cmp);
                let ci90 = [ppc::quantile(&values, 0.05), ppc::quantile(&values, 0.95)];
                let prior_share = prior.share_within(ci90);
                let estimate = Estimate {
                    median: ppc::quantile(&values, 0.5),
                    ci90,
                    prior,
                    prior_share,
                    informed: prior_share < UNINFORMED_SHARE,
                };
                (param, estimate)
            })
            .collect()
    }

    /// The posterior predictive check of `sessions`: each session's schedule lived again
    /// with [`PPC_DRAWS`] of the draws, seeded from `seed`.
    pub fn predictive_check(&self, sessions: &[Session], seed: u64) -> ppc::Predictive {
        let every = (self.draws.len() / PPC_DRAWS).max(1);
        let simulated: Vec<Vec<Session>> = self
            .draws
            .iter()
            .step_by(every)
            .take(PPC_DRAWS)
            .enumerate()
            .map(|(i, values)| {
                let infant = self.space.infant(values);
                sessions
                    .iter()
                    .enumerate()
                    .map(|(k, s)| {
                        let schedule = simulate::Schedule::of(s);
                        let seed = seed ^ ((i as u64) << 20) ^ k as u64;
                        simulate::simulate(&infant, &schedule, self.dead_s, seed, "ppc")
                    })
                    .collect()
            })
            .collect();
        ppc::check(sessions, &simulated)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use contingency_model::profile::Profile;

    #[test]
    fn a_known_vigour_gain_is_recovered_from_simulated_sessions() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants");
        let profile = Profile::load(&dir.join("U05.toml")).expect("profile");
        let space = Space::new(profile, &Param::DEFAULT, &[]);
        let gamma = space.profile.gamma();
        let truth = space.profile_for(&[17.3, 0.0, 0.0, 1.5, 0.1, 0.8, 120.0, 30.0]);
        let infant = space.infant(&[17.3, 0.0, 0.0, 1.5, 0.1, 0.8, 120.0, 30.0]);
        assert_eq!(truth.engagement().vigour_gain, 1.5);
        let schedule = simulate::Schedule::levels(&gamma, &[0, 1, 1, 2, 2, 2, 3, 3, 3, 2, 2, 1]);
        let sessions: Vec<Session> = (0..3)
            .map(|k| simulate::simulate(&infant, &schedule, 0.0, 300 + k, "test"))
            .collect();
        let post = posterior(space, &sessions, &smc::Settings::DEFAULT);
        let estimates = post.estimates();
        let (_, gain) = estimates
            .iter()
            .find(|(p, _)| *p == Param::VigourGain)
            .expect("estimated");
        assert!(gain.ci90[0] <= 1.5 && 1.5 <= gain.ci90[1], "{gain:?}");
        assert!(
            gain.ci90[0] > 0.6 && gain.informed,
            "told apart from the calibrated 0.6: {gain:?}"
        );
    }
}
