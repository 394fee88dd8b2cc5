//! Does `contingency infer` work? Simulation-based calibration (Talts et al. 2018) and the
//! intervals' width against the number of sessions, on datasets the simulated infant lives
//! with parameters drawn from the default priors over U05's profile.
//!
//! For each of N datasets: θ* from the prior, K sessions (the live protocol's phases, θ over
//! U05's levels 0-1-1-2-2-2-3-3-3-2-2-1), the posterior by `infer`'s sampler (PARTICLES
//! particles), 99 of them taken evenly; θ*'s rank among them (0..=99) and whether the 90 %
//! interval holds it. Ranks binned in 10 are uniform when inference is right: the χ² (9 df;
//! 16.9 is its 5 % point) says how far from that each parameter's are. Figures are recorded
//! in docs/inference.md.
//!
//! `cargo bench --bench infer_calibration` (SBC_N datasets at 3 sessions, default 100;
//! WIDTH_N datasets at 1, 3 and 10 sessions for the widths, default 20; PARTICLES, default
//! 250).
//! The last line is JSON: `{"sbc": {NAME: {"coverage90", "rank_chi2"}}, "width":
//! {"1": {NAME: mean width}, …}, "seconds_per_dataset"}`.

use contingency::inference::calibration::{self, ParamOutcome};
use contingency::inference::params::{Param, Space};
use contingency::inference::posterior;
use contingency::inference::simulate::{Schedule, simulate};
use contingency::inference::smc::Settings;
use contingency_model::profile::Profile;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// One dataset's outcome per parameter: θ* from the prior, `sessions` sessions at U05's
/// levels 0-1-1-2-2-2-3-3-3-2-2-1, the posterior with `particles` particles.
fn dataset(space: &Space, sessions: usize, particles: usize, seed: u64) -> Vec<ParamOutcome> {
    let truth = calibration::truth(space, seed);
    let infant = space.infant(&truth);
    let schedule = Schedule::levels(
        &space.profile.gamma(),
        &[0, 1, 1, 2, 2, 2, 3, 3, 3, 2, 2, 1],
    );
    let data: Vec<_> = (0..sessions as u64)
        .map(|k| simulate(&infant, &schedule, 0.0, seed * 100 + k, "sbc"))
        .collect();
    let settings = Settings {
        particles,
        seed,
        ..Settings::DEFAULT
    };
    let post = posterior(space.clone(), &data, &settings);
    calibration::outcomes(&post, &truth, seed)
}

fn main() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants");
    let profile = Profile::load(&dir.join("U05.toml")).expect("shipped profile");
    let space = Space::new(profile, &Param::DEFAULT, &[]);
    let (n, width_n, steps) = (env("SBC_N", 100), env("WIDTH_N", 20), env("PARTICLES", 250));
    let names: Vec<&str> = space.params.iter().map(|p| p.name()).collect();
    let start = Instant::now();
    let sbc: Vec<Vec<ParamOutcome>> = (0..n as u64)
        .map(|i| dataset(&space, 3, steps, 7000 + i))
        .collect();
    let per_dataset = start.elapsed().as_secs_f64() / n.max(1) as f64;
    let mut sbc_json = BTreeMap::new();
    println!("SBC over {n} datasets of 3 sessions ({per_dataset:.1} s a dataset):");
    println!("| parameter | 90 % coverage | rank χ² (9 df) |");
    println!("|---|---|---|");
    for (name, s) in names
        .iter()
        .zip(calibration::summarise(&space.priors, &sbc))
    {
        println!("| {name} | {:.2} | {:.1} |", s.coverage90, s.rank_chi2);
        sbc_json.insert(
            *name,
            serde_json::json!({"coverage90": s.coverage90, "rank_chi2": s.rank_chi2}),
        );
    }
    println!(
        "\nPrior mass inside the 90 % interval ÷ 0.9 (1: the prior's own width), {width_n} datasets each:"
    );
    println!("| parameter | 1 session | 3 sessions | 10 sessions |");
    println!("|---|---|---|---|");
    let by_k: Vec<(usize, Vec<Vec<ParamOutcome>>)> = [1, 3, 10]
        .into_iter()
        .map(|k| {
            let runs = (0..width_n as u64)
                .map(|i| dataset(&space, k, steps, 9000 + i))
                .collect();
            (k, runs)
        })
        .collect();
    let mean_width = |runs: &[Vec<ParamOutcome>], j: usize| {
        runs.iter()
            .map(|o| space.priors[j].share_within(o[j].ci90))
            .sum::<f64>()
            / runs.len().max(1) as f64
    };
    for (j, name) in names.iter().enumerate() {
        let row: Vec<String> = by_k
            .iter()
            .map(|(_, runs)| format!("{:.2}", mean_width(runs, j)))
            .collect();
        println!("| {name} | {} |", row.join(" | "));
    }
    let widths: BTreeMap<String, BTreeMap<&str, f64>> = by_k
        .iter()
        .map(|(k, runs)| {
            let per = names
                .iter()
                .enumerate()
                .map(|(j, name)| (*name, mean_width(runs, j)))
                .collect();
            (k.to_string(), per)
        })
        .collect();
    let json =
        serde_json::json!({"sbc": sbc_json, "width": widths, "seconds_per_dataset": per_dataset});
    println!("{json}");
}
