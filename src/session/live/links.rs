//! What the observers were last told of the devices' links: the robot's state when it
//! changes, the sensors' rates and losses once a second (outside the sample path: the totals
//! are a snapshot of the reader's counters).

use super::imu::ImuSide;
use crate::session::core::SessionCore;
use crate::session::events::{MAX_SENSORS, RobotState, SensorStat, SessionEvent};
use std::time::Instant;

/// The links as the observers were last told of them.
pub(super) struct Links {
    at: Instant,
    frames: [u64; MAX_SENSORS],
    robot: Option<(RobotState, bool)>,
}

impl Links {
    pub(super) fn new() -> Links {
        Links {
            at: Instant::now(),
            frames: [0; MAX_SENSORS],
            robot: None,
        }
    }

    /// Tells the observers of the robot's state when it changed, and of the sensors' links
    /// once a second (outside the sample path: the totals are a snapshot of the reader's
    /// counters).
    pub(super) fn publish(&mut self, core: &mut SessionCore, imu: &ImuSide, robot: RobotState) {
        if !core.observed() {
            return;
        }
        let now = (robot, core.kick_in_flight());
        if self.robot != Some(now) {
            self.robot = Some(now);
            core.emit(|| SessionEvent::Robot {
                state: robot,
                kicking: now.1,
            });
        }
        let elapsed = self.at.elapsed().as_secs_f64();
        if elapsed < 1.0 {
            return;
        }
        self.at = Instant::now();
        let totals = imu.driver.totals();
        let mut stats = [SensorStat::default(); MAX_SENSORS];
        let n = totals.sensors.len().min(MAX_SENSORS);
        for (i, t) in totals.sensors.iter().take(n).enumerate() {
            let sent = (t.frames + t.gaps).max(1);
            stats[i] = SensorStat {
                id: t.id,
                rate_hz: t.frames.saturating_sub(self.frames[i]) as f64 / elapsed,
                gaps: t.gaps,
                loss_share: t.gaps as f64 / sent as f64,
                battery_pct: t.battery_pct,
                rssi_dbm: t.rssi_dbm,
            };
            self.frames[i] = t.frames;
        }
        core.emit(|| SessionEvent::Sensors { n, stats });
    }
}
