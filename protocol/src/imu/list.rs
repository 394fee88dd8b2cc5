//! Variable-length lists inside payloads, without copying or allocating.

use core::fmt;

/// A fixed-size record that repeats inside a payload.
pub trait WireEntry: Copy {
    /// Bytes per entry on the wire.
    const LEN: usize;
    /// Reads one entry from exactly [`WireEntry::LEN`] bytes.
    fn read(bytes: &[u8]) -> Self;
    /// Writes one entry into exactly [`WireEntry::LEN`] bytes.
    fn write(&self, bytes: &mut [u8]);
}

/// A list of entries that is either still the payload's bytes (after parsing) or a slice of
/// values (for emitting). Both compare, print and iterate alike, so parsed and built frames are
/// interchangeable and a parse needs no allocation.
#[derive(Clone, Copy)]
pub enum List<'a, T> {
    /// Entries as they stand on the wire; the length is a multiple of `T::LEN`.
    Wire(&'a [u8]),
    /// Entries as values.
    Items(&'a [T]),
}

impl<'a, T: WireEntry> List<'a, T> {
    /// Number of entries.
    pub fn len(&self) -> usize {
        match self {
            List::Wire(bytes) => bytes.len() / T::LEN,
            List::Items(items) => items.len(),
        }
    }

    /// Whether the list has no entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The entries in order.
    pub fn iter(&self) -> impl Iterator<Item = T> + 'a {
        let (wire, items): (&'a [u8], &'a [T]) = match *self {
            List::Wire(bytes) => (bytes, &[]),
            List::Items(items) => (&[], items),
        };
        wire.chunks_exact(T::LEN)
            .map(T::read)
            .chain(items.iter().copied())
    }

    /// Bytes the entries take on the wire.
    pub fn wire_len(&self) -> usize {
        self.len() * T::LEN
    }

    /// Writes the entries into `out`, which holds exactly [`List::wire_len`] bytes.
    pub fn write(&self, out: &mut [u8]) {
        for (entry, chunk) in self.iter().zip(out.chunks_exact_mut(T::LEN)) {
            entry.write(chunk);
        }
    }
}

impl<T: WireEntry + PartialEq> PartialEq for List<'_, T> {
    fn eq(&self, other: &Self) -> bool {
        self.len() == other.len() && self.iter().eq(other.iter())
    }
}

impl<T: WireEntry + fmt::Debug> fmt::Debug for List<'_, T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

#[cfg(feature = "serde")]
impl<T: WireEntry + serde::Serialize> serde::Serialize for List<'_, T> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.iter())
    }
}

impl WireEntry for u16 {
    const LEN: usize = 2;
    fn read(bytes: &[u8]) -> u16 {
        u16::from_le_bytes([bytes[0], bytes[1]])
    }
    fn write(&self, bytes: &mut [u8]) {
        bytes.copy_from_slice(&self.to_le_bytes());
    }
}
