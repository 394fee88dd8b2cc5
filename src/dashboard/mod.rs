//! The experimenter's live dashboard: a page in the browser that shows the rewarded leg's
//! signal against θ, the movements and kicks, the phase, the levels, the agent's table, the
//! sensors and the robot, with the session's controls.
//!
//! An axum server on a tokio runtime of its own thread ([`server`]), fed by the session
//! through a wait-free ring ([`feed`]), one of the session's observers, and commanding it
//! through the session's [`Steering`] handle; it never waits on the session, and the
//! session never waits on it.

pub mod feed;
pub mod server;

use crate::session::steering::Steering;
use feed::Tap;
use server::{Dashboard, DashboardError};
use std::io::Write;

/// Where the dashboard listens.
#[derive(Debug, Clone)]
pub struct DashboardAt {
    /// The address (port 0: any free one).
    pub addr: std::net::SocketAddr,
    /// A non-loopback address is allowed.
    pub allow_remote: bool,
}

/// Opens the dashboard at `at`, commanding the session through `steering` (`None`: a
/// replay, which takes no commands), and prints its address (with the token) on standard
/// output: the one line the experimenter needs to open it. The [`Tap`] is the observer to
/// hand the session.
pub fn open(
    at: &DashboardAt,
    steering: Option<Steering>,
) -> Result<(Dashboard, Tap), DashboardError> {
    if !at.addr.ip().is_loopback() && at.allow_remote {
        eprintln!(
            "warning: the dashboard listens on {}: anyone on the network who has its address with the token sees the session",
            at.addr
        );
    }
    let (tap, feed) = feed::feed(1 << 13);
    let dashboard = server::start(at.addr, at.allow_remote, feed, steering)?;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "dashboard: {}", dashboard.url);
    let _ = out.flush();
    Ok((dashboard, tap))
}
