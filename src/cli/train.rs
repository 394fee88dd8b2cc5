//! `contingency train`: an infant's policy, learned in simulation from its profile.

use crate::adaptation::agent::{Action, Agent, State};
use crate::adaptation::qtable::{self, TableReport};
use crate::adaptation::settings::{EngagementOverrides, RewardModel, TrainSettings};
use crate::adaptation::train::greedy_path;
use crate::cli::output::OutputError;
use contingency_model::engagement::EngagementModel;
use contingency_model::profile::{Profile, ProfileError};
use contingency_model::{LEVEL_NAMES, LEVELS};
use std::io::{self, Write};
use std::path::PathBuf;

/// Train an infant's threshold policy in simulation, from its profile.
///
/// Tabular ε-greedy Q-learning over the paper's decision problem (10 states: engaged or
/// disengaged at 5 levels; actions up, stay, down; no move off either end), against a
/// simulated infant that moves at the profile's rate, with peaks from its fitted
/// distribution, and reacts to every reward (engagement model). Prints the Q-table in the
/// paper's layout, the greedy policy and its path from each start; writes `qtable.csv`
/// (owner-only) into `--out`. The same seed gives the same table, byte for byte. The
/// defaults are the calibration of docs/adaptation.md.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainArgs {
    /// The infant's profile (TOML, as `contingency fit --out` writes).
    #[arg(long)]
    pub profile: PathBuf,
    /// Directory for `qtable.csv` (made, owner-only, if it does not exist).
    #[arg(long, default_value = ".")]
    pub out: PathBuf,
    /// Print `{"states":[...],"policy":[...]}` (S0..S9) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// How to train.
    #[command(flatten)]
    pub options: TrainOptions,
}

/// How to train: the options `train` and `sim` share, defaulting to
/// [`TrainSettings::CALIBRATED`].
#[derive(Debug, Clone, PartialEq, clap::Args, serde::Serialize, serde::Deserialize)]
pub struct TrainOptions {
    /// Episodes (simulated sessions); episodes × steps is at most 1 000 000 segments.
    #[arg(long, default_value_t = TrainSettings::CALIBRATED.episodes)]
    pub episodes: u32,
    /// Segments per episode.
    #[arg(long, default_value_t = TrainSettings::CALIBRATED.steps)]
    pub steps: u32,
    /// Seed of every random choice (the agent's and the infant's named streams).
    #[arg(long, default_value_t = TrainSettings::CALIBRATED.seed)]
    pub seed: u64,
    /// Learning rate α (the floor of the rate once a move's first 1/α targets are averaged).
    #[arg(long, allow_negative_numbers = true, default_value_t = TrainSettings::CALIBRATED.alpha)]
    pub alpha: f64,
    /// Learn at α from the first update instead of averaging a move's first 1/α targets.
    #[arg(long)]
    pub constant_alpha: bool,
    /// Discount γ.
    #[arg(long, allow_negative_numbers = true, default_value_t = TrainSettings::CALIBRATED.gamma)]
    pub gamma: f64,
    /// Exploration rate ε at the start.
    #[arg(long, allow_negative_numbers = true, default_value_t = TrainSettings::CALIBRATED.epsilon)]
    pub epsilon: f64,
    /// Factor on ε after each episode.
    #[arg(long, allow_negative_numbers = true, default_value_t = TrainSettings::CALIBRATED.epsilon_decay)]
    pub epsilon_decay: f64,
    /// Lowest ε.
    #[arg(long, allow_negative_numbers = true, default_value_t = TrainSettings::CALIBRATED.epsilon_min)]
    pub epsilon_min: f64,
    /// Initial Q of every move, as a multiple of the profile's expected value of staying at
    /// the low threshold (E[r | θ_low] / (1 − γ)); 0 starts from an all-zero table.
    #[arg(long, allow_negative_numbers = true, default_value_t = TrainSettings::CALIBRATED.optimism)]
    pub optimism: f64,
    /// Level each episode starts at: 0 (low) to 4 (high).
    #[arg(long, default_value_t = TrainSettings::CALIBRATED.start_level)]
    pub start_level: usize,
    /// Engagement model of the simulated infant: `none` (never changes), `rarely-rewarded`
    /// (gives up, at a fiftieth of its rate, after 30 unrewarded movements in a row, until a
    /// reward or a minute's rest; the parameters below change these), `frustration` (builds
    /// with unrewarded movements, eases with rewarded ones) or `learning` (kicks harder when
    /// reward is selective, and gives up like `rarely-rewarded`).
    #[arg(long, default_value_t = TrainSettings::CALIBRATED.engagement)]
    pub engagement: EngagementModel,
    /// What the agent is paid: `eq3` (Eq. 3 of the paper) or `harder-kicks` (the mean
    /// successful peak squared: pays harder kicks more).
    #[arg(long, default_value_t = TrainSettings::CALIBRATED.reward)]
    pub reward: RewardModel,
    /// The engagement model's parameters.
    #[command(flatten)]
    pub engagement_params: EngagementOptions,
}

