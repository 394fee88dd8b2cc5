//! Per-infant adaptation of the activation threshold (paper: difficulty levels from
//! one-dimensional k-means over an infant's past peaks).
//!
//! - [`agent`]: the decision problem (10 states, 3 actions) and its ε-greedy Q-learning agent.
//! - [`train`]: episodes of segments against a simulated infant, with pluggable rewards;
//!   [`settings`]: the calibrated training settings.
//! - [`qtable`]: the Q-table file (`qtable.csv`, `policy.csv`).
//! - [`live`]: the trained policy choosing θ in a live session.
//! - [`sweep`]: the seed sweep of the paper's findings; [`optimal`]: the optimum by value
//!   iteration on the simulated infant's estimated MDP.
//! - [`study`]: whole simulated sessions under each policy ([`policies`]: the staircase and
//!   the others set against the agent), and what they did for the infant.
//!
//! Profiles, peak distributions, k-means and simulated infants are `contingency_model`'s.

pub mod agent;
pub mod evaluation;
pub mod first_visit;
pub mod interval;
pub mod live;
pub mod optimal;
pub mod per_infant;
pub mod policies;
pub mod qtable;
pub mod session_policy;
pub mod settings;
pub mod study;
pub mod sweep;
pub mod train;

/// A closed segment at θ = `theta` holding movements with `peaks`: what the policies' tests
/// feed them.
#[cfg(test)]
pub(crate) fn closed_segment(
    theta: f32,
    peaks: &[f32],
) -> contingency_model::segment::SegmentRecord {
    let mut tally = contingency_model::segment::SegmentTally::new(theta);
    for p in peaks {
        tally.add(*p);
    }
    tally.close(0, 0, 40_000_000)
}
