//! Per-infant adaptation of the activation threshold (paper: difficulty levels from
//! one-dimensional k-means over an infant's past peaks).
//!
//! - [`kmeans`]: the exact, minimum-SSE one-dimensional k-means that gives the thresholds Γ.
//! - [`fit`]: floor-shifted log-normal, gamma and Weibull peak distributions fitted to
//!   summary statistics.
//! - [`agent`]: the decision problem (10 states, 3 actions) and its ε-greedy Q-learning agent.
//! - [`infant`]: simulated infants (Poisson movements, fitted peaks, engagement models).
//! - [`profile`]: an infant's profile (peak distribution, thresholds, rate) as TOML.
//! - [`train`]: episodes of segments against a simulated infant, with pluggable rewards.

pub mod agent;
pub mod live;
pub mod sweep;
pub mod train;

pub use contingency_model::{fit, groups, infant, kmeans, profile};