/// The engagement models' parameters, each over the profile's `[engagement]` value (or the
/// calibrated one, shown): what each is and why it has its value is in docs/adaptation.md.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, clap::Args, serde::Serialize, serde::Deserialize,
)]
pub struct EngagementOptions {
    /// `rarely-rewarded`, `learning`: unrewarded movements in a row after which the infant
    /// gives up [calibrated: 30].
    #[arg(long, help_heading = "Engagement parameters")]
    pub patience: Option<u32>,
    /// Rate factor while given up [0.02].
    #[arg(
        long,
        allow_negative_numbers = true,
        help_heading = "Engagement parameters"
    )]
    pub give_up_factor: Option<f64>,
    /// Seconds given up before the infant tries again [60].
    #[arg(
        long,
        allow_negative_numbers = true,
        help_heading = "Engagement parameters"
    )]
    pub rest_s: Option<f64>,
    /// `learning`: extra vigour at the most selective reward, as a share of the peaks' excess
    /// over the floor [0.6].
    #[arg(
        long,
        allow_negative_numbers = true,
        help_heading = "Engagement parameters"
    )]
    pub vigour_gain: Option<f64>,
    /// `learning`: weight of each movement in the running success share and vigour [0.1].
    #[arg(
        long,
        allow_negative_numbers = true,
        help_heading = "Engagement parameters"
    )]
    pub vigour_rate: Option<f64>,
    /// `frustration`: frustration added by an unrewarded movement [0.08].
    #[arg(
        long,
        allow_negative_numbers = true,
        help_heading = "Engagement parameters"
    )]
    pub frustration_build: Option<f64>,
    /// `frustration`: frustration removed by a rewarded movement [0.5].
    #[arg(
        long,
        allow_negative_numbers = true,
        help_heading = "Engagement parameters"
    )]
    pub frustration_relief: Option<f64>,
    /// `frustration`: lowest rate factor [0.05].
    #[arg(
        long,
        allow_negative_numbers = true,
        help_heading = "Engagement parameters"
    )]
    pub frustration_floor: Option<f64>,
    /// `learning`: extra movement rate at full reward memory, so that contingent reward raises
    /// the rate and extinction lowers it gradually [0: off].
    #[arg(
        long,
        allow_negative_numbers = true,
        help_heading = "Engagement parameters"
    )]
    pub rate_gain: Option<f64>,
    /// `learning`: share of the way to full reward memory one reward moves it [0.1].
    #[arg(
        long,
        allow_negative_numbers = true,
        help_heading = "Engagement parameters"
    )]
    pub rate_step: Option<f64>,
    /// `learning`: time constant of the reward memory's decay, s [120].
    #[arg(
        long,
        allow_negative_numbers = true,
        help_heading = "Engagement parameters"
    )]
    pub rate_memory_s: Option<f64>,
    /// Cap every peak at the profile's largest observed one (`summary.max`): true or false
    /// [false].
    #[arg(long, help_heading = "Engagement parameters")]
    pub ceiling_at_max: Option<bool>,
    /// Seconds each reward kick keeps the robot busy (movements meanwhile are not rewarded)
    /// [0: off; the earlier live study's kick took about 1.2 s].
    #[arg(
        long,
        allow_negative_numbers = true,
        help_heading = "Engagement parameters"
    )]
    pub robot_busy_s: Option<f64>,
}

impl EngagementOptions {
    /// What is set, over each profile's parameters.
    pub fn overrides(&self) -> EngagementOverrides {
        EngagementOverrides {
            patience: self.patience,
            give_up_factor: self.give_up_factor,
            rest_s: self.rest_s,
            vigour_gain: self.vigour_gain,
            vigour_rate: self.vigour_rate,
            frustration_build: self.frustration_build,
            frustration_relief: self.frustration_relief,
            frustration_floor: self.frustration_floor,
            rate_gain: self.rate_gain,
            rate_step: self.rate_step,
            rate_memory_s: self.rate_memory_s,
            ceiling_at_max: self.ceiling_at_max,
            robot_busy_s: self.robot_busy_s,
        }
    }
}

impl TrainOptions {
    /// The settings the options give.
    pub fn settings(&self) -> Result<TrainSettings, TrainError> {
        let settings = TrainSettings {
            episodes: self.episodes,
            steps: self.steps,
            seed: self.seed,
            alpha: self.alpha,
            constant_alpha: self.constant_alpha,
            gamma: self.gamma,
            epsilon: self.epsilon,
            epsilon_decay: self.epsilon_decay,
            epsilon_min: self.epsilon_min,
            optimism: self.optimism,
            start_level: self.start_level,
            engagement: self.engagement,
            engagement_params: self.engagement_params.overrides(),
            reward: self.reward,
        };
        settings.check()?;
        Ok(settings)
    }
}

/// Why `train` stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The profile could not be loaded.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// An option outside its range.
    #[error(transparent)]
    Range(#[from] contingency_model::limits::OutOfRange),
    /// What the command writes could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// `contingency train`: the exit status, the error on standard error.
pub fn exec(args: &TrainArgs) -> std::process::ExitCode {
    let mut stdout = io::BufWriter::new(io::stdout().lock());
    let result = run(args, &mut stdout);
    super::exit(result, |e| match e {
        TrainError::Output(e) => Some(e),
        _ => None,
    })
}

/// Trains, writes `qtable.csv`, prints the table (or its JSON) to `out`.
pub fn run(args: &TrainArgs, out: &mut dyn Write) -> Result<(), TrainError> {
    let settings = args.options.settings()?;
    let profile = Profile::load(&args.profile)?;
    let bar = indicatif::ProgressBar::new(u64::from(settings.episodes));
    let agent = settings.train(&profile, |e| bar.set_position(u64::from(e)));
    bar.finish_and_clear();
    let gamma = profile.thresholds.values;
    let report = qtable::report(agent.table(), &gamma);
    let csv_path = args.out.join("qtable.csv");
    crate::files::results_dir(&args.out).map_err(OutputError::file(&args.out))?;
    qtable::write(&csv_path, agent.table(), &gamma).map_err(OutputError::file(&csv_path))?;
    let json = args.json;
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
    report: &TableReport,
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
            r.state,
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

crate::cli::output::stdout_error!(TrainError);
