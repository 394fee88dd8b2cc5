//! The session on the processing thread: the movement pipeline inside the study's phases,
//! the robot's kicks ordered and their ends taken in, every row of the record written. The
//! same core runs live sessions and replays; only the [`RobotPort`] differs, so a replay
//! given the live session's robot timeline makes the live decisions.
//!
//! It is made of parts with one job each: the [`PhaseClock`], the [`Kicks`] in flight, the
//! [`Levels`] the agent chose, and the [`Output`] that writes rows. The pipeline and the
//! agent sit beside them, so the pipeline's sink borrows the parts while the pipeline runs.
//!
//! A robot's kick end takes effect at the first sample of the rewarded leg after the
//! pipeline learned of it, and is recorded with the time of the last sample before: a replay
//! applies each recorded end before the first sample later than it, which is the same
//! sample.

use super::config::SessionConfig;
use super::control::{Command, Refused};
use super::kicks::{KickEnd, KickKind, Kicks, RobotPort};
use super::phases::{Next, Phase, PhaseClock};
use super::record::{RecordError, SYNC_EVERY_US, SessionRecord};
use super::rows::{MovementRow, SegmentRow};
use crate::adaptation::agent::Action;
use crate::adaptation::live::AdaptivePolicy;
use crate::pipeline::{
    Gap, ImuSample, Movement, Outcome, Pipeline, PipelineSink, RewardCommand, ThresholdPolicy,
};
use contingency_model::LEVELS;
use contingency_model::segment::SegmentRecord;
use std::collections::VecDeque;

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
    /// The experimenter paused the session.
    pub paused: bool,
}

/// The agent as the core sees it: each decision kept for the segment's row.
#[derive(Debug)]
struct Deciding {
    policy: AdaptivePolicy,
    /// (action, level chosen) after complete segments whose rows are not written yet, oldest
    /// first.
    decisions: VecDeque<(Action, usize)>,
}

impl ThresholdPolicy for Deciding {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        let theta = self.policy.next_threshold(closed);
        if let Some((_, action)) = self.policy.last_decision() {
            self.decisions.push_back((action, self.policy.level()));
        }
        theta
    }
}

/// θ and level of each contingency segment begun, and the segments closed but not yet
/// written (with whether each was cut short).
#[derive(Debug)]
struct Levels {
    gamma: [f32; LEVELS],
    thresholds: Vec<f32>,
    levels: Vec<usize>,
    closed: Vec<(SegmentRecord, bool)>,
}

impl Levels {
    fn begin(&mut self, level: usize) -> f32 {
        let theta = self.gamma[level];
        self.levels.push(level);
        self.thresholds.push(theta);
        theta
    }

    fn of(&self, segment: u32) -> Option<(usize, f32)> {
        let s = segment as usize;
        Some((*self.levels.get(s)?, *self.thresholds.get(s)?))
    }
}

/// The gaps the pipeline met, over every sensor.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GapCounts {
    /// Gaps bridged (short: a movement went on across them).
    pub bridged: u64,
    /// Gaps that closed an open movement, or a restarted stream.
    pub closing: u64,
    /// Records lost in all of them.
    pub records: u64,
}

/// Writes rows and events, keeping the first error (the session should then end: its record
/// is incomplete), and counts what the status shows.
#[derive(Debug)]
struct Output {
    record: SessionRecord,
    error: Option<RecordError>,
    /// The segments' rows as written (for the summary: a few dozen).
    segments: Vec<SegmentRow>,
    gaps: GapCounts,
    movements: u64,
    last_peak: Option<f32>,
}

impl Output {
    fn keep(&mut self, written: Result<(), RecordError>) {
        if let Err(e) = written {
            self.error.get_or_insert(e);
        }
    }

    fn event(&mut self, at_us: u64, name: &str, detail: serde_json::Value) {
        let written = self.record.event(at_us, name, detail);
        self.keep(written);
    }
}

/// Everything of the core but the pipeline and the agent: what the pipeline's sink touches.
#[derive(Debug)]
struct Parts {
    target: u16,
    /// Sensor time of the last sync of the record, µs.
    synced_us: u64,
    clock: PhaseClock,
    kicks: Kicks,
    levels: Levels,
    out: Output,
}

/// The pipeline's sink: movement rows, reward kicks, closed segments.
struct Sink<'a, R: RobotPort> {
    parts: &'a mut Parts,
    robot: &'a mut R,
}

