//! The session on the processing thread: the study's phases in sensor time around the
//! movement pipeline, the robot's kicks ordered and their ends taken in, and every row of the
//! record written. The same core runs live sessions and replays; only the [`RobotPort`]
//! differs, so a replay given the live session's robot timeline makes the live decisions.
//!
//! Phases (sensor time of the rewarded leg's samples): baseline from the first sample;
//! demonstration kicks one after the other, each `demonstration_gap_s` after the last one
//! ended; the contingency segments from the first sample after that; extinction after the
//! last segment's end; done.
//!
//! A robot's kick end takes effect at the first sample of the rewarded leg after the
//! pipeline learned of it, and is recorded with the time of the last sample before: a replay
//! applies each recorded end before the first sample later than it, which is the same
//! sample.

use super::config::{SessionConfig, micros};
use super::record::SessionRecord;
use crate::adaptation::agent::{Action, LEVELS};
use crate::adaptation::live::AdaptivePolicy;
use crate::pipeline::{
    ImuSample, Movement, Outcome, Pipeline, PipelineSink, RewardCommand, SegmentRecord,
    ThresholdPolicy,
};
use std::io;

/// A phase of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// No sample yet.
    Waiting,
    /// Robot inactive.
    Baseline,
    /// The robot shows its kick.
    Demonstration,
    /// Rewards for movements crossing θ.
    Contingency,
    /// Robot inactive again.
    Extinction,
    /// Over.
    Done,
}

impl Phase {
    /// The spelling in the record.
    pub const fn name(self) -> &'static str {
        match self {
            Phase::Waiting => "waiting",
            Phase::Baseline => "baseline",
            Phase::Demonstration => "demonstration",
            Phase::Contingency => "contingency",
            Phase::Extinction => "extinction",
            Phase::Done => "done",
        }
    }
}

/// Why the robot kicks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KickKind {
    /// Shown in the demonstration phase.
    Demonstration,
    /// Earned by a movement.
    Reward,
}

impl KickKind {
    /// The spelling in `rewards.csv`.
    pub const fn name(self) -> &'static str {
        match self {
            KickKind::Demonstration => "demonstration",
            KickKind::Reward => "reward",
        }
    }
}

/// A kick the core orders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KickOrder {
    /// Kicks are numbered from 0 in the order given.
    pub index: u32,
    /// Why.
    pub kind: KickKind,
    /// Sensor time of the sample that triggered it, µs.
    pub trigger_us: u64,
    /// Wall instant the order was given (for latency).
    pub ordered: std::time::Instant,
}

/// What the robot side reports of a kick that ended.
#[derive(Debug, Clone, PartialEq)]
pub struct KickEnd {
    /// The kick's index.
    pub index: u32,
    /// Wall-clock facts of a live kick; `None` in a replay.
    pub wall: Option<KickWall>,
    /// `ok`, or what went wrong.
    pub result: String,
}

/// Wall-clock facts of a live kick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KickWall {
    /// When the robot thread sent the command, µs since the Unix epoch.
    pub sent_unix_us: u64,
    /// When the robot replied that the motion ended.
    pub ended_unix_us: u64,
    /// From the order (the gate firing) to the kick's Call being written, µs.
    pub latency_us: u64,
}

/// The robot side of a session: live, the robot thread; in a replay, the recorded timeline.
pub trait RobotPort {
    /// Orders a kick; must not block (the processing thread calls it from the gate).
    fn kick(&mut self, order: KickOrder);
    /// A kick end to take in before the rewarded leg's sample at `before_us`, if any.
    fn take_end(&mut self, before_us: u64) -> Option<KickEnd>;
}

/// The live status, for the terminal.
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
}

/// The policy as the core sees it: the agent, with each decision kept for `segments.csv`.
#[derive(Debug)]
struct Deciding {
    policy: AdaptivePolicy,
    decisions: Vec<(Action, usize)>,
}

