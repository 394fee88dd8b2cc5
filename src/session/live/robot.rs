//! The robot's side of a live session: a thread that keeps the link up and one kick armed
//! (encoded and registered ahead), and the processing thread's [`RobotPort`], which writes the
//! armed kick's Call the moment the gate fires.
//!
//! ```text
//! processing thread ──fired (SPSC)──► robot thread: finishes the send,
//!   gate fires: the      ▲              waits for the motion's end,
//!   armed Call written   ├── armed (SPSC) ◄── arms the next kick
//!                        └── ends (SPSC) ◄─── the kick's end
//! ```
//!
//! The processing thread writes what the link takes of the Call at once without waiting (no
//! lock waited for, no allocation; a robot that stopped reading cannot stall it); the robot
//! thread writes any rest, waits for the motion's end and arms the next kick.

use super::device_events::DeviceEvent;
use crate::session::kicks::{KickEnd, KickOrder, KickWall, RobotPort};
use crate::session::record::unix_us;
use crate::session::rows::KickResult;
use contingency_drivers::nao::{ArmedKick, NaoError};
use contingency_drivers::qi::connection::{CallError, SendProgress};
use contingency_drivers::supervisor::RobotLink;
use contingency_drivers::wake::Wake;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

/// A kick ordered by the processing thread, with how far its armed Call got.
struct Fired {
    order: KickOrder,
    /// The armed kick, and how far its send got (`None`: there was none armed).
    sent: Option<(ArmedKick, Result<SendProgress, NaoError>)>,
    sent_unix_us: u64,
    latency_us: u64,
}

/// A kick armed on the robot's connection, with the connection's generation.
type HeldKick = (u64, ArmedKick);

/// The processing thread's side: a [`RobotPort`].
pub struct LiveRobot {
    /// Kicks the robot thread armed on the prepared robot, newest last, each with the
    /// connection's generation.
    armed: rtrb::Consumer<HeldKick>,
    /// The newest kick armed.
    held: Option<HeldKick>,
    /// A kick fired whose whole Call was written, not yet told to the robot thread.
    unpark_due: bool,
    fired: rtrb::Producer<Fired>,
    ends: rtrb::Consumer<KickEnd>,
    thread: std::thread::Thread,
    shared: Arc<Shared>,
}

/// What the processing thread and the robot thread both see.
#[derive(Debug, Default)]
struct Shared {
    stop: AtomicBool,
    /// The experimenter asked the robot to rest (until the next kick or `wake`).
    rest: AtomicBool,
    /// Bumped when the robot rests: a kick armed before belongs to a closed connection.
    generation: AtomicU64,
}

impl RobotPort for LiveRobot {
    /// Writes what the link takes of the armed kick's Call now (the robot hears of the reward
    /// without waiting for the robot thread to wake); the robot thread then finishes the send
    /// if need be and waits for the motion's end. Without an armed kick (the robot is
    /// reconnecting, or resting) the robot thread tries the whole kick itself. A Call that
    /// went whole leaves the robot thread asleep until [`LiveRobot::hand_over`]: it has
    /// nothing to do before the motion's end, and woken at once it is a third thread wanting
    /// a CPU while the Call travels (beside a busy process it made the reward's p50 20 µs
    /// slower; BENCHMARKS.md, "One sender").
    fn kick(&mut self, order: KickOrder) {
        let sent = self.usable_kick().map(|(_, mut kick)| {
            let progress = kick.try_send();
            (kick, progress)
        });
        let fired = Fired {
            order,
            sent,
            sent_unix_us: unix_us(),
            latency_us: order.ordered.elapsed().as_micros() as u64,
        };
        let whole = matches!(fired.sent, Some((_, Ok(SendProgress::Sent))));
        // Sixteen kicks cannot be outstanding: the gate allows one at a time.
        let _ = self.fired.push(fired);
        self.unpark_due = whole;
        if !whole {
            self.thread.unpark();
        }
    }

