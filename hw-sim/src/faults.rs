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

#[cfg(test)]
mod tests {
    use super::*;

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
