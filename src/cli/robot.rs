//! `contingency robot check`: is this robot ready for a session?
//!
//! Connects, authenticates, lists the services, reads the right leg's limits, checks the
//! configured kick against them, performs one kick (not with `--dry-run`) and rests. Every
//! step is printed as it completes, so a failure shows how far it got.

use crate::cli::output::OutputError;
use contingency_drivers::nao::{
    KickTrajectory, Nao, NaoError, Security, Timeouts, check_limits, check_shape,
};
use contingency_drivers::tls::fingerprint::Fingerprint;
use std::io::{self, Write};
use std::time::Instant;

/// Talk to a NAO robot.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum RobotCommand {
    /// Check that a robot is ready for a session: connect, authenticate, list its services,
    /// read the right leg's joint limits, check the reward kick against them, perform one
    /// kick and rest. Exit status 0 only if every step succeeded.
    ///
    /// Credentials, for robots that ask for them, come from the environment
    /// (CONTINGENCY_NAO_USER and CONTINGENCY_NAO_TOKEN) or from the file named by
    /// CONTINGENCY_NAO_CREDENTIALS (user on the first line, token on the second), never from
    /// the command line.
    ///
    /// A robot over TLS (`tcps://`) has its certificate's SHA-256 printed, to compare with
    /// the robot's own and to give to `--robot-cert-sha256`.
    Check {
        /// The robot: tcp://HOST:PORT (a NAO listens on port 9559), tcps://HOST:PORT (NAOqi
        /// 2.9 over TLS, port 9503), or `hw-sim robot`'s address.
        #[arg(long)]
        robot: String,
        /// Do everything but move the robot: no wake-up, no kick, no rest.
        #[arg(long)]
        dry_run: bool,
        /// The link's security.
        #[command(flatten)]
        security: RobotSecurityArgs,
    },
}

/// How the link to the robot is secured: the options of every command that talks to one.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RobotSecurityArgs {
    /// The SHA-256 of the certificate a tcps:// robot must present (64 hexadecimal digits,
    /// colons allowed; `robot check` prints it). Without it, the certificate known_robots
    /// pins for the robot (~/.config/contingency/known_robots, or CONTINGENCY_KNOWN_ROBOTS):
    /// on the first connection, the one the robot presents is trusted and pinned there; a
    /// changed one is refused.
    #[arg(long, value_name = "HEX")]
    pub robot_cert_sha256: Option<Fingerprint>,
    /// Send the robot's credentials over plain TCP (tcp://), where anyone on the network
    /// can read them. Without it, credentials go over tcps:// (or the simulator's pty) only.
    #[arg(long)]
    pub allow_plain_credentials: bool,
}

impl RobotSecurityArgs {
    /// The driver's settings.
    pub fn security(&self) -> Security {
        Security {
            cert_sha256: self.robot_cert_sha256,
            known_robots: None,
            allow_plain_credentials: self.allow_plain_credentials,
        }
    }
}

/// `contingency robot`: the exit status, the error on standard error.
pub fn exec(command: &RobotCommand) -> std::process::ExitCode {
    crate::logging::init_logging();
    let RobotCommand::Check {
        robot,
        dry_run,
        security,
    } = command;
    let result = check(
        robot,
        *dry_run,
        &security.security(),
        &mut io::stdout().lock(),
    );
    super::exit(result, |e| match e {
        RobotCheckError::Output(e) => Some(e),
        RobotCheckError::Robot(_) => None,
    })
}

/// Why the check failed.
#[derive(Debug, thiserror::Error)]
pub enum RobotCheckError {
    /// The robot failed a step.
    #[error(transparent)]
    Robot(#[from] NaoError),
    /// What the command writes could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// Runs the check against `address`, secured as `security` says, with the default kick.
pub fn check(
    address: &str,
    dry_run: bool,
    security: &Security,
    out: &mut dyn Write,
) -> Result<(), RobotCheckError> {
    let kick = KickTrajectory::default();
    check_shape(&kick)?;
    writeln!(out, "robot {address}")?;
    let started = Instant::now();
    let nao = Nao::connect_secured(address, Timeouts::default(), security)?;
    writeln!(
        out,
        "  connected and authenticated in {} ms, ALMotion resolved",
        started.elapsed().as_millis()
    )?;
    if let Some(fingerprint) = nao.certificate_sha256() {
        writeln!(out, "  TLS certificate SHA-256 {fingerprint}")?;
    }
    let services = nao.services()?;
    writeln!(
        out,
        "  services ({}): {}",
        services.len(),
        services.join(", ")
    )?;
    writeln!(out, "  right leg limits (min, max rad; max rad/s):")?;
    for joint in Nao::RIGHT_LEG {
        let l = nao.limits(joint)?;
        writeln!(
            out,
            "    {joint:<13} {:>9.6} {:>9.6} {:>8.5}",
            l.min, l.max, l.max_velocity
        )?;
    }
    for j in &kick.joints {
        let path: Vec<String> = j
            .angles
            .iter()
            .zip(&j.times)
            .map(|(a, t)| format!("{a:.2} rad at {t:.2} s"))
            .collect();
        writeln!(out, "  kick: {} to {}", j.joint, path.join(", then "))?;
    }
    if dry_run {
        let limits = kick
            .joints
            .iter()
            .map(|j| Ok((j.joint.clone(), nao.limits(&j.joint)?)))
            .collect::<Result<Vec<_>, NaoError>>()?;
        check_limits(&kick, &limits)?;
        writeln!(
            out,
            "  kick within the robot's limits; not performed (--dry-run)"
        )?;
        writeln!(out, "ok (dry run: the robot was not moved)")?;
        return Ok(());
    }
    let ready = nao.prepare(kick)?;
    writeln!(
        out,
        "  kick within the robot's limits; robot awake, right leg stiff"
    )?;
    let timing = ready.reward_kick()?;
    writeln!(
        out,
        "  kick performed: the robot reported the motion's end after {:.2} s",
        timing.elapsed.as_secs_f64()
    )?;
    ready.rest()?;
    writeln!(out, "  rest: done")?;
    writeln!(out, "ok")?;
    Ok(())
}

crate::cli::output::stdout_error!(RobotCheckError);
