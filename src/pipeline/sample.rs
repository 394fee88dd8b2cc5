//! The sample the pipeline works on: what the detector needs of a sample frame, and no more.

use contingency_protocol::imu::SampleRepr;

/// One IMU record, as it travels through the ring.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuSample {
    /// The sensor.
    pub sensor_id: u16,
    /// The sensor's record counter; a jump of more than one means lost records.
    pub counter: u32,
    /// Sync time, µs.
    pub t_us: u64,
    /// Acceleration including gravity, m/s².
    pub accel: [f32; 3],
    /// Angular velocity, rad/s.
    pub gyro: [f32; 3],
}

impl From<&SampleRepr> for ImuSample {
    fn from(s: &SampleRepr) -> ImuSample {
        ImuSample {
            sensor_id: s.sensor_id,
            counter: s.counter,
            t_us: s.timestamp_us,
            accel: s.accel,
            gyro: s.gyro,
        }
    }
}
