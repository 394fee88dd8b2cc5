//! `contingency infer`: one infant's simulated-infant parameters estimated from its session
//! records (src/inference/), as posterior draws, a table or JSON.

use crate::cli::output::OutputError;
use crate::inference::params::{Param, Prior, Space};
use crate::inference::sessions::{Session, SessionError};
use crate::inference::{Estimate, Posterior, smc};
use crate::session::verify::{Damaged, verified_first};
use contingency_model::profile::{Profile, ProfileError};
use serde::Serialize;
use std::io::{self, Write};
use std::path::PathBuf;

/// Estimate an infant's response to reward from its recorded sessions: how much harder it
/// kicks when reward is selective (vigour gain and rate), how its kick rate rises under
/// contingent reward (rate gain and memory), after how many unrewarded kicks it gives up
/// (patience), with the base rate and peak distribution.
///
/// The model is the program's own simulated infant (`learning` engagement); its likelihood
/// over the recorded movement times, peaks and outcomes is exact, and the posterior is drawn
/// by a tempered sequential Monte Carlo sampler (docs/inference.md: the method, the priors, the calibration). Every
/// SESSION_DIR must be of one infant; a record still running, resumed, or without a
/// contingency phase is refused; an interrupted one counts for the time it covers. Writes
/// OUT/posterior.csv (one row per draw), OUT/profile.toml (the profile the draws complete),
/// OUT/estimate.toml (the infant at the posterior medians, for `run --profile`) and
/// OUT/infer.json; `study --model OUT` runs sessions from them. Prints a table, or the JSON with
/// `--json`. A parameter whose 90 % interval stays at least half its prior's is reported as
/// not informed by the data: its prior, not a finding.
#[derive(Debug, Clone, clap::Args)]
pub struct InferArgs {
    /// Session directories, all of one infant.
    #[arg(required = true, value_name = "SESSION_DIR")]
    pub sessions: Vec<PathBuf>,
    /// The model: its base profile, the parameters estimated and their priors.
    #[command(flatten)]
    pub model: ModelArgs,
    /// How long after a movement's peak the infant hears its outcome, s (0 to 10); a reward
    /// kick the robot started later than this after its trigger is no reward to the infant.
    /// The hardware simulator's reward window by default; a real infant's is a modelling
    /// choice.
    #[arg(long, default_value_t = crate::inference::sessions::RECORD_HEARD_AFTER_S)]
    pub heard_after_s: f64,
    /// Where posterior.csv and infer.json go (made owner-only if missing).
    #[arg(long, default_value = "infer")]
    pub out: PathBuf,
    /// Print the JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Seed of the sampler and of the predictive check's simulations.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Particles of the sampler: the posterior draws written.
    #[arg(long, default_value_t = smc::Settings::DEFAULT.particles)]
    pub particles: usize,
    /// Infer from a record that does not verify (`contingency verify`) anyway; the JSON
    /// names it under `unverified`.
    #[arg(long)]
    pub accept_damaged: bool,
}

/// What is estimated, over which profile, with which priors: `infer`'s and `calibrate`'s.
#[derive(Debug, Clone, clap::Args)]
pub struct ModelArgs {
    /// The profile whose peak distribution centres the peaks' prior and whose `[engagement]`
    /// holds the parameters not estimated (default: `infer`, the first record's own profile;
    /// `calibrate`, the built-in U05).
    #[arg(long)]
    pub profile: Option<PathBuf>,
    /// The engagement parameters estimated, comma-separated, of: vigour_gain, vigour_rate,
    /// rate_gain, rate_step, rate_memory_s, patience, give_up_factor, rest_s.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "vigour_gain,vigour_rate,rate_gain,rate_memory_s,patience"
    )]
    pub params: Vec<Param>,
    /// A prior in place of the default, NAME=KIND:LO:HI with KIND uniform or log-uniform
    /// (`--prior vigour_gain=uniform:0:2`); repeatable. Any estimated parameter of
    /// docs/inference.md's table: base_rate (movements per 40 s), peak_shape_step,
    /// peak_scale_step, hard_share, hard_shape_step and hard_scale_step (a profile with a
    /// hard group), and the engagement parameters of --params.
    #[arg(long, value_name = "NAME=KIND:LO:HI")]
    pub prior: Vec<String>,
}

