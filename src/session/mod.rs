//! A study session: `contingency run` (live, on hardware or the built-in simulator) and
//! `contingency replay` (a recorded session or capture, at full speed), one setup and one
//! core for both.
//!
//! - [`config`]: the protocol's settings (TOML).
//! - [`setup`]: what a session needs before its first sample ([`setup::SessionPlan`]), and
//!   beginning and closing it; the same for live and replay.
//! - [`core`]: the processing thread's session: [`phases`] (the phase clock), [`kicks`] (the
//!   robot's kicks in flight), the pipeline and the agent, the record's rows.
//! - [`control`]: the experimenter's commands (pause, resume, mark, rest, end).
//! - [`record`], [`rows`], [`info`]: the session directory, its CSV rows, `session.toml`;
//!   [`checkpoint`]: where a session stood at its last sync, what `run --resume` goes on
//!   from; [`syncer`]: the record's trips to the disk, off the processing thread.
//! - [`live`]: the threads of a live session: IMU reader, processing, robot, status.
//! - [`replay`]: the same core over a capture, with the recorded robot timeline.

pub mod checkpoint;
pub mod config;
pub mod control;
pub mod core;
pub mod dir_lock;
pub mod events;
pub mod info;
pub mod kicks;
pub mod live;
pub mod manifest;
pub mod phases;
pub mod record;
pub mod record_error;
pub mod replay;
pub mod rows;
pub mod setup;
pub mod steering;
pub mod streams;
pub mod syncer;
pub mod verify;
