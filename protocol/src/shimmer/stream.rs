//! The host's sans-IO decoder of a LogAndStream byte stream: ACKs, NACKs, responses, data
//! packets and in-stream status, in any chunking.
//!
//! The stream has no framing: a unit is known by its first byte at a unit boundary (`FF`,
//! `FE`, `00`, `8A`) and its length by what the host asked ([`Decoder::expect`]) or by the
//! inquiry's channel list ([`Decoder::set_layout`]). Damage is found by what a real stream
//! must satisfy, and the decoder resynchronises by looking for it one byte on:
//! - in CRC mode, a packet's CRC;
//! - without it, a packet's timestamp is a whole number of sample periods after the last
//!   one accepted (within [`MAX_GAP_TICKS`]); with no packet accepted yet, the byte after it
//!   must begin a unit, and a packet there must follow it by whole periods.
//!
//! A refused candidate is a [`Event::Corrupt`], the bytes passed over a [`Event::Skipped`]
//! (reported when a unit is found, so the runs do not depend on the chunking). The decoder
//! never panics, holds at most its buffer's capacity, and always makes progress.

use super::command::{Reply, op, reply_of};
use super::crc::CrcMode;
use super::inquiry::{InquiryRepr, Variant};
use super::layout::{Layout, MAX_CHANNELS};

/// The longest gap between two accepted packets, in ticks (10 s): a longer one cannot be told
/// from a damaged timestamp.
pub const MAX_GAP_TICKS: u32 = 10 * 32_768;
/// Commands that may await their ACK at once.
const MAX_PENDING: usize = 16;
const CAPACITY: usize = 2048;
/// Packets' worth of skipped bytes after which the last timestamp is not trusted.
const STALE_PACKETS: usize = 4;

/// Why a candidate unit was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corruption {
    /// Its CRC does not match.
    Crc,
    /// A packet whose timestamp is not a whole number of sample periods after the last one.
    Timestamp {
        /// Its timestamp.
        got: u32,
        /// The last accepted packet's.
        last: u32,
    },
    /// A packet with no packet or unit right after it (while looking for the stream).
    Unaligned,
    /// A response whose code is not the pending command's.
    ResponseCode {
        /// The code the command is answered with.
        expected: u8,
        /// The code found.
        got: u8,
    },
}

impl core::fmt::Display for Corruption {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Corruption::Crc => write!(f, "CRC mismatch"),
            Corruption::Timestamp { got, last } => write!(
                f,
                "timestamp 0x{got:06X} is not whole sample periods after 0x{last:06X}"
            ),
            Corruption::Unaligned => write!(f, "no unit follows the packet"),
            Corruption::ResponseCode { expected, got } => {
                write!(
                    f,
                    "response code 0x{got:02X} where 0x{expected:02X} was due"
                )
            }
        }
    }
}

/// What the decoder found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event<'a> {
    /// A data packet.
    Packet {
        /// Offset of its `00` byte in the stream.
        offset: u64,
        /// Its 24-bit timestamp.
        timestamp: u32,
        /// Its values, in the layout's order.
        values: &'a [i32],
    },
    /// A command's ACK, with no response.
    Ack {
        /// The command's opcode.
        command: u8,
    },
    /// A command's ACK and response.
    Response {
        /// The command's opcode.
        command: u8,
        /// The response code (`02`, `2F`, `71`, …).
        code: u8,
        /// The bytes after the code (a length-prefixed answer's length byte included).
        payload: &'a [u8],
    },
    /// The device refused a command (`FE`).
    Nack {
        /// The command's opcode.
        command: u8,
    },
    /// A status packet nobody asked for (`8A 71`): dock, button, low battery, trial end.
    Status {
        /// The status byte.
        status: u8,
    },
    /// A refused candidate.
    Corrupt {
        /// Offset of its first byte.
        offset: u64,
        /// Why.
        reason: Corruption,
    },
    /// Bytes that belong to no unit.
    Skipped {
        /// Offset of the first.
        offset: u64,
        /// How many.
        len: u64,
    },
}

/// Running totals; every byte is counted once, in a unit or in `skipped_bytes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Data packets.
    pub packets: u64,
    /// ACKs (with or without a response).
    pub acks: u64,
    /// NACKs.
    pub nacks: u64,
    /// Unsolicited status packets.
    pub statuses: u64,
    /// Refused candidates.
    pub corrupt: u64,
    /// Bytes in units.
    pub unit_bytes: u64,
    /// Bytes in no unit.
    pub skipped_bytes: u64,
}

