//! One session as inference sees it: the rewarded leg's movements in time, with what each
//! was to the infant, and the phases and segments around them; read from a record, or lived
//! by the simulated infant.

use crate::pipeline::Outcome as GateOutcome;
use crate::report::record::{Record, RecordReadError};
use crate::session::info::Ended;
use crate::session::phases::Phase;
use crate::session::rows::KickKind;
use contingency_model::infant::Movement;
use std::path::{Path, PathBuf};

/// A session's data.
#[derive(Debug, Clone, PartialEq)]
pub struct Session {
    /// Where it came from: the record's directory, or a simulation's name.
    pub source: String,
    /// The infant's id.
    pub infant: String,
    /// The rewarded leg's movements, in time order; time from the baseline's start.
    pub movements: Vec<Movement>,
    /// Where the baseline ends and the contingency starts and ends, s (the demonstration, if
    /// any, lies between the first two).
    pub phases: PhaseTimes,
    /// The observation's end, s.
    pub end_s: f64,
    /// Each contingency segment, in order.
    pub segments: Vec<Segment>,
    /// Whether the rate's changes were followed in the segment-level simulated infant's
    /// steps ([`contingency_model::infant::SimulatedInfant`]: held a second at a time,
    /// restarted at each 40 s segment) rather than continuously (a recorded infant, the
    /// hardware simulator's).
    pub stepped: bool,
    /// How long after a movement's peak the infant hears its outcome, s.
    pub heard_after_s: f64,
    /// How the movements' peaks were measured.
    pub peaks: PeakReading,
    /// How much longer than the shortest the leg's dead time after a movement can be, s: the
    /// dead time is the shortest gap plus a triangular share of this
    /// ([`RECORD_DEAD_SPREAD_S`] for a record, 0 for the segment-level simulated infant).
    pub dead_spread_s: f64,
}

/// The spread of a record's dead time, s: the hardware simulator's kicks last 0.23 to 0.33 s
/// with their peak halfway, so from a peak to the next kick's peak the leg is busy for the
/// rest of one kick, its 0.15 s rest, and the first half of the next: 0.38 to 0.48 s.
pub const RECORD_DEAD_SPREAD_S: f64 = 0.1;

/// What measuring a peak does to it: the likelihood's peak density is that of the peaks as
/// measured, not of the kicks as made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakReading {
    /// How far a detected peak lies above the kick's own, on average, m/s²: the detector
    /// takes the largest sample near the kick's top, and so the upper tail of the sensor's
    /// noise there.
    pub offset_mps2: f64,
    /// A peak less than this above the floor is taken only as "below it", m/s²: so close to
    /// the floor the noise is as large as the excess, and the peak distribution's steep part
    /// there would be read from noise.
    pub censor_mps2: f64,
    /// A peak measured at or above this is taken only as "at least this", m/s²: where the
    /// sensor's range or the kick's own limit cuts the peaks off.
    pub ceiling_mps2: f64,
}

impl PeakReading {
    /// Peaks as the simulated infant makes them: exact.
    pub const EXACT: PeakReading = PeakReading {
        offset_mps2: 0.0,
        censor_mps2: 0.0,
        ceiling_mps2: f64::INFINITY,
    };

    /// Peaks as a record's detector found them. The offset is the hardware simulator's,
    /// measured (docs/inference.md, "Detected peaks"): its white noise of 0.05 m/s² a
    /// sample at 128 Hz puts the largest sample near a kick's top 0.02–0.045 m/s² above it;
    /// at 0.3 m/s² above the floor that offset is a tenth of the excess. The ceiling is the
    /// hardware simulator's largest kick, 140 m/s², a little under what a ±16 g
    /// accelerometer along gravity reads (147 m/s² above gravity).
    pub const RECORD: PeakReading = PeakReading {
        offset_mps2: 0.035,
        censor_mps2: 1.0,
        ceiling_mps2: 139.5,
    };
}

/// A reward kick belongs to the rewarded movement whose peak follows its trigger within
/// this, µs (the gate fires as the signal crosses θ, before the peak).
const FAILED_KICK_MATCH_US: u64 = 1_000_000;

/// The triggers of the reward kicks that did not reach the infant as rewards: those the
/// robot did not carry out, and those it started later than `window_us` after the trigger.
/// A kick's start is its end less the kick's length (`config.robot.kick`): a robot slow to
/// answer (a loaded link, a simulator behind its time) shows as kicks ending late.
fn unanswered(record: &Record, window_us: u64) -> Vec<u64> {
    let length = kick_length_us(record);
    record
        .rewards
        .iter()
        .filter(|r| r.kind == KickKind::Reward)
        .filter(|r| {
            let start = r.end_us.saturating_sub(length);
            !r.result.is_ok() || start.saturating_sub(r.trigger_us) > window_us
        })
        .map(|r| r.trigger_us)
        .collect()
}

