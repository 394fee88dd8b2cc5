//! What the device threads tell the processing thread (rare: allocation is fine), and how
//! each becomes an event of the record.

use crate::session::core::SessionCore;
use crate::session::events::RobotState;
use contingency_drivers::imu_ap::ApEvent;
use contingency_drivers::nao::NaoError;

/// Events from the device threads to the processing thread.
pub(crate) enum DeviceEvent {
    /// The access point's driver.
    Imu(ApEvent),
    /// The robot is prepared: kicks go out.
    RobotReady,
    /// The robot's link is down (why, where the driver said).
    RobotDown(Option<NaoError>),
    /// Connected, but a kick had no answer in time (the kick's error).
    RobotStalled(Option<NaoError>),
    /// Rested at the experimenter's word.
    RobotRested,
}

/// The reason an event records: what the driver said, or nothing.
fn reason(error: Option<NaoError>) -> String {
    error.map(|e| e.to_string()).unwrap_or_default()
}

/// Records a device event and logs it; the robot's state follows it.
pub(crate) fn note_event(core: &mut SessionCore, event: DeviceEvent, robot: &mut RobotState) {
    let (name, detail) = match event {
        DeviceEvent::Imu(ApEvent::Streaming {
            sensors,
            reopened,
            adapter,
            ..
        }) => {
            tracing::info!(?sensors, reopened, ?adapter, "IMU streaming");
            let mut detail = serde_json::json!({"sensors": sensors, "reopened": reopened});
            if let Some(adapter) = adapter {
                detail["adapter"] = serde_json::json!(adapter);
            }
            ("imu_streaming", detail)
        }
        DeviceEvent::Imu(ApEvent::Lost { reason }) => {
            tracing::warn!(%reason, "IMU access point lost");
            let detail = serde_json::json!({"reason": reason.to_string()});
            ("imu_lost", detail)
        }
        DeviceEvent::Imu(ApEvent::Retrying { reason }) => {
            tracing::debug!(%reason, "IMU reopen failed");
            let detail = serde_json::json!({"reason": reason.to_string()});
            ("imu_retrying", detail)
        }
        DeviceEvent::RobotReady => {
            *robot = RobotState::Ready;
            tracing::info!("robot ready");
            ("robot_ready", serde_json::json!({}))
        }
        DeviceEvent::RobotDown(why) => {
            *robot = RobotState::Down;
            let reason = reason(why);
            tracing::warn!(%reason, "robot link down");
            ("robot_down", serde_json::json!({"reason": reason}))
        }
        DeviceEvent::RobotRested => {
            *robot = RobotState::Resting;
            tracing::info!("robot resting");
            ("robot_rested", serde_json::json!({}))
        }
        DeviceEvent::RobotStalled(why) => {
            *robot = RobotState::Stalled;
            let reason = reason(why);
            tracing::warn!(%reason, "robot stalled");
            ("robot_stalled", serde_json::json!({"reason": reason}))
        }
    };
    core.event(name, detail);
}
