//! What the session hands the dashboard, and the dashboard's picture of the session.
//!
//! The session's side is a [`Tap`], one of the session's observers: it turns each
//! [`SessionEvent`] the dashboard shows into a fixed-size [`Item`] and pushes it into a
//! wait-free SPSC ring (no lock, no allocation; a full ring drops the item), on the
//! processing thread. The server's side drains it into a [`State`], which `/api/state`
//! and the event stream serve as JSON. So a stalled dashboard loses updates, never samples.

use crate::adaptation::agent::STATES;
use crate::pipeline::Outcome;
use crate::session::events::{MAX_SENSORS, Observer, RobotState, SensorStat, SessionEvent, Status};
use crate::session::rows::KickKind;
use serde::Serialize;
use std::collections::VecDeque;
/// The signal window the page draws, µs.
pub const WINDOW_US: u64 = 10_000_000;

/// One thing the session tells the dashboard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Item {
    /// A sample of the rewarded leg: its movement signal as the detector saw it, m/s².
    Signal {
        /// Sensor time, µs.
        t_us: u64,
        /// |a| − g, m/s².
        mps2: f32,
    },
    /// A movement of the rewarded leg.
    Movement {
        /// Its peak's sensor time, µs.
        t_us: u64,
        /// Its peak, m/s².
        peak_mps2: f32,
        /// What the gate made of it.
        outcome: Outcome,
    },
    /// A reward kick ordered.
    Kick {
        /// The trigger's sensor time, µs.
        t_us: u64,
    },
    /// The session's status.
    Status(Status),
    /// A contingency segment closed, with the agent's table after it.
    Segment {
        /// The segment.
        segment: u32,
        /// Its level.
        level: usize,
        /// Its θ, m/s².
        threshold: f32,
        /// Cut short by a pause or the end.
        interrupted: bool,
        /// Q[state][up, stay, down] after it (none: the first-visit policy has no table).
        q: Option<[[f64; 3]; STATES]>,
    },
    /// The robot's state changed.
    Robot {
        /// Its link.
        state: RobotState,
        /// A kick is in flight.
        kicking: bool,
    },
    /// The sensors' links.
    Sensors {
        /// How many of `stats` are filled.
        n: usize,
        /// Per sensor.
        stats: [SensorStat; MAX_SENSORS],
    },
}

/// The session's end of the feed: never blocks, never allocates.
pub struct Tap {
    items: rtrb::Producer<Item>,
}

impl std::fmt::Debug for Tap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tap").finish_non_exhaustive()
    }
}

impl Tap {
    /// Hands `item` on; a full ring (a dashboard that stopped draining) drops it.
    fn push(&mut self, item: Item) {
        let _ = self.items.push(item);
    }
}

impl Item {
    /// What the dashboard shows of `event`: the rewarded leg's signal and movements, reward
    /// kicks, closed segments, the status, the robot and the sensors.
    fn of(event: &SessionEvent) -> Option<Item> {
        Some(match event {
            &SessionEvent::Signal { t_us, mps2 } => Item::Signal { t_us, mps2 },
            SessionEvent::Movement { row, rewarded_leg } if *rewarded_leg => Item::Movement {
                t_us: row.t_peak_us,
                peak_mps2: row.peak_mps2,
                outcome: row.outcome,
            },
            SessionEvent::KickOrdered { order, .. } if order.kind == KickKind::Reward => {
                Item::Kick {
                    t_us: order.trigger_us,
                }
            }
            SessionEvent::Segment { row, q } => Item::Segment {
                segment: row.segment,
                level: row.level,
                threshold: row.threshold,
                interrupted: row.interrupted,
                q: *q,
            },
            &SessionEvent::Status(status) => Item::Status(status),
            &SessionEvent::Robot { state, kicking } => Item::Robot { state, kicking },
            &SessionEvent::Sensors { n, stats } => Item::Sensors { n, stats },
            _ => return None,
        })
    }
}

impl Observer for Tap {
    fn observe(&mut self, event: &SessionEvent) {
        if let Some(item) = Item::of(event) {
            self.push(item);
        }
    }
}

/// The server's end of the feed.
pub struct Feed {
    items: rtrb::Consumer<Item>,
}

/// A feed of `capacity` items.
pub fn feed(capacity: usize) -> (Tap, Feed) {
    let (items, consumer) = rtrb::RingBuffer::new(capacity);
    (Tap { items }, Feed { items: consumer })
}

/// A segment as the page lists it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SegmentState {
    /// The segment.
    pub segment: u32,
    /// Its level.
    pub level: usize,
    /// θ, m/s².
    pub threshold_mps2: f32,
    /// Cut short.
    pub interrupted: bool,
}

/// A movement as the page draws it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MovementState {
    /// Peak time, s of sensor time since the first sample.
    pub t_s: f64,
    /// Peak, m/s².
    pub peak_mps2: f32,
    /// Outcome (`rewarded`, `below_threshold`, ...).
    pub outcome: &'static str,
}

