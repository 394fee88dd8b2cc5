//! A live session's threads.
//!
//! ```text
//! IMU reader thread ──ring (SPSC)──► processing thread (this one) ──ring──► robot thread
//!   (driver, capture)                 core: phases, pipeline, record  ◄──ring── kick ends
//! ```
//!
//! The reader pushes every sample into a wait-free ring and wakes the processing thread; the
//! processing thread runs the [`SessionCore`], and a reward goes into a second ring to the
//! robot thread, which sends the kick and reports its end back through a third. Nothing on
//! that path takes a lock. With no `--imu` or `--robot`, the built-in simulator's devices
//! (a fake access point worn by a simulated infant, a fake NAO) run in this process on ptys,
//! opened through the same drivers.

use super::config::SessionConfig;
use super::core::{KickEnd, KickOrder, KickWall, Phase, RobotPort, SessionCore, Status};
use super::record::{self, SessionRecord, unix_us};
use super::{SessionInfo, Totals, adaptive_policy, load_profile, program, starting_table};
use crate::adaptation::agent::LEVEL_NAMES;
use crate::pipeline::{ImuSample, sample_ring};
use contingency_drivers::imu_ap::{AccessPointDriver, ApConfig, ApEvent, SampleSink};
use contingency_drivers::nao::{ArmedKick, NaoError, Timeouts};
use contingency_drivers::supervisor::RobotLink;
use contingency_model::engagement::EngagementModel;
use hw_sim::devices::ImuSetup;
use hw_sim::world::SimWorld;
use std::io::{self, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The simulated world's speed when everything is simulated: the full 12.3-minute session in
/// about a minute.
pub const DEFAULT_SIM_SPEED: f64 = 12.0;
/// How long the access point may take to stream after the program opens it.
const IMU_START: Duration = Duration::from_secs(10);
/// How long the robot may take to be ready before the session starts without it.
const ROBOT_START: Duration = Duration::from_secs(10);

/// What `contingency run` was asked for.
#[derive(Debug, Clone)]
pub struct RunRequest {
    /// The protocol's settings.
    pub config: SessionConfig,
    /// The access point (`serial:PATH`), or `None` for the simulator's.
    pub imu: Option<String>,
    /// The robot (`tcp://HOST:PORT` or `serial:PATH`), or `None` for the simulator's.
    pub robot: Option<String>,
    /// The infant's profile; the built-in U05 if `None`.
    pub profile: Option<PathBuf>,
    /// The starting Q-table; trained from the profile if `None`.
    pub policy: Option<PathBuf>,
    /// The record's directory; a new one under `sessions/` if `None`.
    pub out: Option<PathBuf>,
    /// Speed of the simulated world; [`DEFAULT_SIM_SPEED`] when all is simulated, else 1.
    pub speed: Option<f64>,
    /// Seed of the agent's exploration and the simulated world.
    pub seed: u64,
    /// Show the live status line.
    pub status: bool,
}

/// Why a session could not run (or its record could not be kept).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A setting, profile or policy is unusable.
    #[error("{0}")]
    Setup(String),
    /// The record could not be written.
    #[error("session record {path}: {source}")]
    Record {
        /// The file or directory.
        path: PathBuf,
        /// What the system said.
        source: io::Error,
    },
    /// The simulator could not start.
    #[error("cannot start the simulator's devices: {0}")]
    Simulator(io::Error),
    /// The access point did not stream.
    #[error("the IMU access point at {address} did not start streaming: {reason}")]
    Imu {
        /// Its address.
        address: String,
        /// What happened.
        reason: String,
    },
}

/// How a session went, for the summary table.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// The record's directory.
    pub dir: PathBuf,
    /// How it ended.
    pub ended: String,
    /// Counts.
    pub totals: Totals,
    /// Sensor time covered, s.
    pub sensor_s: f64,
    /// Wall time taken, s.
    pub wall_s: f64,
}

/// The robot thread's side of the rings.
struct LiveRobot {
    /// Kicks the robot thread armed on the prepared robot, newest last.
    armed: rtrb::Consumer<ArmedKick>,
    fired: rtrb::Producer<Fired>,
    ends: rtrb::Consumer<KickEnd>,
    thread: std::thread::Thread,
}

