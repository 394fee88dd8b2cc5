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

use super::agent::Agent;
use super::first_visit::{FirstVisit, Typical};
use super::interval::{mean95, wilson95};
use super::live::AdaptivePolicy;
use super::optimal::{HorizonOptimum, horizon_optimum};
use super::per_infant::per_infant;
use super::policies::{OverLevels, Random, Repaid, Staircase};
use super::settings::{RewardModel, TrainSettings};
use crate::pipeline::ThresholdPolicy;
use crate::shard::Shard;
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
    /// The finite-horizon optimum of the infant's estimated MDP for the study's return
    /// (Eq. 3 summed over the contingency's segments, undiscounted, the segment's index in
    /// the state; [`super::optimal::horizon_optimum`]): on the estimate, no policy over the
    /// levels does better, so one that does beyond its paired interval shows the estimate
    /// is off.
    Optimal,
    /// The paper's agent from an untrained table, learning in the session only: what the
    /// training adds.
    QUntrained,
    /// A level move (down, stay or up) drawn uniformly after every segment: what any rule
    /// must beat.
    Random,
    /// For an infant never recorded: Γ from its own baseline shrunk towards the population,
    /// each level by Thompson sampling on Eq. 3's expected reward ([`FirstVisit`]).
    FirstVisit,
}

impl Policy {
    /// Every policy, in the order of the tables.
    pub const ALL: [Policy; 9] = [
        Policy::FixedFloor,
        Policy::FixedLevel,
        Policy::Staircase,
        Policy::QEq3,
        Policy::QHarder,
        Policy::Optimal,
        Policy::QUntrained,
        Policy::Random,
        Policy::FirstVisit,
    ];

    /// Those `study` compares unless told: all but the two controls.
    pub const DEFAULT: [Policy; 6] = [
        Policy::FixedFloor,
        Policy::FixedLevel,
        Policy::Staircase,
        Policy::QEq3,
        Policy::QHarder,
        Policy::Optimal,
    ];

    /// Whether every θ the policy sets is one of the infant's levels: the class the optimum
    /// is the best of. (`first-visit` sets its own levels, from the baseline.)
    pub const fn over_levels(self) -> bool {
        !matches!(self, Policy::FixedFloor | Policy::FirstVisit)
    }

    /// The spelling on the command line and in the files.
    pub const fn name(self) -> &'static str {
        match self {
            Policy::FixedFloor => "fixed-floor",
            Policy::FixedLevel => "fixed-level",
            Policy::Staircase => "staircase",
            Policy::QEq3 => "q-eq3",
            Policy::QHarder => "q-harder",
            Policy::Optimal => "optimal",
            Policy::QUntrained => "q-untrained",
            Policy::Random => "random",
            Policy::FirstVisit => "first-visit",
        }
    }
}

impl std::fmt::Display for Policy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A policy in files is its name.
impl serde::Serialize for Policy {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for Policy {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Policy, D::Error> {
        let name = String::deserialize(deserializer)?;
        name.parse().map_err(serde::de::Error::custom)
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

    /// Its place in [`Outcome::ALL`], and so in a [`SessionOutcome`] and a row's estimates.
    pub const fn index(self) -> usize {
        self as usize
    }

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
    /// The policy every row is compared with, session by session on the same seeds.
    pub reference: Policy,
    /// The kick rate ratio (contingency ÷ baseline) at or above which a session counts as
    /// learned: the lab's criterion.
    pub learned_ratio: f64,
    /// Infants whose sessions draw their parameters from a posterior of `infer` (one draw per
    /// seed), so that the outcomes carry the uncertainty of what was measured.
    pub models: Vec<InfantModel>,
    /// The population's typical infant, which `first-visit` shrinks a baseline towards.
    pub first_visit_prior: Typical,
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
            reference: Policy::FixedFloor,
            learned_ratio: 1.5,
            models: Vec::new(),
            first_visit_prior: Typical::built_in(),
        }
    }
}

