//! `contingency train`: an infant's policy, learned in simulation from its profile.

use crate::adaptation::agent::{
    Action, Agent, LEVEL_NAMES, LEVELS, QLearningConfig, QTable, STATES, State,
};
use crate::adaptation::groups::PeakSampler;
use crate::adaptation::infant::SimulatedInfant;
use crate::adaptation::profile::{Profile, ProfileError};
use crate::adaptation::train::{Eq3, HarderKicks, RewardFn, TrainConfig, greedy_path, train};
pub use contingency_model::engagement::{EngagementModel, ModelEngagement};
use serde::Serialize;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// What the agent is paid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RewardModel {
    /// Eq. 3 of the paper.
    Eq3,
    /// Mean successful peak squared: pays harder kicks more.
    HarderKicks,
}

impl RewardModel {
    /// The reward function.
    pub fn build(self) -> Box<dyn RewardFn> {
        match self {
            RewardModel::Eq3 => Box::new(Eq3),
            RewardModel::HarderKicks => Box::new(HarderKicks { exponent: 2.0 }),
        }
    }
}

/// How to train: the shape of the run, the learning parameters and the simulated infant. The
/// defaults are the calibrated ones (docs/adaptation.md); `train` and `sim` share them.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct TrainRequest {
    /// Episodes (simulated sessions).
    #[arg(long, default_value_t = 50)]
    pub episodes: u32,
    /// Segments per episode.
    #[arg(long, default_value_t = 20)]
    pub steps: u32,
    /// Seed of every random choice (the agent's and the infant's named streams).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Learning rate α (the floor of the rate once a move's first 1/α targets are averaged).
    #[arg(long, default_value_t = 0.03)]
    pub alpha: f64,
    /// Learn at α from the first update instead of averaging a move's first 1/α targets.
    #[arg(long)]
    pub constant_alpha: bool,
    /// Discount γ.
    #[arg(long, default_value_t = 0.93)]
    pub gamma: f64,
    /// Exploration rate ε at the start.
    #[arg(long, default_value_t = 0.3)]
    pub epsilon: f64,
    /// Factor on ε after each episode.
    #[arg(long, default_value_t = 0.97)]
    pub epsilon_decay: f64,
    /// Lowest ε.
    #[arg(long, default_value_t = 0.05)]
    pub epsilon_min: f64,
    /// Initial Q of every move, as a multiple of the profile's expected value of staying at
    /// the low threshold (E[r | θ_low] / (1 − γ)); 0 starts from an all-zero table.
    #[arg(long, default_value_t = 1.2)]
    pub optimism: f64,
    /// Level each episode starts at: 0 (low) to 4 (high).
    #[arg(long, default_value_t = 0)]
    pub start_level: usize,
    /// Engagement model of the simulated infant.
    #[arg(long, value_enum, default_value_t = EngagementModel::Learning)]
    pub engagement: EngagementModel,
    /// What the agent is paid.
    #[arg(long, value_enum, default_value_t = RewardModel::Eq3)]
    pub reward: RewardModel,
}

impl Default for TrainRequest {
    fn default() -> TrainRequest {
        crate::option_defaults()
    }
}

impl TrainRequest {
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

/// The simulated infant of `profile` for `request`: its rate, peaks and floor, the requested
/// engagement model, and its own random stream from the seed.
pub fn simulated_infant(
    profile: &Profile,
    request: &TrainRequest,
) -> SimulatedInfant<PeakSampler, ModelEngagement> {
    SimulatedInfant::new(
        profile.movements_per_segment,
        PeakSampler::new(profile.peaks()),
        profile.distribution.floor,
        request.engagement.build(),
        request.seed ^ 0x1A7F,
    )
}

/// Trains the profile's agent.
pub fn train_profile(
    profile: &Profile,
    request: &TrainRequest,
    progress: impl FnMut(u32),
) -> Agent {
    let mut agent = Agent::new(request.learning(profile), request.seed);
    let config = TrainConfig {
        episodes: request.episodes,
        steps: request.steps,
        start: State {
            disengaged: false,
            level: request.start_level,
        },
    };
    train(
        &mut agent,
        &mut simulated_infant(profile, request),
        &profile.gamma(),
        request.reward.build().as_ref(),
        &config,
        progress,
    );
    agent
}

/// The mean reward of a segment at each level when the threshold stays there, after the
/// infant has settled: `segments` segments per level, each level from a new session, the first
/// five segments not counted. Divided by 1 − γ this is the value of staying at the level,
/// what a converged Q of "stay" would be.
pub fn stay_rewards(profile: &Profile, request: &TrainRequest, segments: u32) -> [f64; LEVELS] {
    let reward = request.reward.build();
    let mut infant = simulated_infant(profile, request);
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

/// `qtable.csv`'s text: state, disengaged, level, threshold, up, stay, down, visits.
pub fn qtable_csv(report: &TrainReport) -> String {
    let mut csv = String::from("state,disengaged,level,threshold,up,stay,down,visits\n");
    for r in &report.states {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            r.name, r.disengaged, r.level, r.threshold, r.up, r.stay, r.down, r.visits
        ));
    }
    csv
}

/// Writes `qtable.csv` (see [`qtable_csv`]).
pub fn write_qtable(path: &Path, report: &TrainReport) -> io::Result<()> {
    std::fs::write(path, qtable_csv(report))
}

