//! The engagement models the program's tools and the simulator offer by name, and their
//! parameters ([`EngagementParams`], calibrated in docs/adaptation.md).

use crate::infant::{Contingent, Engagement, Frustration, Learning, RarelyRewarded, Steady};
use crate::limits::{OutOfRange, out_of_range};
use serde::{Deserialize, Serialize};

/// How the simulated infant's engagement responds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EngagementModel {
    /// Never changes.
    None,
    /// Gives up (by default: a fiftieth of the rate) after 30 unrewarded movements in a row,
    /// until a reward or a minute's rest ([`EngagementParams`]).
    RarelyRewarded,
    /// Frustration builds with unrewarded movements and eases with rewarded ones.
    Frustration,
    /// Kicks harder when reward is selective (by default up to 1.6 × the excess over the floor
    /// when half the movements are rewarded), and gives up like `rarely-rewarded`.
    Learning,
}

impl EngagementModel {
    /// Every model, in the order of the docs.
    pub const ALL: [EngagementModel; 4] = [
        EngagementModel::None,
        EngagementModel::RarelyRewarded,
        EngagementModel::Frustration,
        EngagementModel::Learning,
    ];

    /// The spelling on the command line and in files.
    pub const fn name(self) -> &'static str {
        match self {
            EngagementModel::None => "none",
            EngagementModel::RarelyRewarded => "rarely-rewarded",
            EngagementModel::Frustration => "frustration",
            EngagementModel::Learning => "learning",
        }
    }

    /// The model with `params`.
    pub fn build(self, params: &EngagementParams) -> ModelEngagement {
        let p = params;
        let gives_up = || RarelyRewarded::new(p.patience, p.give_up_factor, p.rest_s);
        match self {
            EngagementModel::None => ModelEngagement::None(Steady),
            EngagementModel::RarelyRewarded => ModelEngagement::RarelyRewarded(gives_up()),
            EngagementModel::Frustration => ModelEngagement::Frustration(Frustration::new(
                p.frustration_build,
                p.frustration_relief,
                p.frustration_floor,
            )),
            EngagementModel::Learning => ModelEngagement::Learning((
                (Learning::new(p.vigour_gain, p.vigour_rate), gives_up()),
                Contingent::new(p.rate_gain, p.rate_step, p.rate_memory_s),
            )),
        }
    }
}

/// Every parameter of the engagement models: a profile's `[engagement]` table (each key
/// optional, the calibrated value where it is left out) and the training tools' options.
/// None is measured: each is an assumption, chosen (docs/adaptation.md, "The simulated
/// infant") so that the paper's simulation findings are reproduced on the calibration seeds;
/// the sensitivity table there shows what each one does to them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EngagementParams {
    /// `rarely-rewarded`, `learning`: unrewarded movements in a row after which the infant
    /// gives up. Assumption: rare while a fifth of movements are rewarded (0.8³⁰ ≈ 0.1 %).
    pub patience: u32,
    /// Rate factor while given up. Assumption: nearly stopped, so that Eq. 1's disengagement
    /// (fewer than 2 movements in 40 s) can follow.
    pub give_up_factor: f64,
    /// Seconds given up before the infant tries again. Assumption.
    pub rest_s: f64,
    /// `learning`: extra vigour at the most selective reward (the peaks' excess over the
    /// floor grows by this share). Assumption, set so that U07's reward peaks at mid-low.
    pub vigour_gain: f64,
    /// `learning`: weight of each movement in the running success share and vigour.
    /// Assumption: vigour follows some ten movements.
    pub vigour_rate: f64,
    /// `frustration`: frustration added by an unrewarded movement. Assumption.
    pub frustration_build: f64,
    /// `frustration`: frustration removed by a rewarded movement. Assumption.
    pub frustration_relief: f64,
    /// `frustration`: lowest rate factor. Assumption.
    pub frustration_floor: f64,
    /// `learning`: extra movement rate at full reward memory ([`Contingent`]); 0 (off) in the
    /// calibration, which predates it. Literature: contingent reward raises infants' kick
    /// rate to two or three times baseline within minutes (the mobile paradigm), so 1–2.
    pub rate_gain: f64,
    /// `learning`: the share of the way to full reward memory one reward moves it.
    /// Assumption.
    pub rate_step: f64,
    /// `learning`: time constant of the reward memory's decay, s: how gradually the rate
    /// falls back in extinction. Literature: over minutes; the value is an assumption.
    pub rate_memory_s: f64,
    /// Every peak capped at the profile's largest observed peak (`summary.max`), where the
    /// profile gives one: vigour cannot make the body kick harder than it was ever seen to.
    /// Off in the calibration, which predates it.
    pub ceiling_at_max: bool,
    /// Seconds each reward kick keeps the robot busy in training: movements beating θ
    /// meanwhile are counted, as the live gate counts them, but not rewarded. 0 (off) in the
    /// calibration, which predates it; the earlier live study's kick took about 1.2 s.
    pub robot_busy_s: f64,
}

