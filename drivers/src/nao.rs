//! The NAO robot as the study uses it: wake up, stiffen the right leg, read its joint limits,
//! reward kicks, rest.
//!
//! Motion is possible only on a [`ReadyNao`], which [`Nao::prepare`] returns after it has read
//! the limits of every joint the kick moves and checked the kick against them (positions and
//! speeds), so a kick outside the limits is refused before any motion byte is sent.

use crate::qi::connection::{CallError, Connection, SendProgress, Target};
use crate::qi::session::{self, Credentials, Service, SessionError};
use crate::tls::{
    self,
    client::{TlsError, Trust},
    fingerprint::Fingerprint,
    known_robots,
};
use crate::transport::{Address, AddressError};
use contingency_protocol::qi::{Type, Value};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// One joint's path in a kick: angles (rad) reached at times (s from the kick's start).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointPath {
    /// NAOqi joint name, e.g. `RKneePitch`.
    pub joint: String,
    /// Angles, rad.
    pub angles: Vec<f32>,
    /// Times, s, increasing.
    pub times: Vec<f32>,
}

/// The reward kick: one knee-flexion kick of the right leg by default. In a configuration
/// file (TOML): `[[kick.joints]]` tables with `joint`, `angles` and `times`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KickTrajectory {
    /// The joints it moves.
    pub joints: Vec<JointPath>,
}

impl Default for KickTrajectory {
    /// Knee flexed to 1.2 rad in 0.4 s and back to 0 by 1.2 s (the paper's kick, about
    /// 1.2 s), within NAO V5's right-knee limits (−0.103 .. 2.120 rad, 6.4 rad/s).
    fn default() -> KickTrajectory {
        KickTrajectory {
            joints: vec![JointPath {
                joint: "RKneePitch".into(),
                angles: vec![1.2, 0.0],
                times: vec![0.4, 1.2],
            }],
        }
    }
}

impl NaoError {
    /// Whether trying again cannot mend it: a kick the limits forbid, a kick that is no
    /// trajectory, an address that is none, unusable credentials.
    pub fn is_permanent(&self) -> bool {
        match self {
            NaoError::OutOfLimits { .. }
            | NaoError::Trajectory(_)
            | NaoError::PlainCredentials { .. } => true,
            NaoError::Connect { reason, .. } => match reason {
                ConnectError::Address(_) | ConnectError::ReadOnly => true,
                ConnectError::Tls(e) => {
                    matches!(**e, TlsError::Changed { .. } | TlsError::KnownRobots(_))
                }
                ConnectError::Open(_) | ConnectError::NotYet => false,
            },
            NaoError::Session(e) => matches!(
                e,
                SessionError::CredentialsRead { .. } | SessionError::CredentialsFormat { .. }
            ),
            NaoError::Call(_) | NaoError::Limits { .. } => false,
        }
    }
}

impl KickTrajectory {
    /// When the last joint arrives, s.
    pub fn duration_s(&self) -> f32 {
        self.joints
            .iter()
            .filter_map(|j| j.times.last().copied())
            .fold(0.0, f32::max)
    }
}

/// A joint's limits as `getLimits` reports them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest angle, rad.
    pub min: f32,
    /// Highest angle, rad.
    pub max: f32,
    /// Fastest speed, rad/s.
    pub max_velocity: f32,
}

