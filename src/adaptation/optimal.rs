//! The optimal threshold policy of a simulated infant, by value iteration, and how far a
//! Q-learning table's greedy policy is from it.
//!
//! The decision problem is the agent's (10 states ⟨ξ, level⟩, 3 actions; [`super::agent`]).
//! What the simulated infant does with a segment at a level — the reward it earns and whether
//! it ends engaged — has no closed form once its engagement has a memory (`learning`,
//! `rarely-rewarded`, `frustration`), so the MDP is estimated by Monte Carlo: sessions of the
//! training's length from its start state, every segment's action drawn uniformly from the
//! available ones (so every reachable state–action is tried), each step's (s, a, r, s')
//! counted. R(s, a) is the mean reward and P(s' | s, a) the share of successors. A
//! state–action never tried (a disengaged state the infant never reaches) takes the estimate
//! of the same move from the other engagement state, since what a segment brings depends on
//! the level it is played at; one tried in neither is left at reward 0, staying put, and
//! counted. The infant's memory makes this an approximation of the process Q-learning
//! meets: the hidden state the estimate averages over is the one the exploring sessions
//! reach.
//!
//! Value iteration on the estimate gives V* and π* (ties to `stay`, then `down`); the draws
//! are enough when a second estimate from twice the sessions, on other seeds, gives the same
//! policy (else [`Optimum::unstable`] names the states where it does not: near-ties, mostly
//! in disengaged states the infant seldom reaches).

use super::agent::{Action, QTable, STATES, State};
use super::interval::{mean95, wilson95};
use super::settings::TrainSettings;
use contingency_model::profile::Profile;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Value iteration stops when no value moves by more than this.
const TOLERANCE: f64 = 1e-10;

/// The estimated decision problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Mdp {
    /// R(s, a), mean reward.
    pub reward: [[f64; 3]; STATES],
    /// P(s' | s, a).
    pub next: [[[f64; STATES]; 3]; STATES],
    /// Steps behind each estimate.
    pub draws: [[u64; 3]; STATES],
    /// Discount γ.
    pub gamma: f64,
}

/// Estimates the MDP of `profile`'s simulated infant under `settings` (engagement, reward,
/// session length, start level, γ) from `sessions` exploring sessions seeded by `seed`.
pub fn estimate(settings: &TrainSettings, profile: &Profile, sessions: u32, seed: u64) -> Mdp {
    let mut infant = TrainSettings { seed, ..*settings }.simulated_infant(profile);
    let reward_fn = settings.reward.build();
    let gamma_levels = profile.gamma();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0977);
    let mut sum = [[0.0; 3]; STATES];
    let mut to = [[[0u64; STATES]; 3]; STATES];
    let mut draws = [[0u64; 3]; STATES];
    for _ in 0..sessions {
        infant.reset();
        let mut state = State {
            disengaged: false,
            level: settings.start_level,
        };
        for _ in 0..settings.steps {
            let choices = state.actions().count();
            let pick = rng.random_range(0..choices);
            let action = state.actions().nth(pick).unwrap_or(Action::Stay);
            let level = action.apply(state.level).unwrap_or(state.level);
            let record = infant.segment(gamma_levels[level]);
            let next = State {
                disengaged: record.disengaged,
                level,
            };
            let (s, a) = (state.index(), action.index());
            sum[s][a] += reward_fn.reward(&record);
            to[s][a][next.index()] += 1;
            draws[s][a] += 1;
            state = next;
        }
    }
    from_counts(&sum, &to, draws, settings.gamma)
}

/// The same level with the other engagement, whose estimate an untried move borrows.
fn twin(state: State) -> usize {
    State {
        disengaged: !state.disengaged,
        ..state
    }
    .index()
}

/// The estimates from the sums, each untried state–action from the same move of the other
/// engagement state.
fn from_counts(
    sum: &[[f64; 3]; STATES],
    to: &[[[u64; STATES]; 3]; STATES],
    draws: [[u64; 3]; STATES],
    gamma: f64,
) -> Mdp {
    let mut mdp = Mdp {
        reward: [[0.0; 3]; STATES],
        next: [[[0.0; STATES]; 3]; STATES],
        draws,
        gamma,
    };
    for s in 0..STATES {
        let state = State::from_index(s);
        let twin = twin(state);
        for a in state.actions().map(Action::index) {
            let from = if draws[s][a] > 0 { s } else { twin };
            let n = draws[from][a];
            if n == 0 {
                let level = Action::ALL[a].apply(state.level).unwrap_or(state.level);
                mdp.next[s][a][State { level, ..state }.index()] = 1.0;
                continue;
            }
            mdp.reward[s][a] = sum[from][a] / n as f64;
            for (p, &count) in mdp.next[s][a].iter_mut().zip(&to[from][a]) {
                *p = count as f64 / n as f64;
            }
        }
    }
    mdp
}