    fn take_end(&mut self, _before_us: u64) -> Option<KickEnd> {
        self.ends.pop().ok()
    }
}

impl LiveRobot {
    /// Wakes the robot thread for a kick whose whole Call was written, if there is one: at the
    /// processing thread's next wake-up (the next read, or its idle timeout), long before the
    /// motion's end.
    pub(super) fn hand_over(&mut self) {
        if std::mem::take(&mut self.unpark_due) {
            self.thread.unpark();
        }
    }

    /// The newest armed kick, if the robot is not resting; one of a connection since
    /// replaced is dropped.
    fn usable_kick(&mut self) -> Option<HeldKick> {
        while let Ok(kick) = self.armed.pop() {
            self.held = Some(kick);
        }
        let generation = self.shared.generation.load(Ordering::Acquire);
        self.held = self.held.take().filter(|(g, _)| *g == generation);
        if self.shared.rest.load(Ordering::Acquire) {
            return None;
        }
        self.held.take()
    }
}

/// The robot thread, running; stopped (the robot rests) when dropped.
pub struct RobotSide {
    /// The processing thread's port.
    pub port: LiveRobot,
    first: mpsc::Receiver<Result<(), NaoError>>,
    thread: Option<JoinHandle<()>>,
}

impl RobotSide {
    /// Starts the robot thread on `link` (not connected yet): it connects, prepares the
    /// robot (limits read, kick checked) within `ready_within`, then keeps it ready; its
    /// connection changes go to `events`.
    pub fn spawn(
        link: RobotLink,
        ready_within: Duration,
        events: mpsc::Sender<DeviceEvent>,
        processing: Arc<Wake>,
    ) -> std::io::Result<RobotSide> {
        let (armed_tx, armed) = rtrb::RingBuffer::<HeldKick>::new(4);
        let (fired, fired_rx) = rtrb::RingBuffer::<Fired>::new(16);
        let (ends_tx, ends) = rtrb::RingBuffer::<KickEnd>::new(16);
        let (first_tx, first) = mpsc::channel();
        let shared = Arc::new(Shared::default());
        let thread_shared = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("robot".into())
            .spawn(move || {
                let mut link = link;
                let stopped = || thread_shared.stop.load(Ordering::SeqCst);
                let ready = link.wait_ready_unless(ready_within, stopped).map(drop);
                let _ = first_tx.send(ready.clone());
                let rings = RobotRings {
                    armed: armed_tx,
                    fired: fired_rx,
                    ends: ends_tx,
                    processing,
                };
                robot_loop(link, ready, rings, &thread_shared, &events);
            })?;
        Ok(RobotSide {
            port: LiveRobot {
                armed,
                held: None,
                unpark_due: false,
                fired,
                ends,
                thread: thread.thread().clone(),
                shared,
            },
            first,
            thread: Some(thread),
        })
    }

    /// Rests the robot as soon as no kick is in flight; it wakes for the next kick, or at
    /// [`RobotSide::wake`].
    pub fn rest(&self) {
        self.port.shared.rest.store(true, Ordering::Release);
        self.port.thread.unpark();
    }

    /// Wakes a rested robot (prepared again, ready for the next kick).
    pub fn wake(&self) {
        self.port.shared.rest.store(false, Ordering::Release);
        self.port.thread.unpark();
    }

    /// Waits until the robot is ready, or why it is not: not reachable within the time
    /// given, an address that is none, unusable credentials, a kick its limits forbid. The
    /// session's preflight, before any motion and before the baseline; a robot that is not
    /// ready keeps being tried in the background (events say when it is).
    pub fn preflight(&self) -> Result<(), NaoError> {
        self.first.recv().unwrap_or(Ok(()))
    }
}