/// A kick ordered by the processing thread: sent already if a kick was armed.
struct Fired {
    order: KickOrder,
    /// The armed kick that was sent, and whether the write failed.
    sent: Option<(ArmedKick, Result<(), NaoError>)>,
    sent_unix_us: u64,
    latency_us: u64,
}

impl RobotPort for LiveRobot {
    /// Sends the armed kick's Call from this thread at once (one write, nothing allocated),
    /// so the robot hears of the reward without waiting for the robot thread to wake; the
    /// robot thread then waits for the motion's end. Without an armed kick (the robot is
    /// reconnecting) the robot thread tries the whole kick itself.
    fn kick(&mut self, order: KickOrder) {
        let mut armed = None;
        // The newest: an older one belongs to a connection that has since been replaced.
        while let Ok(kick) = self.armed.pop() {
            armed = Some(kick);
        }
        let sent = armed.map(|mut kick| {
            let result = kick.send();
            (kick, result)
        });
        let fired = Fired {
            order,
            sent,
            sent_unix_us: unix_us(),
            latency_us: order.ordered.elapsed().as_micros() as u64,
        };
        // Sixteen kicks cannot be outstanding: the gate allows one at a time.
        let _ = self.fired.push(fired);
        self.thread.unpark();
    }

    fn take_end(&mut self, _before_us: u64) -> Option<KickEnd> {
        self.ends.pop().ok()
    }
}

/// The reader thread's end of the sample ring: the processing thread is woken once per read
/// that delivered samples (not once per sample). Waking it only for samples that could cross
/// a threshold would save a third of the session's CPU, but a thread woken from a long sleep
/// answers slowly: the measured p99 latency tripled (BENCHMARKS.md).
struct ToRing {
    producer: crate::pipeline::SampleProducer,
    processing: std::thread::Thread,
}

impl SampleSink for ToRing {
    fn sample(&mut self, sample: &contingency_protocol::imu::SampleRepr) {
        self.producer.push(ImuSample::from(sample));
    }

    fn end_of_read(&mut self) {
        self.processing.unpark();
    }
}

/// The processing thread wakes at least this often (for Ctrl-C and the status line).
const IDLE_WAKE: Duration = Duration::from_millis(50);

/// Events from the device threads to the processing thread (rare: allocation is fine).
enum DeviceEvent {
    Imu(ApEvent),
    RobotReady,
    RobotDown(String),
}

fn record_err(path: &Path) -> impl FnOnce(io::Error) -> RunError + '_ {
    move |source| RunError::Record {
        path: path.to_owned(),
        source,
    }
}

/// A new directory name under `sessions/`: UTC date and time and the infant's id.
pub fn default_dir(infant: &str) -> PathBuf {
    let safe: String = infant
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    PathBuf::from("sessions").join(format!("{}-{safe}", utc_stamp(unix_us() / 1_000_000)))
}

/// `YYYYMMDD-HHMMSS` of a Unix time (UTC, proleptic Gregorian calendar).
fn utc_stamp(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let secs = unix_s % 86_400;
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}-{:02}{:02}{:02}",
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    )
}

