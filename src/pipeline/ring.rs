//! The hand-over from the IMU reader thread to the processing thread: a wait-free
//! single-producer single-consumer ring (`rtrb`), allocated once.
//!
//! The reader must never block on the processing side, so a full ring drops the newest sample
//! and counts it; the count is shared through an atomic so the session record can show it.

use super::sample::ImuSample;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// Creates a ring holding up to `capacity` samples (at least 1).
pub fn sample_ring(capacity: usize) -> (SampleProducer, SampleConsumer) {
    let (producer, consumer) = rtrb::RingBuffer::new(capacity.max(1));
    let dropped = Arc::new(AtomicU64::new(0));
    (
        SampleProducer {
            inner: producer,
            dropped: Arc::clone(&dropped),
        },
        SampleConsumer {
            inner: consumer,
            dropped,
        },
    )
}

/// The reader thread's end.
#[derive(Debug)]
pub struct SampleProducer {
    inner: rtrb::Producer<ImuSample>,
    dropped: Arc<AtomicU64>,
}

impl SampleProducer {
    /// Hands over a sample without waiting; when the ring is full the sample is dropped,
    /// counted, and `false` returned.
    #[inline]
    pub fn push(&mut self, sample: ImuSample) -> bool {
        match self.inner.push(sample) {
            Ok(()) => true,
            Err(rtrb::PushError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }
}

/// The processing thread's end.
#[derive(Debug)]
pub struct SampleConsumer {
    inner: rtrb::Consumer<ImuSample>,
    dropped: Arc<AtomicU64>,
}

impl SampleConsumer {
    /// The oldest sample waiting, if any.
    #[inline]
    pub fn pop(&mut self) -> Option<ImuSample> {
        self.inner.pop().ok()
    }

    /// Whether no sample waits (for a consumer deciding whether to sleep).
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.inner.is_empty()
    }

    /// Samples dropped so far because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Whether the reader's end is gone.
    pub fn is_abandoned(&self) -> bool {
        self.inner.is_abandoned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_ring_drops_the_newest_samples_and_counts_them() {
        let (mut tx, mut rx) = sample_ring(4);
        for counter in 0..6 {
            let pushed = tx.push(ImuSample {
                counter,
                ..ImuSample::default()
            });
            assert_eq!(pushed, counter < 4);
        }
        assert_eq!(rx.dropped(), 2);
        let kept: Vec<u32> = std::iter::from_fn(|| rx.pop()).map(|s| s.counter).collect();
        assert_eq!(kept, vec![0, 1, 2, 3]);
    }
}
