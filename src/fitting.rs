//! An infant's profile from its past peaks or from their summary (`contingency fit`): Γ as
//! the exact 1-D k-means of the peaks (or of N evenly spaced quantiles of the distribution
//! fitted to a summary), a floor-shifted peak distribution fitted, the profile assembled.
//! The peaks come from a CSV's `peak_mps2` column or a session directory's
//! `movements.csv`, read through the record's own row type.

use crate::session::rows::{MovementRow, RowsError, read_rows};
use contingency_model::LEVELS;
use contingency_model::fit::{Family, FitError, PeakDistribution};
use contingency_model::groups::Peaks;
use contingency_model::kmeans::{KMeansError, kmeans_1d};
use contingency_model::limits::{self, OutOfRange};
use contingency_model::profile::{Origin, Profile, Thresholds};
use contingency_model::summary::Summary;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Segments of 40 s in a session of the earlier study (2 + 8 + 2 minutes), for the movement
/// rate of a summary row: N peaks over 18 segments.
pub const STUDY_SEGMENTS: f64 = 18.0;

/// Where the peaks come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A CSV with a `peak_mps2` column, or a session directory holding `movements.csv`.
    Peaks(PathBuf),
    /// N, mean, sd, Q1, median, Q3, max, as in Table 1 (checked).
    Summary(Summary),
}

/// What `fit` is asked.
#[derive(Debug, Clone, PartialEq)]
pub struct FitRequest {
    /// Pseudonymous infant id.
    pub infant: String,
    /// The data.
    pub source: Source,
    /// The family of the peak distribution.
    pub family: Family,
    /// Detection floor, m/s².
    pub floor: f64,
    /// Fit a second group of hard kicks besides the main one.
    pub two_groups: bool,
    /// Published thresholds to carry instead of k-means ones.
    pub published: Option<[f64; LEVELS]>,
    /// Mean movements per 40 s segment; by default N / 18 (the earlier study's sessions).
    pub movements_per_segment: Option<f64>,
    /// Where the data came from, for the profile (default: the kind of data).
    pub source_note: Option<String>,
}

