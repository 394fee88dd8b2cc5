//! A live session's threads.
//!
//! ```text
//! IMU reader thread ──ring (SPSC)──► processing thread (this one) ──rings──► robot thread
//!   (driver, capture)                 core: phases, pipeline, record, writes the kick's Call
//! ```
//!
//! The reader pushes every sample into a wait-free ring; the processing thread, woken by the
//! same arriving bytes ([`contingency_drivers::wake`]) or by the reader, runs the [`SessionCore`](crate::session::core::SessionCore),
//! and when the gate fires it writes the armed kick's Call itself, without waiting
//! ([`robot`]). Nothing on that path takes a lock or allocates; the record's waits on the
//! disk run on a thread of their own ([`crate::session::syncer`]). A session runs in four steps:
//! open the access point, start the robot (a kick its limits forbid fails here, before the
//! baseline), process until the protocol ends or a stop is asked for, shut down.

pub mod control;
mod devices;
mod keys;
mod robot;
pub mod status;
mod stillness;

pub use control::SOCKET as CONTROL_SOCKET;
pub use devices::{DEFAULT_SIM_SPEED, LiveDevices};

use super::config::SessionConfig;
use super::core::SessionCore;
use super::info::Totals;
use super::kicks::RobotPort;
use super::phases::Phase;
use super::record::FIRST_CAPTURE;
use super::record::{RecordError, unix_us};
use super::setup::{
    Devices, Session, SessionPlan, SessionSummary, SetupError, Streams, Unfinished,
};
use crate::dashboard::feed::{Item, MAX_SENSORS, SensorStat, Tap};
use crate::dashboard::server::{Controls, Dashboard};
use crate::markers::{Clock, MarkerOutlet, MarkerTap};
use crate::pipeline::{ImuSample, SampleConsumer, sample_ring};
use crate::session::control::Command;
use contingency_drivers::imu_ap::{AccessPointDriver, ApConfig, ApEvent, SampleSink, StartError};
use contingency_drivers::nao::NaoError;
use contingency_drivers::transport::{Address, AddressError};
use contingency_drivers::wake::Wake;
use control::{ControlSocket, Request};
use robot::RobotSide;
use status::{RobotState, StatusLine};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};
use stillness::{Stillness, WakeFloor};

/// How long the access point may take to stream after the program opens it.
const IMU_START: Duration = Duration::from_secs(10);
/// The processing thread wakes at least this often (for Ctrl-C and the status line).
const IDLE_WAKE: Duration = Duration::from_millis(50);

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
    /// Begin even if the robot is not ready by the baseline (recorded in `session.toml`; a
    /// kick the robot's limits forbid, or an address that is none, still fails the run).
    pub without_robot: bool,
    /// Go on with the session in this directory, which stopped without ending (its own
    /// config, profile, policy and seed; `config`, `profile`, `policy`, `out` and `seed`
    /// are not used).
    pub resume: Option<PathBuf>,
    /// Serve the live dashboard here (`run --dashboard`).
    pub dashboard: Option<DashboardAt>,
    /// Publish the decisions as LSL markers on the stream of this name (`run --markers`).
    pub markers: Option<String>,
}

/// Where the dashboard listens.
#[derive(Debug, Clone)]
pub struct DashboardAt {
    /// The address (port 0: any free one).
    pub addr: std::net::SocketAddr,
    /// A non-loopback address is allowed.
    pub allow_remote: bool,
    /// Also hand the address with its token here (a program running the session in its own
    /// process, such as the latency bench, cannot read it from standard output).
    pub announce: Option<mpsc::Sender<String>>,
}

/// Opens the dashboard, if asked for, and prints its address (with the token) on standard
/// output: the one line the experimenter needs to open it.
pub fn open_dashboard(
    at: Option<&DashboardAt>,
    controls: Option<Controls>,
) -> Result<Option<(Dashboard, Tap)>, crate::dashboard::server::DashboardError> {
    let Some(at) = at else {
        return Ok(None);
    };
    if !at.addr.ip().is_loopback() && at.allow_remote {
        eprintln!(
            "warning: the dashboard listens on {}: anyone on the network who has its address with the token sees the session",
            at.addr
        );
    }
    let (tap, feed) = crate::dashboard::feed::feed(1 << 13);
    let dashboard = crate::dashboard::server::start(at.addr, at.allow_remote, feed, controls)?;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "dashboard: {}", dashboard.url);
    let _ = out.flush();
    if let Some(announce) = &at.announce {
        let _ = announce.send(dashboard.url.clone());
    }
    Ok(Some((dashboard, tap)))
}