impl<R: RobotPort> PipelineSink for Sink<'_, R> {
    fn movement(&mut self, m: &Movement, outcome: Option<Outcome>, segment: Option<u32>) {
        let p = &mut *self.parts;
        if m.sensor_id == p.target {
            p.out.movements += 1;
            p.out.last_peak = Some(m.peak_mps2);
        }
        let in_segment = segment.and_then(|s| Some((s, p.levels.of(s)?.1)));
        let row = MovementRow {
            t_peak_us: m.peak_us,
            sensor: m.sensor_id,
            peak_mps2: m.peak_mps2,
            phase: p.clock.phase_at(m.peak_us),
            segment: in_segment.map(|(s, _)| s),
            threshold: in_segment.map(|(_, t)| t),
            outcome: outcome.unwrap_or(Outcome::OutsideContingency),
            missing_records: m.missing_records,
        };
        let written = p.out.record.movement(&row);
        p.out.keep(written);
    }

    fn reward(&mut self, command: &RewardCommand) {
        let order = self.parts.kicks.order(KickKind::Reward, command.trigger_us);
        self.robot.kick(order);
    }

    fn segment(&mut self, record: &SegmentRecord) {
        self.parts.levels.closed.push((*record, false));
    }

    fn interrupted(&mut self, record: &SegmentRecord) {
        self.parts.levels.closed.push((*record, true));
    }

    /// Counts every gap; one that closed a movement (or a restarted stream) is an event.
    fn gap(&mut self, gap: &Gap) {
        let counts = &mut self.parts.out.gaps;
        counts.records += u64::from(gap.lost);
        if gap.bridged {
            counts.bridged += 1;
            return;
        }
        counts.closing += 1;
        let detail = serde_json::json!({"sensor": gap.sensor_id, "lost": gap.lost});
        self.parts.out.event(gap.after_us, "gap", detail);
    }
}

/// The session on the processing thread.
#[derive(Debug)]
pub struct SessionCore {
    pipeline: Pipeline,
    agent: Deciding,
    parts: Parts,
}

impl SessionCore {
    /// A session over `sensors` (rewarded leg `target`) at `rate_hz`, choosing θ from Γ =
    /// `gamma` with `policy`, writing into `record`.
    pub fn new(
        config: &SessionConfig,
        streams: &super::setup::Streams,
        gamma: [f32; LEVELS],
        policy: AdaptivePolicy,
        record: SessionRecord,
    ) -> SessionCore {
        let pipeline = Pipeline::new(
            config.pipeline(streams.rate_hz, streams.target),
            &streams.sensors,
        );
        SessionCore {
            pipeline,
            agent: Deciding {
                policy,
                decisions: VecDeque::with_capacity(8),
            },
            parts: Parts {
                target: streams.target,
                synced_us: 0,
                clock: PhaseClock::new(config.phases.clone()),
                kicks: Kicks::new(),
                levels: Levels {
                    gamma,
                    thresholds: Vec::new(),
                    levels: Vec::new(),
                    closed: Vec::new(),
                },
                out: Output {
                    record,
                    error: None,
                    segments: Vec::new(),
                    gaps: GapCounts::default(),
                    movements: 0,
                    last_peak: None,
                },
            },
        }
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.parts.clock.phase()
    }

    /// Records an event from outside the pipeline (a device's), at the last sample's time.
    pub fn event(&mut self, name: &str, detail: serde_json::Value) {
        let at = self.parts.clock.last_us();
        self.parts.out.event(at, name, detail);
    }

    /// The first write error, if any (the session should end: its record is incomplete).
    pub fn take_error(&mut self) -> Option<RecordError> {
        self.parts.out.error.take()
    }

    /// Whether a kick is still in flight.
    pub fn kick_in_flight(&self) -> bool {
        !self.parts.kicks.idle()
    }

    /// The gaps met so far.
    pub fn gaps(&self) -> GapCounts {
        self.parts.out.gaps
    }

    /// The rows of the segments closed so far.
    pub fn segments(&self) -> &[SegmentRow] {
        &self.parts.out.segments
    }

    /// Kicks ordered so far (demonstration and reward).
    pub fn kicks_ordered(&self) -> u64 {
        self.parts.kicks.ordered()
    }

