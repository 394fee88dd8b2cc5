//! Where the reader thread hands on what it read.

use contingency_protocol::imu::SampleRepr;

/// Where the reader thread hands on samples: every sample as it is decoded, and a call after
/// each read that delivered samples (a consumer can be woken once per burst, not once per
/// sample). Any `FnMut(&SampleRepr)` is one that ignores the ends of reads.
pub trait SampleSink: Send + 'static {
    /// A sample frame, decoded.
    fn sample(&mut self, sample: &SampleRepr);
    /// The samples of one read have all been handed on.
    fn end_of_read(&mut self) {}
    /// A link was opened and streams: bytes arriving on `ready` are what the reader will
    /// read next (for a consumer that waits together with the reader; see [`crate::wake`]).
    fn streaming_on(&mut self, _ready: std::os::fd::BorrowedFd<'_>) {}
}

impl<F: FnMut(&SampleRepr) + Send + 'static> SampleSink for F {
    fn sample(&mut self, sample: &SampleRepr) {
        self(sample);
    }
}
