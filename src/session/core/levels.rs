//! The agent's side of the core: θ and level of each contingency segment, and each decision
//! the agent made kept until its segment's row is written.

use crate::adaptation::agent::Action;
use crate::adaptation::session_policy::SessionPolicy;
use crate::pipeline::ThresholdPolicy;
use contingency_model::LEVELS;
use contingency_model::segment::SegmentRecord;
use std::collections::VecDeque;

/// The policy as the core sees it: each decision kept for the segment's row.
#[derive(Debug)]
pub(super) struct Deciding {
    pub(super) policy: SessionPolicy,
    /// (action, level chosen) after complete segments whose rows are not written yet, oldest
    /// first.
    pub(super) decisions: VecDeque<(Action, usize)>,
}

impl Deciding {
    pub(super) fn new(policy: SessionPolicy) -> Deciding {
        Deciding {
            policy,
            decisions: VecDeque::with_capacity(8),
        }
    }
}

impl ThresholdPolicy for Deciding {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        let theta = self.policy.next_threshold(closed);
        if let Some((_, action)) = self.policy.last_decision() {
            self.decisions.push_back((action, self.policy.level()));
        }
        theta
    }
}

/// θ and level of each contingency segment begun, and the segments closed but not yet
/// written (with whether each was cut short).
#[derive(Debug)]
pub(super) struct Levels {
    pub(super) gamma: [f32; LEVELS],
    /// (segment, level, θ) of each segment begun.
    begun: Vec<(u32, usize, f32)>,
    pub(super) closed: Vec<(SegmentRecord, bool)>,
}

impl Levels {
    pub(super) fn new(gamma: [f32; LEVELS]) -> Levels {
        Levels {
            gamma,
            begun: Vec::new(),
            closed: Vec::with_capacity(4),
        }
    }

    pub(super) fn begin(&mut self, segment: u32, level: usize) {
        self.begun.push((segment, level, self.gamma[level]));
    }

    pub(super) fn of(&self, segment: u32) -> Option<(usize, f32)> {
        let &(_, level, theta) = self.begun.iter().rev().find(|(s, ..)| *s == segment)?;
        Some((level, theta))
    }
}