impl Drop for RobotSide {
    fn drop(&mut self) {
        self.port.shared.stop.store(true, Ordering::SeqCst);
        self.port.thread.unpark();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The robot thread's ends of the rings.
struct RobotRings {
    armed: rtrb::Producer<HeldKick>,
    fired: rtrb::Consumer<Fired>,
    ends: rtrb::Producer<KickEnd>,
    /// Woken for each end (it may be sleeping through a still leg's samples).
    processing: Arc<Wake>,
}

/// Tells the processing thread when the link's readiness changes: ready, down (the link
/// lost), stalled (connected, but a kick had no answer in time).
struct Readiness<'a> {
    ready: bool,
    stalled: bool,
    events: &'a mpsc::Sender<DeviceEvent>,
}

impl Readiness<'_> {
    fn report(&mut self, link: &RobotLink, why: Option<NaoError>) {
        if link.is_ready() != self.ready {
            self.ready = link.is_ready();
            self.stalled = false;
            let _ = self.events.send(if self.ready {
                DeviceEvent::RobotReady
            } else {
                DeviceEvent::RobotDown(why)
            });
        }
    }

    /// How a kick ended (`failed`: why, if it did): a timeout on a live link is a stall; the
    /// next kick that ends well after one says the robot is ready again.
    fn kick_ended(&mut self, link: &RobotLink, failed: Option<NaoError>) {
        let timed_out = matches!(failed, Some(NaoError::Call(CallError::Timeout { .. })));
        if timed_out && link.is_ready() && !self.stalled {
            self.stalled = true;
            let _ = self.events.send(DeviceEvent::RobotStalled(failed));
            return self.report(link, None);
        }
        if failed.is_none() && self.stalled {
            self.stalled = false;
            let _ = self.events.send(DeviceEvent::RobotReady);
        }
        self.report(link, failed);
    }
}

/// Keeps the link up and a kick armed for the processing thread, waits for each kick's end
/// and reports it, until `stop`; then rests the robot. Asked to rest, it rests the robot
/// between kicks and leaves the link down until a kick or a wake.
fn robot_loop(
    mut link: RobotLink,
    first: Result<(), NaoError>,
    mut rings: RobotRings,
    shared: &Shared,
    events: &mpsc::Sender<DeviceEvent>,
) {
    let ready = first.is_ok();
    let _ = events.send(match first {
        Ok(()) => DeviceEvent::RobotReady,
        Err(e) => DeviceEvent::RobotDown(Some(e)),
    });
    let mut readiness = Readiness {
        ready,
        stalled: false,
        events,
    };
    // Whether the processing thread holds a kick armed on the current connection.
    let mut armed_out = false;
    let mut rested = false;
    while !shared.stop.load(Ordering::SeqCst) {
        let want_rest = shared.rest.load(Ordering::Acquire);
        if want_rest && !rested {
            shared.generation.fetch_add(1, Ordering::AcqRel);
            let _ = link.rest();
            (rested, armed_out) = (true, false);
            // Prepared again later (a wake or a kick), it is reported ready.
            readiness.ready = false;
            let _ = events.send(DeviceEvent::RobotRested);
        }
        rested &= want_rest;
        if link.is_ready() && !armed_out {
            let generation = shared.generation.load(Ordering::Acquire);
            match link.arm_kick() {
                Ok(kick) => armed_out = rings.armed.push((generation, kick)).is_ok(),
                Err(e) => readiness.report(&link, Some(e)),
            }
        }
        let Ok(fired) = rings.fired.pop() else {
            // A robot that went away between kicks is down now, not at the next kick.
            if let Err(e) = link.check() {
                armed_out = false;
                readiness.report(&link, Some(e));
                continue;
            }
            // Orders unpark this thread; the timeout paces reconnection attempts.
            if link.is_ready() || rested {
                std::thread::park_timeout(Duration::from_millis(500));
            } else {
                armed_out = false;
                let why = link.ensure().err();
                readiness.report(&link, why);
                std::thread::park_timeout(Duration::from_millis(50));
            }
            continue;
        };
        armed_out &= fired.sent.is_none();
        // A kick wakes a rested robot (the kick prepares it again).
        shared.rest.store(false, Ordering::Release);
        rested = false;
        let (end, failed) = carry_out(&mut link, fired);
        if let Some(e) = &failed {
            tracing::warn!(kick = end.index, error = %e, "kick failed");
        }
        readiness.kick_ended(&link, failed);
        let _ = rings.ends.push(end);
        // At once, not at the next read: the end is dated by the last sample processed.
        rings.processing.wake();
    }
    let _ = link.rest();
}

