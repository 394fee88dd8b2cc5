//! Fake Shimmer3s on ptys, and the world they make with the fake NAO: `DIR/shimmer0` …
//! `DIR/shimmer{N-1}` (the first on the infant's kicking leg) and `DIR/nao0`, as `hw-sim
//! shimmer` serves them and the program opens them (`shimmer:PATH`).
//!
//! Each device is paced in real time × speed by its own thread: the host's commands are
//! answered, the packets due by the device's counter are written, through the seeded fault
//! injection. The counter runs from power-on whether or not the link is there, so a device
//! unplugged and plugged back resumes with the timestamps a host expects, and a host that
//! closes the link and opens it again is a new connection (CRC mode off, the status ACK
//! prefix on again, as the firmware does at a disconnect).

use crate::ap_device::SharedInfant;
use crate::devices::{MasterRead, NaoDevice, PtyLink, nonblocking, read_master, write_backlog};
use crate::faults::{ALTERED, FaultCounts, LinkFaults};
use crate::infant::{InfantSetup, KickingInfant, LoggedKick};
use crate::nao::MotionWatcher;
use crate::script::Step;
use crate::shimmer::{FakeShimmer, SentPacket, default_config};
use contingency_protocol::shimmer::MagChip;
use serialport::{SerialPort, TTYPort};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// How the fake Shimmers are set up.
#[derive(Debug, Clone, PartialEq)]
pub struct ShimmerSetup {
    /// Devices, one per leg (1 or more; the first on the kicking leg).
    pub count: usize,
    /// Their magnetometer chip.
    pub chip: MagChip,
    /// Simulated time runs this many times faster than real time.
    pub speed: f64,
    /// Seed of orientations, noise and faults.
    pub seed: u64,
    /// Per-byte probability of a flipped byte in what a device sends.
    pub corrupt: f64,
    /// Per-byte probability that a byte a device sends is lost.
    pub drop: f64,
    /// Keep every packet sent, with whether the link damaged it ([`ShimmerDevice::sent`]).
    pub log_packets: bool,
    /// The simulated infant wearing them; `None`: they lie still.
    pub infant: Option<InfantSetup>,
}

impl ShimmerSetup {
    /// `count` AHTR devices on a clean link, lying still.
    pub fn new(count: usize, speed: f64, seed: u64) -> ShimmerSetup {
        ShimmerSetup {
            count,
            chip: MagChip::Ahtr,
            speed,
            seed,
            corrupt: 0.0,
            drop: 0.0,
            log_packets: false,
            infant: None,
        }
    }
}

/// A packet a device sent, and whether the link damaged any of its bytes.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct LoggedPacket {
    /// The packet as built.
    #[serde(flatten)]
    pub packet: SentPacket,
    /// Whether a byte of it was flipped or dropped on the way.
    pub damaged: bool,
}

/// What a device's thread shares with its handle.
#[derive(Debug)]
struct Shared {
    fake: Mutex<FakeShimmer>,
    faults: Mutex<LinkFaults>,
    sent: Mutex<Vec<LoggedPacket>>,
    log: bool,
}

/// One fake Shimmer3 on a pty.
#[derive(Debug)]
pub struct ShimmerDevice {
    link: PtyLink,
    shared: Arc<Shared>,
    speed: f64,
    powered: Instant,
}

impl ShimmerDevice {
    /// Powers device `index` on, worn on leg `index` (the infant's kicking leg is 0), and
    /// links `path` to its pty.
    pub fn start(
        path: &Path,
        setup: &ShimmerSetup,
        index: usize,
        infant: Option<SharedInfant>,
    ) -> io::Result<ShimmerDevice> {
        let seed = setup.seed ^ (0x5A17 + index as u64);
        let mut fake = FakeShimmer::new(
            default_config(setup.chip, index),
            index as u16,
            seed,
            infant,
        );
        if setup.log_packets {
            fake.log_packets();
        }
        let shared = Arc::new(Shared {
            fake: Mutex::new(fake),
            faults: Mutex::new(LinkFaults::new(
                setup.corrupt,
                setup.drop,
                0.0,
                seed ^ 0xFA17,
            )),
            sent: Mutex::default(),
            log: setup.log_packets,
        });
        let mut device = ShimmerDevice {
            link: PtyLink::new(path),
            shared,
            speed: setup.speed,
            powered: Instant::now(),
        };
        device.plug()?;
        Ok(device)
    }

    /// The link's path.
    pub fn path(&self) -> &Path {
        &self.link.path
    }

    /// Every packet sent so far (when `log_packets` is set).
    pub fn sent(&self) -> Vec<LoggedPacket> {
        self.shared
            .sent
            .lock()
            .map(|s| s.clone())
            .unwrap_or_default()
    }

    /// What the fault injection has done so far.
    pub fn faults(&self) -> FaultCounts {
        self.shared
            .faults
            .lock()
            .map(|f| f.counts())
            .unwrap_or_default()
    }

    /// Garbles the next `bytes` bytes the device sends.
    pub fn burst(&self, bytes: u64) {
        if let Ok(mut f) = self.shared.faults.lock() {
            f.burst(bytes);
        }
    }

    /// Closes the pty and removes the link (the Bluetooth link lost).
    pub fn unplug(&mut self) {
        self.link.unplug();
    }

