//! The `contingency` command line.

use clap::{Parser, Subcommand};
use contingency::adaptation::fit::Family;
use contingency::decode::{self, DecodeError, Format};
use contingency::detect::{self, DetectError, DetectOptions};
use contingency::fit_tool::{self, FitRequest, FitToolError, Source};
use contingency::monitor_tool::{self, MonitorError};
use contingency::pipeline::DetectorConfig;
use contingency::ports_tool;
use contingency::robot_tool::{self, RobotCheckError};
use contingency::run_tool;
use contingency::sim_tool::{self, SimError, SimRequest};
use contingency::train_tool::{self, TrainError, TrainRequest};
use std::io::{self, ErrorKind};
use std::path::PathBuf;
use std::process::ExitCode;

/// Runs infant-robot movement-contingency studies: IMU leg-movement peaks in, adaptive NAO
/// reward kicks out.
#[derive(Debug, Parser)]
#[command(
    version,
    about,
    long_about = None,
    after_help = "With no command, `contingency` runs `contingency run`: a full study session \
                  on the built-in hardware simulator, in about a minute (docs/session.md)."
)]
struct Cli {
    /// Without a command: `run`, a full session on the built-in simulator.
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a study session: baseline (robot inactive), demonstration kicks, contingency
    /// segments whose threshold the infant's agent adapts, extinction; the record goes into a
    /// new owner-only directory.
    ///
    /// With no `--imu` and `--robot`, the built-in simulator runs in this process: a fake
    /// access point on a pty, worn by a simulated infant of the profile, and a fake NAO on a
    /// pty, opened through the same drivers as hardware, at 12× speed (the full session in
    /// about a minute). Ctrl-C ends the session cleanly: the robot rests, the record is
    /// closed. Logs go to standard error (RUST_LOG, default warnings), the status line to
    /// standard output.
    Run(run_tool::RunArgs),
    /// Replay a session directory (byte-identical movements.csv and segments.csv) or a bare
    /// capture through the same pipeline at full speed.
    Replay(run_tool::ReplayArgs),
    /// Decode a byte capture of a wire protocol into readable frames or JSON lines.
    #[command(subcommand)]
    Decode(DecodeCommand),
    /// Make an infant's profile: thresholds by exact k-means and a fitted peak distribution.
    ///
    /// From past peaks (`--peaks`): Γ is the exact minimum-SSE 1-D k-means of the peaks. From
    /// summary statistics only (`--summary`): a floor-shifted distribution is fitted to them
    /// and Γ is the k-means of N evenly spaced quantiles of it. `--thresholds` carries
    /// published thresholds instead. Nothing is written when anything fails.
    Fit {
        /// A CSV with a `peak_mps2` column, or a session directory (its `movements.csv`).
        #[arg(long, conflicts_with = "summary", required_unless_present = "summary")]
        peaks: Option<PathBuf>,
        /// `N,mean,sd,min,Q1,median,Q3,max` as in the paper's Table 1.
        #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
        summary: Option<Vec<f64>>,
        /// Pseudonymous infant id (never a name).
        #[arg(long)]
        infant: String,
        /// Write the profile (TOML) here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print `{"infant":..,"n":..,"thresholds":[..],"shares":[..],"sse":..}`.
        #[arg(long)]
        json: bool,
        /// Family of the peak distribution: lognormal, gamma or weibull (the best fit of the
        /// paper's eight infants, docs/adaptation.md).
        #[arg(long, default_value = "weibull", value_parser = parse_family)]
        family: Family,
        /// Detection floor where the distribution starts, m/s².
        #[arg(long, default_value_t = 3.0)]
        floor: f64,
        /// Fit a second group of hard kicks besides the main one (for peaks that are not one
        /// mode, like U07's: median far below the mean).
        #[arg(long)]
        two_groups: bool,
        /// Published thresholds `θ1,...,θ5` to carry instead of k-means ones.
        #[arg(long, value_delimiter = ',')]
        thresholds: Option<Vec<f64>>,
        /// Mean movements per 40 s segment (default: N / 18, the earlier study's sessions).
        #[arg(long)]
        movements_per_segment: Option<f64>,
        /// Where the data came from, recorded in the profile.
        #[arg(long)]
        source: Option<String>,
    },
    /// Train an infant's threshold policy in simulation, from its profile.
    ///
    /// Tabular ε-greedy Q-learning over the paper's decision problem (10 states: engaged or
    /// disengaged at 5 levels; actions up, stay, down; no move off either end), against a
    /// simulated infant that moves at the profile's rate, with peaks from its fitted
    /// distribution, and reacts to every reward (engagement model). Prints the Q-table in the
    /// paper's layout, the greedy policy and its path from each start; writes `qtable.csv`
    /// into `--out`. The same seed gives the same table, byte for byte. The defaults are the
    /// calibration of docs/adaptation.md.
    Train {
        /// The infant's profile (TOML, as `contingency fit --out` writes).
        #[arg(long)]
        profile: PathBuf,
        /// Directory for `qtable.csv`.
        #[arg(long, default_value = ".")]
        out: PathBuf,
        /// Print `{"states":[...],"policy":[...]}` (S0..S9) instead of the table.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        request: TrainRequest,
    },
    /// List the serial ports, with USB vendor and product ids where the system gives them.
    Ports {
        /// Print one JSON array of `{"path","kind","vid","pid","description"}`.
        #[arg(long)]
        json: bool,
    },
    /// Stream from an IMU access point and show what arrives.
    ///
    /// Handshakes (identify, list sensors, configure 128 Hz with every paired sensor, start),
    /// then prints every second, per sensor, the sample rate measured on the sensors' own
    /// timestamps, frames, gaps (records missing by the counter), the last counter and
    /// acceleration, and the corrupt-candidate, skipped-byte and reconnect counts. A device
    /// that vanishes is reopened with back-off until it returns.
    Monitor {
        /// The access point: serial:PATH[:BAUD] (`hw-sim devices` makes DIR/imu0) or
        /// tcp://HOST:PORT. A capture is not a device: `decode imu` or `replay` reads it.
        #[arg(long)]
        imu: String,
        /// How long to stream, seconds of wall time.
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// Print only a final summary `{"sensors":[{"id":..,"rate_hz":..,"frames":..,
        /// "gaps":..}],"corrupt":..,"reconnects":..}`.
        #[arg(long)]
        json: bool,
    },
    /// Talk to a NAO robot.
    #[command(subcommand)]
    Robot(RobotCommand),
    /// The paper's simulation evaluation: train U05 and U07, sweep the seeds, draw figures.
    ///
    /// Trains each infant's policy with the calibrated defaults (or the options given), prints
    /// the Q-tables side by side with the greedy policies and paths, trains once per seed of
    /// the sweep and counts how often each of the paper's findings holds: U05 settles at the
    /// low threshold, U07 climbs to mid-low or mid and stays there, disengaged states are
    /// visited only at high thresholds, the best Q of S0–S2 lies near the paper's. Writes
    /// `qtable-ID.csv`, `sweep.csv`, `summary.json` and, per infant, `peaks-ID` (histogram
    /// of simulated peaks, fitted density, k-means clusters, Γ) and `qtable-ID` (heatmap) as
    /// PNG and SVG into `--out`, created owner-only.
    Sim {
        /// Directory holding the profiles `U05.toml`, `U07.toml`, ...
        #[arg(long, default_value = "fixtures/infants")]
        profiles: PathBuf,
        /// Evaluate every profile in the directory, not just U05 and U07.
        #[arg(long)]
        all: bool,
        /// Seeds in the sweep, starting at `--seed`.
        #[arg(long, default_value_t = 20)]
        seeds: u32,
        /// Directory for the tables, the sweep and the figures.
        #[arg(long, default_value = "sim")]
        out: PathBuf,
        /// Do not draw the figures (they need a TrueType font: CONTINGENCY_FONT or DejaVu Sans).
        #[arg(long)]
        no_plots: bool,
        /// Print the whole report as one JSON object instead of tables.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        train: TrainRequest,
    },
    /// Detect leg movements in a CSV of raw samples of one sensor.
    ///
    /// The CSV needs the header `t_us,ax,ay,az,gx,gy,gz`: sensor time in µs (increasing),
    /// accelerometer in m/s² including gravity, gyroscope in rad/s. The movement signal is the
    /// acceleration magnitude minus gravity; a movement starts above the floor and ends after
    /// the signal stayed below floor − hysteresis for the minimum pause. The sample rate is
    /// taken from the median time step; a missing stretch of samples closes a movement.
    Detect {
        /// The CSV file.
        #[arg(long)]
        samples: PathBuf,
        /// Print one JSON object per movement per line:
        /// `{"start_us":..,"peak_us":..,"end_us":..,"peak_mps2":..}`.
        #[arg(long)]
        json: bool,
        /// Detection floor, m/s².
        #[arg(long, default_value_t = DetectorConfig::default().floor_mps2)]
        floor: f32,
        /// Hysteresis below the floor before a movement may end, m/s².
        #[arg(long, default_value_t = DetectorConfig::default().hysteresis_mps2)]
        hysteresis: f32,
        /// Minimum pause that ends a movement, ms.
        #[arg(long, default_value_t = DetectorConfig::default().min_pause_us / 1000)]
        min_pause_ms: u64,
        /// Low-pass the accelerometer axes (2nd-order Butterworth) at this cut-off, Hz.
        #[arg(long)]
        lowpass_hz: Option<f32>,
        /// Start a movement only while the angular-velocity magnitude exceeds this, rad/s.
        #[arg(long)]
        onset_gyro: Option<f32>,
    },
}

