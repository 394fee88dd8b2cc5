//! The sensors a session processes: which stream, which of them is the rewarded leg, at
//! what rate. Chosen once the access point streams (or from a record), before the core.

/// The sensors a session processes.
#[derive(Debug, Clone, PartialEq)]
pub struct Streams {
    /// Sensor ids, in the order they stream.
    pub sensors: Vec<u16>,
    /// The rewarded leg's.
    pub target: u16,
    /// Output rate, Hz.
    pub rate_hz: f32,
}

/// The rewarded leg's sensor does not stream.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("detector.target_sensor {target} is not streaming (sensors: {sensors:?})")]
pub struct TargetNotStreaming {
    /// The sensor asked for.
    pub target: u16,
    /// Those streaming.
    pub sensors: Vec<u16>,
}

impl Streams {
    /// The streams of `sensors` at `rate_hz`, rewarding `target_sensor` (0: the first one).
    pub fn choose(
        sensors: Vec<u16>,
        target_sensor: u16,
        rate_hz: f32,
    ) -> Result<Streams, TargetNotStreaming> {
        let target = match target_sensor {
            0 => sensors.first().copied(),
            id => sensors.contains(&id).then_some(id),
        };
        match target {
            Some(target) => Ok(Streams {
                sensors,
                target,
                rate_hz,
            }),
            None => Err(TargetNotStreaming {
                target: target_sensor,
                sensors,
            }),
        }
    }
}
