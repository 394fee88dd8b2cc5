//! Posterior draws by a sequential Monte Carlo sampler with likelihood tempering (Del Moral,
//! Doucet, Jasra 2006; Chopin 2002) on the unbounded coordinates.
//!
//! Particles start as draws from the prior and meet the likelihood in steps, p(θ) L(θ)^β
//! with β from 0 to 1: each step's β is the largest that keeps half the particles' weight
//! effective, the particles are resampled by weight and moved by Metropolis steps whose
//! proposal is the particles' own covariance, until a few moves per particle were accepted.
//! Unlike one chain from a mode, the particles cover the prior first, so a posterior with a
//! long ridge (a reward memory the data barely touch when the rate gain is small) or several
//! modes (a whole-number patience) is still found whole; docs/inference.md has its
//! calibration.

use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// How many particles, and how hard to move them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Settings {
    /// Particles: the draws returned.
    pub particles: usize,
    /// Accepted moves per particle, on average, at each step before the next.
    pub moves: usize,
    /// Seed of the sampler's streams.
    pub seed: u64,
}

impl Settings {
    /// `infer`'s defaults: 1000 particles, 5 accepted moves each per step.
    pub const DEFAULT: Settings = Settings {
        particles: 1000,
        moves: 5,
        seed: 1,
    };
}

/// The draws and how the sampler went.
#[derive(Debug, Clone, PartialEq)]
pub struct Draws {
    /// Each draw's coordinates.
    pub z: Vec<Vec<f64>>,
    /// Share of the Metropolis moves accepted, over all steps.
    pub acceptance: f64,
    /// Tempering steps from prior to posterior.
    pub steps: usize,
}

/// The log-density pieces of the target: prior and likelihood, both up to constants.
pub struct Target<'a> {
    /// log p(z).
    pub log_prior: &'a (dyn Fn(&[f64]) -> f64 + Sync),
    /// log L(z).
    pub log_likelihood: &'a (dyn Fn(&[f64]) -> f64 + Sync),
    /// Draws one z from the prior.
    pub prior_draw: &'a (dyn Fn(&mut ChaCha8Rng) -> Vec<f64> + Sync),
    /// The coordinate that stands for a whole number, if one does.
    pub whole: Option<Whole<'a>>,
}

/// A coordinate whose value the model uses as a whole number (patience). Its likelihood is a
/// step function of z, flat within each number's bin and often sharp between bins, so the
/// particles' covariance (built from particles that mostly share one number) seldom proposes
/// a neighbour: a second move jumps to another number directly.
pub struct Whole<'a> {
    /// The coordinate.
    pub index: usize,
    /// The number coordinate `z` stands for.
    pub number: &'a (dyn Fn(f64) -> i64 + Sync),
    /// The share-of-prior-mass interval (the σ(z) values) of number `n`; empty outside the
    /// prior.
    pub bin: &'a (dyn Fn(i64) -> (f64, f64) + Sync),
}

/// The largest jump of [`Whole`]'s move, in numbers either way.
const WHOLE_JUMP: i64 = 3;

/// A particle: where it is, and its prior and likelihood there.
#[derive(Debug, Clone)]
struct Particle {
    z: Vec<f64>,
    prior: f64,
    like: f64,
}

/// Draws from p(z) L(z) over `dim` coordinates.
pub fn sample(dim: usize, target: &Target<'_>, settings: &Settings) -> Draws {
    let n = settings.particles.max(2);
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed ^ 0x5EC5);
    let starts: Vec<Vec<f64>> = (0..n).map(|_| (target.prior_draw)(&mut rng)).collect();
    let mut particles = par_map(&starts, |z| Particle {
        z: z.clone(),
        prior: (target.log_prior)(z),
        like: (target.log_likelihood)(z),
    });
    let (mut beta, mut steps, mut proposed, mut accepted) = (0.0, 0, 0usize, 0usize);
    let mut scale = 2.38 / (dim as f64).sqrt();
    while beta < 1.0 && steps < 500 {
        let next = next_beta(&particles, beta);
        let weights = weights(&particles, next - beta);
        particles = resample(&particles, &weights, &mut rng);
        beta = next;
        steps += 1;
        let factor = proposal_factor(&particles, dim);
        let mut moved = 0;
        let mut rounds = 0;
        while moved < settings.moves * n && rounds < 50 {
            let seed = rng.random::<u64>();
            let step = MoveStep {
                beta,
                scale,
                factor: &factor,
                target,
                seed,
            };
            let results = par_map_indexed(&particles, |i, p| step.apply(i, p));
            let accepts = results.iter().filter(|r| r.1).count();
            particles = results.into_iter().map(|r| r.0).collect();
            moved += accepts;
            proposed += n;
            accepted += accepts;
            rounds += 1;
            let rate = accepts as f64 / n as f64;
            if rate < 0.15 {
                scale *= 0.7;
            } else if rate > 0.4 {
                scale *= 1.3;
            }
        }
    }
    Draws {
        z: particles.into_iter().map(|p| p.z).collect(),
        acceptance: accepted as f64 / proposed.max(1) as f64,
        steps,
    }
}

