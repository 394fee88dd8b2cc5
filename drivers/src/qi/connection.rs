//! One qi connection over any byte stream: calls out, replies matched back by id.
//!
//! A reader thread feeds the protocol crate's [`MessageDecoder`] and hands each Reply, Error
//! or Canceled to the call waiting for its id. When the stream ends or fails, every pending
//! call fails with [`CallError::Disconnected`] at once, and so does every later call, so a
//! caller never waits out a timeout on a dead link.

use crate::link::LinkWriter;
use contingency_protocol::qi::{
    DEFAULT_MAX_PAYLOAD, Event, Flags, HEADER_LEN, HeaderRepr, Limits, MessageDecoder, MessageType,
    Type, Value, error_message,
};
use std::collections::HashMap;
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

/// What a call's target is: service, object, action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Target {
    /// Service id.
    pub service: u32,
    /// Object id.
    pub object: u32,
    /// Action id.
    pub action: u32,
}

impl std::fmt::Display for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}.{}", self.service, self.object, self.action)
    }
}

/// Why a connection ended.
#[derive(Debug, Clone, thiserror::Error)]
pub enum LinkEnded {
    /// The peer closed it.
    #[error("the peer closed the connection")]
    PeerClosed,
    /// This side closed it.
    #[error("closed")]
    Closed,
    /// A read failed.
    #[error("read failed: {0}")]
    Read(#[source] Arc<std::io::Error>),
    /// A write failed (and the connection was closed).
    #[error("write failed: {0}")]
    Write(#[source] Arc<std::io::Error>),
    /// The reader thread could not be started.
    #[error("could not start the reader thread")]
    NoReader,
}

/// Why a call did not return a value.
#[derive(Debug, Clone, thiserror::Error)]
pub enum CallError {
    /// The peer answered with an Error message.
    #[error("{what} failed on the robot: {message}")]
    Remote {
        /// The method, as `name(signature)` or its target.
        what: String,
        /// The peer's message.
        message: String,
    },
    /// The peer cancelled the call.
    #[error("{what} was cancelled by the robot")]
    Canceled {
        /// The method.
        what: String,
    },
    /// No answer in time.
    #[error("{what}: no answer within {timeout:?}")]
    Timeout {
        /// The method.
        what: String,
        /// The call's timeout.
        timeout: Duration,
    },
    /// The connection is gone (before or during the call).
    #[error("{what}: connection to {endpoint} lost: {reason}")]
    Disconnected {
        /// The method.
        what: String,
        /// The peer.
        endpoint: String,
        /// What ended it.
        reason: LinkEnded,
    },
    /// The answer's payload is not what the method returns.
    #[error("{what}: reply does not decode as {signature}: {error}")]
    BadReply {
        /// The method.
        what: String,
        /// The expected return signature.
        signature: String,
        /// Why.
        error: String,
    },
}

/// The answer to a call, as the reader thread hands it over.
enum Answer {
    Reply(Vec<u8>),
    Error(Vec<u8>),
    Canceled,
    Gone(LinkEnded),
}

/// State shared by callers and the reader thread.
struct Shared {
    pending: HashMap<u32, SyncSender<Answer>>,
    /// Why the connection ended, once it has.
    closed: Option<LinkEnded>,
}

fn lock(m: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    // A panic elsewhere must not stop the robot from being told to rest.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The writing half, shared by the connection and its armed calls.
type SharedWriter = Arc<Mutex<Box<dyn LinkWriter>>>;

/// A live qi connection.
pub struct Connection {
    endpoint: String,
    writer: SharedWriter,
    shared: Arc<Mutex<Shared>>,
    next_id: AtomicU32,
    close: Arc<dyn Fn() + Send + Sync>,
    /// Set when closing, for readers that wake up by timeout (serial ports).
    stop: Arc<AtomicBool>,
    reader: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Connection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Connection")
            .field("endpoint", &self.endpoint)
            .finish_non_exhaustive()
    }
}

impl Connection {
    /// A connection over any byte stream (a pty, a pipe): `reader` and `writer` are its two
    /// halves and `close` makes the reader return (end of stream). A reader that times out
    /// instead of blocking (a serial port) is fine: the reader thread checks for closing at
    /// each timeout.
    pub fn over(
        endpoint: String,
        reader: Box<dyn Read + Send>,
        writer: Box<dyn LinkWriter>,
        close: Box<dyn Fn() + Send + Sync>,
    ) -> Connection {
        let shared = Arc::new(Mutex::new(Shared {
            pending: HashMap::new(),
            closed: None,
        }));
        let thread_shared = Arc::clone(&shared);
        let stop = Arc::new(AtomicBool::new(false));
        let thread_stop = Arc::clone(&stop);
        let reader = std::thread::Builder::new()
            .name("qi-reader".into())
            .spawn(move || read_loop(reader, &thread_shared, &thread_stop))
            .ok();
        if reader.is_none() {
            lock(&shared).closed = Some(LinkEnded::NoReader);
        }
        Connection {
            endpoint,
            writer: Arc::new(Mutex::new(writer)),
            shared,
            next_id: AtomicU32::new(1),
            close: Arc::from(close),
            stop,
            reader,
        }
    }

    /// The peer, as given.
    pub fn endpoint(&self) -> &str {
        &self.endpoint
    }

    /// Sends a Call to `target` with `payload` and waits up to `timeout` for its answer;
    /// returns the Reply's payload. `what` names the method in errors.
    pub fn call_raw(
        &self,
        target: Target,
        payload: &[u8],
        timeout: Duration,
        what: &str,
    ) -> Result<Vec<u8>, CallError> {
        let mut call = self.arm(target, payload, what)?;
        call.send()?;
        call.wait(timeout)
    }

    /// A Call to `target` with `payload`, registered and encoded now, sent later by
    /// [`ArmedCall::send`] (one write, nothing allocated: from a thread that must not wait),
    /// its answer taken by [`ArmedCall::wait`]. `what` names the method in errors.
    pub fn arm(&self, target: Target, payload: &[u8], what: &str) -> Result<ArmedCall, CallError> {
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let (tx, rx) = mpsc::sync_channel(1);
        {
            let mut shared = lock(&self.shared);
            if let Some(reason) = &shared.closed {
                return Err(self.gone(what, reason.clone()));
            }
            shared.pending.insert(id, tx);
        }
        let header = HeaderRepr {
            id,
            size: u32::try_from(payload.len()).unwrap_or(u32::MAX),
            kind: MessageType::Call,
            flags: Flags::empty(),
            service: target.service,
            object: target.object,
            action: target.action,
        };
        let mut message = Vec::with_capacity(HEADER_LEN + payload.len());
        message.extend_from_slice(&header.to_bytes());
        message.extend_from_slice(payload);
        Ok(ArmedCall {
            id,
            message,
            written: 0,
            rx,
            writer: Arc::clone(&self.writer),
            shared: Arc::clone(&self.shared),
            close: Arc::clone(&self.close),
            endpoint: self.endpoint.clone(),
            what: what.to_owned(),
        })
    }

    /// Calls with `args` encoded back to back and decodes the Reply as `returns`.
    pub fn call(
        &self,
        target: Target,
        args: &[Value],
        returns: &Type,
        timeout: Duration,
        what: &str,
    ) -> Result<Value, CallError> {
        let mut payload = Vec::new();
        for a in args {
            a.encode(&mut payload);
        }
        let reply = self.call_raw(target, &payload, timeout, what)?;
        Value::decode(returns, &reply, &Limits::default()).map_err(|e| CallError::BadReply {
            what: what.to_owned(),
            signature: returns.to_string(),
            error: e.to_string(),
        })
    }

    /// Why the connection ended, once it has (its reader saw the peer close or the link
    /// fail): a caller that is not calling (a robot between kicks) learns it here.
    pub fn ended(&self) -> Option<CallError> {
        let reason = lock(&self.shared).closed.clone()?;
        Some(self.gone("the connection", reason))
    }

    fn gone(&self, what: &str, reason: LinkEnded) -> CallError {
        CallError::Disconnected {
            what: what.to_owned(),
            endpoint: self.endpoint.clone(),
            reason,
        }
    }
}

/// A call registered with its connection and encoded, waiting to be sent (see
/// [`Connection::arm`]). Dropped unsent or unanswered, it unregisters itself.
pub struct ArmedCall {
    id: u32,
    message: Vec<u8>,
    /// Bytes of `message` written so far.
    written: usize,
    rx: mpsc::Receiver<Answer>,
    writer: SharedWriter,
    shared: Arc<Mutex<Shared>>,
    close: Arc<dyn Fn() + Send + Sync>,
    endpoint: String,
    what: String,
}

impl std::fmt::Debug for ArmedCall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArmedCall")
            .field("id", &self.id)
            .field("what", &self.what)
            .finish_non_exhaustive()
    }
}

