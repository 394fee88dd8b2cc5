//! `contingency run` and `contingency replay`: the command-line side of a session (options,
//! config overrides, Ctrl-C, logging, the summary table).

use crate::session::config::SessionConfig;
use crate::session::live::{self, RunRequest, RunSummary};
use crate::session::replay::{self, ReplayRequest};
use crate::session::{SessionInfo, Totals};
use std::io::{self, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Options of `contingency run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// Protocol settings (TOML; see `docs/session.md`); options below override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The IMU access point: `serial:PATH[:BAUD]`. Without it the built-in simulator's access
    /// point, worn by a simulated infant of the profile, runs in this process.
    #[arg(long)]
    pub imu: Option<String>,
    /// The robot: `tcp://HOST:9559` or `serial:PATH`. Without it the simulator's fake NAO.
    /// Credentials, if the robot asks, come from CONTINGENCY_NAO_USER/CONTINGENCY_NAO_TOKEN
    /// or the file named by CONTINGENCY_NAO_CREDENTIALS, never from the command line.
    #[arg(long)]
    pub robot: Option<String>,
    /// The infant's profile (`contingency fit --out`); default: the built-in U05.
    #[arg(long)]
    pub profile: Option<PathBuf>,
    /// The infant's trained Q-table (`contingency train --out`); default: trained from the
    /// profile now with `train`'s defaults and `--seed`.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// The session record's directory (must be new or empty); default:
    /// `sessions/YYYYMMDD-HHMMSS-INFANT`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Speed of the built-in simulator's world (sensor pacing, the infant, the robot's
    /// motion); default 12 when everything is simulated (the full session in about a
    /// minute), else 1. Devices named by `--imu`/`--robot` keep their own pace. All decisions
    /// are made in sensor time, whatever the speed.
    #[arg(long)]
    pub speed: Option<f64>,
    /// Seed of the agent's exploration and of the simulated world.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Baseline length, s (overrides the config).
    #[arg(long)]
    pub baseline_s: Option<f64>,
    /// Demonstration kicks.
    #[arg(long)]
    pub demonstration_kicks: Option<u32>,
    /// Contingency segments.
    #[arg(long)]
    pub segments: Option<u32>,
    /// Segment length, s.
    #[arg(long)]
    pub segment_s: Option<f64>,
    /// Extinction length, s.
    #[arg(long)]
    pub extinction_s: Option<f64>,
    /// Skip the extinction phase.
    #[arg(long)]
    pub no_extinction: bool,
    /// Follow the trained table without learning in the session.
    #[arg(long)]
    pub offline: bool,
    /// No live status line.
    #[arg(long)]
    pub quiet: bool,
}

impl Default for RunArgs {
    /// Every option at its default, as `contingency run` with none given.
    fn default() -> RunArgs {
        crate::option_defaults()
    }
}

impl RunArgs {
    /// The config file with the command line's overrides.
    pub fn config(&self) -> Result<SessionConfig, String> {
        let mut c = match &self.config {
            Some(path) => SessionConfig::load(path)?,
            None => SessionConfig::default(),
        };
        let p = &mut c.phases;
        p.baseline_s = self.baseline_s.unwrap_or(p.baseline_s);
        p.demonstration_kicks = self.demonstration_kicks.unwrap_or(p.demonstration_kicks);
        p.segments = self.segments.unwrap_or(p.segments);
        p.segment_s = self.segment_s.unwrap_or(p.segment_s);
        p.extinction_s = self.extinction_s.unwrap_or(p.extinction_s);
        p.extinction &= !self.no_extinction;
        c.adaptation.online &= !self.offline;
        c.check()?;
        Ok(c)
    }
}

/// Options of `contingency replay`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// A session directory (its config, profile, policy, seed and robot timeline are used),
    /// or a capture (pcapng or raw IMU bytes).
    pub source: PathBuf,
    /// Settings for a bare capture.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Profile for a bare capture; default: the built-in U05.
    #[arg(long)]
    pub profile: Option<PathBuf>,
    /// Starting Q-table for a bare capture; default: trained from the profile.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Seed for a bare capture (default 1).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Where to write the replay's record (must be new or empty).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Logging through `tracing` on standard error, filtered by RUST_LOG (default: warnings);
