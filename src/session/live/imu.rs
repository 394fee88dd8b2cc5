//! The access point's side of a live session: the driver's reader thread, the sample ring
//! it fills, and the waking of the processing thread.

use super::device_events::DeviceEvent;
use super::early::EarlyJudge;
use super::error::RunError;
use super::stillness::{Stillness, WakeFloor};
use crate::pipeline::{ImuSample, SampleConsumer, SampleProducer, sample_ring};
use contingency_drivers::ap_config::ApConfig;
use contingency_drivers::imu_ap::{AccessPointDriver, ApEvent, CaptureProgress, SampleSink};
use contingency_drivers::realtime::RealTime;
use contingency_drivers::transport::Address;
use contingency_drivers::wake::Wake;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

/// How long the access point may take to stream after the program opens it.
const IMU_START: Duration = Duration::from_secs(10);

/// The access point's side: the driver's reader thread and the ring it fills.
pub(super) struct ImuSide {
    address: String,
    pub(super) driver: AccessPointDriver,
    pub(super) samples: SampleConsumer,
    pub(super) rate_hz: f32,
    /// How far the capture holds the stream, and whether it failed.
    captured: Arc<CaptureProgress>,
}

/// The reader thread's end of the sample ring. Each sample pushed is judged on the early
/// terms, and the reward's Call sent from here where the gate will fire ([`super::early`]):
/// the processing thread is not on the reward's way, so the reader wakes it once per read
/// that delivered samples (not once per sample), a system call only if it went back to sleep
/// first.
struct ToRing {
    producer: SampleProducer,
    processing: Arc<Wake>,
    /// Whether the legs are still: then only a read with a sample beyond the wake floor
    /// wakes the processing thread ([`stillness`]).
    stillness: Stillness,
    moving: bool,
    /// The reward sent from here, where the gate will fire ([`super::early`]).
    early: EarlyJudge,
    /// Whether this read's samples sent a reward's whole Call.
    sent_whole: bool,
}

impl SampleSink for ToRing {
    fn sample(&mut self, sample: &contingency_protocol::imu::SampleRepr) {
        let sample = ImuSample::from(sample);
        self.moving |= self.stillness.note(&sample);
        if self.producer.push(sample) {
            self.sent_whole |= self.early.judge(&sample);
        }
    }

    /// Wakes the processing thread for the read's samples, unless they sent a reward's whole
    /// Call: then it takes them (and the kick) at the next read, or at its idle timeout, so
    /// that it does not take a CPU while the robot's side is receiving the Call (woken at
    /// once, it measured 20–30 µs more at the median beside a busy process; BENCHMARKS.md,
    /// issue 31). A Call the link took only part of is finished by the robot thread, which
    /// the processing thread tells at once.
    fn end_of_read(&mut self) {
        self.stillness.tell(&self.processing);
        let moving = std::mem::take(&mut self.moving);
        if std::mem::take(&mut self.sent_whole) {
            return;
        }
        if moving || !self.processing.quiet() {
            self.processing.wake();
        }
    }

    fn unhurried(&self) -> bool {
        self.processing.quiet()
    }
}

impl ImuSide {
    /// Starts the driver on `address`, recording into `capture`, its reader scheduled as
    /// `realtime` asks and judging samples for `early`; its connection events go to
    /// `events`.
    pub(super) fn open(
        address: &str,
        capture: &Path,
        events: mpsc::Sender<DeviceEvent>,
        processing: Arc<Wake>,
        floor: WakeFloor,
        realtime: RealTime,
        early: EarlyJudge,
    ) -> Result<ImuSide, RunError> {
        let (producer, samples) = sample_ring(1 << 14);
        let address: Address = address.parse()?;
        let mut config = ApConfig {
            capture: Some(capture.to_owned()),
            realtime,
            ..ApConfig::default()
        };
        let mut rate_hz = f32::from(config.rate.hz());
        if let Address::Lsl(source) = &address {
            let nominal = contingency_drivers::lsl::ap::configure(source, IMU_START, &mut config)
                .map_err(|source| RunError::Lsl {
                address: address.to_string(),
                source: Box::new(source),
            })?;
            rate_hz = nominal as f32;
        }
        let sink = ToRing {
            producer,
            processing,
            stillness: Stillness::new(floor),
            moving: false,
            early,
            sent_whole: false,
        };
        let name = address.to_string();
        let driver = AccessPointDriver::start(address, config, sink, move |e| {
            let _ = events.send(DeviceEvent::Imu(e));
        })?;
        Ok(ImuSide {
            address: name,
            captured: driver.captured(),
            driver,
            samples,
            rate_hz,
        })
    }

    /// Why the capture could not be written (the session must end: its record would lack
    /// the samples it goes on processing), if it could not.
    pub(super) fn capture_failure(&self) -> Option<String> {
        self.captured.failure().map(str::to_owned)
    }

    /// Waits for the access point's first `Streaming` and returns its sensors.
    pub(super) fn wait_streaming(
        &self,
        events: &mpsc::Receiver<DeviceEvent>,
        stop: &AtomicBool,
    ) -> Result<Vec<u16>, RunError> {
        let deadline = Instant::now() + IMU_START;
        let mut last = "no answer".to_owned();
        while Instant::now() < deadline && !stop.load(Ordering::SeqCst) {
            match events.recv_timeout(Duration::from_millis(100)) {
                Ok(DeviceEvent::Imu(ApEvent::Streaming { sensors, .. })) if !sensors.is_empty() => {
                    return Ok(sensors);
                }
                Ok(DeviceEvent::Imu(ApEvent::Lost { reason })) => last = reason.to_string(),
                Ok(DeviceEvent::Imu(ApEvent::Retrying { reason })) => last = reason.to_string(),
                _ => {}
            }
        }
        Err(RunError::ImuSilent {
            address: self.address.clone(),
            reason: last,
        })
    }
}
