//! The movement pipeline on synthetic legs with known answers.

use contingency::pipeline::synth::{Kick, SyntheticLeg};
use contingency::pipeline::{
    Gap, ImuSample, Movement, Outcome, Pipeline, PipelineConfig, PipelineSink, RewardCommand,
    ThresholdPolicy, sample_ring,
};
use contingency_model::segment::SegmentRecord;
use proptest::prelude::*;

const LEG: u16 = 7;
const RATE: u32 = 128;

#[derive(Debug, Default, Clone, PartialEq)]
struct Record {
    movements: Vec<(Movement, Option<Outcome>, Option<u32>)>,
    rewards: Vec<RewardCommand>,
    segments: Vec<SegmentRecord>,
    interrupted: Vec<SegmentRecord>,
    gaps: Vec<(u16, u64, u32, bool)>,
}

impl PipelineSink for Record {
    fn movement(&mut self, m: &Movement, outcome: Option<Outcome>, segment: Option<u32>) {
        self.movements.push((*m, outcome, segment));
    }
    fn reward(&mut self, command: &RewardCommand) {
        self.rewards.push(*command);
    }
    fn segment(&mut self, record: &SegmentRecord) {
        self.segments.push(*record);
    }
    fn interrupted(&mut self, record: &SegmentRecord) {
        self.interrupted.push(*record);
    }
    fn gap(&mut self, gap: &Gap) {
        self.gaps
            .push((gap.sensor_id, gap.after_us, gap.lost, gap.bridged));
    }
}

fn config() -> PipelineConfig {
    PipelineConfig {
        target_sensor: LEG,
        ..PipelineConfig::default()
    }
}

fn kick(start_s: f64, duration_s: f64, peak: f32) -> Kick {
    Kick {
        start_us: (start_s * 1e6) as u64,
        duration_us: (duration_s * 1e6) as u64,
        peak_mps2: peak,
    }
}

/// Runs `seconds` of the leg through a pipeline; `before` may act on it before each sample.
fn run(
    leg: &mut SyntheticLeg,
    seconds: u32,
    pipeline: &mut Pipeline,
    policy: &mut impl ThresholdPolicy,
    mut before: impl FnMut(&mut Pipeline, &ImuSample, &Record),
) -> Record {
    let mut record = Record::default();
    for counter in 0..seconds * RATE {
        let s = leg.sample(counter);
        before(pipeline, &s, &record);
        pipeline.on_sample(&s, policy, &mut record);
    }
    record
}

#[test]
fn every_kick_is_found_once_with_its_peak_within_two_percent_in_any_orientation() {
    let orientations = [
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 0.0],
        [0.3, -0.8, 0.5],
        [-0.6, -0.6, -0.5],
    ];
    for (o, dir) in orientations.iter().enumerate() {
        let mut leg = SyntheticLeg::new(LEG, RATE, *dir, 0.02, o as u64);
        for i in 0..40 {
            let peak = 4.0 + (i as f32 * 1.7) % 40.0;
            let duration = 0.2 + 0.01 * (i % 14) as f64;
            leg.kick(kick(1.0 + i as f64 * 1.5, duration, peak));
        }
        let mut pipeline = Pipeline::new(config(), &[LEG]);
        let record = run(&mut leg, 62, &mut pipeline, &mut 3.0f32, |_, _, _| {});
        assert_eq!(record.movements.len(), leg.kicks().len(), "orientation {o}");
        for ((m, outcome, _), k) in record.movements.iter().zip(leg.kicks()) {
            let truth = leg.sampled_peak(k);
            let err = (m.peak_mps2 - truth).abs() / truth;
            assert!(
                err < 0.02,
                "orientation {o}: peak {} for {truth}",
                m.peak_mps2
            );
            assert!(m.start_us >= k.start_us && m.end_us <= k.start_us + k.duration_us + 20_000);
            assert_eq!(*outcome, Some(Outcome::OutsideContingency));
        }
    }
}

