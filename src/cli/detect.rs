//! `contingency detect`: the movement detector over a CSV of raw samples.
//!
//! The CSV has the header `t_us,ax,ay,az,gx,gy,gz` (columns in any order, others ignored):
//! sensor time in µs, accelerometer in m/s² including gravity, gyroscope in rad/s. The samples
//! go through the same [`Pipeline`] as a live session, as one sensor.

use crate::pipeline::{
    DetectorConfig, Gap, ImuSample, Movement, Outcome, Pipeline, PipelineConfig, PipelineSink,
    RewardCommand, SignalConfig,
};
use contingency_model::limits::{OutOfRange, out_of_range};
use contingency_model::segment::SegmentRecord;
use serde::Serialize;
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
        DetectError::Write(e) => Some(e),
        _ => None,
    })
}

/// The columns the CSV must have.
pub const COLUMNS: [&str; 7] = ["t_us", "ax", "ay", "az", "gx", "gy", "gz"];

/// Why `detect` stopped. Nothing is printed for a file that fails.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// An option outside its range.
    #[error(transparent)]
    Range(#[from] OutOfRange),
    /// The file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the CSV reader said.
        source: csv::Error,
    },
    /// A required column is missing from the header.
    #[error("{path}: the header has no column `{column}` (it needs {})", COLUMNS.join(","))]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column.
        column: &'static str,
    },
    /// A field is not a number, or not a reading a sensor gives.
    #[error("{path}:{line}: column `{column}` is {value:?}, not a number from -10000 to 10000")]
    NotANumber {
        /// The file.
        path: PathBuf,
        /// Line in the file, from 1.
        line: u64,
        /// The column.
        column: &'static str,
        /// What stood there.
        value: String,
    },
    /// Sensor time does not increase.
    #[error("{path}:{line}: t_us {t_us} does not come after {previous}")]
    TimeNotIncreasing {
        /// The file.
        path: PathBuf,
        /// Line in the file, from 1.
        line: u64,
        /// This sample's time.
        t_us: u64,
        /// The previous sample's time.
        previous: u64,
    },
    /// Fewer than two samples: no rate can be known.
    #[error("{path}: {found} samples; at least 2 are needed")]
    TooFewSamples {
        /// The file.
        path: PathBuf,
        /// Samples found.
        found: usize,
    },
    /// The output could not be written.
    #[error("cannot write output: {0}")]
    Write(#[from] io::Error),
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

/// One line of `--json` output.
#[derive(Debug, Serialize, PartialEq)]
pub struct MovementLine {
    /// Time of the first sample above the floor, µs.
    pub start_us: u64,
    /// Time of the peak, µs.
    pub peak_us: u64,
    /// End, µs.
    pub end_us: u64,
    /// Peak of |a| − g, m/s².
    pub peak_mps2: f32,
}

/// Reads the samples of `path`, all of them before anything is detected, so that a bad file
/// prints nothing.
pub fn read_samples(path: &Path) -> Result<Vec<ImuSample>, DetectError> {
    let read_error = |source| DetectError::Read {
        path: path.to_owned(),
        source,
    };
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(read_error)?;
    let headers = reader.headers().map_err(read_error)?.clone();
    let mut at = [0usize; 7];
    for (slot, column) in at.iter_mut().zip(COLUMNS) {
        *slot = headers
            .iter()
            .position(|h| h == column)
            .ok_or(DetectError::MissingColumn {
                path: path.to_owned(),
                column,
            })?;
    }
    let mut samples: Vec<ImuSample> = Vec::new();
    for record in reader.records() {
        let record = record.map_err(read_error)?;
        let line = record.position().map_or(0, |p| p.line());
        let field = |i: usize| record.get(at[i]).unwrap_or("");
        // A reading no sensor gives (beyond ±10 000 m/s² or rad/s) is refused: its
        // magnitude could overflow.
        let number = |i: usize| {
            field(i)
                .parse::<f32>()
                .ok()
                .filter(|v| v.abs() <= 1e4)
                .ok_or_else(|| DetectError::NotANumber {
                    path: path.to_owned(),
                    line,
                    column: COLUMNS[i],
                    value: field(i).to_owned(),
                })
        };
        let t_us = field(0)
            .parse::<u64>()
            .map_err(|_| DetectError::NotANumber {
                path: path.to_owned(),
                line,
                column: "t_us",
                value: field(0).to_owned(),
            })?;
        if let Some(previous) = samples.last().map(|s| s.t_us)
            && t_us <= previous
        {
            return Err(DetectError::TimeNotIncreasing {
                path: path.to_owned(),
                line,
                t_us,
                previous,
            });
        }
        let mut v = [0f32; 6];
        for (k, slot) in v.iter_mut().enumerate() {
            *slot = number(k + 1)?;
        }
        samples.push(ImuSample {
            sensor_id: 0,
            counter: 0,
            t_us,
            accel: [v[0], v[1], v[2]],
            gyro: [v[3], v[4], v[5]],
        });
    }
    if samples.len() < 2 {
        return Err(DetectError::TooFewSamples {
            path: path.to_owned(),
            found: samples.len(),
        });
    }
    number_by_time(&mut samples);
    Ok(samples)
}

/// The sample period, from the median step between timestamps, µs.
pub fn period_us(samples: &[ImuSample]) -> u64 {
    let mut steps: Vec<u64> = samples.windows(2).map(|w| w[1].t_us - w[0].t_us).collect();
    steps.sort_unstable();
    steps[steps.len() / 2].max(1)
}

/// Gives samples the record counters their times imply, so a missing stretch of samples is
/// seen as a gap, as a live session sees a jump of the sample counter.
pub fn number_by_time(samples: &mut [ImuSample]) {
    let period = period_us(samples) as f64;
    let t0 = samples[0].t_us;
    for s in samples {
        s.counter = ((s.t_us - t0) as f64 / period).round() as u32;
    }
}

/// Collects the movements the pipeline reports.
#[derive(Default)]
struct Movements(Vec<Movement>);

impl PipelineSink for Movements {
    fn movement(&mut self, m: &Movement, _: Option<Outcome>, _: Option<u32>) {
        self.0.push(*m);
    }
    fn reward(&mut self, _: &RewardCommand) {}
    fn segment(&mut self, _: &SegmentRecord) {}
    fn gap(&mut self, _: &Gap) {}
}

/// Detects the movements in `samples`.
pub fn detect(samples: &[ImuSample], options: &DetectOptions) -> Vec<MovementLine> {
    let rate_hz = 1e6 / period_us(samples) as f32;
    let config = PipelineConfig {
        rate_hz,
        target_sensor: 0,
        signal: SignalConfig {
            lowpass_hz: options.lowpass_hz,
            ..SignalConfig::default()
        },
        detector: options.detector,
        ..PipelineConfig::default()
    };
    let mut pipeline = Pipeline::new(config, &[0]);
    let mut found = Movements::default();
    let mut no_policy = f32::INFINITY;
    for s in samples {
        pipeline.on_sample(s, &mut no_policy, &mut found);
    }
    found
        .0
        .iter()
        .map(|m| MovementLine {
            start_us: m.start_us,
            peak_us: m.peak_us,
            end_us: m.end_us,
            peak_mps2: m.peak_mps2,
        })
        .collect()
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
    let movements = detect(&samples, options);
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
