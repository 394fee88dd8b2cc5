//! Does adapting the threshold beat a fixed one? Whole simulated sessions of every infant
//! under each policy, and what they did for the infant.
//!
//! A session is the live protocol's, at the segment level of the simulated infant
//! ([`contingency_model::infant`]): a baseline with the robot inactive (the infant expects
//! nothing yet, so its movements are neither rewards nor failures to it), the contingency
//! phase, in which the policy sets each segment's θ from the last one's record exactly as in
//! a live session ([`ThresholdPolicy`]), and an extinction with the robot inactive again
//! (each movement now a failure to the infant). The infant's engagement carries over from
//! phase to phase; the demonstration kicks are left out (the simulated infant does not see
//! the robot). Every policy of a seed meets the same infant stream (common random numbers),
//! so differences between policies are not differences between draws. The learning policies
//! are trained per seed with the calibrated settings (docs/adaptation.md) before their
//! session, as a session that trains its starting table would be.

use super::agent::{Action, STATES};
use super::interval::mean95;
use super::live::AdaptivePolicy;
use super::optimal::optimum;
use super::per_infant::per_infant;
use super::policies::{OverLevels, Repaid, Staircase};
use super::settings::{RewardModel, TrainSettings};
use crate::pipeline::ThresholdPolicy;
use contingency_model::LEVELS;
use contingency_model::profile::Profile;
use serde::ser::{Serialize, SerializeMap, Serializer};

/// The policies a study compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// θ = the floor threshold (3.0 m/s²) throughout: the earlier live study's rule.
    FixedFloor,
    /// One of the infant's levels throughout.
    FixedLevel,
    /// A staircase on each segment's success share ([`Staircase`]).
    Staircase,
    /// The paper's agent: Q-learning on Eq. 3, learning on in the session.
    QEq3,
    /// Q-learning on the harder-kicks reward, in training and in the session.
    QHarder,
    /// The optimal policy of the infant's estimated MDP (value iteration on Eq. 3,
    /// [`super::optimal`]): what the best fixed rule over the levels can do.
    Optimal,
}

impl Policy {
    /// Every policy, in the order of the tables.
    pub const ALL: [Policy; 6] = [
        Policy::FixedFloor,
        Policy::FixedLevel,
        Policy::Staircase,
        Policy::QEq3,
        Policy::QHarder,
        Policy::Optimal,
    ];

    /// The spelling on the command line and in the files.
    pub const fn name(self) -> &'static str {
        match self {
            Policy::FixedFloor => "fixed-floor",
            Policy::FixedLevel => "fixed-level",
            Policy::Staircase => "staircase",
            Policy::QEq3 => "q-eq3",
            Policy::QHarder => "q-harder",
            Policy::Optimal => "optimal",
        }
    }
}

impl std::fmt::Display for Policy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Policy {
    type Err = String;

    fn from_str(text: &str) -> Result<Policy, String> {
        Policy::ALL
            .into_iter()
            .find(|p| p.name() == text)
            .ok_or_else(|| {
                let names = Policy::ALL.map(Policy::name).join(", ");
                format!("`{text}` is not a policy: one of {names}")
            })
    }
}

/// What a study reports of each session, in the order of the tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Movements per segment in the contingency ÷ in the baseline.
    KickRateRatio,
    /// Mean peak of every contingency movement, m/s².
    MeanPeak,
    /// Share of contingency segments with the infant engaged (Eq. 1).
    EngagedShare,
    /// Sum of Eq. 3's reward over the contingency segments.
    Eq3Return,
    /// Level of the last contingency segment (0 = low to 4 = high); none for a θ that is not
    /// one of the infant's levels.
    FinalLevel,
    /// θ of the last contingency segment, m/s².
    FinalThreshold,
    /// Movements per segment in the extinction ÷ in the baseline.
    ExtinctionRateRatio,
}

