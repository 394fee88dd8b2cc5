//! How an infant's agent is trained: the shape of the run, the learning parameters and the
//! simulated infant, with the calibrated defaults of docs/adaptation.md. `train`, `sim` and a
//! session that trains its starting table share them (the command line's defaults are read
//! from [`TrainSettings::CALIBRATED`]).

use super::agent::{Agent, QLearningConfig, State};
use super::train::{Eq3, HarderKicks, RewardFn, TrainConfig, train};
use contingency_model::LEVELS;
use contingency_model::engagement::{EngagementModel, EngagementParams, ModelEngagement};
use contingency_model::groups::PeakSampler;
use contingency_model::infant::SimulatedInfant;
use contingency_model::limits::{OutOfRange, out_of_range};
use contingency_model::profile::Profile;

/// What the agent is paid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardModel {
    /// Eq. 3 of the paper.
    Eq3,
    /// Mean successful peak squared: pays harder kicks more.
    HarderKicks,
}

impl RewardModel {
    /// Every model, by name.
    pub const ALL: [RewardModel; 2] = [RewardModel::Eq3, RewardModel::HarderKicks];

    /// The spelling on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            RewardModel::Eq3 => "eq3",
            RewardModel::HarderKicks => "harder-kicks",
        }
    }

    /// The reward function.
    pub fn build(self) -> Box<dyn RewardFn> {
        match self {
            RewardModel::Eq3 => Box::new(Eq3),
            RewardModel::HarderKicks => Box::new(HarderKicks { exponent: 2.0 }),
        }
    }
}

impl std::fmt::Display for RewardModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for RewardModel {
    type Err = String;

    fn from_str(text: &str) -> Result<RewardModel, String> {
        RewardModel::ALL
            .into_iter()
            .find(|m| m.name() == text)
            .ok_or_else(|| format!("`{text}` is not a reward: eq3 or harder-kicks"))
    }
}

/// The shape of a training run, the learning parameters and the simulated infant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainSettings {
    /// Episodes (simulated sessions).
    pub episodes: u32,
    /// Segments per episode.
    pub steps: u32,
    /// Seed of every random choice (the agent's and the infant's named streams).
    pub seed: u64,
    /// Learning rate α (the floor of the rate once a move's first 1/α targets are averaged).
    pub alpha: f64,
    /// Learn at α from the first update instead of averaging a move's first 1/α targets.
    pub constant_alpha: bool,
    /// Discount γ.
    pub gamma: f64,
    /// Exploration rate ε at the start.
    pub epsilon: f64,
    /// Factor on ε after each episode.
    pub epsilon_decay: f64,
    /// Lowest ε.
    pub epsilon_min: f64,
    /// Initial Q of every move, as a multiple of the profile's expected value of staying at
    /// the low threshold (E[r | θ_low] / (1 − γ)); 0 starts from an all-zero table.
    pub optimism: f64,
    /// Level each episode starts at: 0 (low) to 4 (high).
    pub start_level: usize,
    /// Engagement model of the simulated infant.
    pub engagement: EngagementModel,
    /// Its parameters set for this run, each over the profile's own (or the calibrated).
    pub engagement_params: EngagementOverrides,
    /// What the agent is paid.
    pub reward: RewardModel,
}

/// Engagement parameters set for a run (`--patience` and the others), each over the profile's
/// own; `None` keeps the profile's (or the calibrated value).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EngagementOverrides {
    /// [`EngagementParams::patience`].
    pub patience: Option<u32>,
    /// [`EngagementParams::give_up_factor`].
    pub give_up_factor: Option<f64>,
    /// [`EngagementParams::rest_s`].
    pub rest_s: Option<f64>,
    /// [`EngagementParams::vigour_gain`].
    pub vigour_gain: Option<f64>,
    /// [`EngagementParams::vigour_rate`].
    pub vigour_rate: Option<f64>,
    /// [`EngagementParams::frustration_build`].
    pub frustration_build: Option<f64>,
    /// [`EngagementParams::frustration_relief`].
    pub frustration_relief: Option<f64>,
    /// [`EngagementParams::frustration_floor`].
    pub frustration_floor: Option<f64>,
    /// [`EngagementParams::rate_gain`].
    pub rate_gain: Option<f64>,
    /// [`EngagementParams::rate_step`].
    pub rate_step: Option<f64>,
    /// [`EngagementParams::rate_memory_s`].
    pub rate_memory_s: Option<f64>,
    /// [`EngagementParams::ceiling_at_max`].
    pub ceiling_at_max: Option<bool>,
    /// [`EngagementParams::robot_busy_s`].
    pub robot_busy_s: Option<f64>,
}

