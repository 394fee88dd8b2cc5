//! `contingency fit`: an infant's profile from its past peaks or from their summary (the
//! fit itself is [`crate::fitting`]): the options checked, the profile written, the report
//! printed.

use crate::cli::output::OutputError;
use crate::fitting::{FitRequest, FittingError, Source, fit};
use contingency_model::fit::Family;
use contingency_model::limits::{self, OutOfRange};
use contingency_model::profile::Origin;
use contingency_model::summary::Summary;
use contingency_model::{LEVEL_NAMES, LEVELS};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Make an infant's profile: thresholds by exact k-means and a fitted peak distribution.
///
/// From past peaks (`--peaks`): Γ is the exact minimum-SSE 1-D k-means of the peaks. From
/// summary statistics only (`--summary`): a floor-shifted distribution is fitted to them
/// and Γ is the k-means of N evenly spaced quantiles of it. `--thresholds` carries
/// published thresholds instead. Nothing is written when anything fails.
#[derive(Debug, Clone, clap::Args)]
pub struct FitArgs {
    /// A CSV with a `peak_mps2` column, or a session directory (its `movements.csv`).
    #[arg(long, conflicts_with = "summary", required_unless_present = "summary")]
    pub peaks: Option<PathBuf>,
    /// `N,mean,sd,min,Q1,median,Q3,max` as in the paper's Table 1. N is a whole number from 5
    /// to 100 000 (the fit samples N quantiles); peaks are 0 to 2000 m/s², sd above 0,
    /// min ≤ Q1 ≤ median ≤ Q3 ≤ max.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub summary: Option<Vec<f64>>,
    /// Pseudonymous infant id (never a name).
    #[arg(long)]
    pub infant: String,
    /// Write the profile (TOML) here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print `{"infant":..,"n":..,"thresholds":[..],"shares":[..],"sse":..}`.
    #[arg(long)]
    pub json: bool,
    /// Family of the peak distribution: lognormal, gamma or weibull (the best fit of the
    /// paper's eight infants, docs/adaptation.md).
    #[arg(long, default_value = "weibull", value_parser = parse_family)]
    pub family: Family,
    /// Detection floor where the distribution starts, m/s².
    #[arg(long, allow_negative_numbers = true, default_value_t = 3.0)]
    pub floor: f64,
    /// Fit a second group of hard kicks besides the main one (for peaks that are not one
    /// mode, like U07's: median far below the mean).
    #[arg(long)]
    pub two_groups: bool,
    /// Published thresholds `θ1,...,θ5` to carry instead of k-means ones.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub thresholds: Option<Vec<f64>>,
    /// Mean movements per 40 s segment (default: N / 18, the earlier study's sessions).
    #[arg(long, allow_negative_numbers = true)]
    pub movements_per_segment: Option<f64>,
    /// Where the data came from, recorded in the profile.
    #[arg(long)]
    pub source: Option<String>,
}

fn parse_family(text: &str) -> Result<Family, String> {
    Family::ALL
        .into_iter()
        .find(|f| f.name() == text)
        .ok_or_else(|| format!("`{text}` is not a family: lognormal, gamma or weibull"))
}

impl FitArgs {
    /// What the options ask for.
    pub fn request(&self) -> Result<FitRequest, FitToolError> {
        let source = match (&self.peaks, &self.summary) {
            (Some(p), _) => Source::Peaks(p.clone()),
            (None, Some(v)) => Source::Summary(summary_of(v)?),
            (None, None) => return Err(FitToolError::NoSource),
        };
        let published = match &self.thresholds {
            None => None,
            Some(t) => {
                let t = <[f64; LEVELS]>::try_from(t.as_slice())
                    .map_err(|_| FitToolError::ThresholdCount(t.len()))?;
                limits::check_thresholds("--thresholds", &t)?;
                Some(t)
            }
        };
        limits::check_peak("--floor", self.floor)?;
        if let Some(m) = self.movements_per_segment {
            limits::check_movements_per_segment("--movements-per-segment", m)?;
        }
        Ok(FitRequest {
            infant: self.infant.clone(),
            source,
            family: self.family,
            floor: self.floor,
            two_groups: self.two_groups,
            published,
            movements_per_segment: self.movements_per_segment,
            source_note: self.source.clone(),
        })
    }
}