#[test]
fn a_kick_exactly_at_the_threshold_is_not_rewarded_and_one_just_above_is() {
    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, 1.0], 0.0, 1);
    // A 0.25 s half-sine at 128 Hz has a sample at its crest only if timed so: take the
    // sampled peaks as θ.
    leg.kick(kick(1.0, 0.25, 8.0)).kick(kick(4.0, 0.25, 8.5));
    let theta = leg.sampled_peak(&leg.kicks()[0]);
    let mut pipeline = Pipeline::new(config(), &[LEG]);
    pipeline.start_contingency(0, 0, 1, theta);
    let record = run(&mut leg, 8, &mut pipeline, &mut theta.clone(), |_, _, _| {});
    let outcomes: Vec<_> = record.movements.iter().map(|m| m.1).collect();
    assert_eq!(
        outcomes,
        vec![Some(Outcome::BelowThreshold), Some(Outcome::Rewarded)]
    );
    assert_eq!(record.rewards.len(), 1);
    assert!(record.rewards[0].signal_mps2 > theta);
}

#[test]
fn the_gate_fires_at_the_first_crossing_not_at_the_peak() {
    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 1.0, 0.0], 0.0, 2);
    leg.kick(kick(2.0, 0.3, 20.0));
    let mut pipeline = Pipeline::new(config(), &[LEG]);
    pipeline.start_contingency(0, 0, 1, 5.0);
    let record = run(&mut leg, 4, &mut pipeline, &mut 5.0f32, |_, _, _| {});
    assert_eq!(record.rewards.len(), 1);
    let fire = record.rewards[0];
    let k = leg.kicks()[0];
    // The first sample with signal above 5: sin(π·x) > 0.25 → x > 0.0804 of 0.3 s.
    assert!(fire.signal_mps2 > 5.0 && fire.signal_mps2 < 7.0, "{fire:?}");
    assert!(fire.trigger_us < record.movements[0].0.peak_us);
    assert!(fire.trigger_us - k.start_us < 40_000);
}

#[test]
fn back_to_back_kicks_are_two_movements_and_the_second_waits_for_the_robot() {
    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, -1.0], 0.02, 3);
    // 0.25 s kicks with 0.2 s between them; then one 3 s later.
    leg.kick(kick(1.0, 0.25, 10.0))
        .kick(kick(1.45, 0.25, 12.0))
        .kick(kick(4.5, 0.25, 9.0));
    let mut pipeline = Pipeline::new(config(), &[LEG]);
    pipeline.start_contingency(0, 0, 1, 5.0);
    // The robot reports its kick done 1.2 s after each reward.
    let record = run(&mut leg, 8, &mut pipeline, &mut 5.0f32, |p, s, r| {
        if let Some(last) = r.rewards.last()
            && s.t_us == leg_time_after(last.trigger_us, 1_200_000)
        {
            p.robot_done(s.t_us);
        }
    });
    let outcomes: Vec<_> = record.movements.iter().map(|m| m.1).collect();
    assert_eq!(
        outcomes,
        vec![
            Some(Outcome::Rewarded),
            Some(Outcome::RobotBusy),
            Some(Outcome::Rewarded)
        ]
    );
    assert_eq!(record.rewards.len(), 2);
}

/// The first sample time at or after `t + delay` on the 128 Hz grid.
fn leg_time_after(t: u64, delay: u64) -> u64 {
    let target = t + delay;
    let c = (target * u64::from(RATE)).div_ceil(1_000_000);
    c * 1_000_000 / u64::from(RATE)
}

