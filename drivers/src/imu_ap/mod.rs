//! The IMU access-point driver: open the link, identify, list sensors, configure, start; then a
//! dedicated reader thread decodes with the protocol crate's decoder and hands every sample to
//! the caller (who pushes it into the pipeline's SPSC ring) without blocking. It counts
//! frames and sample gaps per sensor, corrupt candidates and skipped bytes, detects a vanished
//! device (read error, end of stream, silence), reports it, and reopens with back-off until
//! the device returns, then handshakes again — without the program restarting.
//!
//! - `handshake`: the host's side of the session flow, and a read recorded into the capture.
//! - `reader`: the reader thread's loop, reopening with back-off.
//! - `counters`: the reader's counters, atomics, so the sample path takes no lock.
//! - `sink`: where samples go; `events`: what the caller is told.

mod counters;
mod events;
mod handshake;
mod reader;
mod sink;

pub use counters::{CaptureProgress, Counters, SensorCounters, SensorTotals, Totals};
pub use events::{ApEvent, HandshakeError, LinkLost, StartError};
pub use reader::{FIRST_BACKOFF, MAX_BACKOFF};
pub use sink::SampleSink;

use crate::ap_config::ApConfig;
use crate::capture::CaptureWriter;
use crate::realtime::promote_this_thread;
use crate::transport::Address;
use reader::Reader;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

/// A running access-point driver; stops (and closes the device) when dropped.
#[derive(Debug)]
pub struct AccessPointDriver {
    counters: Arc<Counters>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl AccessPointDriver {
    /// Starts the reader thread on `address`: it handshakes, streams, and reopens the device
    /// whenever it vanishes, until the driver is dropped. `on_sample` gets every sample frame
    /// (it must not block: push into a ring), `on_event` every connection change. A `file:`
    /// address is refused (a capture has no one to answer the handshake), and so is a capture
    /// file that cannot be created.
    pub fn start(
        address: Address,
        config: ApConfig,
        mut on_sample: impl SampleSink,
        mut on_event: impl FnMut(ApEvent) + Send + 'static,
    ) -> Result<AccessPointDriver, StartError> {
        let mut capture = match &config.capture {
            Some(path) => Some(CaptureWriter::create(path, &address.to_string()).map_err(
                |source| StartError::CaptureFile {
                    path: path.clone(),
                    source,
                },
            )?),
            None => None,
        };
        let counters = Arc::new(Counters::new(config.rate.hz(), config.capture.is_some()));
        let stop = Arc::new(AtomicBool::new(false));
        let (c, s) = (Arc::clone(&counters), Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name("imu-ap-reader".into())
            .spawn(move || {
                let _realtime = promote_this_thread(config.realtime, "access point's reader");
                let mut reader = Reader {
                    address: &address,
                    config: &config,
                    counters: &c,
                    stop: &s,
                    on_sample: &mut on_sample,
                    capture: &mut capture,
                };
                reader.run(&mut on_event);
            })
            .map_err(StartError::Thread)?;
        Ok(AccessPointDriver {
            counters,
            stop,
            thread: Some(thread),
        })
    }

    /// The counters now.
    pub fn totals(&self) -> Totals {
        self.counters.totals()
    }

    /// How much of what was handed on the capture holds ([`CaptureProgress`]).
    pub fn captured(&self) -> Arc<CaptureProgress> {
        Arc::clone(&self.counters.captured)
    }
}

impl Drop for AccessPointDriver {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
