//! `contingency plan`: the power of a study design against the number of infants, from
//! simulated studies of virtual infants ([`crate::planning::plan`]); `--shard K/N` runs one
//! part of the studies, which `contingency merge` joins.

use crate::adaptation::settings::TrainSettings;
use crate::adaptation::study::{Policy, StudyPlan};
use crate::cli::output::OutputError;
use crate::planning::hypothesis::Test;
use crate::planning::merge::{MergeTo, PlanShard};
use crate::planning::plan::{
    Design, PlanError, PlanOutcome, PlanReport, PlanSpec, StudyResult, report, run_units,
};
use crate::planning::population::Population;
use crate::plots::PlotError;
use crate::plots::plan::{PowerFigure, power_curve};
use crate::shard::Shard;
use sha2::Digest;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// How many infants does a study need? Power against N from simulated studies.
///
/// For each N in `--n`, simulates `--studies` studies, each of N virtual infants drawn from
/// `--population` (`contingency population`) and run through whole sessions (the live
/// protocol's 3 + 12 + 3 segments of 40 s) under the two `--policies`: `within`, every
/// infant under both in counterbalanced order; `between`, N infants per policy. Each study
/// is analysed with `--test` (within: paired-t or wilcoxon, mcnemar or mcnemar-midp for
/// learned_share; between: welch or mann-whitney, fisher or fisher-midp for learned_share) and
/// rejects when p < α. Reports each N's power with its Wilson 95 % interval, the effect
/// (second policy − first: its mean over studies and the central 95 % of the studies'
/// estimates), and the smallest N reaching `--power`. With the same policy twice the power is the test's error rate under the null,
/// which must hold α inside its interval. Writes `plan.json` and `plan-power` (PNG, SVG)
/// into `--out`; with `--shard K/N` only `plan-shard-K-of-N.json`, for `contingency merge`.
/// The same options give the same files, byte for byte, sharded and merged or not.
#[derive(Debug, Clone, clap::Args)]
pub struct PlanArgs {
    /// The population (`contingency population --out`); default: the built-in one, the
    /// paper's 8 infants with the default response priors.
    #[arg(long, value_name = "POP")]
    pub population: Option<PathBuf>,
    /// Two policies, comma-separated; the effect is the second's value minus the first's.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "fixed-floor,q-eq3",
        num_args = 1
    )]
    pub policies: Vec<Policy>,
    /// Within infants (each under both) or between (N per policy).
    #[arg(long, value_enum, default_value_t = Design::Within)]
    pub design: Design,
    /// The outcome compared.
    #[arg(long, value_enum, default_value_t = PlanOutcome::MeanPeak)]
    pub outcome: PlanOutcome,
    /// The test (paired-t, wilcoxon, welch, mann-whitney, mcnemar, fisher, mcnemar-midp,
    /// fisher-midp); default: paired-t within, welch between, mcnemar or fisher for
    /// learned_share (their mid-p versions reject nearer α under the null: docs/plan.md).
    #[arg(long)]
    pub test: Option<Test>,
    /// The numbers of infants (per policy, between), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "8,12,16,24,32,48", value_parser = clap::value_parser!(u32).range(2..=10_000))]
    pub n: Vec<u32>,
    /// Simulated studies per N.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub studies: u32,
    /// Significance level.
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
    /// The power sought: `n_for_power` is the smallest N reaching it.
    #[arg(long, default_value_t = 0.8)]
    pub power: f64,
    /// The kick rate ratio (contingency ÷ baseline) at or above which a session counts as
    /// learned (`learned_share`).
    #[arg(long, default_value_t = 1.5)]
    pub learned_ratio: f64,
    /// The plan's seed: every infant and session is seeded from it, the N and the study.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run only shard K of N (K from 0): study i is shard i mod N's. Writes
    /// `plan-shard-K-of-N.json` into `--out` for `contingency merge`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Threads; default: the cores available.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Directory for the files.
    #[arg(long, default_value = "plan")]
    pub out: PathBuf,
    /// Do not draw the figure.
    #[arg(long)]
    pub no_plots: bool,
    /// Print the report as JSON (`plan.json`'s) instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Why `plan` or `merge` stopped.