    /// The status now.
    pub fn status(&self) -> Status {
        let p = &self.parts;
        let segment = self.pipeline.segment();
        Status {
            phase: p.clock.phase(),
            left_s: p.clock.left_s(),
            segment,
            level: segment.and_then(|s| p.levels.of(s)),
            movements: p.out.movements,
            rewards: p.kicks.rewards(),
            last_peak: p.out.last_peak,
            elapsed_s: p.clock.elapsed_s(),
            paused: p.clock.paused(),
        }
    }

    /// Carries out the experimenter's `command` now, at the rewarded leg's last sample, and
    /// records it (a mark with its text). `rest` and `end` are only recorded here: the robot
    /// and the session's loop act on them.
    pub fn control(&mut self, command: &Command) -> Result<(), Refused> {
        let steers = matches!(command, Command::Pause | Command::Resume);
        match self.phase() {
            Phase::Waiting if steers => return Err(Refused::NotStarted),
            Phase::Done if steers => return Err(Refused::Over),
            _ => {}
        }
        let at = self.parts.clock.last_us();
        let mut detail = serde_json::json!({"phase": self.phase().name()});
        // The segment a pause cut short, or the one a resume began.
        let before = self.pipeline.segment();
        match command {
            Command::Pause => self.pause(at)?,
            Command::Resume => self.resume(at)?,
            Command::Mark(text) => detail["text"] = text.as_str().into(),
            Command::Rest | Command::End => {}
        }
        if let Some(segment) = before.or(self.pipeline.segment()) {
            detail["segment"] = segment.into();
        }
        self.parts.out.event(at, command.event(), detail);
        self.sync(at);
        Ok(())
    }

    /// Pauses at `at_us`: the phase's time stands still, the open segment is cut short and
    /// written, movements are `paused`.
    fn pause(&mut self, at_us: u64) -> Result<(), Refused> {
        if self.parts.clock.paused() {
            return Err(Refused::AlreadyPaused);
        }
        self.parts.clock.pause(at_us);
        let mut sink = Sink {
            parts: &mut self.parts,
            robot: &mut NoRobot,
        };
        self.pipeline.pause(at_us, &mut sink);
        if !self.parts.levels.closed.is_empty() {
            self.write_closed_segments();
        }
        Ok(())
    }

    /// Resumes at `at_us`: in the contingency phase a new segment begins, at the level of
    /// the one the pause cut short.
    fn resume(&mut self, at_us: u64) -> Result<(), Refused> {
        if !self.parts.clock.paused() {
            return Err(Refused::NotPaused);
        }
        self.parts.clock.resume(at_us);
        if self.pipeline.in_contingency() {
            self.parts.levels.begin(self.agent.policy.level());
        }
        self.pipeline.resume(at_us);
        Ok(())
    }

    /// Processes one sample.
    pub fn on_sample(&mut self, sample: &ImuSample, robot: &mut impl RobotPort) {
        if self.phase() == Phase::Done {
            return;
        }
        if sample.sensor_id == self.parts.target {
            while let Some(end) = robot.take_end(sample.t_us) {
                self.kick_ended(end);
            }
            self.advance_phase(sample.t_us, robot);
            self.parts.clock.sample(sample.t_us);
            self.sync_if_due(sample.t_us);
        }
        if self.phase() == Phase::Waiting {
            return;
        }
        let mut sink = Sink {
            parts: &mut self.parts,
            robot,
        };
        self.pipeline.on_sample(sample, &mut self.agent, &mut sink);
        if !self.parts.levels.closed.is_empty() {
            self.write_closed_segments();
        }
        if self.phase() == Phase::Contingency && !self.pipeline.in_contingency() {
            let last_end = self.parts.out.segments.last().map(|row| row.end_us);
            let next = self.parts.clock.contingency_over(last_end);
            self.note(next);
        }
    }

    /// Takes in a kick's end that came after the samples stopped (the session ended while it
    /// ran).
    pub fn take_late_end(&mut self, end: KickEnd) {
        self.kick_ended(end);
    }

