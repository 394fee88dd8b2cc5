//! Which samples of a link's byte stream belong to the stream the host started: the rule the
//! access-point driver follows live and a replay of its capture follows again, in one place.
//!
//! A link's bytes begin with the handshake (identify, list, stop, configure, start and their
//! answers). Samples before the acknowledgement of `start` are a previous host's, sent before
//! our `stop`: they are not the stream's. Samples after it, in the same read and in every
//! later one, are. A driver that reopened a vanished device begins a handshake again
//! ([`StreamFlow::restart`]).
//!
//! Sans-IO: the caller decodes, hands each frame to [`StreamFlow::frame`] and tells it where
//! each read ended ([`StreamFlow::end_of_read`]).

use super::kind::Kind;
use super::repr::{ReplyCode, Repr};

/// How a driver handled the samples in the same read as the acknowledgement of `start`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AckRead {
    /// Today's driver (records of format 2): they are handed on, and the stream's decoder
    /// goes on from the handshake's (a frame cut by that read is completed by the next).
    HandsOn,
    /// The first driver (format 1): they were dropped, and the stream's decoder started
    /// afresh with the next read.
    Drops,
}

/// Where a link's byte stream stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    /// Before the acknowledgement of `start`.
    Handshake,
    /// In the read that held the acknowledgement.
    AckRead,
    /// After that read.
    Streaming,
}

/// The rule of which decoded samples are the stream's.
#[derive(Debug, Clone)]
pub struct StreamFlow {
    /// The sequence number of the host's `start`, when the host knows it (live); any
    /// acknowledgement of `start` otherwise (a capture's reader).
    start_seq: Option<u16>,
    ack_read: AckRead,
    stage: Stage,
}

/// What the end of a read means for the decoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadEnd {
    /// It goes on.
    GoOn,
    /// It starts afresh: the acknowledgement's read ended under [`AckRead::Drops`].
    Restart,
}

impl StreamFlow {
    /// A link in its handshake, whose `start` has sequence number `start_seq` (`None`: any),
    /// handling the acknowledgement's read by `ack_read`.
    pub fn new(start_seq: Option<u16>, ack_read: AckRead) -> StreamFlow {
        StreamFlow {
            start_seq,
            ack_read,
            stage: Stage::Handshake,
        }
    }

    /// Whether the link streams: the acknowledgement of `start` came in an earlier read.
    pub fn streaming(&self) -> bool {
        self.stage == Stage::Streaming
    }

    /// Takes one decoded frame; whether it is a sample of the stream, to hand on.
    pub fn frame(&mut self, repr: &Repr<'_>) -> bool {
        match (self.stage, repr) {
            (Stage::Handshake, Repr::Reply(r))
                if r.command == Kind::Start
                    && r.code == ReplyCode::Ack
                    && self.start_seq.is_none_or(|seq| seq == r.seq) =>
            {
                self.stage = Stage::AckRead;
                false
            }
            (Stage::AckRead, Repr::Sample(_)) => self.ack_read == AckRead::HandsOn,
            (Stage::Streaming, Repr::Sample(_)) => true,
            _ => false,
        }
    }

    /// Ends a read: after the acknowledgement's read the link streams.
    pub fn end_of_read(&mut self) -> ReadEnd {
        if self.stage != Stage::AckRead {
            return ReadEnd::GoOn;
        }
        self.stage = Stage::Streaming;
        match self.ack_read {
            AckRead::HandsOn => ReadEnd::GoOn,
            AckRead::Drops => ReadEnd::Restart,
        }
    }

    /// A new handshake begins (a vanished device reopened): no sample is the stream's until
    /// `start` is acknowledged again.
    pub fn restart(&mut self) {
        self.stage = Stage::Handshake;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imu::{ReplyRepr, SampleRepr};

    fn ack(seq: u16) -> Repr<'static> {
        Repr::Reply(ReplyRepr {
            seq,
            command: Kind::Start,
            code: ReplyCode::Ack,
        })
    }

    fn sample() -> Repr<'static> {
        Repr::Sample(SampleRepr {
            sensor_id: 1,
            status: crate::imu::SampleStatus::empty(),
            counter: 0,
            timestamp_us: 0,
            accel: [0.0; 3],
            gyro: [0.0; 3],
            mag: [0.0; 3],
            temperature_cdeg: 0,
            latency_us: 0,
        })
    }

    #[test]
    fn samples_before_the_start_ack_are_not_the_streams() {
        let mut flow = StreamFlow::new(Some(5), AckRead::HandsOn);
        assert!(!flow.frame(&sample()));
        assert!(!flow.frame(&ack(4)), "another command's number");
        assert!(!flow.frame(&sample()));
        assert!(!flow.frame(&ack(5)));
        assert!(flow.frame(&sample()), "after the ack, in its read");
        assert_eq!(flow.end_of_read(), ReadEnd::GoOn);
        assert!(flow.frame(&sample()));
        flow.restart();
        assert!(!flow.frame(&sample()));
    }

    #[test]
    fn the_first_driver_dropped_the_ack_reads_samples_and_restarted_its_decoder() {
        let mut flow = StreamFlow::new(None, AckRead::Drops);
        assert!(!flow.frame(&ack(9)));
        assert!(!flow.frame(&sample()));
        assert_eq!(flow.end_of_read(), ReadEnd::Restart);
        assert!(flow.frame(&sample()));
        assert_eq!(flow.end_of_read(), ReadEnd::GoOn);
    }
}
