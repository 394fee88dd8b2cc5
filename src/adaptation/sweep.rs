//! The seed sweep of the simulation evaluation: what each seed's trained policy does, and how
//! often the paper's findings hold over the seeds.
//!
//! The findings, as `contingency sim` checks them (paper, "Simulation evaluation"):
//! - U05 settles at the low threshold: the greedy policy keeps the engaged low state;
//! - U07 climbs: from engaged low the greedy path rises to mid-low or mid and stays there
//!   (at mid-low, at mid, or moving between the two: "earns most between mid-low and mid");
//! - disengaged states are visited only at high thresholds: no training update ever happens
//!   in a disengaged state below mid-high;
//! - the best-action Q values of the engaged low-to-mid states S0–S2 lie near the paper's
//!   (within [`Q_TOLERANCE`] of its range).

use super::agent::{Agent, State};
use super::interval::wilson95;
use super::train::greedy_path;
use contingency_model::LEVELS;

/// The best-action Q values the paper reports for the engaged low-to-mid states.
pub const PAPER_Q: [(&str, (f64, f64)); 2] = [("U05", (86.0, 89.0)), ("U07", (335.0, 350.0))];

/// The paper's Q range for `infant`, if it reports one.
pub fn paper_q(infant: &str) -> Option<(f64, f64)> {
    PAPER_Q
        .iter()
        .find(|(id, _)| *id == infant)
        .map(|(_, r)| *r)
}

/// How far outside the paper's range a Q value may lie and still be "near" it (relative).
pub const Q_TOLERANCE: f64 = 0.1;

/// The first level counted as a high threshold (mid-high).
pub const FIRST_HIGH_LEVEL: usize = 3;

/// The seeds the calibrated defaults were chosen on (docs/adaptation.md): the first 20 and
/// the first 600. A report meant to test the calibration sweeps others (`--eval-seeds`).
pub const CALIBRATION_SEEDS: [(u64, u64); 2] = [(1, 20), (1, 600)];

/// Whether the seeds `first..=last` avoid every calibration seed.
pub fn held_out(first: u64, last: u64) -> bool {
    CALIBRATION_SEEDS
        .iter()
        .all(|&(lo, hi)| last < lo || first > hi)
}

/// What one trained agent shows.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SeedOutcome {
    /// The seed it was trained with.
    pub seed: u64,
    /// Greedy path of levels from engaged low.
    pub path_from_low: Vec<usize>,
    /// Whether the path ends in a state whose greedy action is to stay.
    pub settles: bool,
    /// Levels whose disengaged state was updated at least once.
    pub disengaged_levels: Vec<usize>,
    /// Updates of the disengaged state at each level (low..high).
    pub disengaged_visits: [u64; LEVELS],
    /// Best-action Q of the engaged states S0, S1, S2.
    pub best_q_low_to_mid: [f64; 3],
}

impl SeedOutcome {
    /// Reads the outcome off a trained agent.
    pub fn of(agent: &Agent, seed: u64) -> SeedOutcome {
        let table = agent.table();
        let engaged = |level| State {
            disengaged: false,
            level,
        };
        let path = greedy_path(agent, engaged(0), 2 * LEVELS);
        let last = *path.last().unwrap_or(&0);
        let settles = table.greedy(engaged(last)) == super::agent::Action::Stay;
        let disengaged_levels = (0..LEVELS)
            .filter(|&level| {
                table.visits[State {
                    disengaged: true,
                    level,
                }
                .index()]
                    > 0
            })
            .collect();
        let disengaged_visits = std::array::from_fn(|level| {
            table.visits[State {
                disengaged: true,
                level,
            }
            .index()]
        });
        SeedOutcome {
            seed,
            path_from_low: path,
            settles,
            disengaged_levels,
            disengaged_visits,
            best_q_low_to_mid: [0, 1, 2].map(|l| table.best_value(engaged(l))),
        }
    }

    /// The greedy policy from engaged low stays at low.
    pub fn settles_low(&self) -> bool {
        self.path_from_low == [0]
    }

    /// The greedy path from engaged low rises to mid-low or mid and never leaves them again.
    pub fn climbs_to_mid_low_or_mid(&self) -> bool {
        let path = &self.path_from_low;
        path.len() > 1 && path[1..].iter().all(|l| matches!(l, 1 | 2))
    }

    /// No disengaged state below mid-high was ever updated.
    pub fn disengaged_only_high(&self) -> bool {
        self.disengaged_levels
            .iter()
            .all(|&l| l >= FIRST_HIGH_LEVEL)
    }

    /// Every best-action Q of S0–S2 lies within the tolerance of `range`.
    pub fn q_near(&self, range: (f64, f64)) -> bool {
        let (lo, hi) = (range.0 * (1.0 - Q_TOLERANCE), range.1 * (1.0 + Q_TOLERANCE));
        self.best_q_low_to_mid.iter().all(|q| (lo..=hi).contains(q))
    }
}

/// How often each finding held over a sweep.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Frequencies {
    /// Seeds swept.
    pub seeds: u32,
    /// Seeds where the greedy policy settles at low.
    pub settles_low: u32,
    /// Seeds where it climbs to mid-low or mid and stays.
    pub climbs_to_mid_low_or_mid: u32,
    /// Seeds where disengaged states were visited only at mid-high and high.
    pub disengaged_only_high: u32,
    /// Seeds whose S0–S2 best Q lie near the paper's range (none when the paper gives no
    /// range for the infant).
    pub q_near_paper: Option<u32>,
    /// Mean over the seeds of the best Q of S0, S1, S2.
    pub mean_best_q: [f64; 3],
    /// Seeds whose training visited the disengaged state at each level (low..high), at least
    /// once: the pattern behind `disengaged_only_high`.
    pub disengaged_seeds_per_level: [u32; LEVELS],
    /// Mean updates of the disengaged state at each level, per seed.
    pub mean_disengaged_visits: [f64; LEVELS],
    /// Wilson 95 % intervals of the shares.
    pub ci95: ShareIntervals,
}