/// Why a profile could not be fitted.
#[derive(Debug, thiserror::Error)]
pub enum FittingError {
    /// The peaks file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the CSV reader said.
        source: csv::Error,
    },
    /// No `peak_mps2` column.
    #[error("{path}: the header has no column `peak_mps2`")]
    MissingColumn {
        /// The file.
        path: PathBuf,
    },
    /// A peak that is not a non-negative number.
    #[error("{path}:{line}: peak_mps2 is {value:?}, not a peak from 0 to 2000 m/s²")]
    BadPeak {
        /// The file.
        path: PathBuf,
        /// Line, from 1.
        line: u64,
        /// What stood there.
        value: String,
    },
    /// A summary that does not fit.
    #[error("summary: {0}")]
    Summary(#[from] FitError),
    /// A number outside its range (the option named).
    #[error(transparent)]
    Range(#[from] OutOfRange),
    /// What came out breaks a rule a profile must meet (so `train` would refuse it).
    #[error("the fitted profile is not valid: {0}")]
    Invalid(#[from] contingency_model::limits::Invalid),
    /// Too few peaks for the clustering.
    #[error("{0}")]
    Clustering(#[from] KMeansError),
    /// A session's `movements.csv`.
    #[error(transparent)]
    Rows(#[from] RowsError),
}

/// The `--json` line.
#[derive(Debug, Serialize)]
pub struct FitReport {
    /// Infant id.
    pub infant: String,
    /// Number of peaks.
    pub n: u32,
    /// Γ.
    pub thresholds: [f64; LEVELS],
    /// Share of peaks per level.
    pub shares: [f64; LEVELS],
    /// Within-cluster sum of squares of the k-means behind Γ (of the published Γ's levels when
    /// thresholds are published: the SSE of the peaks around them).
    pub sse: f64,
}

/// The peaks of a session directory (its `movements.csv`, read as the record's own rows),
/// or the `peak_mps2` column of a CSV.
pub fn read_peaks(path: &Path) -> Result<Vec<f64>, FittingError> {
    if path.is_dir() {
        let rows = read_rows::<MovementRow>(path)?;
        return Ok(rows.iter().map(|r| f64::from(r.peak_mps2)).collect());
    }
    let file = path.to_owned();
    let read_error = |source| FittingError::Read {
        path: file.clone(),
        source,
    };
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(&file)
        .map_err(read_error)?;
    let column = reader
        .headers()
        .map_err(read_error)?
        .iter()
        .position(|h| h == "peak_mps2")
        .ok_or(FittingError::MissingColumn { path: file.clone() })?;
    let mut peaks = Vec::new();
    for record in reader.records() {
        let record = record.map_err(read_error)?;
        let text = record.get(column).unwrap_or("");
        match text.parse::<f64>() {
            Ok(v) if limits::check_peak("peak_mps2", v).is_ok() => peaks.push(v),
            _ => {
                return Err(FittingError::BadPeak {
                    path: file.clone(),
                    line: record.position().map_or(0, |p| p.line()),
                    value: text.to_owned(),
                });
            }
        }
    }
    Ok(peaks)
}

/// Shares and SSE of `peaks` around fixed thresholds: each peak goes to the nearest one.
fn around(peaks: &[f64], thresholds: &[f64; LEVELS]) -> ([f64; LEVELS], f64) {
    let mut counts = [0usize; LEVELS];
    let mut sse = 0.0;
    for p in peaks {
        let (i, d) = thresholds
            .iter()
            .enumerate()
            .map(|(i, t)| (i, (p - t).abs()))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        counts[i] += 1;
        sse += d * d;
    }
    let n = peaks.len().max(1) as f64;
    (counts.map(|c| c as f64 / n), sse)
}

/// Fits the profile asked for, and what the report says of it.
pub fn fit(request: &FitRequest) -> Result<(Profile, FitReport), FittingError> {
    let fit_summary = |summary: &Summary| -> Result<Peaks, FittingError> {
        let fitted = if request.two_groups {
            Peaks::fit_two_groups(summary, request.family, request.floor)
        } else {
            PeakDistribution::fit(summary, request.family, request.floor).map(Peaks::single)
        };
        fitted.map_err(|e| match e {
            FitError::Invalid(invalid) => FittingError::Invalid(invalid),
            other => other.into(),
        })
    };
    let (peaks, summary, distribution, source) = match &request.source {
        Source::Peaks(path) => {
            let peaks = read_peaks(path)?;
            // Checked first so that too few peaks is reported as such, with the counts.
            kmeans_1d(&peaks, LEVELS)?;
            let summary = Summary::of(&peaks).ok_or(KMeansError::TooFewDistinct {
                k: LEVELS,
                distinct: 0,
                n: 0,
            })?;
            let distribution = fit_summary(&summary)?;
            (
                peaks,
                summary,
                distribution,
                format!("peaks of {}", path.display()),
            )
        }
        Source::Summary(summary) => {
            let summary = *summary;
            let distribution = fit_summary(&summary)?;
            // The fitted distribution stands in for the peaks: N evenly spaced quantiles.
            let n = summary.n.max(LEVELS as u32);
            let peaks = (0..n)
                .map(|i| distribution.quantile((f64::from(i) + 0.5) / f64::from(n)))
                .collect();
            let source = "summary statistics (N, mean, sd, min, Q1, median, Q3, max)".to_owned();
            (peaks, summary, distribution, source)
        }
    };
    let clusters = kmeans_1d(&peaks, LEVELS)?;
    let (values, shares, sse, origin) = match request.published {
        Some(published) => {
            let (shares, sse) = around(&peaks, &published);
            (published, shares, sse, Origin::Published)
        }
        None => {
            let values: [f64; LEVELS] = std::array::from_fn(|i| clusters.centers[i]);
            let shares: [f64; LEVELS] = std::array::from_fn(|i| clusters.shares()[i]);
            (values, shares, clusters.total_sse(), Origin::Kmeans)
        }
    };
    let profile = Profile {
        infant: request.infant.clone(),
        source: request.source_note.clone().unwrap_or(source),
        movements_per_segment: request
            .movements_per_segment
            .unwrap_or(f64::from(summary.n) / STUDY_SEGMENTS),
        summary: Some(summary),
        distribution: distribution.main,
        hard_group: distribution.hard,
        thresholds: Thresholds {
            values,
            shares,
            origin,
        },
        engagement: None,
    };
    let report = FitReport {
        infant: request.infant.clone(),
        n: summary.n,
        thresholds: values,
        shares,
        sse,
    };
    Ok((profile, report))
}