/// How far [`ArmedCall::try_send`] got.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SendProgress {
    /// The whole Call is written.
    Sent,
    /// The link took only part of it (or the writer was busy): [`ArmedCall::finish_send`]
    /// writes the rest, on a thread that may wait.
    Partial,
}

impl ArmedCall {
    /// Writes the call: one write under the writer's lock, which nothing else holds while a
    /// session's kick is armed; no allocation. A failed write closes the connection.
    pub fn send(&mut self) -> Result<(), CallError> {
        self.finish_send()
    }

    /// Writes what the link takes of the call now, without waiting for the writer's lock or
    /// for room on the link (a robot that stopped reading cannot stall the caller); no
    /// allocation. A failed write closes the connection.
    pub fn try_send(&mut self) -> Result<SendProgress, CallError> {
        let written = match self.writer.try_lock() {
            Ok(mut w) => w.try_write(&self.message[self.written..]),
            Err(std::sync::TryLockError::Poisoned(p)) => {
                p.into_inner().try_write(&self.message[self.written..])
            }
            Err(std::sync::TryLockError::WouldBlock) => Ok(0),
        };
        self.written += written.map_err(|e| self.failed(e))?;
        Ok(if self.written == self.message.len() {
            SendProgress::Sent
        } else {
            SendProgress::Partial
        })
    }