impl ThresholdPolicy for Deciding {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        let theta = self.policy.next_threshold(closed);
        if let Some((_, action)) = self.policy.last_decision() {
            self.decisions.push((action, self.policy.level()));
        }
        theta
    }
}

/// Phase boundaries in sensor time, for the phase of a movement by its peak.
#[derive(Debug, Default)]
struct Boundaries(Vec<(u64, Phase)>);

impl Boundaries {
    fn phase_at(&self, t_us: u64) -> Phase {
        self.0
            .iter()
            .rev()
            .find(|(start, _)| *start <= t_us)
            .map_or(Phase::Baseline, |(_, p)| *p)
    }
}

/// Counts for the status and the summary.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    movements: u64,
    rewards: u64,
    last_peak: Option<f32>,
}

/// The pipeline's sink: writes movement rows, orders reward kicks, keeps closed segments.
struct Sink<'a, R: RobotPort> {
    record: &'a mut SessionRecord,
    robot: &'a mut R,
    boundaries: &'a Boundaries,
    thresholds: &'a [f32],
    target: u16,
    next_kick: &'a mut u32,
    counts: &'a mut Counts,
    closed: &'a mut Vec<SegmentRecord>,
    error: &'a mut Option<io::Error>,
}

/// The sink over the core's own fields: a macro, so that its borrows stay apart from those of
/// the pipeline and the policy it is handed to.
macro_rules! sink {
    ($core:ident, $robot:expr) => {
        Sink {
            record: &mut $core.record,
            robot: $robot,
            boundaries: &$core.boundaries,
            thresholds: &$core.thresholds,
            target: $core.target,
            next_kick: &mut $core.next_kick,
            counts: &mut $core.counts,
            closed: &mut $core.closed,
            error: &mut $core.error,
        }
    };
}

impl<R: RobotPort> PipelineSink for Sink<'_, R> {
    fn movement(&mut self, m: &Movement, outcome: Option<Outcome>, segment: Option<u32>) {
        if m.sensor_id == self.target {
            self.counts.movements += 1;
            self.counts.last_peak = Some(m.peak_mps2);
        }
        let outcome = outcome.unwrap_or(Outcome::OutsideContingency);
        let phase = self.boundaries.phase_at(m.peak_us);
        let (seg, theta) =
            match segment.and_then(|s| self.thresholds.get(s as usize).map(|t| (s, t))) {
                Some((s, t)) => (Field::Some(s), Field::Some(*t)),
                None => (Field::None, Field::None),
            };
        let written = self.record.movement(format_args!(
            "{},{},{},{},{},{},{}",
            m.peak_us,
            m.sensor_id,
            m.peak_mps2,
            phase.name(),
            seg,
            theta,
            outcome.name()
        ));
        if let Err(e) = written {
            self.error.get_or_insert(e);
        }
    }

    fn reward(&mut self, command: &RewardCommand) {
        self.robot.kick(KickOrder {
            index: *self.next_kick,
            kind: KickKind::Reward,
            trigger_us: command.trigger_us,
            ordered: std::time::Instant::now(),
        });
        *self.next_kick += 1;
        self.counts.rewards += 1;
    }

    fn segment(&mut self, record: &SegmentRecord) {
        self.closed.push(*record);
    }

    fn gap(&mut self, sensor_id: u16, after_us: u64, lost: u32) {
        let written = self.record.event(
            after_us,
            "gap",
            serde_json::json!({"sensor": sensor_id, "lost": lost}),
        );
        if let Err(e) = written {
            self.error.get_or_insert(e);
        }
    }
}

/// An optional CSV field: empty when absent.
enum Field<T> {
    Some(T),
    None,
}

impl<T: std::fmt::Display> std::fmt::Display for Field<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Field::Some(v) => v.fmt(f),
            Field::None => Ok(()),
        }
    }
}

/// A kick in flight: its order, and whether it was a demonstration.
#[derive(Debug, Clone, Copy)]
struct InFlight {
    index: u32,
    kind: KickKind,
    trigger_us: u64,
}

