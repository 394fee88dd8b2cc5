//! The pipeline of one access point: per-sensor signal and detector, the target sensor's gate,
//! and the segment clock of the contingency phase.

use super::detector::{DetectorConfig, Movement, MovementDetector, Step};
use super::gate::{ContingencyGate, GateConfig, Outcome, RewardCommand};
use super::sample::ImuSample;
use super::signal::{SignalConfig, SignalFilter, gyro_magnitude};
use contingency_model::segment::{SegmentRecord, SegmentTally};
use contingency_protocol::imu::CounterStep;

/// Pipeline settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipelineConfig {
    /// The output rate of the sensors, Hz (for the low-pass filter).
    pub rate_hz: f32,
    /// The sensor whose movements are rewarded (the right leg).
    pub target_sensor: u16,
    /// How samples become the movement signal.
    pub signal: SignalConfig,
    /// How the signal becomes movements.
    pub detector: DetectorConfig,
    /// How movements become rewards.
    pub gate: GateConfig,
    /// Length of a segment of the contingency phase, µs (40 s in the study).
    pub segment_us: u64,
}

impl Default for PipelineConfig {
    fn default() -> PipelineConfig {
        PipelineConfig {
            rate_hz: 128.0,
            target_sensor: 0,
            signal: SignalConfig::default(),
            detector: DetectorConfig::default(),
            gate: GateConfig::default(),
            segment_us: 40_000_000,
        }
    }
}

/// Where the pipeline's results go. Called on the processing thread, in sensor-time order.
pub trait PipelineSink {
    /// A movement ended. `outcome` is `None` for sensors other than the target; `segment` is
    /// the contingency segment holding its peak, if any.
    fn movement(&mut self, movement: &Movement, outcome: Option<Outcome>, segment: Option<u32>);
    /// A reward is due: send it to the robot now.
    fn reward(&mut self, command: &RewardCommand);
    /// A contingency segment closed after its full length (the agent learns from it).
    fn segment(&mut self, record: &SegmentRecord);
    /// A contingency segment was cut short (a pause, or the session's end): it is not
    /// learned from.
    fn interrupted(&mut self, _record: &SegmentRecord) {}
    /// Records of a sensor are missing (by its counter).
    fn gap(&mut self, gap: &Gap);
    /// The target sensor's movement signal at `t_us` (|a| − g, filtered as configured), as
    /// the detector and the gate saw it: for a live view of what θ is compared with.
    #[inline]
    fn signal(&mut self, _t_us: u64, _mps2: f32) {}
}

/// Records missing from a sensor's stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gap {
    /// The sensor.
    pub sensor_id: u16,
    /// Sensor time of the last record before the gap, µs.
    pub after_us: u64,
    /// Records lost (across a restarted stream, estimated from the sync times).
    pub lost: u32,
    /// Whether the detector bridged it (a short gap) or it closed an open movement.
    pub bridged: bool,
}

/// Chooses θ for the next segment from the record of the one that closed (the adaptation
/// agent, or a fixed threshold).
pub trait ThresholdPolicy {
    /// θ for segment `closed.index + 1`, m/s².
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32;
}

/// A threshold that never changes.
impl ThresholdPolicy for f32 {
    fn next_threshold(&mut self, _closed: &SegmentRecord) -> f32 {
        *self
    }
}

#[derive(Debug, Clone)]
struct SensorState {
    id: u16,
    last_counter: Option<u32>,
    filter: SignalFilter,
    detector: MovementDetector,
}

/// The segment clock of a running contingency phase. Segments are numbered in the order
/// they begin, interrupted ones too; the phase ends after `segments` complete ones.
#[derive(Debug, Clone, Copy)]
struct Contingency {
    /// Start of the open segment, µs; `None` while paused.
    open: Option<u64>,
    /// The open segment's number (while paused, the next one's).
    index: u32,
    /// Segments closed after their full length.
    complete: u32,
    segments: u32,
    tally: SegmentTally,
}