impl Outcome {
    /// Every outcome.
    pub const ALL: [Outcome; 7] = [
        Outcome::KickRateRatio,
        Outcome::MeanPeak,
        Outcome::EngagedShare,
        Outcome::Eq3Return,
        Outcome::FinalLevel,
        Outcome::FinalThreshold,
        Outcome::ExtinctionRateRatio,
    ];

    /// The key in the JSON rows and the CSV, and the figure's name.
    pub const fn key(self) -> &'static str {
        match self {
            Outcome::KickRateRatio => "kick_rate_ratio",
            Outcome::MeanPeak => "mean_peak_mps2",
            Outcome::EngagedShare => "engaged_share",
            Outcome::Eq3Return => "eq3_return",
            Outcome::FinalLevel => "final_level",
            Outcome::FinalThreshold => "final_threshold_mps2",
            Outcome::ExtinctionRateRatio => "extinction_rate_ratio",
        }
    }

    /// What it is, for a figure's axis.
    pub const fn label(self) -> &'static str {
        match self {
            Outcome::KickRateRatio => "kick rate, contingency ÷ baseline",
            Outcome::MeanPeak => "mean peak of the contingency's movements, m/s²",
            Outcome::EngagedShare => "share of contingency segments engaged",
            Outcome::Eq3Return => "Eq. 3 reward summed over the contingency",
            Outcome::FinalLevel => "level at the contingency's end (0 = low)",
            Outcome::FinalThreshold => "θ at the contingency's end, m/s²",
            Outcome::ExtinctionRateRatio => "kick rate, extinction ÷ baseline",
        }
    }
}

/// Segments of 40 s in each phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct StudyPhases {
    /// Baseline (robot inactive).
    pub baseline: u32,
    /// Contingency.
    pub contingency: u32,
    /// Extinction (robot inactive).
    pub extinction: u32,
}

impl StudyPhases {
    /// The live protocol's defaults: 120 s, 12 × 40 s, 120 s ([`crate::session::config`]).
    pub const DEFAULT: StudyPhases = StudyPhases {
        baseline: 3,
        contingency: 12,
        extinction: 3,
    };
}

/// What a study runs.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyPlan {
    /// The learning agents' settings and the simulated infant's engagement model (the seed
    /// is each session's).
    pub train: TrainSettings,
    /// The first seed.
    pub first_seed: u64,
    /// Sessions per infant and policy, one per seed from `first_seed`.
    pub seeds: u32,
    /// The policies, in order.
    pub policies: Vec<Policy>,
    /// The phases.
    pub phases: StudyPhases,
    /// θ of `fixed-floor`, m/s².
    pub floor_threshold: f32,
    /// The level of `fixed-level`.
    pub fixed_level: usize,
    /// The staircase's shares.
    pub staircase: Staircase,
    /// Whether the learning agents go on learning in the session (a live session's default).
    pub online: bool,
    /// Exploring sessions behind the `optimal` policy's estimate.
    pub optimal_sessions: u32,
}

impl StudyPlan {
    /// `contingency study`'s defaults for `policies` under `train`: 100 held-out seeds from
    /// 1001, the live protocol's phases, θ = 3.0 m/s² for `fixed-floor`, mid-low for
    /// `fixed-level`, the default staircase, learning on in the session, 10 000 exploring
    /// sessions behind `optimal`.
    pub fn new(train: TrainSettings, policies: &[Policy]) -> StudyPlan {
        StudyPlan {
            train,
            first_seed: 1001,
            seeds: 100,
            policies: policies.to_vec(),
            phases: StudyPhases::DEFAULT,
            floor_threshold: 3.0,
            fixed_level: 1,
            staircase: Staircase::DEFAULT,
            online: true,
            optimal_sessions: 10_000,
        }
    }
}

/// What one simulated session showed, in [`Outcome::ALL`]'s order (`None`: not defined for
/// this session, e.g. a ratio to a baseline without movements).
pub type SessionOutcome = [Option<f64>; Outcome::ALL.len()];

/// Movements and their peaks summed over a phase.
#[derive(Debug, Clone, Copy, Default)]
struct PhaseTally {
    segments: u32,
    hits: u32,
    peak_sum: f64,
    engaged: u32,
    eq3: f64,
}

