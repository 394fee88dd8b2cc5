//! The decision problem of the paper and its tabular Q-learning agent.
//!
//! State s = ⟨ξ, θ⟩: engagement ξ (engaged or disengaged, Eq. 1) and the difficulty level of
//! θ among the q = 5 thresholds. States are numbered as in the paper's tables: S0..S4 engaged
//! at levels low..high, S5..S9 disengaged at levels low..high. Actions lower, keep or raise
//! θ by one level; a move off either end is not available.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use contingency_model::LEVELS;
/// States: engaged and disengaged at each level.
pub const STATES: usize = 2 * LEVELS;

/// One decision per segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Action {
    /// Raise θ one level.
    Up,
    /// Keep θ.
    Stay,
    /// Lower θ one level.
    Down,
}

impl Action {
    /// Every action, in the column order of the paper's tables.
    pub const ALL: [Action; 3] = [Action::Up, Action::Stay, Action::Down];

    /// Column of the action in a Q-table row.
    pub const fn index(self) -> usize {
        match self {
            Action::Up => 0,
            Action::Stay => 1,
            Action::Down => 2,
        }
    }

    /// The spelling in tables and JSON.
    pub const fn name(self) -> &'static str {
        match self {
            Action::Up => "up",
            Action::Stay => "stay",
            Action::Down => "down",
        }
    }

    /// The level this action leads to from `level`, if the move is available.
    pub const fn apply(self, level: usize) -> Option<usize> {
        match self {
            Action::Up if level + 1 < LEVELS => Some(level + 1),
            Action::Stay if level < LEVELS => Some(level),
            Action::Down if level > 0 && level < LEVELS => Some(level - 1),
            _ => None,
        }
    }
}

/// A state of the decision problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct State {
    /// ξ = 1: fewer than two movements in the last segment.
    pub disengaged: bool,
    /// Difficulty level of θ, 0 (low) to 4 (high).
    pub level: usize,
}

impl State {
    /// The state numbered `index` (0..10) in the paper's tables.
    pub const fn from_index(index: usize) -> State {
        State {
            disengaged: index >= LEVELS,
            level: index % LEVELS,
        }
    }

    /// The number of the state in the paper's tables: S0..S9.
    pub const fn index(self) -> usize {
        self.disengaged as usize * LEVELS + self.level
    }

    /// The actions available here.
    pub fn actions(self) -> impl Iterator<Item = Action> {
        Action::ALL
            .into_iter()
            .filter(move |a| a.apply(self.level).is_some())
    }
}

/// Learning parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QLearningConfig {
    /// Learning rate α.
    pub alpha: f64,
    /// While a state–action has had fewer than 1/α updates, learn at 1/updates instead: its
    /// first targets are averaged rather than weighted by a constant α, so early noisy
    /// rewards do not dominate a table trained for only 50 × 20 steps.
    pub average_first: bool,
    /// Q of every available move before any learning (the prior; 0 for none).
    pub initial_q: f64,
    /// Discount γ.
    pub gamma: f64,
    /// Exploration rate ε at the start.
    pub epsilon: f64,
    /// ε is multiplied by this after each episode.
    pub epsilon_decay: f64,
    /// ... but not below this.
    pub epsilon_min: f64,
}

/// The Q-table with its visit counts.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QTable {
    /// Q[state][action column]; 0 for an action that is not available.
    pub q: [[f64; 3]; STATES],
    /// Updates made to each state's row.
    pub visits: [u64; STATES],
}

impl Default for QTable {
    fn default() -> QTable {
        QTable {
            q: [[0.0; 3]; STATES],
            visits: [0; STATES],
        }
    }
}

impl QTable {
    /// A table whose available moves all start at `q` (impossible ones stay 0).
    pub fn starting_at(q: f64) -> QTable {
        let mut table = QTable::default();
        for (i, row) in table.q.iter_mut().enumerate() {
            for a in State::from_index(i).actions() {
                row[a.index()] = q;
            }
        }
        table
    }

    /// The available action with the largest Q in `state` (the first in table order on ties).
    pub fn greedy(&self, state: State) -> Action {
        let row = &self.q[state.index()];
        state
            .actions()
            .fold(None, |best: Option<Action>, a| match best {
                Some(b) if row[b.index()] >= row[a.index()] => Some(b),
                _ => Some(a),
            })
            .unwrap_or(Action::Stay)
    }

    /// The largest Q over the actions available in `state`.
    pub fn best_value(&self, state: State) -> f64 {
        self.q[state.index()][self.greedy(state).index()]
    }
}

