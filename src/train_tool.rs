//! `contingency train`: an infant's policy, learned in simulation from its profile.

use crate::adaptation::agent::{
    Action, Agent, LEVEL_NAMES, LEVELS, QLearningConfig, QTable, STATES, State,
};
use crate::adaptation::infant::{Engagement, Frustration, RarelyRewarded, SimulatedInfant, Steady};
use crate::adaptation::profile::{Profile, ProfileError};
use crate::adaptation::train::{Eq3, HarderKicks, RewardFn, TrainConfig, greedy_path, train};
use serde::Serialize;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// How the simulated infant's engagement responds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EngagementModel {
    /// Never changes.
    None,
    /// The rate falls to a tenth after a segment in which under 10 % of movements beat θ.
    RarelyRewarded,
    /// Frustration builds over failing segments and eases with successes.
    Frustration,
}

/// What the agent is paid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RewardModel {
    /// Eq. 3 of the paper.
    Eq3,
    /// Mean successful peak squared: pays harder kicks more.
    HarderKicks,
}

/// A training request.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainRequest {
    /// Episodes.
    pub episodes: u32,
    /// Segments per episode.
    pub steps: u32,
    /// Seed of the agent's and the infant's random streams.
    pub seed: u64,
    /// Learning parameters.
    pub learning: QLearningConfig,
    /// Level each episode starts at (engaged).
    pub start_level: usize,
    /// Engagement model.
    pub engagement: EngagementModel,
    /// Reward function.
    pub reward: RewardModel,
}

/// Why `train` stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The profile could not be loaded.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// A start level outside 0..5.
    #[error("start level {0} is not a level (0 = low to 4 = high)")]
    StartLevel(usize),
    /// The table could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: io::Error,
    },
    /// Standard output failed.
    #[error("cannot write output: {0}")]
    Output(#[from] io::Error),
}

/// One state's row in the `--json` output.
#[derive(Debug, Serialize)]
pub struct StateRow {
    /// S0..S9.
    pub name: String,
    /// ξ.
    pub disengaged: bool,
    /// Level 0..4.
    pub level: usize,
    /// θ of the level, m/s².
    pub threshold: f64,
    /// Q of raising θ (0 when impossible).
    pub up: f64,
    /// Q of keeping θ.
    pub stay: f64,
    /// Q of lowering θ (0 when impossible).
    pub down: f64,
    /// Updates of the state's row.
    pub visits: u64,
}

/// The `--json` output.
#[derive(Debug, Serialize)]
pub struct TrainReport {
    /// S0..S9.
    pub states: Vec<StateRow>,
    /// Greedy action per state, S0..S9.
    pub policy: Vec<&'static str>,
}

/// Trains the profile's agent.
pub fn train_profile(
    profile: &Profile,
    request: &TrainRequest,
    progress: impl FnMut(u32),
) -> Agent {
    let mut agent = Agent::new(request.learning, request.seed);
    let config = TrainConfig {
        episodes: request.episodes,
        steps: request.steps,
        start: State {
            disengaged: false,
            level: request.start_level,
        },
    };
    let engagement: Box<dyn Engagement> = match request.engagement {
        EngagementModel::None => Box::new(Steady),
        EngagementModel::RarelyRewarded => Box::new(RarelyRewarded {
            min_success: 0.1,
            low_factor: 0.1,
        }),
        EngagementModel::Frustration => Box::new(Frustration::new(0.25, 0.5, 0.05)),
    };
    let reward: Box<dyn RewardFn> = match request.reward {
        RewardModel::Eq3 => Box::new(Eq3),
        RewardModel::HarderKicks => Box::new(HarderKicks { exponent: 2.0 }),
    };
    let rate = profile.movements_per_segment;
    let mut infant = SimulatedInfant::new(rate, profile.peaks(), engagement, request.seed ^ 0x1A7F);
    train(
        &mut agent,
        &mut infant,
        &profile.gamma(),
        reward.as_ref(),
        &config,
        progress,
    );
    agent
}

