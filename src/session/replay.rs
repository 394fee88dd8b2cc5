//! `contingency replay`: a recorded session (or a bare capture) through the same session core
//! at full speed, read through the `file:` transport.
//!
//! Given a session directory, config, profile, starting policy (`policy.csv`), seed, sensors
//! and rewarded leg come from its record, and the robot is stood in for by the live session's
//! robot timeline (`rewards.csv`: when each kick ended, in sensor time), so the replay makes
//! the live session's decisions and writes byte-identical `movements.csv` and
//! `segments.csv`. Given a bare capture, the options say what to use, and a simulated robot
//! takes the configured kick's duration.
//!
//! The capture is decoded as the driver decoded it live: bytes up to the access point's
//! acknowledgement of `start` belong to the handshake (the driver read no samples there), the
//! stream's decoder starts with the next read, and an identity frame in the stream (the
//! driver reopened a vanished device) starts a handshake again. A raw capture, which has no
//! reads to go by, streams from the acknowledgement on.

use super::config::{SessionConfig, micros};
use super::core::{KickEnd, KickOrder, RobotPort, SessionCore};
use super::record::{self, SessionRecord};
use super::{SessionInfo, Totals, adaptive_policy, load_profile, program, starting_table};
use crate::pipeline::ImuSample;
use crate::train_tool;
use contingency_drivers::capture::{Chunk, read_capture};
use contingency_drivers::transport::Address;
use contingency_protocol::imu::{Decoder, Event, Kind, ReplyCode, Repr};
use std::collections::{HashMap, VecDeque};
use std::path::{Path, PathBuf};

/// What `contingency replay` was asked for.
#[derive(Debug, Clone, Default)]
pub struct ReplayRequest {
    /// A session directory or a capture.
    pub source: PathBuf,
    /// Settings for a bare capture (a session's own are used for a session).
    pub config: Option<SessionConfig>,
    /// Profile for a bare capture.
    pub profile: Option<PathBuf>,
    /// Starting policy for a bare capture.
    pub policy: Option<PathBuf>,
    /// Seed for a bare capture.
    pub seed: Option<u64>,
    /// Where to write the replay's record.
    pub out: Option<PathBuf>,
}

/// How a replay went.
#[derive(Debug, Clone)]
pub struct ReplaySummary {
    /// The replay's record.
    pub dir: PathBuf,
    /// Counts.
    pub totals: Totals,
    /// Sensor time covered, s.
    pub sensor_s: f64,
    /// Wall time taken, s.
    pub wall_s: f64,
}

/// A kick's end as the live record has it.
#[derive(Debug, Clone)]
struct RecordedEnd {
    end_us: u64,
    result: String,
}

/// The robot of a replay: a recorded kick ends when it ended live; one the record does not
/// have takes `kick_us` from its trigger.
#[derive(Debug)]
struct ReplayRobot {
    recorded: HashMap<u32, RecordedEnd>,
    kick_us: u64,
    pending: VecDeque<(u64, KickEnd)>,
}

impl RobotPort for ReplayRobot {
    fn kick(&mut self, order: KickOrder) {
        let (end_us, result) = match self.recorded.get(&order.index) {
            Some(r) => (r.end_us, r.result.clone()),
            None => (order.trigger_us + self.kick_us, "simulated".to_owned()),
        };
        self.pending.push_back((
            end_us,
            KickEnd {
                index: order.index,
                wall: None,
                result,
            },
        ));
    }

    fn take_end(&mut self, before_us: u64) -> Option<KickEnd> {
        if self
            .pending
            .front()
            .is_some_and(|(end, _)| *end < before_us)
        {
            return self.pending.pop_front().map(|(_, e)| e);
        }
        None
    }
}

/// Reads `rewards.csv` of a session: kick index → its end.
fn robot_timeline(path: &Path) -> Result<HashMap<u32, RecordedEnd>, String> {
    #[derive(serde::Deserialize)]
    struct Row {
        kick: u32,
        end_us: u64,
        result: String,
    }
    let mut reader =
        csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = HashMap::new();
    for (i, row) in reader.deserialize::<Row>().enumerate() {
        let row = row.map_err(|e| format!("{}:{}: {e}", path.display(), i + 2))?;
        out.insert(
            row.kick,
            RecordedEnd {
                end_us: row.end_us,
                result: row.result,
            },
        );
    }
    Ok(out)
}

/// The samples the driver handed on live, from the capture's chunks.
pub fn capture_samples(chunks: &[Chunk], mut on_sample: impl FnMut(ImuSample)) {
    let mut handshake = true;
    let mut decoder = Decoder::new();
    for chunk in chunks {
        // A raw capture is one chunk with no reads to go by: its samples follow the ack.
        let raw = chunk.arrival.is_none();
        let mut started = false;
        let mut reopened = false;
        decoder.feed(&chunk.bytes, |event| {
            let Event::Frame { repr, .. } = event else {
                return;
            };
            match repr {
                Repr::Reply(r)
                    if handshake && r.command == Kind::Start && r.code == ReplyCode::Ack =>
                {
                    started = true;
                }
                Repr::Identity(_) if !handshake => reopened = true,
                Repr::Sample(s) if (!handshake || raw && started) && !reopened => {
                    on_sample(ImuSample::from(&s));
                }
                _ => {}
            }
        });
        if started {
            handshake = false;
            decoder = Decoder::new();
        } else if reopened {
            handshake = true;
            decoder = Decoder::new();
        }
    }
}

