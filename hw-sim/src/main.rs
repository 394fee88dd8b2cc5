//! The `hw-sim` command line: fake devices for tests, demos and replay.

use clap::{Parser, Subcommand};
use contingency_model::engagement::EngagementModel;
use contingency_model::profile::Profile;
use contingency_protocol::imu::OutputRate;
use hw_sim::access_point::AccessPoint;
use hw_sim::devices::report;
use hw_sim::faults::ByteCorruptor;
use hw_sim::infant::{InfantSetup, KickingInfant};
use hw_sim::script::FaultScript;
use hw_sim::world::SimWorld;
use std::fs::File;
use std::io::{self, Write};
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

/// Simulated hardware of the contingency study, speaking the same bytes as the real devices.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Write the byte stream a simulated IMU access point sends during a session.
    ///
    /// The stream holds the answers to the host's handshake, then sample frames of every
    /// sensor at the output rate (gravity in a random orientation and sensor noise; with
    /// `--profile`, a simulated infant's kicks on the first sensor, never rewarded) and a
    /// status frame every second. Sensor ids are 1201, 1202, ...
    Capture {
        /// Where to write the capture (raw bytes, as read from the access point's port).
        #[arg(long)]
        out: PathBuf,
        /// Number of sensors, 1 to 32.
        #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u16).range(1..=32))]
        sensors: u16,
        /// Output rate in Hz: 20, 32, 40, 64, 80, 128, 256, 512, 640 or 1280.
        #[arg(long, default_value_t = 128, value_parser = parse_rate)]
        rate: u16,
        /// Seconds of sync time to stream, up to a day (whole record ticks: seconds × rate).
        #[arg(long, default_value_t = 10.0, value_parser = parse_seconds)]
        seconds: f64,
        /// Seed of every random choice (orientations, noise, damage).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Probability that a byte is flipped, 0 to 1 (0 = a clean stream).
        #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
        corrupt: f64,
        /// A simulated infant of this profile kicks with the first sensor.
        #[arg(long)]
        profile: Option<PathBuf>,
    },
    /// Run the simulator's devices on pseudo-terminals: DIR/imu0, a fake IMU access point,
    /// and DIR/nao0, the fake NAO, opened by the program like real serial devices.
    ///
    /// The access point answers the host's handshake (identify, list sensors, configure,
    /// time sync, start, stop) and streams sample frames of the configured sensors at the
    /// configured rate, paced in real time × `--speed`, with a status frame every second.
    /// Each sensor carries gravity in a seeded orientation and noise; with `--profile` a
    /// simulated infant kicks with the first (its right leg): peaks from the profile's
    /// distribution at its movement rate, an engagement that answers the fake NAO's reward
    /// kicks. Prints the two paths, then runs until stopped.
    Devices {
        /// Directory for the `imu0` and `nao0` links (created owner-only if missing).
        #[arg(long)]
        dir: PathBuf,
        /// Paired sensors, 1 to 32 (ids 1201, 1202, ...).
        #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u16).range(1..=32))]
        sensors: u16,
        /// The highest output rate the access point streams, Hz (the host configures the
        /// rate; a faster one is refused with `unsupported_rate`).
        #[arg(long, default_value_t = 128, value_parser = parse_rate)]
        rate: u16,
        /// Simulated time runs this many times faster than real time (sensor pacing and the
        /// robot's motion time).
        #[arg(long, default_value_t = 1.0, value_parser = parse_speed)]
        speed: f64,
        /// Seed of orientations, noise and faults.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Probability that a byte the access point sends is flipped, 0 to 1.
        #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
        corrupt: f64,
        /// Probability that a byte the access point sends is lost, 0 to 1.
        #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
        drop: f64,
        /// Probability that a random byte is inserted before one the access point sends.
        #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
        insert: f64,
        /// Unplug the access point (its pty vanishes) every this many seconds of wall time...
        #[arg(long, requires = "unplug_for", value_parser = parse_seconds)]
        unplug_every: Option<f64>,
        /// ... for this many seconds, then bring it back at the same path.
        #[arg(long, requires = "unplug_every", value_parser = parse_seconds)]
        unplug_for: Option<f64>,
        /// The simulated infant's profile (e.g. fixtures/infants/U05.toml); without one the
        /// sensors lie still.
        #[arg(long)]
        profile: Option<PathBuf>,
        /// How the infant answers rewards: `none` (never changes), `rarely-rewarded` (gives
        /// up, at a fiftieth of its rate, after 30 unrewarded movements in a row, until a reward
        /// or a minute's rest), `frustration` (builds with unrewarded movements, eases with
        /// rewarded ones) or `learning` (kicks harder when reward is selective, and gives up
        /// like `rarely-rewarded`); docs/adaptation.md.
        #[arg(long, default_value_t = EngagementModel::Learning)]
        engagement: EngagementModel,
        /// Append every kick, once its reward window has closed, to this CSV file:
        /// `sensor,start_us,peak_us,end_us,peak_mps2,rewarded` (sync time).
        #[arg(long, requires = "profile")]
        kick_log: Option<PathBuf>,
        /// A fault script (TOML: unplug-imu, unplug-robot, stall-robot, burst at simulated
        /// times; see hw-sim/src/script.rs).
        #[arg(long)]
        faults: Option<PathBuf>,
    },
    /// Publish a simulated infant's kicking leg as a Lab Streaming Layer IMU, with the fake
    /// NAO on DIR/nao0 whose reward kicks the infant answers.
    ///
    /// The stream NAME (type IMU, source id hw-sim-NAME) has six float channels labelled
    /// AccX..AccZ (m/s^2) and GyrX..GyrZ (rad/s) at `--rate`, stamped on the LSL clock and
    /// pushed in real time; `contingency run --imu lsl:NAME --robot serial:DIR/nao0` reads
    /// it. Discovery follows liblsl's configuration (LSLAPICFG, docs/lsl.md); liblsl is
    /// loaded from CONTINGENCY_LIBLSL or the system's. Prints the robot's path and the
    /// stream's name, then one line per robot motion the infant sees; runs until stopped.
    Lsl {
        /// The stream's name.
        #[arg(long)]
        name: String,
        /// Directory for the `nao0` link (created owner-only if missing).
        #[arg(long)]
        dir: PathBuf,
        /// Samples per second.
        #[arg(long, default_value_t = 128, value_parser = parse_rate)]
        rate: u16,
        /// Seed of the sensor's orientation, its noise and the infant.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The simulated infant's profile (e.g. fixtures/infants/U05.toml); without one the
        /// leg lies still.
        #[arg(long)]
        profile: Option<PathBuf>,
        /// How the infant answers rewards (as for `devices`).
        #[arg(long, default_value_t = EngagementModel::Learning)]
        engagement: EngagementModel,
    },
    /// Play a recorded IMU capture into DIR/imu0 as a fake access point.
    ///
    /// The host's handshake is answered for the capture's sensors; once the host starts
    /// streaming, the capture's bytes from its first sample frame on are written with their
    /// recorded pacing (a pcapng capture, as the driver records) divided by `--speed`, or as
    /// fast as the pty takes them (a raw capture, which has no times). Exits when played.
    Replay {
        /// The capture (pcapng or raw bytes).
        capture: PathBuf,
        /// Directory for the `imu0` link.
        #[arg(long)]
        dir: PathBuf,
        /// Play this many times faster than recorded.
        #[arg(long, default_value_t = 1.0, value_parser = parse_speed)]
        speed: f64,
    },
    /// Run a fake NAO that speaks qi messaging, as a real robot does on TCP 9559.
    ///
    /// It serves the ServiceDirectory a libqi client asks for on connect and an ALMotion with
    /// NAOqi's names and signatures (wakeUp, rest, robotIsWakeUp, setStiffnesses,
    /// stiffnessInterpolation, angleInterpolation, angleInterpolationWithSpeed, setAngles,
    /// getAngles, getLimits) over NAO V5's leg joints: blocking calls reply when the motion
    /// would end, out-of-limit or malformed commands get an Error reply, and every command is
    /// printed with its time. It listens only where `--listen` says; runs until stopped.
    Robot {
        /// Where to listen: `tcp://127.0.0.1:PORT` (port 0 picks a free one; the address is
        /// printed on the first line).
        #[arg(long)]
        listen: String,
        /// Motion runs this many times faster than a real robot's.
        #[arg(long, default_value_t = 1.0, value_parser = parse_speed)]
        speed: f64,
        /// Stall after this many ALMotion calls: take calls, never answer (a hung robot).
        #[arg(long)]
        stall_after: Option<u64>,
    },
}

