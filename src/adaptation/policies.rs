//! Threshold policies that `contingency study` sets against the paper's agent: a staircase on
//! the success share, a fixed policy over the levels (the discounted optimum by value
//! iteration), one rule per segment (the finite-horizon optimum), and a wrapper that pays a learning agent another reward than Eq. 3 in the session.
//!
//! Each is a [`ThresholdPolicy`], the interface a live session's contingency phase drives,
//! so the study runs them through the same per-segment step as the agent of a session.

use super::agent::{Action, STATES, State};
use super::train::RewardFn;
use crate::pipeline::ThresholdPolicy;
use contingency_model::LEVELS;
use contingency_model::segment::SegmentRecord;

/// A staircase: one level up after a segment in which at least `up_share` of the movements
/// beat θ, one down after one with at most `down_share` (or no movement), else stay. The
/// adaptive rule of psychophysics, with no model and no learning: what a careful
/// experimenter would do by hand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Staircase {
    /// Success share at or above which θ goes up.
    pub up_share: f64,
    /// Success share at or below which θ goes down.
    pub down_share: f64,
}

impl Staircase {
    /// Up at 80 % successes, down at 30 %: about the share the paper's infants met at their
    /// preferred levels, and a dead band wide enough not to move on the noise of eight
    /// movements.
    pub const DEFAULT: Staircase = Staircase {
        up_share: 0.8,
        down_share: 0.3,
    };

    /// The next level after a segment at `level` closed as `closed`.
    pub fn next_level(&self, level: usize, closed: &SegmentRecord) -> usize {
        let share = if closed.count_hits == 0 {
            0.0
        } else {
            f64::from(closed.count_succ_hits) / f64::from(closed.count_hits)
        };
        if share >= self.up_share {
            (level + 1).min(LEVELS - 1)
        } else if share <= self.down_share {
            level.saturating_sub(1)
        } else {
            level
        }
    }
}

/// A policy over an infant's levels: a rule that picks the next level from the last.
#[derive(Debug, Clone)]
pub struct OverLevels<R> {
    rule: R,
    thresholds: [f32; LEVELS],
    level: usize,
}

impl<R> OverLevels<R> {
    /// `rule` over Γ = `thresholds`, starting at `start_level`.
    pub fn new(rule: R, thresholds: [f32; LEVELS], start_level: usize) -> Self {
        OverLevels {
            rule,
            thresholds,
            level: start_level.min(LEVELS - 1),
        }
    }

    /// θ of the segment running now.
    pub fn threshold(&self) -> f32 {
        self.thresholds[self.level]
    }
}

impl ThresholdPolicy for OverLevels<Staircase> {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        self.level = self.rule.next_level(self.level, closed);
        self.threshold()
    }
}

/// A fixed decision rule: the action for each state ⟨ξ, level⟩, as value iteration gives it.
impl ThresholdPolicy for OverLevels<[Action; STATES]> {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        let state = State {
            disengaged: closed.disengaged,
            level: self.level,
        };
        let action = self.rule[state.index()];
        self.level = action.apply(self.level).unwrap_or(self.level);
        self.threshold()
    }
}

/// One rule per segment, as backward induction gives them: after segment t closes, the
/// action of `rules[t + 1]` (past the last rule, stay).
#[derive(Debug, Clone, PartialEq)]
pub struct Timed {
    /// The rules, by segment index.
    pub rules: Vec<[Action; STATES]>,
    /// The index of the rule for the next segment.
    pub next: usize,
}

impl OverLevels<Timed> {
    /// Follows `rules` over Γ = `thresholds` from `start_level`: the first segment's level is
    /// rule 0's choice from the engaged start.
    pub fn timed(
        rules: Vec<[Action; STATES]>,
        thresholds: [f32; LEVELS],
        start_level: usize,
    ) -> Self {
        let start = State {
            disengaged: false,
            level: start_level.min(LEVELS - 1),
        };
        let level = rules
            .first()
            .and_then(|rule| rule[start.index()].apply(start.level))
            .unwrap_or(start.level);
        OverLevels::new(Timed { rules, next: 1 }, thresholds, level)
    }
}

impl ThresholdPolicy for OverLevels<Timed> {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        let state = State {
            disengaged: closed.disengaged,
            level: self.level,
        };
        let action = self
            .rule
            .rules
            .get(self.rule.next)
            .map_or(Action::Stay, |rule| rule[state.index()]);
        self.rule.next += 1;
        self.level = action.apply(self.level).unwrap_or(self.level);
        self.threshold()
    }
}