/// The robot's kick as the record's config sets it, µs: a kick's start is its end less this.
fn kick_length_us(record: &Record) -> u64 {
    crate::session::config::micros(f64::from(record.info.config.robot.kick.duration_s()))
}

/// How long before its peak a movement began, µs: half the hardware simulator's kick (0.23
/// to 0.33 s long, its peak halfway). A record holds the peak's time only.
const ONSET_BEFORE_PEAK_US: u64 = 140_000;

/// When the robot started each demonstration kick it carried out (its end less the kick's
/// length), sensor µs.
fn demonstrated(record: &Record) -> Vec<u64> {
    let length = kick_length_us(record);
    record
        .rewards
        .iter()
        .filter(|r| r.kind == KickKind::Demonstration && r.result.is_ok())
        .map(|r| r.end_us.saturating_sub(length))
        .collect()
}

/// Whether a demonstration kick answered the movement peaking at `peak_us` to the infant:
/// it started after the movement's onset, before the next movement's (peaking at
/// `next_us`), and within `heard_us` of the peak, as any motion of the robot rewards the
/// last kick begun before it.
fn shown_to(shown: &[u64], peak_us: u64, next_us: u64, heard_us: u64) -> bool {
    let onset = |t: u64| t.saturating_sub(ONSET_BEFORE_PEAK_US);
    shown
        .iter()
        .any(|&s| s >= onset(peak_us) && s < onset(next_us) && s <= peak_us + heard_us)
}

/// How long after its peak a recorded movement's outcome reaches the infant, s: the reward
/// window of the hardware simulator's infant (a robot motion starting within a second of the
/// peak is the kick's reward, and either outcome is settled when that second ends). For a
/// real infant this is a modelling choice; `infer --heard-after-s` sets another.
pub const RECORD_HEARD_AFTER_S: f64 = 1.0;

/// Phase boundaries, s from the baseline's start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseTimes {
    /// The baseline's end.
    pub baseline_end_s: f64,
    /// The contingency's start.
    pub contingency_s: f64,
    /// The contingency's end (the extinction's start, or the observation's end).
    pub contingency_end_s: f64,
}

/// One contingency segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Its θ, m/s².
    pub threshold: f32,
    /// Movements.
    pub hits: u32,
    /// Movements beating θ.
    pub successes: u32,
}

/// Why a record cannot be inferred from.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// It could not be read.
    #[error(transparent)]
    Read(#[from] RecordReadError),
    /// It never reached the contingency: nothing in it answers to reward.
    #[error(
        "{0}: the record has no contingency phase, so nothing in it tells how the infant answers reward"
    )]
    NoContingency(PathBuf),
    /// It was resumed: between its runs the infant moved unrecorded.
    #[error(
        "{0}: the record was resumed; between its runs the infant moved unrecorded, so its state when the record goes on is unknown"
    )]
    Resumed(PathBuf),
    /// It is still being recorded.
    #[error("{0}: the session is still running")]
    Running(PathBuf),
    /// A record given twice (by its start and infant, whatever its path).
    #[error(
        "{second} is the record {first} is (infant {infant}, started at the same µs): each \
         session counts once"
    )]
    Twice {
        /// The first path it was given at.
        first: PathBuf,
        /// The second.
        second: PathBuf,
        /// Its infant.
        infant: String,
    },
    /// It holds another infant than the first record.
    #[error("{dir}: the record is of infant {found}, not {expected} as the first one")]
    OtherInfant {
        /// The record.
        dir: PathBuf,
        /// Its infant.
        found: String,
        /// The first record's.
        expected: String,
    },
}