impl PhaseTally {
    fn add(&mut self, record: &contingency_model::segment::SegmentRecord) {
        self.segments += 1;
        self.hits += record.count_hits;
        self.peak_sum += record.avg_acc * f64::from(record.count_hits);
        self.engaged += u32::from(!record.disengaged);
        self.eq3 += record.reward;
    }

    /// Movements per segment.
    fn rate(&self) -> Option<f64> {
        (self.segments > 0).then(|| f64::from(self.hits) / f64::from(self.segments))
    }

    /// This phase's rate ÷ `base`'s.
    fn rate_ratio(&self, base: &PhaseTally) -> Option<f64> {
        match (self.rate(), base.rate()) {
            (Some(rate), Some(base)) if base > 0.0 => Some(rate / base),
            _ => None,
        }
    }
}

/// The simulated infant of the study's sessions.
type Infant = contingency_model::infant::SimulatedInfant<
    contingency_model::groups::PeakSampler,
    contingency_model::engagement::ModelEngagement,
>;

/// Lives one session: baseline, contingency under `policy` from θ = `first_theta`, extinction.
fn session(
    infant: &mut Infant,
    policy: &mut dyn ThresholdPolicy,
    first_theta: f32,
    phases: &StudyPhases,
    gamma: &[f32; LEVELS],
) -> SessionOutcome {
    infant.reset();
    let mut baseline = PhaseTally::default();
    for _ in 0..phases.baseline {
        baseline.add(&infant.segment_before_contingency());
    }
    let (mut contingency, mut theta, mut last) = (PhaseTally::default(), first_theta, None);
    for _ in 0..phases.contingency {
        let record = infant.segment(theta);
        contingency.add(&record);
        last = Some(theta);
        theta = policy.next_threshold(&record);
    }
    // The robot inactive again: now the infant expects its answer, so each movement is a
    // failure to it.
    let mut extinction = PhaseTally::default();
    for _ in 0..phases.extinction {
        extinction.add(&infant.segment(f32::INFINITY));
    }
    let mean_peak =
        (contingency.hits > 0).then(|| contingency.peak_sum / f64::from(contingency.hits));
    let engaged = contingency
        .rate()
        .map(|_| f64::from(contingency.engaged) / f64::from(contingency.segments));
    let level = last.and_then(|t| gamma.iter().position(|&g| g == t));
    [
        contingency.rate_ratio(&baseline),
        mean_peak,
        engaged,
        Some(contingency.eq3),
        level.map(|l| l as f64),
        last.map(f64::from),
        extinction.rate_ratio(&baseline),
    ]
}

/// The seed of a session's simulated infant: a stream of its own, apart from the one the
/// agents are trained against (which [`TrainSettings::simulated_infant`] draws from the seed).
fn session_seed(seed: u64) -> u64 {
    seed ^ 0x5E55_1011_0000_0000
}

/// A mean with its 95 % interval over the sessions where the outcome is defined.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Estimate {
    /// The mean.
    pub mean: f64,
    /// Its 95 % interval (normal approximation).
    pub ci95: [f64; 2],
    /// Sessions behind it.
    pub n: usize,
}

impl Estimate {
    /// The estimate of `values`; `None` if there are none.
    pub fn of(values: &[f64]) -> Option<Estimate> {
        (!values.is_empty()).then(|| {
            let (mean, ci95) = mean95(values);
            Estimate {
                mean,
                ci95,
                n: values.len(),
            }
        })
    }
}

/// One infant under one policy, over the seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyRow {
    /// The infant.
    pub infant: String,
    /// The policy.
    pub policy: Policy,
    /// Sessions simulated.
    pub sessions: u32,
    /// Each outcome's estimate, in [`Outcome::ALL`]'s order.
    pub estimates: [Option<Estimate>; Outcome::ALL.len()],
}