/// Why nothing was inferred.
#[derive(Debug, thiserror::Error)]
pub enum InferError {
    /// A record that does not verify.
    #[error(transparent)]
    Damaged(#[from] Damaged),
    /// A record that cannot be inferred from.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// `--profile`.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// A `--prior`.
    #[error("--prior {0}")]
    Prior(String),
    /// `--heard-after-s` out of range.
    #[error("--heard-after-s {0} is not from 0 to 10 s")]
    HeardAfter(f64),
    /// `--particles` out of range.
    #[error("--particles {0} is not from 100 to 100000")]
    Particles(usize),
    /// What the command writes could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

crate::cli::output::stdout_error!(InferError);

/// `--json`'s object and infer.json.
#[derive(Debug, Serialize)]
pub struct InferJson {
    /// The infant.
    pub infant: String,
    /// The records, in the order given.
    pub sessions: Vec<String>,
    /// Those that did not verify but were used (`--accept-damaged`).
    pub unverified: Vec<String>,
    /// How the posterior was computed.
    pub method: &'static str,
    /// Each parameter, by name.
    pub parameters: serde_json::Map<String, serde_json::Value>,
    /// Draws in posterior.csv.
    pub draws: usize,
    /// The dead time after each movement the data show, s.
    pub dead_time_s: f64,
    /// The sampler's acceptance rate.
    pub acceptance: f64,
    /// Its tempering steps from prior to posterior.
    pub tempering_steps: usize,
    /// The posterior predictive check.
    pub ppc: crate::inference::ppc::Predictive,
}

/// What `method` says.
const METHOD: &str = "exact likelihood of the simulated infant (learning engagement), tempered sequential Monte Carlo";

/// `contingency infer`: the exit status, the error on standard error.
pub fn exec(args: &InferArgs) -> std::process::ExitCode {
    super::exit(run(args), |e| match e {
        InferError::Output(e) => Some(e),
        _ => None,
    })
}

fn run(args: &InferArgs) -> Result<(), InferError> {
    if !(100..=100_000).contains(&args.particles) {
        return Err(InferError::Particles(args.particles));
    }
    if !(0.0..=10.0).contains(&args.heard_after_s) {
        return Err(InferError::HeardAfter(args.heard_after_s));
    }
    crate::files::check_results_dir(&args.out).map_err(OutputError::file(&args.out))?;
    let overrides = priors(&args.model.prior)?;
    let mut unverified = Vec::new();
    for dir in &args.sessions {
        if !verified_first(dir, args.accept_damaged)?.verified {
            unverified.push(dir.display().to_string());
        }
    }
    let sessions = Session::from_records(&args.sessions, args.heard_after_s)?;
    let profile = match &args.model.profile {
        Some(path) => Profile::load(path)?,
        None => {
            crate::session::info::SessionInfo::load(&args.sessions[0])
                .map_err(|e| SessionError::Read(e.into()))?
                .profile
        }
    };
    let space = Space::new(profile, &args.model.params, &overrides);
    priors_estimated(&space, &overrides)?;
    let settings = smc::Settings {
        particles: args.particles,
        seed: args.seed,
        ..smc::Settings::DEFAULT
    };
    let posterior = crate::inference::posterior(space, &sessions, &settings);
    let estimates = posterior.estimates();
    let json = InferJson {
        infant: sessions[0].infant.clone(),
        sessions: sessions.iter().map(|s| s.source.clone()).collect(),
        unverified,
        method: METHOD,
        parameters: parameters(&estimates),
        draws: posterior.draws.len(),
        dead_time_s: posterior.dead_s,
        acceptance: posterior.acceptance,
        tempering_steps: posterior.steps,
        ppc: posterior.predictive_check(&sessions, args.seed),
    };
    write_files(args, &posterior, &json)?;
    let mut out = io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut out, &json).map_err(io::Error::from)?;
        writeln!(out)?;
    } else {
        print_table(&mut out, &json, &estimates)?;
    }
    out.flush()?;
    Ok(())
}

/// The `--prior` overrides, each parameter once.
pub(crate) fn priors(texts: &[String]) -> Result<Vec<(Param, Prior)>, InferError> {
    let mut priors: Vec<(Param, Prior)> = Vec::new();
    for text in texts {
        let (param, prior) =
            crate::inference::params::parse_named_prior(text).map_err(InferError::Prior)?;
        if priors.iter().any(|(p, _)| *p == param) {
            return Err(InferError::Prior(format!(
                "{text}: a second prior for {}; give each parameter one",
                param.name()
            )));
        }
        priors.push((param, prior));
    }
    Ok(priors)
}