    /// Writes the rest of the call, waiting as long as the link needs.
    pub fn finish_send(&mut self) -> Result<(), CallError> {
        let written = {
            let mut w = self.writer.lock().unwrap_or_else(PoisonError::into_inner);
            w.write_all(&self.message[self.written..])
                .and_then(|()| w.flush())
        };
        written.map_err(|e| self.failed(e))?;
        self.written = self.message.len();
        Ok(())
    }

    fn failed(&self, e: std::io::Error) -> CallError {
        (self.close)();
        self.gone(LinkEnded::Write(Arc::new(e)))
    }

    /// Waits up to `timeout` for the answer; returns the Reply's payload.
    pub fn wait(self, timeout: Duration) -> Result<Vec<u8>, CallError> {
        let what = self.what.clone();
        match self.rx.recv_timeout(timeout) {
            Ok(Answer::Reply(payload)) => Ok(payload),
            Ok(Answer::Error(payload)) => Err(CallError::Remote {
                what,
                message: error_message(&payload),
            }),
            Ok(Answer::Canceled) => Err(CallError::Canceled { what }),
            Ok(Answer::Gone(reason)) => Err(self.gone(reason)),
            Err(RecvTimeoutError::Timeout) => Err(CallError::Timeout { what, timeout }),
            Err(RecvTimeoutError::Disconnected) => {
                let reason = lock(&self.shared).closed.clone();
                Err(self.gone(reason.unwrap_or(LinkEnded::Closed)))
            }
        }
    }

    fn gone(&self, reason: LinkEnded) -> CallError {
        CallError::Disconnected {
            what: self.what.clone(),
            endpoint: self.endpoint.clone(),
            reason,
        }
    }
}

impl Drop for ArmedCall {
    fn drop(&mut self) {
        lock(&self.shared).pending.remove(&self.id);
    }
}

impl Drop for Connection {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        (self.close)();
        if let Some(reader) = self.reader.take() {
            let _ = reader.join();
        }
    }
}

/// Reads qi messages from `reader` until it ends, fails, or `stop` is set (checked when a
/// read times out, as a serial port's do), handing each to `on_message`. Returns why it
/// ended. The one read loop of the robot client and of the simulator's fake NAO.
pub fn read_messages(
    reader: &mut dyn Read,
    stop: &AtomicBool,
    mut on_message: impl FnMut(HeaderRepr, &[u8]),
) -> LinkEnded {
    let mut decoder = MessageDecoder::new(DEFAULT_MAX_PAYLOAD);
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        let n = match reader.read(&mut buf) {
            Ok(0) => return LinkEnded::PeerClosed,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                if stop.load(Ordering::SeqCst) {
                    return LinkEnded::Closed;
                }
                continue;
            }
            Err(e) => return LinkEnded::Read(Arc::new(e)),
        };
        decoder.push(&buf[..n]);
        while let Some(event) = decoder.next_event() {
            if let Event::Message {
                header, payload, ..
            } = event
            {
                on_message(header, payload);
            }
        }
    }
}

fn read_loop(mut reader: Box<dyn Read + Send>, shared: &Mutex<Shared>, stop: &AtomicBool) {
    let reason = read_messages(&mut reader, stop, |header, payload| {
        let answer = match header.kind {
            MessageType::Reply => Answer::Reply(payload.to_vec()),
            MessageType::Error => Answer::Error(payload.to_vec()),
            MessageType::Canceled => Answer::Canceled,
            _ => return,
        };
        if let Some(tx) = lock(shared).pending.remove(&header.id) {
            let _ = tx.try_send(answer);
        }
    });
    let mut s = lock(shared);
    for (_, tx) in s.pending.drain() {
        let _ = tx.try_send(Answer::Gone(reason.clone()));
    }
    s.closed = Some(reason);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transport::Address;

    #[test]
    fn a_peer_that_stops_reading_cannot_block_a_try_send() {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let address = Address::Tcp(listener.local_addr().unwrap().to_string());
        let link = address.open(Duration::from_secs(1)).unwrap();
        // Accepted, and never read from.
        let (_peer, _) = listener.accept().unwrap();
        let writer = link.writer.unwrap();
        let connection = Connection::over("peer".into(), link.reader, writer, link.close);
        let target = Target {
            service: 2,
            object: 1,
            action: 100,
        };
        // Far more than the socket buffers hold: a blocking write would wait forever.
        let payload = vec![0u8; 64 << 20];
        let mut call = connection.arm(target, &payload, "big").unwrap();
        assert_eq!(call.try_send().unwrap(), SendProgress::Partial);
        assert_eq!(call.try_send().unwrap(), SendProgress::Partial);
    }
}