/// Why a robot could not be reached.
#[derive(Debug, Clone, thiserror::Error)]
pub enum ConnectError {
    /// The address is not one.
    #[error(transparent)]
    Address(#[from] AddressError),
    /// The link could not be opened.
    #[error("{0}")]
    Open(#[source] std::sync::Arc<std::io::Error>),
    /// A link without a writing half.
    #[error("the link cannot be written")]
    ReadOnly,
    /// The link is down and the next attempt is not due yet.
    #[error("not connected yet")]
    NotYet,
    /// The TLS connection was not made (a changed certificate among the reasons).
    #[error(transparent)]
    Tls(Box<TlsError>),
}

/// Why the robot did not do what was asked.
#[derive(Debug, Clone, thiserror::Error)]
pub enum NaoError {
    /// Connecting failed.
    #[error("cannot connect to {endpoint}: {reason}")]
    Connect {
        /// The robot.
        endpoint: String,
        /// Why.
        reason: ConnectError,
    },
    /// Session setup failed.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// A call failed.
    #[error(transparent)]
    Call(#[from] CallError),
    /// A kick outside the robot's limits, refused before anything was sent.
    #[error(
        "kick refused: {joint} step {step}: {what} {value} is outside the robot's limit {limit}"
    )]
    OutOfLimits {
        /// The joint.
        joint: String,
        /// The step of the joint's path, from 1 (the move to its first angle).
        step: usize,
        /// "angle" (rad) or "speed" (rad/s).
        what: &'static str,
        /// The commanded value.
        value: f32,
        /// The limit it passes.
        limit: f32,
    },
    /// A trajectory that is not a trajectory.
    #[error("kick trajectory: {0}")]
    Trajectory(String),
    /// `getLimits` answered with something else than `[[min, max, velocity, torque]]`.
    #[error("getLimits({joint:?}) answered {detail}")]
    Limits {
        /// The joint.
        joint: String,
        /// What came.
        detail: String,
    },
    /// Credentials were configured for a robot reached over plain TCP.
    #[error(
        "credentials are configured (CONTINGENCY_NAO_USER/_TOKEN or CONTINGENCY_NAO_CREDENTIALS) \
         and {endpoint} is plain TCP, where anyone on the network reads them: reach the robot \
         over TLS (tcps://HOST:9503), or send them in the clear with --allow-plain-credentials"
    )]
    PlainCredentials {
        /// The robot.
        endpoint: String,
    },
}

/// Timeouts of the robot's calls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeouts {
    /// TCP connect.
    pub connect: Duration,
    /// Any call that does not move the robot.
    pub call: Duration,
    /// Added to a motion's own duration for a call that blocks until it ends.
    pub motion_margin: Duration,
    /// The robot's motions, and the margin, take this many times less wall time: the
    /// simulator's speed (1 for a robot).
    pub time_scale: f64,
}

impl Default for Timeouts {
    fn default() -> Timeouts {
        Timeouts {
            connect: Duration::from_secs(3),
            call: Duration::from_secs(5),
            motion_margin: Duration::from_secs(3),
            time_scale: 1.0,
        }
    }
}

/// How the link to the robot is secured.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Security {
    /// The certificate a `tcps://` robot must present (`--robot-cert-sha256`); without it,
    /// the one `known_robots` pins for it, trusted on first use ([`crate::tls`]).
    pub cert_sha256: Option<Fingerprint>,
    /// `known_robots` elsewhere than its default place.
    pub known_robots: Option<PathBuf>,
    /// Send credentials over plain TCP (`--allow-plain-credentials`).
    pub allow_plain_credentials: bool,
}

impl Security {
    /// How a `tcps://` robot's certificate is trusted.
    pub fn trust(&self) -> Result<Trust, TlsError> {
        Ok(match (self.cert_sha256, &self.known_robots) {
            (Some(f), _) => Trust::Pinned(f),
            (None, Some(path)) => Trust::KnownRobots(path.clone()),
            (None, None) => Trust::KnownRobots(known_robots::default_path()?),
        })
    }
}

/// An open link to the robot, and whether it crosses a network unencrypted.
struct Opened {
    link: crate::link::Link,
    plain_network: bool,
    fingerprint: Option<Fingerprint>,
}

impl Opened {
    fn open(address: &str, timeouts: Timeouts, security: &Security) -> Result<Opened, NaoError> {
        let failed = |reason: ConnectError| NaoError::Connect {
            endpoint: address.to_owned(),
            reason,
        };
        let parsed: Address = address
            .parse()
            .map_err(|e: AddressError| failed(e.into()))?;
        if let Address::Tcps(endpoint) = &parsed {
            let tls_failed = |e: TlsError| failed(ConnectError::Tls(Box::new(e)));
            let trust = security.trust().map_err(tls_failed)?;
            let tls =
                tls::client::connect(endpoint, &trust, timeouts.connect).map_err(tls_failed)?;
            if tls.first_use {
                tracing::warn!(
                    robot = %address,
                    sha256 = %tls.fingerprint,
                    "robot's certificate trusted on first use and pinned in known_robots"
                );
            }
            return Ok(Opened {
                link: tls.link,
                plain_network: false,
                fingerprint: Some(tls.fingerprint),
            });
        }
        let link = parsed
            .open(timeouts.connect)
            .map_err(|e| failed(ConnectError::Open(std::sync::Arc::new(e))))?;
        Ok(Opened {
            link,
            plain_network: matches!(parsed, Address::Tcp(_)),
            fingerprint: None,
        })
    }
}