fn parse_rate(text: &str) -> Result<u16, String> {
    text.parse::<u16>()
        .ok()
        .and_then(OutputRate::from_hz)
        .map(OutputRate::hz)
        .ok_or_else(|| format!("`{text}` is not an output rate: {}", OutputRate::ALLOWED))
}

fn parse_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if (0.0..=86_400.0).contains(&s) => Ok(s),
        _ => Err(format!(
            "`{text}` is not a duration from 0 to 86400 seconds"
        )),
    }
}

fn parse_speed(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x > 0.0 && x <= 1000.0 => Ok(x),
        _ => Err(format!(
            "`{text}` is not a speed factor above 0 and at most 1000"
        )),
    }
}

fn parse_probability(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(p) if (0.0..=1.0).contains(&p) => Ok(p),
        _ => Err(format!("`{text}` is not a probability from 0 to 1")),
    }
}

/// Sync time at the start of a simulated capture: 2026-01-01T00:00:00Z in µs.
const START_US: u64 = 1_767_225_600_000_000;

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Capture {
            out,
            sensors,
            rate,
            seconds,
            seed,
            corrupt,
            profile,
        } => match infant_of(profile.as_deref(), EngagementModel::None) {
            Ok(infant) => {
                let infant = infant.map(|i| KickingInfant::new(&i, 1201, seed ^ 0x1AF0));
                capture(&out, sensors, rate, seconds, seed, corrupt, infant)
            }
            Err(code) => code,
        },
        Command::Robot {
            listen,
            speed,
            stall_after,
        } => robot(&listen, speed, stall_after),
        Command::Devices {
            dir,
            sensors,
            rate,
            speed,
            seed,
            corrupt,
            drop,
            insert,
            unplug_every,
            unplug_for,
            profile,
            engagement,
            kick_log,
            faults,
        } => {
            let infant = match infant_of(profile.as_deref(), engagement) {
                Ok(infant) => infant,
                Err(code) => return code,
            };
            let script = match faults.as_deref().map(FaultScript::load).transpose() {
                Ok(s) => s.unwrap_or_default(),
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let setup = hw_sim::devices::ImuSetup {
                sensors: (0..sensors).map(|i| 1201 + i).collect(),
                speed,
                seed,
                max_rate: OutputRate::from_hz(rate).expect("checked by the argument parser"),
                corrupt,
                drop,
                insert,
                log_samples: false,
                infant,
            };
            let plan = Plan {
                unplug: unplug_every.zip(unplug_for),
                script,
                kick_log,
            };
            devices(&dir, setup, plan)
        }
        Command::Replay {
            capture,
            dir,
            speed,
        } => replay(&capture, &dir, speed),
        Command::Lsl {
            name,
            dir,
            rate,
            seed,
            profile,
            engagement,
        } => match infant_of(profile.as_deref(), engagement) {
            Ok(infant) => {
                let rate = OutputRate::from_hz(rate).expect("checked by the argument parser");
                lsl(
                    &dir,
                    hw_sim::lsl::LegSetup {
                        name,
                        rate,
                        seed,
                        infant,
                    },
                )
            }
            Err(code) => code,
        },
    }
}

