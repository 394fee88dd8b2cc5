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

use contingency::inference::params::{Param, Space};
use contingency::inference::posterior;
use contingency::inference::simulate::{Schedule, simulate};
use contingency::inference::smc::Settings;
use contingency_model::profile::Profile;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// Draws the rank is taken among.
const DRAWS: usize = 99;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// What one dataset gave for each parameter: θ*'s rank, whether the 90 % interval held it,
/// the interval's width.
struct Outcome {
    rank: Vec<usize>,
    covered: Vec<bool>,
    width: Vec<f64>,
}

fn dataset(space: &Space, sessions: usize, particles: usize, seed: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // θ* as the infant uses it (patience whole), from uniform coordinates.
    let z: Vec<f64> = space
        .priors
        .iter()
        .map(|_| {
            let u: f64 = rng.random_range(1e-9..1.0 - 1e-9);
            (u / (1.0 - u)).ln()
        })
        .collect();
    let truth = space.values(&z);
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
    let mut out = Outcome {
        rank: Vec::new(),
        covered: Vec::new(),
        width: Vec::new(),
    };
    for (j, prior) in space.priors.iter().enumerate() {
        let t = truth[j];
        let every = post.draws.len() / DRAWS;
        let mut values: Vec<f64> = post
            .draws
            .iter()
            .step_by(every.max(1))
            .take(DRAWS)
            .map(|d| d[j])
            .collect();
        values.sort_by(f64::total_cmp);
        let below = values.iter().filter(|v| **v < t).count();
        let ties = values.iter().filter(|v| **v == t).count();
        // Ties (a whole-number parameter) are split at random, as SBC prescribes.
        let rank = below
            + if ties > 0 {
                rng.random_range(0..=ties)
            } else {
                0
            };
        let q = |p: f64| contingency::inference::ppc::quantile(&values, p);
        let (lo, hi) = (q(0.05), q(0.95));
        out.rank.push(rank);
        out.covered.push(lo <= t && t <= hi);
        out.width.push(prior.share_within([lo, hi]));
    }
    out
}

fn chi2(ranks: &[usize]) -> f64 {
    let mut bins = [0usize; 10];
    for &r in ranks {
        bins[(r * 10 / (DRAWS + 1)).min(9)] += 1;
    }
    let expected = ranks.len() as f64 / 10.0;
    bins.iter()
        .map(|&o| (o as f64 - expected).powi(2) / expected)
        .sum()
}

fn main() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants");
    let profile = Profile::load(&dir.join("U05.toml")).expect("shipped profile");
    let space = Space::new(profile, &Param::DEFAULT, &[]);
    let (n, width_n, steps) = (env("SBC_N", 100), env("WIDTH_N", 20), env("PARTICLES", 250));
    let names: Vec<&str> = space.params.iter().map(|p| p.name()).collect();
    let start = Instant::now();
    let sbc: Vec<Outcome> = (0..n as u64)
        .map(|i| dataset(&space, 3, steps, 7000 + i))
        .collect();
    let per_dataset = start.elapsed().as_secs_f64() / n.max(1) as f64;
    let mut sbc_json = BTreeMap::new();
    println!(
        "SBC over {n} datasets of 3 sessions, {DRAWS} draws each ({per_dataset:.1} s a dataset):"
    );
    println!("| parameter | 90 % coverage | rank χ² (9 df) |");
    println!("|---|---|---|");
    for (j, name) in names.iter().enumerate() {
        let coverage = sbc.iter().filter(|o| o.covered[j]).count() as f64 / n.max(1) as f64;
        let ranks: Vec<usize> = sbc.iter().map(|o| o.rank[j]).collect();
        let stat = chi2(&ranks);
        println!("| {name} | {coverage:.2} | {stat:.1} |");
        sbc_json.insert(
            *name,
            serde_json::json!({"coverage90": coverage, "rank_chi2": stat}),
        );
    }
    let mut widths = BTreeMap::new();
    println!(
        "\nPrior mass inside the 90 % interval ÷ 0.9 (1: the prior's own width), {width_n} datasets each:"
    );
    println!("| parameter | 1 session | 3 sessions | 10 sessions |");
    println!("|---|---|---|---|");
    let by_k: Vec<(usize, Vec<Outcome>)> = [1, 3, 10]
        .into_iter()
        .map(|k| {
            let runs = (0..width_n as u64)
                .map(|i| dataset(&space, k, steps, 9000 + i))
                .collect();
            (k, runs)
        })
        .collect();
    for (j, name) in names.iter().enumerate() {
        let mean = |runs: &[Outcome]| {
            runs.iter().map(|o| o.width[j]).sum::<f64>() / runs.len().max(1) as f64
        };
        let row: Vec<String> = by_k
            .iter()
            .map(|(_, runs)| format!("{:.2}", mean(runs)))
            .collect();
        println!("| {name} | {} |", row.join(" | "));
    }
    for (k, runs) in &by_k {
        let per: BTreeMap<&str, f64> = names
            .iter()
            .enumerate()
            .map(|(j, name)| {
                (
                    *name,
                    runs.iter().map(|o| o.width[j]).sum::<f64>() / runs.len().max(1) as f64,
                )
            })
            .collect();
        widths.insert(k.to_string(), per);
    }
    let json =
        serde_json::json!({"sbc": sbc_json, "width": widths, "seconds_per_dataset": per_dataset});
    println!("{json}");
}