/// The whole per-sample path. Allocates only in [`Pipeline::new`].
#[derive(Debug, Clone)]
pub struct Pipeline {
    config: PipelineConfig,
    sensors: Vec<SensorState>,
    target: usize,
    gate: ContingencyGate,
    contingency: Option<Contingency>,
    /// The experimenter paused the session: no rewards, movements are `paused`.
    paused: bool,
}

impl Pipeline {
    /// A pipeline for the sensors `sensor_ids`; the target sensor is added if missing.
    pub fn new(config: PipelineConfig, sensor_ids: &[u16]) -> Pipeline {
        let mut ids: Vec<u16> = sensor_ids.to_vec();
        if !ids.contains(&config.target_sensor) {
            ids.push(config.target_sensor);
        }
        let sensors: Vec<SensorState> = ids
            .iter()
            .map(|&id| SensorState {
                id,
                last_counter: None,
                filter: SignalFilter::new(&config.signal, config.rate_hz),
                detector: MovementDetector::new(id, config.detector),
            })
            .collect();
        let target = sensors
            .iter()
            .position(|s| s.id == config.target_sensor)
            .unwrap_or_default();
        Pipeline {
            gate: ContingencyGate::new(config.gate, f32::INFINITY),
            config,
            sensors,
            target,
            contingency: None,
            paused: false,
        }
    }

    /// The segment being counted, if the contingency phase runs and is not paused.
    pub fn segment(&self) -> Option<u32> {
        self.contingency
            .and_then(|c| c.open.is_some().then_some(c.index))
    }

    /// Whether the contingency phase runs (paused or not).
    pub fn in_contingency(&self) -> bool {
        self.contingency.is_some()
    }

    /// Starts the contingency phase at sensor time `t_us`: `segments` complete segments
    /// numbered from `first_index`, the first with threshold `threshold`.
    pub fn start_contingency(
        &mut self,
        t_us: u64,
        first_index: u32,
        segments: u32,
        threshold: f32,
    ) {
        self.gate.set_threshold(threshold);
        self.gate.set_active(segments > 0 && !self.paused);
        self.contingency = (segments > 0).then_some(Contingency {
            open: (!self.paused).then_some(t_us),
            index: first_index,
            complete: 0,
            segments,
            tally: SegmentTally::new(threshold),
        });
    }

    /// Ends the contingency phase early at `t_us`, closing the open segment there (cut
    /// short: [`PipelineSink::interrupted`]).
    pub fn stop_contingency(&mut self, t_us: u64, sink: &mut impl PipelineSink) {
        self.interrupt(t_us, sink);
        self.contingency = None;
        self.gate.set_active(false);
    }

    /// Pauses at `t_us`: the gate closes, the open segment is cut short there, and movements
    /// of the rewarded leg are `paused` until [`Pipeline::resume`].
    pub fn pause(&mut self, t_us: u64, sink: &mut impl PipelineSink) {
        self.interrupt(t_us, sink);
        self.gate.set_active(false);
        self.paused = true;
    }

    /// Resumes at `t_us`: in the contingency phase a new segment begins there at the
    /// threshold the interrupted one had.
    pub fn resume(&mut self, t_us: u64) {
        self.paused = false;
        if let Some(c) = &mut self.contingency {
            c.open = Some(t_us);
            c.tally = SegmentTally::new(c.tally.threshold());
            self.gate.set_active(true);
        }
    }

    /// Closes the open segment at `t_us` as cut short; the next one gets the next number.
    fn interrupt(&mut self, t_us: u64, sink: &mut impl PipelineSink) {
        let segment_us = self.config.segment_us;
        if let Some(c) = &mut self.contingency
            && let Some(start) = c.open.take()
        {
            let end = t_us.clamp(start, start + segment_us);
            sink.interrupted(&c.tally.close(c.index, start, end));
            c.index += 1;
        }
    }

    /// The robot reports its kick ended at sensor time `t_us`.
    pub fn robot_done(&mut self, t_us: u64) {
        self.gate.robot_done(t_us);
    }

    /// The robot was sent a kick from outside the gate (a demonstration).
    pub fn robot_busy(&mut self) {
        self.gate.robot_busy();
    }