/// `--summary N,mean,sd,min,Q1,median,Q3,max`, checked: N whole from 5 to 100 000 (a fit
/// samples N quantiles), every peak finite, min ≤ Q1 (the minimum is the detection floor in
/// Table 1 and not fitted).
fn summary_of(v: &[f64]) -> Result<Summary, FitToolError> {
    let v = <[f64; 8]>::try_from(v).map_err(|_| FitToolError::SummaryLength(v.len()))?;
    let summary = Summary {
        n: limits::summary_n("--summary N", v[0])?,
        mean: v[1],
        sd: v[2],
        q1: v[4],
        median: v[5],
        q3: v[6],
        max: v[7],
    };
    limits::check_summary("--summary", &summary)?;
    limits::check_peak("--summary min", v[3])?;
    if v[3] > summary.q1 {
        return Err(limits::out_of_range("--summary min", v[3], "is above Q1").into());
    }
    Ok(summary)
}

/// `contingency fit`: the exit status, the error on standard error.
pub fn exec(args: &FitArgs) -> ExitCode {
    let mut stdout = io::BufWriter::new(io::stdout().lock());
    let result = args
        .request()
        .and_then(|request| run(&request, args.out.as_deref(), args.json, &mut stdout));
    super::exit(result, |e| match e {
        FitToolError::Output(e) => Some(e),
        _ => None,
    })
}

/// Why `fit` stopped; nothing is written then.
#[derive(Debug, thiserror::Error)]
pub enum FitToolError {
    /// The fit.
    #[error(transparent)]
    Fitting(#[from] FittingError),
    /// A number outside its range (the option named).
    #[error(transparent)]
    Range(#[from] OutOfRange),
    /// What came out breaks a rule a profile must meet (so `train` would refuse it).
    #[error("the fitted profile is not valid: {0}")]
    Invalid(#[from] contingency_model::limits::Invalid),
    /// A summary with the wrong number of values.
    #[error("summary needs 8 values (N, mean, sd, min, Q1, median, Q3, max), got {0}")]
    SummaryLength(usize),
    /// Published thresholds that are not five.
    #[error("--thresholds needs 5 values, low to high; got {0}")]
    ThresholdCount(usize),
    /// Neither `--peaks` nor `--summary`.
    #[error("fit needs --peaks or --summary")]
    NoSource,
    /// The fitted profile has no TOML form (it would be written incomplete).
    #[error("cannot write the profile as TOML: {0}")]
    Serialize(#[from] toml::ser::Error),
    /// What the command writes could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// `contingency fit`: fits, writes the profile if asked, prints the report.
pub fn run(
    request: &FitRequest,
    out_path: Option<&Path>,
    json: bool,
    out: &mut dyn Write,
) -> Result<(), FitToolError> {
    let (profile, report) = fit(request)?;
    profile.check()?;
    if let Some(path) = out_path {
        crate::files::write_owner_only(path, &profile.to_toml()?)
            .map_err(OutputError::file(path))?;
    }
    if json {
        serde_json::to_writer(&mut *out, &report).map_err(io::Error::from)?;
        writeln!(out)?;
    } else {
        writeln!(
            out,
            "infant {} ({} peaks, {} thresholds)",
            report.infant,
            report.n,
            match profile.thresholds.origin {
                Origin::Published => "published",
                Origin::Kmeans => "k-means",
            }
        )?;
        writeln!(out, "{:>10}  {:>10}  {:>7}", "level", "θ m/s²", "share")?;
        for ((name, theta), share) in LEVEL_NAMES.iter().zip(report.thresholds).zip(report.shares) {
            writeln!(out, "{name:>10}  {theta:>10.2}  {:>6.1}%", share * 100.0)?;
        }
        let d = profile.distribution;
        writeln!(
            out,
            "peaks: {} from {:.2} m/s², parameters {:.4?}; sse {:.1}",
            d.family().name(),
            d.floor(),
            d.params(),
            report.sse
        )?;
        if let Some(hard) = profile.hard_group {
            writeln!(
                out,
                "hard kicks: {:.1}% of peaks, {} parameters {:.4?}",
                hard.share * 100.0,
                hard.distribution.family().name(),
                hard.distribution.params()
            )?;
        }
    }
    out.flush()?;
    Ok(())
}

crate::cli::output::stdout_error!(FitToolError);