/// Runs a session until its protocol ends or `stop` is set.
pub fn run(request: &RunRequest, stop: &AtomicBool) -> Result<RunSummary, RunError> {
    let config = request.config.clone();
    config.check().map_err(RunError::Setup)?;
    let profile = load_profile(request.profile.as_deref()).map_err(RunError::Setup)?;
    let (table, policy_source) = starting_table(&profile, request.policy.as_deref(), request.seed)
        .map_err(RunError::Setup)?;
    let simulated = request.imu.is_none() || request.robot.is_none();
    let speed = request
        .speed
        .unwrap_or(if request.imu.is_none() && request.robot.is_none() {
            DEFAULT_SIM_SPEED
        } else {
            1.0
        });
    if !(speed.is_finite() && speed > 0.0 && speed <= 1000.0) {
        return Err(RunError::Setup(format!(
            "--speed {speed} is not from 0 to 1000"
        )));
    }
    let dir = request
        .out
        .clone()
        .unwrap_or_else(|| default_dir(&profile.infant));
    record::create_dir(&dir).map_err(record_err(&dir))?;
    let policy_path = dir.join("policy.csv");
    record::write_file(
        &policy_path,
        &crate::train_tool::qtable_csv(&crate::train_tool::report(
            &table,
            &profile.thresholds.values,
        )),
    )
    .map_err(record_err(&policy_path))?;

    // The simulated world, in a private directory of its own.
    let world = if simulated {
        let sim_dir = std::env::temp_dir().join(format!(
            "contingency-sim-{}-{}",
            std::process::id(),
            unix_us()
        ));
        let setup = ImuSetup::new(vec![1201, 1202, 1203, 1204], speed, request.seed)
            .worn_by(profile.clone(), EngagementModel::Learning);
        match SimWorld::start(&sim_dir, setup) {
            Ok(world) => Some(world),
            Err(e) => {
                discard_unstarted(&dir);
                return Err(RunError::Simulator(e));
            }
        }
    } else {
        None
    };
    let sim_address = |device: &str| {
        world
            .as_ref()
            .map(|w| format!("serial:{}", w.dir().join(device).display()))
            .unwrap_or_default()
    };
    let imu = request.imu.clone().unwrap_or_else(|| sim_address("imu0"));
    let robot = request.robot.clone().unwrap_or_else(|| sim_address("nao0"));
    tracing::info!(%imu, %robot, dir = %dir.display(), "session starting");

    let outcome = run_devices(
        request,
        &config,
        &profile,
        table,
        &policy_source,
        &dir,
        &imu,
        &robot,
        speed,
        simulated,
        stop,
    );
    if let Some(w) = world {
        let sim_dir = w.dir().to_owned();
        drop(w);
        let _ = std::fs::remove_dir_all(sim_dir);
    }
    if outcome.is_err() && !dir.join("session.toml").exists() {
        discard_unstarted(&dir);
    }
    outcome
}

/// A session that never began (no access point, say) leaves no record behind: its directory
/// was made for it and holds only the starting policy and an empty capture.
fn discard_unstarted(dir: &Path) {
    let _ = std::fs::remove_file(dir.join("policy.csv"));
    let _ = std::fs::remove_file(dir.join("imu.pcapng"));
    let _ = std::fs::remove_dir(dir);
}

