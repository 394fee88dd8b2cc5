//! End-to-end reward latency over ptys: from the last byte of the threshold-crossing sample
//! frame written into the access point's pty to the first byte of the robot's
//! `angleInterpolation` Call read on the robot's side, through the whole live session
//! (driver reader thread, ring, session core, ring, robot thread, qi client). Measured in the
//! same run: a bare pty-to-pty relay (one thread reading one pty and writing another), the
//! floor. Prints p50, p99 and max of both.
//!
//! `cargo bench --bench session_latency` (KICKS=N to change the 1000 kicks)

use contingency::session::config::SessionConfig;
use contingency::session::live::{RunError, RunRequest, run};
use contingency_protocol::imu::{MAX_FRAME_LEN, Repr, SampleRepr, SampleStatus};
use hw_sim::ap_device::{ApDevice, ApMode};
use hw_sim::nao::{MotionWatcher, Robot, serve_stream};
use serialport::{SerialPort, TTYPort};
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

const SENSORS: [u16; 4] = [1201, 1202, 1203, 1204];
const TICK_US: u64 = 7_812;

fn pty() -> (TTYPort, String) {
    let (master, slave) = TTYPort::pair().expect("a pty pair");
    let path = slave.name().expect("a pty path");
    drop(slave);
    (master, path)
}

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

/// The robot side's reader: notes when the first bytes arrive after `first_ns` was cleared,
/// and waits through the errors of a pty whose other side is not open (yet).
struct Stamping<R> {
    inner: R,
    base: Instant,
    first_ns: Arc<AtomicU64>,
}

impl<R: Read> Read for Stamping<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = match self.inner.read(buf) {
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return Err(e),
            Err(_) => {
                std::thread::sleep(Duration::from_millis(5));
                return Err(std::io::ErrorKind::TimedOut.into());
            }
        };
        if n > 0 {
            let now = self.base.elapsed().as_nanos() as u64;
            let _ = self
                .first_ns
                .compare_exchange(0, now, Ordering::SeqCst, Ordering::SeqCst);
        }
        Ok(n)
    }
}

fn percentiles(name: &str, mut d: Vec<Duration>) -> (Duration, Duration, Duration) {
    d.sort();
    let at = |q: f64| d[((d.len() as f64 * q) as usize).min(d.len() - 1)];
    let (p50, p99, max) = (at(0.5), at(0.99), d[d.len() - 1]);
    println!(
        "{name:<44} n={:<5} p50 {:>8.1} µs  p99 {:>8.1} µs  max {:>8.1} µs",
        d.len(),
        p50.as_secs_f64() * 1e6,
        p99.as_secs_f64() * 1e6,
        max.as_secs_f64() * 1e6
    );
    (p50, p99, max)
}