/// The infant of `--profile` and `--engagement` (none without a profile), or the exit status
/// of a profile that cannot be read, said on standard error.
fn infant_of(
    profile: Option<&Path>,
    engagement: EngagementModel,
) -> Result<Option<InfantSetup>, ExitCode> {
    match profile.map(Profile::load).transpose() {
        Ok(p) => Ok(p.map(|profile| InfantSetup {
            profile,
            engagement,
        })),
        Err(e) => {
            eprintln!("error: {e}");
            Err(ExitCode::from(2))
        }
    }
}

/// `hw-sim lsl`: the leg's outlet and the fake NAO until stopped.
fn lsl(dir: &Path, setup: hw_sim::lsl::LegSetup) -> ExitCode {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    if let Err(e) = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst)) {
        eprintln!("error: cannot handle signals: {e}");
        return ExitCode::from(2);
    }
    let mut builder = std::fs::DirBuilder::new();
    std::os::unix::fs::DirBuilderExt::mode(builder.recursive(true), 0o700);
    let name = setup.name.clone();
    let nao = builder
        .create(dir)
        .and_then(|()| hw_sim::devices::NaoDevice::start(&dir.join("nao0"), 1.0));
    let nao = match nao {
        Ok(nao) => nao,
        Err(e) => {
            eprintln!("error: cannot start the fake NAO in {}: {e}", dir.display());
            return ExitCode::from(2);
        }
    };
    let leg = match hw_sim::lsl::LslLeg::start(setup) {
        Ok(leg) => leg,
        Err(e) => {
            eprintln!("error: cannot publish the LSL stream {name:?}: {e}");
            return ExitCode::from(2);
        }
    };
    if let Some(watcher) = leg.reward_watcher(|at_s| report(&format!("{at_s:.3} s robot moved"))) {
        nao.robot()
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .watch_motions(watcher);
    }
    report(&format!("nao0 {}", nao.path().display()));
    report(&format!("lsl {name}"));
    while !stop.load(Ordering::SeqCst) {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    drop(leg);
    drop(nao);
    ExitCode::SUCCESS
}