/// One infant as measured: its profile at each posterior draw (`contingency infer`), and the
/// dead time after each movement its records show.
#[derive(Debug, Clone, PartialEq)]
pub struct InfantModel {
    /// The infant.
    pub infant: String,
    /// The profile at each draw.
    pub draws: Vec<Profile>,
    /// Dead time after each movement, s.
    pub dead_s: f64,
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

/// A session's policy as the contingency begins: the rule, its first θ and the levels its θ
/// are.
pub struct Started {
    /// The rule.
    pub policy: Box<dyn ThresholdPolicy>,
    /// θ of the first contingency segment.
    pub theta: f32,
    /// The levels.
    pub gamma: [f32; LEVELS],
}

/// Lives one session: baseline, contingency under the policy `start` gives from the
/// baseline's peaks, extinction.
fn session(
    infant: &mut Infant,
    start: impl FnOnce(&[f64]) -> Started,
    phases: &StudyPhases,
) -> SessionOutcome {
    infant.reset();
    let mut baseline = PhaseTally::default();
    for _ in 0..phases.baseline {
        baseline.add(&infant.segment_before_contingency());
    }
    let peaks: Vec<f64> = infant.take_log().iter().map(|m| m.peak).collect();
    let Started {
        mut policy,
        theta,
        gamma,
    } = start(&peaks);
    let (mut contingency, mut theta, mut last) = (PhaseTally::default(), theta, None);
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
    infant.take_log();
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
    /// Each outcome's estimate, in [`Outcome::ALL`]'s order.
    pub estimates: [Option<Estimate>; Outcome::ALL.len()],
    /// Each session's outcomes, in seed order.
    pub sessions_seen: Vec<Seen>,
    /// Each outcome's difference from the reference policy, paired by seed.
    pub vs_reference: [Option<Paired>; Outcome::ALL.len()],
    /// The share of sessions meeting the learning criterion.
    pub learned_share: Share,
    /// A `first-visit` row's differences from the agent trained on the infant's own profile
    /// (`q-eq3`, an oracle with past data) and from `fixed-floor`, paired by seed, where
    /// those were studied; empty for the other rows.
    pub gaps: Vec<(Policy, [Option<Paired>; Outcome::ALL.len()])>,
}

/// One simulated session as `--sessions-csv` lists it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Seen {
    /// Its seed.
    pub seed: u64,
    /// The posterior draw its infant was, under `--model`.
    pub draw: Option<usize>,
    /// What it showed.
    pub outcome: SessionOutcome,
}

/// A difference from the reference, session by session.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Paired {
    /// Mean of policy − reference.
    pub mean: f64,
    /// Its 95 % interval (normal approximation over the pairs).
    pub ci95: [f64; 2],
    /// Share of pairs in which the policy's value is above the reference's (ties half).
    pub p_beats: f64,
    /// Pairs behind it.
    pub n: usize,
}

impl Paired {
    /// The paired comparison of `ours` with `theirs`, over the seeds where both are defined.
    fn of(ours: &[Option<f64>], theirs: &[Option<f64>]) -> Option<Paired> {
        let diffs: Vec<f64> = ours
            .iter()
            .zip(theirs)
            .filter_map(|(a, b)| Some((*a)? - (*b)?))
            .collect();
        (!diffs.is_empty()).then(|| {
            let (mean, ci95) = mean95(&diffs);
            let wins: f64 = diffs
                .iter()
                .map(|d| {
                    if *d > 0.0 {
                        1.0
                    } else if *d == 0.0 {
                        0.5
                    } else {
                        0.0
                    }
                })
                .sum();
            Paired {
                mean,
                ci95,
                p_beats: wins / diffs.len() as f64,
                n: diffs.len(),
            }
        })
    }
}

/// A share of sessions with its Wilson 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Share {
    /// The share.
    pub share: f64,
    /// Its 95 % interval.
    pub ci95: [f64; 2],
    /// Sessions behind it (those with a defined ratio).
    pub n: usize,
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

/// One line of `--sessions-csv`: one simulated session under one policy.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SessionCsvRow {
    /// The infant.
    pub infant: String,
    /// The policy's name.
    pub policy: &'static str,
    /// The session's seed.
    pub seed: u64,
    /// The posterior draw its infant was (`--model`), else empty.
    pub draw: Option<usize>,
    /// [`Outcome::KickRateRatio`].
    pub kick_rate_ratio: Option<f64>,
    /// [`Outcome::MeanPeak`].
    pub mean_peak_mps2: Option<f64>,
    /// [`Outcome::EngagedShare`].
    pub engaged_share: Option<f64>,
    /// [`Outcome::Eq3Return`].
    pub eq3_return: Option<f64>,
    /// [`Outcome::FinalLevel`].
    pub final_level: Option<f64>,
    /// [`Outcome::FinalThreshold`].
    pub final_threshold_mps2: Option<f64>,
    /// [`Outcome::ExtinctionRateRatio`].
    pub extinction_rate_ratio: Option<f64>,
}

