//! The models the study program and its simulator share: infants' peak distributions and
//! profiles, the thresholds Γ, the segment statistics of Eq. 1 and Eq. 3, and simulated
//! infants.
//!
//! A crate of its own so that the hardware simulator draws its infant's kicks from the same
//! profile and distributions the program adapts to, without depending on the program.
//!
//! - [`kmeans`]: the exact, minimum-SSE one-dimensional k-means that gives the thresholds Γ.
//! - [`fit`], [`groups`]: floor-shifted log-normal, gamma and Weibull peak distributions (one
//!   group or a main group plus hard kicks) fitted to summary statistics.
//! - [`profile`]: an infant's profile (peak distribution, thresholds, rate) as TOML.
//! - [`segment`]: per-segment counts and reward.
//! - [`infant`]: simulated infants (Poisson movements, fitted peaks, engagement models);
//!   [`engagement`]: the models by name.

pub mod engagement;
pub mod fit;
pub mod groups;
pub mod infant;
pub mod kmeans;
pub mod limits;
pub mod profile;
pub mod segment;
pub mod summary;

/// Deserializes a fixed-size array from a list of exactly that many numbers: serde's own
/// array impl takes the first N and drops the rest silently.
pub fn exact_array<'de, D: serde::Deserializer<'de>, const N: usize>(
    deserializer: D,
) -> Result<[f64; N], D::Error> {
    let values: Vec<f64> = serde::Deserialize::deserialize(deserializer)?;
    let n = values.len();
    <[f64; N]>::try_from(values)
        .map_err(|_| serde::de::Error::custom(format!("{n} values where {N} belong")))
}

/// Standard gravity, m/s²: what a still accelerometer reads, and what the movement signal
/// subtracts.
pub const STANDARD_GRAVITY: f32 = 9.806_65;

/// Difficulty levels: low, mid-low, mid, mid-high, high.
pub const LEVELS: usize = 5;
/// The levels' names, low to high.
pub const LEVEL_NAMES: [&str; LEVELS] = ["low", "mid-low", "mid", "mid-high", "high"];
