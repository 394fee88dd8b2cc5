//! The processing thread's loop of a live session: samples through the core, the devices'
//! events recorded, the experimenter's commands carried out, until the protocol ends.

use super::device_events::{DeviceEvent, note_event};
use super::imu::ImuSide;
use super::links::Links;
use super::robot::RobotSide;
use super::sim_watch::SimulatorWatch;
use super::status::StatusLine;
use crate::session::control::Command;
use crate::session::core::SessionCore;
use crate::session::events::RobotState;
use crate::session::kicks::RobotPort;
use crate::session::phases::Phase;
use crate::session::setup::{Ending, SessionPlan};
use crate::session::steering::{Acted, Request, SteeringInbox};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The processing thread wakes at least this often (for Ctrl-C and the status line).
const IDLE_WAKE: Duration = Duration::from_millis(50);

/// The processing thread's view of the devices while the session runs.
pub(super) struct Live<'a> {
    pub(super) imu: &'a mut ImuSide,
    pub(super) robot: &'a mut RobotSide,
    pub(super) events: &'a [mpsc::Receiver<DeviceEvent>],
    pub(super) steering: &'a SteeringInbox,
    pub(super) robot_state: RobotState,
    /// What the observers were last told of the links.
    pub(super) links: Links,
    /// The built-in simulator falling behind, if it runs.
    pub(super) simulator: SimulatorWatch,
}

impl Live<'_> {
    /// Processes samples and device events until the protocol ends, a record write fails or
    /// `stop` is set; returns how it ended.
    pub(super) fn process(
        &mut self,
        core: &mut SessionCore,
        mut status: StatusLine,
        stop: &AtomicBool,
    ) -> Ending {
        let ended = loop {
            self.robot.port.hand_over();
            self.drain(core);
            core.sync_if_pending();
            for event in self.events.iter().flat_map(mpsc::Receiver::try_iter) {
                note_event(core, event, &mut self.robot_state);
            }
            self.links.publish(core, self.imu, self.robot_state);
            self.simulator.note(core);
            let end_requested = self.steering.waiting().any(|r| self.act(core, r));
            if end_requested {
                break Ending::interrupted("the experimenter ended it");
            }
            if let Some(e) = core.take_error() {
                break Ending::failed(format!("record write failed: {e}"));
            }
            if let Some(e) = self.imu.capture_failure() {
                break Ending::failed(e);
            }
            if core.phase() == Phase::Done {
                break Ending::completed();
            }
            if stop.load(Ordering::SeqCst) {
                break Ending::interrupted("stopped by a signal (Ctrl-C, SIGTERM or SIGHUP)");
            }
            status.show(&core.status(), self.robot_state);
            let samples = &self.imu.samples;
            self.steering
                .processing()
                .wait(IDLE_WAKE, || !samples.is_empty());
        };
        status.clear();
        tracing::info!(ended = %ended.ended, reason = ?ended.reason, "session ending");
        ended
    }

    /// Processes the samples waiting in the ring.
    fn drain(&mut self, core: &mut SessionCore) {
        while let Some(sample) = self.imu.samples.pop() {
            core.on_sample(&sample, &mut self.robot.port);
        }
    }

    /// Carries out the experimenter's request and answers it; whether it ends the session.
    fn act(&mut self, core: &mut SessionCore, request: Request) -> bool {
        let command = request.command.clone();
        if let Err(refused) = core.control(&command) {
            request.answer(Err(refused.into()));
            return false;
        }
        tracing::info!(%command, "experimenter");
        match command {
            Command::Rest => self.robot.rest(),
            Command::Resume => self.robot.wake(),
            _ => {}
        }
        let s = core.status();
        request.answer(Ok(Acted {
            event: command.event(),
            elapsed_s: s.elapsed_s,
            phase: s.phase,
        }));
        command == Command::End
    }

    /// Lets a kick in flight end (it is the infant's reward) before the robot rests.
    pub(super) fn let_kick_end(&mut self, core: &mut SessionCore, plan: &SessionPlan, speed: f64) {
        let kick_s = f64::from(plan.config.robot.kick.duration_s());
        let deadline =
            Instant::now() + Duration::from_secs_f64(kick_s / speed) + Duration::from_secs(4);
        while core.kick_in_flight() && Instant::now() < deadline {
            self.robot.port.hand_over();
            while let Some(end) = self.robot.port.take_end(u64::MAX) {
                core.take_late_end(end);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}
