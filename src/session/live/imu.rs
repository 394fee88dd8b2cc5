//! The access point's side of a live session: the driver's reader thread, the sample ring
//! it fills, and the waking of the processing thread.

use super::device_events::DeviceEvent;
use super::error::RunError;
use super::stillness::{Stillness, WakeFloor};
use crate::pipeline::{ImuSample, SampleConsumer, SampleProducer, sample_ring};
use contingency_drivers::ap_config::ApConfig;
use contingency_drivers::imu_ap::{AccessPointDriver, ApEvent, CaptureProgress, SampleSink};
use contingency_drivers::realtime::RealTime;
use contingency_drivers::transport::Address;
use contingency_drivers::usb_serial::UsbSerial;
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

/// The reader thread's end of the sample ring: every sample pushed as it is decoded, and the
/// processing thread, which decides and sends each reward, woken by the link's bytes together
/// with the reader and told once per read that delivered samples (not once per sample; a
/// system call only if it went back to sleep first). While the legs are still it sleeps
/// through the bytes, and only a read with a sample above the wake floor wakes it
/// ([`super::stillness`]), so the first record that moves is processed at once.
struct ToRing {
    producer: SampleProducer,
    processing: Arc<Wake>,
    stillness: Stillness,
    /// Whether a sample of this read rose above the wake floor.
    moving: bool,
}

impl SampleSink for ToRing {
    #[inline]
    fn sample(&mut self, sample: &contingency_protocol::imu::SampleRepr) {
        let sample = ImuSample::from(sample);
        self.moving |= self.stillness.note(&sample);
        self.producer.push(sample);
    }

    /// The processing thread waits on the link's descriptor too, so the bytes wake it
    /// together with the reader rather than after it: one wake-up's time off the reward's
    /// way (BENCHMARKS.md, "One sender"). A link whose descriptor cannot be watched still
    /// wakes it through [`Self::end_of_read`].
    fn streaming_on(&mut self, ready: std::os::fd::BorrowedFd<'_>) {
        if let Err(e) = self.processing.watch(ready) {
            tracing::debug!(%e, "the processing thread cannot watch the link");
        }
    }

    fn end_of_read(&mut self) {
        self.stillness.tell(&self.processing);
        if std::mem::take(&mut self.moving) || !self.processing.quiet() {
            self.processing.wake();
        }
    }
}

impl ImuSide {
    /// Starts the driver on `address`, recording into `capture`, its reader scheduled as
    /// `realtime` asks and waking `processing` for the samples it pushes; its connection
    /// events go to `events`.
    pub(super) fn open(
        address: &str,
        capture: &Path,
        events: mpsc::Sender<DeviceEvent>,
        processing: Arc<Wake>,
        floor: WakeFloor,
        realtime: RealTime,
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
        if let Address::Shimmer(source) = &address {
            let hz = contingency_drivers::shimmer::ap::configure(source, &mut config).map_err(
                |source| RunError::Shimmer {
                    address: address.to_string(),
                    source: Box::new(source),
                },
            )?;
            rate_hz = hz as f32;
        }
        let sink = ToRing {
            producer,
            processing,
            stillness: Stillness::new(floor),
            moving: false,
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

    /// Waits for the access point's first `Streaming` and returns its sensors and the
    /// USB-serial adapter it is on, if it is.
    pub(super) fn wait_streaming(
        &self,
        events: &mpsc::Receiver<DeviceEvent>,
        stop: &AtomicBool,
    ) -> Result<(Vec<u16>, Option<UsbSerial>), RunError> {
        let deadline = Instant::now() + IMU_START;
        let mut last = "no answer".to_owned();
        while Instant::now() < deadline && !stop.load(Ordering::SeqCst) {
            match events.recv_timeout(Duration::from_millis(100)) {
                Ok(DeviceEvent::Imu(ApEvent::Streaming {
                    sensors, adapter, ..
                })) if !sensors.is_empty() => return Ok((sensors, adapter)),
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