/// Opens the LSL marker stream `name`, if asked for, on the clock `imu`'s samples give.
fn open_markers(
    name: Option<&str>,
    imu: &str,
) -> Result<Option<(MarkerTap, MarkerOutlet)>, RunError> {
    let Some(name) = name else {
        return Ok(None);
    };
    let clock = match imu.parse() {
        Ok(Address::Lsl(_)) => Clock::Lsl,
        _ => Clock::Sensor,
    };
    crate::markers::open(name, clock)
        .map(Some)
        .map_err(|source| RunError::Markers {
            name: name.to_owned(),
            source,
        })
}

/// A new session, or one that goes on.
enum Start {
    New(Box<SessionPlan>),
    Resume(Box<Unfinished>),
}

impl Start {
    fn plan(&self) -> &SessionPlan {
        match self {
            Start::New(plan) => plan,
            Start::Resume(unfinished) => &unfinished.plan,
        }
    }

    /// The capture this run records, in the session directory.
    fn capture(&self) -> String {
        match self {
            Start::New(_) => FIRST_CAPTURE.to_owned(),
            Start::Resume(unfinished) => unfinished.next_capture(),
        }
    }

    /// The sensors processed: those streaming now, or those a resumed session recorded.
    fn streams(&self, sensors: Vec<u16>, rate_hz: f32) -> Result<Streams, SetupError> {
        match self {
            Start::New(plan) => {
                Streams::choose(sensors, plan.config.detector.target_sensor, rate_hz)
            }
            Start::Resume(unfinished) => {
                let streams = unfinished.streams();
                Streams::choose(sensors, streams.target, rate_hz)?;
                Ok(streams)
            }
        }
    }

    fn begin(self, dir: &Path, streams: Streams, devices: Devices) -> Result<Session, SetupError> {
        match self {
            Start::New(plan) => plan.begin(dir, streams, devices),
            Start::Resume(unfinished) => unfinished.resume(dir),
        }
    }
}

