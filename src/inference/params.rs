//! The parameters `infer` estimates, their priors, and the simulated infant a set of values
//! describes.
//!
//! Every parameter has a bounded prior, uniform or log-uniform, so that the sampler can work
//! on an unbounded scale through the prior's own distribution function ([`Prior::to_value`])
//! and every posterior can be compared with its prior on the same footing.

use contingency_model::engagement::EngagementParams;
use contingency_model::groups::{HardGroup, Peaks};
use contingency_model::profile::Profile;

/// A parameter of the simulated infant (`learning` engagement) that `infer` can estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Param {
    /// Movements per 40 s at rate factor 1, counted over all time (dead time included), as
    /// a profile's `movements_per_segment`.
    BaseRate,
    /// The main peak group's first parameter, as a step from the profile's (log scale).
    PeakShape,
    /// The main peak group's second parameter, as a step from the profile's (log scale).
    PeakScale,
    /// The hard kicks' share of all peaks (profiles with a hard group only).
    HardShare,
    /// The hard group's first parameter, a step (log scale).
    HardShape,
    /// The hard group's second parameter, a step (log scale).
    HardScale,
    /// `vigour_gain`: extra vigour at the most selective reward.
    VigourGain,
    /// `vigour_rate`: weight of each movement in the running success share and vigour.
    VigourRate,
    /// `rate_gain`: extra movement rate at full reward memory.
    RateGain,
    /// `rate_step`: share of the way to full memory one reward moves it.
    RateStep,
    /// `rate_memory_s`: time constant of the reward memory, s.
    RateMemory,
    /// `patience`: unrewarded movements in a row before the infant gives up.
    Patience,
    /// `give_up_factor`: rate factor while given up.
    GiveUpFactor,
    /// `rest_s`: seconds given up before trying again.
    Rest,
}

impl Param {
    /// Every parameter.
    pub const ALL: [Param; 14] = [
        Param::BaseRate,
        Param::PeakShape,
        Param::PeakScale,
        Param::HardShare,
        Param::HardShape,
        Param::HardScale,
        Param::VigourGain,
        Param::VigourRate,
        Param::RateGain,
        Param::RateStep,
        Param::RateMemory,
        Param::Patience,
        Param::GiveUpFactor,
        Param::Rest,
    ];

    /// The parameter named `name` in posterior.csv.
    pub fn named(name: &str) -> Option<Param> {
        Param::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The engagement parameters `--params` may name.
    pub const ENGAGEMENT: [Param; 8] = [
        Param::VigourGain,
        Param::VigourRate,
        Param::RateGain,
        Param::RateStep,
        Param::RateMemory,
        Param::Patience,
        Param::GiveUpFactor,
        Param::Rest,
    ];

    /// Those estimated when `--params` is not given: the five response parameters.
    pub const DEFAULT: [Param; 5] = [
        Param::VigourGain,
        Param::VigourRate,
        Param::RateGain,
        Param::RateMemory,
        Param::Patience,
    ];

    /// The name in files, on the command line and in the JSON (a profile's `[engagement]` key
    /// where there is one).
    pub const fn name(self) -> &'static str {
        match self {
            Param::BaseRate => "base_rate",
            Param::PeakShape => "peak_shape_step",
            Param::PeakScale => "peak_scale_step",
            Param::HardShare => "hard_share",
            Param::HardShape => "hard_shape_step",
            Param::HardScale => "hard_scale_step",
            Param::VigourGain => "vigour_gain",
            Param::VigourRate => "vigour_rate",
            Param::RateGain => "rate_gain",
            Param::RateStep => "rate_step",
            Param::RateMemory => "rate_memory_s",
            Param::Patience => "patience",
            Param::GiveUpFactor => "give_up_factor",
            Param::Rest => "rest_s",
        }
    }

