//! A robot over TLS (`tcps://HOST:PORT`; NAOqi 2.9 listens on 9503): its self-signed
//! certificate trusted by fingerprint, pinned with `--robot-cert-sha256` or in
//! `known_robots` on first use ([`super::known_robots`]); a changed certificate refused.

use super::fingerprint::Fingerprint;
use super::known_robots::{self, KnownRobotsError};
use super::stream::established;
use super::verifier::PinningVerifier;
use crate::link::{Link, READ_TIMEOUT};
use rustls::pki_types::ServerName;
use std::net::{Shutdown, TcpStream, ToSocketAddrs};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// How a robot's certificate is trusted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Trust {
    /// Only the certificate with this fingerprint (`--robot-cert-sha256`).
    Pinned(Fingerprint),
    /// The one this `known_robots` file pins for the robot; on first use, whatever it
    /// presents, then pinned there.
    KnownRobots(PathBuf),
}

/// Where a pin came from, for the refusal of a changed certificate.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PinSource {
    /// `--robot-cert-sha256`.
    Option,
    /// A line of `known_robots`.
    File {
        /// The file.
        path: PathBuf,
        /// From 1.
        line: usize,
    },
}

impl std::fmt::Display for PinSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PinSource::Option => f.write_str("--robot-cert-sha256"),
            PinSource::File { path, line } => write!(f, "{} line {line}", path.display()),
        }
    }
}

impl PinSource {
    fn remedy(&self) -> String {
        match self {
            PinSource::Option => "give the new fingerprint with --robot-cert-sha256".into(),
            PinSource::File { path, line } => {
                format!(
                    "delete line {line} of {} and connect again to trust the new one",
                    path.display()
                )
            }
        }
    }
}

/// Why a TLS connection was not made.
#[derive(Debug, Clone, thiserror::Error)]
pub enum TlsError {
    /// The robot presented another certificate than the pinned one.
    #[error(
        "{endpoint} presented a certificate with SHA-256 {presented}, not {pinned}, which \
         {pinned_by} pins for it: refused. If the robot's certificate was replaced on \
         purpose, {}; if not, something else answers at that address", pinned_by.remedy()
    )]
    Changed {
        /// The robot.
        endpoint: String,
        /// What it presented.
        presented: Fingerprint,
        /// What was pinned.
        pinned: Fingerprint,
        /// Where the pin is.
        pinned_by: PinSource,
    },
    /// The trust file.
    #[error(transparent)]
    KnownRobots(#[from] KnownRobotsError),
    /// No TCP connection.
    #[error("{0}")]
    Io(Arc<std::io::Error>),
    /// A TCP connection, but no TLS handshake over it.
    #[error(
        "TLS handshake with {endpoint} failed: {reason}. tcps:// is a NAOqi 2.9 robot's TLS \
         port (9503); a robot without TLS is tcp://HOST:9559"
    )]
    Handshake {
        /// The robot.
        endpoint: String,
        /// What went wrong.
        reason: String,
    },
    /// The endpoint names no host rustls accepts.
    #[error("{0:?} names no host")]
    Host(String),
}

/// A TLS link to a robot, and its certificate.
pub struct TlsLink {
    /// The link.
    pub link: Link,
    /// The certificate's fingerprint.
    pub fingerprint: Fingerprint,
    /// Whether it was trusted on first use now (and pinned in `known_robots`).
    pub first_use: bool,
}

