//! The session's control socket, `control.sock` in the session directory: `contingency ctl`
//! writes one command line and reads one answer line, `ok: …` once the session has acted
//! or `error: …`; a client that sends more than one line at once is refused whole. The socket is owner-only (in an owner-only directory), listens only while
//! the session runs, and is removed at its end.
//!
//! A thread accepts connections and hands each command to the processing thread, which
//! acts between two samples and answers; the sample path never waits on a client.

use crate::session::control::{CONTROL_SOCKET, Command};
use crate::session::steering::Steering;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// The longest command line read, bytes.
const MAX_LINE: u64 = 4096;
/// How long a client may take to send its line.
const READ_TIMEOUT: Duration = Duration::from_secs(2);

/// The listening socket and its thread; closed and removed when dropped.
pub struct ControlSocket {
    path: PathBuf,
    /// The thread's listener, shut down to wake its `accept` at the end (a connection to
    /// `path` would not reach it once someone has removed the file).
    listener: UnixListener,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl ControlSocket {
    /// Listens on `dir/control.sock`; commands go to `steering`. A socket left by a
    /// session that crashed is replaced; one a running session answers on is refused.
    pub fn open(dir: &Path, steering: Steering) -> io::Result<ControlSocket> {
        let path = dir.join(CONTROL_SOCKET);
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
        let waker = listener.try_clone()?;
        let thread = std::thread::Builder::new()
            .name("control".into())
            .spawn(move || {
                for stream in listener.incoming() {
                    if thread_stop.load(Ordering::SeqCst) {
                        break;
                    }
                    if let Ok(stream) = stream {
                        serve(stream, &steering);
                    }
                }
            })?;
        Ok(ControlSocket {
            path,
            listener: waker,
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for ControlSocket {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Wakes the accepting thread, which then sees `stop`: on Linux a listening socket
        // shut down for reading fails every `accept`, the one waiting included.
        let _ = rustix::net::shutdown(&self.listener, rustix::net::Shutdown::Read);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
        let _ = std::fs::remove_file(&self.path);
    }
}

/// One client: its line read, the command handed on, the answer written back.
fn serve(stream: UnixStream, steering: &Steering) {
    let _ = stream.set_read_timeout(Some(READ_TIMEOUT));
    let _ = stream.set_write_timeout(Some(READ_TIMEOUT));
    let mut line = String::new();
    let mut reader = BufReader::new((&stream).take(MAX_LINE));
    let read = reader.read_line(&mut line);
    let outcome = match read {
        Err(e) => Err(format!("cannot read the command: {e}")),
        Ok(0) => return,
        // A second line sent with the first would be lost: neither is run.
        Ok(_) if !reader.buffer().is_empty() => Err(
            "more than one line: one command per connection (`contingency ctl` sends one); \
             nothing was done"
                .to_owned(),
        ),
        Ok(_) => match line.parse::<Command>() {
            Err(e) => Err(e.to_string()),
            Ok(command) => steering.ask(command).map_err(|e| e.to_string()),
        },
    };
    let reply = match outcome {
        Ok(done) => format!("ok: {done}\n"),
        Err(why) => format!("error: {why}\n"),
    };
    let _ = (&stream).write_all(reply.as_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::session::steering::SteeringInbox;

    /// A socket in a fresh directory of its own, and the inbox its commands go to.
    fn open_with_inbox(name: &str) -> (PathBuf, ControlSocket, SteeringInbox) {
        let dir = std::env::temp_dir().join(format!("control-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let inbox = SteeringInbox::new().unwrap();
        let socket = ControlSocket::open(&dir, inbox.handle()).unwrap();
        (dir.join(CONTROL_SOCKET), socket, inbox)
    }

    /// A socket in a fresh directory of its own.
    fn open(name: &str) -> (PathBuf, ControlSocket) {
        let (path, socket, _) = open_with_inbox(name);
        (path, socket)
    }

    #[test]
    fn two_lines_in_one_write_are_refused_whole() {
        let (path, socket, inbox) = open_with_inbox("two-lines");
        let mut client = UnixStream::connect(&path).unwrap();
        client.write_all(b"mark x\npause\n").unwrap();
        let mut answer = String::new();
        BufReader::new(&client).read_line(&mut answer).unwrap();
        assert!(answer.starts_with("error: more than one line"), "{answer}");
        assert_eq!(inbox.waiting().count(), 0, "a command was handed on");
        assert!(dropped(socket));
    }

    /// Drops `socket` on a thread of its own; whether that ended within a generous bound
    /// (a hang guard, not a timing).
    fn dropped(socket: ControlSocket) -> bool {
        let (done, ended) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            drop(socket);
            let _ = done.send(());
        });
        ended.recv_timeout(Duration::from_secs(20)).is_ok()
    }

    #[test]
    fn closing_removes_the_socket() {
        let (path, socket) = open("close");
        assert!(UnixStream::connect(&path).is_ok());
        assert!(dropped(socket));
        assert!(!path.exists());
    }

    #[test]
    fn the_session_ends_even_when_its_socket_file_was_removed() {
        let (path, socket) = open("removed");
        std::fs::remove_file(&path).unwrap();
        assert!(dropped(socket), "the control thread was never woken");
    }
}
