//! `contingency train`: an infant's policy, learned in simulation from its profile.

use crate::adaptation::agent::{
    Action, Agent, LEVEL_NAMES, LEVELS, QLearningConfig, QTable, STATES, State,
};
use crate::adaptation::groups::PeakSampler;
use crate::adaptation::infant::{
    Engagement, Frustration, Learning, RarelyRewarded, SimulatedInfant, Steady,
};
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
    /// Gives up (a fiftieth of the rate) after 30 unrewarded movements in a row, until a
    /// reward or a minute's rest.
    RarelyRewarded,
    /// Frustration builds with unrewarded movements and eases with rewarded ones.
    Frustration,
    /// Kicks harder when reward is selective (up to 1.6 × the excess over the floor when half
    /// the movements are rewarded), and gives up like `rarely-rewarded`.
    Learning,
}

impl EngagementModel {
    /// The model with the calibrated parameters (docs/adaptation.md).
    pub fn build(self) -> ModelEngagement {
        let gives_up = || RarelyRewarded::new(30, 0.02, 60.0);
        match self {
            EngagementModel::None => ModelEngagement::None(Steady),
            EngagementModel::RarelyRewarded => ModelEngagement::RarelyRewarded(gives_up()),
            EngagementModel::Frustration => {
                ModelEngagement::Frustration(Frustration::new(0.08, 0.5, 0.05))
            }
            EngagementModel::Learning => {
                ModelEngagement::Learning((Learning::new(0.6, 0.1), gives_up()))
            }
        }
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
    Learning((Learning, RarelyRewarded)),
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
    #[arg(long, default_value_t = 0.4)]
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
        use clap::{Args, FromArgMatches};
        let command = TrainRequest::augment_args(clap::Command::new("defaults"));
        let matches = command.get_matches_from(["defaults"]);
        TrainRequest::from_arg_matches(&matches).expect("every option has a default")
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
