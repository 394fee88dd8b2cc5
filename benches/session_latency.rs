//! End-to-end reward latency over ptys: from the last byte of the threshold-crossing sample
//! frame written into the access point's pty to the first byte of the robot's
//! `angleInterpolation` Call read on the robot's side, through the whole live session
//! (driver reader thread, ring, session core, ring, robot thread, qi client). Measured in the
//! same run and over the same bytes, its peers: a bare pty-to-pty relay thread in Rust (the
//! floor), the same relay in C (`benches/peers/relay.c`, compiled here with the system's C
//! compiler), and the whole job as a lab would write it in Python (`benches/peers/
//! lab_loop.py`: the access point's handshake, `struct` parsing, CRC-32C with the `crc32c`
//! package, installed into `target/peers/py`). A peer that cannot run is skipped with a
//! message. Prints p50, p99 and max of each, then one JSON line.
//!
//! `cargo bench --bench session_latency` (KICKS=N to change the 1000 kicks;
//! LATENCY_STILL_TICKS=N for N resting ticks before each kick instead of 20; LATENCY_TAIL=1
//! for the slowest kicks;
//! LATENCY_DASHBOARD=1 to measure the session a second time in the same run, serving its
//! dashboard with a client reading the event stream); the last line is JSON: `{"kicks",
//! "dashboard_p50_us", "dashboard_p99_us", "p50_us", "p99_us", "max_us", "floor_p99_us", "c_relay_p99_us",
//! "python_peer_p50_us", "python_peer_p99_us"}` (a skipped peer's figures null).

#[path = "common/latency.rs"]
mod latency;
#[path = "../tests/support/pip.rs"]
mod pip;
#[path = "common/sse.rs"]
mod sse;

use latency::{percentiles, pty, spawn_fake_nao, spawn_session};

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

/// The access point's side as the bench plays it: the handshake answered by the simulator's
/// device, then sample frames written by this thread.
struct Feed {
    master: TTYPort,
    counter: u32,
}

impl Feed {
    /// Answers the handshake of whoever opened the other side, until it started streaming.
    fn handshake(master: TTYPort) -> Feed {
        let mut feed = Feed { master, counter: 0 };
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
        // Streaming writes may wait for a reader that lets records gather while the legs are
        // still (20 ms at most): a burst of resting ticks must not time out meanwhile.
        let _ = feed.master.set_timeout(Duration::from_millis(500));
        feed
    }

