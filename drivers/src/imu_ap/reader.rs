//! The reader thread: handshake, then reads handed on sample by sample until the link is
//! lost, then the device reopened with back-off, until the driver stops.

use super::counters::Counters;
use super::events::{ApEvent, LinkLost};
use super::handshake::{Streaming, frame, handshake, read_recorded};
use super::sink::SampleSink;
use crate::ap_config::ApConfig;
use crate::capture::CaptureWriter;
use crate::link::Link;
use crate::transport::Address;
use contingency_protocol::imu::{Decoder, Event, Repr, StreamFlow};
use std::os::fd::AsFd;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// First wait before reopening a vanished device.
pub const FIRST_BACKOFF: Duration = Duration::from_millis(50);
/// Longest wait between reopen attempts.
pub const MAX_BACKOFF: Duration = Duration::from_millis(400);

/// The capture passes its bytes to the system at least this often.
const CAPTURE_FLUSH_EVERY: Duration = Duration::from_secs(1);

/// ... and whenever it holds this much: a flush is a write of a few µs between reads rather
/// than one of tens of kB that a reward arriving meanwhile would wait for (the bench's
/// stream is 150 kB/s).
const CAPTURE_FLUSH_BYTES: usize = 8 * 1024;

/// The reader thread's state: what it reads from, where samples and bytes go.
pub(super) struct Reader<'a> {
    pub(super) address: &'a Address,
    pub(super) config: &'a ApConfig,
    pub(super) counters: &'a Counters,
    pub(super) stop: &'a AtomicBool,
    pub(super) on_sample: &'a mut dyn SampleSink,
    pub(super) capture: &'a mut Option<CaptureWriter>,
}

impl Reader<'_> {
    fn stopped(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// Handshakes and streams, reopening with back-off, until the driver stops.
    pub(super) fn run(&mut self, on_event: &mut dyn FnMut(ApEvent)) {
        let mut backoff = FIRST_BACKOFF;
        let mut reopened = false;
        while !self.stopped() {
            match handshake(self.address, self.config, self.capture) {
                Ok(Streaming {
                    mut link,
                    identity,
                    sensors,
                    paired,
                    mut decoder,
                    mut flow,
                    early,
                }) => {
                    // LSL streams tell nothing of batteries or radio.
                    if !matches!(self.address, Address::Lsl(_)) {
                        self.counters.note_link(&paired);
                    }
                    if reopened {
                        self.counters.reconnects.fetch_add(1, Ordering::Relaxed);
                    }
                    on_event(ApEvent::Streaming {
                        identity,
                        sensors,
                        reopened,
                        adapter: link.adapter.clone(),
                    });
                    backoff = FIRST_BACKOFF;
                    if let Some(ready) = &link.ready {
                        self.on_sample.streaming_on(ready.as_fd());
                    }
                    for s in &early {
                        self.counters.sample(s);
                        self.on_sample.sample(s);
                    }
                    if !early.is_empty() {
                        self.on_sample.end_of_read();
                    }
                    self.counters.flush_capture(self.capture);
                    let lost = self.until_lost(&mut link, &mut decoder, &mut flow);
                    self.counters.flush_capture(self.capture);
                    match lost {
                        Some(reason) => on_event(ApEvent::Lost { reason }),
                        None => return,
                    }
                    reopened = true;
                }
                Err(reason) => {
                    on_event(ApEvent::Retrying { reason });
                    reopened = true;
                    let until = Instant::now() + backoff;
                    while Instant::now() < until && !self.stopped() {
                        std::thread::sleep(Duration::from_millis(10));
                    }
                    backoff = (backoff * 2).min(MAX_BACKOFF);
                }
            }
        }
    }

    /// Reads until the device vanishes (returns why) or the driver stops (`None`: the device
    /// is told to stop, best effort, so the next host finds it idle).
    fn until_lost(
        &mut self,
        link: &mut Link,
        decoder: &mut Decoder,
        flow: &mut StreamFlow,
    ) -> Option<LinkLost> {
        let mut buf = [0u8; 4096];
        // One clock read a read (the read's return) serves the capture, the silence and the
        // flush: each read of the clock was a few % of the reader's time.
        let mut now = Instant::now();
        let (mut last_sample, mut last_flush) = (now, now);
        let mut seen = (0u64, 0u64);
        loop {
            if self.stopped() {
                if let (Some(w), Ok(bytes)) = (link.writer.as_mut(), frame(&Repr::Stop { seq: 6 }))
                {
                    let _ = w.write_all(&bytes).and_then(|()| w.flush());
                }
                (link.close)();
                return None;
            }
            if now.saturating_duration_since(last_sample) > self.config.silence {
                (link.close)();
                return Some(LinkLost::Silent(self.config.silence));
            }
            let n = match read_recorded(link, &mut buf, self.capture) {
                Ok(Some((n, at))) => {
                    now = at;
                    n
                }
                Ok(None) => {
                    now = Instant::now();
                    continue;
                }
                Err(lost) => return Some(lost),
            };
            if self.hand_on(decoder, flow, &buf[..n]) {
                last_sample = now;
            }
            // After the samples went on, off the reward's way; not after every read (a write
            // per read is a system call a read more, for nothing a checkpoint needs).
            let wanted = self.counters.captured.wanted.swap(false, Ordering::AcqRel);
            let full = self
                .capture
                .as_ref()
                .is_some_and(|c| c.buffered() >= CAPTURE_FLUSH_BYTES);
            if wanted || full || now.saturating_duration_since(last_flush) > CAPTURE_FLUSH_EVERY {
                self.counters.flush_capture(self.capture);
                last_flush = now;
            }
            let stats = decoder.stats();
            let counters = self.counters;
            counters
                .corrupt
                .fetch_add(stats.corrupt - seen.0, Ordering::Relaxed);
            counters
                .skipped_bytes
                .fetch_add(stats.skipped_bytes - seen.1, Ordering::Relaxed);
            seen = (stats.corrupt, stats.skipped_bytes);
        }
    }

    /// Decodes one read's bytes and hands on the stream's samples; whether there were any.
    fn hand_on(&mut self, decoder: &mut Decoder, flow: &mut StreamFlow, bytes: &[u8]) -> bool {
        let (counters, on_sample) = (self.counters, &mut *self.on_sample);
        let mut got_sample = false;
        decoder.feed(bytes, |event| {
            let Event::Frame { repr, .. } = event else {
                return;
            };
            if let (true, Repr::Sample(s)) = (flow.frame(&repr), &repr) {
                counters.sample(s);
                on_sample.sample(s);
                got_sample = true;
            }
        });
        if got_sample {
            on_sample.end_of_read();
        }
        got_sample
    }
}