impl EngagementOverrides {
    /// Nothing set.
    pub const NONE: EngagementOverrides = EngagementOverrides {
        patience: None,
        give_up_factor: None,
        rest_s: None,
        vigour_gain: None,
        vigour_rate: None,
        frustration_build: None,
        frustration_relief: None,
        frustration_floor: None,
        rate_gain: None,
        rate_step: None,
        rate_memory_s: None,
        ceiling_at_max: None,
        robot_busy_s: None,
    };

    /// `base` with what is set here in place of its own.
    pub fn over(&self, base: EngagementParams) -> EngagementParams {
        EngagementParams {
            patience: self.patience.unwrap_or(base.patience),
            give_up_factor: self.give_up_factor.unwrap_or(base.give_up_factor),
            rest_s: self.rest_s.unwrap_or(base.rest_s),
            vigour_gain: self.vigour_gain.unwrap_or(base.vigour_gain),
            vigour_rate: self.vigour_rate.unwrap_or(base.vigour_rate),
            frustration_build: self.frustration_build.unwrap_or(base.frustration_build),
            frustration_relief: self.frustration_relief.unwrap_or(base.frustration_relief),
            frustration_floor: self.frustration_floor.unwrap_or(base.frustration_floor),
            rate_gain: self.rate_gain.unwrap_or(base.rate_gain),
            rate_step: self.rate_step.unwrap_or(base.rate_step),
            rate_memory_s: self.rate_memory_s.unwrap_or(base.rate_memory_s),
            ceiling_at_max: self.ceiling_at_max.unwrap_or(base.ceiling_at_max),
            robot_busy_s: self.robot_busy_s.unwrap_or(base.robot_busy_s),
        }
    }
}

/// The most segments one training may simulate (episodes × steps): about a second.
pub const MAX_TRAINED_SEGMENTS: u64 = 1_000_000;

impl TrainSettings {
    /// Checks every setting, naming it as the command line does: α in (0, 1], γ in [0, 1),
    /// ε, its floor and its decay factor in [0, 1] (decay above 0), optimism from 0 to 100,
    /// at least one episode of one step and at most [`MAX_TRAINED_SEGMENTS`] segments, a
    /// start level that is a level.
    pub fn check(&self) -> Result<(), OutOfRange> {
        let within = |name: &str, v: f64, ok: bool, rule| {
            if ok && v.is_finite() {
                Ok(())
            } else {
                Err(out_of_range(name, v, rule))
            }
        };
        let a = self.alpha;
        within("--alpha", a, a > 0.0 && a <= 1.0, "is not a rate in (0, 1]")?;
        let g = self.gamma;
        within(
            "--gamma",
            g,
            (0.0..1.0).contains(&g),
            "is not a discount in [0, 1)",
        )?;
        for (name, e) in [
            ("--epsilon", self.epsilon),
            ("--epsilon-min", self.epsilon_min),
        ] {
            within(
                name,
                e,
                (0.0..=1.0).contains(&e),
                "is not a probability in [0, 1]",
            )?;
        }
        let d = self.epsilon_decay;
        within(
            "--epsilon-decay",
            d,
            d > 0.0 && d <= 1.0,
            "is not a factor in (0, 1]",
        )?;
        let o = self.optimism;
        within(
            "--optimism",
            o,
            (0.0..=100.0).contains(&o),
            "is not from 0 to 100",
        )?;
        let segments = u64::from(self.episodes) * u64::from(self.steps);
        if !(1..=MAX_TRAINED_SEGMENTS).contains(&segments) {
            return Err(out_of_range(
                "--episodes × --steps",
                segments,
                "is not from 1 to 1000000 segments",
            ));
        }
        self.engagement_params
            .over(EngagementParams::CALIBRATED)
            .check(|key| format!("--{}", key.replace('_', "-")))?;
        if self.start_level >= LEVELS {
            return Err(out_of_range(
                "--start-level",
                self.start_level,
                "is not a level (0 = low to 4 = high)",
            ));
        }
        Ok(())
    }

