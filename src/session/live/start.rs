//! How a live session begins: a new one from its plan, or one that goes on from its record.

use crate::session::record::FIRST_CAPTURE;
use crate::session::setup::{Devices, Session, SessionPlan, SetupError, Unfinished};
use crate::session::streams::Streams;
use std::path::Path;

/// A new session, or one that goes on.
pub(super) enum Start {
    New(Box<SessionPlan>),
    Resume(Box<Unfinished>),
}

impl Start {
    pub(super) fn plan(&self) -> &SessionPlan {
        match self {
            Start::New(plan) => plan,
            Start::Resume(unfinished) => &unfinished.plan,
        }
    }

    /// The capture this run records, in the session directory.
    pub(super) fn capture(&self) -> String {
        match self {
            Start::New(_) => FIRST_CAPTURE.to_owned(),
            Start::Resume(unfinished) => unfinished.next_capture(),
        }
    }

    /// The sensors processed: those streaming now, or those a resumed session recorded.
    pub(super) fn streams(&self, sensors: Vec<u16>, rate_hz: f32) -> Result<Streams, SetupError> {
        match self {
            Start::New(plan) => {
                Streams::choose(sensors, plan.config.detector.target_sensor, rate_hz)
                    .map_err(SetupError::from)
            }
            Start::Resume(unfinished) => {
                let streams = unfinished.streams();
                Streams::choose(sensors, streams.target, rate_hz)?;
                Ok(streams)
            }
        }
    }

    pub(super) fn begin(
        self,
        dir: &Path,
        streams: Streams,
        devices: Devices,
    ) -> Result<Session, SetupError> {
        match self {
            Start::New(plan) => plan.begin(dir, streams, devices),
            Start::Resume(unfinished) => unfinished.resume(dir),
        }
    }
}
