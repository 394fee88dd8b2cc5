//! Floats in CSV files as `Display` writes them: Rust's shortest round-trip decimal form
//! without an exponent (`3`, `7.58`, `59.99982452392578`), formatted on the stack so that
//! writing a row allocates nothing. The record's and the Q-table file's number form since
//! format 1 (csv's own float form would write `3.0`).

use serde::Serializer;
use std::fmt::{Display, Write};

/// Room for any number of the record (|x| < 10³⁰ with 17 significant digits); a longer
/// one is written through an allocation.
const ROOM: usize = 64;

/// A fixed buffer that `write!` fills.
struct Stack {
    buf: [u8; ROOM],
    len: usize,
}

impl Write for Stack {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let end = self.len + s.len();
        self.buf
            .get_mut(self.len..end)
            .ok_or(std::fmt::Error)?
            .copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

/// Serializes `value` in its `Display` form.
pub fn plain<S: Serializer, T: Display>(value: &T, serializer: S) -> Result<S::Ok, S::Error> {
    let mut stack = Stack {
        buf: [0; ROOM],
        len: 0,
    };
    match write!(stack, "{value}") {
        Ok(()) => {
            let text = std::str::from_utf8(&stack.buf[..stack.len]).unwrap_or_default();
            serializer.serialize_str(text)
        }
        Err(_) => serializer.collect_str(value),
    }
}

/// Serializes `Some(value)` as [`plain`] does, `None` as an empty field.
pub fn optional<S: Serializer, T: Display>(
    value: &Option<T>,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    match value {
        Some(v) => plain(v, serializer),
        None => serializer.serialize_none(),
    }
}
