//! The robot's side of a live session: a thread that keeps the link up and one kick armed
//! (encoded and registered ahead), and the processing thread's [`RobotPort`] that sends the
//! armed kick's Call the moment the gate fires.
//!
//! ```text
//! processing thread ──fired (SPSC)──► robot thread: finishes the send, waits for the end
//!        ▲   └── armed (SPSC) ◄────── kick armed on the prepared robot
//!        └────── ends (SPSC) ◄─────── kick ends
//! ```
//!
//! The processing thread writes what the link takes of the Call at once without waiting
//! (no lock waited for, no allocation; a robot that stopped reading cannot stall it); the
//! robot thread writes any rest, waits for the motion's end and arms the next kick.

use super::DeviceEvent;
use crate::session::kicks::{KickEnd, KickOrder, KickWall, RobotPort};
use crate::session::record::unix_us;
use contingency_drivers::nao::{ArmedKick, KickTiming, KickTrajectory, NaoError, Timeouts};
use contingency_drivers::qi::connection::SendProgress;
use contingency_drivers::supervisor::RobotLink;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

/// How long the robot may take to be ready before the session starts without it.
const ROBOT_START: Duration = Duration::from_secs(10);

/// A kick ordered by the processing thread, with how far its armed Call got.
struct Fired {
    order: KickOrder,
    /// The armed kick, and how far its send got (`None`: there was none armed).
    sent: Option<(ArmedKick, Result<SendProgress, NaoError>)>,
    sent_unix_us: u64,
    latency_us: u64,
}

/// The processing thread's side: a [`RobotPort`].
pub struct LiveRobot {
    /// Kicks the robot thread armed on the prepared robot, newest last.
    armed: rtrb::Consumer<ArmedKick>,
    fired: rtrb::Producer<Fired>,
    ends: rtrb::Consumer<KickEnd>,
    thread: std::thread::Thread,
}

impl RobotPort for LiveRobot {
    /// Sends what the link takes of the armed kick's Call now (the robot hears of the reward
    /// without waiting for the robot thread to wake); the robot thread then finishes the send
    /// if need be and waits for the motion's end. Without an armed kick (the robot is
    /// reconnecting) the robot thread tries the whole kick itself.
    fn kick(&mut self, order: KickOrder) {
        let mut armed = None;
        // The newest: an older one belongs to a connection that has since been replaced.
        while let Ok(kick) = self.armed.pop() {
            armed = Some(kick);
        }
        let sent = armed.map(|mut kick| {
            let progress = kick.try_send();
            (kick, progress)
        });
        let fired = Fired {
            order,
            sent,
            sent_unix_us: unix_us(),
            latency_us: order.ordered.elapsed().as_micros() as u64,
        };
        // Sixteen kicks cannot be outstanding: the gate allows one at a time.
        let _ = self.fired.push(fired);
        self.thread.unpark();
    }

    fn take_end(&mut self, _before_us: u64) -> Option<KickEnd> {
        self.ends.pop().ok()
    }
}

