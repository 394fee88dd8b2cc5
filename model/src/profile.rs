//! An infant's profile: what the adaptation needs to know of one (pseudonymous) infant.
//!
//! Stored as TOML (`fixtures/infants/U05.toml`, or what `contingency fit --out` writes):
//!
//! ```toml
//! infant = "U05"
//! source = "..."                      # where the numbers came from
//! movements_per_segment = 17.3        # mean movements per 40 s segment
//!
//! [summary]                           # the peaks' summary statistics, m/s²
//! n = 311
//! mean = 5.95
//! sd = 4.2
//! q1 = 3.6
//! median = 4.38
//! q3 = 6.44
//! max = 38.11
//!
//! [distribution]                      # the fitted peak distribution, floor-shifted
//! family = "weibull"                  # lognormal | gamma | weibull
//! floor = 3.0
//! params = [0.66, 2.17]
//!
//! [hard_group]                        # optional: a second group of hard kicks
//! share = 0.3                         # its share of all peaks
//! [hard_group.distribution]           # same keys as [distribution]
//!
//! [thresholds]                        # Γ, low to high, and each level's share of peaks
//! values = [3.41, 4.97, 7.88, 12.21, 20.87]
//! shares = [0.40, 0.27, 0.17, 0.10, 0.06]
//! origin = "published"                # published | kmeans
//!
//! [engagement]                        # optional, any of its keys: this infant's simulation
//! patience = 30                       # (EngagementParams; the calibrated values shown)
//! give_up_factor = 0.02
//! rest_s = 60.0
//! vigour_gain = 0.6
//! vigour_rate = 0.1
//! frustration_build = 0.08
//! frustration_relief = 0.5
//! frustration_floor = 0.05
//! rate_gain = 0.0
//! rate_step = 0.1
//! rate_memory_s = 120.0
//! ceiling_at_max = false
//! robot_busy_s = 0.0
//! ```

use super::engagement::EngagementParams;
use super::fit::PeakDistribution;
use super::groups::{HardGroup, Peaks};
use super::limits::Invalid;
use super::summary::Summary;
use crate::LEVELS;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Why a profile could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// The file could not be read.
    #[error("cannot read profile {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The file is no profile; the message (the TOML reader's) names the key.
    #[error("profile {path} is not valid: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// What the TOML reader said.
        message: String,
    },
    /// The profile breaks one of its rules.
    #[error("profile {path} is not valid: {source}")]
    Breaks {
        /// The file.
        path: String,
        /// The rule, naming the key.
        source: Invalid,
    },
}

/// Where the thresholds came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Origin {
    /// Published for this infant (paper).
    Published,
    /// Exact k-means over the infant's peaks or fitted distribution.
    Kmeans,
}

/// The thresholds Γ as stored.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Thresholds {
    /// θ_1 < … < θ_5, m/s².
    #[serde(deserialize_with = "crate::exact_array")]
    pub values: [f64; LEVELS],
    /// Share of peaks per level.
    #[serde(deserialize_with = "crate::exact_array")]
    pub shares: [f64; LEVELS],
    /// Where they came from.
    pub origin: Origin,
}

/// One infant's profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Pseudonymous id (never a name).
    pub infant: String,
    /// Where the numbers came from.
    pub source: String,
    /// Mean movements per 40 s segment.
    pub movements_per_segment: f64,
    /// Summary statistics of the peaks, if known.
    pub summary: Option<Summary>,
    /// The fitted peak distribution (of the main group, when there is a hard group).
    pub distribution: PeakDistribution,
    /// A second group of hard kicks, for infants whose peaks are not one mode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hard_group: Option<HardGroup>,
    /// The difficulty levels.
    pub thresholds: Thresholds,
    /// The simulated infant's engagement parameters, where this infant's differ from the
    /// calibrated ones (`[engagement]`, any of its keys).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub engagement: Option<EngagementParams>,
}