/// `hw-sim replay`: plays a capture into DIR/imu0 until all of it has been played.
fn replay(capture: &Path, dir: &Path, speed: f64) -> ExitCode {
    if let Err(e) = std::fs::create_dir_all(dir) {
        eprintln!("error: cannot create {}: {e}", dir.display());
        return ExitCode::from(2);
    }
    let path = dir.join("imu0");
    let device = match hw_sim::devices::ReplayDevice::start(&path, capture, speed) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("error: cannot replay {}: {e}", capture.display());
            return ExitCode::from(2);
        }
    };
    hw_sim::devices::report(&format!("imu0 {}", path.display()));
    while !device.finished() {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    // Let the host read the last bytes.
    std::thread::sleep(std::time::Duration::from_millis(500));
    hw_sim::devices::report("played");
    ExitCode::SUCCESS
}

/// What `hw-sim devices` does besides serving.
struct Plan {
    /// (every, for): unplug the access point on this schedule, wall seconds.
    unplug: Option<(f64, f64)>,
    script: FaultScript,
    kick_log: Option<PathBuf>,
}

/// Opens the kick log (owner-only, appended to) before anything starts, so a log that cannot
/// be written stops the simulator at once.
fn open_kick_log(path: &Path) -> io::Result<File> {
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .mode(0o600)
        .open(path)?;
    file.set_permissions(std::fs::Permissions::from_mode(0o600))?;
    Ok(file)
}

/// `hw-sim devices`: the fake access point and the fake NAO on ptys until stopped (SIGINT,
/// SIGTERM or SIGHUP: the links are removed).
fn devices(dir: &Path, setup: hw_sim::devices::ImuSetup, plan: Plan) -> ExitCode {
    let speed = setup.speed;
    let kick_log = match plan.kick_log.as_deref().map(|p| (p, open_kick_log(p))) {
        None => None,
        Some((path, Ok(file))) => Some((path.to_owned(), file)),
        Some((path, Err(e))) => {
            eprintln!("error: cannot open the kick log {}: {e}", path.display());
            return ExitCode::from(2);
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    if let Err(e) = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst)) {
        eprintln!("error: cannot handle signals: {e}");
        return ExitCode::from(2);
    }
    let world = match SimWorld::start(dir, setup) {
        Ok(w) => Arc::new(Mutex::new(w)),
        Err(e) => {
            eprintln!("error: cannot start the devices in {}: {e}", dir.display());
            return ExitCode::from(2);
        }
    };
    {
        let w = world.lock().unwrap_or_else(PoisonError::into_inner);
        report(&format!("imu0 {}", w.imu.path().display()));
        report(&format!("nao0 {}", w.nao.path().display()));
    }
    if let Some((path, file)) = kick_log {
        let w = Arc::clone(&world);
        std::thread::spawn(move || log_kicks(&path, file, &w));
    }
    if !plan.script.faults.is_empty() {
        let w = Arc::clone(&world);
        let script = plan.script;
        std::thread::spawn(move || {
            // The world is held only while a step is carried out.
            script.run(speed, &AtomicBool::new(false), |at, step| {
                let done = w.lock().unwrap_or_else(PoisonError::into_inner).apply(step);
                match done {
                    Ok(()) => report(&format!("{at:.3} s {step:?}")),
                    Err(e) => eprintln!("error: fault {step:?} at {at} s: {e}"),
                }
            });
        });
    }
    let unplug = plan.unplug.filter(|(e, a)| *e > 0.0 && *a >= 0.0);
    let code = serve_until_stopped(&world, unplug, &stop);
    // The devices' links go with them.
    drop(world);
    code
}