/// The session proper, once the record's directory and the devices' addresses are known.
#[allow(
    clippy::too_many_arguments,
    reason = "one call site, each argument named there"
)]
fn run_devices(
    request: &RunRequest,
    config: &SessionConfig,
    profile: &crate::adaptation::profile::Profile,
    table: crate::adaptation::agent::QTable,
    policy_source: &str,
    dir: &Path,
    imu: &str,
    robot: &str,
    speed: f64,
    simulated: bool,
    stop: &AtomicBool,
) -> Result<RunSummary, RunError> {
    let started = Instant::now();
    let started_unix_us = unix_us();
    let (events_tx, events_rx) = mpsc::channel::<DeviceEvent>();

    // The IMU reader thread: samples into the ring, the processing thread woken.
    let (producer, mut consumer) = sample_ring(1 << 14);
    let processing = std::thread::current();
    let address = imu.parse().map_err(|e| RunError::Imu {
        address: imu.to_owned(),
        reason: format!("{e}"),
    })?;
    let imu_events = events_tx.clone();
    let ap_config = ApConfig {
        capture: Some(dir.join("imu.pcapng")),
        ..ApConfig::default()
    };
    let rate_hz = f32::from(ap_config.rate.hz());
    let driver = AccessPointDriver::start(
        address,
        ap_config,
        ToRing {
            producer,
            processing,
        },
        move |e| {
            let _ = imu_events.send(DeviceEvent::Imu(e));
        },
    )
    .map_err(|e| RunError::Imu {
        address: imu.to_owned(),
        reason: e.to_string(),
    })?;
    let sensors = wait_streaming(&events_rx, imu, stop)?;
    let target = match config.detector.target_sensor {
        0 => sensors[0],
        id if sensors.contains(&id) => id,
        id => {
            return Err(RunError::Setup(format!(
                "detector.target_sensor {id} is not streaming (sensors: {sensors:?})"
            )));
        }
    };

    // The robot thread.
    let (armed_tx, armed_rx) = rtrb::RingBuffer::<ArmedKick>::new(4);
    let (fired_tx, fired_rx) = rtrb::RingBuffer::<Fired>::new(16);
    let (ends_tx, ends_rx) = rtrb::RingBuffer::<KickEnd>::new(16);
    let robot_stop = Arc::new(AtomicBool::new(false));
    let robot_thread = {
        let (address, kick, stop, events) = (
            robot.to_owned(),
            config.robot.kick.clone(),
            Arc::clone(&robot_stop),
            events_tx.clone(),
        );
        std::thread::Builder::new()
            .name("robot".into())
            .spawn(move || {
                let rings = RobotRings {
                    armed: armed_tx,
                    fired: fired_rx,
                    ends: ends_tx,
                };
                robot_loop(&address, kick, rings, &stop, &events);
            })
            .map_err(RunError::Simulator)?
    };
    let mut robot_port = LiveRobot {
        armed: armed_rx,
        fired: fired_tx,
        ends: ends_rx,
        thread: robot_thread.thread().clone(),
    };

    let mut info = SessionInfo {
        program: program(),
        infant: profile.infant.clone(),
        seed: request.seed,
        speed,
        started_unix_us,
        ended: "running".into(),
        imu: if simulated && request.imu.is_none() {
            "simulated".into()
        } else {
            imu.to_owned()
        },
        robot: if simulated && request.robot.is_none() {
            "simulated".into()
        } else {
            robot.to_owned()
        },
        simulated,
        sensors: sensors.clone(),
        target_sensor: target,
        rate_hz,
        policy: policy_source.to_owned(),
        totals: Totals::default(),
        config: config.clone(),
        profile: profile.clone(),
    };
    let info_path = dir.join("session.toml");
    record::write_file(&info_path, &info.to_toml()).map_err(record_err(&info_path))?;
    let record = SessionRecord::create(dir, profile.thresholds.values).map_err(record_err(dir))?;
    let policy = adaptive_policy(profile, table, config, request.seed);
    let mut core = SessionCore::new(
        config.clone(),
        &sensors,
        target,
        rate_hz,
        profile.gamma(),
        policy,
        record,
    );
    let _ = core.record().event(
        0,
        "imu_streaming",
        serde_json::json!({"address": imu, "sensors": sensors}),
    );

    // The processing loop.
    let mut status = StatusLine::new(request.status);
    let mut robot_state = RobotState::Connecting;
    let mut samples = 0u64;
    let ended = loop {
        while let Some(sample) = consumer.pop() {
            core.on_sample(&sample, &mut robot_port);
            samples += 1;
        }
        for event in events_rx.try_iter() {
            note_event(&mut core, event, &mut robot_state);
        }
        if let Some(e) = core.take_error() {
            break format!("record write failed: {e}");
        }
        if core.phase() == Phase::Done {
            break "completed".to_owned();
        }
        if stop.load(Ordering::SeqCst) {
            break "interrupted".to_owned();
        }
        status.show(&core.status(), robot_state);
        std::thread::park_timeout(IDLE_WAKE);
    };
    status.clear();
    tracing::info!(%ended, "session ending");

    // Let a kick in flight end (it is the infant's reward), then rest the robot.
    let deadline = Instant::now()
        + Duration::from_secs_f64(f64::from(config.robot.kick.duration_s()) / speed)
        + Duration::from_secs(4);
    while core.kick_in_flight() && Instant::now() < deadline {
        while let Some(end) = robot_port.take_end(u64::MAX) {
            core.take_late_end(&end);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    robot_stop.store(true, Ordering::SeqCst);
    robot_port.thread.unpark();
    let _ = robot_thread.join();
    let finished = core.finish();
    let imu_totals = driver.totals();
    drop(driver);
    for event in events_rx.try_iter() {
        note_event(&mut core, event, &mut robot_state);
    }
    let _ = core.record().sync();
    let s = core.status();
    info.ended = match &finished {
        Ok(()) => ended,
        Err(e) => format!("{ended}; record write failed: {e}"),
    };
    info.totals = Totals {
        samples,
        movements: s.movements,
        kicks: core.kicks_ordered(),
        ring_dropped: consumer.dropped(),
        corrupt: imu_totals.corrupt,
        gaps: imu_totals.sensors.iter().map(|t| t.gaps).sum(),
        reconnects: imu_totals.reconnects,
    };
    record::write_file(&info_path, &info.to_toml()).map_err(record_err(&info_path))?;
    finished.map_err(record_err(dir))?;
    Ok(RunSummary {
        dir: dir.to_owned(),
        ended: info.ended,
        totals: info.totals,
        sensor_s: s.elapsed_s,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// Waits for the access point's first `Streaming` and returns its sensors.
fn wait_streaming(
    events: &mpsc::Receiver<DeviceEvent>,
    imu: &str,
    stop: &AtomicBool,
) -> Result<Vec<u16>, RunError> {
    let deadline = Instant::now() + IMU_START;
    let mut last = "no answer".to_owned();
    while Instant::now() < deadline && !stop.load(Ordering::SeqCst) {
        match events.recv_timeout(Duration::from_millis(100)) {
            Ok(DeviceEvent::Imu(ApEvent::Streaming { sensors, .. })) if !sensors.is_empty() => {
                return Ok(sensors);
            }
            Ok(DeviceEvent::Imu(ApEvent::Lost { reason })) => last = reason.to_string(),
            Ok(DeviceEvent::Imu(ApEvent::Retrying { reason })) => last = reason.to_string(),
            _ => {}
        }
    }
    Err(RunError::Imu {
        address: imu.to_owned(),
        reason: last,
    })
}

/// The robot's connection, for the status line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RobotState {
    Connecting,
    Ready,
    Down,
}

fn note_event(core: &mut SessionCore, event: DeviceEvent, robot: &mut RobotState) {
    let at = core.last_us();
    let (name, detail) = match event {
        DeviceEvent::Imu(ApEvent::Streaming {
            sensors, reopened, ..
        }) => {
            tracing::info!(?sensors, reopened, "IMU streaming");
            (
                "imu_streaming",
                serde_json::json!({"sensors": sensors, "reopened": reopened}),
            )
        }
        DeviceEvent::Imu(ApEvent::Lost { reason }) => {
            tracing::warn!(%reason, "IMU access point lost");
            (
                "imu_lost",
                serde_json::json!({"reason": reason.to_string()}),
            )
        }
        DeviceEvent::Imu(ApEvent::Retrying { reason }) => {
            tracing::debug!(%reason, "IMU reopen failed");
            (
                "imu_retrying",
                serde_json::json!({"reason": reason.to_string()}),
            )
        }
        DeviceEvent::RobotReady => {
            *robot = RobotState::Ready;
            tracing::info!("robot ready");
            ("robot_ready", serde_json::json!({}))
        }
        DeviceEvent::RobotDown(reason) => {
            *robot = RobotState::Down;
            tracing::warn!(%reason, "robot link down");
            ("robot_down", serde_json::json!({"reason": reason}))
        }
    };
    let _ = core.record().event(at, name, detail);
}

/// The robot thread's ends of the rings.
struct RobotRings {
    armed: rtrb::Producer<ArmedKick>,
    fired: rtrb::Consumer<Fired>,
    ends: rtrb::Producer<KickEnd>,
}

/// The robot thread: keeps the link up and a kick armed for the processing thread, waits
/// for each kick's end and reports it.
fn robot_loop(
    address: &str,
    kick: contingency_drivers::nao::KickTrajectory,
    mut rings: RobotRings,
    stop: &AtomicBool,
    events: &mpsc::Sender<DeviceEvent>,
) {
    let mut link = RobotLink::new(address, kick, Timeouts::default());
    let mut ready = false;
    let report = |link: &RobotLink, why: Option<String>, ready: &mut bool| {
        if link.is_ready() != *ready {
            *ready = link.is_ready();
            let _ = events.send(if *ready {
                DeviceEvent::RobotReady
            } else {
                DeviceEvent::RobotDown(why.unwrap_or_default())
            });
        }
    };
    let first = link.wait_ready(ROBOT_START).err().map(|e| e.to_string());
    if let Some(why) = &first {
        let _ = events.send(DeviceEvent::RobotDown(why.clone()));
    }
    report(&link, first, &mut ready);
    // Whether the processing thread holds a kick armed on the current connection.
    let mut armed_out = false;
    while !stop.load(Ordering::SeqCst) {
        if link.is_ready() && !armed_out {
            match link.arm_kick() {
                Ok(kick) => armed_out = rings.armed.push(kick).is_ok(),
                Err(e) => report(&link, Some(e.to_string()), &mut ready),
            }
        }
        let Ok(fired) = rings.fired.pop() else {
            // Orders unpark this thread; the timeout paces reconnection attempts.
            if !link.is_ready() {
                armed_out = false;
                let why = link.ensure().err().map(|e| e.to_string());
                report(&link, why, &mut ready);
                std::thread::park_timeout(Duration::from_millis(50));
            } else {
                std::thread::park_timeout(Duration::from_millis(500));
            }
            continue;
        };
        let (result, sent_unix_us, latency_us) = match fired.sent {
            Some((kick, sent)) => {
                armed_out = false;
                let result = sent.and_then(|()| kick.wait());
                link.kick_ended(&result);
                (result, fired.sent_unix_us, fired.latency_us)
            }
            None => {
                let (at, latency) = (unix_us(), fired.order.ordered.elapsed());
                (link.reward_kick(), at, latency.as_micros() as u64)
            }
        };
        let why = result.as_ref().err().map(|e| e.to_string());
        let end = KickEnd {
            index: fired.order.index,
            wall: Some(KickWall {
                sent_unix_us,
                ended_unix_us: unix_us(),
                latency_us,
            }),
            result: why.clone().unwrap_or_else(|| "ok".into()),
        };
        if let Some(w) = &why {
            tracing::warn!(kick = fired.order.index, error = %w, "kick failed");
        }
        report(&link, why, &mut ready);
        let _ = rings.ends.push(end);
    }
    let _ = link.rest();
}

/// The status line on standard output: redrawn in place on a terminal, a line every 10 s
/// of wall time otherwise.
struct StatusLine {
    on: bool,
    tty: bool,
    last: Option<Instant>,
}

impl StatusLine {
    fn new(on: bool) -> StatusLine {
        StatusLine {
            on,
            tty: io::stdout().is_terminal(),
            last: None,
        }
    }

    fn show(&mut self, s: &Status, robot: RobotState) {
        let every = if self.tty {
            Duration::from_millis(200)
        } else {
            Duration::from_secs(10)
        };
        if !self.on || self.last.is_some_and(|l| l.elapsed() < every) {
            return;
        }
        self.last = Some(Instant::now());
        let line = format_status(s, robot);
        let mut out = io::stdout().lock();
        let _ = if self.tty {
            write!(out, "\r\x1b[2K{line}")
        } else {
            writeln!(out, "{line}")
        };
        let _ = out.flush();
    }

    fn clear(&mut self) {
        if self.on && self.tty {
            let _ = write!(io::stdout(), "\r\x1b[2K");
            let _ = io::stdout().flush();
        }
    }
}

fn format_status(s: &Status, robot: RobotState) -> String {
    let left = s
        .left_s
        .map_or(String::new(), |l| format!(" {l:5.1} s left"));
    let segment = s
        .segment
        .map_or(String::new(), |i| format!(" segment {}", i + 1));
    let level = s.level.map_or(String::new(), |(l, t)| {
        format!(
            " | {} θ {t:.2} m/s²",
            LEVEL_NAMES[l.min(LEVEL_NAMES.len() - 1)]
        )
    });
    let peak = s.last_peak.map_or("-".into(), |p| format!("{p:.2}"));
    let robot = match robot {
        RobotState::Connecting => "connecting",
        RobotState::Ready => "ready",
        RobotState::Down => "DOWN",
    };
    format!(
        "{:>7.1} s {}{segment}{left}{level} | movements {} rewards {} last peak {peak} | robot {robot}",
        s.elapsed_s,
        s.phase.name(),
        s.movements,
        s.rewards,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_utc_calendar_dates() {
        assert_eq!(utc_stamp(0), "19700101-000000");
        assert_eq!(utc_stamp(1_767_225_600 + 3661), "20260101-010101");
        assert_eq!(utc_stamp(951_782_400), "20000229-000000");
    }
}
