//! The reward sent from the reader thread: the live side of the gate's decision taken ahead
//! ([`crate::pipeline::EarlyTerms`]).
//!
//! A slot the two threads share. The processing thread arms it, after processing the ring,
//! with the core's terms and the armed kick; the reader thread, after pushing each sample into
//! the ring, judges it on those terms and, where the gate will fire, sends the kick's Call
//! there and then: one wake-up between the sample's bytes and the robot's, not two. The core
//! then processes the sample, fires, and takes the kick that was sent instead of sending one
//! ([`super::robot::LiveRobot`]). Before anything but a sample moves the gate (the
//! experimenter's commands, the session's end) the processing thread takes the slot back;
//! if the reader fired meanwhile, the processing thread first processes the ring up to that
//! sample, so the kick is the core's as always.
//!
//! The slot is a flag and the contents a mutex guards, which neither thread ever waits on:
//! the reader only tries it (a sample it cannot judge voids nothing, the next one's counter
//! does: the terms follow the core sample by sample), and the processing thread spins on it
//! for as long as one judgement lasts (a few arithmetic steps, and a write the link takes
//! without waiting). No allocation.

use crate::pipeline::{EarlyTerms, ImuSample, Verdict};
use crate::session::record::unix_us;
use contingency_drivers::nao::{ArmedKick, NaoError};
use contingency_drivers::qi::connection::SendProgress;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, TryLockError};
use std::time::Instant;

/// A kick armed on the robot's connection, with the connection's generation.
pub(super) type HeldKick = (u64, ArmedKick);

/// A kick the reader sent.
#[derive(Debug)]
pub(super) struct FiredAhead {
    /// The kick, for the robot thread to finish and await.
    pub kick: HeldKick,
    /// Sensor time of the sample it was sent for, µs.
    pub trigger_us: u64,
    /// How far its send got.
    pub progress: Result<SendProgress, NaoError>,
    /// When the Call was written, µs since the Unix epoch.
    pub sent_unix_us: u64,
    /// From the decision to the Call written, µs.
    pub latency_us: u64,
}

/// What the slot holds: armed, terms and a kick; fired, what was sent.
#[derive(Debug, Default)]
struct Contents {
    terms: Option<EarlyTerms>,
    kick: Option<HeldKick>,
    fired: Option<FiredAhead>,
}

#[derive(Debug, Default)]
struct Slot {
    /// The sensor whose samples the armed terms judge, plus one; 0 while none are armed (the
    /// reader's look before it tries the mutex: other sensors' samples never move the gate).
    armed_for: AtomicU32,
    contents: Mutex<Contents>,
}

/// A new slot: the processing thread's end and the reader's.
pub(super) fn early_slot() -> (EarlyArm, EarlyJudge) {
    let slot = Arc::new(Slot::default());
    (
        EarlyArm {
            slot: Arc::clone(&slot),
        },
        EarlyJudge { slot },
    )
}

/// Where the slot stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SlotState {
    /// Nothing armed.
    Open,
    /// Terms armed for the reader.
    Armed,
    /// The reader sent the kick; the core has not taken it yet.
    Fired,
}

/// What taking the slot back found.
#[derive(Debug)]
pub(super) enum TakenBack {
    /// Nothing was armed.
    Nothing,
    /// The kick armed, not sent.
    Unfired(HeldKick),
    /// The kick the reader sent.
    Fired(FiredAhead),
}

/// The processing thread's end of the slot.
#[derive(Debug)]
pub(super) struct EarlyArm {
    slot: Arc<Slot>,
}

impl EarlyArm {
    /// Where the slot stands, the terms armed brought up to `terms` (the core's, now) if the
    /// core processed samples the reader never judged on them: samples it had pushed before
    /// they were armed. (Were they left, the reader would find the next sample's counter
    /// wrong and leave that sample to the core.)
    pub(super) fn catch_up(&mut self, terms: Option<EarlyTerms>) -> SlotState {
        let mut contents = self.contents();
        if contents.fired.is_some() {
            return SlotState::Fired;
        }
        match (contents.terms.as_mut(), terms) {
            (Some(armed), Some(now)) => {
                let ahead = now.last_counter.wrapping_sub(armed.last_counter);
                if ahead != 0 && ahead < 1 << 31 {
                    *armed = now;
                }
                SlotState::Armed
            }
            (Some(_), None) => SlotState::Armed,
            (None, _) => SlotState::Open,
        }
    }

    /// Arms the slot with `terms` and the kick `held` holds, if the slot is taken back
    /// ([`EarlyArm::take_back`]); else the kick stays where it was.
    pub(super) fn arm(&mut self, terms: EarlyTerms, held: &mut Option<HeldKick>) {
        let mut contents = self.contents();
        let taken_back = contents.kick.is_none() && contents.fired.is_none();
        if taken_back && let Some(kick) = held.take() {
            contents.terms = Some(terms);
            contents.kick = Some(kick);
            let sensor = u32::from(terms.target) + 1;
            self.slot.armed_for.store(sensor, Ordering::Release);
        }
    }