#[test]
fn an_extra_pause_after_the_robot_keeps_the_gate_shut() {
    let mut cfg = config();
    cfg.gate.extra_pause_us = 1_000_000;
    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, 1.0], 0.0, 4);
    leg.kick(kick(1.0, 0.25, 10.0))
        .kick(kick(2.5, 0.25, 10.0))
        .kick(kick(4.0, 0.25, 10.0));
    let mut pipeline = Pipeline::new(cfg, &[LEG]);
    pipeline.start_contingency(0, 0, 1, 5.0);
    let record = run(&mut leg, 6, &mut pipeline, &mut 5.0f32, |p, s, _| {
        if s.t_us == leg_time_after(1_300_000, 0) {
            p.robot_done(s.t_us); // quiet until 2.3 s: the kick at 2.5 s is rewarded
        }
        if s.t_us == leg_time_after(2_600_000, 0) {
            p.robot_done(s.t_us); // quiet until 3.6 s... and 4.0 s is rewarded
        }
    });
    let outcomes: Vec<_> = record.movements.iter().map(|m| m.1).collect();
    assert_eq!(outcomes, vec![Some(Outcome::Rewarded); 3]);

    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, 1.0], 0.0, 4);
    leg.kick(kick(1.0, 0.25, 10.0)).kick(kick(2.0, 0.25, 10.0));
    let mut pipeline = Pipeline::new(cfg, &[LEG]);
    pipeline.start_contingency(0, 0, 1, 5.0);
    let record = run(&mut leg, 4, &mut pipeline, &mut 5.0f32, |p, s, _| {
        if s.t_us == leg_time_after(1_300_000, 0) {
            p.robot_done(s.t_us); // quiet until 2.3 s: the kick at 2.0 s is not rewarded
        }
    });
    let outcomes: Vec<_> = record.movements.iter().map(|m| m.1).collect();
    assert_eq!(
        outcomes,
        vec![Some(Outcome::Rewarded), Some(Outcome::RobotBusy)]
    );
}

#[test]
fn a_kick_across_a_segment_boundary_belongs_to_the_segment_of_its_peak() {
    let mut cfg = config();
    cfg.segment_us = 2_000_000;
    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, 1.0], 0.0, 5);
    // Segment 0 is 0..2 s. Peak of the first at 1.85 s (in 0); of the second at 4.05 s (in 2,
    // though it starts in segment 1).
    leg.kick(kick(1.7, 0.3, 10.0)).kick(kick(3.9, 0.3, 6.0));
    let mut pipeline = Pipeline::new(cfg, &[LEG]);
    pipeline.start_contingency(0, 0, 3, 5.0);
    let record = run(&mut leg, 7, &mut pipeline, &mut 5.0f32, |_, _, _| {});
    let segments: Vec<_> = record.movements.iter().map(|m| m.2).collect();
    assert_eq!(segments, vec![Some(0), Some(2)]);
    let hits: Vec<u32> = record.segments.iter().map(|s| s.count_hits).collect();
    assert_eq!(hits, vec![1, 0, 1]);
    assert!(record.segments.iter().all(|s| s.disengaged));
    assert_eq!(record.segments[0].end_us, 2_000_000);
    assert_eq!(record.segments[2].start_us, 4_000_000);
}

#[test]
fn a_pause_cuts_the_segment_short_holds_rewards_and_the_phase_still_has_its_complete_segments() {
    let mut cfg = config();
    cfg.segment_us = 2_000_000;
    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, 1.0], 0.0, 5);
    // Rewarded at 0.5 s; paused from 1.0 s to 3.0 s (a kick at 2 s is `paused`); then two
    // complete segments from 3.0 s (a kick at 3.5 s rewarded).
    leg.kick(kick(0.5, 0.3, 10.0))
        .kick(kick(2.0, 0.3, 10.0))
        .kick(kick(3.5, 0.3, 10.0));
    let mut pipeline = Pipeline::new(cfg, &[LEG]);
    pipeline.start_contingency(0, 0, 2, 6.0);
    let mut record = Record::default();
    for counter in 0..9 * RATE {
        let s = leg.sample(counter);
        if s.t_us == 1_000_000 {
            pipeline.robot_done(s.t_us);
            pipeline.pause(s.t_us, &mut record);
        }
        if s.t_us == 3_000_000 {
            pipeline.resume(s.t_us);
        }
        pipeline.on_sample(&s, &mut 6.0f32, &mut record);
    }
    let outcomes: Vec<_> = record.movements.iter().map(|m| (m.1, m.2)).collect();
    assert_eq!(
        outcomes,
        vec![
            (Some(Outcome::Rewarded), Some(0)),
            (Some(Outcome::Paused), None),
            (Some(Outcome::Rewarded), Some(1)),
        ]
    );
    assert_eq!(record.rewards.len(), 2);
    let cut = &record.interrupted;
    assert_eq!((cut.len(), cut[0].index, cut[0].end_us), (1, 0, 1_000_000));
    let complete: Vec<_> = record
        .segments
        .iter()
        .map(|s| (s.index, s.start_us))
        .collect();
    assert_eq!(complete, vec![(1, 3_000_000), (2, 5_000_000)]);
    assert!(!pipeline.in_contingency());
}

