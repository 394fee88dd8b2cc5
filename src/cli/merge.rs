//! `contingency merge`: the shards a sharded `plan`, `study`, `sim` or `calibrate` wrote, joined into what
//! the unsharded run writes (docs/cluster.md).

use crate::planning::merge::{MergeError, MergeTo, command_of, shard_files};
use std::io::{self, Write};
use std::path::PathBuf;

/// Join the shard outputs of `plan`, `study`, `sim` or `calibrate --shard K/N` into what the
/// unsharded run writes.
///
/// Each path is a shard file or a directory holding them (`*-shard-K-of-N.json`). The shards
/// must be of one run (the same command and options), each once, none missing; the merged
/// files (`plan.json` and its figure; `study.json`, `study.csv` and the figures; the sim's
/// tables, sweep, summary and figures) are then byte for byte the unsharded run's.
#[derive(Debug, Clone, clap::Args)]
pub struct MergeArgs {
    /// The shard files, or directories holding them.
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Directory for the merged files; default: the command's own (`plan`, `study`, `sim`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_plots: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Why `merge` stopped: the shards, or the merged command's own error.
#[derive(Debug, thiserror::Error)]
pub enum MergeCliError {
    /// The shards.
    #[error(transparent)]
    Shards(#[from] MergeError),
    /// A shard of a command that has none.
    #[error("{0}: not a shard of plan, study, sim or calibrate")]
    Command(String),
    /// `plan`'s.
    #[error(transparent)]
    Plan(#[from] super::plan::PlanCliError),
    /// `study`'s.
    #[error(transparent)]
    Study(#[from] super::study::StudyError),
    /// `sim`'s.
    #[error(transparent)]
    Sim(#[from] super::sim::SimError),
    /// `calibrate`'s.
    #[error(transparent)]
    Calibrate(#[from] super::calibrate::CalibrateError),
}

/// `contingency merge`.
pub fn exec(args: &MergeArgs) -> std::process::ExitCode {
    let mut stdout = io::BufWriter::new(io::stdout().lock());
    let result = run(args, &mut stdout);
    super::exit(result, |e| match e {
        MergeCliError::Plan(super::plan::PlanCliError::Output(e))
        | MergeCliError::Study(super::study::StudyError::Output(e))
        | MergeCliError::Sim(super::sim::SimError::Output(e))
        | MergeCliError::Calibrate(super::calibrate::CalibrateError::Output(e)) => Some(e),
        _ => None,
    })
}

fn run(args: &MergeArgs, out: &mut dyn Write) -> Result<(), MergeCliError> {
    let files = shard_files(&args.paths)?;
    let first = files
        .first()
        .ok_or_else(|| MergeError::None("the paths given".into()))?;
    let command = command_of(first)?;
    let to = MergeTo {
        dir: args.out.clone().unwrap_or_else(|| PathBuf::from(&command)),
        plots: !args.no_plots,
        json: args.json,
    };
    match command.as_str() {
        "plan" => super::plan::merge(&files, &to, out)?,
        "study" => super::study::merge(&files, &to, out)?,
        "sim" => super::sim::merge(&files, &to, out)?,
        "calibrate" => super::calibrate::merge(&files, &to, out)?,
        other => {
            return Err(MergeCliError::Command(format!(
                "{} is `{other}`",
                first.display()
            )));
        }
    }
    Ok(())
}
