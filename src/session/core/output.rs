//! What the core writes and tells: the record's rows and events, the first write error, the
//! counters the status shows, and the session's observers.

use crate::session::checkpoint::GapCounts;
use crate::session::events::{Observers, SessionEvent};
use crate::session::record::SessionRecord;
use crate::session::record_error::RecordError;
use crate::session::rows::SegmentRow;

/// Writes rows and events, keeping the first error (the session should then end: its record
/// is incomplete), tells the observers, and counts what the status shows.
#[derive(Debug)]
pub(super) struct Output {
    pub(super) record: SessionRecord,
    pub(super) error: Option<RecordError>,
    /// The segments' rows as written (for the summary: a few dozen).
    pub(super) segments: Vec<SegmentRow>,
    pub(super) gaps: GapCounts,
    pub(super) movements: u64,
    pub(super) last_peak: Option<f32>,
    /// Who is told of each decision (the dashboard, the LSL markers).
    pub(super) observers: Observers,
    /// Sensor time of the last status emitted, µs.
    pub(super) status_at_us: u64,
}

impl Output {
    /// An output writing into `record`, observed by no one yet.
    pub(super) fn new(record: SessionRecord) -> Output {
        Output {
            record,
            error: None,
            segments: Vec::new(),
            gaps: GapCounts::default(),
            movements: 0,
            last_peak: None,
            observers: Observers::none(),
            status_at_us: 0,
        }
    }

    /// Hands the event `make` builds to the observers, if any.
    pub(super) fn emit(&mut self, make: impl FnOnce() -> SessionEvent) {
        self.observers.emit(make);
    }

    pub(super) fn keep(&mut self, written: Result<(), RecordError>) {
        if let Err(e) = written {
            self.error.get_or_insert(e);
        }
    }

    /// Records an event of `events.jsonl` and tells the observers.
    pub(super) fn event(&mut self, at_us: u64, name: &str, detail: serde_json::Value) {
        self.emit(|| SessionEvent::Logged {
            at_us,
            name: name.to_owned(),
            detail: detail.clone(),
        });
        let written = self.record.event(at_us, name, detail);
        self.keep(written);
    }
}