#[test]
fn a_short_gap_is_bridged_the_kick_stays_one_movement_with_its_missing_records_counted() {
    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, 1.0], 0.0, 6);
    leg.kick(kick(1.0, 0.3, 10.0)).kick(kick(3.0, 0.3, 10.0));
    let mut pipeline = Pipeline::new(config(), &[LEG]);
    let mut record = Record::default();
    // Inside the first kick: 3, 1 and 8 records lost (8 is the most bridged by default).
    let lost = |c: &u32| (136..139).contains(c) || *c == 142 || (148..156).contains(c);
    for counter in (0..5 * RATE).filter(|c| !lost(c)) {
        pipeline.on_sample(&leg.sample(counter), &mut 3.0f32, &mut record);
    }
    let gaps: Vec<(u32, bool)> = record.gaps.iter().map(|g| (g.2, g.3)).collect();
    assert_eq!(gaps, vec![(3, true), (1, true), (8, true)]);
    assert_eq!(record.movements.len(), 2, "{:?}", record.movements);
    let first = record.movements[0].0;
    assert!(!first.cut_by_gap);
    assert_eq!(first.missing_records, 12);
    assert_eq!(record.movements[1].0.missing_records, 0);
    assert!((first.peak_mps2 - record.movements[1].0.peak_mps2).abs() < 0.5);
}

#[test]
fn a_gap_in_the_samples_closes_the_open_movement_and_is_reported() {
    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, 1.0], 0.0, 6);
    leg.kick(kick(1.0, 0.3, 10.0)).kick(kick(3.0, 0.3, 10.0));
    let mut pipeline = Pipeline::new(config(), &[LEG]);
    let mut record = Record::default();
    let lost = 140..150u32; // 1.09 s to 1.17 s: inside the first kick
    for counter in (0..5 * RATE).filter(|c| !lost.contains(c)) {
        pipeline.on_sample(&leg.sample(counter), &mut 3.0f32, &mut record);
    }
    assert_eq!(record.gaps, vec![(LEG, leg.time_of(139), 10, false)]);
    assert_eq!(record.movements.len(), 3, "{:?}", record.movements);
    let first = record.movements[0].0;
    assert!(first.cut_by_gap);
    assert_eq!(first.end_us, leg.time_of(139));
    assert!(!record.movements[2].0.cut_by_gap);
}

#[test]
fn other_sensors_are_detected_and_recorded_but_not_gated() {
    let mut right = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, 1.0], 0.0, 7);
    let mut left = SyntheticLeg::new(8, RATE, [1.0, 0.0, 0.0], 0.0, 8);
    left.kick(kick(1.0, 0.3, 15.0));
    right.kick(kick(2.0, 0.3, 15.0));
    let mut pipeline = Pipeline::new(config(), &[LEG, 8]);
    pipeline.start_contingency(0, 0, 1, 5.0);
    let mut record = Record::default();
    for c in 0..4 * RATE {
        pipeline.on_sample(&left.sample(c), &mut 5.0f32, &mut record);
        pipeline.on_sample(&right.sample(c), &mut 5.0f32, &mut record);
    }
    let seen: Vec<_> = record
        .movements
        .iter()
        .map(|(m, o, _)| (m.sensor_id, *o))
        .collect();
    assert_eq!(seen, vec![(8, None), (LEG, Some(Outcome::Rewarded))]);
    assert_eq!(record.rewards.len(), 1);
}

/// A policy that raises θ by one step each segment, to see θ follow the policy.
struct Staircase(f32);
impl ThresholdPolicy for Staircase {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        closed.threshold_mps2 + self.0
    }
}