/// All the dashboard shows but the signal window.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Picture {
    /// The phase's name.
    pub phase: &'static str,
    /// Sensor time left in it, s.
    pub left_s: Option<f64>,
    /// The contingency segment.
    pub segment: Option<u32>,
    /// Its level.
    pub level: Option<usize>,
    /// Its θ, m/s².
    pub threshold_mps2: Option<f32>,
    /// Movements of the rewarded leg.
    pub movements: u64,
    /// Reward kicks ordered.
    pub rewards: u64,
    /// Movements rewarded (seen by the dashboard).
    pub rewarded: u64,
    /// Paused by the experimenter.
    pub paused: bool,
    /// Sensor time since the first sample, s.
    pub elapsed_s: f64,
    /// The sensors.
    pub sensors: Vec<SensorStat>,
    /// The robot: `connecting`, `ready`, `kicking`, `down`, `stalled`, `resting`.
    pub robot: &'static str,
    /// Closed segments.
    pub levels: Vec<SegmentState>,
    /// The agent's Q-table after the last segment.
    pub q: Option<Vec<[f64; 3]>>,
    /// Movements of the last 10 s.
    pub recent: VecDeque<MovementState>,
    /// Reward kicks of the last 10 s, s.
    pub kicks: VecDeque<f64>,
}

/// The dashboard's picture of the session with the signal window: `/api/state`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct State {
    /// All but the signal.
    #[serde(flatten)]
    pub picture: Picture,
    /// The rewarded leg's |a| − g over the last 10 s: (s, m/s²).
    pub signal: VecDeque<(f64, f32)>,
    /// Sensor time of the first timed item, µs (the page's times count from it).
    #[serde(skip)]
    origin_us: Option<u64>,
    /// Signal points taken in so far (the stream sends those the last update did not).
    #[serde(skip)]
    signal_total: u64,
}

/// One message of the event stream: the state, with only the signal points that came since
/// the last message (the page keeps the window).
#[derive(Debug, Serialize)]
pub struct Update<'a> {
    /// All but the signal.
    #[serde(flatten)]
    pub picture: &'a Picture,
    /// The new signal points: (s, m/s²).
    pub signal: Vec<(f64, f32)>,
}

impl Feed {
    /// Takes every item waiting into `state`; whether there were any.
    pub fn drain_into(&mut self, state: &mut State) -> bool {
        let mut any = false;
        while let Ok(item) = self.items.pop() {
            state.apply(item);
            any = true;
        }
        any
    }
}

impl State {
    /// A state before the first item.
    pub fn new() -> State {
        State {
            picture: Picture {
                phase: "waiting",
                robot: "connecting",
                ..Picture::default()
            },
            ..State::default()
        }
    }

    /// Signal points taken in so far.
    pub fn signal_total(&self) -> u64 {
        self.signal_total
    }

    /// The stream's message: the state, with the signal points after the first `sent`.
    pub fn update(&self, sent: u64) -> Update<'_> {
        let new = (self.signal_total.saturating_sub(sent) as usize).min(self.signal.len());
        let signal = self
            .signal
            .iter()
            .skip(self.signal.len() - new)
            .copied()
            .collect();
        Update {
            picture: &self.picture,
            signal,
        }
    }

    /// Seconds from the first timed item to `t_us`.
    fn seconds(&mut self, t_us: u64) -> f64 {
        let origin = *self.origin_us.get_or_insert(t_us);
        t_us.saturating_sub(origin) as f64 / 1e6
    }

    fn apply(&mut self, item: Item) {
        match item {
            Item::Signal { t_us, mps2 } => {
                let t = self.seconds(t_us);
                self.signal.push_back((t, mps2));
                self.signal_total += 1;
                self.trim(t);
            }
            Item::Movement {
                t_us,
                peak_mps2,
                outcome,
            } => {
                self.picture.rewarded += u64::from(outcome == Outcome::Rewarded);
                let t_s = self.seconds(t_us);
                let outcome = outcome.name();
                self.picture.recent.push_back(MovementState {
                    t_s,
                    peak_mps2,
                    outcome,
                });
            }
            Item::Kick { t_us } => {
                let t = self.seconds(t_us);
                self.picture.kicks.push_back(t);
            }
            Item::Status(s) => self.status(&s),
            Item::Segment {
                segment,
                level,
                threshold,
                interrupted,
                q,
            } => {
                self.picture.levels.push(SegmentState {
                    segment,
                    level,
                    threshold_mps2: threshold,
                    interrupted,
                });
                self.picture.q = q.map(|q| q.to_vec());
            }
            Item::Robot { state, kicking } => {
                self.picture.robot = match state {
                    RobotState::Ready if kicking => "kicking",
                    other => other.name(),
                }
            }
            Item::Sensors { n, stats } => {
                self.picture.sensors = stats[..n.min(MAX_SENSORS)].to_vec()
            }
        }
    }

    fn status(&mut self, s: &Status) {
        self.picture.phase = s.phase.name();
        self.picture.left_s = s.left_s;
        self.picture.segment = s.segment;
        self.picture.level = s.level.map(|(level, _)| level);
        self.picture.threshold_mps2 = s.level.map(|(_, theta)| theta);
        self.picture.movements = s.movements;
        self.picture.rewards = s.rewards;
        self.picture.paused = s.paused;
        self.picture.elapsed_s = s.elapsed_s;
    }

    /// Keeps the last [`WINDOW_US`] before `now_s`.
    fn trim(&mut self, now_s: f64) {
        let from = now_s - WINDOW_US as f64 / 1e6;
        while self.signal.front().is_some_and(|(t, _)| *t < from) {
            self.signal.pop_front();
        }
        while self.picture.recent.front().is_some_and(|m| m.t_s < from) {
            self.picture.recent.pop_front();
        }
        while self.picture.kicks.front().is_some_and(|t| *t < from) {
            self.picture.kicks.pop_front();
        }
    }
}