    /// Takes the slot back, waiting out a judgement under way: afterwards the reader fires
    /// nothing until the slot is armed again.
    pub(super) fn take_back(&mut self) -> TakenBack {
        let mut contents = self.contents();
        self.slot.armed_for.store(0, Ordering::Release);
        contents.terms = None;
        match (contents.fired.take(), contents.kick.take()) {
            (Some(fired), _) => TakenBack::Fired(fired),
            (None, Some(kick)) => TakenBack::Unfired(kick),
            (None, None) => TakenBack::Nothing,
        }
    }

    /// The contents, once the reader has finished judging a sample: spun for, not slept
    /// for (the reader holds them a few steps, or a write that does not wait; this thread
    /// yields if it was preempted on the way).
    fn contents(&self) -> MutexGuard<'_, Contents> {
        let mut spins = 0u32;
        loop {
            match self.slot.contents.try_lock() {
                Ok(contents) => return contents,
                Err(TryLockError::Poisoned(p)) => return p.into_inner(),
                Err(TryLockError::WouldBlock) => {
                    spins += 1;
                    if spins < 64 {
                        std::hint::spin_loop();
                    } else {
                        std::thread::yield_now();
                    }
                }
            }
        }
    }
}

/// The reader thread's end of the slot.
#[derive(Debug)]
pub(super) struct EarlyJudge {
    slot: Arc<Slot>,
}

impl EarlyJudge {
    /// Judges `sample`, just pushed into the ring, if terms are armed for its sensor; sends
    /// the kick where the gate will fire. Whether the kick's whole Call went (nothing is left
    /// for the robot thread to write). A sample the ring had no room for is never judged: the
    /// next one's counter voids the terms.
    #[inline]
    pub(super) fn judge(&mut self, sample: &ImuSample) -> bool {
        let Some(mut contents) = self.contents(sample.sensor_id) else {
            return false;
        };
        let verdict = contents
            .terms
            .as_mut()
            .map_or(Verdict::Void, |t| t.judge(sample));
        if verdict == Verdict::Pass {
            return false;
        }
        contents.terms = None;
        self.slot.armed_for.store(0, Ordering::Release);
        if verdict == Verdict::Fire
            && let Some(kick) = contents.kick.take()
        {
            let fired = send(kick, sample.t_us);
            let whole = matches!(fired.progress, Ok(SendProgress::Sent));
            contents.fired = Some(fired);
            return whole;
        }
        false
    }

    /// The contents, if terms are armed for `sensor` and the processing thread is not taking
    /// them back.
    #[inline]
    fn contents(&self, sensor: u16) -> Option<MutexGuard<'_, Contents>> {
        if self.slot.armed_for.load(Ordering::Acquire) != u32::from(sensor) + 1 {
            return None;
        }
        match self.slot.contents.try_lock() {
            Ok(contents) => Some(contents),
            Err(TryLockError::Poisoned(p)) => Some(p.into_inner()),
            Err(TryLockError::WouldBlock) => None,
        }
    }
}