    /// The default prior (docs/inference.md says why each).
    pub fn default_prior(self, profile: &Profile) -> Prior {
        let rate = profile.movements_per_segment.max(0.1);
        match self {
            Param::BaseRate => Prior::log_uniform(rate / 4.0, rate * 4.0),
            Param::PeakShape | Param::PeakScale | Param::HardShape | Param::HardScale => {
                Prior::uniform(-0.5, 0.5)
            }
            Param::HardShare => Prior::uniform(0.0, 0.6),
            Param::VigourGain => Prior::uniform(0.0, 3.0),
            Param::VigourRate => Prior::log_uniform(0.01, 0.5),
            Param::RateGain => Prior::uniform(0.0, 3.0),
            Param::RateStep => Prior::log_uniform(0.01, 0.5),
            Param::RateMemory => Prior::log_uniform(10.0, 1000.0),
            Param::Patience => Prior::uniform(5.0, 100.0),
            Param::GiveUpFactor => Prior::uniform(0.0, 0.5),
            Param::Rest => Prior::log_uniform(5.0, 600.0),
        }
    }
}

impl std::str::FromStr for Param {
    type Err = String;

    fn from_str(text: &str) -> Result<Param, String> {
        Param::ENGAGEMENT
            .into_iter()
            .find(|p| p.name() == text)
            .ok_or_else(|| {
                let names = Param::ENGAGEMENT.map(Param::name).join(", ");
                format!("`{text}` is not a parameter infer estimates: one of {names}")
            })
    }
}

/// The shape of a prior.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PriorKind {
    /// Uniform on [lo, hi].
    Uniform,
    /// Uniform in the logarithm on [lo, hi] (lo > 0).
    LogUniform,
}

impl PriorKind {
    /// The spelling in `--prior`.
    pub const fn name(self) -> &'static str {
        match self {
            PriorKind::Uniform => "uniform",
            PriorKind::LogUniform => "log-uniform",
        }
    }
}

/// A bounded prior.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Prior {
    /// Its shape.
    pub kind: PriorKind,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Prior {
    /// Uniform on [lo, hi].
    pub const fn uniform(lo: f64, hi: f64) -> Prior {
        Prior {
            kind: PriorKind::Uniform,
            lo,
            hi,
        }
    }

    /// Log-uniform on [lo, hi].
    pub const fn log_uniform(lo: f64, hi: f64) -> Prior {
        Prior {
            kind: PriorKind::LogUniform,
            lo,
            hi,
        }
    }

    /// The value at share `u` of the prior's mass (its quantile), u in [0, 1].
    pub fn quantile(&self, u: f64) -> f64 {
        match self.kind {
            PriorKind::Uniform => self.lo + u * (self.hi - self.lo),
            PriorKind::LogUniform => (self.lo.ln() + u * (self.hi / self.lo).ln()).exp(),
        }
    }

    /// The value of the sampler's unbounded coordinate `z`: the quantile at the logistic
    /// σ(z), so that a uniform prior on the quantile is the logistic density on z.
    pub fn to_value(&self, z: f64) -> f64 {
        self.quantile(logistic(z))
    }

    /// The share of the prior's mass at or below `x`.
    pub fn cdf(&self, x: f64) -> f64 {
        let u = match self.kind {
            PriorKind::Uniform => (x - self.lo) / (self.hi - self.lo),
            PriorKind::LogUniform => (x / self.lo).ln() / (self.hi / self.lo).ln(),
        };
        u.clamp(0.0, 1.0)
    }

    /// The prior's mass in `interval` ÷ that of its own central 90 %.
    pub fn share_within(&self, interval: [f64; 2]) -> f64 {
        (self.cdf(interval[1]) - self.cdf(interval[0])) / 0.9
    }

    /// The coordinate `z` of value `x` (inside the bounds).
    pub fn to_z(&self, x: f64) -> f64 {
        let u = self.cdf(x).clamp(1e-9, 1.0 - 1e-9);
        (u / (1.0 - u)).ln()
    }

    /// Reads `KIND:LO:HI` (`uniform:0:3`, `log-uniform:10:1000`), naming `param` in errors.
    pub fn parse(param: Param, text: &str) -> Result<Prior, String> {
        let bad = |why: &str| format!("the prior of {} `{text}` {why}", param.name());
        let parts: Vec<&str> = text.split(':').collect();
        let [kind, lo, hi] = parts[..] else {
            return Err(bad("is not KIND:LO:HI"));
        };
        let number = |s: &str| {
            s.trim()
                .parse::<f64>()
                .map_err(|_| bad("has a bound that is no number"))
        };
        let (lo, hi) = (number(lo)?, number(hi)?);
        let prior = match kind.trim() {
            "uniform" => Prior::uniform(lo, hi),
            "log-uniform" => Prior::log_uniform(lo, hi),
            _ => return Err(bad("is neither uniform nor log-uniform")),
        };
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(bad("does not have LO < HI, both finite"));
        }
        if prior.kind == PriorKind::LogUniform && lo <= 0.0 {
            return Err(bad("is log-uniform from a bound not above 0"));
        }
        let (min, max) = param.bounds();
        if lo < min || hi > max {
            return Err(bad(&format!("leaves the parameter's range [{min}, {max}]")));
        }
        Ok(prior)
    }
}