/// One line of `study.csv`: one row's estimate of one outcome.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CsvRow {
    /// The infant.
    pub infant: String,
    /// The policy's name.
    pub policy: &'static str,
    /// The outcome's key.
    pub outcome: &'static str,
    /// Its mean.
    #[serde(serialize_with = "crate::decimal::plain")]
    pub mean: f64,
    /// Its 95 % interval's lower end.
    #[serde(serialize_with = "crate::decimal::plain")]
    pub ci95_lo: f64,
    /// Its 95 % interval's upper end.
    #[serde(serialize_with = "crate::decimal::plain")]
    pub ci95_hi: f64,
    /// Sessions behind it.
    pub n: usize,
}

/// The lines of `study.csv`: each row's estimate of each outcome it defines, in
/// [`Outcome::ALL`]'s order.
pub fn csv_rows(rows: &[StudyRow]) -> Vec<CsvRow> {
    let mut lines = Vec::new();
    for row in rows {
        for outcome in Outcome::ALL {
            if let Some(e) = row.estimate(outcome) {
                lines.push(CsvRow {
                    infant: row.infant.clone(),
                    policy: row.policy.name(),
                    outcome: outcome.key(),
                    mean: e.mean,
                    ci95_lo: e.ci95[0],
                    ci95_hi: e.ci95[1],
                    n: e.n,
                });
            }
        }
    }
    lines
}

impl StudyRow {
    /// The estimate of `outcome`.
    pub fn estimate(&self, outcome: Outcome) -> Option<&Estimate> {
        let i = Outcome::ALL.iter().position(|&o| o == outcome)?;
        self.estimates[i].as_ref()
    }

    fn of(infant: &str, policy: Policy, sessions: &[SessionOutcome]) -> StudyRow {
        let estimates = std::array::from_fn(|i| {
            let values: Vec<f64> = sessions.iter().filter_map(|s| s[i]).collect();
            Estimate::of(&values)
        });
        StudyRow {
            infant: infant.to_owned(),
            policy,
            sessions: sessions.len() as u32,
            estimates,
        }
    }
}

/// `{"infant", "policy", "sessions", "kick_rate_ratio": {"mean", "ci95", "n"}, …}`, an
/// outcome defined in no session being `null`.
impl Serialize for StudyRow {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(3 + Outcome::ALL.len()))?;
        map.serialize_entry("infant", &self.infant)?;
        map.serialize_entry("policy", self.policy.name())?;
        map.serialize_entry("sessions", &self.sessions)?;
        for (outcome, estimate) in Outcome::ALL.iter().zip(&self.estimates) {
            map.serialize_entry(outcome.key(), estimate)?;
        }
        map.end()
    }
}

/// Builds `policy`'s session policy for `seed` and its first θ.
fn policy_for(
    plan: &StudyPlan,
    profile: &Profile,
    policy: Policy,
    seed: u64,
    optimal: Option<&[Action; STATES]>,
) -> (Box<dyn ThresholdPolicy>, f32) {
    let gamma = profile.gamma();
    let start = plan.train.start_level;
    let trained = |reward| {
        let settings = TrainSettings {
            seed,
            reward,
            ..plan.train
        };
        AdaptivePolicy::new(settings.train(profile, |_| {}), gamma, start, plan.online)
    };
    match policy {
        Policy::FixedFloor => (Box::new(plan.floor_threshold), plan.floor_threshold),
        Policy::FixedLevel => {
            let theta = gamma[plan.fixed_level.min(LEVELS - 1)];
            (Box::new(theta), theta)
        }
        Policy::Staircase => {
            let stairs = OverLevels::new(plan.staircase, gamma, start);
            let theta = stairs.threshold();
            (Box::new(stairs), theta)
        }
        Policy::QEq3 => {
            let agent = trained(RewardModel::Eq3);
            let theta = agent.threshold();
            (Box::new(agent), theta)
        }
        Policy::QHarder => {
            let agent = trained(RewardModel::HarderKicks);
            let theta = agent.threshold();
            let reward = RewardModel::HarderKicks.build();
            (
                Box::new(Repaid {
                    policy: agent,
                    reward,
                }),
                theta,
            )
        }
        Policy::Optimal => {
            let rule = optimal.copied().unwrap_or([Action::Stay; STATES]);
            let follow = OverLevels::new(rule, gamma, start);
            let theta = follow.threshold();
            (Box::new(follow), theta)
        }
    }
}