/// What the unit at the cursor is, once enough bytes are there.
enum Unit {
    /// Wait for more bytes.
    Incomplete,
    /// Skip the byte: no unit starts there.
    Stray,
    /// Refuse the candidate.
    Bad(Corruption),
    /// A unit of `len` bytes.
    Whole(usize, Kind),
}

#[derive(Clone, Copy)]
enum Kind {
    Packet(u32),
    Ack,
    Response { code: u8, payload: (usize, usize) },
    Nack,
    Status(u8),
}

/// The decoder. Feed with [`Decoder::push`], drain with [`Decoder::next_event`].
#[derive(Debug)]
pub struct Decoder {
    buf: Box<[u8]>,
    start: usize,
    end: usize,
    offset: u64,
    pending_skip: Option<(u64, u64)>,
    pending: [u8; MAX_PENDING],
    pending_len: usize,
    layout: Option<Layout>,
    divider: u32,
    crc: CrcMode,
    last_ts: Option<u32>,
    /// Bytes skipped since the last unit accepted: past a few packets' worth, the last
    /// timestamp is no longer trusted and the stream is looked for afresh.
    since_unit: usize,
    values: [i32; MAX_CHANNELS],
    finished: bool,
    stats: Stats,
}

impl Default for Decoder {
    fn default() -> Self {
        Decoder::new()
    }
}

impl Decoder {
    /// A decoder for a Shimmer3 (its inquiry's 4 config bytes) with no command pending and no
    /// layout yet.
    pub fn new() -> Decoder {
        Decoder {
            buf: vec![0; CAPACITY].into_boxed_slice(),
            start: 0,
            end: 0,
            offset: 0,
            pending_skip: None,
            pending: [0; MAX_PENDING],
            pending_len: 0,
            layout: None,
            divider: 0,
            crc: CrcMode::Off,
            last_ts: None,
            since_unit: 0,
            values: [0; MAX_CHANNELS],
            finished: false,
            stats: Stats::default(),
        }
    }

    /// Sets the data packets' layout and sampling-rate divider (from the inquiry).
    pub fn set_layout(&mut self, layout: Layout, divider: u16) {
        self.layout = Some(layout);
        self.divider = u32::from(divider.max(1));
        self.last_ts = None;
    }

    /// Sets the CRC mode, once the device has acknowledged `8B`.
    pub fn set_crc(&mut self, mode: CrcMode) {
        self.crc = mode;
    }

    /// Says that the command with opcode `opcode` was sent, so its ACK (and response) can be
    /// read. Returns false if too many are pending (the command's answer will be skipped).
    pub fn expect(&mut self, opcode: u8) -> bool {
        if self.pending_len == MAX_PENDING {
            return false;
        }
        self.pending[self.pending_len] = opcode;
        self.pending_len += 1;
        true
    }

    /// Forgets every pending command (after a timeout: its answer is not coming).
    pub fn forget_pending(&mut self) {
        self.pending_len = 0;
    }

    /// The totals so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Copies bytes in; returns how many were taken (fewer when the buffer is full: drain
    /// events, then push the rest).
    pub fn push(&mut self, bytes: &[u8]) -> usize {
        if self.start > 0 && self.end + bytes.len() > self.buf.len() {
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
        }
        let n = bytes.len().min(self.buf.len() - self.end);
        self.buf[self.end..self.end + n].copy_from_slice(&bytes[..n]);
        self.end += n;
        n
    }

    /// No more bytes will come: incomplete units at the end are skipped.
    pub fn finish(&mut self) {
        self.finished = true;
    }