impl Param {
    /// Sets this response parameter in `e` to `v` (patience rounded, at least 1); false if it
    /// is not one (the rate and the peaks' parameters live in the profile).
    pub fn set(self, e: &mut EngagementParams, v: f64) -> bool {
        match self {
            Param::VigourGain => e.vigour_gain = v,
            Param::VigourRate => e.vigour_rate = v,
            Param::RateGain => e.rate_gain = v,
            Param::RateStep => e.rate_step = v,
            Param::RateMemory => e.rate_memory_s = v,
            Param::Patience => e.patience = whole_number(v).min(i64::from(u32::MAX)) as u32,
            Param::GiveUpFactor => e.give_up_factor = v,
            Param::Rest => e.rest_s = v,
            _ => return false,
        }
        true
    }

    /// This response parameter's value in `e`; none if it is not one.
    pub fn of(self, e: &EngagementParams) -> Option<f64> {
        Some(match self {
            Param::VigourGain => e.vigour_gain,
            Param::VigourRate => e.vigour_rate,
            Param::RateGain => e.rate_gain,
            Param::RateStep => e.rate_step,
            Param::RateMemory => e.rate_memory_s,
            Param::Patience => f64::from(e.patience),
            Param::GiveUpFactor => e.give_up_factor,
            Param::Rest => e.rest_s,
            _ => return None,
        })
    }
}

/// Reads `NAME=KIND:LO:HI` (`--prior vigour_gain=uniform:0:2`): any parameter of
/// docs/inference.md's table ([`Param::ALL`]).
pub fn parse_named_prior(text: &str) -> Result<(Param, Prior), String> {
    let (name, spec) = text
        .split_once('=')
        .ok_or_else(|| format!("`{text}` is not NAME=KIND:LO:HI"))?;
    let param = Param::named(name.trim()).ok_or_else(|| {
        let names = Param::ALL.map(Param::name).join(", ");
        format!(
            "`{}` is not a parameter infer estimates: one of {names}",
            name.trim()
        )
    })?;
    Ok((param, Prior::parse(param, spec)?))
}

impl Param {
    /// The widest range a prior may take: the simulated infant's own limits
    /// ([`EngagementParams::check`]).
    fn bounds(self) -> (f64, f64) {
        match self {
            Param::BaseRate => (0.0, 1000.0),
            Param::PeakShape | Param::PeakScale | Param::HardShape | Param::HardScale => {
                (-5.0, 5.0)
            }
            Param::HardShare => (0.0, 1.0),
            Param::VigourGain | Param::RateGain => (0.0, 10.0),
            Param::VigourRate | Param::RateStep | Param::GiveUpFactor => (0.0, 1.0),
            Param::RateMemory | Param::Rest => (0.0, 86_400.0),
            Param::Patience => (1.0, 10_000.0),
        }
    }
}

/// The whole number a patience value stands for: nearest, at least 1 (as
/// [`Param::set`] sets it).
pub fn whole_number(v: f64) -> i64 {
    v.round().max(1.0) as i64
}