/// The largest β' ≤ 1 whose incremental weights keep half the particles effective.
fn next_beta(particles: &[Particle], beta: f64) -> f64 {
    let ess = |next: f64| {
        let w = weights(particles, next - beta);
        1.0 / w.iter().map(|x| x * x).sum::<f64>()
    };
    let half = particles.len() as f64 / 2.0;
    if ess(1.0) >= half {
        return 1.0;
    }
    let (mut lo, mut hi) = (beta, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if ess(mid) >= half {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo.max(beta + 1e-9)
}

/// Normalised weights L^Δβ (an impossible particle weighs 0).
fn weights(particles: &[Particle], delta: f64) -> Vec<f64> {
    let logs: Vec<f64> = particles.iter().map(|p| delta * p.like).collect();
    let top = logs
        .iter()
        .copied()
        .filter(|l| l.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let raw: Vec<f64> = logs
        .iter()
        .map(|l| if l.is_finite() { (l - top).exp() } else { 0.0 })
        .collect();
    let total: f64 = raw.iter().sum();
    if total > 0.0 {
        raw.iter().map(|w| w / total).collect()
    } else {
        vec![1.0 / particles.len() as f64; particles.len()]
    }
}

/// Systematic resampling by `weights`.
fn resample(particles: &[Particle], weights: &[f64], rng: &mut ChaCha8Rng) -> Vec<Particle> {
    let n = particles.len();
    let u: f64 = rng.random::<f64>() / n as f64;
    let (mut out, mut cumulative, mut i) = (Vec::with_capacity(n), weights[0], 0);
    for k in 0..n {
        let point = u + k as f64 / n as f64;
        while point > cumulative && i + 1 < n {
            i += 1;
            cumulative += weights[i];
        }
        out.push(particles[i].clone());
    }
    out
}

/// The lower Cholesky factor of the particles' covariance (a little added to the diagonal).
fn proposal_factor(particles: &[Particle], dim: usize) -> DMatrix<f64> {
    let n = particles.len() as f64;
    let mean: Vec<f64> = (0..dim)
        .map(|j| particles.iter().map(|p| p.z[j]).sum::<f64>() / n)
        .collect();
    let cov = DMatrix::from_fn(dim, dim, |a, b| {
        particles
            .iter()
            .map(|p| (p.z[a] - mean[a]) * (p.z[b] - mean[b]))
            .sum::<f64>()
            / (n - 1.0).max(1.0)
    }) + DMatrix::identity(dim, dim) * 1e-10;
    match cov.clone().cholesky() {
        Some(c) => c.l(),
        None => DMatrix::from_diagonal(&cov.diagonal().map(|v| v.abs().sqrt())),
    }
}

/// One round of Metropolis moves at β.
struct MoveStep<'a> {
    beta: f64,
    scale: f64,
    factor: &'a DMatrix<f64>,
    target: &'a Target<'a>,
    seed: u64,
}

impl MoveStep<'_> {
    /// Particle `i` after one proposal, and whether it was accepted; then, if a coordinate
    /// is a whole number, after one jump of it.
    fn apply(&self, i: usize, p: &Particle) -> (Particle, bool) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ (i as u64).wrapping_mul(0x9E37_79B9));
        let (moved, accepted) = self.propose(p, &mut rng);
        match &self.target.whole {
            Some(whole) => (self.jump(whole, moved, &mut rng), accepted),
            None => (moved, accepted),
        }
    }

    /// Particle `p` after one Metropolis proposal from the particles' covariance.
    fn propose(&self, p: &Particle, rng: &mut ChaCha8Rng) -> (Particle, bool) {
        let dim = p.z.len();
        let noise = DVector::from_iterator(dim, (0..dim).map(|_| StandardNormal.sample(rng)));
        let jump = self.factor * noise * self.scale;
        let z: Vec<f64> = p.z.iter().zip(jump.iter()).map(|(a, b)| a + b).collect();
        let prior = (self.target.log_prior)(&z);
        if !prior.is_finite() {
            return (p.clone(), false);
        }
        let like = (self.target.log_likelihood)(&z);
        let now = p.prior + self.beta * p.like;
        let then = prior + self.beta * like;
        if then.is_finite() && (then >= now || rng.random::<f64>() < (then - now).exp()) {
            (Particle { z, prior, like }, true)
        } else {
            (p.clone(), false)
        }
    }

    /// Particle `p` after one jump of its whole number: to a number up to [`WHOLE_JUMP`]
    /// away, at a point drawn from the prior within that number's bin. With that proposal
    /// the prior's density cancels, and the Metropolis–Hastings ratio is the likelihoods'
    /// times the two bins' prior masses.
    fn jump(&self, whole: &Whole<'_>, p: Particle, rng: &mut ChaCha8Rng) -> Particle {
        let j = whole.index;
        let n = (whole.number)(p.z[j]);
        let step = rng.random_range(1..=WHOLE_JUMP);
        let to = if rng.random::<bool>() {
            n + step
        } else {
            n - step
        };
        let ((a, b), (c, d)) = ((whole.bin)(n), (whole.bin)(to));
        if !(d > c && b > a) {
            return p;
        }
        let u: f64 = rng.random_range(c..d).clamp(1e-12, 1.0 - 1e-12);
        let mut z = p.z.clone();
        z[j] = (u / (1.0 - u)).ln();
        let like = (self.target.log_likelihood)(&z);
        let log_ratio = self.beta * (like - p.like) + ((d - c) / (b - a)).ln();
        if like.is_finite() && (log_ratio >= 0.0 || rng.random::<f64>() < log_ratio.exp()) {
            let prior = (self.target.log_prior)(&z);
            Particle { z, prior, like }
        } else {
            p
        }
    }
}

