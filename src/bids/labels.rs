//! BIDS labels (the `sub-`, `ses-` and `task-` entities' values): letters and digits only,
//! so that a file name splits back into its entities.

use std::fmt;

/// The longest label, bytes: the subject's, session's and task's with the rest of a motion
/// file's name stay within a file name's 255 bytes.
const MAX_LEN: usize = 64;

/// A label BIDS accepts.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Label(String);

/// Text that is no BIDS label.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} `{text}` is not a BIDS label: {problem}{hint}")]
pub struct LabelError {
    /// Where it came from: the option, or the record's key.
    pub what: String,
    /// The text.
    pub text: String,
    /// What is wrong with it.
    pub problem: &'static str,
    /// What to do instead.
    pub hint: &'static str,
}

impl Label {
    /// `text` as a label; `what` names where it came from in the error.
    pub fn new(what: &str, text: &str) -> Result<Label, LabelError> {
        Self::checked(what, text, "")
    }

    /// An infant's id as its subject label; the error says to name one with `--subject`.
    pub fn of_infant(what: &str, infant: &str) -> Result<Label, LabelError> {
        Self::checked(what, infant, "; name the subject with --subject")
    }

    fn checked(what: &str, text: &str, hint: &'static str) -> Result<Label, LabelError> {
        let problem = if text.is_empty() || !text.bytes().all(|b| b.is_ascii_alphanumeric()) {
            "letters and digits only (A–Z, a–z, 0–9)"
        } else if text.len() > MAX_LEN {
            "at most 64 letters and digits (a file name holds three labels in its 255 bytes)"
        } else {
            return Ok(Label(text.to_owned()));
        };
        Err(LabelError {
            what: what.to_owned(),
            text: text.to_owned(),
            problem,
            hint,
        })
    }

    /// The label.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The session label numbered `n`: `01`, `02`, … (two digits at least, so that a
    /// listing sorts them until the hundredth).
    pub fn numbered(n: u32) -> Label {
        Label(format!("{n:02}"))
    }
}

impl fmt::Display for Label {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_label_is_letters_and_digits() {
        assert_eq!(
            Label::new("--task", "contingency").unwrap().as_str(),
            "contingency"
        );
        for bad in ["", "U-07", "U_07", "a b", "ü"] {
            let e = Label::new("--subject", bad).unwrap_err();
            assert!(e.to_string().contains(&format!("--subject `{bad}`")), "{e}");
        }
        let e = Label::of_infant("infant of S/session.toml", "U-07").unwrap_err();
        assert!(
            e.to_string().ends_with("name the subject with --subject"),
            "{e}"
        );
    }

    #[test]
    fn numbered_labels_sort_until_the_hundredth() {
        assert_eq!(Label::numbered(3).as_str(), "03");
        assert_eq!(Label::numbered(120).as_str(), "120");
    }
}
