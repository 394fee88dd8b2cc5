//! What docs/adaptation.md claims of the policies, as tests that fail when the machinery is
//! broken: the paper's agent beats an untrained table and a random rule on its own return,
//! paired seed by seed; no policy beats the finite-horizon optimum; U07's optimum under the
//! `learning` infant climbs, and the trained agent follows it in most engaged states.

use contingency::adaptation::agent::{Action, STATES, State};
use contingency::adaptation::optimal::{greedy_policy, optimum};
use contingency::adaptation::settings::TrainSettings;
use contingency::adaptation::study::{Outcome, Policy, StudyPlan, StudyRow, study_infant};
use contingency_model::engagement::EngagementModel;
use contingency_model::profile::Profile;

fn profile(id: &str) -> Profile {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/infants");
    Profile::load(&dir.join(format!("{id}.toml"))).expect("shipped profile")
}

fn learning() -> TrainSettings {
    TrainSettings {
        engagement: EngagementModel::Learning,
        ..TrainSettings::CALIBRATED
    }
}

/// Mean and 95 % interval of `a − b` on Eq. 3's return, seed by seed.
fn paired_eq3(a: &StudyRow, b: &StudyRow) -> (f64, f64, f64) {
    let eq3 = Outcome::Eq3Return.index();
    let d: Vec<f64> = a
        .sessions_seen
        .iter()
        .zip(&b.sessions_seen)
        .map(|(x, y)| {
            assert_eq!(x.seed, y.seed, "paired by seed");
            x.outcome[eq3].unwrap() - y.outcome[eq3].unwrap()
        })
        .collect();
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let half = 1.96 * sd / n.sqrt();
    (mean, mean - half, mean + half)
}

#[test]
fn the_papers_agent_beats_an_untrained_table_and_a_random_rule_on_its_own_return() {
    for id in ["U05", "U07"] {
        let plan = StudyPlan {
            seeds: 60,
            reference: Policy::Random,
            ..StudyPlan::new(
                learning(),
                &[Policy::QEq3, Policy::QUntrained, Policy::Random],
            )
        };
        let rows = study_infant(&plan, &profile(id)).rows;
        let (trained, untrained, random) = (&rows[0], &rows[1], &rows[2]);
        for other in [untrained, random] {
            let (mean, lo, hi) = paired_eq3(trained, other);
            assert!(
                lo > 0.0,
                "{id}: q-eq3 − {}: {mean:.2} [{lo:.2}, {hi:.2}]",
                other.policy
            );
        }
        // The study's own paired figure says the same.
        let vs = trained.vs_reference[Outcome::Eq3Return.index()].expect("paired with random");
        assert!(vs.ci95[0] > 0.0 && vs.p_beats > 0.5, "{id}: {vs:?}");
    }
}

#[test]
fn no_policy_beats_the_finite_horizon_optimum() {
    // U07 under `learning` is where the discounted optimum of the training's approximation
    // lost to the fixed mid-low level; the optimum of the study's own return must not.
    let plan = StudyPlan {
        seeds: 100,
        optimal_sessions: 4000,
        ..StudyPlan::new(learning(), &Policy::DEFAULT)
    };
    let part = study_infant(&plan, &profile("U07"));
    let check = part.optimum.expect("optimal was studied");
    assert!(check.beaten_by.is_empty(), "{check:?}");
    assert_eq!(check.cells, 12 * STATES);
    let eq3 = |p: Policy| {
        part.rows
            .iter()
            .find(|r| r.policy == p)
            .and_then(|r| r.estimate(Outcome::Eq3Return))
            .unwrap()
            .mean
    };
    // Its expected return on the estimate is what its sessions earn, within a few percent.
    let earned = eq3(Policy::Optimal);
    assert!(
        (check.v_start - earned).abs() < 0.05 * earned,
        "{} vs {earned}",
        check.v_start
    );
    assert!(
        earned >= eq3(Policy::FixedLevel) - 1.0,
        "{earned} vs {}",
        eq3(Policy::FixedLevel)
    );
}

#[test]
fn u07s_optimum_climbs_under_learning_and_the_trained_agent_follows_it() {
    let u07 = profile("U07");
    let settings = learning();
    let o = optimum(&settings, &u07, 4000);
    // From the engaged low level the optimum goes up to mid-low and stays there: reward
    // selective enough to teach harder kicks (under `none` it stays low).
    let mut level = 0;
    for _ in 0..4 {
        let s = State {
            disengaged: false,
            level,
        };
        level = o.policy[s.index()].apply(level).unwrap_or(level);
    }
    assert_eq!(o.policy[0], Action::Up, "{:?}", o.policy);
    assert_eq!(level, 1, "reached level {level}: {:?}", o.policy);
    // The trained agent's greedy policy picks π*'s action in most engaged states.
    let (mut matched, mut cells) = (0, 0);
    for seed in 1..=10 {
        let agent = TrainSettings { seed, ..settings }.train(&u07, |_| {});
        let greedy = greedy_policy(agent.table());
        for s in (0..STATES).filter(|&s| !State::from_index(s).disengaged) {
            matched += usize::from(greedy[s] == o.policy[s]);
            cells += 1;
        }
    }
    let share = matched as f64 / cells as f64;
    println!("trained agents match π* in {matched} of {cells} engaged states");
    assert!(share >= MATCH_SHARE, "{matched} of {cells}");
}

/// The share of engaged states in which the trained agents must match π*: measured 42 of 50
/// (seeds 1–10); a constant rule matches at most 3 of π*'s 5 engaged moves (up, stay, down,
/// down, down), an untrained table's greedy policy is one.
const MATCH_SHARE: f64 = 0.7;