/// Why a `qtable.csv` could not be read back.
#[derive(Debug, thiserror::Error)]
pub enum QTableFileError {
    /// The file could not be read or is not CSV.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the CSV reader said.
        source: csv::Error,
    },
    /// A row that is not what `train` writes.
    #[error("{path}:{line}: {problem}")]
    Row {
        /// The file.
        path: PathBuf,
        /// Line, from 1 (the header is line 1).
        line: u64,
        /// What is wrong, naming the field.
        problem: String,
    },
    /// Fewer or more than the 10 states.
    #[error("{path}: {rows} state rows, expected S0..S9")]
    Rows {
        /// The file.
        path: PathBuf,
        /// Rows found.
        rows: usize,
    },
}

/// One row of `qtable.csv`, as read.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct QTableRow {
    state: String,
    disengaged: bool,
    level: usize,
    #[allow(dead_code, reason = "informational: Γ comes from the profile")]
    threshold: f64,
    up: f64,
    stay: f64,
    down: f64,
    visits: u64,
}

/// Reads a `qtable.csv` written by [`write_qtable`] (a trained policy for a live session):
/// rows S0..S9 in order, each consistent with its name, finite values, 0 for impossible moves.
pub fn read_qtable(path: &Path) -> Result<QTable, QTableFileError> {
    let read = |source| QTableFileError::Read {
        path: path.to_owned(),
        source,
    };
    let mut reader = csv::Reader::from_path(path).map_err(read)?;
    let mut table = QTable::default();
    let mut rows = 0;
    for (i, record) in reader.deserialize::<QTableRow>().enumerate() {
        let line = i as u64 + 2;
        let bad = |problem: String| QTableFileError::Row {
            path: path.to_owned(),
            line,
            problem,
        };
        let row = record.map_err(|e| bad(e.to_string()))?;
        if i >= STATES {
            return Err(QTableFileError::Rows {
                path: path.to_owned(),
                rows: i + 1,
            });
        }
        let state = State::from_index(i);
        if row.state != format!("S{i}") {
            return Err(bad(format!("state is {:?}, expected S{i}", row.state)));
        }
        if row.disengaged != state.disengaged || row.level != state.level {
            return Err(bad(format!(
                "disengaged {} level {} do not match {}",
                row.disengaged, row.level, row.state
            )));
        }
        for (action, q) in [
            (Action::Up, row.up),
            (Action::Stay, row.stay),
            (Action::Down, row.down),
        ] {
            if !q.is_finite() {
                return Err(bad(format!("{} is {q}", action.name())));
            }
            if action.apply(state.level).is_none() && q != 0.0 {
                return Err(bad(format!(
                    "{} is impossible in {} but its Q is {q}",
                    action.name(),
                    row.state
                )));
            }
            table.q[i][action.index()] = q;
        }
        table.visits[i] = row.visits;
        rows = i + 1;
    }
    if rows != STATES {
        return Err(QTableFileError::Rows {
            path: path.to_owned(),
            rows,
        });
    }
    Ok(table)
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

/// A Q value for a table printed `width` wide, or `-` when the move is impossible at `level`.
pub(crate) fn q_cell(level: usize, action: Action, q: f64, width: usize) -> String {
    if action.apply(level).is_some() {
        format!("{q:>width$.2}")
    } else {
        format!("{:>width$}", "-")
    }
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
        let cell = |a: Action, q: f64| q_cell(s.level, a, q, 9);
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

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("qtable-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_written_table_reads_back_exactly() {
        let profile = Profile::load(
            &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants/U07.toml"),
        )
        .unwrap();
        let agent = train_profile(&profile, &TrainRequest::default(), |_| {});
        let path = dir("roundtrip").join("qtable.csv");
        write_qtable(&path, &report(agent.table(), &profile.thresholds.values)).unwrap();
        assert_eq!(&read_qtable(&path).unwrap(), agent.table());
    }

    #[test]
    fn a_damaged_table_is_refused_by_line_and_field() {
        let d = dir("damaged");
        let good = "state,disengaged,level,threshold,up,stay,down,visits\n".to_owned()
            + &(0..STATES)
                .map(|i| {
                    let s = State::from_index(i);
                    let up = if s.level == LEVELS - 1 { 0.0 } else { 1.0 };
                    let down = if s.level == 0 { 0.0 } else { 1.0 };
                    format!("S{i},{},{},3.0,{up},2.0,{down},4\n", s.disengaged, s.level)
                })
                .collect::<String>();
        let path = d.join("q.csv");
        std::fs::write(&path, &good).unwrap();
        assert!(read_qtable(&path).is_ok());
        let cases = [
            (good.replace("S3,", "S4,"), ":5: state is \"S4\""),
            (
                good.replace("S0,false,0,3.0,1,2.0,0,4", "S0,false,0,3.0,1,2.0,7,4"),
                "down is impossible",
            ),
            (
                good.replace("S2,false,2,3.0,1,2.0,1,4", "S2,false,2,3.0,x,2.0,1,4"),
                ":4:",
            ),
            (
                good.lines().take(5).map(|l| format!("{l}\n")).collect(),
                "4 state rows",
            ),
        ];
        for (text, expected) in cases {
            std::fs::write(&path, text).unwrap();
            let err = read_qtable(&path).unwrap_err().to_string();
            assert!(err.contains(expected), "{err} lacks {expected}");
        }
    }
}