/// The ε-greedy tabular Q-learning agent. Its randomness is one named, seeded ChaCha8 stream,
/// so the same seed and the same experience give the same table. Serialized whole (the
/// stream's position too), so a resumed session's agent goes on exactly where it was.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Agent {
    config: QLearningConfig,
    epsilon: f64,
    table: QTable,
    updates: [[u64; 3]; STATES],
    rng: ChaCha8Rng,
}

impl Agent {
    /// A fresh agent (all Q zero) seeded by `seed`.
    pub fn new(config: QLearningConfig, seed: u64) -> Agent {
        Agent {
            epsilon: config.epsilon,
            config,
            table: QTable::starting_at(config.initial_q),
            updates: [[0; 3]; STATES],
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// An agent that goes on from `table` (a trained policy), counting its visits as updates
    /// already made, so that averaged first updates do not overwrite it.
    pub fn from_table(config: QLearningConfig, table: QTable, seed: u64) -> Agent {
        let mut agent = Agent::new(config, seed);
        for (updates, visits) in agent.updates.iter_mut().zip(table.visits) {
            *updates = [visits; 3];
        }
        agent.table = table;
        agent
    }

    /// The table learned so far.
    pub fn table(&self) -> &QTable {
        &self.table
    }

    /// The exploration rate in force.
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// Picks an action in `state`: with probability ε a uniformly random available one,
    /// otherwise the greedy one.
    pub fn choose(&mut self, state: State) -> Action {
        if self.rng.random_bool(self.epsilon.clamp(0.0, 1.0)) {
            let n = state.actions().count();
            let pick = self.rng.random_range(0..n);
            state.actions().nth(pick).unwrap_or(Action::Stay)
        } else {
            self.table.greedy(state)
        }
    }

    /// Learns from one step: `action` in `state` earned `reward` and led to `next`.
    pub fn learn(&mut self, state: State, action: Action, reward: f64, next: State) {
        let target = reward + self.config.gamma * self.table.best_value(next);
        let n = &mut self.updates[state.index()][action.index()];
        *n += 1;
        let alpha = if self.config.average_first {
            self.config.alpha.max(1.0 / (*n + 1) as f64)
        } else {
            self.config.alpha
        };
        let q = &mut self.table.q[state.index()][action.index()];
        *q += alpha * (target - *q);
        self.table.visits[state.index()] += 1;
    }

    /// Ends an episode: ε decays.
    pub fn end_episode(&mut self) {
        self.epsilon = (self.epsilon * self.config.epsilon_decay).max(self.config.epsilon_min);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> QLearningConfig {
        QLearningConfig {
            alpha: 0.2,
            average_first: false,
            initial_q: 0.0,
            gamma: 0.5,
            epsilon: 0.5,
            epsilon_decay: 0.95,
            epsilon_min: 0.05,
        }
    }

    /// A toy world: the reward is the level's value, engagement never changes.
    fn train(seed: u64, values: [f64; LEVELS]) -> QTable {
        let mut agent = Agent::new(config(), seed);
        for _ in 0..300 {
            let mut s = State::from_index(0);
            for _ in 0..20 {
                let a = agent.choose(s);
                let level = a.apply(s.level).expect("only available actions are chosen");
                let next = State { level, ..s };
                agent.learn(s, a, values[level], next);
                s = next;
            }
            agent.end_episode();
        }
        agent.table().clone()
    }

    #[test]
    fn states_are_numbered_as_in_the_paper_and_impossible_moves_are_excluded() {
        for i in 0..STATES {
            assert_eq!(State::from_index(i).index(), i);
        }
        let low: Vec<Action> = State::from_index(0).actions().collect();
        assert_eq!(low, vec![Action::Up, Action::Stay]);
        let high: Vec<Action> = State::from_index(9).actions().collect();
        assert_eq!(high, vec![Action::Stay, Action::Down]);
        assert_eq!(State::from_index(7).actions().count(), 3);
    }

    #[test]
    fn the_same_seed_gives_the_same_table_and_another_seed_another() {
        let values = [1.0, 3.0, 2.0, 0.5, 0.1];
        assert_eq!(train(7, values), train(7, values));
        assert_ne!(train(7, values).q, train(8, values).q);
    }

    #[test]
    fn the_greedy_policy_climbs_to_the_best_level_and_stays() {
        let table = train(1, [1.0, 3.0, 9.0, 2.0, 0.5]);
        let mut s = State::from_index(0);
        for _ in 0..6 {
            s.level = table.greedy(s).apply(s.level).unwrap();
        }
        assert_eq!(s.level, 2);
        assert_eq!(table.greedy(s), Action::Stay);
        // Impossible moves keep Q = 0.
        assert_eq!(table.q[0][Action::Down.index()], 0.0);
        assert_eq!(table.q[4][Action::Up.index()], 0.0);
    }
}