impl Session {
    /// The session `record` holds. A completed or interrupted record counts for the time
    /// it covers (the likelihood is that of what was observed, whenever it stopped); a
    /// running, resumed or contingency-less one is refused. A movement counts as rewarded
    /// when the gate fired for it and the robot carried the kick out in time
    /// (`heard_after_s` after the trigger: the infant hears outcomes then, and a later kick
    /// is no answer to it; [`RECORD_HEARD_AFTER_S`] by default).
    pub fn from_record(record: &Record, heard_after_s: f64) -> Result<Session, SessionError> {
        let dir: &Path = &record.dir;
        let info = &record.info;
        if info.ended == Ended::Running {
            return Err(SessionError::Running(dir.to_owned()));
        }
        if info.resumes > 0 {
            return Err(SessionError::Resumed(dir.to_owned()));
        }
        let phase_at = |name: &str| phase_start(record, name);
        let (Some(start), Some(contingency)) = (phase_at("baseline"), phase_at("contingency"))
        else {
            return Err(SessionError::NoContingency(dir.to_owned()));
        };
        // A contingency phase with no segment (a protocol of none) told the infant nothing.
        if record.segments.is_empty() {
            return Err(SessionError::NoContingency(dir.to_owned()));
        }
        let seconds = |us: u64| us.saturating_sub(start) as f64 * 1e-6;
        let last = record.runs.last().map_or(start, |r| r.end_us);
        let extinction = phase_at("extinction");
        let planned_end =
            extinction.map(|e| e + crate::session::config::micros(info.config.phases.extinction_s));
        let end_us = match (info.ended, planned_end) {
            (Ended::Completed, Some(planned)) => last.max(planned),
            _ => last,
        };
        let late = unanswered(record, crate::session::config::micros(heard_after_s));
        let answered = |t_peak: u64| {
            !late
                .iter()
                .any(|&trigger| trigger <= t_peak && t_peak - trigger <= FAILED_KICK_MATCH_US)
        };
        let leg: Vec<_> = record
            .movements
            .iter()
            .filter(|m| m.sensor == info.target_sensor && m.t_peak_us >= start)
            .collect();
        let shown = demonstrated(record);
        let heard_us = crate::session::config::micros(heard_after_s);
        let movements = leg
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let next = leg.get(i + 1).map_or(u64::MAX, |n| n.t_peak_us);
                let rewarded = match m.phase {
                    Phase::Demonstration => shown_to(&shown, m.t_peak_us, next, heard_us),
                    _ => m.outcome == GateOutcome::Rewarded && answered(m.t_peak_us),
                };
                Movement {
                    t_s: seconds(m.t_peak_us),
                    peak: f64::from(m.peak_mps2),
                    told: m.phase != Phase::Baseline,
                    rewarded,
                }
            })
            .collect();
        let demonstration = phase_at("demonstration").unwrap_or(contingency);
        Ok(Session {
            source: dir.display().to_string(),
            infant: info.infant.clone(),
            movements,
            phases: PhaseTimes {
                baseline_end_s: seconds(demonstration),
                contingency_s: seconds(contingency),
                contingency_end_s: seconds(extinction.unwrap_or(end_us)),
            },
            end_s: seconds(end_us),
            segments: record
                .segments
                .iter()
                .map(|s| Segment {
                    threshold: s.threshold,
                    hits: s.count_hits,
                    successes: s.count_succ_hits,
                })
                .collect(),
            stepped: false,
            heard_after_s,
            peaks: PeakReading::RECORD,
            dead_spread_s: RECORD_DEAD_SPREAD_S,
        })
    }

    /// The records in `dirs`, all of one infant and each once ([`Session::from_record`]).
    pub fn from_records(
        dirs: &[PathBuf],
        heard_after_s: f64,
    ) -> Result<Vec<Session>, SessionError> {
        let mut sessions: Vec<Session> = Vec::new();
        let mut started: Vec<(u64, &PathBuf)> = Vec::new();
        for dir in dirs {
            let record = Record::load(dir)?;
            let session = Session::from_record(&record, heard_after_s)?;
            if let Some(first) = sessions.first()
                && first.infant != session.infant
            {
                return Err(SessionError::OtherInfant {
                    dir: dir.clone(),
                    found: session.infant,
                    expected: first.infant.clone(),
                });
            }
            // One infant's records are one record when they began at the same µs.
            let at = record.info.started_unix_us;
            if let Some((_, first)) = started.iter().find(|(s, _)| *s == at) {
                return Err(SessionError::Twice {
                    first: (*first).clone(),
                    second: dir.clone(),
                    infant: session.infant,
                });
            }
            started.push((at, dir));
            sessions.push(session);
        }
        Ok(sessions)
    }

    /// The shortest time between two of the leg's movements, s: the dead time after each
    /// movement the data show (a leg's kick and rest, the detector's pause), at most 1 s.
    pub fn shortest_gap_s(&self) -> f64 {
        self.movements
            .windows(2)
            .map(|w| w[1].t_s - w[0].t_s)
            .fold(f64::INFINITY, f64::min)
            .clamp(0.0, 1.0)
    }
}

/// Sensor time the record's phase `name` started, µs.
fn phase_start(record: &Record, name: &str) -> Option<u64> {
    record
        .runs
        .iter()
        .flat_map(|r| &r.events)
        .find(|e| e.event == "phase" && e.phase.as_deref() == Some(name))
        .map(|e| e.sensor_us)
}

/// The dead time of `sessions` together: their shortest gap.
pub fn dead_time_s(sessions: &[Session]) -> f64 {
    sessions
        .iter()
        .map(Session::shortest_gap_s)
        .fold(1.0, f64::min)
}
