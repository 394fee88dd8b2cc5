//! The session's control socket, `control.sock` in the session directory: `contingency ctl`
//! writes one command line and reads one answer line, `ok: …` once the session has acted
//! or `error: …`. The socket is owner-only (in an owner-only directory), listens only while
//! the session runs, and is removed at its end.
//!
//! A thread accepts connections and hands each command to the processing thread, which
//! acts between two samples and answers; the sample path never waits on a client.

use crate::session::control::Command;
use contingency_drivers::wake::Wake;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

/// The socket's name in the session directory.
pub const SOCKET: &str = "control.sock";
/// The longest command line read, bytes.
const MAX_LINE: u64 = 4096;
/// How long a client may take to send its line.
const READ_TIMEOUT: Duration = Duration::from_secs(2);
/// How long the session may take to act.
const ACT_TIMEOUT: Duration = Duration::from_secs(5);

/// A command from the experimenter and where its answer goes.
pub struct Request {
    /// The command.
    pub command: Command,
    answer: mpsc::Sender<Result<String, String>>,
}

impl Request {
    /// A request whose answer goes to `answer`.
    pub fn new(command: Command, answer: mpsc::Sender<Result<String, String>>) -> Request {
        Request { command, answer }
    }

    /// Answers: what the session did, or why it did not.
    pub fn answer(self, outcome: Result<String, String>) {
        let _ = self.answer.send(outcome);
    }
}

/// The listening socket and its thread; closed and removed when dropped.
pub struct ControlSocket {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl ControlSocket {
    /// Listens on `dir/control.sock`; commands go to `requests`, and `processing` is woken
    /// for each. A socket left by a session that crashed is replaced; one a running session
    /// answers on is refused.
    pub fn open(
        dir: &Path,
        requests: mpsc::Sender<Request>,
        processing: Arc<Wake>,
    ) -> io::Result<ControlSocket> {
        let path = dir.join(SOCKET);
        if UnixStream::connect(&path).is_ok() {
            return Err(io::Error::new(
                io::ErrorKind::AddrInUse,
                format!("another session runs in {}", dir.display()),
            ));
        }
        let _ = std::fs::remove_file(&path);
        let listener = UnixListener::bind(&path)?;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600))?;
        let stop = Arc::new(AtomicBool::new(false));
        let thread_stop = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("control".into())
            .spawn(move || {
                for stream in listener.incoming() {
                    if thread_stop.load(Ordering::SeqCst) {
                        break;
                    }
                    if let Ok(stream) = stream {
                        serve(stream, &requests, &processing);
                    }
                }
            })?;
        Ok(ControlSocket {
            path,
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for ControlSocket {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Wakes the accepting thread, which then sees `stop`.
        let _ = UnixStream::connect(&self.path);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
        let _ = std::fs::remove_file(&self.path);
    }
}

/// One client: its line read, the command handed on, the answer written back.
fn serve(stream: UnixStream, requests: &mpsc::Sender<Request>, processing: &Arc<Wake>) {
    let _ = stream.set_read_timeout(Some(READ_TIMEOUT));
    let _ = stream.set_write_timeout(Some(READ_TIMEOUT));
    let mut line = String::new();
    let read = BufReader::new((&stream).take(MAX_LINE)).read_line(&mut line);
    let outcome = match read {
        Err(e) => Err(format!("cannot read the command: {e}")),
        Ok(0) => return,
        Ok(_) => match line.parse::<Command>() {
            Err(e) => Err(e.to_string()),
            Ok(command) => ask(command, requests, processing),
        },
    };
    let reply = match outcome {
        Ok(done) => format!("ok: {done}\n"),
        Err(why) => format!("error: {why}\n"),
    };
    let _ = (&stream).write_all(reply.as_bytes());
}

/// Hands `command` to the processing thread and waits for its answer (the socket's and the
/// dashboard's way in).
pub fn ask(
    command: Command,
    requests: &mpsc::Sender<Request>,
    processing: &Arc<Wake>,
) -> Result<String, String> {
    let (answer, answered) = mpsc::channel();
    requests
        .send(Request::new(command, answer))
        .map_err(|_| "the session is ending".to_owned())?;
    processing.wake();
    match answered.recv_timeout(ACT_TIMEOUT) {
        Ok(outcome) => outcome,
        Err(mpsc::RecvTimeoutError::Timeout) => Err("the session did not answer in 5 s".into()),
        Err(mpsc::RecvTimeoutError::Disconnected) => Err("the session ended".into()),
    }
}
