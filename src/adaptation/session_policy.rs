//! The policy a live session (or its replay) sets θ with: the paper's agent over the
//! profile's Γ, or the first-visit policy, whose Γ comes from the session's own baseline.
//!
//! Either is kept whole in the checkpoint. The agent's form is the one records before the
//! first-visit policy hold, so their checkpoints read unchanged.

use super::agent::{Action, QTable, State};
use super::first_visit::{FirstVisit, Typical};
use super::live::AdaptivePolicy;
use crate::pipeline::ThresholdPolicy;
use contingency_model::LEVELS;
use contingency_model::segment::SegmentRecord;
use serde::{Deserialize, Serialize};

/// The first-visit policy of a session: what it starts from, and, once the baseline is
/// over, the policy.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FirstVisitSession {
    /// The population's typical infant, the prior.
    pub typical: Typical,
    /// The contingency's first level.
    pub start_level: usize,
    /// The seed of its draws.
    pub seed: u64,
    /// The policy, from the contingency's start.
    pub first_visit: Option<FirstVisit>,
}

/// The policy of a session.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum SessionPolicy {
    /// The paper's agent, over the profile's Γ.
    Agent(Box<AdaptivePolicy>),
    /// The first-visit policy.
    FirstVisit(Box<FirstVisitSession>),
}

/// Read by its keys: the agent's form has `agent`. (Not serde's untagged reading, whose
/// buffer cannot hold the random streams' 128-bit word positions.)
impl<'de> Deserialize<'de> for SessionPolicy {
    fn deserialize<D: serde::Deserializer<'de>>(
        deserializer: D,
    ) -> Result<SessionPolicy, D::Error> {
        use serde::de::Error;
        let value = serde_json::Value::deserialize(deserializer)?;
        if value.get("agent").is_some() {
            serde_json::from_value(value)
                .map(|a| SessionPolicy::Agent(Box::new(a)))
                .map_err(D::Error::custom)
        } else {
            serde_json::from_value(value)
                .map(|f| SessionPolicy::FirstVisit(Box::new(f)))
                .map_err(D::Error::custom)
        }
    }
}

impl SessionPolicy {
    /// The level of the segment running now (the start level before the contingency).
    pub fn level(&self) -> usize {
        match self {
            SessionPolicy::Agent(a) => a.level(),
            SessionPolicy::FirstVisit(f) => f
                .first_visit
                .as_ref()
                .map_or(f.start_level, FirstVisit::level),
        }
    }

    /// The decision that chose the segment running now.
    pub fn last_decision(&self) -> Option<(State, Action)> {
        match self {
            SessionPolicy::Agent(a) => a.last_decision(),
            SessionPolicy::FirstVisit(f) => {
                f.first_visit.as_ref().and_then(FirstVisit::last_decision)
            }
        }
    }

    /// The agent's table; none for the first-visit policy, which has no table.
    pub fn table(&self) -> Option<&QTable> {
        match self {
            SessionPolicy::Agent(a) => Some(a.table()),
            SessionPolicy::FirstVisit(_) => None,
        }
    }

    /// Γ, once known: the agent's from the start, the first-visit policy's from the
    /// contingency's start.
    pub fn gamma(&self) -> Option<[f32; LEVELS]> {
        match self {
            SessionPolicy::Agent(a) => Some(a.thresholds()),
            SessionPolicy::FirstVisit(f) => f.first_visit.as_ref().map(FirstVisit::gamma),
        }
    }

    /// The contingency begins after a baseline whose rewarded leg made `baseline` peaks: the
    /// first-visit policy takes its Γ from them (once; a resumed session keeps its own).
    /// Returns Γ.
    pub fn begin_contingency(&mut self, baseline: &[f64]) -> [f32; LEVELS] {
        match self {
            SessionPolicy::Agent(a) => a.thresholds(),
            SessionPolicy::FirstVisit(f) => {
                let (typical, start, seed) = (f.typical, f.start_level, f.seed);
                f.first_visit
                    .get_or_insert_with(|| FirstVisit::new(baseline, &typical, start, seed))
                    .gamma()
            }
        }
    }
}

impl ThresholdPolicy for SessionPolicy {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        match self {
            SessionPolicy::Agent(a) => a.next_threshold(closed),
            SessionPolicy::FirstVisit(f) => match f.first_visit.as_mut() {
                Some(policy) => policy.next_threshold(closed),
                // No segment closes before the contingency begins.
                None => closed.threshold_mps2,
            },
        }
    }
}
