//! The space a session's record needs, looked at before the baseline: a session that would
//! fill its disk partway is refused while no infant has begun.
//!
//! The estimate is the capture's and the rows' bytes per sample, measured (a 4-sensor,
//! 128 Hz simulated session: 79 bytes a sample in `imu.pcapng`, the rows a few more; taken as
//! [`BYTES_PER_SAMPLE`]), × the sensors × their rate × the protocol's planned length, with a
//! [`MARGIN`] for pauses and the files replaced at each sync, plus the space the record holds
//! back for closing after a failure.

use super::RunError;
use crate::session::config::SessionConfig;
use crate::session::manifest::RESERVE_BYTES;
use crate::session::streams::Streams;
use std::path::Path;

/// Bytes of the record per sample processed.
pub const BYTES_PER_SAMPLE: f64 = 100.0;

/// Times the estimate asked for.
pub const MARGIN: f64 = 1.5;

/// The bytes the record of a session over `streams` with `config` is expected to need.
pub fn needed_bytes(config: &SessionConfig, streams: &Streams) -> u64 {
    let kick_s = f64::from(config.robot.kick.duration_s());
    let seconds = config.phases.planned_s(kick_s);
    let samples = seconds * f64::from(streams.rate_hz) * streams.sensors.len() as f64;
    (samples * BYTES_PER_SAMPLE * MARGIN) as u64 + RESERVE_BYTES
}

/// Refuses a record in `dir` whose filesystem has less free space than the session needs.
pub(super) fn check(dir: &Path, config: &SessionConfig, streams: &Streams) -> Result<(), RunError> {
    let needed = needed_bytes(config, streams);
    let stat = nix::sys::statvfs::statvfs(dir).map_err(|e| RunError::DiskUnknown {
        dir: dir.to_owned(),
        source: std::io::Error::from(e),
    })?;
    let available = stat.blocks_available() * stat.fragment_size();
    if available < needed {
        return Err(RunError::DiskSpace {
            dir: dir.to_owned(),
            needed,
            available,
        });
    }
    Ok(())
}