    /// A new pty at the same path; the device stayed powered, its counter ran on.
    pub fn plug(&mut self) -> io::Result<()> {
        let (shared, speed, powered) = (Arc::clone(&self.shared), self.speed, self.powered);
        if let Ok(mut f) = shared.fake.lock() {
            f.reconnect();
        }
        self.link.plug("fake-shimmer", move |master, stop| {
            pace(master, &shared, speed, powered, stop);
        })
    }
}

impl Drop for ShimmerDevice {
    fn drop(&mut self) {
        self.unplug();
    }
}

/// The pacing loop of one device.
fn pace(mut master: TTYPort, shared: &Shared, speed: f64, powered: Instant, stop: &AtomicBool) {
    let _ = master.set_timeout(Duration::from_millis(2));
    let _ = nonblocking(&master);
    let mut buf = [0u8; 1024];
    let mut touched = Vec::new();
    let mut backlog: Vec<u8> = Vec::new();
    let mut connected = false;
    while !stop.load(Ordering::SeqCst) {
        let ticks = (powered.elapsed().as_secs_f64() * speed * 32_768.0) as u64;
        let mut fake = shared.fake.lock().unwrap_or_else(PoisonError::into_inner);
        match read_master(&mut master, &mut buf) {
            MasterRead::Bytes(n) => {
                connected = true;
                fake.receive(&buf[..n]);
            }
            MasterRead::Quiet => {}
            // No one has the slave side open: the host went away, a new connection follows.
            MasterRead::NoHost => {
                if std::mem::take(&mut connected) {
                    fake.reconnect();
                }
                backlog.clear();
                drop(fake);
                std::thread::sleep(Duration::from_millis(2));
                continue;
            }
        }
        fake.advance(ticks);
        let out = fake.take_output();
        let sent = fake.take_sent();
        drop(fake);
        if !out.is_empty() {
            shared
                .faults
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .pass(&out, &mut backlog, &mut touched);
            if shared.log {
                log_packets(&touched, sent, &shared.sent);
            }
        }
        write_backlog(&mut master, &mut backlog);
        std::thread::sleep(Duration::from_micros(500));
    }
}

/// Logs the packets just built, each marked damaged if the link altered one of its bytes.
fn log_packets(touched: &[u8], sent: Vec<SentPacket>, log: &Mutex<Vec<LoggedPacket>>) {
    let mut log = log.lock().unwrap_or_else(PoisonError::into_inner);
    for packet in sent {
        let bytes = touched.get(packet.bytes.clone()).unwrap_or_default();
        let damaged = bytes.iter().any(|t| t & ALTERED != 0);
        log.push(LoggedPacket { packet, damaged });
    }
}

/// The fake Shimmers and the fake NAO, wired so that the infant sees the robot's kicks.
#[derive(Debug)]
pub struct ShimmerWorld {
    /// `DIR/shimmer0` …
    pub shimmers: Vec<ShimmerDevice>,
    /// `DIR/nao0`.
    pub nao: NaoDevice,
    infant: Option<SharedInfant>,
}

impl ShimmerWorld {
    /// Creates `dir` owner-only if missing and starts the devices in it.
    pub fn start(dir: &Path, setup: &ShimmerSetup) -> io::Result<ShimmerWorld> {
        let mut builder = std::fs::DirBuilder::new();
        builder.recursive(true);
        std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
        builder.create(dir)?;
        let infant: Option<SharedInfant> = setup
            .infant
            .as_ref()
            .map(|i| Arc::new(Mutex::new(KickingInfant::new(i, 0, setup.seed ^ 0x1AF0))));
        let shimmers = (0..setup.count.max(1))
            .map(|i| {
                ShimmerDevice::start(&dir.join(format!("shimmer{i}")), setup, i, infant.clone())
            })
            .collect::<io::Result<Vec<_>>>()?;
        let nao = NaoDevice::start(&dir.join("nao0"), setup.speed)?;
        if let Some(infant) = &infant {
            let infant = Arc::clone(infant);
            let watcher = MotionWatcher::new(move || {
                infant
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .robot_moved_now();
            });
            nao.robot()
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .watch_motions(watcher);
        }
        Ok(ShimmerWorld {
            shimmers,
            nao,
            infant,
        })
    }

    /// The links' paths, `shimmer0` first.
    pub fn paths(&self) -> Vec<PathBuf> {
        self.shimmers.iter().map(|s| s.path().to_owned()).collect()
    }

    /// Every kick of the simulated infant so far.
    pub fn kicks(&self) -> Vec<LoggedKick> {
        self.infant.as_ref().map_or_else(Vec::new, |i| {
            i.lock()
                .unwrap_or_else(PoisonError::into_inner)
                .kicks()
                .to_vec()
        })
    }

    /// Carries out one step of a fault script; the IMU's steps are the kicking leg's device.
    pub fn apply(&mut self, step: Step) -> io::Result<()> {
        match step {
            Step::UnplugImu => self.shimmers[0].unplug(),
            Step::PlugImu => self.shimmers[0].plug()?,
            Step::Burst(bytes) => self.shimmers[0].burst(bytes),
            Step::UnplugRobot => self.nao.unplug(),
            Step::PlugRobot => self.nao.plug()?,
            Step::StallRobot | Step::ReviveRobot => {
                let after = (step == Step::StallRobot).then_some(0);
                self.nao
                    .robot()
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .stall_after(after);
            }
        }
        Ok(())
    }
}
