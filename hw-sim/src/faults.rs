//! Seeded fault injection on byte streams.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Flips random bytes of a stream at a per-byte rate.
///
/// Each byte is hit independently with probability `rate`; a hit XORs it with a random
/// non-zero mask, so a hit always changes the byte. The same seed and rate damage the same
/// positions of the same stream, however it is cut into calls.
#[derive(Debug, Clone)]
pub struct ByteCorruptor {
    rng: ChaCha8Rng,
    rate: f64,
    hits: u64,
}

impl ByteCorruptor {
    /// A corruptor hitting bytes with probability `rate` (clamped to 0..=1), seeded by `seed`.
    pub fn new(rate: f64, seed: u64) -> ByteCorruptor {
        ByteCorruptor {
            rng: ChaCha8Rng::seed_from_u64(seed),
            rate: if rate.is_nan() {
                0.0
            } else {
                rate.clamp(0.0, 1.0)
            },
            hits: 0,
        }
    }

    /// Damages `bytes` in place.
    pub fn apply(&mut self, bytes: &mut [u8]) {
        if self.rate == 0.0 {
            return;
        }
        for byte in bytes {
            if self.rng.random_bool(self.rate) {
                *byte ^= self.rng.random_range(1..=255u8);
                self.hits += 1;
            }
        }
    }

    /// Bytes damaged so far.
    pub fn hits(&self) -> u64 {
        self.hits
    }
}

/// Link faults beyond flipped bytes: bytes dropped from the stream and random bytes inserted
/// into it, each at its own per-byte rate, from one seeded stream, together with flips.
///
/// Draws are made only for the faults whose rate is above 0, so a flips-only configuration
/// damages exactly the bytes a [`ByteCorruptor`] with the same seed does.
#[derive(Debug, Clone)]
pub struct LinkFaults {
    rng: ChaCha8Rng,
    flip: f64,
    drop: f64,
    insert: f64,
    /// Bytes still to be garbled by a burst.
    burst_left: u64,
    counts: FaultCounts,
}

/// A [`LinkFaults::apply`] mark: the byte was flipped or dropped.
pub const ALTERED: u8 = 1;
/// A [`LinkFaults::apply`] mark: a byte was inserted before this one.
pub const INSERTED_BEFORE: u8 = 2;

/// What a [`LinkFaults`] has done so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultCounts {
    /// Bytes flipped.
    pub flipped: u64,
    /// Bytes dropped.
    pub dropped: u64,
    /// Bytes inserted.
    pub inserted: u64,
    /// Bytes garbled by bursts.
    pub burst: u64,
}

fn rate(r: f64) -> f64 {
    if r.is_nan() { 0.0 } else { r.clamp(0.0, 1.0) }
}

impl LinkFaults {
    /// Faults at per-byte rates `flip`, `drop` and `insert` (each clamped to 0..=1).
    pub fn new(flip: f64, drop: f64, insert: f64, seed: u64) -> LinkFaults {
        LinkFaults {
            rng: ChaCha8Rng::seed_from_u64(seed),
            flip: rate(flip),
            drop: rate(drop),
            insert: rate(insert),
            burst_left: 0,
            counts: FaultCounts::default(),
        }
    }

    /// Whether any fault is configured or under way.
    pub fn active(&self) -> bool {
        self.flip > 0.0 || self.drop > 0.0 || self.insert > 0.0 || self.burst_left > 0
    }

    /// A burst of noise on the line: the next `bytes` bytes sent are each replaced by a
    /// random byte (as a loose connector or static does).
    pub fn burst(&mut self, bytes: u64) {
        self.burst_left += bytes;
    }

