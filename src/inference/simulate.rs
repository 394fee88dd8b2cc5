//! Sessions lived by the program's simulated infant with a set of parameter values: the
//! datasets of the calibration and the posterior predictive check.

use super::params::Infant;
use super::sessions::{PhaseTimes, Segment, Session};
use contingency_model::LEVELS;
use contingency_model::engagement::EngagementModel;
use contingency_model::groups::PeakSampler;
use contingency_model::infant::SimulatedInfant;

/// Segment length, s.
const SEGMENT_S: f64 = 40.0;

/// What a simulated session runs: its phases in 40 s segments and each contingency
/// segment's θ.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Baseline segments.
    pub baseline: u32,
    /// θ of each contingency segment, m/s².
    pub thresholds: Vec<f32>,
    /// Extinction segments.
    pub extinction: u32,
}

impl Schedule {
    /// The live protocol's phases (3 + 12 + 3 segments) with θ at `levels` of `gamma`.
    pub fn levels(gamma: &[f32; LEVELS], levels: &[usize]) -> Schedule {
        Schedule {
            baseline: 3,
            thresholds: levels.iter().map(|&l| gamma[l.min(LEVELS - 1)]).collect(),
            extinction: 3,
        }
    }

    /// The schedule `session` ran: its phases' lengths in whole segments and its θs.
    pub fn of(session: &Session) -> Schedule {
        let p = &session.phases;
        let segments = |s: f64| (s / SEGMENT_S).round().max(0.0) as u32;
        Schedule {
            baseline: segments(p.baseline_end_s).max(1),
            thresholds: session.segments.iter().map(|s| s.threshold).collect(),
            extinction: segments(session.end_s - p.contingency_end_s),
        }
    }
}

/// One session of `infant` under `schedule`, with `dead_s` of dead time after each movement,
/// the infant's random stream seeded by `seed`.
pub fn simulate(
    infant: &Infant,
    schedule: &Schedule,
    dead_s: f64,
    seed: u64,
    source: &str,
) -> Session {
    let engagement = EngagementModel::Learning.build(&infant.engagement);
    let mut sim = SimulatedInfant::new(
        infant.rate_per_s * SEGMENT_S,
        PeakSampler::new(infant.peaks),
        infant.peaks.floor(),
        engagement,
        seed,
    )
    .with_dead_time(dead_s)
    .with_log();
    for _ in 0..schedule.baseline {
        sim.segment_before_contingency();
    }
    let segments = schedule
        .thresholds
        .iter()
        .map(|&theta| {
            let record = sim.segment(theta);
            Segment {
                threshold: theta,
                hits: record.count_hits,
                successes: record.count_succ_hits,
            }
        })
        .collect();
    for _ in 0..schedule.extinction {
        sim.segment(f32::INFINITY);
    }
    let at = |segments: u32| f64::from(segments) * SEGMENT_S;
    let contingency_end = schedule.baseline + schedule.thresholds.len() as u32;
    Session {
        source: source.to_owned(),
        infant: String::new(),
        movements: sim.take_log(),
        phases: PhaseTimes {
            baseline_end_s: at(schedule.baseline),
            contingency_s: at(schedule.baseline),
            contingency_end_s: at(contingency_end),
        },
        end_s: at(contingency_end + schedule.extinction),
        segments,
        stepped: true,
        heard_after_s: 0.0,
        peaks: super::sessions::PeakReading::EXACT,
        dead_spread_s: 0.0,
    }
}
