//! Transports named by address strings, one code path for hardware and simulation:
//! `serial:PATH[:BAUD]` (a USB serial port or the simulator's pty: raw 8N1, exclusive),
//! `tcp://HOST:PORT`, `tcps://HOST:PORT` (a robot over TLS, opened by the robot driver), and
//! `lsl:NAME` (Lab Streaming Layer streams, read as an access
//! point's sensors: [`crate::lsl`]), `shimmer:PATH` (Shimmer3s, read likewise:
//! [`crate::shimmer`]). An address opens as a [`Link`] ([`crate::link`]).
//! A recorded capture is no device: `replay` reads it ([`crate::capture`]).

use crate::link::{Link, serial_link, tcp_link};
use std::io;
use std::time::Duration;

/// The baud rate of a serial address that names none.
pub const DEFAULT_BAUD: u32 = 115_200;

/// A parsed address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Address {
    /// A serial device.
    Serial {
        /// Its path.
        path: String,
        /// Baud rate.
        baud: u32,
    },
    /// A TCP endpoint, `HOST:PORT`.
    Tcp(String),
    /// A TLS endpoint over TCP, `HOST:PORT` (a NAOqi 2.9 robot: [`crate::tls`]).
    Tcps(String),
    /// Lab Streaming Layer streams.
    Lsl(crate::lsl::LslSource),
    /// Shimmer3 sensors on their Bluetooth serial ports.
    Shimmer(crate::shimmer::ShimmerSource),
}

impl std::fmt::Display for Address {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Address::Serial { path, baud } => write!(f, "serial:{path}:{baud}"),
            Address::Tcp(hp) => write!(f, "tcp://{hp}"),
            Address::Tcps(hp) => write!(f, "tcps://{hp}"),
            Address::Lsl(source) => write!(f, "{source}"),
            Address::Shimmer(source) => write!(f, "{source}"),
        }
    }
}

/// An address that is not one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{address:?} is not an address: use serial:PATH[:BAUD], tcp://HOST:PORT, tcps://HOST:PORT, lsl:NAME or shimmer:PATH ({why})"
)]
pub struct AddressError {
    /// What was given.
    pub address: String,
    /// What is wrong with it.
    pub why: &'static str,
}

impl std::str::FromStr for Address {
    type Err = AddressError;

    fn from_str(text: &str) -> Result<Address, AddressError> {
        let bad = |why| AddressError {
            address: text.to_owned(),
            why,
        };
        if let Some(rest) = text.strip_prefix("serial:") {
            let (path, baud) = match rest.rsplit_once(':') {
                Some((path, baud))
                    if !baud.is_empty() && baud.bytes().all(|b| b.is_ascii_digit()) =>
                {
                    (path, baud.parse().map_err(|_| bad("baud out of range"))?)
                }
                _ => (rest, DEFAULT_BAUD),
            };
            if path.is_empty() {
                return Err(bad("no path"));
            }
            return Ok(Address::Serial {
                path: path.to_owned(),
                baud,
            });
        }
        for (scheme, tls) in [("tcp://", false), ("tcps://", true)] {
            if let Some(hp) = text.strip_prefix(scheme) {
                if !hp.contains(':') {
                    return Err(bad("no port"));
                }
                let hp = hp.to_owned();
                return Ok(if tls {
                    Address::Tcps(hp)
                } else {
                    Address::Tcp(hp)
                });
            }
        }
        if text.starts_with("file:") {
            return Err(bad(
                "a file is a capture, not an access point: read it with `contingency replay` or `contingency decode imu`",
            ));
        }
        if let Some(rest) = text.strip_prefix("shimmer:") {
            return crate::shimmer::ShimmerSource::parse(rest)
                .map(Address::Shimmer)
                .map_err(bad);
        }
        if let Some(rest) = text.strip_prefix("lsl:") {
            return crate::lsl::LslSource::parse(rest)
                .map(Address::Lsl)
                .map_err(bad);
        }
        Err(bad("unknown scheme"))
    }
}

impl Address {
    /// Opens the link; TCP with TCP_NODELAY and keepalive within `connect_timeout`.
    pub fn open(&self, connect_timeout: Duration) -> io::Result<Link> {
        match self {
            Address::Serial { path, baud } => serial_link(path, *baud),
            Address::Tcp(hp) => tcp_link(hp, connect_timeout),
            // Only a robot speaks TLS here, and its trust is the robot driver's to decide.
            Address::Tcps(_) => Err(io::Error::new(
                io::ErrorKind::Unsupported,
                "tcps:// is a robot's address (NAOqi 2.9): the robot driver opens it",
            )),
            Address::Lsl(source) => crate::lsl::ap::open(source, connect_timeout),
            Address::Shimmer(source) => crate::shimmer::ap::open(source),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_and_bad_ones_say_why() {
        assert_eq!(
            "serial:/dev/ttyUSB0:921600".parse(),
            Ok(Address::Serial {
                path: "/dev/ttyUSB0".into(),
                baud: 921_600
            })
        );
        assert_eq!(
            "serial:/tmp/sim/imu0".parse(),
            Ok(Address::Serial {
                path: "/tmp/sim/imu0".into(),
                baud: DEFAULT_BAUD
            })
        );
        assert_eq!(
            "tcp://10.0.0.5:9559".parse(),
            Ok(Address::Tcp("10.0.0.5:9559".into()))
        );
        let capture = "file:cap.bin".parse::<Address>().unwrap_err().to_string();
        assert!(
            capture.contains("is a capture, not an access point"),
            "{capture}"
        );
        let err = "COM3".parse::<Address>().unwrap_err().to_string();
        assert!(
            err.contains("unknown scheme") && err.contains("serial:PATH[:BAUD]"),
            "{err}"
        );
        assert!("tcp://robot".parse::<Address>().is_err());
    }

    #[test]
    fn a_tcp_peer_that_never_sends_times_reads_out() {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let address = Address::Tcp(listener.local_addr().unwrap().to_string());
        let mut link = address.open(Duration::from_secs(1)).unwrap();
        let _peer = listener.accept().unwrap();
        let err = link.reader.read(&mut [0u8; 16]).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::TimedOut);
    }
}