#[derive(Debug, Subcommand)]
enum RobotCommand {
    /// Check that a robot is ready for a session: connect, authenticate, list its services,
    /// read the right leg's joint limits, check the reward kick against them, perform one
    /// kick and rest. Exit status 0 only if every step succeeded.
    ///
    /// Credentials, for robots that ask for them, come from the environment
    /// (CONTINGENCY_NAO_USER and CONTINGENCY_NAO_TOKEN) or from the file named by
    /// CONTINGENCY_NAO_CREDENTIALS (user on the first line, token on the second), never from
    /// the command line.
    Check {
        /// The robot: tcp://HOST:PORT (a NAO listens on port 9559; `hw-sim robot` anywhere).
        #[arg(long)]
        robot: String,
        /// Do everything but move the robot: no wake-up, no kick, no rest.
        #[arg(long)]
        dry_run: bool,
    },
}

#[derive(Debug, Subcommand)]
enum DecodeCommand {
    /// Decode an IMU access-point capture (the Opal-style protocol, docs/imu-protocol.md).
    ///
    /// FILE holds the raw bytes as read from the access point's serial port. Damage in the
    /// capture does not stop the decode: corrupt candidates are reported with their byte
    /// offset and reason, bytes in no frame are counted, and decoding resumes one byte on.
    /// The exit status is 0 whenever the capture could be read to its end.
    Imu {
        /// The capture file.
        file: PathBuf,
        /// Print one JSON object per frame per line (`offset`, `kind` and the frame's fields),
        /// then a last line `{"summary": {"frames": {KIND: N, ...}, "corrupt": N,
        /// "skipped_bytes": N}}`. Corrupt candidates then go to standard error.
        #[arg(long)]
        json: bool,
    },
    /// Decode a capture of qi messaging, the protocol a NAO speaks on TCP 9559.
    ///
    /// FILE holds the bytes of one direction of a connection. Garbage does not stop the
    /// decode: candidates that begin with the magic but have a bad header are reported with
    /// their byte offset, bytes in no message are counted, and decoding resumes one byte on.
    Qi {
        /// The capture file.
        file: PathBuf,
        /// Print one JSON object per message per line (`offset`, `id`, `type` as its
        /// lower-case name, `flags`, `service`, `object`, `action`, `size`, and for Error
        /// messages `error` with the message text), then a last line `{"summary":
        /// {"messages": N, "corrupt": N, "skipped_bytes": N}}`. Corrupt candidates then go to
        /// standard error.
        #[arg(long)]
        json: bool,
    },
}