/// Sends what the link takes of `kick`'s Call now, for the sample at `trigger_us`.
fn send(mut kick: HeldKick, trigger_us: u64) -> FiredAhead {
    let decided = Instant::now();
    let progress = kick.1.try_send();
    FiredAhead {
        kick,
        trigger_us,
        progress,
        sent_unix_us: unix_us(),
        latency_us: decided.elapsed().as_micros() as u64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::EarlyMovement;
    use contingency_drivers::nao::{KickTrajectory, Timeouts};
    use contingency_drivers::supervisor::RobotLink;
    use contingency_model::STANDARD_GRAVITY;
    use hw_sim::nao::{Robot, SharedRobot, serve};
    use std::net::TcpListener;
    use std::sync::Mutex;
    use std::sync::atomic::AtomicBool;
    use std::time::Duration;

    /// A fake NAO on loopback, and a link to it, prepared.
    fn robot() -> (RobotLink, SharedRobot) {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let endpoint = format!("tcp://{}", listener.local_addr().unwrap());
        let robot = Arc::new(Mutex::new(Robot::new(&endpoint, 50.0)));
        let served = Arc::clone(&robot);
        std::thread::spawn(move || serve(listener, served));
        let mut link = RobotLink::new(&endpoint, KickTrajectory::default(), Timeouts::default());
        link.wait_ready(Duration::from_secs(5)).unwrap();
        (link, robot)
    }

    fn kicks(robot: &SharedRobot) -> usize {
        let log = robot.lock().unwrap().log().to_vec();
        let kicks = log
            .iter()
            .filter(|c| c.call.starts_with("ALMotion.angleInterpolation"));
        kicks.count()
    }

    fn terms() -> EarlyTerms {
        EarlyTerms {
            target: 0,
            last_counter: 9,
            threshold_mps2: 5.0,
            floor_mps2: 3.0,
            gravity_mps2: STANDARD_GRAVITY,
            segment_end_us: u64::MAX,
            free_from_us: 0,
            movement: EarlyMovement::Idle,
        }
    }

    fn sample(counter: u32, signal: f32) -> ImuSample {
        ImuSample {
            sensor_id: 0,
            counter,
            t_us: u64::from(counter) * 7_812,
            accel: [0.0, 0.0, STANDARD_GRAVITY + signal],
            gyro: [0.0; 3],
        }
    }

    /// Waits for the fake NAO to have heard `n` kicks' Calls (a second at most).
    fn heard(robot: &SharedRobot, n: usize) -> usize {
        for _ in 0..100 {
            if kicks(robot) >= n {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        kicks(robot)
    }

    #[test]
    fn the_reader_sends_the_kick_at_the_crossing_and_the_processing_thread_gets_it_back() {
        let (mut link, robot) = robot();
        let (mut arm, mut judge) = early_slot();
        let mut held = Some((0, link.arm_kick().unwrap()));
        arm.arm(terms(), &mut held);
        assert!(held.is_none());
        assert_eq!(arm.catch_up(None), SlotState::Armed);
        judge.judge(&sample(10, 0.5));
        assert_eq!(
            arm.catch_up(Some(terms())),
            SlotState::Armed,
            "a resting sample"
        );
        judge.judge(&sample(11, 6.0));
        assert_eq!(arm.catch_up(None), SlotState::Fired);
        let TakenBack::Fired(fired) = arm.take_back() else {
            panic!("the reader fired");
        };
        assert_eq!(fired.trigger_us, sample(11, 0.0).t_us);
        assert!(matches!(fired.progress, Ok(SendProgress::Sent)));
        fired.kick.1.wait().unwrap();
        assert_eq!(heard(&robot, 1), 1);
        // Taken back before the crossing: the reader sends nothing, the kick comes back.
        let mut held = Some((0, link.arm_kick().unwrap()));
        arm.arm(terms(), &mut held);
        assert!(matches!(arm.take_back(), TakenBack::Unfired(_)));
        judge.judge(&sample(10, 6.0));
        assert!(matches!(arm.take_back(), TakenBack::Nothing));
        // A gap before the crossing: void, the kick stays for the core.
        let mut held = Some((0, link.arm_kick().unwrap()));
        arm.arm(terms(), &mut held);
        judge.judge(&sample(12, 6.0));
        assert_eq!(arm.catch_up(None), SlotState::Open);
        assert!(matches!(arm.take_back(), TakenBack::Unfired(_)));
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(kicks(&robot), 1);
    }

    #[test]
    fn lagging_terms_are_brought_up_to_the_cores_and_a_reader_ahead_is_left_alone() {
        let (mut link, _robot) = robot();
        let (mut arm, mut judge) = early_slot();
        let mut held = Some((0, link.arm_kick().unwrap()));
        arm.arm(terms(), &mut held);
        // The core processed 10 and 11, pushed before the terms were armed.
        let now = EarlyTerms {
            last_counter: 11,
            ..terms()
        };
        assert_eq!(arm.catch_up(Some(now)), SlotState::Armed);
        judge.judge(&sample(12, 0.5));
        // The reader is ahead of a core that has processed only 11: its terms stay.
        assert_eq!(arm.catch_up(Some(now)), SlotState::Armed);
        judge.judge(&sample(13, 0.5));
        assert_eq!(arm.catch_up(None), SlotState::Armed, "still in step at 13");
    }

    /// A reader judging while the processing thread takes the slot back and arms it again:
    /// every kick armed is sent once at most, and every one sent comes back to the
    /// processing thread.
    #[test]
    fn a_kick_is_sent_at_most_once_however_the_threads_interleave() {
        let (mut link, robot) = robot();
        let (mut arm, mut judge) = early_slot();
        let stop = Arc::new(AtomicBool::new(false));
        let s = Arc::clone(&stop);
        // The reader judges the crossing over and over; each round arms terms it fires on.
        let reader = std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                judge.judge(&sample(10, 6.0));
                std::thread::yield_now();
            }
        });
        let mut fired = 0;
        for round in 0..200 {
            let mut held = Some((0, link.arm_kick().unwrap()));
            arm.arm(terms(), &mut held);
            std::thread::sleep(Duration::from_micros(20 * (round % 4)));
            match arm.take_back() {
                TakenBack::Fired(f) => {
                    fired += 1;
                    f.kick.1.wait().unwrap();
                }
                TakenBack::Unfired(_) => {}
                TakenBack::Nothing => panic!("an armed kick went missing"),
            }
        }
        stop.store(true, Ordering::Relaxed);
        reader.join().unwrap();
        assert!(fired > 0, "the reader never fired");
        assert_eq!(heard(&robot, fired), fired);
    }
}
