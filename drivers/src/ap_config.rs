//! What the host asks an access point for: the output rate and sensors, and how patient the
//! handshake and the reader are. The access-point driver and the LSL bridge both take it.

use crate::realtime::RealTime;
use contingency_protocol::imu::OutputRate;
use std::time::Duration;

/// What to ask the access point for.
#[derive(Debug, Clone, PartialEq)]
pub struct ApConfig {
    /// Output rate.
    pub rate: OutputRate,
    /// Sensors to stream; every paired one when `None`.
    pub sensors: Option<Vec<u16>>,
    /// No sample for this long while streaming means the device vanished.
    pub silence: Duration,
    /// How long to wait for the answer to a command before repeating it.
    pub answer_timeout: Duration,
    /// How often a command is sent before the handshake gives up.
    pub attempts: u32,
    /// Record every byte read, with its arrival time, into this pcapng capture.
    pub capture: Option<std::path::PathBuf>,
    /// The reader thread's scheduling: real-time when a reward waits on it (a session),
    /// normal otherwise.
    pub realtime: RealTime,
}

impl Default for ApConfig {
    fn default() -> ApConfig {
        ApConfig {
            rate: OutputRate::Hz128,
            sensors: None,
            silence: Duration::from_secs(1),
            answer_timeout: Duration::from_millis(300),
            attempts: 3,
            capture: None,
            realtime: RealTime::Off,
        }
    }
}