impl Mdp {
    /// Q(s, a) = R(s, a) + γ Σ P(s' | s, a) V(s').
    fn q(&self, s: usize, a: usize, v: &[f64; STATES]) -> f64 {
        let future: f64 = self.next[s][a].iter().zip(v).map(|(p, v)| p * v).sum();
        self.reward[s][a] + self.gamma * future
    }

    /// V* and π*, by value iteration.
    pub fn solve(&self) -> ([f64; STATES], [Action; STATES]) {
        let mut v = [0.0; STATES];
        loop {
            let mut moved: f64 = 0.0;
            let mut next = [0.0; STATES];
            for (s, value) in next.iter_mut().enumerate() {
                *value = self.best(s, &v).1;
                moved = moved.max((*value - v[s]).abs());
            }
            v = next;
            if moved < TOLERANCE {
                break;
            }
        }
        let policy = std::array::from_fn(|s| self.best(s, &v).0);
        (v, policy)
    }

    /// The best available action in `s` under `v` and its value (ties: stay, then down,
    /// then up: the gentlest change).
    fn best(&self, s: usize, v: &[f64; STATES]) -> (Action, f64) {
        let mut best = (Action::Stay, f64::NEG_INFINITY);
        for action in [Action::Stay, Action::Down, Action::Up] {
            if action.apply(State::from_index(s).level).is_none() {
                continue;
            }
            let q = self.q(s, action.index(), v);
            if q > best.1 + 1e-12 {
                best = (action, q);
            }
        }
        best
    }

    /// V^π of a policy, by iterating its Bellman equation.
    pub fn evaluate(&self, policy: &[Action; STATES]) -> [f64; STATES] {
        let mut v = [0.0; STATES];
        loop {
            let next: [f64; STATES] = std::array::from_fn(|s| self.q(s, policy[s].index(), &v));
            let moved = next
                .iter()
                .zip(&v)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            v = next;
            if moved < TOLERANCE {
                return v;
            }
        }
    }

    /// State–actions available but tried in neither engagement state.
    pub fn untried(&self) -> usize {
        let mut untried = 0;
        for s in 0..STATES {
            let state = State::from_index(s);
            let twin = twin(state);
            for a in state.actions().map(Action::index) {
                untried += usize::from(self.draws[s][a] == 0 && self.draws[twin][a] == 0);
            }
        }
        untried
    }
}

/// An infant's optimum.
#[derive(Debug, Clone, PartialEq)]
pub struct Optimum {
    /// The estimate it is the optimum of.
    pub mdp: Mdp,
    /// V*(s).
    pub v_star: [f64; STATES],
    /// π*(s).
    pub policy: [Action; STATES],
    /// Exploring sessions behind the estimate.
    pub sessions: u32,
    /// The states where twice the sessions, on other seeds, pick another action (none: the
    /// policy is stable).
    pub unstable: Vec<usize>,
}

/// The optimum of `profile`'s infant from `sessions` exploring sessions (and the check with
/// twice as many).
pub fn optimum(settings: &TrainSettings, profile: &Profile, sessions: u32) -> Optimum {
    let mdp = estimate(settings, profile, sessions, settings.seed);
    let (v_star, policy) = mdp.solve();
    let check = estimate(settings, profile, 2 * sessions, settings.seed ^ 0x5EED_5EED);
    let again = check.solve().1;
    let unstable = (0..STATES).filter(|&s| again[s] != policy[s]).collect();
    Optimum {
        mdp,
        v_star,
        policy,
        sessions,
        unstable,
    }
}

/// The greedy policy of a Q-table.
pub fn greedy_policy(table: &QTable) -> [Action; STATES] {
    std::array::from_fn(|s| table.greedy(State::from_index(s)))
}

impl Optimum {
    /// States where `policy` picks π*'s action.
    pub fn matches(&self, policy: &[Action; STATES]) -> usize {
        policy
            .iter()
            .zip(&self.policy)
            .filter(|(a, b)| a == b)
            .count()
    }

    /// V*(start) − V^π(start) on the estimate: what following `policy` from the session's
    /// start state loses against the optimum.
    pub fn regret(&self, policy: &[Action; STATES], start: State) -> f64 {
        let s = start.index();
        self.v_star[s] - self.mdp.evaluate(policy)[s]
    }
}

/// An optimum as `sim --optimal` reports it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OptimalReport {
    /// π*(S0..S9).
    pub policy: Vec<&'static str>,
    /// V*(S0..S9).
    pub v_star: [f64; STATES],
    /// Exploring sessions behind the estimate, and their segments.
    pub sessions: u32,
    /// Segments simulated for the estimate.
    pub segments: u64,
    /// Whether twice the sessions give the same policy.
    pub stable: bool,
    /// The states (0..9) where they do not.
    pub unstable_states: Vec<usize>,
    /// State–actions tried in neither engagement state (left at reward 0).
    pub untried: usize,
}