/// Connects to `endpoint` (`HOST:PORT`) within `timeout` and completes the TLS handshake
/// within it too, trusting the certificate as `trust` says.
pub fn connect(endpoint: &str, trust: &Trust, timeout: Duration) -> Result<TlsLink, TlsError> {
    let pin = pin_of(trust, endpoint)?;
    let host = endpoint.rsplit_once(':').map_or(endpoint, |(h, _)| h);
    let name = ServerName::try_from(host.trim_matches(['[', ']']).to_owned())
        .map_err(|_| TlsError::Host(endpoint.to_owned()))?;
    let tcp = tcp_to(endpoint, timeout)?;
    let provider = super::provider();
    let verifier = Arc::new(PinningVerifier::new(
        pin.as_ref().map(|(f, _)| *f),
        provider.signature_verification_algorithms,
    ));
    let config = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(other)?
        .dangerous()
        .with_custom_certificate_verifier(verifier.clone())
        .with_no_client_auth();
    let tls = rustls::ClientConnection::new(Arc::new(config), name).map_err(other)?;
    let closer = tcp.try_clone().map_err(io)?;
    let halves = established(tls.into(), tcp);
    let presented = verifier.presented();
    let (reader, writer) = match (halves, presented, pin) {
        (Err(_), Some(presented), Some((pinned, pinned_by))) if presented != pinned => {
            return Err(TlsError::Changed {
                endpoint: endpoint.to_owned(),
                presented,
                pinned,
                pinned_by,
            });
        }
        (Err(e), ..) => {
            let reason = match e.kind() {
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut => {
                    format!("no answer within {:.1} s", timeout.as_secs_f64())
                }
                std::io::ErrorKind::UnexpectedEof => "it closed the connection".to_owned(),
                _ => e.to_string(),
            };
            return Err(TlsError::Handshake {
                endpoint: endpoint.to_owned(),
                reason,
            });
        }
        (Ok(halves), ..) => halves,
    };
    let fingerprint = presented.ok_or_else(|| other("no certificate"))?;
    // The handshake is over: reads time out as every link's do, writes wait.
    closer.set_read_timeout(Some(READ_TIMEOUT)).map_err(io)?;
    closer.set_write_timeout(None).map_err(io)?;
    let first_use = match trust {
        Trust::KnownRobots(path) if known_robots::lookup(path, endpoint)?.is_none() => {
            known_robots::add(path, endpoint, fingerprint)?;
            true
        }
        _ => false,
    };
    Ok(TlsLink {
        link: Link {
            reader: Box::new(reader),
            writer: Some(Box::new(writer)),
            close: Box::new(move || {
                let _ = closer.shutdown(Shutdown::Both);
            }),
            ready: None,
            adapter: None,
        },
        fingerprint,
        first_use,
    })
}

/// The fingerprint `trust` expects of `endpoint`, and where it is pinned; `None` for a robot
/// `known_robots` does not know yet.
fn pin_of(trust: &Trust, endpoint: &str) -> Result<Option<(Fingerprint, PinSource)>, TlsError> {
    Ok(match trust {
        Trust::Pinned(f) => Some((*f, PinSource::Option)),
        Trust::KnownRobots(path) => known_robots::lookup(path, endpoint)?.map(|p| {
            let source = PinSource::File {
                path: path.clone(),
                line: p.line,
            };
            (p.fingerprint, source)
        }),
    })
}

/// A TCP connection to `endpoint` within `timeout`, its reads and writes bounded by it too
/// (the handshake's).
fn tcp_to(endpoint: &str, timeout: Duration) -> Result<TcpStream, TlsError> {
    let addr = endpoint.to_socket_addrs().map_err(io)?.next();
    let addr = addr.ok_or_else(|| io(std::io::ErrorKind::NotFound.into()))?;
    let tcp = TcpStream::connect_timeout(&addr, timeout).map_err(io)?;
    tcp.set_nodelay(true).map_err(io)?;
    tcp.set_read_timeout(Some(timeout)).map_err(io)?;
    tcp.set_write_timeout(Some(timeout)).map_err(io)?;
    socket2::SockRef::from(&tcp)
        .set_keepalive(true)
        .map_err(io)?;
    Ok(tcp)
}

fn io(e: std::io::Error) -> TlsError {
    TlsError::Io(Arc::new(e))
}

fn other(e: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> TlsError {
    io(std::io::Error::other(e))
}
