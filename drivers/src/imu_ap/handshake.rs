//! The host's side of the session flow on one open link: identify, list the sensors,
//! stop, configure, start, each command sent and its answer awaited; and one read of the
//! link, recorded into the capture.

use super::events::{HandshakeError, LinkLost};
use crate::ap_config::ApConfig;
use crate::capture::CaptureWriter;
use crate::link::Link;
use crate::transport::Address;
use contingency_protocol::imu::{
    AckRead, ConfigureRepr, Decoder, Event, FrameError, IdentityRepr, Kind, List, MAX_FRAME_LEN,
    ReplyCode, Repr, SampleRepr, SensorInfo, StreamFlow,
};
use std::io::{self, Read, Write};
use std::time::{Duration, Instant};

/// The sequence number of the handshake's `start`.
const START_SEQ: u16 = 5;

/// A command's bytes.
pub(super) fn frame(repr: &Repr<'_>) -> Result<Vec<u8>, FrameError> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = repr.emit(&mut buf)?;
    Ok(buf[..n].to_vec())
}

/// The host's side of the session flow on one open link: each command sent and its answer
/// awaited, repeated up to the configured attempts.
struct Handshake<'a> {
    address: String,
    link: Link,
    decoder: Decoder,
    /// Samples of the stream that came in the same read as the acknowledgement of `start`.
    early: Vec<SampleRepr>,
    /// Which samples are the stream's.
    flow: StreamFlow,
    config: &'a ApConfig,
    capture: &'a mut Option<CaptureWriter>,
}

/// A link that answered the handshake and streams: the decoder goes on from the handshake's
/// (a frame cut by the last read is completed by the next), and the samples that came in the
/// same read as the acknowledgement of `start` are handed on first.
pub(super) struct Streaming {
    pub(super) link: Link,
    pub(super) identity: IdentityRepr,
    pub(super) sensors: Vec<u16>,
    /// What the access point's sensor list said of each paired sensor.
    pub(super) paired: Vec<SensorInfo>,
    pub(super) decoder: Decoder,
    pub(super) flow: StreamFlow,
    pub(super) early: Vec<SampleRepr>,
}

/// Opens the device and runs the session flow up to `start`: identify, list the sensors,
/// stop (a device another host left streaming; stop is idempotent), configure, start.
pub(super) fn handshake(
    address: &Address,
    config: &ApConfig,
    capture: &mut Option<CaptureWriter>,
) -> Result<Streaming, HandshakeError> {
    let link = address
        .open(Duration::from_secs(2))
        .map_err(|source| HandshakeError::Open {
            address: address.to_string(),
            source,
        })?;
    let mut h = Handshake {
        address: address.to_string(),
        link,
        decoder: Decoder::new(),
        early: Vec::new(),
        flow: StreamFlow::new(Some(START_SEQ), AckRead::HandsOn),
        config,
        capture,
    };
    let identity = match h.exchange(&Repr::Identify { seq: 1 }, 1)? {
        Answer::Identity(i) => i,
        other => return Err(h.wrong(Kind::Identify, other)),
    };
    if identity.protocol_version < 1 {
        return Err(HandshakeError::Version {
            address: h.address,
            version: identity.protocol_version,
        });
    }
    let paired = match h.exchange(&Repr::ListSensors { seq: 2 }, 2)? {
        Answer::Sensors(infos) => infos,
        other => return Err(h.wrong(Kind::ListSensors, other)),
    };
    let ids = paired.iter().map(|s| s.sensor_id).collect();
    let sensors = config.sensors.clone().unwrap_or(ids);
    let configure = Repr::Configure(ConfigureRepr {
        seq: 4,
        rate: config.rate,
        sensors: List::Items(&sensors),
    });
    for (command, seq) in [
        (Repr::Stop { seq: 3 }, 3),
        (configure, 4),
        (Repr::Start { seq: START_SEQ }, START_SEQ),
    ] {
        match h.exchange(&command, seq)? {
            Answer::Reply(ReplyCode::Ack) => {}
            other => return Err(h.wrong(command.kind(), other)),
        }
    }
    // The acknowledgement's read is over: the link streams.
    h.flow.end_of_read();
    Ok(Streaming {
        link: h.link,
        identity,
        sensors,
        paired,
        decoder: h.decoder,
        flow: h.flow,
        early: h.early,
    })
}