/// σ(z) = 1 / (1 + e^−z).
pub fn logistic(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

/// The simulated infant one set of parameter values describes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Infant {
    /// Movements per second counted over all time at rate factor 1 (the profile's
    /// `movements_per_segment` ÷ 40); the free leg's rate follows from the dead time
    /// ([`contingency_model::infant::free_rate_per_s`]).
    pub rate_per_s: f64,
    /// The peaks before vigour.
    pub peaks: Peaks,
    /// The engagement (`learning`) parameters.
    pub engagement: EngagementParams,
}

/// What is estimated, over what is held fixed.
#[derive(Debug, Clone, PartialEq)]
pub struct Space {
    /// The parameters estimated, in the order of the draws' columns.
    pub params: Vec<Param>,
    /// Their priors.
    pub priors: Vec<Prior>,
    /// The profile the fixed values come from: its peaks and `[engagement]`.
    pub profile: Profile,
}

impl Space {
    /// `engagement` estimated over `profile`, with `overrides` in place of default priors;
    /// the base rate and the peak distribution are always estimated.
    pub fn new(profile: Profile, engagement: &[Param], overrides: &[(Param, Prior)]) -> Space {
        let mut params = vec![Param::BaseRate, Param::PeakShape, Param::PeakScale];
        if profile.hard_group.is_some() {
            params.extend([Param::HardShare, Param::HardShape, Param::HardScale]);
        }
        for &p in engagement {
            if !params.contains(&p) {
                params.push(p);
            }
        }
        let priors = params
            .iter()
            .map(|&p| {
                overrides
                    .iter()
                    .rev()
                    .find(|(o, _)| *o == p)
                    .map_or_else(|| p.default_prior(&profile), |(_, prior)| *prior)
            })
            .collect();
        Space {
            params,
            priors,
            profile,
        }
    }

    /// The values at coordinates `z`, as the infant uses them (patience whole).
    pub fn values(&self, z: &[f64]) -> Vec<f64> {
        let raw: Vec<f64> = self
            .priors
            .iter()
            .zip(z)
            .map(|(prior, &z)| prior.to_value(z))
            .collect();
        self.values_of(&raw)
    }

    /// `values` as the infant uses them: patience whole (a median may fall between two).
    pub fn values_of(&self, values: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(values)
            .map(|(p, &v)| {
                if *p == Param::Patience {
                    whole_number(v) as f64
                } else {
                    v
                }
            })
            .collect()
    }

    /// The coordinate of the one parameter used as a whole number (patience), and its prior.
    pub fn whole(&self) -> Option<(usize, Prior)> {
        let index = self.params.iter().position(|p| *p == Param::Patience)?;
        Some((index, self.priors[index]))
    }

    /// The profile of the infant `values` describe: the base profile with its rate, peaks
    /// and `[engagement]` as the values set them.
    pub fn profile_for(&self, values: &[f64]) -> Profile {
        let mut profile = self.profile.clone();
        let mut engagement = profile.engagement();
        let (mut main, mut hard) = ([0.0; 2], [0.0; 2]);
        let mut hard_share = profile.hard_group.map_or(0.0, |h| h.share);
        for (&param, &v) in self.params.iter().zip(values) {
            match param {
                Param::BaseRate => profile.movements_per_segment = v,
                Param::PeakShape => main[0] = v,
                Param::PeakScale => main[1] = v,
                Param::HardShare => hard_share = v,
                Param::HardShape => hard[0] = v,
                Param::HardScale => hard[1] = v,
                response => {
                    response.set(&mut engagement, v);
                }
            }
        }
        profile.distribution = profile.distribution.moved(&main);
        profile.hard_group = profile.hard_group.map(|h| HardGroup {
            share: hard_share,
            distribution: h.distribution.moved(&hard),
        });
        profile.engagement = Some(engagement);
        profile
    }

    /// The infant `values` describe.
    pub fn infant(&self, values: &[f64]) -> Infant {
        let profile = self.profile_for(values);
        Infant {
            rate_per_s: profile.movements_per_segment / 40.0,
            peaks: profile.peaks(),
            engagement: profile.engagement(),
        }
    }
}
