//! What a session tells the world, in one vocabulary: every decision of the core (a
//! movement and its outcome, a kick ordered or ended, a segment closed and the threshold of
//! the next, the events `events.jsonl` records) and what the live session sees of its
//! devices (the robot's state, the sensors' links), each emitted once to every
//! [`Observer`].
//!
//! The session knows nothing of who observes: the command that runs it (`cli/run.rs`,
//! `cli/replay.rs`) hands in the dashboard's and the LSL markers' observers, which convert
//! each event to their own shapes. An observer is called on the processing thread, between
//! two samples: it must not block, and one that hands events to a thread of its own does so
//! through a wait-free ring (as both observers do), so the sample path takes no lock.

use super::kicks::KickOrder;
use super::phases::Phase;
use super::rows::{MovementRow, RewardRow, SegmentRow};
use crate::adaptation::agent::STATES;
use crate::pipeline::RewardCommand;

/// Sensors a [`SessionEvent::Sensors`] holds.
pub const MAX_SENSORS: usize = 8;

/// The live status: the terminal's line and the dashboard's header.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status {
    /// The phase.
    pub phase: Phase,
    /// Sensor time left in the phase, s (`None` when it waits on the robot).
    pub left_s: Option<f64>,
    /// The contingency segment, from 0.
    pub segment: Option<u32>,
    /// Level and θ of the segment.
    pub level: Option<(usize, f32)>,
    /// Movements of the rewarded leg so far.
    pub movements: u64,
    /// Reward kicks ordered so far.
    pub rewards: u64,
    /// Peak of the last movement, m/s².
    pub last_peak: Option<f32>,
    /// Sensor time since the first sample, s.
    pub elapsed_s: f64,
    /// The experimenter paused the session.
    pub paused: bool,
}

/// The robot's connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotState {
    /// Not yet ready.
    Connecting,
    /// Prepared: kicks go out.
    Ready,
    /// The link is down (reconnecting).
    Down,
    /// Connected, but a kick had no answer in time.
    Stalled,
    /// Rested at the experimenter's word (it wakes for the next kick).
    Resting,
}

impl RobotState {
    /// Its name in lower case (`connecting`, `ready`, `down`, `stalled`, `resting`).
    pub const fn name(self) -> &'static str {
        match self {
            RobotState::Connecting => "connecting",
            RobotState::Ready => "ready",
            RobotState::Down => "down",
            RobotState::Stalled => "stalled",
            RobotState::Resting => "resting",
        }
    }
}

/// One sensor's link.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct SensorStat {
    /// Sensor id.
    pub id: u16,
    /// Samples per second received, over the last second.
    pub rate_hz: f64,
    /// Records missing by the counters so far.
    pub gaps: u64,
    /// Records lost ÷ records sent so far.
    pub loss_share: f64,
    /// Battery, percent (from the access point's sensor list).
    pub battery_pct: Option<u8>,
    /// Signal strength at the access point, dBm.
    pub rssi_dbm: Option<i8>,
}

/// One thing the session tells its observers.
#[derive(Debug, Clone, PartialEq)]
pub enum SessionEvent {
    /// A sample of the rewarded leg: its movement signal as the detector saw it.
    Signal {
        /// Sensor time, µs.
        t_us: u64,
        /// |a| − g, m/s².
        mps2: f32,
    },
    /// A movement of any sensor, as `movements.csv` records it.
    Movement {
        /// Its row.
        row: MovementRow,
        /// Of the rewarded leg.
        rewarded_leg: bool,
    },
    /// A kick ordered: a reward (the gate fired at `crossing`) or a demonstration.
    KickOrdered {
        /// The order.
        order: KickOrder,
        /// The crossing that earned a reward kick.
        crossing: Option<RewardCommand>,
    },
    /// A kick ended (it was sent, then the robot finished or failed), as `rewards.csv`
    /// records it.
    KickEnded(RewardRow),
    /// The threshold of the contingency segment that begins.
    Threshold {
        /// Sensor time the segment begins, µs.
        at_us: u64,
        /// The segment.
        segment: u32,
        /// Its level.
        level: usize,
        /// Its θ, m/s².
        threshold_mps2: f32,
    },
    /// A contingency segment closed, as `segments.csv` records it.
    Segment {
        /// Its row.
        row: SegmentRow,
        /// The agent's Q[state][up, stay, down] after it (none: the first-visit policy).
        q: Option<[[f64; 3]; STATES]>,
    },
    /// What `events.jsonl` records: a phase entered, an experimenter's command, a gap, a
    /// device's event.
    Logged {
        /// Sensor time, µs.
        at_us: u64,
        /// The event's name.
        name: String,
        /// Its detail (an object).
        detail: serde_json::Value,
    },
    /// The status, every 100 ms of the rewarded leg's sensor time.
    Status(Status),
    /// The robot's state changed.
    Robot {
        /// Its link.
        state: RobotState,
        /// A kick is in flight.
        kicking: bool,
    },
    /// The sensors' links, once a second.
    Sensors {
        /// How many of `stats` are filled.
        n: usize,
        /// Per sensor.
        stats: [SensorStat; MAX_SENSORS],
    },
}

/// Someone the session tells what happens: called on the processing thread, so it must
/// neither block nor, for the events of every sample ([`SessionEvent::Signal`],
/// [`SessionEvent::Movement`], [`SessionEvent::KickOrdered`]), allocate.
pub trait Observer: Send {
    /// Takes note of `event`.
    fn observe(&mut self, event: &SessionEvent);
}

/// The session's observers: each event is made once, and only if someone observes.
#[derive(Default)]
pub struct Observers(Vec<Box<dyn Observer>>);

impl std::fmt::Debug for Observers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("Observers").field(&self.0.len()).finish()
    }
}

impl Observers {
    /// No one.
    pub fn none() -> Observers {
        Observers(Vec::new())
    }

    /// Adds `observer`.
    pub fn add(&mut self, observer: impl Observer + 'static) {
        self.0.push(Box::new(observer));
    }

    /// Whether anyone observes.
    pub fn any(&self) -> bool {
        !self.0.is_empty()
    }

    /// Hands the event `make` builds to every observer (`make` runs only if there is one).
    pub fn emit(&mut self, make: impl FnOnce() -> SessionEvent) {
        if self.0.is_empty() {
            return;
        }
        let event = make();
        for observer in &mut self.0 {
            observer.observe(&event);
        }
    }
}
