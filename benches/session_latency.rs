//! End-to-end reward latency over ptys: from the write of the threshold-crossing sample frame
//! into the access point's pty (stamped as the write begins) to the first byte of the robot's
//! `angleInterpolation` Call read on the robot's side, through the whole live session
//! (driver reader thread, the ring, the processing thread woken by the same bytes, whose gate
//! fires and writes the armed kick's Call, qi over the robot's pty). Measured in the same run and over the same
//! bytes, its peers, each with its robot side read by a thread of its own as the fake NAO
//! reads the program's: a bare pty-to-pty relay thread in Rust (the floor), the same relay in C
//! (`benches/peers/relay.c`, compiled here with the system's C compiler), and the whole job as
//! a lab would write it in Python (`benches/peers/lab_loop.py`: the access point's handshake,
//! `struct` parsing, CRC-32C with the `crc32c` package, installed into `target/peers/py`). A
//! peer that cannot run is skipped with a message. Prints p50, p99 and max of each, then one
//! JSON line.
//!
//! `cargo bench --bench session_latency`, with
//! - KICKS=N: steady kicks (20 resting ticks before each), default 1000;
//! - LATENCY_STILL_KICKS=N (default 60) kicks after LATENCY_STILL_TICKS=N resting ticks 2 ms
//!   apart (default 140: 1.1 s of sensor time, the legs counted as still, the crossing the first
//!   frame above the wake floor), measured after the steady ones, also alternating with the
//!   Python peer;
//! - LATENCY_LOAD=N: N busy processes of the bench's own (its binary again, spinning) run
//!   beside the whole measurement, the program's and the Python peer's kicks alike;
//! - RT_PRIORITY=1-99|off: what the session's reward threads ask for (default the program's);
//! - LATENCY_TAIL=1 for the slowest kicks; LATENCY_DASHBOARD=1 to measure the session a second
//!   time in the same run, serving its dashboard with a client reading the event stream;
//! - LATENCY_SHIMMER=0 to leave out the same kicks through the Shimmer driver (`shimmer:`, one
//!   fake Shimmer3 on the rewarded leg, its packets with CRC as the driver asks), measured
//!   after the access point's in the same run.
//!
//! The last line is JSON: `{"kicks", "load", "realtime", "p50_us", "p99_us", "max_us",
//! "missed", "first_after_still_missed",
//! "first_after_still_p50_us", "first_after_still_p99_us", "program_cpu_percent",
//! "floor_p99_us", "c_relay_p99_us", "python_peer_p50_us", "python_peer_p99_us",
//! "python_peer_first_after_still_p99_us", "python_peer_cpu_percent", "dashboard_p50_us",
//! "dashboard_p99_us", "shimmer_p50_us", "shimmer_p99_us", "shimmer_max_us", "shimmer_missed",
//! "shimmer_first_after_still_p99_us"}` (a skipped peer's figures null; `realtime` is the scheduling the
//! reader thread had, read from /proc: "SCHED_FIFO N" or "normal").

#[path = "common/latency.rs"]
mod latency;
#[path = "../tests/support/pip.rs"]
mod pip;
#[path = "../tests/support/procstat.rs"]
mod procstat;
#[path = "common/sse.rs"]
mod sse;

use latency::{Endpoint, SESSION_THREADS, percentiles, pty, spawn_fake_nao, spawn_session};

use contingency_protocol::imu::ApMode;
use contingency_protocol::imu::{MAX_FRAME_LEN, Repr, SampleRepr, SampleStatus};
use contingency_protocol::qi::{HEADER_LEN, Header};
use hw_sim::ap_device::ApDevice;
use serialport::{SerialPort, TTYPort};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

/// Why a peer of the bench was skipped: said in the bench's output, the rest measured.
#[derive(Debug)]
struct Skipped(String);

impl Skipped {
    fn because(why: String) -> Skipped {
        Skipped(why)
    }

    fn of(e: impl std::fmt::Display) -> Skipped {
        Skipped(e.to_string())
    }
}

impl std::fmt::Display for Skipped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

const SENSORS: [u16; 4] = [1201, 1202, 1203, 1204];
const TICK_US: u64 = 7_812;