/// Replays a session or capture.
pub fn replay(request: &ReplayRequest) -> Result<ReplaySummary, String> {
    let started = std::time::Instant::now();
    let source = &request.source;
    let from_session = source.is_dir();
    let (info, capture, recorded) = if from_session {
        let info = SessionInfo::load(source)?;
        let recorded = robot_timeline(&source.join("rewards.csv"))?;
        (Some(info), source.join("imu.pcapng"), recorded)
    } else {
        (None, source.clone(), HashMap::new())
    };
    // Through the file: transport, as any address.
    let address: Address = format!("file:{}", capture.display())
        .parse()
        .map_err(|e| format!("{e}"))?;
    let Address::File(path) = &address else {
        return Err(format!("{address} is not a file"));
    };
    let chunks = read_capture(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut samples = Vec::new();
    capture_samples(&chunks, |s| samples.push(s));
    if samples.is_empty() {
        return Err(format!(
            "{} holds no sample frame after a handshake",
            path.display()
        ));
    }

    let (config, profile, table, policy_source, seed) = match &info {
        Some(info) => {
            let policy = source.join("policy.csv");
            let table = train_tool::read_qtable(&policy).map_err(|e| e.to_string())?;
            (
                info.config.clone(),
                info.profile.clone(),
                table,
                policy.display().to_string(),
                info.seed,
            )
        }
        None => {
            let config = request.config.clone().unwrap_or_default();
            let profile = load_profile(request.profile.as_deref())?;
            let seed = request.seed.unwrap_or(1);
            let (table, source) = starting_table(&profile, request.policy.as_deref(), seed)?;
            (config, profile, table, source, seed)
        }
    };
    let (sensors, target, rate_hz) = match &info {
        Some(i) => (i.sensors.clone(), i.target_sensor, i.rate_hz),
        None => {
            // The sensors in the order they first stream.
            let mut sensors: Vec<u16> = Vec::new();
            for s in &samples {
                if !sensors.contains(&s.sensor_id) {
                    sensors.push(s.sensor_id);
                }
            }
            let target = match config.detector.target_sensor {
                0 => sensors[0],
                id => id,
            };
            (sensors, target, 128.0)
        }
    };

    let dir = request
        .out
        .clone()
        .unwrap_or_else(|| super::live::default_dir(&format!("{}-replay", profile.infant)));
    record::create_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        record::write_file(&p, text).map_err(|e| format!("{}: {e}", p.display()))
    };
    write(
        "policy.csv",
        &train_tool::qtable_csv(&train_tool::report(&table, &profile.thresholds.values)),
    )?;
    let record = SessionRecord::create(&dir, profile.thresholds.values)
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    let policy = adaptive_policy(&profile, table, &config, seed);
    let mut core = SessionCore::new(
        config.clone(),
        &sensors,
        target,
        rate_hz,
        profile.gamma(),
        policy,
        record,
    );
    let mut robot = ReplayRobot {
        recorded,
        kick_us: micros(f64::from(config.robot.kick.duration_s())),
        pending: VecDeque::new(),
    };
    for s in &samples {
        core.on_sample(s, &mut robot);
    }
    while core.kick_in_flight() {
        match robot.take_end(u64::MAX) {
            Some(end) => core.take_late_end(&end),
            None => break,
        }
    }
    core.finish()
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    let status = core.status();
    let totals = Totals {
        samples: samples.len() as u64,
        movements: status.movements,
        kicks: core.kicks_ordered(),
        ..Totals::default()
    };
    let info = SessionInfo {
        program: program(),
        infant: profile.infant.clone(),
        seed,
        speed: 0.0,
        started_unix_us: record::unix_us(),
        ended: format!("replayed ({})", core.phase().name()),
        imu: address.to_string(),
        robot: if from_session {
            format!(
                "the robot timeline of {}",
                source.join("rewards.csv").display()
            )
        } else {
            format!("simulated ({} s kicks)", config.robot.kick.duration_s())
        },
        simulated: info.as_ref().is_none_or(|i| i.simulated),
        sensors,
        target_sensor: target,
        rate_hz,
        policy: policy_source,
        totals: totals.clone(),
        config,
        profile,
    };
    write("session.toml", &info.to_toml())?;
    Ok(ReplaySummary {
        dir,
        totals,
        sensor_s: status.elapsed_s,
        wall_s: started.elapsed().as_secs_f64(),
    })
}
