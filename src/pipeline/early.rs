//! The gate's decision for the rewarded sensor taken ahead, where its samples first arrive.
//!
//! A live session's samples reach the core through the ring, on the processing thread, a
//! second wake-up after the reader's: on a loaded 2-CPU machine that wake-up was the reward's
//! tail (BENCHMARKS.md, issue 31). Yet for most samples the gate's answer follows from a few
//! numbers the core knows after the samples before: θ, the open segment's end, when the
//! robot is free, whether the current movement may still cross θ. [`EarlyTerms`] are those
//! numbers, published by the processing thread after it has processed the rewarded sensor's
//! sample `last_counter`; [`EarlyTerms::judge`] takes the sensor's next samples on the reader
//! thread and says, for each, that the gate fires at it ([`Verdict::Fire`]), that it does
//! not and the terms still hold for the sample after ([`Verdict::Pass`]), or that the answer
//! needs the core ([`Verdict::Void`]: a gap, a segment's end, a signal between θ and the
//! detector's floor, a crossing while the robot pauses). The ring still carries every sample
//! to the detector, in order, and the core still fires at the sample the reader fired at: the
//! terms only let the robot hear of it sooner. Property tested against [`Pipeline`] below.
//!
//! [`Pipeline`]: super::Pipeline

use super::sample::ImuSample;
use super::signal::raw_signal;
use contingency_protocol::imu::CounterStep;

/// What the reader needs to take the gate's decision for the rewarded sensor's next samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EarlyTerms {
    /// The rewarded sensor.
    pub target: u16,
    /// The counter of its last sample the core processed; the terms hold from the next.
    pub last_counter: u32,
    /// θ of the open segment, m/s².
    pub threshold_mps2: f32,
    /// The detector's floor, m/s² (a movement is open after a sample above it).
    pub floor_mps2: f32,
    /// Gravity the signal subtracts, m/s².
    pub gravity_mps2: f32,
    /// Sensor time at which the open segment ends (θ may change there), µs.
    pub segment_end_us: u64,
    /// Sensor time from which the robot is free to kick, µs.
    pub free_from_us: u64,
    /// Where the rewarded sensor's movement stands.
    pub movement: EarlyMovement,
}

/// Where the rewarded sensor's movement stands, as far as the gate is concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EarlyMovement {
    /// No movement is open: the next sample above the floor begins one (its crossing still
    /// to come).
    Idle,
    /// A movement may be open, and has not crossed θ.
    NotCrossed,
}

/// The gate's answer for one sample, taken ahead.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The gate fires at this sample.
    Fire,
    /// It does not; the terms hold for the next sample.
    Pass,
    /// Only the core can tell; the terms hold no longer.
    Void,
}