impl Timeouts {
    /// How long to wait for a motion of `motion_s` seconds (robot time) to end: the motion
    /// and the margin, scaled to wall time.
    pub fn motion(&self, motion_s: f32) -> Duration {
        let scale = if self.time_scale > 0.0 {
            self.time_scale
        } else {
            1.0
        };
        let wall = (f64::from(motion_s) + self.motion_margin.as_secs_f64()) / scale;
        Duration::try_from_secs_f64(wall).unwrap_or(Duration::MAX)
    }
}

/// A connected, authenticated NAO with ALMotion resolved; it cannot move yet.
#[derive(Debug)]
pub struct Nao {
    connection: Connection,
    motion: Service,
    timeouts: Timeouts,
    /// The certificate of a robot reached over TLS.
    fingerprint: Option<Fingerprint>,
}

/// A NAO whose kick has been checked against the limits it reported: the only state in which
/// it can be told to move.
#[derive(Debug)]
pub struct ReadyNao {
    nao: Nao,
    kick: KickTrajectory,
    limits: Vec<(String, JointLimits)>,
    angle_interpolation: Target,
    kick_args: Vec<Value>,
}

/// A reward kick ready to go (see [`ReadyNao::arm_kick`]).
#[derive(Debug)]
pub struct ArmedKick {
    call: crate::qi::connection::ArmedCall,
    timeout: Duration,
    sent: Option<Instant>,
}

impl ArmedKick {
    /// Sends the kick's Call now.
    pub fn send(&mut self) -> Result<(), NaoError> {
        self.sent = Some(Instant::now());
        Ok(self.call.send()?)
    }

    /// Sends what the link takes of the kick's Call now, never waiting (see
    /// [`ArmedCall::try_send`](crate::qi::connection::ArmedCall::try_send)); after
    /// [`SendProgress::Partial`] the rest goes with [`ArmedKick::finish_send`].
    pub fn try_send(&mut self) -> Result<SendProgress, NaoError> {
        self.sent.get_or_insert_with(Instant::now);
        Ok(self.call.try_send()?)
    }

    /// Sends the rest of a partly sent Call, waiting as long as the link needs.
    pub fn finish_send(&mut self) -> Result<(), NaoError> {
        Ok(self.call.finish_send()?)
    }

    /// Waits until the robot reports that the motion ended (or the motion's time and the
    /// margin pass).
    pub fn wait(self) -> Result<KickTiming, NaoError> {
        let sent = self.sent.unwrap_or_else(Instant::now);
        let reply = self.call.wait(self.timeout)?;
        // angleInterpolation returns nothing; its Reply is the motion's end.
        Value::decode(
            &Type::Void,
            &reply,
            &contingency_protocol::qi::Limits::default(),
        )
        .map_err(|e| {
            NaoError::Call(CallError::BadReply {
                what: "ALMotion.angleInterpolation(mmmb)".into(),
                signature: "v".into(),
                error: e.to_string(),
            })
        })?;
        Ok(KickTiming {
            elapsed: sent.elapsed(),
        })
    }
}

/// What one kick took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KickTiming {
    /// From sending the command to the robot's reply that the motion ended.
    pub elapsed: Duration,
}

fn list(element: Type, items: Vec<Value>) -> Value {
    Value::List(element, items)
}

/// `[m]` of strings, as Python clients send ALMotion names (naoqi.md).
fn names_arg(names: &[&str]) -> Value {
    Value::dynamic(list(
        Type::Dynamic,
        names
            .iter()
            .map(|n| Value::dynamic(Value::string(*n)))
            .collect(),
    ))
}

/// `[m]` of `[m]` of floats.
fn series_arg(series: &[&[f32]]) -> Value {
    Value::dynamic(list(
        Type::Dynamic,
        series
            .iter()
            .map(|s| {
                Value::dynamic(list(
                    Type::Dynamic,
                    s.iter().map(|x| Value::dynamic(Value::Float(*x))).collect(),
                ))
            })
            .collect(),
    ))
}

