//! The built-in simulator falling behind: when the session does not read the fake access
//! point's bytes within a second of simulated time, its buffer overflows and records are
//! lost (the world runs faster than this machine carries it). That is recorded as it
//! happens (`simulator_behind` in `events.jsonl`) and makes the session's data unreliable.

use crate::session::core::SessionCore;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// At most one event this often while the simulator stays behind.
const EVENT_EVERY: Duration = Duration::from_secs(1);

/// What the simulator has lost, and what the record was told of it.
pub(super) struct SimulatorWatch {
    overflowed: Option<Arc<AtomicU64>>,
    reported: u64,
    last_event: Option<Instant>,
}

impl SimulatorWatch {
    /// Watches the counter of the simulated access point's lost bytes, if there is one.
    pub(super) fn new(overflowed: Option<Arc<AtomicU64>>) -> SimulatorWatch {
        SimulatorWatch {
            overflowed,
            reported: 0,
            last_event: None,
        }
    }

    fn lost(&self) -> u64 {
        self.overflowed
            .as_ref()
            .map_or(0, |o| o.load(Ordering::Relaxed))
    }

    /// Records `simulator_behind` with the bytes lost since the last one, if any were (at
    /// most one event a second).
    pub(super) fn note(&mut self, core: &mut SessionCore) {
        let lost = self.lost();
        let due = self.last_event.is_none_or(|t| t.elapsed() >= EVENT_EVERY);
        if lost > self.reported && due {
            let detail = serde_json::json!({
                "lost_bytes": lost - self.reported,
                "lost_bytes_total": lost,
            });
            core.event("simulator_behind", detail);
            self.reported = lost;
            self.last_event = Some(Instant::now());
        }
    }

    /// Why the data cannot be trusted, if the simulator fell behind.
    pub(super) fn doubt(&self) -> Option<String> {
        let lost = self.lost();
        (lost > 0).then(|| {
            format!(
                "the simulator fell behind its speed: its access point lost {lost} bytes of \
                 records the session did not read in time (a lower --speed keeps up)"
            )
        })
    }
}
