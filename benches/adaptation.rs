//! Training 50 episodes × 20 segments for all eight profiled infants, and simulated segments
//! per second on one core. Figures are recorded in `BENCHMARKS.md`.
//!
//! `cargo bench --bench adaptation`

use contingency::adaptation::settings::TrainSettings;
use contingency_model::engagement::{EngagementModel, EngagementParams};
use contingency_model::groups::PeakSampler;
use contingency_model::infant::{SimulatedInfant, Steady};
use contingency_model::profile::Profile;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::PathBuf;

fn profiles() -> Vec<Profile> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants");
    (1..=8)
        .map(|i| Profile::load(&dir.join(format!("U0{i}.toml"))).expect("shipped profile"))
        .collect()
}

fn bench(c: &mut Criterion) {
    let profiles = profiles();
    // The calibrated defaults of `contingency train` and `sim`.
    let settings = TrainSettings::CALIBRATED;
    c.bench_function("train_50x20_all_8_infants", |b| {
        b.iter(|| {
            for p in &profiles {
                black_box(settings.train(p, |_| {}).table().q);
            }
        })
    });
    let mut group = c.benchmark_group("simulated_segments");
    const SEGMENTS: u64 = 100_000;
    group.throughput(Throughput::Elements(SEGMENTS));
    let u05 = &profiles[4];
    let sampler = PeakSampler::new(u05.peaks());
    group.bench_function("u05_at_mid_low_steady", |b| {
        b.iter(|| {
            let mut infant =
                SimulatedInfant::new(u05.movements_per_segment, sampler.clone(), 3.0, Steady, 7);
            (0..SEGMENTS)
                .map(|_| u64::from(infant.segment(4.97).count_hits))
                .sum::<u64>()
        })
    });
    group.bench_function("u05_at_mid_low_learning", |b| {
        b.iter(|| {
            let engagement = EngagementModel::Learning.build(&EngagementParams::CALIBRATED);
            let mut infant = SimulatedInfant::new(
                u05.movements_per_segment,
                sampler.clone(),
                3.0,
                engagement,
                7,
            );
            (0..SEGMENTS)
                .map(|_| u64::from(infant.segment(4.97).count_hits))
                .sum::<u64>()
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