    /// The calibration of docs/adaptation.md.
    pub const CALIBRATED: TrainSettings = TrainSettings {
        episodes: 50,
        steps: 20,
        seed: 1,
        alpha: 0.03,
        constant_alpha: false,
        gamma: 0.93,
        epsilon: 0.3,
        epsilon_decay: 0.97,
        epsilon_min: 0.05,
        optimism: 1.2,
        start_level: 0,
        engagement: EngagementModel::Learning,
        engagement_params: EngagementOverrides::NONE,
        reward: RewardModel::Eq3,
    };

    /// The learning parameters for `profile` (whose expected rewards set the initial Q).
    pub fn learning(&self, profile: &Profile) -> QLearningConfig {
        let low = profile.thresholds.values[0];
        let stay_low = profile.peaks().expected_eq3_reward(low) / (1.0 - self.gamma);
        QLearningConfig {
            alpha: self.alpha,
            average_first: !self.constant_alpha,
            gamma: self.gamma,
            epsilon: self.epsilon,
            epsilon_decay: self.epsilon_decay,
            epsilon_min: self.epsilon_min,
            initial_q: self.optimism * stay_low,
        }
    }

    /// The simulated infant of `profile`: its rate, peaks and floor, the engagement model with
    /// the profile's parameters and this run's over them, and its own random stream from the
    /// seed.
    pub fn simulated_infant(
        &self,
        profile: &Profile,
    ) -> SimulatedInfant<PeakSampler, ModelEngagement> {
        let params = self.engagement_params.over(profile.engagement());
        let ceiling = params
            .ceiling_at_max
            .then(|| profile.summary.map(|s| s.max))
            .flatten();
        SimulatedInfant::new(
            profile.movements_per_segment,
            PeakSampler::new(profile.peaks()),
            profile.distribution.floor(),
            self.engagement.build(&params),
            self.seed ^ 0x1A7F,
        )
        .with_ceiling(ceiling)
        .with_robot_busy(params.robot_busy_s)
    }

    /// Trains the profile's agent; `progress` hears the episodes done.
    pub fn train(&self, profile: &Profile, progress: impl FnMut(u32)) -> Agent {
        let mut agent = Agent::new(self.learning(profile), self.seed);
        let config = TrainConfig {
            episodes: self.episodes,
            steps: self.steps,
            start: State {
                disengaged: false,
                level: self.start_level,
            },
        };
        train(
            &mut agent,
            &mut self.simulated_infant(profile),
            &profile.gamma(),
            self.reward.build().as_ref(),
            &config,
            progress,
        );
        agent
    }

    /// The mean reward of a segment at each level when the threshold stays there, after the
    /// infant has settled: `segments` segments per level, each level from a new session, the
    /// first five not counted. Divided by 1 − γ this is the value of staying at the level,
    /// what a converged Q of "stay" would be.
    pub fn stay_rewards(&self, profile: &Profile, segments: u32) -> [f64; LEVELS] {
        let reward = self.reward.build();
        let mut infant = self.simulated_infant(profile);
        profile.gamma().map(|theta| {
            infant.reset();
            for _ in 0..5 {
                infant.segment(theta);
            }
            let total: f64 = (0..segments)
                .map(|_| reward.reward(&infant.segment(theta)))
                .sum();
            total / f64::from(segments.max(1))
        })
    }
}

impl Default for TrainSettings {
    fn default() -> TrainSettings {
        TrainSettings::CALIBRATED
    }
}
