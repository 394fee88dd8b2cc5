//! End-to-end reward latency through the Lab Streaming Layer: from the push of the
//! threshold-crossing sample into a liblsl outlet to the first byte of the robot's
//! `angleInterpolation` Call read on the robot's side, through the whole live session (the
//! LSL inlet read as an access point, the driver's reader thread, ring, session core, robot).
//!
//! LSL discovers streams by multicast, so the bench runs inside a network namespace with
//! only loopback (it re-executes itself under `unshare -n`, with an `lsl_api.cfg` of
//! `ResolveScope = machine`): nothing leaves the machine. liblsl is the one
//! CONTINGENCY_LIBLSL names, else pylsl's, installed with pip into `target/tmp/pylsl` as the
//! tests do. Samples are pushed about four times faster than their stamps (as in
//! `session_latency`), so sensor time runs ahead of the wall clock.
//!
//! `cargo bench --bench lsl_latency` (KICKS=N to change the 1000 kicks); prints p50, p99 and
//! max, then one JSON line `{"kicks", "missed", "p50_us", "p99_us", "max_us"}`.

#[path = "../tests/common/mod.rs"]
mod common;
#[path = "common/latency.rs"]
mod latency;

use contingency_lsl::{ChannelFormat, Outlet, StreamInfo};
use latency::{percentiles, spawn_fake_nao, spawn_session};
use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

const STREAM: &str = "bench-leg";
const RATE_HZ: f64 = 128.0;
/// Set inside the namespace.
const INSIDE: &str = "CONTINGENCY_LSL_BENCH_INSIDE";

/// Scratch space under `target/` (the tests' too: pylsl is installed there once).
fn scratch() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
}

/// The liblsl to load: CONTINGENCY_LIBLSL's, else pylsl's (installed with pip if missing,
/// where the tests install it).
fn liblsl() -> PathBuf {
    if let Some(path) = std::env::var_os(contingency_lsl::LIBRARY_ENV) {
        return path.into();
    }
    common::pip_package("pylsl", "pylsl", "pylsl==1.18.6").join("pylsl/lib/liblsl.so")
}

/// Runs this bench again inside a loopback-only network namespace; its exit status.
fn reexec_in_namespace() -> i32 {
    let config = scratch().join("lsl_bench_api.cfg");
    std::fs::write(&config, "[multicast]\nResolveScope = machine\n").expect("lsl_api.cfg");
    let status = Command::new("unshare")
        .args(["-n", "sh", "-c", "ip link set lo up && exec \"$0\" \"$@\""])
        .arg(std::env::current_exe().expect("the bench's path"))
        .args(std::env::args().skip(1))
        .env(INSIDE, "1")
        .env("LSLAPICFG", config)
        .env(contingency_lsl::LIBRARY_ENV, liblsl())
        .status()
        .expect("unshare runs (util-linux, as root)");
    status.code().unwrap_or(1)
}

/// The leg's outlet: six labelled channels at 128 Hz.
fn outlet() -> Outlet {
    let mut info = StreamInfo::new(STREAM, "IMU", 6, RATE_HZ, ChannelFormat::Float32, "bench-1")
        .expect("a stream info");
    let mut channels = info.desc().append("channels");
    for label in ["AccX", "AccY", "AccZ", "GyrX", "GyrY", "GyrZ"] {
        let mut channel = channels.append("channel");
        channel.append_value("label", label);
        channel.append_value(
            "unit",
            if label.starts_with('A') {
                "m/s^2"
            } else {
                "rad/s"
            },
        );
    }
    Outlet::new(&info, 60).expect("an outlet")
}

/// Pushes samples stamped at the nominal rate from the LSL clock at its start.
struct Pusher {
    outlet: Outlet,
    t0: f64,
    n: u64,
}

impl Pusher {
    fn push(&mut self, lift: f64) {
        let g = f64::from(contingency_model::STANDARD_GRAVITY);
        let stamp = self.t0 + self.n as f64 / RATE_HZ;
        self.outlet
            .push(&[0.0, 0.0, g + lift, 0.2, 0.0, 0.0], stamp)
            .expect("a pushed sample");
        self.n += 1;
    }

    /// `n` resting samples 2 ms apart.
    fn rest(&mut self, n: usize) {
        for _ in 0..n {
            self.push(0.0);
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

fn main() {
    if std::env::var_os(INSIDE).is_none() {
        std::process::exit(reexec_in_namespace());
    }
    let kicks = latency::kicks();
    contingency::logging::init_logging();
    let base = Instant::now();
    let (nao_path, first_ns, seen_rx, _copy) = spawn_fake_nao(base);
    let t0 = contingency_lsl::local_clock().expect("liblsl");
    let mut pusher = Pusher {
        outlet: outlet(),
        t0,
        n: 0,
    };
    let (stop, session) = spawn_session(format!("lsl:{STREAM}"), &nao_path, None, "lsl-latency");
    // The session resolves the stream, then the baseline passes and the robot gets ready.
    pusher.rest(1500);
    let mut latencies = Vec::with_capacity(kicks);
    let mut missed = 0;
    for _ in 0..kicks {
        for _ in 0..20 {
            pusher.push(0.0);
        }
        std::thread::sleep(Duration::from_millis(3));
        first_ns.store(0, Ordering::SeqCst);
        pusher.push(50.0);
        let pushed = base.elapsed().as_nanos() as u64;
        match seen_rx.recv_timeout(Duration::from_millis(500)) {
            Ok(t1) if t1 > pushed => latencies.push(Duration::from_nanos(t1 - pushed)),
            _ => missed += 1,
        }
        // The movement ends, the 12 ms kick ends and its end reaches the gate.
        pusher.rest(10);
        for _ in 0..10 {
            pusher.push(0.0);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    stop.store(true, Ordering::SeqCst);
    let _ = session.join();
    println!("missed kicks: {missed}");
    let (p50, p99, max) = percentiles("LSL sample pushed -> robot Call", latencies);
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    let line = serde_json::json!({
        "kicks": kicks,
        "missed": missed,
        "p50_us": us(p50),
        "p99_us": us(p99),
        "max_us": us(max),
    });
    println!("{line}");
}