impl Nao {
    /// Connects to `tcp://HOST:PORT` (a robot; NAOqi listens on 9559), `tcps://HOST:PORT`
    /// (NAOqi 2.9 over TLS, on 9503) or `serial:PATH[:BAUD]` (the simulator's pty; 115200
    /// baud unless given), authenticates with the configured credentials (if any) and
    /// resolves ALMotion, with the default [`Security`].
    pub fn connect(address: &str, timeouts: Timeouts) -> Result<Nao, NaoError> {
        Nao::connect_secured(address, timeouts, &Security::default())
    }

    /// [`Nao::connect`], the link secured as `security` says.
    pub fn connect_secured(
        address: &str,
        timeouts: Timeouts,
        security: &Security,
    ) -> Result<Nao, NaoError> {
        let opened = Opened::open(address, timeouts, security)?;
        let credentials = Credentials::from_environment()?;
        if credentials.is_some() && opened.plain_network && !security.allow_plain_credentials {
            return Err(NaoError::PlainCredentials {
                endpoint: address.to_owned(),
            });
        }
        let (link, fingerprint) = (opened.link, opened.fingerprint);
        let failed = |reason: ConnectError| NaoError::Connect {
            endpoint: address.to_owned(),
            reason,
        };
        let writer = link.writer.ok_or_else(|| failed(ConnectError::ReadOnly))?;
        let connection = Connection::over(address.to_owned(), link.reader, writer, link.close);
        let mut nao = Nao::over(connection, credentials.as_ref(), timeouts)?;
        nao.fingerprint = fingerprint;
        Ok(nao)
    }

    /// The SHA-256 of the certificate a robot reached over TLS presented.
    pub fn certificate_sha256(&self) -> Option<Fingerprint> {
        self.fingerprint
    }

    /// Sets a session up on an open connection (TCP, TLS, or a pty for the simulator).
    pub fn over(
        connection: Connection,
        credentials: Option<&Credentials>,
        timeouts: Timeouts,
    ) -> Result<Nao, NaoError> {
        session::authenticate(&connection, credentials, timeouts.call)?;
        let motion = session::service(&connection, "ALMotion", timeouts.call)?;
        Ok(Nao {
            connection,
            motion,
            timeouts,
            fingerprint: None,
        })
    }

    /// The names of the robot's services.
    pub fn services(&self) -> Result<Vec<String>, NaoError> {
        Ok(session::services(&self.connection, self.timeouts.call)?)
    }

    fn call0(
        &self,
        name: &str,
        params: &str,
        args: &[Value],
        timeout: Duration,
    ) -> Result<Value, NaoError> {
        let method = self.motion.method(name, params)?;
        let returns = Type::parse(&method.returns).unwrap_or(Type::Dynamic);
        let what = format!("ALMotion.{name}{}", method.parameters);
        let args = method.adapt(args);
        Ok(self
            .connection
            .call(self.motion.target(method), &args, &returns, timeout, &what)?)
    }

    /// `getLimits(joint)`: min, max and speed of one joint.
    pub fn limits(&self, joint: &str) -> Result<JointLimits, NaoError> {
        let reply = self.call0(
            "getLimits",
            "(s)",
            &[Value::string(joint)],
            self.timeouts.call,
        )?;
        let bad = |detail: String| NaoError::Limits {
            joint: joint.to_owned(),
            detail,
        };
        let row = reply
            .as_list()
            .and_then(|rows| rows.first())
            .and_then(Value::as_list)
            .ok_or_else(|| bad(format!("{}", reply.signature())))?;
        let n = |i: usize| row.get(i).and_then(Value::as_f64).map(|x| x as f32);
        match (n(0), n(1), n(2)) {
            (Some(min), Some(max), Some(max_velocity)) if min <= max => Ok(JointLimits {
                min,
                max,
                max_velocity,
            }),
            _ => Err(bad(format!("{} values", row.len()))),
        }
    }

    /// The right leg's joints, hip to ankle.
    pub const RIGHT_LEG: [&'static str; 6] = [
        "RHipYawPitch",
        "RHipRoll",
        "RHipPitch",
        "RKneePitch",
        "RAnklePitch",
        "RAnkleRoll",
    ];

