//! The simulated world of a session: the fake access point (with the simulated infant wearing
//! its sensors) and the fake NAO, on ptys in one directory, wired so that the infant sees the
//! robot's reward kicks, and the faults a script asks for carried out on them.

use crate::devices::{ImuDevice, ImuSetup, NaoDevice};
use crate::script::Step;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::PoisonError;

/// The two devices.
#[derive(Debug)]
pub struct SimWorld {
    /// `DIR/imu0`.
    pub imu: ImuDevice,
    /// `DIR/nao0`.
    pub nao: NaoDevice,
    dir: PathBuf,
}

impl SimWorld {
    /// Creates `dir` owner-only if missing and starts both devices in it.
    pub fn start(dir: &Path, setup: ImuSetup) -> io::Result<SimWorld> {
        let mut builder = std::fs::DirBuilder::new();
        builder.recursive(true);
        std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
        builder.create(dir)?;
        let speed = setup.speed;
        let imu = ImuDevice::start(&dir.join("imu0"), setup)?;
        let nao = NaoDevice::start(&dir.join("nao0"), speed)?;
        if let Some(watcher) = imu.reward_watcher() {
            nao.robot()
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .watch_motions(watcher);
        }
        Ok(SimWorld {
            imu,
            nao,
            dir: dir.to_owned(),
        })
    }

    /// The directory holding the links.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Carries out one step of a fault script.
    pub fn apply(&mut self, step: Step) -> io::Result<()> {
        match step {
            Step::UnplugImu => self.imu.unplug(),
            Step::PlugImu => self.imu.plug()?,
            Step::UnplugRobot => self.nao.unplug(),
            Step::PlugRobot => self.nao.plug()?,
            Step::StallRobot => self.stall(Some(0)),
            Step::ReviveRobot => self.stall(None),
            Step::Burst(bytes) => self.imu.burst(bytes),
        }
        Ok(())
    }

    fn stall(&self, after: Option<u64>) {
        self.nao
            .robot()
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .stall_after(after);
    }
}
