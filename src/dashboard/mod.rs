//! The experimenter's live dashboard: a page in the browser that shows the rewarded leg's
//! signal against θ, the movements and kicks, the phase, the levels, the agent's table, the
//! sensors and the robot, with the session's controls.
//!
//! An axum server on a tokio runtime of its own thread ([`server`]), fed by the session
//! through a wait-free ring ([`feed`]); it never waits on the session, and the session never
//! waits on it.

pub mod feed;
pub mod server;