fn kicks_strategy() -> impl Strategy<Value = Vec<(u32, u32, f32)>> {
    // (start in 10 ms steps, duration 200..350 ms, peak 3.5..40)
    prop::collection::vec((0u32..5_500, 20u32..35, 3.5f32..40.0), 0..60)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Each segment's record equals Eq. 1 and Eq. 3 recomputed from the recorded movements
    /// whose peak lies in it, with the segment's θ.
    #[test]
    fn segment_records_equal_eq1_and_eq3_recomputed_from_the_movements(
        raw in kicks_strategy(), seed in any::<u64>()
    ) {
        let mut leg = SyntheticLeg::new(LEG, RATE, [0.2, -0.5, 0.8], 0.05, seed);
        let mut last_end = 0u64;
        let mut starts: Vec<_> = raw.clone();
        starts.sort_by_key(|k| k.0);
        for (start, dur, peak) in starts {
            let start_us = u64::from(start) * 10_000 + 500_000;
            if start_us < last_end + 150_000 {
                continue;
            }
            let duration_us = u64::from(dur) * 10_000;
            last_end = start_us + duration_us;
            leg.kick(Kick { start_us, duration_us, peak_mps2: peak });
        }
        let mut cfg = config();
        cfg.segment_us = 5_000_000;
        let mut pipeline = Pipeline::new(cfg, &[LEG]);
        pipeline.start_contingency(1_000_000, 0, 10, 4.0);
        let record = run(&mut leg, 58, &mut pipeline, &mut Staircase(2.5), |p, s, r| {
            if let Some(last) = r.rewards.last()
                && s.t_us == leg_time_after(last.trigger_us, 1_200_000)
            {
                p.robot_done(s.t_us);
            }
        });
        prop_assert_eq!(record.segments.len(), 10);
        for seg in &record.segments {
            prop_assert!((seg.threshold_mps2 - (4.0 + 2.5 * seg.index as f32)).abs() < 1e-4);
            let peaks: Vec<f64> = record
                .movements
                .iter()
                .filter(|(m, _, s)| {
                    *s == Some(seg.index) && m.peak_us >= seg.start_us && m.peak_us < seg.end_us
                })
                .map(|(m, _, _)| f64::from(m.peak_mps2))
                .collect();
            let theta = f64::from(seg.threshold_mps2);
            let succ: Vec<f64> = peaks.iter().copied().filter(|p| *p > theta).collect();
            let hits = peaks.len() as f64;
            let avg = if succ.is_empty() { 0.0 } else { succ.iter().sum::<f64>() / succ.len() as f64 };
            let reward = if peaks.is_empty() { 0.0 } else { avg * succ.len() as f64 / hits };
            prop_assert_eq!(seg.count_hits as usize, peaks.len());
            prop_assert_eq!(seg.count_succ_hits as usize, succ.len());
            prop_assert!((seg.avg_succ_acc - avg).abs() < 1e-9);
            prop_assert!((seg.reward - reward).abs() < 1e-9);
            prop_assert_eq!(seg.disengaged, peaks.len() < 2);
        }
        // Every rewarded movement crossed the θ of its time, and no reward came while the
        // robot was busy: rewards are at least 1.2 s apart.
        for pair in record.rewards.windows(2) {
            prop_assert!(pair[1].trigger_us - pair[0].trigger_us >= 1_200_000);
        }
        for r in &record.rewards {
            prop_assert!(r.signal_mps2 > r.threshold_mps2);
        }
    }

    /// The same samples give the same record whatever the chunking through the ring.
    #[test]
    fn the_record_does_not_depend_on_how_samples_arrive(
        raw in kicks_strategy(), chunks in prop::collection::vec(1usize..200, 1..10)
    ) {
        let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.6, 0.8], 0.05, 11);
        let mut last_end = 0;
        let mut starts = raw;
        starts.sort_by_key(|k| k.0);
        for (start, dur, peak) in starts {
            let start_us = u64::from(start) * 10_000;
            if start_us < last_end + 150_000 { continue; }
            last_end = start_us + u64::from(dur) * 10_000;
            leg.kick(Kick { start_us, duration_us: u64::from(dur) * 10_000, peak_mps2: peak });
        }
        let samples: Vec<ImuSample> = (0..56 * RATE).map(|c| leg.sample(c)).collect();
        let one_by_one = {
            let mut p = Pipeline::new(config(), &[LEG]);
            p.start_contingency(0, 0, 5, 6.0);
            let mut r = Record::default();
            for s in &samples { p.on_sample(s, &mut 6.0f32, &mut r); }
            r
        };
        let (mut tx, mut rx) = sample_ring(256);
        let mut p = Pipeline::new(config(), &[LEG]);
        p.start_contingency(0, 0, 5, 6.0);
        let mut r = Record::default();
        let mut at = 0;
        let mut turn = 0;
        while at < samples.len() {
            let n = chunks[turn % chunks.len()].min(samples.len() - at);
            turn += 1;
            for s in &samples[at..at + n] { prop_assert!(tx.push(*s)); }
            at += n;
            while let Some(s) = rx.pop() { p.on_sample(&s, &mut 6.0f32, &mut r); }
        }
        prop_assert_eq!(rx.dropped(), 0);
        prop_assert_eq!(r, one_by_one);
    }
}