impl Profile {
    /// Reads and checks the profile at `path`.
    pub fn load(path: &Path) -> Result<Profile, ProfileError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ProfileError::Read {
            path: name.clone(),
            source,
        })?;
        Profile::parse(&text, &name)
    }

    /// Parses and checks a profile's TOML text; `name` says where it came from in errors.
    pub fn parse(text: &str, name: &str) -> Result<Profile, ProfileError> {
        let name = name.to_owned();
        let profile: Profile = toml::from_str(text).map_err(|e| ProfileError::Invalid {
            path: name.clone(),
            message: e.to_string(),
        })?;
        profile
            .check()
            .map_err(|source| ProfileError::Breaks { path: name, source })?;
        Ok(profile)
    }

    /// The profile as TOML.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    /// The peak distribution, with its hard group if any.
    pub fn peaks(&self) -> Peaks {
        Peaks {
            main: self.distribution,
            hard: self.hard_group,
        }
    }

    /// Γ as the `f32` thresholds the gate uses.
    pub fn gamma(&self) -> [f32; LEVELS] {
        self.thresholds.values.map(|v| v as f32)
    }

    /// The engagement parameters of this infant's simulation: its own, or the calibrated.
    pub fn engagement(&self) -> EngagementParams {
        self.engagement.unwrap_or_default()
    }

    /// The rules a profile must meet, each named: what a loaded one must pass, and what
    /// `fit` checks before it writes one.
    pub fn check(&self) -> Result<(), Invalid> {
        crate::limits::check_thresholds("thresholds.values", &self.thresholds.values)?;
        crate::limits::check_shares("thresholds.shares", &self.thresholds.shares)?;
        crate::limits::check_movements_per_segment(
            "movements_per_segment",
            self.movements_per_segment,
        )?;
        if let Some(summary) = &self.summary {
            crate::limits::check_summary("summary", summary)?;
        }
        self.distribution.check("distribution")?;
        if self.distribution.floor > self.thresholds.values[0] {
            return Err(Invalid::FloorAboveThreshold {
                floor: self.distribution.floor,
                lowest: self.thresholds.values[0],
            });
        }
        if let Some(hard) = &self.hard_group {
            if !(hard.share > 0.0 && hard.share < 1.0) {
                return Err(Invalid::HardShare(hard.share));
            }
            hard.distribution.check("hard_group.distribution")?;
        }
        if let Some(engagement) = &self.engagement {
            engagement.check(|key| format!("engagement.{key}"))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::Family;

    fn profile() -> Profile {
        Profile {
            infant: "U99".into(),
            source: "test".into(),
            movements_per_segment: 12.0,
            summary: None,
            hard_group: None,
            distribution: PeakDistribution {
                family: Family::Weibull,
                floor: 3.0,
                params: [0.7, 3.0],
            },
            thresholds: Thresholds {
                values: [3.5, 5.0, 8.0, 12.0, 20.0],
                shares: [0.4, 0.3, 0.15, 0.1, 0.05],
                origin: Origin::Kmeans,
            },
            engagement: None,
        }
    }

    #[test]
    fn a_profile_round_trips_through_toml() {
        let p = profile();
        let back: Profile = toml::from_str(&p.to_toml().unwrap()).unwrap();
        assert_eq!(back, p);
    }

    #[test]
    fn unknown_keys_and_bad_thresholds_are_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("profile-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.toml");
        let text = profile()
            .to_toml()
            .unwrap()
            .replace("infant = ", "infnat = ");
        std::fs::write(&path, text).unwrap();
        let err = Profile::load(&path).unwrap_err().to_string();
        assert!(err.contains("infnat"), "{err}");
        let mut bad = profile();
        bad.thresholds.values = [3.5, 3.0, 8.0, 12.0, 20.0];
        std::fs::write(&path, bad.to_toml().unwrap()).unwrap();
        let err = Profile::load(&path).unwrap_err().to_string();
        assert!(
            err.contains("thresholds.values = [3.5, 3.0") && err.contains("increase"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn distribution_parameters_that_no_distribution_has_are_refused_by_key() {
        let text = profile().to_toml().unwrap();
        let cases = [
            (
                "params = [0.7, 3.0]",
                "params = [-0.7, 3.0]",
                "distribution.params[0] = -0.7",
            ),
            (
                "params = [0.7, 3.0]",
                "params = [0.0, 3.0]",
                "distribution.params[0] = 0",
            ),
            (
                "params = [0.7, 3.0]",
                "params = [0.7, 0.0]",
                "distribution.params[1] = 0",
            ),
            (
                "params = [0.7, 3.0]",
                "params = [0.7, nan]",
                "distribution.params[1] = NaN",
            ),
            ("floor = 3.0", "floor = nan", "distribution.floor = NaN"),
            (
                "params = [0.7, 3.0]",
                "params = [0.7, 3.0, 9.0]",
                "3 values where 2 belong",
            ),
            (
                "movements_per_segment = 12.0",
                "movements_per_segment = 1e308",
                "movements_per_segment = 1",
            ),
            ("family = \"weibull\"", "family = \"gamma\"", ""),
        ];
        for (from, to, expected) in cases {
            let bad = text.replace(from, to);
            assert_ne!(bad, text, "{from}");
            match Profile::parse(&bad, "p.toml") {
                Ok(_) => assert!(expected.is_empty(), "{to} was accepted"),
                Err(e) => assert!(
                    !expected.is_empty() && e.to_string().contains(expected),
                    "{to}: {e}"
                ),
            }
        }
        let gamma = text
            .replace("family = \"weibull\"", "family = \"gamma\"")
            .replace("params = [0.7, 3.0]", "params = [-1.0, 3.0]");
        let err = Profile::parse(&gamma, "p.toml").unwrap_err().to_string();
        assert!(
            err.contains("(gamma shape) must be finite and positive"),
            "{err}"
        );
    }
}