/// The bare relay: a frame written into one pty, read by a thread from its other side and
/// written into a second pty, read back here.
fn floor(kicks: usize) -> Vec<Duration> {
    let (mut a_master, a_path) = pty();
    let (mut b_master, b_path) = pty();
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    let relay = std::thread::spawn(move || {
        let mut from = serialport::new(&a_path, 115_200)
            .timeout(Duration::from_millis(50))
            .open_native()
            .expect("relay input");
        let mut to = serialport::new(&b_path, 115_200)
            .timeout(Duration::from_millis(50))
            .open_native()
            .expect("relay output");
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
    let _ = b_master.set_timeout(Duration::from_secs(1));
    let bytes = frame(1201, 0, 50.0);
    let mut buf = [0u8; 4096];
    let mut out = Vec::with_capacity(kicks);
    for _ in 0..kicks {
        a_master.write_all(&bytes).expect("write");
        let t0 = Instant::now();
        let mut got = b_master.read(&mut buf).expect("relayed bytes");
        out.push(t0.elapsed());
        // Drain the rest of the frame.
        while got < bytes.len() {
            got += b_master.read(&mut buf).unwrap_or(0);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    stop.store(true, Ordering::SeqCst);
    let _ = relay.join();
    out
}

/// The robot: the fake NAO on a pty, 100× faster than a real one (a 12 ms kick), its reader
/// noting when the Call's first bytes arrive (ns since `base`); returns its pty, that time,
/// and a channel that gets it at each motion.
fn spawn_fake_nao(base: Instant) -> (String, Arc<AtomicU64>, mpsc::Receiver<u64>) {
    let (mut nao_master, nao_path) = pty();
    let _ = nao_master.set_timeout(Duration::from_millis(20));
    let robot = Arc::new(Mutex::new(Robot::new(&nao_path, 100.0)));
    let first_ns = Arc::new(AtomicU64::new(0));
    let (seen_tx, seen_rx) = mpsc::channel::<u64>();
    {
        let first = Arc::clone(&first_ns);
        robot
            .lock()
            .unwrap()
            .watch_motions(MotionWatcher::new(move || {
                let _ = seen_tx.send(first.load(Ordering::SeqCst));
            }));
    }
    let reader = Stamping {
        inner: nao_master.try_clone_native().expect("a reader"),
        base,
        first_ns: Arc::clone(&first_ns),
    };
    let served = Arc::clone(&robot);
    std::thread::spawn(move || {
        serve_stream(
            Box::new(reader),
            Box::new(nao_master),
            &served,
            &AtomicBool::new(false),
        )
    });
    (nao_path, first_ns, seen_rx)
}

/// The session under test on the two ptys, in its own thread, until the flag is set.
fn spawn_session(
    imu_path: &str,
    nao_path: &str,
) -> (
    Arc<AtomicBool>,
    std::thread::JoinHandle<Result<(), RunError>>,
) {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("session-latency");
    let _ = std::fs::remove_dir_all(&dir);
    let config = SessionConfig::parse(
        "[phases]\nbaseline_s = 0.5\ndemonstration_kicks = 0\nsegments = 1000\n\
         segment_s = 40.0\nextinction = false\n",
        "session_latency.rs",
    )
    .expect("config");
    let request = RunRequest {
        config,
        imu: Some(format!("serial:{imu_path}")),
        robot: Some(format!("serial:{nao_path}")),
        profile: None,
        policy: None,
        out: Some(dir),
        speed: None,
        seed: 1,
        status: false,
        without_robot: false,
        resume: None,
    };
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    let session = std::thread::spawn(move || {
        let result = run(&request, &s).map(|_| ());
        if let Err(e) = &result {
            eprintln!("session failed: {e}");
        }
        result
    });
    (stop, session)
}

fn main() {
    let kicks: usize = std::env::var("KICKS")
        .ok()
        .and_then(|k| k.parse().ok())
        .unwrap_or(1000);
    contingency::logging::init_logging();
    let base = Instant::now();

    let (nao_path, first_ns, seen_rx) = spawn_fake_nao(base);
    // The access point: this thread answers the handshake, then writes the samples itself.
    let (mut imu_master, imu_path) = pty();
    let _ = imu_master.set_timeout(Duration::from_millis(5));
    let (stop, session) = spawn_session(&imu_path, &nao_path);

    let mut ap = ApDevice::new(&SENSORS, 0, 1);
    let mut buf = [0u8; 1024];
    while ap.mode() != ApMode::Streaming {
        if let Ok(n) = imu_master.read(&mut buf) {
            ap.receive(&buf[..n]);
        }
        let answers = ap.take_output();
        imu_master.write_all(&answers).expect("handshake answers");
    }
    let mut counter = 0u32;
    let tick = |master: &mut TTYPort, counter: &mut u32, skip_first: bool| {
        let mut bytes = Vec::new();
        for (i, id) in SENSORS.iter().enumerate() {
            if !(skip_first && i == 0) {
                bytes.extend(frame(*id, *counter, 0.0));
            }
        }
        if let Err(e) = master.write_all(&bytes) {
            std::thread::sleep(Duration::from_secs(2));
            panic!("samples: {e} (the session has stopped reading)");
        }
        *counter += 1;
    };
    // Past the baseline, and the robot ready (it prepares while the baseline runs).
    for _ in 0..1000 {
        tick(&mut imu_master, &mut counter, false);
        std::thread::sleep(Duration::from_millis(2));
    }
    let mut latencies = Vec::with_capacity(kicks);
    let mut missed = 0;
    for _ in 0..kicks {
        for _ in 0..20 {
            tick(&mut imu_master, &mut counter, false);
        }
        std::thread::sleep(Duration::from_millis(3));
        first_ns.store(0, Ordering::SeqCst);
        let crossing = frame(SENSORS[0], counter, 50.0);
        imu_master.write_all(&crossing).expect("crossing frame");
        let t0 = base.elapsed().as_nanos() as u64;
        match seen_rx.recv_timeout(Duration::from_millis(500)) {
            Ok(t1) if t1 > t0 => latencies.push(Duration::from_nanos(t1 - t0)),
            _ => missed += 1,
        }
        tick(&mut imu_master, &mut counter, true);
        // The movement ends, the 12 ms kick ends and its end reaches the gate.
        for _ in 0..20 {
            tick(&mut imu_master, &mut counter, false);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    stop.store(true, Ordering::SeqCst);
    let _ = session.join();
    println!("missed kicks: {missed}");
    let (_, p99, _) = percentiles("session: crossing frame -> robot Call", latencies);
    let (_, floor_p99, _) = percentiles("floor: pty -> thread -> pty relay", floor(kicks));
    println!(
        "p99 ratio session/floor: {:.2}",
        p99.as_secs_f64() / floor_p99.as_secs_f64()
    );
}