/// Why a session could not run (or its record could not be kept).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A setting, profile, policy or the record.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// The record's directory could not be made.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A speed factor outside (0, 1000].
    #[error("--speed {0} is not from 0 to 1000")]
    Speed(f64),
    /// The simulator could not start.
    #[error("cannot start the simulator's devices: {0}")]
    Simulator(#[source] std::io::Error),
    /// A thread of the session could not be started.
    #[error("cannot start a session thread: {0}")]
    Thread(#[source] std::io::Error),
    /// The dashboard could not start.
    #[error(transparent)]
    Dashboard(#[from] crate::dashboard::server::DashboardError),
    /// The control socket could not be opened.
    #[error("cannot open the control socket in {dir}: {source}")]
    Control {
        /// The session directory.
        dir: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A build without the simulator, and a device not named.
    #[error(
        "this contingency is built without the simulator: name the devices with --imu and --robot"
    )]
    NoSimulator,
    /// The access point's address is not one.
    #[error(transparent)]
    ImuAddress(#[from] AddressError),
    /// The access-point driver could not start.
    #[error(transparent)]
    ImuStart(#[from] StartError),
    /// The LSL marker stream could not be opened.
    #[error("cannot open the LSL marker stream {name:?}: {source}")]
    Markers {
        /// Its name.
        name: String,
        /// Why.
        source: contingency_lsl::LslError,
    },
    /// The LSL streams named could not be read.
    #[error("cannot read the LSL streams {address}: {source}")]
    Lsl {
        /// Their address.
        address: String,
        /// Why.
        source: std::io::Error,
    },
    /// The access point did not stream in time.
    #[error("the IMU access point at {address} did not start streaming: {reason}")]
    ImuSilent {
        /// Its address.
        address: String,
        /// The last thing it said, or that it said nothing.
        reason: String,
    },
    /// The robot is not ready, or cannot kick as configured (refused before any motion).
    #[error("the robot at {address} is not ready for the session: {source}")]
    Robot {
        /// Its address.
        address: String,
        /// Why.
        source: Box<NaoError>,
    },
}

/// Events from the device threads to the processing thread (rare: allocation is fine).
pub(crate) enum DeviceEvent {
    Imu(ApEvent),
    RobotReady,
    RobotDown(String),
    RobotStalled(String),
    RobotRested,
}

/// Runs a session until its protocol ends or `stop` is set.
pub fn run(request: &RunRequest, stop: &AtomicBool) -> Result<SessionSummary, RunError> {
    let start = match &request.resume {
        Some(dir) => Start::Resume(Box::new(Unfinished::find(dir)?)),
        None => Start::New(Box::new(SessionPlan::new(
            request.config.clone(),
            request.profile.as_deref(),
            request.policy.as_deref(),
            request.seed,
        )?)),
    };
    let plan = start.plan();
    let devices = LiveDevices::open(
        request.imu.as_deref(),
        request.robot.as_deref(),
        request.speed,
        &plan.profile,
        plan.seed,
    )?;
    let (dir, made_here) = match &request.resume {
        Some(dir) => (dir.clone(), false),
        None => {
            let dir = request
                .out
                .clone()
                .unwrap_or_else(|| default_dir(&plan.profile.infant));
            let made_here = !dir.exists();
            crate::files::create_private_dir(&dir).map_err(RecordError::at(&dir))?;
            (dir, made_here)
        }
    };
    tracing::info!(imu = %devices.imu, robot = %devices.robot, dir = %dir.display(), "session starting");
    let capture = start.capture();
    let outcome = run_on(request, start, &devices, &dir, stop);
    drop(devices);
    if outcome.is_err() && request.resume.is_none() && !dir.join("session.toml").exists() {
        discard_unstarted(&dir, &capture, made_here);
    }
    outcome
}

/// A session that never began (no access point, a robot that is not ready) leaves no record
/// behind: its directory holds at most an empty capture, removed, and the directory too if
/// the session made it (a user's empty `--out` stays).
fn discard_unstarted(dir: &Path, capture: &str, made_here: bool) {
    let _ = std::fs::remove_file(dir.join(capture));
    if made_here {
        let _ = std::fs::remove_dir(dir);
    }
}

/// The session proper, once the record's directory and the devices are known.
fn run_on(
    request: &RunRequest,
    start: Start,
    devices: &LiveDevices,
    dir: &Path,
    stop: &AtomicBool,
) -> Result<SessionSummary, RunError> {
    let plan = start.plan().clone();
    let plan = &plan;
    let started = Instant::now();
    let (control_tx, controls) = mpsc::channel();
    let processing = Arc::new(Wake::new().map_err(RunError::Thread)?);
    let controls_of = Controls {
        requests: control_tx.clone(),
        processing: processing.clone(),
    };
    let dashboard = open_dashboard(request.dashboard.as_ref(), Some(controls_of))?;
    let markers = open_markers(request.markers.as_deref(), &devices.imu)?;
    // Two channels, so that waiting for the access point loses none of the robot's events.
    let (imu_tx, imu_events) = mpsc::channel::<DeviceEvent>();
    let (robot_tx, robot_events) = mpsc::channel::<DeviceEvent>();
    let r = &plan.config.robot;
    let ready_within = Duration::try_from_secs_f64(r.ready_within_s).unwrap_or(Duration::ZERO);
    let mut robot = RobotSide::spawn(
        &devices.robot,
        r.kick.clone(),
        ready_within,
        devices.speed,
        robot_tx,
        Arc::clone(&processing),
    )
    .map_err(RunError::Thread)?;
    let capture = dir.join(start.capture());
    let floor = WakeFloor::for_detector(plan.config.detector.floor_mps2);
    let mut imu = ImuSide::open(
        &devices.imu,
        &capture,
        imu_tx,
        Arc::clone(&processing),
        floor,
    )?;
    let sensors = imu.wait_streaming(&imu_events, stop)?;
    let mut described = devices.described();
    match robot.preflight() {
        Ok(()) => {}
        Err(e) if request.without_robot && !e.is_permanent() => {
            described.robot = format!("{} (started without it: {e})", described.robot);
        }
        Err(source) => {
            return Err(RunError::Robot {
                address: devices.robot.clone(),
                source: Box::new(source),
            });
        }
    }
    let streams = start.streams(sensors, imu.rate_hz)?;
    let mut session = start.begin(dir, streams, described)?;
    session.core.sync_capture(&capture, imu.driver.captured())?;
    let detail = serde_json::json!({"address": devices.imu, "sensors": session.info.sensors});
    let _markers = markers.map(|(tap, outlet)| {
        session.core.set_markers(tap);
        outlet
    });
    session.core.event("imu_streaming", detail);
    let _dashboard = dashboard.map(|(server, tap)| {
        session.core.set_tap(tap);
        server
    });
    let waker = Arc::clone(&processing);
    let keys = keys::listen(request.status, control_tx.clone(), processing.clone());
    let _socket =
        ControlSocket::open(dir, control_tx, processing).map_err(|source| RunError::Control {
            dir: dir.to_owned(),
            source,
        })?;
    let events = [imu_events, robot_events];
    let mut live = Live {
        imu: &mut imu,
        robot: &mut robot,
        events: &events,
        controls: &controls,
        processing: &waker,
        robot_state: RobotState::Connecting,
        links: Links::new(),
    };
    let status = StatusLine::new(request.status, keys.is_some());
    let ended = live.process(&mut session.core, status, stop);
    drop(keys);
    live.let_kick_end(&mut session.core, plan, devices.speed);
    drop(robot);
    close(session, imu, &events, ended, started)
}

/// Closes the session: the device events that came last recorded, the totals counted,
/// `session.toml` written.
fn close(
    mut session: Session,
    imu: ImuSide,
    events: &[mpsc::Receiver<DeviceEvent>],
    ended: String,
    started: Instant,
) -> Result<SessionSummary, RunError> {
    let ring_dropped = imu.samples.dropped();
    let imu_totals = imu.driver.totals();
    drop(imu);
    let mut robot_state = RobotState::Connecting;
    for event in events.iter().flat_map(mpsc::Receiver::try_iter) {
        note_event(&mut session.core, event, &mut robot_state);
    }
    let status = session.core.status();
    let totals = Totals {
        samples: session.core.samples(),
        movements: status.movements,
        kicks: session.core.kicks_ordered(),
        ring_dropped,
        corrupt: imu_totals.corrupt,
        gaps: imu_totals.sensors.iter().map(|t| t.gaps).sum(),
        gaps_bridged: session.core.gaps().bridged,
        gaps_closing: session.core.gaps().closing,
        reconnects: imu_totals.reconnects,
    };
    Ok(session.close(ended, totals, started.elapsed().as_secs_f64())?)
}

/// The processing thread's view of the devices while the session runs.
struct Live<'a> {
    imu: &'a mut ImuSide,
    robot: &'a mut RobotSide,
    events: &'a [mpsc::Receiver<DeviceEvent>],
    controls: &'a mpsc::Receiver<Request>,
    /// Where the processing thread waits.
    processing: &'a Wake,
    robot_state: RobotState,
    /// What the dashboard was last told of the links.
    links: Links,
}

/// The links as the dashboard was last told of them.
struct Links {
    at: Instant,
    frames: [u64; MAX_SENSORS],
    robot: Option<(RobotState, bool)>,
}

impl Links {
    fn new() -> Links {
        Links {
            at: Instant::now(),
            frames: [0; MAX_SENSORS],
            robot: None,
        }
    }

    /// Tells the dashboard of the robot's state when it changed, and of the sensors' links
    /// once a second (outside the sample path: the totals are a snapshot of the reader's
    /// counters).
    fn publish(&mut self, core: &mut SessionCore, imu: &ImuSide, robot: RobotState) {
        if !core.has_tap() {
            return;
        }
        let now = (robot, core.kick_in_flight());
        if self.robot != Some(now) {
            self.robot = Some(now);
            core.publish(Item::Robot {
                state: robot,
                kicking: now.1,
            });
        }
        let elapsed = self.at.elapsed().as_secs_f64();
        if elapsed < 1.0 {
            return;
        }
        self.at = Instant::now();
        let totals = imu.driver.totals();
        let mut stats = [SensorStat::default(); MAX_SENSORS];
        let n = totals.sensors.len().min(MAX_SENSORS);
        for (i, t) in totals.sensors.iter().take(n).enumerate() {
            let sent = (t.frames + t.gaps).max(1);
            stats[i] = SensorStat {
                id: t.id,
                rate_hz: t.frames.saturating_sub(self.frames[i]) as f64 / elapsed,
                gaps: t.gaps,
                loss_share: t.gaps as f64 / sent as f64,
                battery_pct: t.battery_pct,
                rssi_dbm: t.rssi_dbm,
            };
            self.frames[i] = t.frames;
        }
        core.publish(Item::Sensors { n, stats });
    }
}

impl Live<'_> {
    /// Processes samples and device events until the protocol ends, a record write fails or
    /// `stop` is set; returns how it ended.
    fn process(
        &mut self,
        core: &mut SessionCore,
        mut status: StatusLine,
        stop: &AtomicBool,
    ) -> String {
        let ended = loop {
            while let Some(sample) = self.imu.samples.pop() {
                core.on_sample(&sample, &mut self.robot.port);
            }
            core.sync_if_pending();
            for event in self.events.iter().flat_map(mpsc::Receiver::try_iter) {
                note_event(core, event, &mut self.robot_state);
            }
            self.links.publish(core, self.imu, self.robot_state);
            let end_requested = self.controls.try_iter().any(|r| self.act(core, r));
            if end_requested {
                break "interrupted".to_owned();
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
            status.show(&core.status(), self.robot_state);
            let samples = &self.imu.samples;
            self.processing.wait(IDLE_WAKE, || !samples.is_empty());
        };
        status.clear();
        tracing::info!(%ended, "session ending");
        ended
    }

    /// Carries out the experimenter's request and answers it; whether it ends the session.
    fn act(&mut self, core: &mut SessionCore, request: Request) -> bool {
        let command = request.command.clone();
        if let Err(refused) = core.control(&command) {
            request.answer(Err(refused.to_string()));
            return false;
        }
        tracing::info!(%command, "experimenter");
        match command {
            Command::Rest => self.robot.rest(),
            Command::Resume => self.robot.wake(),
            _ => {}
        }
        let s = core.status();
        let done = format!(
            "{} at {:.1} s of sensor time, {}",
            command.event(),
            s.elapsed_s,
            s.phase.name()
        );
        request.answer(Ok(done));
        command == Command::End
    }

    /// Lets a kick in flight end (it is the infant's reward) before the robot rests.
    fn let_kick_end(&mut self, core: &mut SessionCore, plan: &SessionPlan, speed: f64) {
        let kick_s = f64::from(plan.config.robot.kick.duration_s());
        let deadline =
            Instant::now() + Duration::from_secs_f64(kick_s / speed) + Duration::from_secs(4);
        while core.kick_in_flight() && Instant::now() < deadline {
            while let Some(end) = self.robot.port.take_end(u64::MAX) {
                core.take_late_end(end);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// The access point's side: the driver's reader thread and the ring it fills.
struct ImuSide {
    address: String,
    driver: AccessPointDriver,
    samples: SampleConsumer,
    rate_hz: f32,
}

/// The reader thread's end of the sample ring. The processing thread waits on the link's
/// descriptor as well, so arriving bytes wake it together with the reader
/// ([`contingency_drivers::wake`]); the reader still wakes it once per read that delivered
/// samples (not once per sample), a system call only if it went back to sleep first. Waking
/// it only for samples that could cross a threshold would save a third of the session's CPU,
/// but a thread woken from a long sleep answers slowly: the measured p99 latency tripled
/// (BENCHMARKS.md).
struct ToRing {
    producer: crate::pipeline::SampleProducer,
    processing: Arc<Wake>,
    /// Whether the legs are still: then only a read with a sample beyond the wake floor
    /// wakes the processing thread ([`stillness`]).
    stillness: Stillness,
    moving: bool,
}

impl SampleSink for ToRing {
    fn sample(&mut self, sample: &contingency_protocol::imu::SampleRepr) {
        let sample = ImuSample::from(sample);
        self.moving |= self.stillness.note(&sample);
        self.producer.push(sample);
    }

    fn end_of_read(&mut self) {
        self.stillness.tell(&self.processing);
        if std::mem::take(&mut self.moving) || !self.processing.quiet() {
            self.processing.wake();
        }
    }

    fn unhurried(&self) -> bool {
        self.processing.quiet()
    }

    fn streaming_on(&mut self, ready: std::os::fd::BorrowedFd<'_>) {
        if let Err(e) = self.processing.watch(ready) {
            tracing::warn!(%e, "the processing thread waits for the reader alone");
        }
    }
}

impl ImuSide {
    /// Starts the driver on `address`, recording into `capture`; its connection events go
    /// to `events`.
    fn open(
        address: &str,
        capture: &Path,
        events: mpsc::Sender<DeviceEvent>,
        processing: Arc<Wake>,
        floor: WakeFloor,
    ) -> Result<ImuSide, RunError> {
        let (producer, samples) = sample_ring(1 << 14);
        let address: Address = address.parse()?;
        let mut config = ApConfig {
            capture: Some(capture.to_owned()),
            ..ApConfig::default()
        };
        let mut rate_hz = f32::from(config.rate.hz());
        if let Address::Lsl(source) = &address {
            let nominal = contingency_drivers::lsl::ap::configure(source, IMU_START, &mut config)
                .map_err(|source| RunError::Lsl {
                address: address.to_string(),
                source,
            })?;
            rate_hz = nominal as f32;
        }
        let sink = ToRing {
            producer,
            processing,
            stillness: Stillness::new(floor),
            moving: false,
        };
        let name = address.to_string();
        let driver = AccessPointDriver::start(address, config, sink, move |e| {
            let _ = events.send(DeviceEvent::Imu(e));
        })?;
        Ok(ImuSide {
            address: name,
            driver,
            samples,
            rate_hz,
        })
    }

    /// Waits for the access point's first `Streaming` and returns its sensors.
    fn wait_streaming(
        &self,
        events: &mpsc::Receiver<DeviceEvent>,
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
        Err(RunError::ImuSilent {
            address: self.address.clone(),
            reason: last,
        })
    }
}

/// Records a device event and logs it.
fn note_event(core: &mut SessionCore, event: DeviceEvent, robot: &mut RobotState) {
    let (name, detail) = match event {
        DeviceEvent::Imu(ApEvent::Streaming {
            sensors, reopened, ..
        }) => {
            tracing::info!(?sensors, reopened, "IMU streaming");
            let detail = serde_json::json!({"sensors": sensors, "reopened": reopened});
            ("imu_streaming", detail)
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
            let detail = serde_json::json!({"reason": reason.to_string()});
            ("imu_retrying", detail)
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
        DeviceEvent::RobotRested => {
            *robot = RobotState::Resting;
            tracing::info!("robot resting");
            ("robot_rested", serde_json::json!({}))
        }
        DeviceEvent::RobotStalled(reason) => {
            *robot = RobotState::Stalled;
            tracing::warn!(%reason, "robot stalled");
            ("robot_stalled", serde_json::json!({"reason": reason}))
        }
    };
    core.event(name, detail);
}

/// A new directory name under `sessions/`: UTC date and time and the infant's id.
pub fn default_dir(infant: &str) -> PathBuf {
    let safe = crate::files::safe_name(infant);
    PathBuf::from("sessions").join(format!("{}-{safe}", utc_stamp(unix_us() / 1_000_000)))
}

/// `YYYYMMDD-HHMMSS` of a Unix time (UTC).
fn utc_stamp(unix_s: u64) -> String {
    let c = crate::civil::Civil::of_unix_s(unix_s);
    format!(
        "{:04}{:02}{:02}-{:02}{:02}{:02}",
        c.year, c.month, c.day, c.hour, c.minute, c.second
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