/// Q-learning's greedy policies against the optimum, over the seeds of a sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Comparison {
    /// Trainings compared.
    pub seeds: usize,
    /// Share of (seed, state) pairs where the greedy policy picks π*'s action.
    pub policy_match_share: f64,
    /// Its Wilson 95 % interval.
    pub ci95: [f64; 2],
    /// Share of trainings whose greedy policy is π* in every state.
    pub whole_policy_share: f64,
    /// Its Wilson 95 % interval.
    pub whole_policy_ci95: [f64; 2],
    /// Mean of V*(start) − V^π(start).
    pub regret_mean: f64,
    /// Its 95 % interval.
    pub regret_ci95: [f64; 2],
}

impl Optimum {
    /// The report, for sessions of `steps` segments.
    pub fn report(&self, steps: u32) -> OptimalReport {
        OptimalReport {
            policy: self.policy.iter().map(|a| a.name()).collect(),
            v_star: self.v_star,
            sessions: self.sessions,
            segments: u64::from(self.sessions) * u64::from(steps),
            stable: self.unstable.is_empty(),
            unstable_states: self.unstable.clone(),
            untried: self.mdp.untried(),
        }
    }

    /// How the greedy `policies` (one per training) compare, from `start`.
    pub fn compare(&self, policies: &[[Action; STATES]], start: State) -> Comparison {
        let matched: u64 = policies.iter().map(|p| self.matches(p) as u64).sum();
        let cells = (policies.len() * STATES) as u64;
        let whole = policies
            .iter()
            .filter(|p| self.matches(p) == STATES)
            .count() as u64;
        let regrets: Vec<f64> = policies.iter().map(|p| self.regret(p, start)).collect();
        let (regret_mean, regret_ci95) = mean95(&regrets);
        Comparison {
            seeds: policies.len(),
            policy_match_share: matched as f64 / cells.max(1) as f64,
            ci95: wilson95(matched, cells),
            whole_policy_share: whole as f64 / policies.len().max(1) as f64,
            whole_policy_ci95: wilson95(whole, policies.len() as u64),
            regret_mean,
            regret_ci95,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-level toy written into the estimate directly: staying at level 1 pays 2, level
    /// 0 pays 1; every move keeps the infant engaged.
    fn toy() -> Mdp {
        let mut sum = [[0.0; 3]; STATES];
        let mut to = [[[0u64; STATES]; 3]; STATES];
        let mut draws = [[0u64; 3]; STATES];
        for level in 0..contingency_model::LEVELS {
            let s = State {
                disengaged: false,
                level,
            };
            for action in s.actions() {
                let next = action.apply(level).unwrap();
                let pay = if next == 1 { 2.0 } else { 1.0 };
                let (i, a) = (s.index(), action.index());
                sum[i][a] = pay * 10.0;
                draws[i][a] = 10;
                to[i][a][State { level: next, ..s }.index()] = 10;
            }
        }
        from_counts(&sum, &to, draws, 0.5)
    }

    #[test]
    fn value_iteration_finds_the_best_level_and_its_value() {
        let mdp = toy();
        let (v, policy) = mdp.solve();
        assert_eq!(policy[0], Action::Up);
        assert_eq!(policy[1], Action::Stay);
        assert_eq!(policy[2], Action::Down);
        // Staying at level 1: 2 / (1 − 0.5) = 4; from level 0, 2 + 0.5 · 4 = 4.
        assert!(
            (v[1] - 4.0).abs() < 1e-9 && (v[0] - 4.0).abs() < 1e-9,
            "{v:?}"
        );
        // The disengaged twins borrow the engaged estimates.
        assert_eq!(policy[5], Action::Up);
        assert_eq!(mdp.untried(), 0);
        let optimum = Optimum {
            v_star: v,
            policy,
            mdp,
            sessions: 0,
            unstable: Vec::new(),
        };
        let mut stay = policy;
        stay[0] = Action::Stay;
        assert_eq!(optimum.matches(&stay), STATES - 1);
        // Staying at level 0 earns 1 / (1 − 0.5) = 2, against 4.
        let start = State::from_index(0);
        assert!((optimum.regret(&stay, start) - 2.0).abs() < 1e-9);
        assert!(optimum.regret(&policy, start).abs() < 1e-9);
    }

    #[test]
    fn the_estimate_is_the_same_for_a_seed() {
        let profile = Profile::parse(crate::session::setup::DEFAULT_PROFILE, "U05").unwrap();
        let settings = TrainSettings::CALIBRATED;
        let a = estimate(&settings, &profile, 20, 3);
        assert_eq!(a, estimate(&settings, &profile, 20, 3));
        assert_ne!(a, estimate(&settings, &profile, 20, 4));
    }
}