impl EngagementParams {
    /// The calibration of docs/adaptation.md.
    pub const CALIBRATED: EngagementParams = EngagementParams {
        patience: 30,
        give_up_factor: 0.02,
        rest_s: 60.0,
        vigour_gain: 0.6,
        vigour_rate: 0.1,
        frustration_build: 0.08,
        frustration_relief: 0.5,
        frustration_floor: 0.05,
        rate_gain: 0.0,
        rate_step: 0.1,
        rate_memory_s: 120.0,
        ceiling_at_max: false,
        robot_busy_s: 0.0,
    };

    /// Checks every parameter, naming it `PREFIX.key` (`engagement.patience` in a profile,
    /// `--patience` on the command line with an empty prefix and `-` for `_`): patience 1 to
    /// 10 000, rest up to a day, shares and rates in [0, 1] (the vigour rate above 0), the
    /// vigour gain from 0 to 10.
    pub fn check(&self, name: impl Fn(&str) -> String) -> Result<(), OutOfRange> {
        if !(1..=10_000).contains(&self.patience) {
            return Err(out_of_range(
                &name("patience"),
                self.patience,
                "is not from 1 to 10000",
            ));
        }
        let within = |key: &str, v: f64, ok: bool, rule| {
            if ok && v.is_finite() {
                Ok(())
            } else {
                Err(out_of_range(&name(key), v, rule))
            }
        };
        let share = |v: f64| (0.0..=1.0).contains(&v);
        within(
            "give_up_factor",
            self.give_up_factor,
            share(self.give_up_factor),
            "is not a factor in [0, 1]",
        )?;
        within(
            "rest_s",
            self.rest_s,
            (0.0..=86_400.0).contains(&self.rest_s),
            "is not from 0 to 86400 s",
        )?;
        within(
            "vigour_gain",
            self.vigour_gain,
            (0.0..=10.0).contains(&self.vigour_gain),
            "is not from 0 to 10",
        )?;
        within(
            "vigour_rate",
            self.vigour_rate,
            self.vigour_rate > 0.0 && self.vigour_rate <= 1.0,
            "is not a rate in (0, 1]",
        )?;
        within(
            "rate_gain",
            self.rate_gain,
            (0.0..=10.0).contains(&self.rate_gain),
            "is not from 0 to 10",
        )?;
        within(
            "rate_memory_s",
            self.rate_memory_s,
            self.rate_memory_s > 0.0 && self.rate_memory_s <= 86_400.0,
            "is not from above 0 to 86400 s",
        )?;
        within(
            "robot_busy_s",
            self.robot_busy_s,
            (0.0..=60.0).contains(&self.robot_busy_s),
            "is not from 0 to 60 s",
        )?;
        for (key, v) in [
            ("frustration_build", self.frustration_build),
            ("frustration_relief", self.frustration_relief),
            ("frustration_floor", self.frustration_floor),
            ("rate_step", self.rate_step),
        ] {
            within(key, v, share(v), "is not a share in [0, 1]")?;
        }
        Ok(())
    }
}

impl Default for EngagementParams {
    fn default() -> EngagementParams {
        EngagementParams::CALIBRATED
    }
}

impl std::fmt::Display for EngagementModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for EngagementModel {
    type Err = String;

    fn from_str(text: &str) -> Result<EngagementModel, String> {
        EngagementModel::ALL
            .into_iter()
            .find(|m| m.name() == text)
            .ok_or_else(|| {
                format!("`{text}` is not an engagement model: none, rarely-rewarded, frustration or learning")
            })
    }
}

/// One of the engagement models `train` and `sim` offer, dispatched by a `match` rather than
/// a virtual call, since the simulated infant asks it several questions per movement.
#[derive(Debug, Clone, Copy)]
pub enum ModelEngagement {
    /// [`EngagementModel::None`].
    None(Steady),
    /// [`EngagementModel::RarelyRewarded`].
    RarelyRewarded(RarelyRewarded),
    /// [`EngagementModel::Frustration`].
    Frustration(Frustration),
    /// [`EngagementModel::Learning`].
    Learning(((Learning, RarelyRewarded), Contingent)),
}

/// Runs `$body` with `$e` bound to whichever model `$self` holds.
macro_rules! each_model {
    ($self:expr, $e:ident => $body:expr) => {
        match $self {
            ModelEngagement::None($e) => $body,
            ModelEngagement::RarelyRewarded($e) => $body,
            ModelEngagement::Frustration($e) => $body,
            ModelEngagement::Learning($e) => $body,
        }
    };
}

impl Engagement for ModelEngagement {
    #[inline]
    fn rate_factor(&self) -> f64 {
        each_model!(self, e => e.rate_factor())
    }
    #[inline]
    fn vigor(&self) -> f64 {
        each_model!(self, e => e.vigor())
    }
    #[inline]
    fn movement(&mut self, rewarded: bool) {
        each_model!(self, e => e.movement(rewarded))
    }
    #[inline]
    fn steady_for_s(&self) -> f64 {
        each_model!(self, e => e.steady_for_s())
    }
    #[inline]
    fn elapsed(&mut self, seconds: f64) {
        each_model!(self, e => e.elapsed(seconds))
    }
    #[inline]
    fn reset(&mut self) {
        each_model!(self, e => e.reset())
    }
}