    /// Wakes the robot, stiffens the right leg, reads the limits of every joint of `kick` and
    /// checks the kick against them. Nothing moves the robot after this but the checked kick
    /// and rest.
    pub fn prepare(self, kick: KickTrajectory) -> Result<ReadyNao, NaoError> {
        check_shape(&kick)?;
        let mut limits = Vec::new();
        for j in &kick.joints {
            limits.push((j.joint.clone(), self.limits(&j.joint)?));
        }
        check_limits(&kick, &limits)?;
        let method = self.motion.method("angleInterpolation", "(mmmb)")?.clone();
        let names: Vec<&str> = kick.joints.iter().map(|j| j.joint.as_str()).collect();
        let angles: Vec<&[f32]> = kick.joints.iter().map(|j| j.angles.as_slice()).collect();
        let times: Vec<&[f32]> = kick.joints.iter().map(|j| j.times.as_slice()).collect();
        let kick_args = method.adapt(&[
            names_arg(&names),
            series_arg(&angles),
            series_arg(&times),
            Value::Bool(true),
        ]);
        let motion_timeout = self.timeouts.call + self.timeouts.motion_margin;
        self.call0("wakeUp", "()", &[], motion_timeout)?;
        self.call0(
            "setStiffnesses",
            "(mm)",
            &[
                Value::dynamic(Value::string("RLeg")),
                Value::dynamic(Value::Float(1.0)),
            ],
            self.timeouts.call,
        )?;
        Ok(ReadyNao {
            angle_interpolation: self.motion.target(&method),
            nao: self,
            kick,
            limits,
            kick_args,
        })
    }
}

/// The kick's own consistency: joints, as many angles as times, times positive and
/// increasing, values finite.
pub fn check_shape(kick: &KickTrajectory) -> Result<(), NaoError> {
    if kick.joints.is_empty() {
        return Err(NaoError::Trajectory("no joint".into()));
    }
    for j in &kick.joints {
        if j.angles.is_empty() || j.angles.len() != j.times.len() {
            return Err(NaoError::Trajectory(format!(
                "{}: {} angles for {} times",
                j.joint,
                j.angles.len(),
                j.times.len()
            )));
        }
        let increasing = j.times.windows(2).all(|w| w[0] < w[1]);
        if !increasing
            || !j.times.iter().chain(&j.angles).all(|x| x.is_finite())
            || j.times[0] <= 0.0
        {
            return Err(NaoError::Trajectory(format!(
                "{}: times must be finite, positive and increasing, angles finite",
                j.joint
            )));
        }
    }
    if kick.duration_s() > MAX_KICK_S {
        return Err(NaoError::Trajectory(format!(
            "lasts {} s, longer than {MAX_KICK_S} s",
            kick.duration_s()
        )));
    }
    Ok(())
}

/// The longest kick accepted, s (the paper's kick takes about 1.2 s).
pub const MAX_KICK_S: f32 = 30.0;

/// Checks `kick` against `limits` (one entry per joint of the kick, in its order): every
/// angle within [min, max] and every step's speed within the joint's maximum. The first step
/// starts wherever the joint is, so its speed is taken from the joint's farther limit: the
/// fastest the robot could be asked to move. This is the safety gate: nothing the robot's
/// limits forbid is ever sent.
pub fn check_limits(
    kick: &KickTrajectory,
    limits: &[(String, JointLimits)],
) -> Result<(), NaoError> {
    for (j, (_, l)) in kick.joints.iter().zip(limits) {
        let refuse = |step: usize, what, value, limit| NaoError::OutOfLimits {
            joint: j.joint.clone(),
            step: step + 1,
            what,
            value,
            limit,
        };
        for (step, &a) in j.angles.iter().enumerate() {
            if a < l.min {
                return Err(refuse(step, "angle", a, l.min));
            }
            if a > l.max {
                return Err(refuse(step, "angle", a, l.max));
            }
        }
        let first = j
            .angles
            .first()
            .zip(j.times.first())
            .map(|(a, t)| (a - l.min).max(l.max - a) / t);
        let later = j
            .angles
            .windows(2)
            .zip(j.times.windows(2))
            .map(|(a, t)| (a[1] - a[0]).abs() / (t[1] - t[0]));
        for (step, speed) in first.into_iter().chain(later).enumerate() {
            if speed > l.max_velocity {
                return Err(refuse(step, "speed", speed, l.max_velocity));
            }
        }
    }
    Ok(())
}