/// The lines of `--sessions-csv`: every row's sessions in seed order.
pub fn session_rows(rows: &[StudyRow]) -> Vec<SessionCsvRow> {
    rows.iter()
        .flat_map(|row| {
            row.sessions_seen.iter().map(|s| {
                let o = |outcome: Outcome| s.outcome[outcome.index()];
                SessionCsvRow {
                    infant: row.infant.clone(),
                    policy: row.policy.name(),
                    seed: s.seed,
                    draw: s.draw,
                    kick_rate_ratio: o(Outcome::KickRateRatio),
                    mean_peak_mps2: o(Outcome::MeanPeak),
                    engaged_share: o(Outcome::EngagedShare),
                    eq3_return: o(Outcome::Eq3Return),
                    final_level: o(Outcome::FinalLevel),
                    final_threshold_mps2: o(Outcome::FinalThreshold),
                    extinction_rate_ratio: o(Outcome::ExtinctionRateRatio),
                }
            })
        })
        .collect()
}

impl StudyRow {
    /// The estimate of `outcome`.
    pub fn estimate(&self, outcome: Outcome) -> Option<&Estimate> {
        self.estimates[outcome.index()].as_ref()
    }

    fn of(infant: &str, policy: Policy, sessions: Vec<Seen>, learned_ratio: f64) -> StudyRow {
        let estimates = std::array::from_fn(|i| {
            let values: Vec<f64> = sessions.iter().filter_map(|s| s.outcome[i]).collect();
            Estimate::of(&values)
        });
        let ratio = Outcome::KickRateRatio.index();
        let ratios: Vec<f64> = sessions.iter().filter_map(|s| s.outcome[ratio]).collect();
        let learned = ratios.iter().filter(|r| **r >= learned_ratio).count();
        let n = ratios.len();
        StudyRow {
            infant: infant.to_owned(),
            policy,
            estimates,
            sessions_seen: sessions,
            vs_reference: [None; Outcome::ALL.len()],
            gaps: Vec::new(),
            learned_share: Share {
                share: if n > 0 {
                    learned as f64 / n as f64
                } else {
                    0.0
                },
                ci95: wilson95(learned as u64, n as u64),
                n,
            },
        }
    }

    /// Each outcome of this session set, seed by seed.
    fn column(&self, i: usize) -> Vec<Option<f64>> {
        self.sessions_seen.iter().map(|s| s.outcome[i]).collect()
    }

    /// Each outcome's difference from `other`'s row, seed by seed.
    fn paired_with(&self, other: &StudyRow) -> [Option<Paired>; Outcome::ALL.len()] {
        std::array::from_fn(|i| Paired::of(&self.column(i), &other.column(i)))
    }

    /// Fills `vs_reference` against `reference`'s row.
    fn compare_with(&mut self, reference: &StudyRow) {
        self.vs_reference = self.paired_with(reference);
    }

    /// Fills a `first-visit` row's `gaps` from the other rows of its infant.
    fn fill_gaps(&mut self, rows: &[StudyRow]) {
        if self.policy != Policy::FirstVisit {
            return;
        }
        self.gaps = [Policy::QEq3, Policy::FixedFloor]
            .into_iter()
            .filter_map(|to| rows.iter().find(|r| r.policy == to))
            .map(|other| (other.policy, self.paired_with(other)))
            .collect();
    }
}

/// `{OUTCOME: {"mean", "ci95", "p_beats", "n"}}`, `null` where no pair is defined.
fn paired_map(paired: &[Option<Paired>]) -> serde_json::Map<String, serde_json::Value> {
    Outcome::ALL
        .iter()
        .zip(paired)
        .map(|(o, p)| {
            (
                o.key().to_owned(),
                serde_json::to_value(p).unwrap_or_default(),
            )
        })
        .collect()
}

/// `{"infant", "policy", "sessions", "kick_rate_ratio": {"mean", "ci95", "n"}, …,
/// "vs_reference": {OUTCOME: {"mean", "ci95", "p_beats", "n"}}, "learned_share": {"share",
/// "ci95", "n"}, "gaps": {POLICY: {OUTCOME: …}}}`, an outcome defined in no session being
/// `null`.
impl Serialize for StudyRow {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(6 + Outcome::ALL.len()))?;
        map.serialize_entry("infant", &self.infant)?;
        map.serialize_entry("policy", self.policy.name())?;
        map.serialize_entry("sessions", &self.sessions_seen.len())?;
        for (outcome, estimate) in Outcome::ALL.iter().zip(&self.estimates) {
            map.serialize_entry(outcome.key(), estimate)?;
        }
        map.serialize_entry("vs_reference", &paired_map(&self.vs_reference))?;
        map.serialize_entry("learned_share", &self.learned_share)?;
        let gaps: serde_json::Map<String, serde_json::Value> = self
            .gaps
            .iter()
            .map(|(to, paired)| (to.name().to_owned(), paired_map(paired).into()))
            .collect();
        map.serialize_entry("gaps", &gaps)?;
        map.end()
    }
}