fn frame(sensor_id: u16, counter: u32, lift: f32) -> Vec<u8> {
    let repr = Repr::Sample(SampleRepr {
        sensor_id,
        status: SampleStatus::empty(),
        counter,
        timestamp_us: 1_767_225_600_000_000 + u64::from(counter) * TICK_US,
        accel: [0.0, 0.0, contingency_model::STANDARD_GRAVITY + lift],
        gyro: [0.2, 0.0, 0.0],
        mag: [21.0, -4.5, 40.0],
        temperature_cdeg: 3300,
        latency_us: 30_000,
    });
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = repr.emit(&mut buf).expect("a valid sample");
    buf[..n].to_vec()
}

/// Which device the bench plays on the IMU's pty.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wire {
    /// The access point: four sensors, the first rewarded (`serial:`).
    AccessPoint,
    /// One Shimmer3 on the rewarded leg (`shimmer:`), at 128 Hz with the wide-range
    /// accelerometer and the gyroscope, CRC mode as the driver asks.
    Shimmer,
}

/// A fake Shimmer3's side: the firmware's answers, and packets through its calibration.
struct ShimmerSide {
    device: contingency_protocol::shimmer::Device,
    layout: contingency_protocol::shimmer::Layout,
    triads: contingency_protocol::shimmer::Triads,
}

impl ShimmerSide {
    fn new() -> ShimmerSide {
        let config =
            hw_sim::shimmer::default_config(contingency_protocol::shimmer::MagChip::Ahtr, 0);
        let layout = config.layout();
        let triads = contingency_protocol::shimmer::Triads::new(&layout, |s| config.block(s))
            .expect("the firmware's default calibration");
        ShimmerSide {
            device: contingency_protocol::shimmer::Device::new(config),
            layout,
            triads,
        }
    }

    /// The packet of tick `counter`: at rest, or `lift` m/s² above gravity.
    fn packet(&self, counter: u32, lift: f32) -> Vec<u8> {
        let accel = [
            0.0,
            0.0,
            f64::from(contingency_model::STANDARD_GRAVITY + lift),
        ];
        let mut row = vec![0i32; self.layout.channels().len()];
        for t in self.triads.all() {
            let physical = if t.sensor == contingency_protocol::shimmer::Sensor::Gyro {
                [0.2f64.to_degrees(), 0.0, 0.0]
            } else {
                accel
            };
            for (axis, &at) in t.at.iter().enumerate() {
                row[at] = t.calibration.raw(physical)[axis].round() as i32;
            }
        }
        let mut out = Vec::new();
        let ts = counter.wrapping_mul(u32::from(self.device.config.divider)) & 0xFF_FFFF;
        self.device.packet(&self.layout, ts, &row, &mut out);
        out
    }
}

/// The IMU's side as the bench plays it: the handshake answered by the simulator's device
/// (the access point's, or a Shimmer's), then samples written by this thread.
struct Feed {
    master: TTYPort,
    counter: u32,
    shimmer: Option<ShimmerSide>,
}

impl Feed {
    /// Answers the handshake of whoever opened the other side, until it started streaming.
    fn handshake(master: TTYPort, wire: Wire) -> Feed {
        match wire {
            Wire::AccessPoint => Feed::ap_handshake(master),
            Wire::Shimmer => Feed::shimmer_handshake(master),
        }
    }

