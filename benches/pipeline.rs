//! Samples per second through ring + signal + detector + gate + segments on one core.
//! Figures are recorded in `BENCHMARKS.md`.
//!
//! `cargo bench --bench pipeline`

use contingency::pipeline::synth::kicking_session;
use contingency::pipeline::{
    Movement, Outcome, Pipeline, PipelineConfig, PipelineSink, RewardCommand, sample_ring,
};
use contingency_model::segment::SegmentRecord;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

/// Counts the results and plays a robot that ends its kick 1.2 s after each reward.
#[derive(Default)]
struct Robot {
    movements: u64,
    rewards: u64,
    done_at: Option<u64>,
}

impl PipelineSink for Robot {
    fn movement(&mut self, m: &Movement, _: Option<Outcome>, _: Option<u32>) {
        black_box(m);
        self.movements += 1;
    }
    fn reward(&mut self, command: &RewardCommand) {
        self.rewards += 1;
        self.done_at = Some(command.trigger_us + 1_200_000);
    }
    fn segment(&mut self, record: &SegmentRecord) {
        black_box(record);
    }
    fn gap(&mut self, _: &contingency::pipeline::Gap) {}
}

fn bench(c: &mut Criterion) {
    // 10 minutes of four sensors at 128 Hz with a kick every 1.5 s on each: 307 200 samples.
    let samples = kicking_session(4, 600);
    let mut group = c.benchmark_group("pipeline");
    group.throughput(Throughput::Elements(samples.len() as u64));
    group.sample_size(30);
    group.bench_function("ring_detector_gate_4_sensors", |b| {
        b.iter(|| {
            let config = PipelineConfig {
                target_sensor: 0,
                ..PipelineConfig::default()
            };
            let mut pipeline = Pipeline::new(config, &[0, 1, 2, 3]);
            pipeline.start_contingency(0, 0, 12, 7.0);
            let (mut tx, mut rx) = sample_ring(4096);
            let mut robot = Robot::default();
            let mut policy = 7.0f32;
            for chunk in samples.chunks(1024) {
                for s in chunk {
                    tx.push(*s);
                }
                while let Some(s) = rx.pop() {
                    if robot.done_at.is_some_and(|t| s.t_us >= t) {
                        pipeline.robot_done(s.t_us);
                        robot.done_at = None;
                    }
                    pipeline.on_sample(&s, &mut policy, &mut robot);
                }
            }
            assert!(robot.rewards > 100);
            robot.movements
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