/// Builds `policy`'s session policy for `seed` once the baseline gave `baseline` peaks;
/// `optimal` gives the infant's optimum (computed once, when first asked for).
fn policy_for(
    plan: &StudyPlan,
    profile: &Profile,
    policy: Policy,
    seed: u64,
    optimal: &dyn Fn() -> HorizonOptimum,
    baseline: &[f64],
) -> Started {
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
    let fixed = |theta: f32| Started {
        policy: Box::new(theta),
        theta,
        gamma,
    };
    let over = |policy: Box<dyn ThresholdPolicy>, theta: f32| Started {
        policy,
        theta,
        gamma,
    };
    match policy {
        Policy::FixedFloor => fixed(plan.floor_threshold),
        Policy::FixedLevel => fixed(gamma[plan.fixed_level.min(LEVELS - 1)]),
        Policy::Staircase => {
            let stairs = OverLevels::new(plan.staircase, gamma, start);
            let theta = stairs.threshold();
            over(Box::new(stairs), theta)
        }
        Policy::QEq3 => {
            let agent = trained(RewardModel::Eq3);
            let theta = agent.threshold();
            over(Box::new(agent), theta)
        }
        Policy::QHarder => {
            let agent = trained(RewardModel::HarderKicks);
            let theta = agent.threshold();
            let reward = RewardModel::HarderKicks.build();
            over(
                Box::new(Repaid {
                    policy: agent,
                    reward,
                }),
                theta,
            )
        }
        Policy::Optimal => {
            let follow = OverLevels::timed(optimal().rules, gamma, start);
            let theta = follow.threshold();
            over(Box::new(follow), theta)
        }
        Policy::QUntrained => {
            let settings = TrainSettings { seed, ..plan.train };
            let agent = Agent::new(settings.learning(profile), seed);
            let agent = AdaptivePolicy::new(agent, gamma, start, true);
            let theta = agent.threshold();
            over(Box::new(agent), theta)
        }
        Policy::Random => {
            let follow = OverLevels::new(Random::new(seed), gamma, start);
            let theta = follow.threshold();
            over(Box::new(follow), theta)
        }
        Policy::FirstVisit => {
            let first = FirstVisit::new(baseline, &plan.first_visit_prior, start, seed);
            Started {
                theta: first.threshold(),
                gamma: first.gamma(),
                policy: Box::new(first),
            }
        }
    }
}

/// One session of `profile` (or of a draw of its `model`) under `policy` on `seed`.
pub fn one_session(
    plan: &StudyPlan,
    profile: &Profile,
    model: Option<&InfantModel>,
    policy: Policy,
    seed: u64,
    optimal: &dyn Fn() -> HorizonOptimum,
) -> Seen {
    let (mut infant, draw) = session_infant(plan, profile, model, seed);
    let start = |peaks: &[f64]| policy_for(plan, profile, policy, seed, optimal, peaks);
    let outcome = session(&mut infant, start, &plan.phases);
    Seen {
        seed,
        draw,
        outcome,
    }
}

/// One infant's part of a study.
#[derive(Debug, Clone, PartialEq)]
pub struct InfantStudy {
    /// Its rows, in the plan's policy order.
    pub rows: Vec<StudyRow>,
    /// Its optimum and how the policies fared against it, if `optimal` was studied.
    pub optimum: Option<OptimumCheck>,
}

/// The finite-horizon optimum of one infant, checked against the policies.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OptimumCheck {
    /// The infant.
    pub infant: String,
    /// What it is.
    pub kind: &'static str,
    /// V*₀ at the engaged start: the optimum's expected Eq. 3 return on the estimate.
    pub v_start: f64,
    /// Exploring sessions behind each of the two estimates.
    pub sessions: u32,
    /// Whether the second, independent estimate gives the same rule in every cell.
    pub stable: bool,
    /// (segment, state) cells where it does not.
    pub unstable_cells: Vec<(usize, usize)>,
    /// Cells in all.
    pub cells: usize,
    /// Policies over the levels whose Eq. 3 return beats the optimum's beyond the paired 95 %
    /// interval: none, unless the estimate is off. (`fixed-floor`'s θ is not one of the
    /// levels, so the optimum is no bound for it.)
    pub beaten_by: Vec<(&'static str, Paired)>,
}