/// Waits for a stop signal, unplugging the access point every `every` s for `away` s if
/// asked.
fn serve_until_stopped(
    world: &Mutex<SimWorld>,
    unplug: Option<(f64, f64)>,
    stop: &AtomicBool,
) -> ExitCode {
    let wait = |seconds: f64| {
        let until = std::time::Instant::now() + std::time::Duration::from_secs_f64(seconds);
        while std::time::Instant::now() < until && !stop.load(Ordering::SeqCst) {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        !stop.load(Ordering::SeqCst)
    };
    let Some((every, away)) = unplug else {
        while wait(3600.0) {}
        return ExitCode::SUCCESS;
    };
    while wait(every) {
        world
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .imu
            .unplug();
        report("imu0 unplugged");
        if !wait(away) {
            break;
        }
        if let Err(e) = world
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .imu
            .plug()
        {
            eprintln!("error: cannot bring imu0 back: {e}");
            return ExitCode::from(2);
        }
        report("imu0 plugged in");
    }
    ExitCode::SUCCESS
}

/// `hw-sim robot`: serves a fake NAO until stopped, printing its commands.
fn robot(listen: &str, speed: f64, stall_after: Option<u64>) -> ExitCode {
    let Some(address) = listen.strip_prefix("tcp://") else {
        eprintln!("error: --listen must be tcp://HOST:PORT, got {listen:?}");
        return ExitCode::from(2);
    };
    let listener = match std::net::TcpListener::bind(address) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: cannot listen on {listen}: {e}");
            return ExitCode::from(2);
        }
    };
    let endpoint = match listener.local_addr() {
        Ok(a) => format!("tcp://{a}"),
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    println!("fake NAO listening on {endpoint}");
    let mut fake = hw_sim::nao::Robot::new(&endpoint, speed);
    fake.stall_after(stall_after);
    let robot = std::sync::Arc::new(std::sync::Mutex::new(fake));
    let printer = std::sync::Arc::clone(&robot);
    std::thread::spawn(move || {
        let mut shown = 0;
        loop {
            std::thread::sleep(std::time::Duration::from_millis(50));
            let robot = printer
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            for c in &robot.log()[shown..] {
                let verdict = c
                    .error
                    .as_deref()
                    .map_or("ok".to_owned(), |e| format!("refused: {e}"));
                println!("{:>10.3} s  {}  -> {verdict}", c.at_s, c.call);
            }
            shown = robot.log().len();
            let _ = io::stdout().flush();
        }
    });
    hw_sim::nao::serve(listener, robot);
    ExitCode::SUCCESS
}

fn capture(
    out: &Path,
    sensors: u16,
    rate: u16,
    seconds: f64,
    seed: u64,
    corrupt: f64,
    infant: Option<KickingInfant>,
) -> ExitCode {
    let rate = OutputRate::from_hz(rate).expect("checked by the argument parser");
    let ids: Vec<u16> = (0..sensors).map(|i| 1201 + i).collect();
    let ticks = (seconds * f64::from(rate.hz())).floor() as u64;
    match write_capture(out, &ids, rate, ticks, seed, corrupt, infant) {
        Ok((bytes, damaged)) => {
            eprintln!(
                "wrote {bytes} bytes to {} ({damaged} damaged)",
                out.display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: cannot write {}: {e}", out.display());
            ExitCode::from(2)
        }
    }
}

/// Streams the capture to `out` a tick at a time, damaging it on the way; returns the bytes
/// written and how many of them were damaged.
fn write_capture(
    out: &Path,
    ids: &[u16],
    rate: OutputRate,
    ticks: u64,
    seed: u64,
    corrupt: f64,
    mut infant: Option<KickingInfant>,
) -> io::Result<(u64, u64)> {
    // Owner-only whatever the umask: a capture of a simulated infant is shaped like a real one.
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(out)?;
    file.set_permissions(std::fs::Permissions::from_mode(0o600))?;
    let mut file = io::BufWriter::new(file);
    let mut ap = AccessPoint::new(ids, rate, START_US, seed);
    let mut corruptor = ByteCorruptor::new(corrupt, seed ^ 0xFA17);
    let mut bytes = Vec::new();
    let mut written = 0u64;
    ap.handshake(&mut bytes);
    for tick in 0..=ticks {
        corruptor.apply(&mut bytes);
        file.write_all(&bytes)?;
        written += bytes.len() as u64;
        bytes.clear();
        if tick < ticks {
            ap.next_tick(&mut bytes, infant.as_mut());
        }
    }
    file.flush()?;
    Ok((written, corruptor.hits()))
}

/// Appends each kick of the simulated infant to `path` once its outcome is known, checking
/// twice a second; runs until the process ends.
fn log_kicks(path: &Path, file: File, world: &Mutex<SimWorld>) {
    let mut file = io::BufWriter::new(file);
    let _ = writeln!(file, "sensor,start_us,peak_us,end_us,peak_mps2,rewarded");
    let mut written = 0;
    loop {
        std::thread::sleep(std::time::Duration::from_millis(500));
        let kicks = world
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .imu
            .kicks();
        for k in kicks[written..].iter().take_while(|k| k.rewarded.is_some()) {
            let _ = writeln!(
                file,
                "{},{},{},{},{:.4},{}",
                k.sensor_id,
                k.start_us,
                k.peak_us,
                k.end_us,
                k.peak_mps2,
                k.rewarded == Some(true)
            );
            written += 1;
        }
        if file.flush().is_err() {
            eprintln!("error: cannot write the kick log {}", path.display());
            return;
        }
    }
}
