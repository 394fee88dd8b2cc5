//! The session on one clock: seconds of session time from the baseline's start, the runs of
//! a resumed session laid end to end (a resumed run goes on where its checkpoint left off,
//! whatever its sensor clock says), with the phases, the pauses, the marks and the robot's
//! down time as intervals on it.

use super::record::{Event, Record, RowCounts, Run};

/// An interval of session time, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    /// Start, s.
    pub from_s: f64,
    /// End, s.
    pub to_s: f64,
}

impl Span {
    /// Its length, s.
    pub fn len_s(&self) -> f64 {
        (self.to_s - self.from_s).max(0.0)
    }
}

/// A run placed on the session's clock.
#[derive(Debug, Clone)]
struct Placed {
    start_us: u64,
    offset_s: f64,
    rows_before: RowCounts,
}

/// The session on one clock.
#[derive(Debug, Clone)]
pub struct Timeline {
    runs: Vec<Placed>,
    /// Each phase's stretches, in order: (phase name, span).
    pub phases: Vec<(String, Span)>,
    /// The experimenter's pauses.
    pub pauses: Vec<Span>,
    /// The experimenter's marks: (time, note).
    pub marks: Vec<(f64, String)>,
    /// Times the robot was down.
    pub robot_down: Vec<Span>,
    /// The end of what the record knows, s.
    pub end_s: f64,
}

/// Which of a record's row files a row is of.
#[derive(Debug, Clone, Copy)]
pub enum RowFile {
    /// `movements.csv`.
    Movements,
    /// `segments.csv`.
    Segments,
    /// `rewards.csv`.
    Rewards,
}

impl Timeline {
    /// The timeline of `record`.
    pub fn of(record: &Record) -> Timeline {
        let mut timeline = Timeline {
            runs: Vec::new(),
            phases: Vec::new(),
            pauses: Vec::new(),
            marks: Vec::new(),
            robot_down: Vec::new(),
            end_s: 0.0,
        };
        let mut offset_s = 0.0;
        for run in &record.runs {
            let start_us = run_start(run, record);
            let placed = Placed {
                start_us,
                offset_s,
                rows_before: run.rows_before,
            };
            let end_s = offset_s + seconds(run.end_us.saturating_sub(start_us));
            timeline.place_events(run, &placed, end_s);
            timeline.runs.push(placed);
            offset_s = end_s;
        }
        timeline.end_s = offset_s;
        timeline
    }

    /// The phases, pauses, marks and robot down times of one run.
    fn place_events(&mut self, run: &Run, placed: &Placed, end_s: f64) {
        let at = |e: &Event| placed.offset_s + seconds(e.sensor_us.saturating_sub(placed.start_us));
        let (mut phase, mut paused, mut down): (Option<(String, f64)>, Option<f64>, Option<f64>) =
            (None, None, None);
        for e in run.events.iter().filter(|e| e.sensor_us > 0) {
            let t = at(e);
            match e.event.as_str() {
                "phase" => {
                    if let Some((name, from_s)) = phase.take() {
                        self.push_phase(name, Span { from_s, to_s: t });
                    }
                    phase = e.phase.clone().filter(|p| p != "done").map(|p| (p, t));
                }
                "pause" => paused = paused.or(Some(t)),
                "resume" => close(&mut self.pauses, &mut paused, t),
                "robot_down" => down = down.or(Some(t)),
                "robot_ready" => close(&mut self.robot_down, &mut down, t),
                "mark" => self.marks.push((t, e.text.clone().unwrap_or_default())),
                _ => {}
            }
        }
        if let Some((name, from_s)) = phase {
            self.phases.push((
                name,
                Span {
                    from_s,
                    to_s: end_s,
                },
            ));
        }
        close(&mut self.pauses, &mut paused, end_s);
        close(&mut self.robot_down, &mut down, end_s);
    }

    /// Adds a phase's stretch; one that goes on with the last (the phase a resume went on
    /// with) extends it.
    fn push_phase(&mut self, name: String, span: Span) {
        match self.phases.last_mut() {
            Some((last, s)) if *last == name && (s.to_s - span.from_s).abs() < 1e-6 => {
                s.to_s = span.to_s;
            }
            _ => self.phases.push((name, span)),
        }
    }

    /// Session time of row `index` of `file`, whose sensor time is `t_us`.
    pub fn row_s(&self, file: RowFile, index: usize, t_us: u64) -> f64 {
        let before = |r: &RowCounts| match file {
            RowFile::Movements => r.movements,
            RowFile::Segments => r.segments,
            RowFile::Rewards => r.rewards,
        };
        let run = self
            .runs
            .iter()
            .rev()
            .find(|r| before(&r.rows_before) <= index)
            .or(self.runs.first());
        run.map_or(0.0, |r| {
            r.offset_s + seconds(t_us.saturating_sub(r.start_us))
        })
    }

    /// The stretches of `phase` that were not paused, in order.
    pub fn active(&self, phase: &str) -> Vec<Span> {
        let mut pieces = Vec::new();
        for (_, span) in self.phases.iter().filter(|(p, _)| p == phase) {
            let mut from_s = span.from_s;
            for pause in self
                .pauses
                .iter()
                .filter(|p| p.to_s > span.from_s && p.from_s < span.to_s)
            {
                if pause.from_s > from_s {
                    pieces.push(Span {
                        from_s,
                        to_s: pause.from_s,
                    });
                }
                from_s = from_s.max(pause.to_s);
            }
            if span.to_s > from_s {
                pieces.push(Span {
                    from_s,
                    to_s: span.to_s,
                });
            }
        }
        pieces
    }
}

/// Where a run's clock starts: its first phase event (the baseline's, or the phase a resume
/// went on with), else its first row.
fn run_start(run: &Run, record: &Record) -> u64 {
    let phase = run
        .events
        .iter()
        .find(|e| e.event == "phase" && e.sensor_us > 0);
    phase.map_or_else(
        || {
            let first = record.movements.get(run.rows_before.movements);
            first.map_or(run.end_us, |m| m.t_peak_us)
        },
        |e| e.sensor_us,
    )
}

/// Closes an open interval at `t`.
fn close(spans: &mut Vec<Span>, open: &mut Option<f64>, t: f64) {
    if let Some(from_s) = open.take() {
        spans.push(Span {
            from_s,
            to_s: t.max(from_s),
        });
    }
}

fn seconds(us: u64) -> f64 {
    us as f64 / 1e6
}

/// Offset of `t` into `pieces` laid end to end, s (the active time of a phase before `t`).
pub fn active_offset(pieces: &[Span], t: f64) -> Option<f64> {
    let mut before = 0.0;
    for p in pieces {
        if t >= p.from_s && t <= p.to_s {
            return Some(before + t - p.from_s);
        }
        before += p.len_s();
    }
    None
}