    /// The next event, or `None` until more bytes come.
    pub fn next_event(&mut self) -> Option<Event<'_>> {
        loop {
            if self.start == self.end {
                // A skipped run is reported when a unit ends it, whatever the chunking.
                return if self.finished {
                    self.take_skip()
                } else {
                    None
                };
            }
            let at = self.offset;
            match self.classify() {
                Unit::Incomplete if !self.finished && self.end - self.start < self.buf.len() => {
                    return None;
                }
                Unit::Incomplete | Unit::Stray => self.skip(1),
                Unit::Bad(reason) => {
                    if let Some(skip) = self.take_skip() {
                        return Some(skip);
                    }
                    // A response code that is not the one due is a stray `FF` (a byte of a
                    // packet, line noise) as often as a wrong answer: the command stays
                    // pending, and the host's timeout decides.
                    self.stats.corrupt += 1;
                    self.skip(1);
                    return Some(Event::Corrupt { offset: at, reason });
                }
                Unit::Whole(len, kind) => {
                    if let Some(skip) = self.take_skip() {
                        return Some(skip);
                    }
                    return Some(self.accept(len, kind));
                }
            }
        }
    }

    fn skip(&mut self, n: usize) {
        match &mut self.pending_skip {
            Some((_, len)) => *len += n as u64,
            None => self.pending_skip = Some((self.offset, n as u64)),
        }
        self.stats.skipped_bytes += n as u64;
        self.since_unit += n;
        self.start += n;
        self.offset += n as u64;
    }

    fn take_skip(&mut self) -> Option<Event<'static>> {
        self.pending_skip
            .take()
            .map(|(offset, len)| Event::Skipped { offset, len })
    }

    fn pop_pending(&mut self) -> Option<u8> {
        if self.pending_len == 0 {
            return None;
        }
        let first = self.pending[0];
        self.pending.copy_within(1..self.pending_len, 0);
        self.pending_len -= 1;
        Some(first)
    }

    fn accept(&mut self, len: usize, kind: Kind) -> Event<'_> {
        let from = self.start;
        self.start += len;
        let offset = self.offset;
        self.offset += len as u64;
        self.stats.unit_bytes += len as u64;
        self.since_unit = 0;
        match kind {
            Kind::Packet(ts) => {
                self.stats.packets += 1;
                self.last_ts = Some(ts);
                let n = self.layout.map_or(0, |l| l.channels().len());
                Event::Packet {
                    offset,
                    timestamp: ts,
                    values: &self.values[..n],
                }
            }
            Kind::Ack => {
                self.stats.acks += 1;
                let command = self.pop_pending().unwrap_or(0);
                Event::Ack { command }
            }
            Kind::Response { code, payload } => {
                self.stats.acks += 1;
                let command = self.pop_pending().unwrap_or(0);
                let payload = &self.buf[from + payload.0..from + payload.1];
                Event::Response {
                    command,
                    code,
                    payload,
                }
            }
            Kind::Nack => {
                self.stats.nacks += 1;
                let command = self.pop_pending().unwrap_or(0);
                Event::Nack { command }
            }
            Kind::Status(status) => {
                self.stats.statuses += 1;
                Event::Status { status }
            }
        }
    }

    /// The bytes held from the cursor on.
    fn held(&self) -> &[u8] {
        &self.buf[self.start..self.end]
    }

    fn classify(&mut self) -> Unit {
        let first = self.held()[0];
        match first {
            op::DATA => self.packet(),
            op::ACK => self.ack(),
            op::NACK if self.pending_len > 0 => Unit::Whole(1, Kind::Nack),
            op::IN_STREAM => self.in_stream(0),
            _ => Unit::Stray,
        }
    }

    /// An ACK, with its response if the command that is due has one.
    fn ack(&self) -> Unit {
        let held = self.held();
        let Some(&command) = self.pending[..self.pending_len].first() else {
            // With the prefix still on, an unsolicited status comes as FF 8A 71 s.
            return match held.get(1) {
                None => Unit::Incomplete,
                Some(&op::IN_STREAM) => self.prefixed_status(),
                Some(_) => Unit::Stray,
            };
        };
        let (code, fixed) = match reply_of(command) {
            Reply::AckOnly => return Unit::Whole(1, Kind::Ack),
            Reply::Fixed { code, len } => (code, Some(len)),
            Reply::Inquiry => (op::INQUIRY_RESPONSE, None),
            Reply::LengthPrefixed { code } => (code, None),
            Reply::InStream { code, len } => return self.in_stream_reply(code, len),
        };
        let Some(&got) = held.get(1) else {
            return Unit::Incomplete;
        };
        if got != code {
            return match got {
                op::IN_STREAM => self.prefixed_status(),
                _ => Unit::Bad(Corruption::ResponseCode {
                    expected: code,
                    got,
                }),
            };
        }
        let rest = &held[2..];
        let len = match (fixed, reply_of(command)) {
            (Some(len), _) => Some(len),
            (None, Reply::Inquiry) => InquiryRepr::payload_len(Variant::Shimmer3, rest),
            (None, _) => rest.first().map(|&n| 1 + usize::from(n)),
        };
        match len {
            None => Unit::Incomplete,
            Some(len) => self.with_crc(
                2 + len,
                Kind::Response {
                    code,
                    payload: (2, 2 + len),
                },
            ),
        }
    }

    /// `FF 8A <code> …`: the in-stream answer to status or battery.
    fn in_stream_reply(&self, code: u8, len: usize) -> Unit {
        let held = self.held();
        match (held.get(1), held.get(2)) {
            (Some(&op::IN_STREAM), Some(&c)) if c == code => self.with_crc(
                3 + len,
                Kind::Response {
                    code,
                    payload: (3, 3 + len),
                },
            ),
            (Some(&op::IN_STREAM), Some(&op::STATUS)) => self.prefixed_status(),
            (None, _) | (Some(&op::IN_STREAM), None) => Unit::Incomplete,
            (Some(&got), _) => Unit::Bad(Corruption::ResponseCode {
                expected: op::IN_STREAM,
                got,
            }),
        }
    }

    /// `FF 8A 71 s`: an unsolicited status with the ACK prefix (its length counts the `FF`).
    fn prefixed_status(&self) -> Unit {
        self.in_stream(1)
    }

    /// `8A 71 s` at `at`: an unsolicited status.
    fn in_stream(&self, at: usize) -> Unit {
        let held = &self.held()[at..];
        match held.get(1) {
            None => Unit::Incomplete,
            Some(&op::STATUS) => match held.get(2) {
                None => Unit::Incomplete,
                Some(&s) => self.with_crc_at(at, 3, Kind::Status(s)),
            },
            Some(_) => Unit::Stray,
        }
    }

    fn with_crc(&self, len: usize, kind: Kind) -> Unit {
        self.with_crc_at(0, len, kind)
    }

    /// A unit of `len` bytes from `at`, its CRC checked if the mode has one.
    fn with_crc_at(&self, at: usize, len: usize, kind: Kind) -> Unit {
        let held = &self.held()[at..];
        let whole = len + self.crc.bytes();
        if held.len() < whole {
            return Unit::Incomplete;
        }
        if !self.crc.check(&held[..len], &held[len..whole]) {
            return Unit::Bad(Corruption::Crc);
        }
        Unit::Whole(at + whole, kind)
    }

    /// A data packet at the cursor, checked as the module says.
    fn packet(&mut self) -> Unit {
        let Some(layout) = self.layout else {
            return Unit::Stray;
        };
        let sample = layout.sample_len();
        let len = 1 + sample + self.crc.bytes();
        let held = &self.buf[self.start..self.end];
        if held.len() < len {
            return Unit::Incomplete;
        }
        if !self.crc.check(&held[..1 + sample], &held[1 + sample..len]) {
            return Unit::Bad(Corruption::Crc);
        }
        let Some(ts) = layout.read(&held[1..], &mut self.values) else {
            return Unit::Incomplete;
        };
        if !self.crc.is_off() {
            return Unit::Whole(len, Kind::Packet(ts));
        }
        let trusted = self
            .last_ts
            .filter(|_| self.since_unit <= STALE_PACKETS * len);
        match trusted {
            Some(last) if follows(last, ts, self.divider) => Unit::Whole(len, Kind::Packet(ts)),
            Some(last) => Unit::Bad(Corruption::Timestamp { got: ts, last }),
            None => self.looked_ahead(len, ts),
        }
    }

    /// With no packet accepted yet: the packet at the cursor, of `len` bytes, holds if a unit
    /// begins right after it (a packet there following it by whole periods).
    fn looked_ahead(&self, len: usize, ts: u32) -> Unit {
        let held = self.held();
        let Some(&next) = held.get(len) else {
            return if self.finished {
                Unit::Whole(len, Kind::Packet(ts))
            } else {
                Unit::Incomplete
            };
        };
        match next {
            op::ACK | op::NACK | op::IN_STREAM => Unit::Whole(len, Kind::Packet(ts)),
            op::DATA => match held.get(len + 1..len + 4) {
                Some(t) => {
                    let next_ts = u32::from_le_bytes([t[0], t[1], t[2], 0]);
                    if follows(ts, next_ts, self.divider) {
                        Unit::Whole(len, Kind::Packet(ts))
                    } else {
                        Unit::Bad(Corruption::Unaligned)
                    }
                }
                None if self.finished => Unit::Whole(len, Kind::Packet(ts)),
                None => Unit::Incomplete,
            },
            _ => Unit::Bad(Corruption::Unaligned),
        }
    }
}

/// Whether `ts` is a whole number (≥ 1) of `divider` periods after `last`, within the gap
/// allowed, on the 24-bit wrapping clock.
fn follows(last: u32, ts: u32, divider: u32) -> bool {
    let step = ts.wrapping_sub(last) & 0xFF_FFFF;
    step > 0 && step <= MAX_GAP_TICKS && step.is_multiple_of(divider.max(1))
}

#[cfg(test)]
mod tests;
