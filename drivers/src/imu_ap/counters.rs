//! The reader's counters, atomics shared with the caller (the sample path takes no lock):
//! frames and gaps per sensor, the link's battery and signal, corrupt candidates, skipped
//! bytes, reconnects, and how much of the stream the capture holds.

use crate::capture::CaptureWriter;
use contingency_protocol::imu::{CounterStep, MAX_SENSORS, SampleRepr, SensorInfo};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};

/// Per-sensor counters, lock-free.
#[derive(Debug, Default)]
pub struct SensorCounters {
    id: AtomicU32,
    frames: AtomicU64,
    gaps: AtomicU64,
    last_counter: AtomicU64,
    last_us: AtomicU64,
    /// Battery and signal from the access point's last sensor list: bit 16 set when known,
    /// battery percent in bits 8..16, RSSI (i8 as u8) in bits 0..8.
    link: AtomicU32,
}

/// The reader's counters, shared with the caller.
#[derive(Debug)]
pub struct Counters {
    sensors: [SensorCounters; MAX_SENSORS],
    pub(super) corrupt: AtomicU64,
    pub(super) skipped_bytes: AtomicU64,
    pub(super) reconnects: AtomicU64,
    /// The configured output rate (a restart's loss is counted from the sync times).
    rate_hz: u16,
    /// Samples handed on.
    handed: AtomicU64,
    /// How much of the stream the capture holds.
    pub(super) captured: Arc<CaptureProgress>,
}

/// How much of what the reader handed on its capture has passed to the system, shared with
/// the session: a checkpoint may count a sample once it is there. The reader passes its
/// capture on every second, and after the next read whenever a checkpoint asks.
#[derive(Debug)]
pub struct CaptureProgress {
    /// Samples handed on whose bytes are in the file (`u64::MAX` without a capture).
    held: AtomicU64,
    /// A checkpoint waits for the capture.
    pub(super) wanted: AtomicBool,
    /// Why the capture could not be written, once it could not (the disk full): the samples
    /// after [`CaptureProgress::holds`]'s last are not in it.
    failed: OnceLock<String>,
}

impl CaptureProgress {
    /// Whether the capture holds the first `samples` samples handed on; if not, the reader
    /// is asked to pass it on after its next read.
    pub fn holds(&self, samples: u64) -> bool {
        let held = self.held.load(Ordering::Acquire) >= samples;
        if !held {
            self.wanted.store(true, Ordering::Release);
        }
        held
    }

    /// Why the capture could not be written, if it could not.
    pub fn failure(&self) -> Option<&str> {
        self.failed.get().map(String::as_str)
    }
}

/// One sensor's totals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SensorTotals {
    /// Sensor id.
    pub id: u16,
    /// Sample frames received.
    pub frames: u64,
    /// Records missing by the counter (lost in the link or while the device was away).
    pub gaps: u64,
    /// Battery, percent, as the access point's sensor list gave it at the last handshake.
    pub battery_pct: Option<u8>,
    /// Signal strength at the access point then, dBm.
    pub rssi_dbm: Option<i8>,
}

/// A snapshot of the counters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Totals {
    /// Per sensor, in the order first seen.
    pub sensors: Vec<SensorTotals>,
    /// Corrupt candidates.
    pub corrupt: u64,
    /// Bytes in no frame.
    pub skipped_bytes: u64,
    /// Times the device was reopened after vanishing.
    pub reconnects: u64,
}

/// `last_counter` holds counter + 1, so 0 means "none yet".
const NO_COUNTER: u64 = 0;

impl Counters {
    pub(super) fn new(rate_hz: u16, capturing: bool) -> Counters {
        Counters {
            rate_hz,
            handed: AtomicU64::new(0),
            captured: Arc::new(CaptureProgress {
                held: AtomicU64::new(if capturing { 0 } else { u64::MAX }),
                wanted: AtomicBool::new(false),
                failed: OnceLock::new(),
            }),
            sensors: std::array::from_fn(|_| SensorCounters::default()),
            corrupt: AtomicU64::new(0),
            skipped_bytes: AtomicU64::new(0),
            reconnects: AtomicU64::new(0),
        }
    }

    /// The slot of sensor `id`, claiming a free one the first time.
    fn slot(&self, id: u16) -> Option<&SensorCounters> {
        let want = u32::from(id) + 1;
        for s in &self.sensors {
            let cur = s.id.load(Ordering::Relaxed);
            if cur == want {
                return Some(s);
            }
            if cur == 0
                && s.id
                    .compare_exchange(0, want, Ordering::Relaxed, Ordering::Relaxed)
                    .is_ok()
            {
                return Some(s);
            }
        }
        None
    }

    /// Keeps what the access point's sensor list says of each sensor's battery and signal.
    pub(super) fn note_link(&self, paired: &[SensorInfo]) {
        for info in paired {
            if let Some(slot) = self.slot(info.sensor_id) {
                let link = 1 << 16
                    | u32::from(info.battery_pct) << 8
                    | u32::from(info.rssi_dbm.to_le_bytes()[0]);
                slot.link.store(link, Ordering::Relaxed);
            }
        }
    }

    pub(super) fn sample(&self, s: &SampleRepr) {
        self.handed.fetch_add(1, Ordering::Relaxed);
        let Some(slot) = self.slot(s.sensor_id) else {
            return;
        };
        slot.frames.fetch_add(1, Ordering::Relaxed);
        let last = slot
            .last_counter
            .swap(u64::from(s.counter) + 1, Ordering::Relaxed);
        if last != NO_COUNTER {
            let previous = (last - 1) as u32;
            let previous_us = slot.last_us.load(Ordering::Relaxed);
            let lost = CounterStep::between(previous, s.counter).lost_at(
                previous_us,
                s.timestamp_us,
                self.rate_hz,
            );
            slot.gaps.fetch_add(u64::from(lost), Ordering::Relaxed);
        }
        slot.last_us.store(s.timestamp_us, Ordering::Relaxed);
    }

    /// Passes what the capture holds to the system, after the samples were handed on (the
    /// flush is off the sample's way), and says up to which sample it holds them. A capture
    /// that cannot be written is dropped: the session goes on without it.
    pub(super) fn flush_capture(&self, capture: &mut Option<CaptureWriter>) {
        let handed = self.handed.load(Ordering::Relaxed);
        let Some(writer) = capture.as_mut() else {
            return;
        };
        match writer.flush() {
            Ok(()) => self.captured.held.store(handed, Ordering::Release),
            Err(e) => {
                let _ = self
                    .captured
                    .failed
                    .set(format!("capture {}: {e}", writer.name()));
            }
        }
    }

    /// The counters now.
    pub fn totals(&self) -> Totals {
        Totals {
            sensors: self
                .sensors
                .iter()
                .filter_map(|s| {
                    let id = s.id.load(Ordering::Relaxed);
                    let link = s.link.load(Ordering::Relaxed);
                    let known = link & (1 << 16) != 0;
                    (id != 0).then(|| SensorTotals {
                        id: (id - 1) as u16,
                        frames: s.frames.load(Ordering::Relaxed),
                        gaps: s.gaps.load(Ordering::Relaxed),
                        battery_pct: known.then_some((link >> 8) as u8),
                        rssi_dbm: known.then_some(link as u8 as i8),
                    })
                })
                .collect(),
            corrupt: self.corrupt.load(Ordering::Relaxed),
            skipped_bytes: self.skipped_bytes.load(Ordering::Relaxed),
            reconnects: self.reconnects.load(Ordering::Relaxed),
        }
    }
}