/// One infant's rows: every policy of the plan over every seed, each compared with the
/// reference policy's row seed by seed, and the optimum checked against them.
pub fn study_infant(plan: &StudyPlan, profile: &Profile) -> InfantStudy {
    assemble(plan, infant_sessions(plan, profile, Shard::WHOLE))
}

/// What one infant's sessions showed, over the seeds of one shard: the part of a study a
/// shard computes and a merge joins ([`merge_sessions`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InfantSessions {
    /// The infant.
    pub infant: String,
    /// Each policy's sessions (in the plan's order), in seed order.
    pub sessions: Vec<Vec<Seen>>,
    /// Its optimum, if `optimal` was studied.
    pub optimum: Option<OptimumFacts>,
}

/// What the check of the optimum needs of it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OptimumFacts {
    /// V*₀ at the engaged start level.
    pub v_start: f64,
    /// Exploring sessions behind each estimate.
    pub sessions: u32,
    /// (segment, state) cells where the second estimate differs.
    pub unstable: Vec<(usize, usize)>,
    /// Cells in all.
    pub cells: usize,
}

/// Every policy's sessions of `profile` over the seeds `shard` owns (seed index i is shard
/// i mod N's), and the infant's optimum if a policy asked for it.
pub fn infant_sessions(plan: &StudyPlan, profile: &Profile, shard: Shard) -> InfantSessions {
    let cell = std::cell::OnceCell::new();
    let optimal = || {
        cell.get_or_init(|| {
            let settings = TrainSettings {
                seed: plan.first_seed,
                reward: RewardModel::Eq3,
                ..plan.train
            };
            horizon_optimum(
                &settings,
                profile,
                plan.phases.contingency,
                plan.optimal_sessions,
            )
        })
        .clone()
    };
    let model = plan.models.iter().find(|m| m.infant == profile.infant);
    let seeds: Vec<u64> = (0..u64::from(plan.seeds))
        .filter(|i| shard.owns(*i as usize))
        .map(|i| plan.first_seed + i)
        .collect();
    let sessions = plan
        .policies
        .iter()
        .map(|&policy| {
            seeds
                .iter()
                .map(|&seed| one_session(plan, profile, model, policy, seed, &optimal))
                .collect()
        })
        .collect();
    let start = super::agent::State {
        disengaged: false,
        level: plan.train.start_level,
    };
    InfantSessions {
        infant: profile.infant.clone(),
        sessions,
        optimum: cell.get().map(|o| OptimumFacts {
            v_start: o.v_start[start.index()],
            sessions: o.sessions,
            unstable: o.unstable.clone(),
            cells: o.rules.len() * o.v_start.len(),
        }),
    }
}

/// One infant's rows from its sessions: each compared with the reference policy's seed by
/// seed, `first-visit`'s gaps, and the optimum checked against them.
pub fn assemble(plan: &StudyPlan, part: InfantSessions) -> InfantStudy {
    let mut rows: Vec<StudyRow> = plan
        .policies
        .iter()
        .zip(part.sessions)
        .map(|(&policy, sessions)| StudyRow::of(&part.infant, policy, sessions, plan.learned_ratio))
        .collect();
    if let Some(reference) = rows.iter().find(|r| r.policy == plan.reference).cloned() {
        for row in &mut rows {
            row.compare_with(&reference);
        }
    }
    let others = rows.clone();
    for row in &mut rows {
        row.fill_gaps(&others);
    }
    let optimum = part.optimum.map(|o| check_optimum(&part.infant, &o, &rows));
    InfantStudy { rows, optimum }
}