/// Refuses a `--prior` for a parameter `space` does not estimate (it would be ignored).
pub(crate) fn priors_estimated(
    space: &Space,
    overrides: &[(Param, Prior)],
) -> Result<(), InferError> {
    match overrides.iter().find(|(p, _)| !space.params.contains(p)) {
        None => Ok(()),
        Some((param, _)) => {
            let estimated: Vec<&str> = space.params.iter().map(|p| p.name()).collect();
            let remedy = if Param::ENGAGEMENT.contains(param) {
                "add it to --params"
            } else {
                "the profile has no hard group of kicks"
            };
            Err(InferError::Prior(format!(
                "{}: not estimated here, so its prior would be ignored (estimated: {}; {remedy})",
                param.name(),
                estimated.join(", ")
            )))
        }
    }
}

/// Each parameter's estimate, by name.
fn parameters(estimates: &[(Param, Estimate)]) -> serde_json::Map<String, serde_json::Value> {
    estimates
        .iter()
        .map(|(param, e)| {
            (
                param.name().to_owned(),
                serde_json::to_value(e).unwrap_or_default(),
            )
        })
        .collect()
}

/// OUT/profile.toml (the base profile), OUT/estimate.toml (the infant at the posterior
/// medians), OUT/posterior.csv and OUT/infer.json.
fn write_files(
    args: &InferArgs,
    posterior: &Posterior,
    json: &InferJson,
) -> Result<(), InferError> {
    crate::files::results_dir(&args.out).map_err(OutputError::file(&args.out))?;
    let names: Vec<&str> = posterior.space.params.iter().map(|p| p.name()).collect();
    let mut csv = names.join(",");
    csv.push('\n');
    for draw in &posterior.draws {
        let row: Vec<String> = draw.iter().map(|v| format!("{v}")).collect();
        csv.push_str(&row.join(","));
        csv.push('\n');
    }
    let path = args.out.join(crate::inference::BASE_PROFILE);
    let profile = posterior
        .space
        .profile
        .to_toml()
        .map_err(|e| OutputError::file(&path)(io::Error::other(e)))?;
    crate::files::write_owner_only(&path, &profile).map_err(OutputError::file(&path))?;
    let path = args.out.join(crate::inference::ESTIMATE_PROFILE);
    let medians: Vec<f64> = posterior
        .estimates()
        .iter()
        .map(|(_, e)| e.median)
        .collect();
    let estimate = posterior
        .space
        .profile_for(&posterior.space.values_of(&medians))
        .to_toml()
        .map_err(|e| OutputError::file(&path)(io::Error::other(e)))?;
    crate::files::write_owner_only(&path, &estimate).map_err(OutputError::file(&path))?;
    let path = args.out.join(crate::inference::POSTERIOR_CSV);
    crate::files::write_owner_only(&path, &csv).map_err(OutputError::file(&path))?;
    let path = args.out.join(crate::inference::INFER_JSON);
    let text = serde_json::to_string_pretty(json)
        .map_err(|e| OutputError::file(&path)(io::Error::from(e)))?;
    crate::files::write_owner_only(&path, &text).map_err(OutputError::file(&path))?;
    Ok(())
}

/// One line per parameter: median, 90 % interval, prior, whether informed.
fn print_table(
    out: &mut impl Write,
    json: &InferJson,
    estimates: &[(Param, Estimate)],
) -> io::Result<()> {
    writeln!(
        out,
        "infant {}: {} session(s), {} draws",
        json.infant,
        json.sessions.len(),
        json.draws
    )?;
    writeln!(
        out,
        "{:<16} {:>10} {:>22}  prior",
        "parameter", "median", "90 % interval"
    )?;
    for (param, e) in estimates {
        let name = param.name();
        let interval = format!("[{:.3}, {:.3}]", e.ci90[0], e.ci90[1]);
        let note = if e.informed {
            ""
        } else {
            "  (not informed by the data: its prior)"
        };
        writeln!(
            out,
            "{name:<16} {:>10.3} {interval:>22}  {}:{:.4}:{:.4}{note}",
            e.median,
            e.prior.kind.name(),
            e.prior.lo,
            e.prior.hi
        )?;
    }
    Ok(())
}