fn parse_family(text: &str) -> Result<Family, String> {
    Family::ALL
        .into_iter()
        .find(|f| f.name() == text)
        .ok_or_else(|| format!("`{text}` is not a family: lognormal, gamma or weibull"))
}

fn main() -> ExitCode {
    let command = Cli::parse()
        .command
        .unwrap_or_else(|| Command::Run(Default::default()));
    match command {
        Command::Run(args) => {
            run_tool::init_logging();
            let result = run_tool::run(&args, &mut io::stdout().lock());
            exit(result, |_| None)
        }
        Command::Replay(args) => {
            run_tool::init_logging();
            let result = run_tool::replay(&args, &mut io::stdout().lock());
            exit(result, |_| None)
        }
        Command::Train {
            profile,
            out,
            json,
            request,
        } => {
            let mut stdout = io::BufWriter::new(io::stdout().lock());
            let result = train_tool::run(&profile, &request, &out, json, &mut stdout);
            exit(result, |e| match e {
                TrainError::Output(e) => Some(e),
                _ => None,
            })
        }
        Command::Ports { json } => {
            let mut stdout = io::stdout().lock();
            let result = ports_tool::run(json, &mut stdout);
            exit(result, |e| Some(e))
        }
        Command::Monitor { imu, seconds, json } => {
            let address = match imu.parse() {
                Ok(a) => a,
                Err(e) => {
                    return exit::<(), contingency_drivers::transport::AddressError>(
                        Err(e),
                        |_| None,
                    );
                }
            };
            let mut stdout = io::stdout().lock();
            let result = monitor_tool::run(address, seconds, json, &mut stdout).map(drop);
            exit(result, |e| match e {
                MonitorError::Output(e) => Some(e),
                MonitorError::Start(_) => None,
            })
        }
        Command::Robot(RobotCommand::Check { robot, dry_run }) => {
            let mut stdout = io::stdout().lock();
            let result = robot_tool::check(&robot, dry_run, &mut stdout);
            exit(result, |e| match e {
                RobotCheckError::Output(e) => Some(e),
                RobotCheckError::Robot(_) => None,
            })
        }
        Command::Sim {
            profiles,
            all,
            seeds,
            out,
            no_plots,
            json,
            train,
        } => {
            let request = SimRequest {
                profiles,
                all,
                seeds,
                out,
                no_plots,
                train,
            };
            let mut stdout = io::BufWriter::new(io::stdout().lock());
            let result = sim_tool::run(&request, json, &mut stdout);
            exit(result, |e| match e {
                SimError::Output(e) => Some(e),
                _ => None,
            })
        }
        Command::Fit {
            peaks,
            summary,
            infant,
            out,
            json,
            family,
            floor,
            two_groups,
            thresholds,
            movements_per_segment,
            source: source_note,
        } => {
            let source = match (peaks, summary) {
                (Some(p), _) => Source::Peaks(p),
                (None, Some(v)) => match <[f64; 8]>::try_from(v.as_slice()) {
                    Ok(v) => Source::Summary(v),
                    Err(_) => {
                        return exit::<(), _>(Err(FitToolError::SummaryLength(v.len())), |_| None);
                    }
                },
                (None, None) => unreachable!("clap requires one of --peaks and --summary"),
            };
            let request = FitRequest {
                infant,
                source,
                family,
                floor,
                two_groups,
                published: match thresholds
                    .map(|t| <[f64; 5]>::try_from(t.as_slice()).map_err(|_| t.len()))
                {
                    None => None,
                    Some(Ok(t)) => Some(t),
                    Some(Err(n)) => {
                        return exit::<(), _>(Err(FitToolError::ThresholdCount(n)), |_| None);
                    }
                },
                movements_per_segment,
                source_note,
            };
            let mut stdout = io::BufWriter::new(io::stdout().lock());
            let result = fit_tool::run(&request, out.as_deref(), json, &mut stdout);
            exit(result, |e| match e {
                FitToolError::Output(e) => Some(e),
                _ => None,
            })
        }
        Command::Decode(command) => {
            let mut out = io::BufWriter::new(io::stdout().lock());
            let mut err = io::stderr().lock();
            let result = match command {
                DecodeCommand::Imu { file, json } => {
                    decode::imu::decode_file(&file, Format::from_json(json), &mut out, &mut err)
                        .map(drop)
                }
                DecodeCommand::Qi { file, json } => {
                    decode::qi::decode_file(&file, Format::from_json(json), &mut out, &mut err)
                        .map(drop)
                }
            };
            exit(result, |e| match e {
                DecodeError::Write(e) => Some(e),
                DecodeError::Read { .. } => None,
            })
        }
        Command::Detect {
            samples,
            json,
            floor,
            hysteresis,
            min_pause_ms,
            lowpass_hz,
            onset_gyro,
        } => {
            let options = DetectOptions {
                detector: DetectorConfig {
                    floor_mps2: floor,
                    hysteresis_mps2: hysteresis,
                    min_pause_us: min_pause_ms.saturating_mul(1000),
                    onset_gyro_rad_s: onset_gyro,
                },
                lowpass_hz,
                json,
            };
            let mut out = io::BufWriter::new(io::stdout().lock());
            let result = detect::run(&samples, &options, &mut out);
            exit(result, |e| match e {
                DetectError::Write(e) => Some(e),
                _ => None,
            })
        }
    }
}

/// The exit status of a tool: 0 on success, 2 with the error on standard error otherwise.
/// A reader that stopped early (`| head`) is not a failure.
fn exit<T, E: std::fmt::Display>(
    result: Result<T, E>,
    write_error: impl FnOnce(&E) -> Option<&io::Error>,
) -> ExitCode {
    match result {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) if write_error(&e).is_some_and(|w| w.kind() == ErrorKind::BrokenPipe) => {
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