/// The report of a table, in S0..S9 order.
pub fn report(table: &QTable, gamma: &[f64; LEVELS]) -> TrainReport {
    let states = (0..STATES)
        .map(|i| {
            let s = State::from_index(i);
            let q = table.q[i];
            StateRow {
                name: format!("S{i}"),
                disengaged: s.disengaged,
                level: s.level,
                threshold: gamma[s.level],
                up: q[Action::Up.index()],
                stay: q[Action::Stay.index()],
                down: q[Action::Down.index()],
                visits: table.visits[i],
            }
        })
        .collect();
    let policy = (0..STATES)
        .map(|i| table.greedy(State::from_index(i)).name())
        .collect();
    TrainReport { states, policy }
}

/// Writes `qtable.csv`: state, disengaged, level, threshold, up, stay, down, visits.
pub fn write_qtable(path: &Path, report: &TrainReport) -> io::Result<()> {
    let mut csv = String::from("state,disengaged,level,threshold,up,stay,down,visits\n");
    for r in &report.states {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            r.name, r.disengaged, r.level, r.threshold, r.up, r.stay, r.down, r.visits
        ));
    }
    std::fs::write(path, csv)
}

/// `contingency train`.
pub fn run(
    profile_path: &Path,
    request: &TrainRequest,
    out_dir: &Path,
    json: bool,
    out: &mut dyn Write,
) -> Result<(), TrainError> {
    if request.start_level >= LEVELS {
        return Err(TrainError::StartLevel(request.start_level));
    }
    let profile = Profile::load(profile_path)?;
    let bar = indicatif::ProgressBar::new(u64::from(request.episodes));
    let agent = train_profile(&profile, request, |e| bar.set_position(u64::from(e)));
    bar.finish_and_clear();
    let report = report(agent.table(), &profile.thresholds.values);
    let csv_path = out_dir.join("qtable.csv");
    write_qtable(&csv_path, &report).map_err(|source| TrainError::Write {
        path: csv_path.clone(),
        source,
    })?;
    if json {
        serde_json::to_writer(&mut *out, &report).map_err(io::Error::from)?;
        writeln!(out)?;
    } else {
        print_table(out, &profile, &report, &agent)?;
        writeln!(out, "wrote {}", csv_path.display())?;
    }
    out.flush()?;
    Ok(())
}

fn print_table(
    out: &mut dyn Write,
    profile: &Profile,
    report: &TrainReport,
    agent: &Agent,
) -> io::Result<()> {
    writeln!(out, "Q-table of {} ({} thresholds)", profile.infant, LEVELS)?;
    writeln!(
        out,
        "{:<4} {:<11} {:<9} {:>8}  {:>9} {:>9} {:>9}  {:>7}  policy",
        "", "engagement", "level", "θ", "UP", "STAY", "DOWN", "visits"
    )?;
    for (r, action) in report.states.iter().zip(&report.policy) {
        let s = State::from_index(r.level + if r.disengaged { LEVELS } else { 0 });
        let cell = |a: Action, q: f64| {
            if a.apply(s.level).is_some() {
                format!("{q:>9.2}")
            } else {
                format!("{:>9}", "-")
            }
        };
        writeln!(
            out,
            "{:<4} {:<11} {:<9} {:>8.2}  {} {} {}  {:>7}  {}",
            r.name,
            if r.disengaged {
                "disengaged"
            } else {
                "engaged"
            },
            LEVEL_NAMES[r.level],
            r.threshold,
            cell(Action::Up, r.up),
            cell(Action::Stay, r.stay),
            cell(Action::Down, r.down),
            r.visits,
            action
        )?;
    }
    writeln!(out, "greedy paths from each engaged start:")?;
    for (level, name) in LEVEL_NAMES.iter().enumerate() {
        let path = greedy_path(
            agent,
            State {
                disengaged: false,
                level,
            },
            2 * LEVELS,
        );
        let names: Vec<&str> = path.iter().map(|l| LEVEL_NAMES[*l]).collect();
        writeln!(out, "  from {:<9} {}", name, names.join(" -> "))?;
    }
    Ok(())
}