impl EarlyTerms {
    /// The gate's answer for `sample`, the terms moved past it on [`Verdict::Pass`]. Samples
    /// of other sensors pass: they never move the gate.
    #[inline]
    pub fn judge(&mut self, sample: &ImuSample) -> Verdict {
        if sample.sensor_id != self.target {
            return Verdict::Pass;
        }
        if CounterStep::between(self.last_counter, sample.counter) != CounterStep::Next
            || sample.t_us >= self.segment_end_us
        {
            return Verdict::Void;
        }
        self.last_counter = sample.counter;
        let signal = raw_signal(sample.accel, self.gravity_mps2);
        let above_floor = signal > self.floor_mps2;
        if signal <= self.threshold_mps2 {
            if above_floor {
                self.movement = EarlyMovement::NotCrossed;
            }
            return Verdict::Pass;
        }
        match (above_floor, self.movement) {
            (true, _) if sample.t_us >= self.free_from_us => Verdict::Fire,
            // Idle, the sample starts no movement: the gate is not asked.
            (false, EarlyMovement::Idle) => Verdict::Pass,
            // The robot still pauses (the movement is blocked), or a signal between θ and
            // the floor in a movement that may have ended.
            _ => Verdict::Void,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{
        Gap, GateConfig, Movement, Outcome, Pipeline, PipelineConfig, PipelineSink, RewardCommand,
    };
    use super::*;
    use contingency_model::STANDARD_GRAVITY;
    use contingency_model::segment::SegmentRecord;
    use proptest::prelude::*;

    /// The rewards a pipeline ordered, by trigger time.
    #[derive(Default)]
    struct Rewards(Vec<u64>);

    impl PipelineSink for Rewards {
        fn movement(&mut self, _: &Movement, _: Option<Outcome>, _: Option<u32>) {}
        fn reward(&mut self, command: &RewardCommand) {
            self.0.push(command.trigger_us);
        }
        fn segment(&mut self, _: &SegmentRecord) {}
        fn gap(&mut self, _: &Gap) {}
    }

    /// A θ per closed segment, cycling through `levels`.
    struct Levels(Vec<f32>, usize);

    impl super::super::ThresholdPolicy for Levels {
        fn next_threshold(&mut self, _: &SegmentRecord) -> f32 {
            self.1 += 1;
            self.0[self.1 % self.0.len()]
        }
    }

    /// One record of a stream: which sensor, the signal it carries, how many records of the
    /// sensor were lost before it.
    fn stream() -> impl Strategy<Value = Vec<(bool, f32, u32)>> {
        let record = (
            prop::bool::weighted(0.7),
            prop_oneof![3 => 0.0f32..2.0, 2 => 2.0f32..9.0, 1 => -1.0f32..0.0],
            prop_oneof![30 => Just(0u32), 1 => 1u32..12],
        );
        prop::collection::vec(record, 50..600)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        /// From wherever the core publishes its terms, the reader's verdicts agree with the
        /// pipeline sample by sample until one is void: it fires where the gate fires, and
        /// passes only samples the gate lets by.
        #[test]
        fn the_reader_fires_exactly_where_the_gate_fires(
            records in stream(),
            levels in prop::collection::vec(1.0f32..8.0, 1..4),
            pause_ms in 0u64..300,
            segment_ms in 200u64..3000,
            segments in 1u32..6,
        ) {
            let config = PipelineConfig {
                target_sensor: 1,
                gate: GateConfig { extra_pause_us: pause_ms * 1000 },
                segment_us: segment_ms * 1000,
                ..PipelineConfig::default()
            };
            let mut pipeline = Pipeline::new(config, &[1, 2]);
            let mut policy = Levels(levels.clone(), 0);
            let mut sink = Rewards::default();
            pipeline.start_contingency(0, 0, segments, levels[0]);
            let mut counters = [0u32; 2];
            let (mut terms, mut kick_ends_at) = (None::<EarlyTerms>, None);
            for (i, &(target, signal, lost)) in records.iter().enumerate() {
                let t_us = i as u64 * 3_906;
                if kick_ends_at == Some(i) {
                    pipeline.robot_done(t_us);
                }
                let sensor = usize::from(!target);
                counters[sensor] += 1 + lost;
                let sample = ImuSample {
                    sensor_id: sensor as u16 + 1,
                    counter: counters[sensor],
                    t_us,
                    accel: [0.0, 0.0, STANDARD_GRAVITY + signal],
                    gyro: [0.0; 3],
                };
                let verdict = terms.as_mut().map(|t| t.judge(&sample));
                let before = sink.0.len();
                pipeline.on_sample(&sample, &mut policy, &mut sink);
                let fired = sink.0.len() > before;
                match verdict {
                    Some(Verdict::Fire) => {
                        prop_assert!(fired, "the reader fired at {t_us} µs, the gate did not");
                    }
                    Some(Verdict::Pass) => {
                        prop_assert!(!fired, "the reader passed {t_us} µs, the gate fired");
                    }
                    _ => {}
                }
                if fired {
                    // The kick ends a few records later, the robot pausing after it.
                    kick_ends_at = Some(i + 1 + i % 40);
                }
                // The processing thread publishes afresh once the terms are spent, and
                // sometimes while they still hold.
                let spent = matches!(verdict, None | Some(Verdict::Fire | Verdict::Void));
                if spent || kick_ends_at == Some(i + 1) || i % 13 == 0 {
                    terms = pipeline.early_terms();
                }
            }
        }
    }

    /// The study's two kinds of reward: a kick straight from rest, and a movement that rises
    /// through the floor to θ after the last kick ended and its movement with it.
    #[test]
    fn a_kick_from_rest_and_one_that_rises_to_theta_are_both_fired_ahead() {
        let mut pipeline = Pipeline::new(PipelineConfig::default(), &[0]);
        let mut sink = Rewards::default();
        pipeline.start_contingency(0, 0, 1, 5.0);
        let at = |counter: u32, signal: f32| ImuSample {
            sensor_id: 0,
            counter,
            t_us: u64::from(counter) * 7_812,
            accel: [0.0, STANDARD_GRAVITY + signal, 0.0],
            gyro: [0.0; 3],
        };
        // Feeds both, from `first` on; the verdicts.
        let mut feed = |pipeline: &mut Pipeline, first: u32, signals: &[f32]| {
            let mut terms = pipeline.early_terms().expect("the gate is armed");
            let verdicts: Vec<Verdict> = (first..)
                .zip(signals)
                .map(|(c, &s)| {
                    pipeline.on_sample(&at(c, s), &mut 5.0, &mut sink);
                    terms.judge(&at(c, s))
                })
                .collect();
            verdicts
        };
        pipeline.on_sample(&at(0, 0.1), &mut 5.0, &mut Rewards::default());
        let v = feed(&mut pipeline, 1, &[0.2, 6.0]);
        assert_eq!(v, [Verdict::Pass, Verdict::Fire]);
        assert_eq!(pipeline.early_terms(), None, "the robot is busy");
        // The kick ends while its movement goes on: the gate waits for the next movement,
        // which only the detector can tell.
        pipeline.robot_done(at(2, 0.0).t_us);
        pipeline.on_sample(&at(3, 7.0), &mut 5.0, &mut Rewards::default());
        assert_eq!(pipeline.early_terms(), None);
        for c in 4..=15 {
            pipeline.on_sample(&at(c, 0.0), &mut 5.0, &mut Rewards::default());
        }
        let v = feed(&mut pipeline, 16, &[4.0, 4.5, 5.5]);
        assert_eq!(v, [Verdict::Pass, Verdict::Pass, Verdict::Fire]);
        assert_eq!(sink.0, [at(2, 0.0).t_us, at(18, 0.0).t_us]);
    }
}