/// on a terminal each line first clears the status line it would otherwise run into.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(|| ClearingStderr(io::stderr().is_terminal()))
        .try_init();
}

/// Standard error that clears the terminal's current line before writing.
struct ClearingStderr(bool);

impl Write for ClearingStderr {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut err = io::stderr().lock();
        if self.0 {
            err.write_all(b"\r\x1b[2K")?;
        }
        err.write_all(buf)?;
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        io::stderr().flush()
    }
}

/// `contingency run`: the session, Ctrl-C ending it cleanly, then the summary.
pub fn run(args: &RunArgs, out: &mut impl Write) -> Result<RunSummary, String> {
    let config = args.config()?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    // A second Ctrl-C while the first is being handled is the same request.
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    let request = RunRequest {
        config,
        imu: args.imu.clone(),
        robot: args.robot.clone(),
        profile: args.profile.clone(),
        policy: args.policy.clone(),
        out: args.out.clone(),
        speed: args.speed,
        seed: args.seed,
        status: !args.quiet,
    };
    let summary = live::run(&request, &stop).map_err(|e| e.to_string())?;
    let _ = write_summary(
        out,
        &summary.dir,
        &summary.ended,
        &summary.totals,
        summary.sensor_s,
        summary.wall_s,
    );
    Ok(summary)
}

/// `contingency replay`.
pub fn replay(args: &ReplayArgs, out: &mut impl Write) -> Result<(), String> {
    let config = args
        .config
        .as_deref()
        .map(SessionConfig::load)
        .transpose()?;
    let request = ReplayRequest {
        source: args.source.clone(),
        config,
        profile: args.profile.clone(),
        policy: args.policy.clone(),
        seed: args.seed,
        out: args.out.clone(),
    };
    let s = replay::replay(&request)?;
    let ended = SessionInfo::load(&s.dir).map_or_else(|_| "replayed".into(), |i| i.ended);
    write_summary(out, &s.dir, &ended, &s.totals, s.sensor_s, s.wall_s).map_err(|e| e.to_string())
}

/// The summary table at the end of a run or replay, with the per-segment rows.
fn write_summary(
    out: &mut impl Write,
    dir: &Path,
    ended: &str,
    totals: &Totals,
    sensor_s: f64,
    wall_s: f64,
) -> io::Result<()> {
    writeln!(out, "session {}: {ended}", dir.display())?;
    writeln!(
        out,
        "  {:.1} s of sensor time in {:.1} s ({:.0}× real time); {} samples, {} movements, {} kicks",
        sensor_s,
        wall_s,
        sensor_s / wall_s.max(1e-9),
        totals.samples,
        totals.movements,
        totals.kicks
    )?;
    writeln!(
        out,
        "  IMU: {} corrupt frames, {} missing records, {} reconnects; {} samples dropped by the ring",
        totals.corrupt, totals.gaps, totals.reconnects, totals.ring_dropped
    )?;
    let segments = std::fs::read_to_string(dir.join("segments.csv")).unwrap_or_default();
    writeln!(
        out,
        "  {:>3} {:>8} {:>6} {:>5} {:>5} {:>8} {:>8} {:>6}",
        "seg", "level", "θ", "hits", "succ", "avg", "reward", "next"
    )?;
    for line in segments.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() < 12 {
            continue;
        }
        let level = |s: &str| {
            s.parse::<usize>()
                .ok()
                .and_then(|l| crate::adaptation::agent::LEVEL_NAMES.get(l).copied())
                .unwrap_or("-")
        };
        let num = |s: &str| s.parse::<f64>().unwrap_or(0.0);
        writeln!(
            out,
            "  {:>3} {:>8} {:>6.2} {:>5} {:>5} {:>8.2} {:>8.2} {:>6}",
            f[0],
            level(f[3]),
            num(f[4]),
            f[5],
            f[6],
            num(f[7]),
            num(f[8]),
            f[10]
        )?;
    }
    writeln!(out, "record: {}", dir.display())?;
    out.flush()
}