/// The robot thread, running; stopped (the robot rests) when dropped.
pub struct RobotSide {
    /// The processing thread's port.
    pub port: LiveRobot,
    first: mpsc::Receiver<Result<(), NaoError>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl RobotSide {
    /// Starts the robot thread on `address` for `kick`: it connects, prepares the robot
    /// (limits read, kick checked) and keeps it ready; its connection changes go to `events`.
    pub fn spawn(
        address: &str,
        kick: KickTrajectory,
        events: mpsc::Sender<DeviceEvent>,
    ) -> std::io::Result<RobotSide> {
        let (armed_tx, armed) = rtrb::RingBuffer::<ArmedKick>::new(4);
        let (fired, fired_rx) = rtrb::RingBuffer::<Fired>::new(16);
        let (ends_tx, ends) = rtrb::RingBuffer::<KickEnd>::new(16);
        let (first_tx, first) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let (address, thread_stop) = (address.to_owned(), Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name("robot".into())
            .spawn(move || {
                let mut link = RobotLink::new(&address, kick, Timeouts::default());
                let stopped = || thread_stop.load(Ordering::SeqCst);
                let ready = link.wait_ready_unless(ROBOT_START, stopped).map(drop);
                let _ = first_tx.send(ready.clone());
                let rings = RobotRings {
                    armed: armed_tx,
                    fired: fired_rx,
                    ends: ends_tx,
                };
                robot_loop(link, ready, rings, &thread_stop, &events);
            })?;
        Ok(RobotSide {
            port: LiveRobot {
                armed,
                fired,
                ends,
                thread: thread.thread().clone(),
            },
            first,
            stop,
            thread: Some(thread),
        })
    }

    /// Waits until the robot is ready or [`ROBOT_START`] passes. A kick the robot's limits
    /// forbid (or that is no trajectory) fails here, before any motion and before the session
    /// begins; a robot that is only not reachable yet is retried in the background (events
    /// say so).
    pub fn preflight(&self) -> Result<(), NaoError> {
        match self.first.recv() {
            Ok(Err(e @ (NaoError::OutOfLimits { .. } | NaoError::Trajectory(_)))) => Err(e),
            _ => Ok(()),
        }
    }
}

impl Drop for RobotSide {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        self.port.thread.unpark();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The robot thread's ends of the rings.
struct RobotRings {
    armed: rtrb::Producer<ArmedKick>,
    fired: rtrb::Consumer<Fired>,
    ends: rtrb::Producer<KickEnd>,
}

/// Tells the processing thread when the link's readiness changes.
struct Readiness<'a> {
    ready: bool,
    events: &'a mpsc::Sender<DeviceEvent>,
}

impl Readiness<'_> {
    fn report(&mut self, link: &RobotLink, why: Option<String>) {
        if link.is_ready() != self.ready {
            self.ready = link.is_ready();
            let _ = self.events.send(if self.ready {
                DeviceEvent::RobotReady
            } else {
                DeviceEvent::RobotDown(why.unwrap_or_default())
            });
        }
    }
}

/// Keeps the link up and a kick armed for the processing thread, waits for each kick's end
/// and reports it, until `stop`; then rests the robot.
fn robot_loop(
    mut link: RobotLink,
    first: Result<(), NaoError>,
    mut rings: RobotRings,
    stop: &AtomicBool,
    events: &mpsc::Sender<DeviceEvent>,
) {
    let ready = first.is_ok();
    let _ = events.send(match first {
        Ok(()) => DeviceEvent::RobotReady,
        Err(e) => DeviceEvent::RobotDown(e.to_string()),
    });
    let mut readiness = Readiness { ready, events };
    // Whether the processing thread holds a kick armed on the current connection.
    let mut armed_out = false;
    while !stop.load(Ordering::SeqCst) {
        if link.is_ready() && !armed_out {
            match link.arm_kick() {
                Ok(kick) => armed_out = rings.armed.push(kick).is_ok(),
                Err(e) => readiness.report(&link, Some(e.to_string())),
            }
        }
        let Ok(fired) = rings.fired.pop() else {
            // Orders unpark this thread; the timeout paces reconnection attempts.
            if link.is_ready() {
                std::thread::park_timeout(Duration::from_millis(500));
            } else {
                armed_out = false;
                let why = link.ensure().err().map(|e| e.to_string());
                readiness.report(&link, why);
                std::thread::park_timeout(Duration::from_millis(50));
            }
            continue;
        };
        armed_out &= fired.sent.is_none();
        let end = carry_out(&mut link, fired);
        if end.result != "ok" {
            tracing::warn!(kick = end.index, error = %end.result, "kick failed");
            readiness.report(&link, Some(end.result.clone()));
        } else {
            readiness.report(&link, None);
        }
        let _ = rings.ends.push(end);
    }
    let _ = link.rest();
}

/// Finishes a fired kick: the rest of its Call sent, its end awaited (or the whole kick done
/// here when none was armed).
fn carry_out(link: &mut RobotLink, fired: Fired) -> KickEnd {
    let index = fired.order.index;
    let (result, sent_unix_us, latency_us) = match fired.sent {
        Some((mut kick, progress)) => {
            let (result, latency_us) = match progress {
                Ok(SendProgress::Sent) => (kick.wait(), fired.latency_us),
                Ok(SendProgress::Partial) => {
                    let finished = kick.finish_send();
                    let latency = fired.order.ordered.elapsed().as_micros() as u64;
                    (finished.and_then(|()| kick.wait()), latency)
                }
                Err(e) => (Err(e), fired.latency_us),
            };
            link.kick_ended(&result);
            (result, fired.sent_unix_us, latency_us)
        }
        None => {
            let (at, latency) = (unix_us(), fired.order.ordered.elapsed());
            (link.reward_kick(), at, latency.as_micros() as u64)
        }
    };
    KickEnd {
        index,
        wall: Some(KickWall {
            sent_unix_us,
            ended_unix_us: unix_us(),
            latency_us,
        }),
        result: result_text(&result),
    }
}

fn result_text(result: &Result<KickTiming, NaoError>) -> String {
    match result {
        Ok(_) => "ok".into(),
        Err(e) => e.to_string(),
    }
}
