//! The experimenter's way into a running session: a [`Steering`] handle that the session's
//! inbox ([`SteeringInbox`]) hands out to the control socket, the terminal's keys and the
//! dashboard. A command asked through a handle is carried out by the processing thread
//! between two samples, which answers what it did ([`Acted`]) or why not ([`NotActed`]);
//! the sample path never waits on a client.

use super::control::{Command, Refused};
use super::phases::Phase;
use contingency_drivers::wake::Wake;
use std::sync::{Arc, mpsc};
use std::time::Duration;

/// How long the session may take to act.
const ACT_TIMEOUT: Duration = Duration::from_secs(5);

/// What a session did on a command.
#[derive(Debug, Clone, PartialEq)]
pub struct Acted {
    /// The event it recorded (`pause`, `mark`, ...).
    pub event: &'static str,
    /// Sensor time since the first sample, s.
    pub elapsed_s: f64,
    /// The phase it was in.
    pub phase: Phase,
}

impl std::fmt::Display for Acted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} at {:.1} s of sensor time, {}",
            self.event,
            self.elapsed_s,
            self.phase.name()
        )
    }
}

/// Why a command was not carried out.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NotActed {
    /// The session refused it.
    #[error(transparent)]
    Refused(#[from] Refused),
    /// The session no longer takes commands.
    #[error("the session is ending")]
    Ending,
    /// It took the command but did not answer in time.
    #[error("the session did not answer in {} s", ACT_TIMEOUT.as_secs())]
    Timeout,
    /// It ended before answering.
    #[error("the session ended")]
    Ended,
}

/// A command and where its answer goes.
pub struct Request {
    /// The command.
    pub command: Command,
    answer: mpsc::Sender<Result<Acted, NotActed>>,
}

impl Request {
    /// Answers: what the session did, or why it did not.
    pub fn answer(self, outcome: Result<Acted, NotActed>) {
        let _ = self.answer.send(outcome);
    }
}

/// A handle that commands a running session (cloned for each way in).
#[derive(Clone)]
pub struct Steering {
    requests: mpsc::Sender<Request>,
    processing: Arc<Wake>,
}

impl Steering {
    /// Hands `command` to the processing thread and waits for its answer.
    pub fn ask(&self, command: Command) -> Result<Acted, NotActed> {
        let (answer, answered) = mpsc::channel();
        self.requests
            .send(Request { command, answer })
            .map_err(|_| NotActed::Ending)?;
        self.processing.wake();
        match answered.recv_timeout(ACT_TIMEOUT) {
            Ok(outcome) => outcome,
            Err(mpsc::RecvTimeoutError::Timeout) => Err(NotActed::Timeout),
            Err(mpsc::RecvTimeoutError::Disconnected) => Err(NotActed::Ended),
        }
    }
}

/// The session's end: the requests, and the processing thread's wake that every handle (and
/// every device thread) rings.
pub struct SteeringInbox {
    requests: mpsc::Receiver<Request>,
    handle: Steering,
}

impl SteeringInbox {
    /// An inbox with its processing thread's wake.
    pub fn new() -> std::io::Result<SteeringInbox> {
        let (requests, inbox) = mpsc::channel();
        Ok(SteeringInbox {
            requests: inbox,
            handle: Steering {
                requests,
                processing: Arc::new(Wake::new()?),
            },
        })
    }

    /// A handle for one more way in.
    pub fn handle(&self) -> Steering {
        self.handle.clone()
    }

    /// The processing thread's wake.
    pub fn processing(&self) -> &Arc<Wake> {
        &self.handle.processing
    }

    /// The requests waiting, without waiting for more.
    pub fn waiting(&self) -> mpsc::TryIter<'_, Request> {
        self.requests.try_iter()
    }
}