    /// Moves through what is due at the rewarded leg's sample `t_us`.
    fn advance_phase(&mut self, t_us: u64, robot: &mut impl RobotPort) {
        loop {
            match self.parts.clock.next(t_us, self.parts.kicks.idle()) {
                Next::Wait => return,
                entered @ Next::Entered(..) => self.note(entered),
                Next::Demonstrate => {
                    let order = self.parts.kicks.order(KickKind::Demonstration, t_us);
                    robot.kick(order);
                    self.parts.clock.demonstration_ordered();
                    self.pipeline.robot_busy();
                    return;
                }
                Next::StartContingency => {
                    let segments = self.parts.clock.segments();
                    let theta = self.parts.levels.begin(self.agent.policy.level());
                    self.pipeline.start_contingency(t_us, 0, segments, theta);
                    let entered = self.parts.clock.start_contingency(t_us);
                    self.note(entered);
                }
            }
        }
    }

    /// Writes the phase event of a phase entered, and pushes the record to disk.
    fn note(&mut self, next: Next) {
        if let Next::Entered(phase, at_us) = next {
            let detail = serde_json::json!({"phase": phase.name()});
            self.parts.out.event(at_us, "phase", detail);
            self.sync(at_us);
        }
    }

    /// Outside the contingency phase (its segment ends sync), the record goes to disk at
    /// least every [`SYNC_EVERY_US`] of sensor time.
    fn sync_if_due(&mut self, t_us: u64) {
        let due = t_us.saturating_sub(self.parts.synced_us) >= SYNC_EVERY_US;
        if due && self.phase() != Phase::Contingency {
            self.sync(t_us);
        }
    }

    fn sync(&mut self, t_us: u64) {
        self.parts.synced_us = t_us;
        let synced = self.parts.out.record.sync();
        self.parts.out.keep(synced);
    }

    /// Takes in a kick's end at the last sample before now.
    fn kick_ended(&mut self, end: KickEnd) {
        let at = self.parts.clock.last_us();
        let Some((kind, row)) = self.parts.kicks.ended(end, at) else {
            return;
        };
        self.pipeline.robot_done(at);
        if kind == KickKind::Demonstration {
            self.parts.clock.demonstration_ended(at);
        }
        let written = self.parts.out.record.reward(&row);
        self.parts.out.keep(written);
    }

    /// Writes the closed segments' rows, with the decision the agent made after each
    /// complete one, and checkpoints the record.
    fn write_closed_segments(&mut self) {
        let closed = std::mem::take(&mut self.parts.levels.closed);
        for &(record, interrupted) in &closed {
            let decision = if interrupted {
                None
            } else {
                self.agent.decisions.pop_front()
            };
            if let Some((_, next)) = decision {
                self.parts.levels.begin(next);
            }
            let level = self.parts.levels.of(record.index).map_or(0, |(l, _)| l);
            let row = SegmentRow {
                segment: record.index,
                start_us: record.start_us,
                end_us: record.end_us,
                level,
                threshold: record.threshold_mps2,
                count_hits: record.count_hits,
                count_succ_hits: record.count_succ_hits,
                avg_succ_acc: record.avg_succ_acc,
                reward: record.reward,
                disengaged: record.disengaged,
                action: decision.map(|(a, _)| a),
                next_level: decision.map(|(_, n)| n),
                interrupted,
            };
            let written = self.parts.out.record.segment(&row);
            self.parts.out.keep(written);
            self.parts.out.segments.push(row);
        }
        // Keep the vector's room for the next segment end.
        self.parts.levels.closed = closed;
        self.parts.levels.closed.clear();
        let written = self.parts.out.record.checkpoint(self.agent.policy.table());
        self.parts.out.keep(written);
        self.parts.synced_us = self.parts.clock.last_us();
    }

    /// Ends the session now (interrupted, or the stream ended): the open segment is closed
    /// where the samples stopped, and the record synced.
    pub fn finish(&mut self) -> Result<(), RecordError> {
        if self.phase() == Phase::Contingency {
            let at = self.parts.clock.last_us();
            let mut sink = Sink {
                parts: &mut self.parts,
                robot: &mut NoRobot,
            };
            self.pipeline.stop_contingency(at, &mut sink);
            self.write_closed_segments();
        }
        if let Some(e) = self.parts.out.error.take() {
            return Err(e);
        }
        self.parts.out.record.checkpoint(self.agent.policy.table())
    }
}

/// No robot: for closing a segment when the session ends.
struct NoRobot;

impl RobotPort for NoRobot {
    fn kick(&mut self, _: super::kicks::KickOrder) {}
    fn take_end(&mut self, _: u64) -> Option<KickEnd> {
        None
    }
}
