//! Why a live session could not run.

use crate::session::record_error::RecordError;
use crate::session::setup::SetupError;
use contingency_drivers::imu_ap::StartError;
use contingency_drivers::nao::NaoError;
use contingency_drivers::transport::AddressError;
use std::path::PathBuf;

/// Why a session could not run (or its record could not be kept).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A setting, profile, policy or the record.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// The record's directory could not be made.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The record's filesystem has less free space than the session needs.
    #[error(
        "{dir}: the session's record needs about {} (the capture and rows of the planned \
         protocol, with a margin) and its filesystem has {} free: free some space, choose \
         another --out, or pass --ignore-disk-space",
        mb(*needed),
        mb(*available)
    )]
    DiskSpace {
        /// The record's directory.
        dir: PathBuf,
        /// Bytes the estimate needs.
        needed: u64,
        /// Bytes free for this user.
        available: u64,
    },
    /// The free space could not be read.
    #[error("cannot read the free space of {dir}: {source} (--ignore-disk-space skips this)")]
    DiskUnknown {
        /// The record's directory.
        dir: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The record's directory is another session's, or not empty.
    #[error(transparent)]
    Directory(#[from] crate::session::dir_lock::LockError),
    /// A speed factor outside (0, `max`], the fastest the simulator keeps up with.
    #[error(
        "--speed {speed} is not above 0 and at most {max}: faster, the simulator's link cannot \
         keep up and records are lost (docs/session.md, \"Speed\")"
    )]
    Speed {
        /// The speed asked for.
        speed: f64,
        /// The fastest allowed.
        max: f64,
    },
    /// The simulator could not start.
    #[error("cannot start the simulator's devices: {0}")]
    Simulator(#[source] std::io::Error),
    /// A thread of the session could not be started.
    #[error("cannot start a session thread: {0}")]
    Thread(#[source] std::io::Error),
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
    /// The LSL streams named could not be read.
    #[error("cannot read the LSL streams {address}: {source}")]
    Lsl {
        /// Their address.
        address: String,
        /// Why.
        source: Box<contingency_drivers::lsl::ap::LslStreamError>,
    },
    /// The Shimmers named could not be read (checked before the session begins).
    #[error("cannot read the Shimmers {address}: {source}")]
    Shimmer {
        /// Their address.
        address: String,
        /// Why.
        source: Box<contingency_drivers::shimmer::ap::ShimmerStreamError>,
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

/// Bytes as MB with one decimal.
fn mb(bytes: u64) -> String {
    format!("{:.1} MB", bytes as f64 / 1e6)
}