/// A move drawn uniformly from the available ones after every segment, from its own seeded
/// stream: the control any rule must beat.
#[derive(Debug, Clone)]
pub struct Random {
    rng: rand_chacha::ChaCha8Rng,
}

impl Random {
    /// A random rule seeded by `seed`.
    pub fn new(seed: u64) -> Random {
        use rand::SeedableRng;
        Random {
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x7A4D_0000),
        }
    }
}

impl ThresholdPolicy for OverLevels<Random> {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        use rand::RngExt;
        let state = State {
            disengaged: closed.disengaged,
            level: self.level,
        };
        let choices = state.actions().count();
        let pick = self.rule.rng.random_range(0..choices);
        let action = state.actions().nth(pick).unwrap_or(Action::Stay);
        self.level = action.apply(self.level).unwrap_or(self.level);
        self.threshold()
    }
}

/// A policy that learns in the session from another reward than Eq. 3: the record it sees
/// carries `reward`'s value of the segment (the harder-kicks agent is paid in the session as
/// it was in training).
pub struct Repaid<P> {
    /// The policy.
    pub policy: P,
    /// What it is paid.
    pub reward: Box<dyn RewardFn>,
}

impl<P: ThresholdPolicy> ThresholdPolicy for Repaid<P> {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        let repaid = SegmentRecord {
            reward: self.reward.reward(closed),
            ..*closed
        };
        self.policy.next_threshold(&repaid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adaptation::closed_segment as closed;

    const GAMMA: [f32; LEVELS] = [4.0, 6.0, 8.0, 10.0, 12.0];

    #[test]
    fn the_staircase_climbs_on_success_descends_on_failure_and_stays_between() {
        let mut stairs = OverLevels::new(Staircase::DEFAULT, GAMMA, 0);
        assert_eq!(stairs.threshold(), 4.0);
        // 5 of 5 above θ: up; 4 of 5 (80 %): up again.
        assert_eq!(stairs.next_threshold(&closed(4.0, &[5.0; 5])), 6.0);
        assert_eq!(
            stairs.next_threshold(&closed(6.0, &[7.0, 7.0, 7.0, 7.0, 5.0])),
            8.0
        );
        // Half above: stay; 1 of 4: down; none at all: down; never below low.
        assert_eq!(stairs.next_threshold(&closed(8.0, &[9.0, 7.0])), 8.0);
        assert_eq!(
            stairs.next_threshold(&closed(8.0, &[9.0, 7.0, 7.0, 7.0])),
            6.0
        );
        assert_eq!(stairs.next_threshold(&closed(6.0, &[])), 4.0);
        assert_eq!(stairs.next_threshold(&closed(4.0, &[])), 4.0);
    }

    #[test]
    fn a_fixed_rule_moves_by_its_action_for_the_closed_state() {
        let mut actions = [Action::Stay; STATES];
        actions[0] = Action::Up;
        actions[LEVELS + 1] = Action::Down;
        let mut policy = OverLevels::new(actions, GAMMA, 0);
        // Engaged at low: up; engaged at mid-low: stay; disengaged at mid-low: down.
        assert_eq!(policy.next_threshold(&closed(4.0, &[5.0, 5.0])), 6.0);
        assert_eq!(policy.next_threshold(&closed(6.0, &[5.0, 7.0])), 6.0);
        assert_eq!(policy.next_threshold(&closed(6.0, &[5.0])), 4.0);
    }

    #[test]
    fn a_repaid_policy_sees_its_own_reward_and_the_rest_of_the_record() {
        struct Seen(Vec<(f64, u32)>);
        impl ThresholdPolicy for Seen {
            fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
                self.0.push((closed.reward, closed.count_hits));
                closed.threshold_mps2
            }
        }
        let mut repaid = Repaid {
            policy: Seen(Vec::new()),
            reward: Box::new(super::super::train::HarderKicks { exponent: 2.0 }),
        };
        // Peaks 6 and 8 at θ = 5: mean 7, all succeed; Eq. 3 pays 7, the squared mean 49.
        repaid.next_threshold(&closed(5.0, &[6.0, 8.0]));
        assert_eq!(repaid.policy.0, vec![(49.0, 2)]);
    }
}