    /// Processes one sample.
    #[inline]
    pub fn on_sample(
        &mut self,
        sample: &ImuSample,
        policy: &mut impl ThresholdPolicy,
        sink: &mut impl PipelineSink,
    ) {
        // A sensor the pipeline was not made for is ignored.
        let Some(i) = self.sensors.iter().position(|s| s.id == sample.sensor_id) else {
            return;
        };
        let is_target = i == self.target;
        if let Some(last) = self.sensors[i].last_counter {
            let step = CounterStep::between(last, sample.counter);
            if step != CounterStep::Next {
                self.on_gap(i, step, sample.t_us, sink);
            }
        }
        self.sensors[i].last_counter = Some(sample.counter);
        if is_target {
            self.advance_segments(sample.t_us, policy, sink);
        }
        let state = &mut self.sensors[i];
        let signal = state.filter.accel_signal(sample.accel);
        let step = state
            .detector
            .step(sample.t_us, signal, gyro_magnitude(sample.gyro));
        if !is_target {
            if let Step::Ended(m) = step {
                sink.movement(&m, None, None);
            }
            return;
        }
        sink.signal(sample.t_us, signal);
        match step {
            Step::Started => self.gate.movement_started(),
            Step::Ended(m) => return self.finish_movement(&m, true, sink),
            Step::Quiet => {}
        }
        if self.sensors[i].detector.open_peak().is_some()
            && let Some(command) = self.gate.sample(sample.sensor_id, sample.t_us, signal)
        {
            sink.reward(&command);
        }
    }

    /// A gap before the sample of sensor `i` at `t_us`: bridged when short, else the open
    /// movement is closed where the samples stopped and the filter starts afresh.
    fn on_gap(&mut self, i: usize, step: CounterStep, t_us: u64, sink: &mut impl PipelineSink) {
        let max = self.config.detector.max_bridged_records;
        let rate_hz = self.config.rate_hz as u16;
        let state = &mut self.sensors[i];
        let after_us = state.detector.last_t_us();
        let gap = Gap {
            sensor_id: state.id,
            after_us,
            lost: step.lost_at(after_us, t_us, rate_hz),
            bridged: matches!(step, CounterStep::Lost(n) if n <= max),
        };
        sink.gap(&gap);
        if gap.bridged {
            state.detector.bridge(gap.lost);
            return;
        }
        state.filter.reset();
        if let Some(m) = state.detector.cut() {
            self.finish_movement(&m, i == self.target, sink);
        }
    }

    /// Closes every segment that ended before `t_us`, unless a movement open across its end
    /// still has its peak inside it (its membership is not known yet).
    fn advance_segments(
        &mut self,
        t_us: u64,
        policy: &mut impl ThresholdPolicy,
        sink: &mut impl PipelineSink,
    ) {
        let segment_us = self.config.segment_us;
        let open_peak = self.sensors[self.target].detector.open_peak();
        while let Some(c) = &mut self.contingency {
            let Some(start) = c.open else { return };
            let end = start + segment_us;
            if t_us < end || open_peak.is_some_and(|(peak_us, _)| peak_us < end) {
                return;
            }
            let record = c.tally.close(c.index, start, end);
            sink.segment(&record);
            c.index += 1;
            c.complete += 1;
            if c.complete == c.segments {
                self.contingency = None;
                self.gate.set_active(false);
                return;
            }
            c.open = Some(end);
            let next = policy.next_threshold(&record);
            c.tally = SegmentTally::new(next);
            self.gate.set_threshold(next);
        }
    }

    fn finish_movement(&mut self, m: &Movement, is_target: bool, sink: &mut impl PipelineSink) {
        if !is_target {
            sink.movement(m, None, None);
            return;
        }
        let segment_us = self.config.segment_us;
        let segment = self.contingency.as_mut().and_then(|c| {
            let start = c.open?;
            (m.peak_us >= start && m.peak_us < start + segment_us).then(|| {
                c.tally.add(m.peak_mps2);
                c.index
            })
        });
        let outcome = match self.gate.movement_outcome(segment.is_some()) {
            Outcome::Rewarded => Outcome::Rewarded,
            _ if self.paused => Outcome::Paused,
            outcome => outcome,
        };
        sink.movement(m, Some(outcome), segment);
    }
}
