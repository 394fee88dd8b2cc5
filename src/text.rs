//! Text from outside the program (the experimenter's marks, names in a record) made safe for
//! the line, the markup or the terminal it is written into.

use std::borrow::Cow;

/// The first control character of `text` (newline, CR, NUL, ESC, tab, DEL, ...) and its
/// position in characters, if it has one.
pub fn control_char(text: &str) -> Option<(usize, char)> {
    text.chars().enumerate().find(|(_, c)| c.is_control())
}

/// `text` with every control character written as its escape (`\n`, `\u{1b}`), so that it
/// shows what it was and cannot break a line, the markup around it or a terminal.
pub fn printable(text: &str) -> Cow<'_, str> {
    if control_char(text).is_none() {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_found_and_shown_escaped() {
        assert_eq!(control_char("fed"), None);
        assert_eq!(control_char("a\nb"), Some((1, '\n')));
        assert_eq!(
            printable("\u{1b}[31mred\u{7}\0"),
            "\\u{1b}[31mred\\u{7}\\u{0}"
        );
        assert_eq!(printable("line1\nline2"), "line1\\nline2");
        assert!(matches!(printable("plain"), Cow::Borrowed("plain")));
    }
}
