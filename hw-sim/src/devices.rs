//! The simulator's devices on pseudo-terminals: `DIR/imu0` (a fake access point) and
//! `DIR/nao0` (the fake NAO), raw-mode ptys that the program opens with the same serial code
//! as real hardware.
//!
//! The access point is paced in real time × speed: a pacing thread reads the host's commands
//! from the pty's master side, answers them, and once started writes every record tick due
//! by the clock. Its clock runs from power-on whether or not the link is there, so an
//! unplugged-and-replugged device resumes with the counters a host expects, and the records
//! it missed show as a gap. Faults: `--corrupt` flips bytes at a seeded per-byte rate;
//! [`ImuDevice::unplug`] and [`ImuDevice::plug`] close the pty and bring a new one back at
//! the same path.

use crate::ap_device::ApDevice;
use crate::faults::ByteCorruptor;
use crate::nao::{Robot, SharedRobot, serve_stream};
use serialport::{SerialPort, TTYPort};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Sync time of the fake access point at power-on: 2026-01-01T00:00:00Z in µs.
pub const POWER_ON_US: u64 = 1_767_225_600_000_000;

/// How the fake access point is set up.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuSetup {
    /// Paired sensor ids.
    pub sensors: Vec<u16>,
    /// Simulated time runs this many times faster than real time.
    pub speed: f64,
    /// Seed of orientations, noise and faults.
    pub seed: u64,
    /// Per-byte probability of a flipped byte in what the device sends.
    pub corrupt: f64,
}

/// A new pty pair: its master side and the path of its slave side.
fn pty() -> io::Result<(TTYPort, String)> {
    let (master, slave) = TTYPort::pair().map_err(io::Error::from)?;
    let path = slave
        .name()
        .ok_or_else(|| io::Error::other("the pty has no path"))?;
    // The slave side is opened again by whoever uses the device; the master keeps it alive.
    drop(slave);
    Ok((master, path))
}

/// Points `link` at `target`, replacing what was there.
fn symlink(target: &str, link: &Path) -> io::Result<()> {
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(target, link)
}

/// The fake access point on a pty.
#[derive(Debug)]
pub struct ImuDevice {
    path: PathBuf,
    setup: ImuSetup,
    /// Real instant of power-on.
    powered: Instant,
    running: Option<(Arc<AtomicBool>, JoinHandle<()>)>,
    corruptor: Arc<Mutex<ByteCorruptor>>,
}

impl ImuDevice {
    /// Powers the access point on and links `path` to its pty.
    pub fn start(path: &Path, setup: ImuSetup) -> io::Result<ImuDevice> {
        let corruptor = Arc::new(Mutex::new(ByteCorruptor::new(
            setup.corrupt,
            setup.seed ^ 0xFA17,
        )));
        let mut device = ImuDevice {
            path: path.to_owned(),
            setup,
            powered: Instant::now(),
            running: None,
            corruptor,
        };
        device.plug()?;
        Ok(device)
    }

    /// The link's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Bytes damaged so far.
    pub fn damaged(&self) -> u64 {
        self.corruptor.lock().map_or(0, |c| c.hits())
    }

    /// Closes the pty and removes the link: the host's reads fail, its reopening fails.
    pub fn unplug(&mut self) {
        if let Some((stop, thread)) = self.running.take() {
            stop.store(true, Ordering::SeqCst);
            let _ = thread.join();
        }
        let _ = std::fs::remove_file(&self.path);
    }

    /// A new pty at the same path; the device has stayed powered, its clock has run on.
    pub fn plug(&mut self) -> io::Result<()> {
        self.unplug();
        let (master, slave_path) = pty()?;
        symlink(&slave_path, &self.path)?;
        let stop = Arc::new(AtomicBool::new(false));
        let (s, setup, powered, corruptor) = (
            Arc::clone(&stop),
            self.setup.clone(),
            self.powered,
            Arc::clone(&self.corruptor),
        );
        let thread = std::thread::Builder::new()
            .name("fake-imu-ap".into())
            .spawn(move || pace(master, &setup, powered, &s, &corruptor))?;
        self.running = Some((stop, thread));
        Ok(())
    }
}

impl Drop for ImuDevice {
    fn drop(&mut self) {
        self.unplug();
    }
}

/// The pacing loop: answers commands, writes the record ticks that are due.
fn pace(
    mut master: TTYPort,
    setup: &ImuSetup,
    powered: Instant,
    stop: &AtomicBool,
    corruptor: &Mutex<ByteCorruptor>,
) {
    let _ = master.set_timeout(Duration::from_millis(2));
    let mut ap = ApDevice::new(&setup.sensors, POWER_ON_US, setup.seed);
    let mut buf = [0u8; 4096];
    while !stop.load(Ordering::SeqCst) {
        let sim_us = (powered.elapsed().as_secs_f64() * setup.speed * 1e6) as u64;
        ap.set_powered_us(sim_us);
        match master.read(&mut buf) {
            Ok(n) if n > 0 => ap.receive(&buf[..n]),
            Ok(_) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                        | io::ErrorKind::WouldBlock
                ) => {}
            // No one has the slave side open (yet, or any more): keep the device running.
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
        // Record ticks due by the simulated clock.
        while ap
            .next_tick_us()
            .is_some_and(|t| t.saturating_sub(POWER_ON_US) <= sim_us)
        {
            ap.tick();
        }
        let mut out = ap.take_output();
        if !out.is_empty() {
            if let Ok(mut c) = corruptor.lock() {
                c.apply(&mut out);
            }
            if master.write_all(&out).is_err() {
                std::thread::sleep(Duration::from_millis(2));
            }
        }
    }
}

/// The master side of a pty read as a device that is always there: while no one has the
/// slave side open the kernel reports an error, which is waited through as a timeout, so the
/// device outlives its hosts.
struct AlwaysThere<R>(R);

impl<R: Read> Read for AlwaysThere<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self.0.read(buf) {
            Ok(n) => Ok(n),
            Err(e) if e.kind() == io::ErrorKind::TimedOut => Err(e),
            Err(_) => {
                std::thread::sleep(Duration::from_millis(5));
                Err(io::ErrorKind::TimedOut.into())
            }
        }
    }
}

/// The fake NAO on a pty at `path`, served until the process ends.
pub fn nao_on_pty(path: &Path, speed: f64) -> io::Result<SharedRobot> {
    let (master, slave_path) = pty()?;
    symlink(&slave_path, path)?;
    let robot = Arc::new(Mutex::new(Robot::new(
        &format!("serial:{}", path.display()),
        speed,
    )));
    let served = Arc::clone(&robot);
    let reader = master.try_clone_native().map_err(io::Error::from)?;
    std::thread::Builder::new()
        .name("fake-nao-pty".into())
        .spawn(move || serve_stream(Box::new(AlwaysThere(reader)), Box::new(master), &served))?;
    Ok(robot)
}

/// Writes to stdout that flushes, for the `devices` command's report.
pub fn report(line: &str) {
    let mut out = io::stdout().lock();
    let _ = writeln!(out, "{line}");
    let _ = out.flush();
}