    /// One record tick: a resting frame of each sensor (of all but the rewarded one's if
    /// `skip_first`, which then carries the crossing).
    fn tick(&mut self, skip_first: bool) {
        let mut bytes = Vec::new();
        for (i, id) in SENSORS.iter().enumerate() {
            if !(skip_first && i == 0) {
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

    /// One kick: resting ticks, `arm()`, a crossing frame, and the time until `answered`
    /// (given the ns since `base` the frame was written) says the robot's side heard it
    /// (`None`: it never did); then the movement ends.
    fn kick(
        &mut self,
        base: Instant,
        arm: impl FnOnce(),
        answered: impl FnOnce(u64) -> Option<Duration>,
    ) -> Option<Duration> {
        for _ in 0..still_ticks() {
            self.tick(false);
        }
        std::thread::sleep(Duration::from_millis(3));
        arm();
        let crossing = frame(SENSORS[0], self.counter, 50.0);
        self.master.write_all(&crossing).expect("crossing frame");
        let latency = answered(base.elapsed().as_nanos() as u64);
        self.tick(true);
        // The movement ends, the 12 ms kick ends and its end reaches the gate.
        for _ in 0..20 {
            self.tick(false);
        }
        std::thread::sleep(Duration::from_millis(20));
        latency
    }
}

/// Resting ticks before each kick: LATENCY_STILL_TICKS, default 20 (156 ms of sensor time).
/// With 140 (1.1 s) the session has counted the legs as still before every kick, and the
/// crossing frame is the first above the wake floor: the slow way (docs/session.md).
fn still_ticks() -> usize {
    std::env::var("LATENCY_STILL_TICKS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20)
}

/// A relay's latency: a frame written into pty `a`, the first of its bytes read back from pty
/// `b`, `kicks` times.
fn relayed(kicks: usize, a: &mut TTYPort, b: &mut TTYPort) -> Vec<Duration> {
    let _ = b.set_timeout(Duration::from_secs(1));
    let bytes = frame(1201, 0, 50.0);
    let mut buf = [0u8; 4096];
    let mut out = Vec::with_capacity(kicks);
    for _ in 0..kicks {
        a.write_all(&bytes).expect("write");
        let t0 = Instant::now();
        let mut got = b.read(&mut buf).expect("relayed bytes");
        out.push(t0.elapsed());
        // Drain the rest of the frame.
        while got < bytes.len() {
            got += b.read(&mut buf).unwrap_or(0);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    out
}

/// The floor: a Rust thread reading one pty and writing another.
fn floor(kicks: usize) -> Vec<Duration> {
    let (mut a_master, a_path) = pty();
    let (mut b_master, b_path) = pty();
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
    let out = relayed(kicks, &mut a_master, &mut b_master);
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
    let (mut b_master, b_path) = pty();
    let child = Command::new(&binary)
        .args([&a_path, &b_path])
        .spawn()
        .map_err(Skipped::of)?;
    let _relay = Peer(child);
    std::thread::sleep(Duration::from_millis(200));
    Ok(relayed(kicks, &mut a_master, &mut b_master))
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
    robot: TTYPort,
    call_len: usize,
    _process: Peer,
}

impl PythonPeer {
    /// Starts the peer with the program's Call bytes, or says why it cannot run.
    fn start(call: &[u8]) -> Result<PythonPeer, Skipped> {
        let packages = python_packages()?;
        let call_file = peers_dir().join("call.bin");
        std::fs::write(&call_file, call).map_err(Skipped::of)?;
        let (imu_master, imu_path) = pty();
        let (mut robot, robot_path) = pty();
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
        let mut feed = Feed::handshake(imu_master);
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
        let _ = robot.set_timeout(Duration::from_millis(500));
        Ok(PythonPeer {
            feed,
            robot,
            call_len: call.len(),
            _process: process,
        })
    }

    /// One kick through the peer.
    fn kick(&mut self, base: Instant) -> Option<Duration> {
        let (robot, call_len) = (&mut self.robot, self.call_len);
        self.feed.kick(
            base,
            || {},
            |t0| {
                let mut buf = [0u8; 4096];
                let mut got = robot.read(&mut buf).ok()?;
                let t1 = base.elapsed().as_nanos() as u64;
                while got < call_len {
                    got += robot.read(&mut buf).unwrap_or(0).max(1);
                }
                Some(Duration::from_nanos(t1.saturating_sub(t0)))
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

/// Latencies of kicks through the program and, alternating with them (the same machine,
/// the same moment), through the Python peer, if it runs.
struct Kicks {
    program: Vec<Duration>,
    missed: usize,
    python: Result<Vec<Duration>, Skipped>,
}

/// `kicks` kicks through the session on the fake NAO, alternating with the Python peer's;
/// with `dashboard`, the session serves its dashboard and a client reads its event stream.
fn measure(kicks: usize, base: Instant, dashboard: bool) -> Kicks {
    let (nao_path, first_ns, seen_rx, copy) = spawn_fake_nao(base);
    let (imu_master, imu_path) = pty();
    let (announce, announced) = mpsc::channel();
    let (stop, session) = spawn_session(
        format!("serial:{imu_path}"),
        &nao_path,
        dashboard.then_some(announce),
        "session-latency",
    );
    let mut feed = Feed::handshake(imu_master);
    let _browser = dashboard.then(|| {
        let url = announced
            .recv_timeout(Duration::from_secs(10))
            .expect("the dashboard");
        sse::read_events(&url)
    });
    // Past the baseline, and the robot ready (it prepares while the baseline runs).
    feed.rest(1000);
    let program_kick = |feed: &mut Feed| {
        let arm = || first_ns.store(0, Ordering::SeqCst);
        feed.kick(base, arm, |t0| {
            let t1 = seen_rx.recv_timeout(Duration::from_millis(500)).ok()?;
            (t1 > t0).then(|| Duration::from_nanos(t1 - t0))
        })
    };
    // The first kick's Call, for the Python peer.
    *copy.lock().unwrap() = Some(Vec::new());
    let first = program_kick(&mut feed);
    let call = copy.lock().unwrap().take().and_then(|b| first_message(&b));
    let mut python = match call {
        Some(call) => PythonPeer::start(&call),
        None => Err(Skipped::because("no Call was captured".into())),
    };
    let mut out = Kicks {
        program: first.into_iter().collect(),
        missed: usize::from(first.is_none()),
        python: Ok(Vec::with_capacity(kicks)),
    };
    for _ in 1..kicks {
        match program_kick(&mut feed) {
            Some(latency) => out.program.push(latency),
            None => out.missed += 1,
        }
        if let (Ok(peer), Ok(latencies)) = (&mut python, &mut out.python) {
            latencies.extend(peer.kick(base));
        }
    }
    if let Err(why) = python {
        out.python = Err(why);
    }
    stop.store(true, Ordering::SeqCst);
    let _ = session.join();
    out
}

fn main() {
    let kicks = latency::kicks();
    contingency::logging::init_logging();
    let base = Instant::now();

    let measured = measure(kicks, base, false);
    println!("missed kicks: {}", measured.missed);
    let (p50, p99, max) = percentiles("session: crossing frame -> robot Call", measured.program);
    // In the same run, when LATENCY_DASHBOARD=1: the session again, serving its dashboard
    // with a client reading the event stream.
    let with_dashboard = std::env::var("LATENCY_DASHBOARD")
        .is_ok_and(|v| v == "1")
        .then(|| {
            let again = measure(kicks, base, true);
            println!("missed kicks with the dashboard: {}", again.missed);
            let name = "session with the dashboard and a client: crossing frame -> robot Call";
            percentiles(name, again.program)
        });
    let python = peer_figures("Python peer: the whole job, alternating", measured.python);
    let (_, floor_p99, _) = percentiles("floor: pty -> thread -> pty relay", floor(kicks));
    let c = peer_figures("C relay: pty -> process -> pty", c_relay(kicks));
    println!(
        "p99 ratio session/floor: {:.2}",
        p99.as_secs_f64() / floor_p99.as_secs_f64()
    );
    if let Some((_, py99)) = python {
        println!(
            "p99 ratio session/python peer: {:.2}",
            p99.as_secs_f64() * 1e6 / py99
        );
    }
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    let line = serde_json::json!({
        "kicks": kicks,
        "dashboard_p50_us": with_dashboard.map(|(p50, _, _)| us(p50)),
        "dashboard_p99_us": with_dashboard.map(|(_, p99, _)| us(p99)),
        "p50_us": us(p50),
        "p99_us": us(p99),
        "max_us": us(max),
        "floor_p99_us": us(floor_p99),
        "c_relay_p99_us": c.map(|(_, p)| p),
        "python_peer_p50_us": python.map(|(p, _)| p),
        "python_peer_p99_us": python.map(|(_, p)| p),
    });
    println!("{line}");
}