impl ReadyNao {
    /// The limits read at connect, per joint of the kick.
    pub fn limits(&self) -> &[(String, JointLimits)] {
        &self.limits
    }

    /// One reward kick; returns when the robot reports that the motion ended.
    pub fn reward_kick(&self) -> Result<KickTiming, NaoError> {
        let mut kick = self.arm_kick()?;
        kick.send()?;
        kick.wait()
    }

    /// The reward kick's Call, encoded and registered now, to be sent by [`ArmedKick::send`]
    /// the moment it is due (one write, nothing allocated) and waited for by the caller of
    /// [`ArmedKick::wait`], on another thread if need be.
    pub fn arm_kick(&self) -> Result<ArmedKick, NaoError> {
        let mut payload = Vec::new();
        for a in &self.kick_args {
            a.encode(&mut payload);
        }
        let call = self.nao.connection.arm(
            self.angle_interpolation,
            &payload,
            "ALMotion.angleInterpolation(mmmb)",
        )?;
        Ok(ArmedKick {
            call,
            timeout: self.nao.timeouts.motion(self.kick.duration_s()),
            sent: None,
        })
    }

    /// The robot's services.
    pub fn services(&self) -> Result<Vec<String>, NaoError> {
        self.nao.services()
    }

    /// Why the link to the robot ended, if it has (no message is sent to know).
    pub fn link_ended(&self) -> Option<NaoError> {
        self.nao.connection.ended().map(NaoError::Call)
    }

    /// Sends the robot to its rest posture (stiffness off); it can no longer move.
    pub fn rest(self) -> Result<(), NaoError> {
        let timeout = self.nao.timeouts.call + self.nao.timeouts.motion_margin;
        self.nao.call0("rest", "()", &[], timeout)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn knee() -> Vec<(String, JointLimits)> {
        vec![(
            "RKneePitch".into(),
            JointLimits {
                min: -0.103083,
                max: 2.120198,
                max_velocity: 6.40239,
            },
        )]
    }

    #[test]
    fn the_default_kick_is_within_nao_v5s_right_knee() {
        let kick = KickTrajectory::default();
        check_shape(&kick).unwrap();
        check_limits(&kick, &knee()).unwrap();
        assert!((kick.duration_s() - 1.2).abs() < 1e-6);
    }

    #[test]
    fn an_out_of_limit_kick_names_the_joint_the_value_and_the_limit() {
        let mut kick = KickTrajectory::default();
        kick.joints[0].angles = vec![2.5, 0.0];
        let err = check_limits(&kick, &knee()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "kick refused: RKneePitch step 1: angle 2.5 is outside the robot's limit 2.120198"
        );
        kick.joints[0].angles = vec![1.2, 0.0];
        kick.joints[0].times = vec![0.4, 0.5];
        let err = check_limits(&kick, &knee()).unwrap_err().to_string();
        assert!(err.contains("RKneePitch step 2: speed 12"), "{err}");
        kick.joints[0].times = vec![0.5, 0.4];
        assert!(matches!(check_shape(&kick), Err(NaoError::Trajectory(_))));
    }

    #[test]
    fn a_first_step_too_fast_from_anywhere_the_joint_may_be_is_refused() {
        // 1.2 rad within 0.02 s: from the knee's far limit (-0.103 rad), 65 rad/s.
        let mut kick = KickTrajectory::default();
        kick.joints[0].times = vec![0.02, 1.2];
        let err = check_limits(&kick, &knee()).unwrap_err();
        let NaoError::OutOfLimits {
            step, what, value, ..
        } = &err
        else {
            panic!("{err}");
        };
        assert_eq!((*step, *what), (1, "speed"));
        assert!((value - 1.303083 / 0.02).abs() < 0.01, "{err}");
        assert!(
            err.to_string().contains("RKneePitch step 1: speed"),
            "{err}"
        );
        kick.joints[0].times = vec![0.5, 1e30];
        assert!(matches!(check_shape(&kick), Err(NaoError::Trajectory(_))));
    }
}