#[derive(Debug, thiserror::Error)]
pub enum PlanCliError {
    /// The plan.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// An option out of range.
    #[error("{0}")]
    Option(String),
    /// The population file.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: io::Error,
    },
    /// The shards.
    #[error(transparent)]
    Merge(#[from] crate::planning::merge::MergeError),
    /// The figure (`--no-plots` skips it).
    #[error("{0} (or pass --no-plots)")]
    Plot(#[from] PlotError),
    /// What the command writes.
    #[error(transparent)]
    Output(#[from] OutputError),
}

crate::cli::output::stdout_error!(PlanCliError);

/// `contingency plan`.
pub fn exec(args: &PlanArgs) -> std::process::ExitCode {
    let mut stdout = io::BufWriter::new(io::stdout().lock());
    super::exit(run(args, &mut stdout), |e| match e {
        PlanCliError::Output(e) => Some(e),
        _ => None,
    })
}

/// The population and its name and digest.
fn population(path: Option<&Path>) -> Result<(Population, String, String), PlanCliError> {
    let (text, name) = match path {
        Some(path) => (
            std::fs::read_to_string(path).map_err(|source| PlanCliError::Read {
                path: path.to_owned(),
                source,
            })?,
            path.display().to_string(),
        ),
        None => (
            crate::planning::BUILT_IN_POPULATION.to_owned(),
            "built-in".to_owned(),
        ),
    };
    let population = Population::parse(&text, &name).map_err(PlanError::from)?;
    let digest = format!("{:x}", sha2::Sha256::digest(text.as_bytes()));
    Ok((population, name, digest))
}

/// The specification the options give, checked.
fn spec(args: &PlanArgs, name: String, digest: String) -> Result<PlanSpec, PlanCliError> {
    let bad = |s: String| Err(PlanCliError::Option(s));
    let [a, b] = args.policies[..] else {
        return bad(format!(
            "--policies names {} policies; a plan compares two",
            args.policies.len()
        ));
    };
    if !(args.alpha > 0.0 && args.alpha < 1.0) {
        return bad(format!(
            "--alpha {} is not a level between 0 and 1",
            args.alpha
        ));
    }
    if !(args.power > 0.0 && args.power < 1.0) {
        return bad(format!(
            "--power {} is not a power between 0 and 1",
            args.power
        ));
    }
    if !(args.learned_ratio.is_finite() && args.learned_ratio > 0.0) {
        return bad(format!(
            "--learned-ratio {} is not a ratio above 0",
            args.learned_ratio
        ));
    }
    if let Some((i, n)) = args
        .n
        .iter()
        .enumerate()
        .find(|(i, n)| args.n[..*i].contains(n))
    {
        return bad(format!("--n names {n} twice (at {})", i + 1));
    }
    let spec = PlanSpec {
        population: name,
        population_sha256: digest,
        policies: [a, b],
        design: args.design,
        outcome: args.outcome,
        test: args.test.unwrap_or(args.outcome.default_test(args.design)),
        alpha: args.alpha,
        n: args.n.clone(),
        studies: args.studies,
        seed: args.seed,
        power: args.power,
        learned_ratio: args.learned_ratio,
    };
    spec.check()?;
    Ok(spec)
}

/// The sessions of a plan: the live protocol's, the calibrated agents, `first-visit`'s prior
/// the population.
fn sessions(population: &Population, spec: &PlanSpec) -> StudyPlan {
    StudyPlan {
        learned_ratio: spec.learned_ratio,
        first_visit_prior: population.typical,
        ..StudyPlan::new(TrainSettings::CALIBRATED, &spec.policies)
    }
}

fn run(args: &PlanArgs, out: &mut dyn Write) -> Result<(), PlanCliError> {
    if !args.no_plots && args.shard.is_none() {
        crate::plots::font()?;
    }
    let (population, name, digest) = population(args.population.as_deref())?;
    let spec = spec(args, name, digest)?;
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let units: Vec<(usize, u32)> = spec
        .units()
        .enumerate()
        .filter(|(i, _)| shard.owns(*i))
        .map(|(_, u)| u)
        .collect();
    let threads = args.threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |t| t as usize,
    );
    let results = run_units(
        &spec,
        &population,
        &sessions(&population, &spec),
        &units,
        threads,
    )?;
    if args.shard.is_some() {
        let part = PlanShard {
            command: "plan".into(),
            shard,
            spec,
            results,
        };
        return Ok(crate::cli::output::write_shard(&part, &args.out, out)?);
    }
    write_report(&spec, &results, &args.out, !args.no_plots, args.json, out)
}

/// Writes `plan.json` (and the figure) from every unit's results, and prints the report:
/// what an unsharded run and a merge both end with.
pub fn write_report(
    spec: &PlanSpec,
    results: &[StudyResult],
    dir: &Path,
    plots: bool,
    json: bool,
    out: &mut dyn Write,
) -> Result<(), PlanCliError> {
    crate::files::results_dir(dir).map_err(OutputError::file(dir))?;
    let report = report(spec, results);
    if plots {
        let points: Vec<(u32, f64, [f64; 2])> =
            report.rows.iter().map(|r| (r.n, r.power, r.ci95)).collect();
        let [a, b] = spec.policies;
        let figure = PowerFigure {
            title: format!(
                "{} vs {}, {:?}, {} ({})",
                b.name(),
                a.name(),
                spec.design,
                spec.outcome.key(),
                spec.test.name()
            )
            .to_lowercase(),
            points: &points,
            target: spec.power,
            alpha: spec.alpha,
        };
        for path in power_curve(&dir.join("plan-power"), &figure)? {
            crate::files::make_owner_only(&path).map_err(OutputError::file(&path))?;
        }
    }
    let text = serde_json::to_string_pretty(&report).unwrap_or_default();
    let path = dir.join("plan.json");
    crate::files::write_owner_only(&path, &(text.clone() + "\n"))
        .map_err(OutputError::file(&path))?;
    if json {
        writeln!(out, "{text}")?;
    } else {
        print_table(&report, out)?;
    }
    out.flush()?;
    Ok(())
}

/// One line per N.
fn print_table(report: &PlanReport, out: &mut dyn Write) -> io::Result<()> {
    writeln!(
        out,
        "{} − {}, {:?} design, {} by {}, α = {}, {} studies per N",
        report.policies[1].name(),
        report.policies[0].name(),
        report.design,
        report.outcome.key(),
        report.test.name(),
        report.alpha,
        report.studies
    )?;
    writeln!(
        out,
        "{:>6} {:>7} {:>17} {:>10} {:>22}",
        "N", "power", "95 %", "effect", "95 % of studies"
    )?;
    for r in &report.rows {
        let (mean, lo, hi) = r.effect.map_or((f64::NAN, f64::NAN, f64::NAN), |e| {
            (e.mean, e.ci95[0], e.ci95[1])
        });
        let null = match r.alpha_inside {
            Some(true) => "  α inside",
            Some(false) => "  α OUTSIDE",
            None => "",
        };
        writeln!(
            out,
            "{:>6} {:>7.3} [{:.3}, {:.3}] {:>10.3} [{:>9.3}, {:>9.3}]{null}",
            r.n, r.power, r.ci95[0], r.ci95[1], mean, lo, hi
        )?;
    }
    if report.policies[0] == report.policies[1] {
        // The null check (docs/plan.md): no power to reach, an error rate to hold.
        return writeln!(
            out,
            "the same policy in both arms: the null, so \"power\" is the test's error rate, \
             which must hold α = {} inside its interval",
            report.alpha
        );
    }
    match report.n_for_power {
        Some(n) => writeln!(
            out,
            "power {} first reached at N = {n}",
            report.power_target
        ),
        None => writeln!(
            out,
            "power {} not reached at any N given",
            report.power_target
        ),
    }
}

/// Merges `plan` shards into `dir`: the files and report of the unsharded run.
pub fn merge(files: &[PathBuf], to: &MergeTo, out: &mut dyn Write) -> Result<(), PlanCliError> {
    if to.plots {
        crate::plots::font()?;
    }
    let (spec, results) = crate::planning::merge::merge_plan(files)?;
    write_report(&spec, &results, &to.dir, to.plots, to.json, out)
}