/// The session on the processing thread.
#[derive(Debug)]
pub struct SessionCore {
    config: SessionConfig,
    pipeline: Pipeline,
    policy: Deciding,
    gamma: [f32; LEVELS],
    target: u16,
    phase: Phase,
    boundaries: Boundaries,
    /// End of the running phase, sensor µs, when known.
    phase_end: Option<u64>,
    /// Demonstration: kicks ordered and ended, the next one's earliest time.
    demo_ordered: u32,
    demo_ended: u32,
    demo_due: u64,
    in_flight: Vec<InFlight>,
    next_kick: u32,
    /// θ and level per contingency segment.
    thresholds: Vec<f32>,
    levels: Vec<usize>,
    closed: Vec<SegmentRecord>,
    first_us: Option<u64>,
    last_target_us: u64,
    counts: Counts,
    record: SessionRecord,
    error: Option<io::Error>,
}

impl SessionCore {
    /// A session over `sensors` (rewarded leg `target`) at `rate_hz`, choosing θ from Γ =
    /// `gamma` with `policy`, writing into `record`.
    pub fn new(
        config: SessionConfig,
        sensors: &[u16],
        target: u16,
        rate_hz: f32,
        gamma: [f32; LEVELS],
        policy: AdaptivePolicy,
        record: SessionRecord,
    ) -> SessionCore {
        let pipeline = Pipeline::new(config.pipeline(rate_hz, target), sensors);
        SessionCore {
            config,
            pipeline,
            policy: Deciding {
                policy,
                decisions: Vec::new(),
            },
            gamma,
            target,
            phase: Phase::Waiting,
            boundaries: Boundaries::default(),
            phase_end: None,
            demo_ordered: 0,
            demo_ended: 0,
            demo_due: 0,
            in_flight: Vec::with_capacity(4),
            next_kick: 0,
            thresholds: Vec::new(),
            levels: Vec::new(),
            closed: Vec::new(),
            first_us: None,
            last_target_us: 0,
            counts: Counts::default(),
            record,
            error: None,
        }
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The record, for events from outside the pipeline.
    pub fn record(&mut self) -> &mut SessionRecord {
        &mut self.record
    }

    /// Sensor time of the rewarded leg's last sample, µs.
    pub fn last_us(&self) -> u64 {
        self.last_target_us
    }

    /// The first write error, if any (the session should end: its record is incomplete).
    pub fn take_error(&mut self) -> Option<io::Error> {
        self.error.take()
    }

    /// The Q-table as it stands.
    pub fn table(&self) -> &crate::adaptation::agent::QTable {
        self.policy.policy.table()
    }

    /// Whether a kick is still in flight.
    pub fn kick_in_flight(&self) -> bool {
        !self.in_flight.is_empty()
    }

    /// Takes in a kick's end after the samples stopped (the session ended while it ran).
    pub fn take_late_end(&mut self, end: &KickEnd) {
        self.kick_ended(end);
    }

    /// Kicks ordered so far (demonstration and reward).
    pub fn kicks_ordered(&self) -> u64 {
        u64::from(self.next_kick)
    }

    /// The status now.
    pub fn status(&self) -> Status {
        let segment = self.pipeline.segment();
        Status {
            phase: self.phase,
            left_s: self
                .phase_end
                .map(|end| end.saturating_sub(self.last_target_us) as f64 * 1e-6),
            segment,
            level: segment.and_then(|s| {
                let s = s as usize;
                Some((*self.levels.get(s)?, *self.thresholds.get(s)?))
            }),
            movements: self.counts.movements,
            rewards: self.counts.rewards,
            last_peak: self.counts.last_peak,
            elapsed_s: self
                .first_us
                .map_or(0.0, |f| self.last_target_us.saturating_sub(f) as f64 * 1e-6),
        }
    }

    /// Processes one sample.
    pub fn on_sample(&mut self, sample: &ImuSample, robot: &mut impl RobotPort) {
        if self.phase == Phase::Done {
            return;
        }
        if sample.sensor_id == self.target {
            while let Some(end) = robot.take_end(sample.t_us) {
                self.kick_ended(&end);
            }
            self.advance_phase(sample.t_us, robot);
            self.last_target_us = sample.t_us;
        }
        if self.phase == Phase::Waiting {
            return;
        }
        let mut sink = sink!(self, robot);
        let rewards_before = sink.counts.rewards;
        self.pipeline.on_sample(sample, &mut self.policy, &mut sink);
        if self.counts.rewards != rewards_before {
            self.in_flight.push(InFlight {
                index: self.next_kick - 1,
                kind: KickKind::Reward,
                trigger_us: sample.t_us,
            });
        }
        if !self.closed.is_empty() {
            self.close_segments();
        }
        if self.phase == Phase::Contingency && self.pipeline.segment().is_none() {
            let end = self.contingency_end();
            self.enter_after_contingency(end);
        }
    }

    fn contingency_end(&self) -> u64 {
        self.boundaries
            .0
            .iter()
            .find(|(_, p)| *p == Phase::Contingency)
            .map_or(self.last_target_us, |(start, _)| {
                start
                    + u64::from(self.config.phases.segments) * micros(self.config.phases.segment_s)
            })
    }

    fn enter(&mut self, phase: Phase, at_us: u64, end: Option<u64>) {
        self.phase = phase;
        self.phase_end = end;
        self.boundaries.0.push((at_us, phase));
        let written = self
            .record
            .event(at_us, "phase", serde_json::json!({"phase": phase.name()}));
        if let Err(e) = written {
            self.error.get_or_insert(e);
        }
    }

    fn enter_after_contingency(&mut self, at_us: u64) {
        let p = &self.config.phases;
        if p.extinction && p.extinction_s > 0.0 {
            let end = at_us + micros(p.extinction_s);
            self.enter(Phase::Extinction, at_us, Some(end));
        } else {
            self.enter(Phase::Done, at_us, None);
        }
    }

    /// Moves through the phases that end by sample `t_us`.
    fn advance_phase(&mut self, t_us: u64, robot: &mut impl RobotPort) {
        loop {
            match self.phase {
                Phase::Waiting => {
                    self.first_us = Some(t_us);
                    let end = t_us + micros(self.config.phases.baseline_s);
                    self.enter(Phase::Baseline, t_us, Some(end));
                }
                Phase::Baseline if self.phase_end.is_some_and(|e| t_us >= e) => {
                    let at = self.phase_end.unwrap_or(t_us);
                    self.demo_due = t_us;
                    self.enter(Phase::Demonstration, at, None);
                }
                Phase::Demonstration => {
                    let n = self.config.phases.demonstration_kicks;
                    let idle = self.in_flight.is_empty();
                    if idle && self.demo_ordered < n && t_us >= self.demo_due {
                        self.order_demonstration(t_us, robot);
                        return;
                    }
                    if !(idle && self.demo_ended >= n && t_us >= self.demo_due) {
                        return;
                    }
                    self.start_contingency(t_us);
                }
                Phase::Contingency if self.config.phases.segments == 0 => {
                    self.enter_after_contingency(t_us);
                }
                Phase::Extinction if self.phase_end.is_some_and(|e| t_us >= e) => {
                    let at = self.phase_end.unwrap_or(t_us);
                    self.enter(Phase::Done, at, None);
                }
                _ => return,
            }
        }
    }

    fn order_demonstration(&mut self, t_us: u64, robot: &mut impl RobotPort) {
        let index = self.next_kick;
        robot.kick(KickOrder {
            index,
            kind: KickKind::Demonstration,
            trigger_us: t_us,
            ordered: std::time::Instant::now(),
        });
        self.next_kick += 1;
        self.demo_ordered += 1;
        self.in_flight.push(InFlight {
            index,
            kind: KickKind::Demonstration,
            trigger_us: t_us,
        });
        self.pipeline.robot_busy();
    }

    fn start_contingency(&mut self, t_us: u64) {
        let segments = self.config.phases.segments;
        let level = self.policy.policy.level();
        let theta = self.gamma[level];
        self.thresholds.push(theta);
        self.levels.push(level);
        self.pipeline.start_contingency(t_us, segments, theta);
        let end = t_us + u64::from(segments) * micros(self.config.phases.segment_s);
        self.enter(Phase::Contingency, t_us, Some(end));
    }

    /// Takes in a kick's end at the last sample before now.
    fn kick_ended(&mut self, end: &KickEnd) {
        let at = self.last_target_us;
        let Some(pos) = self.in_flight.iter().position(|k| k.index == end.index) else {
            return;
        };
        let kick = self.in_flight.remove(pos);
        self.pipeline.robot_done(at);
        if kick.kind == KickKind::Demonstration {
            self.demo_ended += 1;
            self.demo_due = at + micros(self.config.phases.demonstration_gap_s);
        }
        let wall =
            |f: fn(&KickWall) -> u64| end.wall.as_ref().map_or(Field::None, |w| Field::Some(f(w)));
        let written = self.record.reward(format_args!(
            "{},{},{},{},{},{},{},{}",
            kick.index,
            kick.kind.name(),
            kick.trigger_us,
            at,
            wall(|w| w.sent_unix_us),
            wall(|w| w.ended_unix_us),
            wall(|w| w.latency_us),
            csv_text(&end.result)
        ));
        if let Err(e) = written {
            self.error.get_or_insert(e);
        }
    }

    /// Writes the closed segments' rows, with the decision the agent made after each, and
    /// checkpoints the record.
    fn close_segments(&mut self) {
        let closed = std::mem::take(&mut self.closed);
        for record in &closed {
            let i = record.index as usize;
            let decision = self.policy.decisions.get(i).copied();
            if let Some((_, next)) = decision {
                self.levels.push(next);
                self.thresholds.push(self.gamma[next]);
            }
            let level = self.levels.get(i).copied().unwrap_or_default();
            let (action, next) = match decision {
                Some((a, n)) => (Field::Some(a.name()), Field::Some(n)),
                None => (Field::None, Field::None),
            };
            let written = self.record.segment(format_args!(
                "{},{},{},{},{},{},{},{},{},{},{},{}",
                record.index,
                record.start_us,
                record.end_us,
                level,
                record.threshold_mps2,
                record.count_hits,
                record.count_succ_hits,
                record.avg_succ_acc,
                record.reward,
                record.disengaged,
                action,
                next
            ));
            if let Err(e) = written {
                self.error.get_or_insert(e);
            }
        }
        self.closed = closed;
        self.closed.clear();
        if let Err(e) = self.record.checkpoint(self.policy.policy.table()) {
            self.error.get_or_insert(e);
        }
    }

    /// Ends the session now (interrupted, or the stream ended): the open segment is closed
    /// where the samples stopped, and the record synced.
    pub fn finish(&mut self) -> io::Result<()> {
        if self.phase == Phase::Contingency {
            let at = self.last_target_us;
            let mut sink = sink!(self, &mut NoRobot);
            self.pipeline.stop_contingency(at, &mut sink);
            self.close_segments();
        }
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.record.checkpoint(self.policy.policy.table())
    }
}

/// No robot: for closing a segment when the session ends.
struct NoRobot;

impl RobotPort for NoRobot {
    fn kick(&mut self, _: KickOrder) {}
    fn take_end(&mut self, _: u64) -> Option<KickEnd> {
        None
    }
}

/// A free-text CSV field: quoted, inner quotes doubled, when it holds a comma, quote or line
/// break.
fn csv_text(text: &str) -> std::borrow::Cow<'_, str> {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\"")).into()
    } else {
        text.into()
    }
}