impl Handshake<'_> {
    /// Sends `command` (sequence number `seq`) and waits for its answer, up to the configured
    /// attempts.
    fn exchange(&mut self, command: &Repr<'_>, seq: u16) -> Result<Answer, HandshakeError> {
        let kind = command.kind();
        let bytes = frame(command).map_err(|source| HandshakeError::Emit {
            address: self.address.clone(),
            command: kind,
            source,
        })?;
        for _ in 0..self.config.attempts {
            self.send(kind, &bytes)?;
            if let Some(answer) = self.await_answer(kind, seq)? {
                return Ok(answer);
            }
        }
        Err(HandshakeError::NoAnswer {
            address: self.address.clone(),
            command: kind,
            attempts: self.config.attempts,
        })
    }

    fn send(&mut self, command: Kind, bytes: &[u8]) -> Result<(), HandshakeError> {
        let failed = |source| HandshakeError::Write {
            address: self.address.clone(),
            command,
            source,
        };
        let writer = self.link.writer.as_mut().ok_or_else(|| {
            failed(io::Error::new(
                io::ErrorKind::Unsupported,
                "the link cannot be written",
            ))
        })?;
        writer
            .write_all(bytes)
            .and_then(|()| writer.flush())
            .map_err(failed)
    }

    /// Reads until the answer to `command` with `seq` comes or the answer timeout passes.
    fn await_answer(&mut self, command: Kind, seq: u16) -> Result<Option<Answer>, HandshakeError> {
        let deadline = Instant::now() + self.config.answer_timeout;
        let mut buf = [0u8; 1024];
        while Instant::now() < deadline {
            let n = match read_recorded(&mut self.link, &mut buf, self.capture) {
                Ok(Some((n, _))) => n,
                Ok(None) => continue,
                Err(source) => {
                    return Err(HandshakeError::Lost {
                        address: self.address.clone(),
                        command,
                        source,
                    });
                }
            };
            let (mut answer, early, flow) = (None, &mut self.early, &mut self.flow);
            self.decoder.feed(&buf[..n], |event| {
                let Event::Frame { repr, .. } = event else {
                    return;
                };
                // Only the samples after the acknowledgement of `start` are the stream's:
                // any before are a previous host's, before our `stop`.
                if let (true, Repr::Sample(s)) = (flow.frame(&repr), &repr) {
                    early.push(*s);
                } else if answer.is_none() {
                    answer = Answer::of(&repr, seq, command);
                }
            });
            if answer.is_some() {
                return Ok(answer);
            }
        }
        Ok(None)
    }

    /// The error for an answer to `command` that is not the one it needs.
    fn wrong(&self, command: Kind, answer: Answer) -> HandshakeError {
        match answer {
            Answer::Reply(code) => HandshakeError::Refused {
                address: self.address.clone(),
                command,
                code,
            },
            Answer::Identity(_) | Answer::Sensors(_) => HandshakeError::Unexpected {
                address: self.address.clone(),
                command,
            },
        }
    }
}

enum Answer {
    Identity(IdentityRepr),
    Sensors(Vec<SensorInfo>),
    Reply(ReplyCode),
}

impl Answer {
    /// The answer to command `kind` with `seq`, if `repr` is it.
    fn of(repr: &Repr<'_>, seq: u16, kind: Kind) -> Option<Answer> {
        match (repr, kind) {
            (Repr::Identity(i), Kind::Identify) if i.seq == seq => Some(Answer::Identity(*i)),
            (Repr::DeviceList(d), Kind::ListSensors) if d.seq == seq => {
                Some(Answer::Sensors(d.sensors.iter().collect()))
            }
            (Repr::Reply(r), _) if r.seq == seq && r.command == kind => {
                // A nack to identify or list_sensors is a reply too.
                if matches!(kind, Kind::Identify | Kind::ListSensors) && r.code == ReplyCode::Ack {
                    None
                } else {
                    Some(Answer::Reply(r.code))
                }
            }
            _ => None,
        }
    }
}

/// One read from the device, recorded into the capture if there is one: `Ok(Some((n, at)))`
/// for `n` bytes that came at `at`, `Ok(None)` for a read that timed out or was interrupted
/// (try again), `Err` when the device is gone.
pub(super) fn read_recorded(
    link: &mut Link,
    buf: &mut [u8],
    capture: &mut Option<CaptureWriter>,
) -> Result<Option<(usize, Instant)>, LinkLost> {
    match link.reader.read(buf) {
        Ok(0) => Err(LinkLost::EndOfStream),
        Ok(n) => {
            let at = Instant::now();
            // A capture that cannot be written does not stop the reader: the writer keeps
            // the failure, and the next flush reports it to the session.
            if let Some(c) = capture.as_mut() {
                let _ = c.write_at(at, &buf[..n]);
            }
            Ok(Some((n, at)))
        }
        Err(e)
            if matches!(
                e.kind(),
                io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
            ) =>
        {
            Ok(None)
        }
        Err(e) => Err(LinkLost::Read(e)),
    }
}