/// Finishes a fired kick: the rest of its Call sent, its end awaited (or the whole kick done
/// here when none was armed). Returns its end and why it failed, if it did.
fn carry_out(link: &mut RobotLink, fired: Fired) -> (KickEnd, Option<NaoError>) {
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
    let failed = result.err();
    let end = KickEnd {
        index,
        wall: Some(KickWall {
            sent_unix_us,
            ended_unix_us: unix_us(),
            latency_us,
        }),
        result: match &failed {
            None => KickResult::Ok,
            Some(e) => KickResult::Failed(e.to_string()),
        },
    };
    (end, failed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::rows::KickKind;
    use contingency_drivers::nao::{KickTrajectory, Timeouts};
    use hw_sim::nao::{Robot, SharedRobot, serve};
    use std::net::TcpListener;
    use std::sync::Mutex;
    use std::time::Instant;

    /// A fake NAO on loopback, and the robot thread started on a link to it, ready.
    fn robot_side() -> (RobotSide, SharedRobot, mpsc::Receiver<DeviceEvent>) {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let endpoint = format!("tcp://{}", listener.local_addr().unwrap());
        let robot = Arc::new(Mutex::new(Robot::new(&endpoint, 50.0)));
        let served = Arc::clone(&robot);
        std::thread::spawn(move || serve(listener, served));
        let link = RobotLink::new(&endpoint, KickTrajectory::default(), Timeouts::default());
        let (events, heard) = mpsc::channel();
        let wake = Arc::new(Wake::new().unwrap());
        let side = RobotSide::spawn(link, Duration::from_secs(5), events, wake).unwrap();
        side.preflight().unwrap();
        (side, robot, heard)
    }

    fn motions(robot: &SharedRobot) -> usize {
        let log = robot.lock().unwrap().log().to_vec();
        let calls = log.iter().map(|c| c.call.as_str());
        calls
            .filter(|c| c.starts_with("ALMotion.angleInterpolation"))
            .count()
    }

    fn order(index: u32) -> KickOrder {
        KickOrder {
            index,
            kind: KickKind::Reward,
            trigger_us: u64::from(index) * 1_000_000,
            ordered: Instant::now(),
        }
    }

    /// The kick's end, within five seconds.
    fn end(side: &mut RobotSide) -> KickEnd {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            if let Some(end) = side.port.take_end(u64::MAX) {
                return end;
            }
            assert!(Instant::now() < deadline, "no kick end");
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Every kick ordered is sent once: by the processing thread's port when one is armed, by
    /// the robot thread when none is (the robot rested, or its connection replaced), never
    /// by both; each comes back as one end.
    #[test]
    fn each_kick_ordered_reaches_the_robot_once_and_ends_once() {
        let (mut side, robot, _events) = robot_side();
        for index in 0..12 {
            // Every third kick finds the robot resting: no kick armed for this connection.
            if index % 3 == 2 {
                side.rest();
                std::thread::sleep(Duration::from_millis(30));
            }
            side.port.kick(order(index));
            side.port.hand_over();
            let end = end(&mut side);
            assert_eq!(end.index, index);
            assert_eq!(end.result, KickResult::Ok, "kick {index}");
            if index % 3 == 2 {
                side.wake();
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(motions(&robot), 12);
        assert!(side.port.take_end(u64::MAX).is_none(), "an end twice");
    }
}
