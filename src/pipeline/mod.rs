//! The movement pipeline: IMU samples in, movements, reward commands and segment statistics
//! out, on sensor time only.
//!
//! ```text
//! reader thread ──► ring (SPSC, wait-free) ──► signal ──► detector ──► gate ──► reward command
//!                                                              └──► segment statistics ──► policy
//! ```
//!
//! Nothing here reads a clock or does I/O, and nothing on the per-sample path allocates or
//! locks, so the same sample stream always gives the same movements, outcomes and segments,
//! however it was chunked and however fast it came.

mod detector;
mod engine;
mod gate;
mod ring;
mod sample;
mod signal;
pub mod synth;

pub use detector::{DEFAULT_MAX_BRIDGED_RECORDS, DetectorConfig, Movement, MovementDetector, Step};
pub use engine::{Gap, Pipeline, PipelineConfig, PipelineSink, ThresholdPolicy};
pub use gate::{ContingencyGate, GateConfig, Outcome, RewardCommand};
pub use ring::{SampleConsumer, SampleProducer, sample_ring};
pub use sample::ImuSample;
pub use signal::{SignalConfig, SignalFilter, gyro_magnitude};
