//! The trained policy in a live session: the agent picks θ for each segment of the
//! contingency phase from what the last one was like, and may keep learning.
//!
//! The first segment runs at the start level (low): nothing has been seen yet. When a segment
//! closes, its engagement (Eq. 1) and level form the state s = ⟨ξ, level⟩, exactly as in
//! training; the agent picks the next level from s; and, when learning online, the decision
//! that chose the closed segment is updated with its Eq. 3 reward and s. This runs once per
//! segment, without allocating.

use super::agent::{Action, Agent, QTable, State};
use crate::pipeline::ThresholdPolicy;
use contingency_model::LEVELS;
use contingency_model::segment::SegmentRecord;

/// The adaptive threshold of a live session (serialized whole in a session's checkpoint).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct AdaptivePolicy {
    agent: Agent,
    thresholds: [f32; LEVELS],
    online: bool,
    level: usize,
    /// The state and action that chose the segment now running.
    pending: Option<(State, Action)>,
}

impl AdaptivePolicy {
    /// A policy over Γ = `thresholds`, starting at `start_level`, learning online if `online`
    /// (ε-greedy with the agent's ε) or following the greedy policy of its table if not.
    pub fn new(agent: Agent, thresholds: [f32; LEVELS], start_level: usize, online: bool) -> Self {
        AdaptivePolicy {
            agent,
            thresholds,
            online,
            level: start_level.min(LEVELS - 1),
            pending: None,
        }
    }

    /// θ of the segment running now (the first segment's before any has closed).
    pub fn threshold(&self) -> f32 {
        self.thresholds[self.level]
    }

    /// Γ.
    pub fn thresholds(&self) -> [f32; LEVELS] {
        self.thresholds
    }

    /// The level of the segment running now.
    pub fn level(&self) -> usize {
        self.level
    }

    /// The decision that chose the segment running now, if an agent made it.
    pub fn last_decision(&self) -> Option<(State, Action)> {
        self.pending
    }

    /// The table as it stands (saved after every segment by the session).
    pub fn table(&self) -> &QTable {
        self.agent.table()
    }
}

impl ThresholdPolicy for AdaptivePolicy {
    fn next_threshold(&mut self, closed: &SegmentRecord) -> f32 {
        let state = State {
            disengaged: closed.disengaged,
            level: self.level,
        };
        let action = if self.online {
            if let Some((before, chosen)) = self.pending {
                self.agent.learn(before, chosen, closed.reward, state);
            }
            self.agent.choose(state)
        } else {
            self.agent.table().greedy(state)
        };
        self.level = action.apply(self.level).unwrap_or(self.level);
        self.pending = Some((state, action));
        self.threshold()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adaptation::agent::QLearningConfig;
    use crate::adaptation::closed_segment as segment;

    const GAMMA: [f32; LEVELS] = [3.4, 5.0, 7.9, 12.2, 20.9];

    fn config(epsilon: f64) -> QLearningConfig {
        QLearningConfig {
            alpha: 0.5,
            average_first: false,
            gamma: 0.9,
            epsilon,
            epsilon_decay: 1.0,
            epsilon_min: epsilon,
            initial_q: 0.0,
        }
    }

    #[test]
    fn the_greedy_policy_climbs_as_its_table_says_and_starts_low() {
        // A table whose best move from engaged low and mid-low is up, and stay at mid.
        let mut table = QTable::default();
        table.q[0] = [10.0, 5.0, 0.0];
        table.q[1] = [10.0, 5.0, 1.0];
        table.q[2] = [1.0, 9.0, 2.0];
        let agent = Agent::from_table(config(0.0), table.clone(), 1);
        let mut policy = AdaptivePolicy::new(agent, GAMMA, 0, false);
        assert_eq!(policy.threshold(), 3.4);
        let busy = [6.0, 9.0, 14.0, 25.0];
        let thetas: Vec<f32> = (0..4)
            .map(|_| policy.next_threshold(&segment(policy.threshold(), &busy)))
            .collect();
        assert_eq!(thetas, [5.0, 7.9, 7.9, 7.9]);
        assert_eq!(policy.table(), &table, "nothing learned offline");
        assert_eq!(
            policy.last_decision(),
            Some((State::from_index(2), Action::Stay))
        );
    }

    #[test]
    fn a_disengaged_segment_is_read_as_a_disengaged_state() {
        let mut table = QTable::default();
        table.q[0] = [10.0, 5.0, 0.0];
        table.q[5] = [0.0, 1.0, 0.0]; // disengaged at low: stay
        let mut policy =
            AdaptivePolicy::new(Agent::from_table(config(0.0), table, 1), GAMMA, 0, false);
        assert_eq!(
            policy.next_threshold(&segment(3.4, &[9.0])),
            3.4,
            "one movement: ξ = 1"
        );
        assert_eq!(policy.last_decision().unwrap().0, State::from_index(5));
    }

    #[test]
    fn online_learning_updates_the_decision_that_chose_each_segment() {
        let agent = Agent::from_table(config(0.0), QTable::default(), 3);
        let mut policy = AdaptivePolicy::new(agent, GAMMA, 0, true);
        let first = segment(3.4, &[6.0, 9.0]);
        policy.next_threshold(&first);
        assert_eq!(
            policy.table(),
            &QTable::default(),
            "no decision chose the first segment"
        );
        let (state, action) = policy.last_decision().unwrap();
        let second = segment(policy.threshold(), &[6.0, 9.0, 12.0]);
        policy.next_threshold(&second);
        let learned = policy.table().q[state.index()][action.index()];
        assert!((learned - 0.5 * second.reward).abs() < 1e-12, "{learned}");
        assert_eq!(policy.table().visits[state.index()], 1);
    }
}