/// The Wilson 95 % interval of each share of [`Frequencies`].
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct ShareIntervals {
    /// Of `settles_low / seeds`.
    pub settles_low: [f64; 2],
    /// Of `climbs_to_mid_low_or_mid / seeds`.
    pub climbs_to_mid_low_or_mid: [f64; 2],
    /// Of `disengaged_only_high / seeds`.
    pub disengaged_only_high: [f64; 2],
    /// Of `q_near_paper / seeds`.
    pub q_near_paper: Option<[f64; 2]>,
}

impl Frequencies {
    /// Tallies `outcomes` against the paper's Q range, if it gives one.
    pub fn of(outcomes: &[SeedOutcome], q_range: Option<(f64, f64)>) -> Frequencies {
        let count =
            |f: &dyn Fn(&SeedOutcome) -> bool| outcomes.iter().filter(|o| f(o)).count() as u32;
        let n = outcomes.len().max(1) as f64;
        let mut mean_best_q = [0.0; 3];
        for o in outcomes {
            for (m, q) in mean_best_q.iter_mut().zip(o.best_q_low_to_mid) {
                *m += q / n;
            }
        }
        let at = |level: usize| count(&|o| o.disengaged_visits[level] > 0);
        let mean_visits = |level: usize| {
            outcomes
                .iter()
                .map(|o| o.disengaged_visits[level] as f64)
                .sum::<f64>()
                / n
        };
        let seeds = outcomes.len() as u32;
        let share = |k: u32| wilson95(u64::from(k), u64::from(seeds));
        let (settles_low, climbs) = (
            count(&SeedOutcome::settles_low),
            count(&SeedOutcome::climbs_to_mid_low_or_mid),
        );
        let only_high = count(&SeedOutcome::disengaged_only_high);
        let q_near_paper = q_range.map(|r| count(&|o| o.q_near(r)));
        Frequencies {
            seeds,
            settles_low,
            climbs_to_mid_low_or_mid: climbs,
            disengaged_only_high: only_high,
            q_near_paper,
            mean_best_q,
            disengaged_seeds_per_level: std::array::from_fn(at),
            mean_disengaged_visits: std::array::from_fn(mean_visits),
            ci95: ShareIntervals {
                settles_low: share(settles_low),
                climbs_to_mid_low_or_mid: share(climbs),
                disengaged_only_high: share(only_high),
                q_near_paper: q_near_paper.map(share),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(path: &[usize], disengaged: &[usize], q: [f64; 3]) -> SeedOutcome {
        SeedOutcome {
            seed: 0,
            path_from_low: path.to_vec(),
            settles: true,
            disengaged_levels: disengaged.to_vec(),
            disengaged_visits: std::array::from_fn(|l| u64::from(disengaged.contains(&l))),
            best_q_low_to_mid: q,
        }
    }

    #[test]
    fn the_findings_read_the_greedy_path_and_the_visits_as_documented() {
        let stays_low = outcome(&[0], &[4], [87.0, 86.0, 85.0]);
        assert!(stays_low.settles_low() && !stays_low.climbs_to_mid_low_or_mid());
        assert!(stays_low.disengaged_only_high());
        // Climbing to mid-low, or moving between mid-low and mid, counts; returning to low
        // or going past mid does not.
        assert!(outcome(&[0, 1], &[], [0.0; 3]).climbs_to_mid_low_or_mid());
        assert!(outcome(&[0, 1, 2, 1, 2], &[], [0.0; 3]).climbs_to_mid_low_or_mid());
        assert!(!outcome(&[0, 1, 0, 1], &[], [0.0; 3]).climbs_to_mid_low_or_mid());
        assert!(!outcome(&[0, 1, 2, 3], &[], [0.0; 3]).climbs_to_mid_low_or_mid());
        assert!(!outcome(&[0], &[2, 3], [0.0; 3]).disengaged_only_high());
        // Near the paper: within 10 % outside its range.
        assert!(stays_low.q_near((86.0, 89.0)));
        assert!(!outcome(&[0], &[], [87.0, 86.0, 70.0]).q_near((86.0, 89.0)));
    }

    #[test]
    fn frequencies_count_seeds_and_average_the_values() {
        let outcomes = [
            outcome(&[0], &[4], [80.0, 80.0, 80.0]),
            outcome(&[0, 1], &[1], [100.0, 90.0, 80.0]),
        ];
        let f = Frequencies::of(&outcomes, Some((86.0, 89.0)));
        assert_eq!(
            (f.seeds, f.settles_low, f.climbs_to_mid_low_or_mid),
            (2, 1, 1)
        );
        assert_eq!((f.disengaged_only_high, f.q_near_paper), (1, Some(1)));
        assert_eq!(f.mean_best_q, [90.0, 85.0, 80.0]);
        assert_eq!(f.disengaged_seeds_per_level, [0, 1, 0, 0, 1]);
        assert_eq!(f.ci95.settles_low, wilson95(1, 2));
        assert!(held_out(1001, 1600) && !held_out(500, 700) && !held_out(1, 1));
        assert_eq!(Frequencies::of(&outcomes, None).q_near_paper, None);
    }
}