/// Joins the shards' parts of a study (each shard's parts in the order of the profiles)
/// into every infant's sessions in seed order; an error names what does not fit.
pub fn merge_sessions(
    plan: &StudyPlan,
    shards: Vec<Vec<InfantSessions>>,
) -> Result<Vec<InfantSessions>, String> {
    let mut merged: Vec<InfantSessions> = Vec::new();
    for part in shards.into_iter().flatten() {
        if part.sessions.len() != plan.policies.len() {
            return Err(format!(
                "infant {} has the sessions of {} policies, the options name {}",
                part.infant,
                part.sessions.len(),
                plan.policies.len()
            ));
        }
        match merged.iter_mut().find(|m| m.infant == part.infant) {
            None => merged.push(part),
            Some(m) => {
                if m.optimum != part.optimum || m.sessions.len() != part.sessions.len() {
                    return Err(format!("the shards disagree on infant {}", part.infant));
                }
                for (all, more) in m.sessions.iter_mut().zip(part.sessions) {
                    all.extend(more);
                }
            }
        }
    }
    let want: Vec<u64> = (0..u64::from(plan.seeds))
        .map(|i| plan.first_seed + i)
        .collect();
    for m in &mut merged {
        for sessions in &mut m.sessions {
            sessions.sort_by_key(|s| s.seed);
            if sessions.iter().map(|s| s.seed).ne(want.iter().copied()) {
                return Err(format!(
                    "infant {}'s sessions are not every seed once",
                    m.infant
                ));
            }
        }
    }
    Ok(merged)
}

/// How `rows` fared against the optimum `o`'s row, on Eq. 3's return, seed by seed.
fn check_optimum(infant: &str, o: &OptimumFacts, rows: &[StudyRow]) -> OptimumCheck {
    let eq3 = Outcome::Eq3Return.index();
    let optimal = rows.iter().find(|r| r.policy == Policy::Optimal);
    let beaten_by = rows
        .iter()
        .filter(|r| r.policy != Policy::Optimal && r.policy.over_levels())
        .filter_map(|r| {
            let paired = Paired::of(&r.column(eq3), &optimal?.column(eq3))?;
            (paired.ci95[0] > 0.0).then_some((r.policy.name(), paired))
        })
        .collect();
    OptimumCheck {
        infant: infant.to_owned(),
        kind: "finite-horizon optimum over the levels of the estimated MDP: Eq. 3 summed over the contingency, undiscounted, segment index in the state",
        v_start: o.v_start,
        sessions: o.sessions,
        stable: o.unstable.is_empty(),
        unstable_cells: o.unstable.clone(),
        cells: o.cells,
        beaten_by,
    }
}

/// The simulated infant of seed `seed`'s sessions: the profile's, or under a model one
/// posterior draw's (picked by the seed, the same for every policy), with its dead time.
fn session_infant(
    plan: &StudyPlan,
    profile: &Profile,
    model: Option<&InfantModel>,
    seed: u64,
) -> (Infant, Option<usize>) {
    let settings = TrainSettings {
        seed: session_seed(seed),
        ..plan.train
    };
    let (infant, draw) = match model {
        None => (settings.simulated_infant(profile), None),
        Some(model) => {
            let draw = (session_seed(seed).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11) as usize
                % model.draws.len();
            let infant = settings
                .simulated_infant(&model.draws[draw])
                .with_dead_time(model.dead_s);
            (infant, Some(draw))
        }
    };
    // The baseline's peaks are what `first-visit` starts from.
    (infant.with_log(), draw)
}

/// Every infant's sessions over the seeds of `shard`, one thread per infant, in the order
/// of `profiles`.
pub fn study(plan: &StudyPlan, profiles: &[Profile], shard: Shard) -> Vec<InfantSessions> {
    per_infant(profiles, |profile| infant_sessions(plan, profile, shard))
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
            ..StudyPlan::new(train, &Policy::DEFAULT)
        }
    }

    #[test]
    fn a_study_is_the_same_for_the_same_seeds_and_has_every_policy() {
        let u05 = profile("U05");
        let plan = plan(EngagementModel::Learning, 4);
        let rows = study_infant(&plan, &u05).rows;
        assert_eq!(rows, study_infant(&plan, &u05).rows);
        let names: Vec<&str> = rows.iter().map(|r| r.policy.name()).collect();
        assert_eq!(names, Policy::DEFAULT.map(Policy::name));
        assert!(rows.iter().all(|r| r.sessions_seen.len() == 4));
        assert!(
            Outcome::ALL.iter().enumerate().all(|(i, o)| o.index() == i),
            "index() is the place in ALL"
        );
    }

    #[test]
    fn without_engagement_the_kick_rate_does_not_follow_the_policy() {
        // The `none` infant moves at its profile's rate whatever θ is: every policy's ratio
        // is 1 within its interval, and Eq. 3, which falls as θ rises for such an infant, pays
        // the fixed floor most.
        let u07 = profile("U07");
        let rows = study_infant(&plan(EngagementModel::None, 40), &u07).rows;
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
