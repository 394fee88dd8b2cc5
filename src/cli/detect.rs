//! `contingency detect`: the movement detector over a CSV of raw samples
//! ([`crate::import::detect`]): the options checked, the movements printed.

use crate::cli::output::OutputError;
use crate::import::detect::{SamplesError, detect, period_us, read_samples};
use crate::pipeline::DetectorConfig;
use contingency_model::limits::{OutOfRange, out_of_range};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Detect leg movements in a CSV of raw samples of one sensor.
///
/// The CSV needs the header `t_us,ax,ay,az,gx,gy,gz`: sensor time in µs (increasing),
/// accelerometer in m/s² including gravity, gyroscope in rad/s. The movement signal is the
/// acceleration magnitude minus gravity; a movement starts above the floor and ends after
/// the signal stayed below floor − hysteresis for the minimum pause. The sample rate is
/// taken from the median time step; a missing stretch of samples closes a movement.
#[derive(Debug, Clone, clap::Args)]
pub struct DetectArgs {
    /// The CSV file.
    #[arg(long)]
    pub samples: PathBuf,
    /// Print one JSON object per movement per line:
    /// `{"start_us":..,"peak_us":..,"end_us":..,"peak_mps2":..}`.
    #[arg(long)]
    pub json: bool,
    /// Detection floor, m/s².
    #[arg(long, allow_negative_numbers = true, default_value_t = DetectorConfig::default().floor_mps2)]
    pub floor: f32,
    /// Hysteresis below the floor before a movement may end, m/s².
    #[arg(long, allow_negative_numbers = true, default_value_t = DetectorConfig::default().hysteresis_mps2)]
    pub hysteresis: f32,
    /// Minimum pause that ends a movement, ms.
    #[arg(long, default_value_t = DetectorConfig::default().min_pause_us / 1000)]
    pub min_pause_ms: u64,
    /// Low-pass the accelerometer axes (2nd-order Butterworth) at this cut-off, Hz.
    #[arg(long, allow_negative_numbers = true)]
    pub lowpass_hz: Option<f32>,
    /// Start a movement only while the angular-velocity magnitude exceeds this, rad/s.
    #[arg(long, allow_negative_numbers = true)]
    pub onset_gyro: Option<f32>,
    /// Bridge gaps of at most this many missing samples (a movement goes on across them);
    /// a longer gap closes the open movement.
    #[arg(long, default_value_t = DetectorConfig::default().max_bridged_records)]
    pub max_bridged: u32,
}

/// `contingency detect`: the exit status, the error on standard error.
pub fn exec(args: &DetectArgs) -> std::process::ExitCode {
    let options = DetectOptions {
        detector: DetectorConfig {
            floor_mps2: args.floor,
            hysteresis_mps2: args.hysteresis,
            min_pause_us: args.min_pause_ms.saturating_mul(1000),
            onset_gyro_rad_s: args.onset_gyro,
            max_bridged_records: args.max_bridged,
        },
        lowpass_hz: args.lowpass_hz,
        json: args.json,
    };
    let mut out = io::BufWriter::new(io::stdout().lock());
    let result = run(&args.samples, &options, &mut out);
    super::exit(result, |e| match e {
        DetectError::Output(e) => Some(e),
        _ => None,
    })
}

/// Why `detect` stopped. Nothing is printed for a file that fails.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// An option outside its range.
    #[error(transparent)]
    Range(#[from] OutOfRange),
    /// The samples could not be read.
    #[error(transparent)]
    Samples(#[from] SamplesError),
    /// What the command writes could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// Detector options of the command line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectOptions {
    /// Detector settings.
    pub detector: DetectorConfig,
    /// Low-pass cut-off, Hz.
    pub lowpass_hz: Option<f32>,
    /// Print JSON lines instead of a table.
    pub json: bool,
}

/// The option that sets each detector field.
fn option_of(field: &'static str) -> String {
    match field {
        "floor_mps2" => "--floor",
        "hysteresis_mps2" => "--hysteresis",
        "onset_gyro_rad_s" => "--onset-gyro",
        "max_bridged_records" => "--max-bridged",
        other => other,
    }
    .to_owned()
}

/// Checks the options; the low-pass cut-off against the samples' rate, below Nyquist.
fn check_options(options: &DetectOptions, rate_hz: f32) -> Result<(), OutOfRange> {
    options.detector.check(option_of)?;
    if let Some(fc) = options.lowpass_hz
        && !(fc.is_finite() && fc > 0.0 && fc < rate_hz / 2.0)
    {
        return Err(out_of_range(
            "--lowpass-hz",
            fc,
            "is not a cut-off above 0 and below half the sample rate",
        ));
    }
    Ok(())
}

/// `contingency detect`: reads `path`, detects, prints.
pub fn run(
    path: &Path,
    options: &DetectOptions,
    out: &mut dyn Write,
) -> Result<usize, DetectError> {
    options.detector.check(option_of)?;
    let samples = read_samples(path)?;
    check_options(options, 1e6 / period_us(&samples) as f32)?;
    let movements = detect(&samples, options.detector, options.lowpass_hz);
    if options.json {
        for m in &movements {
            serde_json::to_writer(&mut *out, m).map_err(io::Error::from)?;
            writeln!(out)?;
        }
    } else {
        writeln!(
            out,
            "{:>14}  {:>14}  {:>14}  {:>10}",
            "start_us", "peak_us", "end_us", "peak m/s2"
        )?;
        for m in &movements {
            writeln!(
                out,
                "{:>14}  {:>14}  {:>14}  {:>10.3}",
                m.start_us, m.peak_us, m.end_us, m.peak_mps2
            )?;
        }
        writeln!(
            out,
            "{} movements in {} samples ({:.1} Hz)",
            movements.len(),
            samples.len(),
            1e6 / period_us(&samples) as f64
        )?;
    }
    out.flush()?;
    Ok(movements.len())
}

crate::cli::output::stdout_error!(DetectError);