    /// The Shimmer's handshake: every command answered as the firmware does, through the
    /// driver's first connection (it checks the device, and closes) and its second.
    fn shimmer_handshake(mut master: TTYPort) -> Feed {
        let _ = master.set_timeout(Duration::from_millis(5));
        let mut side = ShimmerSide::new();
        let mut buf = [0u8; 1024];
        while !side.device.sensing() {
            let mut answers = Vec::new();
            match master.read(&mut buf) {
                Ok(n) => drop(side.device.feed(&buf[..n], &mut answers)),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                // The driver closed its first connection: the next is a new one.
                Err(_) => {
                    side.device.reconnect();
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
            if !answers.is_empty() {
                master.write_all(&answers).expect("handshake answers");
            }
        }
        let _ = master.set_timeout(Duration::from_millis(500));
        Feed {
            master,
            counter: 0,
            shimmer: Some(side),
        }
    }

    /// The access point's handshake.
    fn ap_handshake(master: TTYPort) -> Feed {
        let mut feed = Feed {
            master,
            counter: 0,
            shimmer: None,
        };
        let _ = feed.master.set_timeout(Duration::from_millis(5));
        let mut ap = ApDevice::new(&SENSORS, 0, 1);
        let mut buf = [0u8; 1024];
        while ap.mode() != ApMode::Streaming {
            if let Ok(n) = feed.master.read(&mut buf) {
                ap.receive(&buf[..n]);
            }
            let answers = ap.take_output();
            feed.master.write_all(&answers).expect("handshake answers");
        }
        // A burst of resting ticks may wait for a reader held up for a moment (a busy CPU):
        // it must not time out meanwhile.
        let _ = feed.master.set_timeout(Duration::from_millis(500));
        feed
    }

    /// The rewarded sensor's sample of this tick, `lift` m/s² above gravity.
    fn rewarded(&self, lift: f32) -> Vec<u8> {
        match &self.shimmer {
            Some(side) => side.packet(self.counter, lift),
            None => frame(SENSORS[0], self.counter, lift),
        }
    }

    /// One record tick: a resting sample of each sensor (of all but the rewarded one's if
    /// `skip_first`, which then carries the crossing).
    fn tick(&mut self, skip_first: bool) {
        let mut bytes = Vec::new();
        if !skip_first {
            bytes.extend(self.rewarded(0.0));
        }
        if self.shimmer.is_none() {
            for id in &SENSORS[1..] {
                bytes.extend(frame(*id, self.counter, 0.0));
            }
        }
        if let Err(e) = self.master.write_all(&bytes) {
            std::thread::sleep(Duration::from_secs(2));
            panic!("samples: {e} (the reader has stopped reading)");
        }
        self.counter += 1;
    }

    /// `ticks` resting ticks 2 ms apart.
    fn rest(&mut self, ticks: usize) {
        for _ in 0..ticks {
            self.tick(false);
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// One kick: the `resting` ticks, `arm()`, a crossing frame, and the time until `answered`
    /// (given the ns since `base` the frame was written) says the robot's side heard it
    /// (`None`: it never did); then the movement ends.
    fn kick(
        &mut self,
        resting: Resting,
        base: Instant,
        arm: impl FnOnce(),
        answered: impl FnOnce(u64) -> Option<Duration>,
    ) -> Option<Duration> {
        match resting {
            Resting::Burst(ticks) => (0..ticks).for_each(|_| self.tick(false)),
            Resting::Paced(ticks) => self.rest(ticks),
        }
        std::thread::sleep(Duration::from_millis(3));
        arm();
        let crossing = self.rewarded(50.0);
        // Stamped before the write: a bench thread preempted on its way out of the write
        // (the woken program's threads, a load) would stamp after the answer.
        let written = base.elapsed().as_nanos() as u64;
        self.master.write_all(&crossing).expect("crossing frame");
        let latency = answered(written);
        self.tick(true);
        // The movement ends, the 12 ms kick ends and its end reaches the gate.
        for _ in 0..20 {
            self.tick(false);
        }
        std::thread::sleep(Duration::from_millis(20));
        latency
    }
}

/// The resting ticks before a kick.
#[derive(Debug, Clone, Copy)]
enum Resting {
    /// Written at once (the bench's stream is faster than real time).
    Burst(usize),
    /// 2 ms apart: a stream the reader follows, as it follows a device's.
    Paced(usize),
}

/// Before a steady kick: 156 ms of sensor time at once, the legs still moving for the session.
const STEADY: Resting = Resting::Burst(20);

/// A number from the environment, or `default`.
fn env_number(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Resting ticks before each kick after stillness: LATENCY_STILL_TICKS, default 140 (1.1 s
/// of sensor time, 0.28 s of the bench's), paced so that the reader follows them as it would a
/// device's (a burst of them would fill the terminal's buffer): the session has counted the
/// legs as still, and the crossing frame is the first above the wake floor, the slow way
/// (docs/session.md).
fn still_ticks() -> usize {
    env_number("LATENCY_STILL_TICKS", 140)
}

/// The environment variable that makes the bench's binary a busy process of LATENCY_LOAD.
const BUSY_CHILD: &str = "LATENCY_BUSY_CHILD";

/// LATENCY_LOAD=N busy processes beside the measurement (the bench's own binary, spinning),
/// killed when dropped.
struct Load(Vec<Child>);

impl Load {
    fn start(n: usize) -> Load {
        let exe = std::env::current_exe().expect("the bench's binary");
        let spawn = |_| {
            Command::new(&exe)
                .env(BUSY_CHILD, "1")
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .spawn()
                .expect("a busy process")
        };
        Load((0..n).map(spawn).collect())
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        for child in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// A busy process of LATENCY_LOAD: all the CPU it is given, until killed.
fn busy() -> ! {
    let mut x = 1u64;
    loop {
        x = std::hint::black_box(x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1));
    }
}

/// A relay's latency: a frame written into pty `a`, the first of its bytes read back from pty
/// `b`, `kicks` times.
fn relayed(kicks: usize, a: &mut TTYPort, b: TTYPort) -> Vec<Duration> {
    let base = Instant::now();
    let b = Endpoint::spawn(b, base);
    let bytes = frame(1201, 0, 50.0);
    let mut out = Vec::with_capacity(kicks);
    for _ in 0..kicks {
        b.arm(bytes.len());
        let t0 = base.elapsed().as_nanos() as u64;
        a.write_all(&bytes).expect("write");
        let t1 = b.wait(Duration::from_secs(1)).expect("relayed bytes");
        out.push(Duration::from_nanos(t1.saturating_sub(t0)));
        std::thread::sleep(Duration::from_millis(2));
    }
    out
}

/// The floor: a Rust thread reading one pty and writing another.
fn floor(kicks: usize) -> Vec<Duration> {
    let (mut a_master, a_path) = pty();
    let (b_master, b_path) = pty();
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    let relay = std::thread::spawn(move || {
        let open = |path: &str| {
            serialport::new(path, 115_200)
                .timeout(Duration::from_millis(50))
                .open_native()
                .expect("relay pty")
        };
        let (mut from, mut to) = (open(&a_path), open(&b_path));
        let mut buf = [0u8; 4096];
        while !s.load(Ordering::SeqCst) {
            if let Ok(n) = from.read(&mut buf)
                && n > 0
            {
                let _ = to.write_all(&buf[..n]);
            }
        }
    });
    std::thread::sleep(Duration::from_millis(200));
    let out = relayed(kicks, &mut a_master, b_master);
    stop.store(true, Ordering::SeqCst);
    let _ = relay.join();
    out
}

/// Where the peers are built and installed.
fn peers_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("target/peers")
}

fn source(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("benches/peers")
        .join(name)
}

/// A peer process, killed when dropped.
struct Peer(Child);

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The C relay over the same bytes, or why it cannot run.
fn c_relay(kicks: usize) -> Result<Vec<Duration>, Skipped> {
    let dir = peers_dir();
    std::fs::create_dir_all(&dir).map_err(Skipped::of)?;
    let binary = dir.join("relay");
    let built = Command::new("cc")
        .args(["-O2", "-o"])
        .arg(&binary)
        .arg(source("relay.c"))
        .status()
        .map_err(|e| Skipped::because(format!("no C compiler (cc): {e}")))?;
    if !built.success() {
        return Err(Skipped::because(
            "cc failed on benches/peers/relay.c".into(),
        ));
    }
    let (mut a_master, a_path) = pty();
    let (b_master, b_path) = pty();
    let child = Command::new(&binary)
        .args([&a_path, &b_path])
        .spawn()
        .map_err(Skipped::of)?;
    let _relay = Peer(child);
    std::thread::sleep(Duration::from_millis(200));
    Ok(relayed(kicks, &mut a_master, b_master))
}

/// `crc32c` from PyPI in `target/peers/py` (once), for the Python peer.
fn python_packages() -> Result<PathBuf, Skipped> {
    let target = peers_dir().join("py");
    if target.join("crc32c").exists() {
        return Ok(target);
    }
    pip::install(&target, "crc32c", "crc32c")
        .map_err(|e| Skipped::because(format!("{e} (no network to PyPI?)")))?;
    Ok(target)
}

/// The Python peer, streaming from its own access point and writing to its own robot pty.
struct PythonPeer {
    feed: Feed,
    robot: Endpoint,
    call_len: usize,
    process: Peer,
}

impl PythonPeer {
    /// Starts the peer with the program's Call bytes, or says why it cannot run.
    fn start(call: &[u8], base: Instant) -> Result<PythonPeer, Skipped> {
        let packages = python_packages()?;
        let call_file = peers_dir().join("call.bin");
        std::fs::write(&call_file, call).map_err(Skipped::of)?;
        let (imu_master, imu_path) = pty();
        let (robot, robot_path) = pty();
        let mut child = Command::new("python3")
            .arg(source("lab_loop.py"))
            .args([&imu_path, &robot_path])
            .arg(&call_file)
            .args(["3.41", "1201"])
            .env("PYTHONPATH", &packages)
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| Skipped::because(format!("cannot run python3: {e}")))?;
        let streaming = child.stdout.take();
        let process = Peer(child);
        let mut feed = Feed::handshake(imu_master, Wire::AccessPoint);
        let mut said = String::new();
        if let Some(out) = streaming {
            let _ = std::io::BufRead::read_line(&mut std::io::BufReader::new(out), &mut said);
        }
        if said.trim() != "streaming" {
            return Err(Skipped::because(
                "the Python peer did not start streaming".into(),
            ));
        }
        feed.rest(200);
        Ok(PythonPeer {
            feed,
            robot: Endpoint::spawn(robot, base),
            call_len: call.len(),
            process,
        })
    }

    /// The CPU seconds the peer's process has used.
    fn cpu_s(&self) -> f64 {
        procstat::cpu_s(self.process.0.id())
    }

    /// One kick through the peer, after `resting` ticks.
    fn kick(&mut self, resting: Resting, base: Instant) -> Option<Duration> {
        let (robot, call_len) = (&self.robot, self.call_len);
        self.feed.kick(
            resting,
            base,
            || robot.arm(call_len),
            |t0| {
                let t1 = robot.wait(Duration::from_millis(500))?;
                (t1 > t0).then(|| Duration::from_nanos(t1 - t0))
            },
        )
    }
}

/// The first whole qi message of `bytes` (the Call the program wrote).
fn first_message(bytes: &[u8]) -> Option<Vec<u8>> {
    let header = Header::new_checked(bytes.get(..HEADER_LEN)?).ok()?;
    let len = HEADER_LEN + header.size() as usize;
    bytes.get(..len).map(<[u8]>::to_vec)
}

/// p50, p99 and max of a peer, or its skip message.
fn peer_figures(name: &str, run: Result<Vec<Duration>, Skipped>) -> Option<(f64, f64)> {
    match run {
        Ok(d) if !d.is_empty() => {
            let (p50, p99, _) = percentiles(name, d);
            Some((p50.as_secs_f64() * 1e6, p99.as_secs_f64() * 1e6))
        }
        Ok(_) => {
            println!("{name}: no answer");
            None
        }
        Err(why) => {
            println!("{name}: skipped: {why}");
            None
        }
    }
}

/// One set of kicks: the program's latencies and, alternating with them (the same machine,
/// the same moment), the Python peer's, if it runs.
#[derive(Default)]
struct Set {
    program: Vec<Duration>,
    python: Vec<Duration>,
    missed: usize,
}

/// What one measurement found.
struct Kicks {
    steady: Set,
    /// Kicks after the legs were still (LATENCY_STILL_TICKS).
    still: Set,
    /// Why the Python peer did not run, if it did not.
    python_skipped: Option<Skipped>,
    /// The reward threads' scheduling, as /proc told it during the kicks.
    scheduling: String,
    /// The session's threads' CPU over the kicks, % of a core.
    program_cpu_percent: f64,
    /// The Python peer's CPU over the same kicks, % of a core.
    python_cpu_percent: Option<f64>,
}

/// CPU seconds of the session's threads in this process.
fn session_cpu_s() -> f64 {
    procstat::threads(std::process::id())
        .iter()
        .filter(|t| SESSION_THREADS.contains(&t.name.as_str()))
        .map(|t| t.user + t.system)
        .sum()
}

/// How the session's reader and processing threads are scheduled now ("SCHED_FIFO N",
/// "normal", or both if they differ).
fn scheduling() -> String {
    let mut seen: Vec<String> = procstat::threads(std::process::id())
        .iter()
        .filter(|t| matches!(t.name.as_str(), "imu-ap-reader" | "processing"))
        .map(|t| match t.policy {
            1 => format!("SCHED_FIFO {}", t.rt_priority),
            _ => "normal".to_owned(),
        })
        .collect();
    seen.dedup();
    seen.join(" / ")
}

/// `kicks` steady kicks, then LATENCY_STILL_KICKS after stillness, through the session on the
/// fake NAO, each alternating with the Python peer's; with `dashboard`, the session serves
/// its dashboard and a client reads its event stream.
fn measure(kicks: usize, base: Instant, dashboard: bool, wire: Wire) -> Kicks {
    let (nao_path, first_ns, seen_rx, copy) = spawn_fake_nao(base);
    let (imu_master, imu_path) = pty();
    let (announce, announced) = mpsc::channel();
    let (address, name) = match wire {
        Wire::AccessPoint => (format!("serial:{imu_path}"), "session-latency"),
        Wire::Shimmer => (format!("shimmer:{imu_path}"), "session-latency-shimmer"),
    };
    let (stop, session) = spawn_session(address, &nao_path, dashboard.then_some(announce), name);
    let mut feed = Feed::handshake(imu_master, wire);
    let _browser = dashboard.then(|| {
        let url = announced
            .recv_timeout(Duration::from_secs(10))
            .expect("the dashboard");
        sse::read_events(&url)
    });
    // Past the baseline, and the robot ready (it prepares while the baseline runs).
    feed.rest(1000);
    let program_kick = |feed: &mut Feed, resting: Resting| {
        let arm = || first_ns.store(0, Ordering::SeqCst);
        feed.kick(resting, base, arm, |t0| {
            let t1 = seen_rx.recv_timeout(Duration::from_millis(500)).ok()?;
            (t1 > t0).then(|| Duration::from_nanos(t1 - t0))
        })
    };
    // The first kick's Call, for the Python peer.
    *copy.lock().unwrap() = Some(Vec::new());
    let first = program_kick(&mut feed, STEADY);
    let call = copy.lock().unwrap().take().and_then(|b| first_message(&b));
    let mut python = match call {
        Some(_) if wire == Wire::Shimmer => Err(Skipped::because(
            "the Python peer speaks the access point's protocol".into(),
        )),
        Some(call) => PythonPeer::start(&call, base),
        None => Err(Skipped::because("no Call was captured".into())),
    };
    let alternate =
        |feed: &mut Feed, python: &mut Result<PythonPeer, Skipped>, set: &mut Set, n, resting| {
            for _ in 0..n {
                match program_kick(feed, resting) {
                    Some(latency) => set.program.push(latency),
                    None => set.missed += 1,
                }
                if let Ok(peer) = python {
                    set.python.extend(peer.kick(resting, base));
                }
            }
        };
    let (t0, cpu0) = (Instant::now(), session_cpu_s());
    let python0 = python.as_ref().map(PythonPeer::cpu_s).ok();
    let mut steady = Set {
        program: first.into_iter().collect(),
        missed: usize::from(first.is_none()),
        ..Set::default()
    };
    alternate(
        &mut feed,
        &mut python,
        &mut steady,
        kicks.saturating_sub(1),
        STEADY,
    );
    let mut still = Set::default();
    let still_kicks = env_number("LATENCY_STILL_KICKS", 60);
    alternate(
        &mut feed,
        &mut python,
        &mut still,
        still_kicks,
        Resting::Paced(still_ticks()),
    );
    let wall = t0.elapsed().as_secs_f64();
    let percent = |cpu: f64| cpu / wall * 100.0;
    let kicks = Kicks {
        steady,
        still,
        scheduling: scheduling(),
        program_cpu_percent: percent(session_cpu_s() - cpu0),
        python_cpu_percent: python0
            .and_then(|c0| Some(percent(python.as_ref().ok()?.cpu_s() - c0))),
        python_skipped: python.err(),
    };
    stop.store(true, Ordering::SeqCst);
    let _ = session.join();
    kicks
}

/// p50, p99 and max of a set's kicks through the program, and the Python peer's p50 and p99
/// (`None`: skipped, or no answer).
struct Figures {
    program: Option<(Duration, Duration, Duration)>,
    python: Option<(f64, f64)>,
    /// Kicks whose Call the program's robot side never heard.
    missed: usize,
}

/// The figures of one set, printed under `name`.
fn figures(name: &str, set: Set, skipped: &Option<Skipped>) -> Figures {
    let missed = set.missed;
    println!("{name}: missed kicks: {missed}");
    let program = (!set.program.is_empty())
        .then(|| percentiles(&format!("session, {name}: crossing -> Call"), set.program));
    let python = match skipped {
        Some(why) => Err(Skipped::because(why.to_string())),
        None => Ok(set.python),
    };
    let python = peer_figures(&format!("Python peer, {name}, alternating"), python);
    Figures {
        program,
        python,
        missed,
    }
}

fn main() {
    if std::env::var_os(BUSY_CHILD).is_some() {
        busy();
    }
    let kicks = latency::kicks();
    contingency::logging::init_logging();
    let load = env_number("LATENCY_LOAD", 0);
    let _load = Load::start(load);
    let base = Instant::now();

    let measured = measure(kicks, base, false, Wire::AccessPoint);
    let skipped = &measured.python_skipped;
    let steady = figures("steady", measured.steady, skipped);
    let still = figures("first after stillness", measured.still, skipped);
    let (p50, p99, max) = steady.program.expect("no kick reached the robot");
    // In the same run, when LATENCY_DASHBOARD=1: the session again, serving its dashboard
    // with a client reading the event stream.
    let with_dashboard = std::env::var("LATENCY_DASHBOARD")
        .is_ok_and(|v| v == "1")
        .then(|| {
            let again = measure(kicks, base, true, Wire::AccessPoint);
            figures("with the dashboard and a client", again.steady, &None).program
        })
        .flatten();
    // In the same run, unless LATENCY_SHIMMER=0: the session again, on one Shimmer3.
    let shimmer = std::env::var("LATENCY_SHIMMER")
        .map_or(true, |v| v != "0")
        .then(|| {
            let again = measure(kicks, base, false, Wire::Shimmer);
            let steady = figures("on a Shimmer3", again.steady, &again.python_skipped);
            let still = figures(
                "on a Shimmer3, first after stillness",
                again.still,
                &again.python_skipped,
            );
            (steady, still)
        });
    let (_, floor_p99, _) = percentiles("floor: pty -> thread -> pty relay", floor(kicks));
    let c = peer_figures("C relay: pty -> process -> pty", c_relay(kicks));
    println!(
        "load: {load} busy processes; reward threads: {}; CPU: session {:.2} %, Python peer {}",
        measured.scheduling,
        measured.program_cpu_percent,
        measured
            .python_cpu_percent
            .map_or("-".into(), |c| format!("{c:.2} %")),
    );
    println!(
        "p99 ratio session/floor: {:.2}",
        p99.as_secs_f64() / floor_p99.as_secs_f64()
    );
    if let Some((_, py99)) = steady.python {
        println!(
            "p99 ratio session/python peer: {:.2}",
            p99.as_secs_f64() * 1e6 / py99
        );
    }
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    let line = serde_json::json!({
        "kicks": kicks,
        "load": load,
        "realtime": measured.scheduling,
        "p50_us": us(p50),
        "p99_us": us(p99),
        "max_us": us(max),
        "missed": steady.missed,
        "first_after_still_missed": still.missed,
        "first_after_still_p50_us": still.program.map(|(p50, _, _)| us(p50)),
        "first_after_still_p99_us": still.program.map(|(_, p99, _)| us(p99)),
        "still_ticks": still_ticks(),
        "program_cpu_percent": measured.program_cpu_percent,
        "floor_p99_us": us(floor_p99),
        "c_relay_p99_us": c.map(|(_, p)| p),
        "python_peer_p50_us": steady.python.map(|(p, _)| p),
        "python_peer_p99_us": steady.python.map(|(_, p)| p),
        "python_peer_first_after_still_p99_us": still.python.map(|(_, p)| p),
        "python_peer_cpu_percent": measured.python_cpu_percent,
        "dashboard_p50_us": with_dashboard.map(|(p50, _, _)| us(p50)),
        "dashboard_p99_us": with_dashboard.map(|(_, p99, _)| us(p99)),
        "shimmer_p50_us": shimmer.as_ref().and_then(|(s, _)| s.program).map(|(p50, _, _)| us(p50)),
        "shimmer_p99_us": shimmer.as_ref().and_then(|(s, _)| s.program).map(|(_, p99, _)| us(p99)),
        "shimmer_max_us": shimmer.as_ref().and_then(|(s, _)| s.program).map(|(_, _, m)| us(m)),
        "shimmer_missed": shimmer.as_ref().map(|(s, _)| s.missed),
        "shimmer_first_after_still_p99_us": shimmer.as_ref().and_then(|(_, s)| s.program).map(|(_, p99, _)| us(p99)),
    });
    println!("{line}");
}