#[test]
fn with_a_gyro_onset_a_knock_without_rotation_is_no_movement() {
    let mut cfg = config();
    cfg.detector.onset_gyro_rad_s = Some(0.05);
    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, 1.0], 0.0, 9);
    leg.kick(kick(1.0, 0.3, 10.0));
    let mut pipeline = Pipeline::new(cfg, &[LEG]);
    let mut record = Record::default();
    for c in 0..3 * RATE {
        pipeline.on_sample(&leg.sample(c), &mut 5.0f32, &mut record);
    }
    assert_eq!(record.movements.len(), 1, "the kick turns the shank");

    let mut pipeline = Pipeline::new(cfg, &[LEG]);
    let mut record = Record::default();
    for c in 0..3 * RATE {
        let s = ImuSample {
            gyro: [0.0; 3],
            ..leg.sample(c)
        };
        pipeline.on_sample(&s, &mut 5.0f32, &mut record);
    }
    assert!(record.movements.is_empty(), "{:?}", record.movements);
}

#[test]
fn a_restarted_or_repeated_counter_is_a_closing_gap_sized_by_the_sync_clock_not_a_panic() {
    let mut pipeline = Pipeline::new(config(), &[LEG]);
    let mut record = Record::default();
    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, 1.0], 0.0, 10);
    // (counter, record tick of the sync time): the stream restarts its counters (as at each
    // `start`) while the sync clock runs on.
    let records = [
        (0u32, 0u32),
        (1, 1),
        (2, 2),
        (2, 3),
        (0, 10),
        (1, 11),
        (u32::MAX, 12),
    ];
    for (counter, tick) in records.into_iter().chain([(0, 13)]) {
        let s = ImuSample {
            counter,
            ..leg.sample(tick)
        };
        pipeline.on_sample(&s, &mut 5.0f32, &mut record);
    }
    // 2 → 2 repeats, 2 → 0 goes back, 1 → u32::MAX is a step back modulo 2³² (the driver's
    // rule, `CounterStep`): three restarts, the records lost counted by the sync clock;
    // u32::MAX → 0 is the wrap, no gap.
    let lost: Vec<(u32, bool)> = record.gaps.iter().map(|g| (g.2, g.3)).collect();
    assert_eq!(lost, vec![(0, false), (6, false), (0, false)]);
}

#[test]
fn a_demonstration_kick_keeps_the_gate_shut_until_the_robot_is_done() {
    let mut leg = SyntheticLeg::new(LEG, RATE, [0.0, 0.0, 1.0], 0.0, 12);
    leg.kick(kick(1.0, 0.25, 10.0)).kick(kick(3.0, 0.25, 10.0));
    let mut pipeline = Pipeline::new(config(), &[LEG]);
    pipeline.start_contingency(0, 0, 1, 5.0);
    pipeline.robot_busy(); // a demonstration kick is playing
    let record = run(&mut leg, 5, &mut pipeline, &mut 5.0f32, |p, s, _| {
        if s.t_us == leg_time_after(2_000_000, 0) {
            p.robot_done(s.t_us);
        }
    });
    let outcomes: Vec<_> = record.movements.iter().map(|m| m.1).collect();
    assert_eq!(
        outcomes,
        vec![Some(Outcome::RobotBusy), Some(Outcome::Rewarded)]
    );
}