/// `f` over `items` on the machine's cores, in order.
fn par_map<T: Sync, U: Send>(items: &[T], f: impl Fn(&T) -> U + Sync) -> Vec<U> {
    par_map_indexed(items, |_, x| f(x))
}

/// `f(i, item)` over `items` on the machine's cores, in order.
fn par_map_indexed<T: Sync, U: Send>(items: &[T], f: impl Fn(usize, &T) -> U + Sync) -> Vec<U> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(items.len().max(1));
    let chunk = items.len().div_ceil(threads).max(1);
    std::thread::scope(|scope| {
        let handles: Vec<_> = items
            .chunks(chunk)
            .enumerate()
            .map(|(c, part)| {
                let f = &f;
                scope.spawn(move || {
                    part.iter()
                        .enumerate()
                        .map(|(k, x)| f(c * chunk + k, x))
                        .collect::<Vec<U>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_from_a_narrow_tilted_ridge_have_its_moments() {
        // Prior N(0, 3²) per coordinate; likelihood: x ~ N(1, 0.5²), y − 3.2 (x − 1) ~
        // N(−2, 0.1²): a narrow ridge. With y's prior pulling along it, x's posterior is
        // N(5.849 / 5.249, 1 / 5.249) = N(1.114, 0.436²) and y's mean −2 + 3.2 · 0.114.
        let log_prior = |z: &[f64]| -z.iter().map(|v| v * v).sum::<f64>() / 18.0;
        let log_likelihood = |z: &[f64]| {
            let (x, y) = (z[0], z[1]);
            let e = y - (-2.0 + 3.2 * (x - 1.0));
            -0.5 * ((x - 1.0) / 0.5).powi(2) - 0.5 * (e / 0.1).powi(2)
        };
        let prior_draw = |rng: &mut ChaCha8Rng| {
            (0..2)
                .map(|_| 3.0 * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng))
                .collect()
        };
        let target = Target {
            log_prior: &log_prior,
            log_likelihood: &log_likelihood,
            prior_draw: &prior_draw,
            whole: None,
        };
        let draws = sample(2, &target, &Settings::DEFAULT);
        let n = draws.z.len() as f64;
        let mean = |j: usize| draws.z.iter().map(|z| z[j]).sum::<f64>() / n;
        let sd = |j: usize| {
            let m = mean(j);
            (draws.z.iter().map(|z| (z[j] - m).powi(2)).sum::<f64>() / n).sqrt()
        };
        assert!(
            (mean(0) - 1.114).abs() < 0.05 && (sd(0) - 0.436).abs() < 0.05,
            "{} {}",
            mean(0),
            sd(0)
        );
        assert!((mean(1) + 1.635).abs() < 0.15, "{}", mean(1));
        assert!(draws.steps > 1 && draws.acceptance > 0.05, "{draws:?}");
    }
}
