//! What the experimenter can tell a running session: pause the contingency, resume it, mark
//! a moment with a note, rest the robot, end the session. The same commands come from
//! `contingency ctl` (a line on the session's control socket), from single keys on the
//! terminal running `run`, and, in a replay, from the record's `events.jsonl`.

use std::fmt;
use std::str::FromStr;

/// The session's control socket in its directory (`contingency ctl` writes to it).
pub const CONTROL_SOCKET: &str = "control.sock";

/// The longest note a mark takes, in characters.
pub const MARK_MAX_CHARS: usize = 1000;

/// A command of the experimenter's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    /// No reward kicks until `resume`; the open segment is cut short and not learned from.
    Pause,
    /// Rewards again; in the contingency phase a new segment begins at the same level.
    Resume,
    /// A note in `events.jsonl` at this moment of sensor time.
    Mark(String),
    /// Rest the robot now (a kick in flight is let finish); it wakes for the next kick.
    Rest,
    /// End the session as Ctrl-C does.
    End,
}

impl Command {
    /// The event it writes in `events.jsonl`.
    pub const fn event(&self) -> &'static str {
        match self {
            Command::Pause => "pause",
            Command::Resume => "resume",
            Command::Mark(_) => "mark",
            Command::Rest => "robot_rest",
            Command::End => "end_requested",
        }
    }

    /// The command an event of `events.jsonl` records, if it is one (`text` for a mark).
    pub fn of_event(event: &str, text: Option<&str>) -> Option<Command> {
        Some(match event {
            "pause" => Command::Pause,
            "resume" => Command::Resume,
            "mark" => Command::Mark(text?.to_owned()),
            "robot_rest" => Command::Rest,
            "end_requested" => Command::End,
            _ => return None,
        })
    }
}

/// A command line that is none.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CommandError {
    /// Not one of the five.
    #[error("unknown command {0:?}: expected pause, resume, mark TEXT, rest or end")]
    Unknown(String),
    /// `mark` without a note.
    #[error("mark needs a note: mark TEXT")]
    EmptyMark,
    /// A note too long for the record.
    #[error("a mark's note is at most {MARK_MAX_CHARS} characters, this one {0}")]
    LongMark(usize),
    /// Words after a command that takes none.
    #[error("{0} takes no argument")]
    Argument(&'static str),
    /// A control character (a newline, CR, NUL, ESC, tab, ...): each event of the record is
    /// one line, and reports show notes as text.
    #[error(
        "a mark's note may hold no control character: {shown:?} at character {at} (write it \
         on one line, as plain text)"
    )]
    ControlCharacter {
        /// Its position in the note, in characters from 1.
        at: usize,
        /// It, escaped.
        shown: String,
    },
}

impl FromStr for Command {
    type Err = CommandError;

    /// `pause`, `resume`, `mark TEXT…`, `rest` or `end` (surrounding blanks ignored).
    fn from_str(line: &str) -> Result<Command, CommandError> {
        let line = line.trim();
        let (word, rest) = line.split_once(char::is_whitespace).unwrap_or((line, ""));
        let rest = rest.trim();
        let bare = |command: Command, name: &'static str| {
            if rest.is_empty() {
                Ok(command)
            } else {
                Err(CommandError::Argument(name))
            }
        };
        match word {
            "pause" => bare(Command::Pause, "pause"),
            "resume" => bare(Command::Resume, "resume"),
            "rest" => bare(Command::Rest, "rest"),
            "end" => bare(Command::End, "end"),
            "mark" if rest.is_empty() => Err(CommandError::EmptyMark),
            "mark" => match (rest.chars().count(), crate::text::control_char(rest)) {
                (n, _) if n > MARK_MAX_CHARS => Err(CommandError::LongMark(n)),
                (_, Some((at, c))) => Err(CommandError::ControlCharacter {
                    at: at + 1,
                    shown: c.escape_default().to_string(),
                }),
                _ => Ok(Command::Mark(rest.to_owned())),
            },
            _ => Err(CommandError::Unknown(word.to_owned())),
        }
    }
}

impl fmt::Display for Command {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Command::Mark(text) => write!(f, "mark {text}"),
            other => f.write_str(match other {
                Command::Pause => "pause",
                Command::Resume => "resume",
                Command::Rest => "rest",
                _ => "end",
            }),
        }
    }
}

/// Why a session did not act on a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    /// Pause while paused.
    #[error("the session is already paused")]
    AlreadyPaused,
    /// Resume while not paused.
    #[error("the session is not paused")]
    NotPaused,
    /// Before the first sample.
    #[error("the session has had no sample yet")]
    NotStarted,
    /// After the protocol ended.
    #[error("the session is over")]
    Over,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_lines_parse_and_print_back() {
        for line in ["pause", "resume", "rest", "end", "mark infant fed"] {
            assert_eq!(line.parse::<Command>().unwrap().to_string(), line);
        }
        assert_eq!(
            "  mark   picked up  ".parse(),
            Ok(Command::Mark("picked up".into()))
        );
    }

    #[test]
    fn bad_command_lines_say_what_is_wrong() {
        assert_eq!("mark".parse::<Command>(), Err(CommandError::EmptyMark));
        assert_eq!(
            "pause now".parse::<Command>(),
            Err(CommandError::Argument("pause"))
        );
        assert_eq!(
            "stop".parse::<Command>(),
            Err(CommandError::Unknown("stop".into()))
        );
        for line in ["mark red\u{1b}[31m", "mark a\tb", "mark nul\0"] {
            let refused = line.parse::<Command>();
            assert!(
                matches!(refused, Err(CommandError::ControlCharacter { .. })),
                "{line:?}: {refused:?}"
            );
        }
        let long = format!("mark {}", "x".repeat(MARK_MAX_CHARS + 1));
        assert_eq!(
            long.parse::<Command>(),
            Err(CommandError::LongMark(MARK_MAX_CHARS + 1))
        );
    }

    #[test]
    fn every_command_is_read_back_from_its_event() {
        for c in [
            Command::Pause,
            Command::Resume,
            Command::Mark("x".into()),
            Command::Rest,
            Command::End,
        ] {
            let text = match &c {
                Command::Mark(t) => Some(t.as_str()),
                _ => None,
            };
            assert_eq!(Command::of_event(c.event(), text), Some(c));
        }
    }
}