    /// Sends `input` through the faulty link into `out`; `touched[i]` tells what happened to
    /// input byte `i`: [`ALTERED`] (flipped or dropped) and/or [`INSERTED_BEFORE`].
    pub fn apply(&mut self, input: &[u8], out: &mut Vec<u8>, touched: &mut Vec<u8>) {
        touched.clear();
        for &byte in input {
            let mut what = 0;
            if self.insert > 0.0 && self.rng.random_bool(self.insert) {
                out.push(self.rng.random::<u8>());
                self.counts.inserted += 1;
                what |= INSERTED_BEFORE;
            }
            let mut b = byte;
            if self.burst_left > 0 {
                self.burst_left -= 1;
                let noise = self.rng.random::<u8>();
                if noise != b {
                    b = noise;
                    self.counts.burst += 1;
                    what |= ALTERED;
                }
            } else if self.flip > 0.0 && self.rng.random_bool(self.flip) {
                b ^= self.rng.random_range(1..=255u8);
                self.counts.flipped += 1;
                what |= ALTERED;
            }
            if self.drop > 0.0 && self.rng.random_bool(self.drop) {
                self.counts.dropped += 1;
                what |= ALTERED;
            } else {
                out.push(b);
            }
            touched.push(what);
        }
    }

    /// Sends `input` on through the link, appended to `out`, with `touched` telling what
    /// happened to each input byte as [`LinkFaults::apply`] does (all 0 on a clean link,
    /// where the bytes are copied without a draw).
    pub fn pass(&mut self, input: &[u8], out: &mut Vec<u8>, touched: &mut Vec<u8>) {
        if self.active() {
            self.apply(input, out, touched);
        } else {
            out.extend_from_slice(input);
            touched.clear();
            touched.resize(input.len(), 0);
        }
    }

    /// What has been done so far.
    pub fn counts(&self) -> FaultCounts {
        self.counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drops_and_insertions_change_the_length_and_are_marked() {
        let input = vec![7u8; 20_000];
        let mut faults = LinkFaults::new(0.0, 0.01, 0.01, 3);
        let (mut out, mut touched) = (Vec::new(), Vec::new());
        faults.apply(&input, &mut out, &mut touched);
        let c = faults.counts();
        assert_eq!(out.len() as u64, 20_000 - c.dropped + c.inserted);
        assert!(
            (120..=280).contains(&c.dropped) && (120..=280).contains(&c.inserted),
            "{c:?}"
        );
        let marked = |flag: u8| touched.iter().filter(|t| **t & flag != 0).count() as u64;
        assert_eq!(marked(INSERTED_BEFORE), c.inserted);
        assert_eq!(marked(ALTERED), c.dropped);
        // Flips alone are a ByteCorruptor's, byte for byte.
        let mut a = input.clone();
        ByteCorruptor::new(0.01, 9).apply(&mut a);
        let mut b = Vec::new();
        LinkFaults::new(0.01, 0.0, 0.0, 9).apply(&input, &mut b, &mut touched);
        assert_eq!(a, b);
    }

    #[test]
    fn a_burst_garbles_the_next_bytes_and_then_the_line_is_clean() {
        let input = vec![0x55u8; 1000];
        let mut faults = LinkFaults::new(0.0, 0.0, 0.0, 4);
        assert!(!faults.active());
        faults.burst(100);
        assert!(faults.active());
        let (mut out, mut touched) = (Vec::new(), Vec::new());
        faults.apply(&input, &mut out, &mut touched);
        assert_eq!(out.len(), 1000);
        assert!(out[100..].iter().all(|b| *b == 0x55));
        let altered = touched.iter().filter(|t| **t & ALTERED != 0).count() as u64;
        assert_eq!(altered, faults.counts().burst);
        assert!(
            altered > 95,
            "{altered}: a random byte rarely equals the one it replaces"
        );
        assert!(touched[100..].iter().all(|t| *t == 0));
        assert!(!faults.active());
    }

    #[test]
    fn the_same_seed_damages_the_same_bytes_however_the_stream_is_cut() {
        let clean = vec![0u8; 10_000];
        let mut whole = clean.clone();
        ByteCorruptor::new(0.01, 7).apply(&mut whole);
        let mut pieces = clean.clone();
        let mut corruptor = ByteCorruptor::new(0.01, 7);
        for chunk in pieces.chunks_mut(333) {
            corruptor.apply(chunk);
        }
        assert_eq!(whole, pieces);
        let hit = whole.iter().filter(|b| **b != 0).count() as u64;
        assert_eq!(hit, corruptor.hits());
        assert!(
            (60..=140).contains(&hit),
            "{hit} hits at 1% of 10 000 bytes"
        );
    }
}
