//! Training an infant's agent in simulation: episodes of segments against a simulated infant.
//!
//! Step n of an episode: in state s_n = ⟨ξ_n, level_n⟩ (θ of level_n is in force) the agent
//! picks an action, which sets the level of the next segment; the infant lives that segment
//! at its θ; the segment's reward and engagement give r and s_{n+1}; the agent learns.

use super::agent::{Action, Agent, State};
use contingency_model::LEVELS;
use contingency_model::infant::{Engagement, SimulatedInfant};
use contingency_model::segment::SegmentRecord;
use rand_distr::Distribution;

/// What the agent is paid for a segment.
pub trait RewardFn {
    /// The reward of `record`.
    fn reward(&self, record: &SegmentRecord) -> f64;
}

/// The paper's reward (Eq. 3): avgSuccAcc · countSuccHits / countHits.
#[derive(Debug, Clone, Copy, Default)]
pub struct Eq3;

impl RewardFn for Eq3 {
    fn reward(&self, record: &SegmentRecord) -> f64 {
        record.reward
    }
}

/// A reward that favours harder kicks: avgSuccAcc^exponent · countSuccHits / countHits, so
/// with an exponent above 1 the same share of successes pays more at a higher threshold.
#[derive(Debug, Clone, Copy)]
pub struct HarderKicks {
    /// The power of the mean successful peak (1 is Eq. 3).
    pub exponent: f64,
}

impl RewardFn for HarderKicks {
    fn reward(&self, record: &SegmentRecord) -> f64 {
        if record.count_hits == 0 {
            return 0.0;
        }
        record.avg_succ_acc.powf(self.exponent) * f64::from(record.count_succ_hits)
            / f64::from(record.count_hits)
    }
}

/// The shape of a training run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrainConfig {
    /// Episodes (simulated sessions).
    pub episodes: u32,
    /// Segments per episode.
    pub steps: u32,
    /// The state each episode starts in.
    pub start: State,
}

/// Trains `agent` against `infant`, with the thresholds Γ (`thresholds[level]`). Calls
/// `progress` after each episode with the number of episodes done.
pub fn train<P: Distribution<f64>, E: Engagement>(
    agent: &mut Agent,
    infant: &mut SimulatedInfant<P, E>,
    thresholds: &[f32; LEVELS],
    reward: &(impl RewardFn + ?Sized),
    config: &TrainConfig,
    mut progress: impl FnMut(u32),
) {
    for episode in 0..config.episodes {
        infant.reset();
        let mut state = config.start;
        for _ in 0..config.steps {
            let action = agent.choose(state);
            let level = action.apply(state.level).unwrap_or(state.level);
            let record = infant.segment(thresholds[level]);
            let next = State {
                disengaged: record.disengaged,
                level,
            };
            agent.learn(state, action, reward.reward(&record), next);
            state = next;
        }
        agent.end_episode();
        progress(episode + 1);
    }
}

/// The levels the greedy policy visits from `start`, up to where it stays or for `steps`
/// moves (engagement kept as it starts, since the policy alone does not know the infant's
/// answer).
pub fn greedy_path(agent: &Agent, start: State, steps: usize) -> Vec<usize> {
    let mut state = start;
    let mut path = vec![state.level];
    for _ in 0..steps {
        let action = agent.table().greedy(state);
        if action == Action::Stay {
            break;
        }
        state.level = action.apply(state.level).unwrap_or(state.level);
        path.push(state.level);
    }
    path
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adaptation::agent::QLearningConfig;
    use contingency_model::infant::Steady;
    use rand_distr::Uniform;

    const GAMMA: [f32; LEVELS] = [3.5, 5.0, 7.0, 9.5, 12.0];

    fn run(seed: u64) -> Agent {
        let config = QLearningConfig {
            alpha: 0.1,
            average_first: false,
            initial_q: 0.0,
            gamma: 0.5,
            epsilon: 0.3,
            epsilon_decay: 0.98,
            epsilon_min: 0.05,
        };
        let mut agent = Agent::new(config, seed);
        let peaks = Uniform::new(3.0, 13.0).expect("valid range");
        let mut infant = SimulatedInfant::new(10.0, peaks, 3.0, Steady, seed ^ 0x1f);
        let shape = TrainConfig {
            episodes: 200,
            steps: 20,
            start: State::from_index(0),
        };
        let mut done = 0;
        train(&mut agent, &mut infant, &GAMMA, &Eq3, &shape, |e| done = e);
        assert_eq!(done, 200);
        agent
    }

    #[test]
    fn training_is_reproducible_from_its_seed() {
        assert_eq!(run(5).table(), run(5).table());
    }

    #[test]
    fn with_eq3_and_uniform_peaks_the_low_threshold_pays_best() {
        // E[r] at θ is (169 − θ²)/20 for peaks uniform on 3..13: largest at the lowest θ.
        let agent = run(9);
        assert_eq!(greedy_path(&agent, State::from_index(0), 10), vec![0]);
        let engaged_low = agent.table().best_value(State::from_index(0));
        let expected = (169.0 - 3.5f64 * 3.5) / 20.0 / (1.0 - 0.5);
        assert!(
            (engaged_low - expected).abs() / expected < 0.15,
            "{engaged_low} vs {expected}"
        );
    }

    #[test]
    fn the_harder_kicks_reward_pays_more_for_the_same_segment_at_a_higher_mean() {
        let record = |avg: f64| SegmentRecord {
            index: 0,
            start_us: 0,
            end_us: 1,
            threshold_mps2: 5.0,
            count_hits: 4,
            count_succ_hits: 2,
            avg_succ_acc: avg,
            avg_acc: avg * 0.8,
            reward: avg * 0.5,
            disengaged: false,
        };
        let harder = HarderKicks { exponent: 2.0 };
        assert_eq!(Eq3.reward(&record(8.0)), 4.0);
        assert_eq!(harder.reward(&record(8.0)), 32.0);
        assert!(harder.reward(&record(10.0)) / harder.reward(&record(8.0)) > 10.0 / 8.0);
    }
}
