//! The summary table at the end of a run or replay, with the per-segment rows the session
//! wrote.

use crate::session::setup::SessionSummary;
use contingency_model::LEVEL_NAMES;
use std::io::{self, Write};

/// Writes the summary of `s`.
pub fn write_summary(out: &mut impl Write, s: &SessionSummary) -> io::Result<()> {
    let t = &s.totals;
    match &s.reason {
        Some(why) => writeln!(out, "session {}: {} ({why})", s.dir.display(), s.ended)?,
        None => writeln!(out, "session {}: {}", s.dir.display(), s.ended)?,
    }
    writeln!(
        out,
        "  {:.1} s of sensor time in {:.1} s ({:.0}× real time); {} samples, {} movements, {} kicks",
        s.sensor_s,
        s.wall_s,
        s.sensor_s / s.wall_s.max(1e-9),
        t.samples,
        t.movements,
        t.kicks
    )?;
    writeln!(
        out,
        "  IMU: {} corrupt frames, {} missing records ({} gaps bridged, {} closing a movement), {} reconnects; {} samples dropped by the ring",
        t.corrupt, t.gaps, t.gaps_bridged, t.gaps_closing, t.reconnects, t.ring_dropped
    )?;
    for problem in &s.quality.problems {
        writeln!(out, "  DATA UNRELIABLE: {problem}")?;
    }
    writeln!(
        out,
        "  {:>3} {:>8} {:>6} {:>5} {:>5} {:>8} {:>8} {:>6}",
        "seg", "level", "θ", "hits", "succ", "avg", "reward", "next"
    )?;
    let name = |level: usize| LEVEL_NAMES.get(level).copied().unwrap_or("-");
    for row in &s.segments {
        writeln!(
            out,
            "  {:>3} {:>8} {:>6.2} {:>5} {:>5} {:>8.2} {:>8.2} {:>6}",
            row.segment,
            name(row.level),
            row.threshold,
            row.count_hits,
            row.count_succ_hits,
            row.avg_succ_acc,
            row.reward,
            row.action.map_or("", |a| a.name())
        )?;
    }
    writeln!(out, "record: {}", s.dir.display())?;
    writeln!(out, "digest: {} (SHA-256 of its tag manifest)", s.digest)?;
    out.flush()
}