/// One infant's rows: every policy of the plan over every seed.
pub fn study_infant(plan: &StudyPlan, profile: &Profile) -> Vec<StudyRow> {
    let optimal = plan.policies.contains(&Policy::Optimal).then(|| {
        let settings = TrainSettings {
            seed: plan.first_seed,
            reward: RewardModel::Eq3,
            ..plan.train
        };
        optimum(&settings, profile, plan.optimal_sessions).policy
    });
    let gamma = profile.gamma();
    plan.policies
        .iter()
        .map(|&policy| {
            let sessions: Vec<SessionOutcome> = (0..u64::from(plan.seeds))
                .map(|i| {
                    let seed = plan.first_seed + i;
                    let (mut rule, theta) =
                        policy_for(plan, profile, policy, seed, optimal.as_ref());
                    let mut infant = TrainSettings {
                        seed: session_seed(seed),
                        ..plan.train
                    }
                    .simulated_infant(profile);
                    session(&mut infant, rule.as_mut(), theta, &plan.phases, &gamma)
                })
                .collect();
            StudyRow::of(&profile.infant, policy, &sessions)
        })
        .collect()
}

/// Every infant's rows, one thread per infant, in the order of `profiles`.
pub fn study(plan: &StudyPlan, profiles: &[Profile]) -> Vec<StudyRow> {
    per_infant(profiles, |profile| study_infant(plan, profile))
        .into_iter()
        .flatten()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use contingency_model::engagement::EngagementModel;

    fn profile(id: &str) -> Profile {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants");
        Profile::load(&dir.join(format!("{id}.toml"))).expect("profile")
    }

    fn plan(engagement: EngagementModel, seeds: u32) -> StudyPlan {
        let train = TrainSettings {
            engagement,
            ..TrainSettings::CALIBRATED
        };
        StudyPlan {
            seeds,
            optimal_sessions: 200,
            ..StudyPlan::new(train, &Policy::ALL)
        }
    }

    #[test]
    fn a_study_is_the_same_for_the_same_seeds_and_has_every_policy() {
        let u05 = profile("U05");
        let plan = plan(EngagementModel::Learning, 4);
        let rows = study_infant(&plan, &u05);
        assert_eq!(rows, study_infant(&plan, &u05));
        let names: Vec<&str> = rows.iter().map(|r| r.policy.name()).collect();
        assert_eq!(names, Policy::ALL.map(Policy::name));
        assert!(rows.iter().all(|r| r.sessions == 4));
    }

    #[test]
    fn without_engagement_the_kick_rate_does_not_follow_the_policy() {
        // The `none` infant moves at its profile's rate whatever θ is: every policy's ratio
        // is 1 within its interval, and Eq. 3, which falls as θ rises for such an infant, pays
        // the fixed floor most.
        let u07 = profile("U07");
        let rows = study_infant(&plan(EngagementModel::None, 40), &u07);
        for row in &rows {
            let ratio = row.estimate(Outcome::KickRateRatio).expect("a ratio");
            assert!(ratio.ci95[0] < 1.0 && 1.0 < ratio.ci95[1], "{row:?}");
        }
        let eq3 = |row: &StudyRow| row.estimate(Outcome::Eq3Return).expect("a return").mean;
        assert!(
            rows[1..].iter().all(|row| eq3(row) < eq3(&rows[0])),
            "{rows:?}"
        );
        let floor = &rows[0];
        assert!(
            floor.estimate(Outcome::FinalLevel).is_none(),
            "3.0 is not a level of U07"
        );
        let fixed = rows[1].estimate(Outcome::FinalLevel).expect("a level");
        assert_eq!((fixed.mean, fixed.ci95), (1.0, [1.0, 1.0]));
    }
}
