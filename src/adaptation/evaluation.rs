//! The paper's simulation evaluation of one infant (`contingency sim`): its policy trained
//! with the calibrated settings, the seed sweep of the paper's findings, the table before
//! training, and, if asked, the optimum by value iteration and the sweep's policies against
//! it; and the sweep's rows for `sweep.csv`.

use super::agent::{Action, Agent, QTable, STATES, State};
use super::optimal::{Comparison, OptimalReport, greedy_policy, optimum};
use super::qtable::{self, TableReport};
use super::settings::TrainSettings;
use super::sweep::{Frequencies, SeedOutcome, paper_q};
use crate::decimal;
use crate::shard::Shard;
use contingency_model::profile::Profile;
use contingency_model::{LEVEL_NAMES, LEVELS};
use serde::Serialize;

/// Segments per level behind the stay values.
const STAY_SEGMENTS: u32 = 4000;

/// One infant's results.
#[derive(Debug, Serialize)]
pub struct InfantResult {
    /// Infant id.
    pub infant: String,
    /// Γ.
    pub thresholds: [f64; LEVELS],
    /// The table trained with the first seed.
    #[serde(flatten)]
    pub table: TableReport,
    /// The same table, for the figure.
    #[serde(skip)]
    pub qtable: QTable,
    /// Mean reward of a segment when θ stays at each level (the infant settled).
    pub stay_rewards: [f64; LEVELS],
    /// Each seed's outcome.
    pub sweep: Vec<SeedOutcome>,
    /// How often each finding held.
    pub frequencies: Frequencies,
    /// The paper's best-Q range for S0–S2, when it gives one.
    pub paper_q: Option<(f64, f64)>,
    /// The table before training (the optimistic prior), as the best-Q check reads it.
    pub untrained: Untrained,
    /// The optimum by value iteration (`--optimal`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub optimal: Option<OptimalReport>,
    /// The sweep's greedy policies against it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q_learning_vs_optimal: Option<Comparison>,
}

/// What the best-Q check makes of the table before any training.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Untrained {
    /// Its best-action Q of S0, S1, S2 (the prior).
    pub best_q_low_to_mid: [f64; 3],
    /// Whether they lie near the paper's range (none without one).
    pub near_paper: Option<bool>,
}

/// The untrained table of `profile` under `train`, against the paper's range `paper`.
fn untrained(profile: &Profile, train: &TrainSettings, paper: Option<(f64, f64)>) -> Untrained {
    let agent = Agent::new(train.learning(profile), train.seed);
    let outcome = SeedOutcome::of(&agent, train.seed);
    Untrained {
        best_q_low_to_mid: outcome.best_q_low_to_mid,
        near_paper: paper.map(|r| outcome.q_near(r)),
    }
}

/// One seed of the sweep: what its trained agent shows, and its greedy policy.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct SeedRun {
    /// What it shows.
    pub outcome: SeedOutcome,
    /// Its greedy action in each state.
    pub policy: [Action; STATES],
}

/// The sweep's seeds of `shard` (seed index i is shard i mod N's), from `train.seed`: one
/// training each.
pub fn sweep(profile: &Profile, train: &TrainSettings, seeds: u32, shard: Shard) -> Vec<SeedRun> {
    (0..u64::from(seeds))
        .filter(|i| shard.owns(*i as usize))
        .map(|i| {
            let seed = train.seed.wrapping_add(i);
            let agent = TrainSettings { seed, ..*train }.train(profile, |_| {});
            SeedRun {
                outcome: SeedOutcome::of(&agent, seed),
                policy: greedy_policy(agent.table()),
            }
        })
        .collect()
}

/// Measures one infant from its sweep's `runs` (every seed, in order). The table shown is
/// the first seed's, trained again (as the sweep trained it: the same table).
pub fn assemble(
    profile: &Profile,
    train: &TrainSettings,
    runs: Vec<SeedRun>,
    optimal: Option<u32>,
) -> InfantResult {
    let paper = paper_q(&profile.infant);
    let qtable = train.train(profile, |_| {}).table().clone();
    let policies: Vec<[Action; STATES]> = runs.iter().map(|r| r.policy).collect();
    let sweep: Vec<SeedOutcome> = runs.into_iter().map(|r| r.outcome).collect();
    let optimum = optimal.map(|sessions| optimum(train, profile, sessions));
    let start = State {
        disengaged: false,
        level: train.start_level,
    };
    InfantResult {
        optimal: optimum.as_ref().map(|o| o.report(train.steps)),
        q_learning_vs_optimal: optimum.as_ref().map(|o| o.compare(&policies, start)),
        infant: profile.infant.clone(),
        thresholds: profile.thresholds.values,
        table: qtable::report(&qtable, &profile.thresholds.values),
        qtable,
        stay_rewards: train.stay_rewards(profile, STAY_SEGMENTS),
        frequencies: Frequencies::of(&sweep, paper),
        untrained: untrained(profile, train, paper),
        sweep,
        paper_q: paper,
    }
}

/// One row of `sweep.csv`: a seed's outcome for one infant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepRow {
    /// Infant id.
    pub infant: String,
    /// The seed.
    pub seed: u64,
    /// The greedy path from the low level, as level names joined by `>`.
    pub path_from_low: String,
    /// Whether it settles at the low level.
    pub settles_low: bool,
    /// Whether it climbs to mid-low or mid and stays there.
    pub climbs_to_mid_low_or_mid: bool,
    /// The levels whose disengaged states were visited, joined by `|`.
    pub disengaged_levels: String,
    /// Best-action Q of S0.
    #[serde(serialize_with = "decimal::plain")]
    pub q_s0: f64,
    /// Best-action Q of S1.
    #[serde(serialize_with = "decimal::plain")]
    pub q_s1: f64,
    /// Best-action Q of S2.
    #[serde(serialize_with = "decimal::plain")]
    pub q_s2: f64,
}

/// The rows of `sweep.csv`: every infant's seeds, in order.
pub fn sweep_rows(results: &[InfantResult]) -> Vec<SweepRow> {
    let join = |v: &[usize], sep: &str| {
        v.iter()
            .map(|l| LEVEL_NAMES[*l])
            .collect::<Vec<_>>()
            .join(sep)
    };
    let mut rows = Vec::new();
    for r in results {
        for o in &r.sweep {
            let [q_s0, q_s1, q_s2] = o.best_q_low_to_mid;
            rows.push(SweepRow {
                infant: r.infant.clone(),
                seed: o.seed,
                path_from_low: join(&o.path_from_low, ">"),
                settles_low: o.settles_low(),
                climbs_to_mid_low_or_mid: o.climbs_to_mid_low_or_mid(),
                disengaged_levels: join(&o.disengaged_levels, "|"),
                q_s0,
                q_s1,
                q_s2,
            });
        }
    }
    rows
}
