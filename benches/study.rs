//! The cost of `contingency study` and of the optimum behind its `optimal` policy, for the 8
//! shipped infants: the study of 5 policies (fixed-floor, fixed-level, staircase, q-eq3,
//! q-harder) × 100 seeds, the same with `optimal` as a sixth, and value iteration alone and
//! with its Monte Carlo estimate. Figures are recorded in `BENCHMARKS.md`.
//!
//! `cargo bench --bench study` (ROUNDS=N, default 5); the last line is JSON:
//! `{"study_5x100_s", "study_6x100_s", "value_iteration_all_8_s", "optimum_all_8_s"}`
//! (medians over the rounds).

use contingency::adaptation::optimal::{estimate, optimum};
use contingency::adaptation::settings::TrainSettings;
use contingency::adaptation::study::{InfantStudy, Policy, StudyPlan, assemble, study};
use contingency::shard::Shard;
use contingency_model::profile::Profile;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

fn profiles() -> Vec<Profile> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants");
    (1..=8)
        .map(|i| Profile::load(&dir.join(format!("U0{i}.toml"))).expect("shipped profile"))
        .collect()
}

/// The median of `rounds` timings of `f`, s.
/// The whole study: every infant's sessions, assembled into its rows.
fn whole(plan: &StudyPlan, profiles: &[Profile]) -> Vec<InfantStudy> {
    let parts = study(plan, profiles, Shard::WHOLE);
    parts.into_iter().map(|p| assemble(plan, p)).collect()
}

fn median_s(rounds: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..rounds)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn main() {
    let rounds: usize = std::env::var("ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5)
        .max(1);
    let profiles = profiles();
    let five = StudyPlan::new(TrainSettings::CALIBRATED, &Policy::DEFAULT[..5]);
    let six = StudyPlan::new(TrainSettings::CALIBRATED, &Policy::DEFAULT);
    let study5 = median_s(rounds, || {
        black_box(whole(&five, &profiles));
    });
    println!("study, 8 infants × 5 policies × 100 seeds: median {study5:.2} s of {rounds}");
    let study6 = median_s(rounds, || {
        black_box(whole(&six, &profiles));
    });
    println!("study, 8 infants × 6 policies (with optimal) × 100 seeds: median {study6:.2} s");
    let settings = TrainSettings::CALIBRATED;
    let mdps: Vec<_> = profiles
        .iter()
        .map(|p| estimate(&settings, p, 10_000, settings.seed))
        .collect();
    let solve = median_s(rounds, || {
        for mdp in &mdps {
            black_box(mdp.solve());
        }
    });
    println!(
        "value iteration, all 8 infants' MDPs: median {:.1} µs",
        solve * 1e6
    );
    let whole = median_s(rounds, || {
        std::thread::scope(|scope| {
            for p in &profiles {
                scope.spawn(|| black_box(optimum(&settings, p, 10_000)));
            }
        });
    });
    println!(
        "optimum with its Monte Carlo estimate and check (10 000 + 20 000 sessions), all 8, one thread each: median {whole:.2} s"
    );
    println!(
        "{}",
        serde_json::json!({
            "study_5x100_s": study5,
            "study_6x100_s": study6,
            "value_iteration_all_8_s": solve,
            "optimum_all_8_s": whole,
        })
    );
}
