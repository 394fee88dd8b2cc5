//! The robot kept connected through a session: when the link drops, the call in flight fails
//! with a clear error, and the link is set up again — connect, authenticate, resolve ALMotion,
//! read the limits, check the kick — with back-off, without restarting the program.

use crate::nao::{
    ArmedKick, ConnectError, KickTiming, KickTrajectory, Nao, NaoError, ReadyNao, Security,
    Timeouts,
};
use crate::qi::connection::CallError;
use std::time::{Duration, Instant};

/// First wait after a failed attempt.
pub const FIRST_BACKOFF: Duration = Duration::from_millis(100);
/// Longest wait between attempts: a robot that comes back is reached within this.
pub const MAX_BACKOFF: Duration = Duration::from_millis(500);

/// A robot link that reconnects by itself.
#[derive(Debug)]
pub struct RobotLink {
    address: String,
    kick: KickTrajectory,
    timeouts: Timeouts,
    security: Security,
    ready: Option<ReadyNao>,
    backoff: Duration,
    next_attempt: Instant,
    last_error: Option<NaoError>,
}

impl RobotLink {
    /// A link to `address` (`tcp://HOST:PORT`) for `kick`; nothing is connected until the
    /// first [`RobotLink::ensure`] or [`RobotLink::wait_ready`].
    pub fn new(address: &str, kick: KickTrajectory, timeouts: Timeouts) -> RobotLink {
        RobotLink {
            address: address.to_owned(),
            kick,
            timeouts,
            security: Security::default(),
            ready: None,
            backoff: FIRST_BACKOFF,
            next_attempt: Instant::now(),
            last_error: None,
        }
    }

    /// The link secured as `security` says (`tcps://` trust, credentials over plain TCP).
    pub fn secured(mut self, security: Security) -> RobotLink {
        self.security = security;
        self
    }

    /// The prepared robot, connecting first if the link is down and an attempt is due.
    pub fn ensure(&mut self) -> Result<&ReadyNao, NaoError> {
        if self.ready.is_none() {
            if Instant::now() < self.next_attempt {
                return Err(self.last_error.clone().unwrap_or_else(|| self.not_yet()));
            }
            match Nao::connect_secured(&self.address, self.timeouts, &self.security)
                .and_then(|n| n.prepare(self.kick.clone()))
            {
                Ok(ready) => {
                    self.ready = Some(ready);
                    self.backoff = FIRST_BACKOFF;
                    self.last_error = None;
                }
                Err(e) => {
                    // A kick outside the robot's limits (and the like) will not fix itself.
                    if e.is_permanent() {
                        return Err(e);
                    }
                    self.next_attempt = Instant::now() + self.backoff;
                    self.backoff = (self.backoff * 2).min(MAX_BACKOFF);
                    self.last_error = Some(e.clone());
                    return Err(e);
                }
            }
        }
        self.ready.as_ref().ok_or_else(|| self.not_yet())
    }

    fn not_yet(&self) -> NaoError {
        NaoError::Connect {
            endpoint: self.address.clone(),
            reason: ConnectError::NotYet,
        }
    }

    /// Tries until the robot is prepared or `timeout` passes.
    pub fn wait_ready(&mut self, timeout: Duration) -> Result<&ReadyNao, NaoError> {
        self.wait_ready_unless(timeout, || false)
    }

    /// Tries until the robot is prepared, `timeout` passes or `give_up()` says so (checked
    /// at least every 20 ms). A permanent error ([`NaoError::is_permanent`]: a kick the
    /// robot's limits forbid, an address that is none) ends the wait at once.
    pub fn wait_ready_unless(
        &mut self,
        timeout: Duration,
        give_up: impl Fn() -> bool,
    ) -> Result<&ReadyNao, NaoError> {
        let deadline = Instant::now() + timeout;
        loop {
            match self.ensure() {
                Ok(_) => break,
                Err(e) if e.is_permanent() || Instant::now() >= deadline || give_up() => {
                    return Err(e);
                }
                Err(_) => {
                    let wake = self
                        .next_attempt
                        .min(deadline)
                        .min(Instant::now() + Duration::from_millis(20));
                    std::thread::sleep(wake.saturating_duration_since(Instant::now()));
                }
            }
        }
        self.ensure()
    }

    /// Fails if the prepared robot's link has ended since (the robot powered off, its cable
    /// pulled, the simulator gone), without sending anything; it is set up again by the next
    /// `ensure`. Between kicks this is how a robot that went away is noticed.
    pub fn check(&mut self) -> Result<(), NaoError> {
        let Some(e) = self.ready.as_ref().and_then(ReadyNao::link_ended) else {
            return Ok(());
        };
        self.ready = None;
        self.next_attempt = Instant::now();
        self.last_error = Some(e.clone());
        Err(e)
    }

    /// Whether the robot is connected and prepared now.
    pub fn is_ready(&self) -> bool {
        self.ready.is_some()
    }

    /// One reward kick. A lost link fails this kick (the error names the call and the robot)
    /// and is set up again by the next call to `ensure`, `wait_ready` or `reward_kick`.
    pub fn reward_kick(&mut self) -> Result<KickTiming, NaoError> {
        let result = self.ensure()?.reward_kick();
        self.kick_ended(&result);
        result
    }

    /// A kick armed on the prepared robot (see [`ReadyNao::arm_kick`]); its end is told back
    /// with [`RobotLink::kick_ended`].
    pub fn arm_kick(&mut self) -> Result<ArmedKick, NaoError> {
        let armed = self.ensure()?.arm_kick();
        if let Err(e) = &armed {
            self.kick_ended(&Err(e.clone()));
        }
        armed
    }

    /// How a kick ended: a lost link is set up again by the next call.
    pub fn kick_ended(&mut self, result: &Result<KickTiming, NaoError>) {
        if let Err(NaoError::Call(CallError::Disconnected { .. })) = result {
            self.ready = None;
            self.next_attempt = Instant::now();
        }
    }

    /// Rests the robot if it is connected; the link stays down afterwards.
    pub fn rest(&mut self) -> Result<(), NaoError> {
        match self.ready.take() {
            Some(ready) => ready.rest(),
            None => Ok(()),
        }
    }
}
