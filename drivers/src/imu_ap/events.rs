//! What the driver tells its caller: why it could not start, a link that was lost, a
//! handshake that failed, each connection change.

use contingency_protocol::imu::{FrameError, IdentityRepr, Kind, ReplyCode};
use std::io;
use std::time::Duration;

/// Why the driver could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The capture file could not be created.
    #[error("cannot create the capture {path}: {source}")]
    CaptureFile {
        /// The file.
        path: std::path::PathBuf,
        /// What the system said.
        source: io::Error,
    },
    /// The reader thread could not be started.
    #[error("cannot start the access-point reader: {0}")]
    Thread(#[source] io::Error),
}

/// Why a link that was streaming (or answering the handshake) ended.
#[derive(Debug, thiserror::Error)]
pub enum LinkLost {
    /// The device closed the link.
    #[error("end of stream")]
    EndOfStream,
    /// A read failed.
    #[error("read failed: {0}")]
    Read(#[source] io::Error),
    /// No sample frame for this long while streaming.
    #[error("no sample for {0:?}")]
    Silent(Duration),
}

/// Why the handshake failed.
#[derive(Debug, thiserror::Error)]
pub enum HandshakeError {
    /// The link could not be opened.
    #[error("cannot open {address}: {source}")]
    Open {
        /// The device.
        address: String,
        /// What the system said.
        source: io::Error,
    },
    /// No answer to a command after every attempt.
    #[error("{address}: no answer to {command} after {attempts} attempts")]
    NoAnswer {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
        /// Attempts made.
        attempts: u32,
    },
    /// The access point refused a command.
    #[error("{address}: {command} refused: {code:?}")]
    Refused {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
        /// Its reply code.
        code: ReplyCode,
    },
    /// An answer of the wrong kind to a command.
    #[error("{address}: unexpected answer to {command}")]
    Unexpected {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
    },
    /// An access point speaking a protocol version below 1.
    #[error("{address}: protocol version {version} is below 1")]
    Version {
        /// The device.
        address: String,
        /// Its version.
        version: u8,
    },
    /// A command could not be encoded (a sensor selection longer than the protocol allows).
    #[error("{address}: cannot encode {command}: {source}")]
    Emit {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
        /// What the encoder said.
        source: FrameError,
    },
    /// Writing a command failed.
    #[error("{address}: cannot send {command}: {source}")]
    Write {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
        /// What the system said.
        source: io::Error,
    },
    /// The link went away while waiting for an answer.
    #[error("{address}: lost while waiting for the answer to {command}: {source}")]
    Lost {
        /// The device.
        address: String,
        /// The command.
        command: Kind,
        /// What ended the link.
        source: LinkLost,
    },
}

/// A connection change, for the caller's event log.
#[derive(Debug)]
pub enum ApEvent {
    /// Handshake done, streaming.
    Streaming {
        /// The access point's identity.
        identity: IdentityRepr,
        /// The sensors streaming.
        sensors: Vec<u16>,
        /// Whether this is a reopening after a loss.
        reopened: bool,
        /// The USB-serial adapter the link is, as set for low latency.
        adapter: Option<crate::usb_serial::UsbSerial>,
    },
    /// The device vanished.
    Lost {
        /// Why.
        reason: LinkLost,
    },
    /// A reopen attempt failed (the device is still away).
    Retrying {
        /// Why it failed.
        reason: HandshakeError,
    },
}
