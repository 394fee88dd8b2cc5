//! Single keys on the terminal running `run`, when standard input is one and the status
//! line shows: the same commands as `contingency ctl`, listed in the status line. Keys are
//! read without echo or Enter (the terminal's settings are put back at the session's end);
//! `m` asks for the mark's note on a line of its own.

use crate::session::control::Command;
use crate::session::steering::{NotActed, Steering};
use nix::sys::termios::{self, LocalFlags, SetArg, Termios};
use std::io::{self, BufRead, IsTerminal, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};

/// Standard input's descriptor (nix 0.26 takes raw descriptors).
const STDIN: i32 = 0;

/// The keys, as the status line lists them.
pub const KEYS: &str = "p pause · r resume · m mark · s rest robot · q end";

/// Set while the experimenter types a mark's note: the status line is not redrawn over it.
pub static TYPING: AtomicBool = AtomicBool::new(false);

/// The terminal's settings before the session; put back when dropped.
pub struct Keys {
    saved: Termios,
}

impl Drop for Keys {
    fn drop(&mut self) {
        let _ = termios::tcsetattr(STDIN, SetArg::TCSANOW, &self.saved);
    }
}

/// Reads keys from standard input, if it is a terminal and `status` is shown, as commands
/// to `steering`; `None` otherwise. The reading thread ends with the process.
pub fn listen(status: bool, steering: Steering) -> Option<Keys> {
    if !status || !io::stdin().is_terminal() {
        return None;
    }
    let saved = termios::tcgetattr(STDIN).ok()?;
    set_keys_mode(&saved, true).ok()?;
    let keys = Keys {
        saved: saved.clone(),
    };
    let spawned = std::thread::Builder::new()
        .name("keys".into())
        .spawn(move || read_keys(&saved, &steering));
    spawned.ok().map(|_| keys)
}

/// Single keys without echo (`on`), or the terminal as it was.
fn set_keys_mode(saved: &Termios, on: bool) -> nix::Result<()> {
    let mut mode = saved.clone();
    if on {
        mode.local_flags
            .remove(LocalFlags::ICANON | LocalFlags::ECHO);
    }
    termios::tcsetattr(STDIN, SetArg::TCSANOW, &mode)
}

fn read_keys(saved: &Termios, steering: &Steering) {
    let mut byte = [0u8; 1];
    while io::stdin().read_exact(&mut byte).is_ok() {
        let command = match byte[0] {
            b'p' => Command::Pause,
            b'r' => Command::Resume,
            b's' => Command::Rest,
            b'q' => Command::End,
            b'm' => match read_note(saved).map(|text| format!("mark {text}").parse()) {
                Some(Ok(mark)) => mark,
                Some(Err(e)) => {
                    let _ = writeln!(io::stderr(), "\r\x1b[2Knot marked: {e}");
                    continue;
                }
                None => continue,
            },
            _ => continue,
        };
        let said = match steering.ask(command) {
            Ok(done) => done.to_string(),
            Err(NotActed::Ending | NotActed::Ended) => return,
            Err(why) => format!("not done: {why}"),
        };
        let _ = writeln!(io::stderr(), "\r\x1b[2K{said}");
    }
}

/// The mark's note, typed on a line with echo (`None` if empty).
fn read_note(saved: &Termios) -> Option<String> {
    TYPING.store(true, Ordering::SeqCst);
    let _ = set_keys_mode(saved, false);
    let _ = write!(io::stderr(), "\r\x1b[2Kmark: ");
    let mut line = String::new();
    let read = io::stdin().lock().read_line(&mut line);
    let _ = set_keys_mode(saved, true);
    TYPING.store(false, Ordering::SeqCst);
    let text = line.trim();
    (read.is_ok() && !text.is_empty()).then(|| text.to_owned())
}
