//! The byte stream of a simulated IMU access point (docs/imu-protocol.md).

use crate::infant::KickingInfant;
use contingency_model::STANDARD_GRAVITY;
use contingency_protocol::imu::{
    ApState, DeviceListRepr, IdentityRepr, Kind, List, MAX_FRAME_LEN, OutputRate, ReplyCode,
    ReplyRepr, Repr, SampleRepr, SampleStatus, SensorFlags, SensorInfo, StatusRepr,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, UnitSphere};

/// A sensor strapped to a limb: gravity in a fixed orientation plus white sensor noise, and
/// the simulated infant's kicks when it is the kicking leg.
#[derive(Debug, Clone)]
struct Sensor {
    id: u16,
    /// Unit vector of gravity in the sensor's frame.
    down: [f32; 3],
    /// The axis the shank turns about in a kick: perpendicular to gravity.
    hinge: [f32; 3],
    field: [f32; 3],
}

/// A simulated access point streaming its sensors: sample frames of every sensor per record
/// tick at the output rate, a status frame every second of sync time.
#[derive(Debug)]
pub struct AccessPoint {
    sensors: Vec<Sensor>,
    rate: OutputRate,
    t0_us: u64,
    tick: u64,
    /// The tick at `start`: record counters count from it, from 0.
    start_tick: u64,
    next_status_us: u64,
    rng: ChaCha8Rng,
    accel_noise: Normal<f32>,
    gyro_noise: Normal<f32>,
}

/// Noise of a resting sensor: accelerometer 0.05 m/s², gyroscope 0.01 rad/s, per axis (sd).
pub(crate) const ACCEL_NOISE_SD: f32 = 0.05;
pub(crate) const GYRO_NOISE_SD: f32 = 0.01;
/// A sensor strapped to a leg sits near skin temperature.
const SKIN_TEMPERATURE_CDEG: i16 = 3300;
/// Radio and buffering delay of a record, as an unbuffered Opal stream reports (about 30 ms).
const RADIO_LATENCY_US: u32 = 30_000;

impl AccessPoint {
    /// An access point with sensors `ids` at `rate`, whose sync clock reads `t0_us` at start;
    /// orientations and noise come from `seed`.
    pub fn new(ids: &[u16], rate: OutputRate, t0_us: u64, seed: u64) -> AccessPoint {
        AccessPoint::resumed(ids, rate, t0_us, seed, 0)
    }

    /// The same access point started `first_tick` record ticks after its power-on: its
    /// clock (and the infant) go on from there, its record counters begin at 0, as they do
    /// at every `start` (a device that stayed powered while its link was away).
    pub fn resumed(
        ids: &[u16],
        rate: OutputRate,
        t0_us: u64,
        seed: u64,
        first_tick: u64,
    ) -> AccessPoint {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sensors = ids
            .iter()
            .map(|&id| {
                let down: [f32; 3] = UnitSphere.sample(&mut rng);
                Sensor {
                    id,
                    down,
                    hinge: perpendicular(down),
                    field: [21.0, -4.5, 40.0],
                }
            })
            .collect();
        AccessPoint {
            sensors,
            rate,
            t0_us,
            tick: first_tick,
            start_tick: first_tick,
            next_status_us: t0_us + first_tick * 1_000_000 / u64::from(rate.hz()),
            rng,
            accel_noise: Normal::new(0.0, ACCEL_NOISE_SD).expect("valid sd"),
            gyro_noise: Normal::new(0.0, GYRO_NOISE_SD).expect("valid sd"),
        }
    }

    /// The answers to a host's handshake (identify, list sensors, configure, time sync,
    /// start, with sequence numbers 1 to 5), as the access point would send them.
    pub fn handshake(&self, out: &mut Vec<u8>) {
        let infos: Vec<SensorInfo> = self
            .sensors
            .iter()
            .map(|s| SensorInfo {
                sensor_id: s.id,
                flags: SensorFlags::ONLINE | SensorFlags::STREAMING,
                battery_pct: 90,
                rssi_dbm: -50,
            })
            .collect();
        let max_sensors = u8::try_from(self.sensors.len().max(6)).unwrap_or(u8::MAX);
        emit(
            out,
            &Repr::Identity(IdentityRepr {
                seq: 1,
                protocol_version: 1,
                firmware: [1, 0, 0],
                serial_number: 0x5100_0001,
                max_sensors,
            }),
        );
        emit(
            out,
            &Repr::DeviceList(DeviceListRepr {
                seq: 2,
                sensors: List::Items(&infos),
            }),
        );
        for (seq, command) in [(3, Kind::Configure), (4, Kind::TimeSync), (5, Kind::Start)] {
            emit(
                out,
                &Repr::Reply(ReplyRepr {
                    seq,
                    command,
                    code: ReplyCode::Ack,
                }),
            );
        }
    }

    /// The sync time of the next record tick, µs.
    pub fn next_time_us(&self) -> u64 {
        self.t0_us + self.tick * 1_000_000 / u64::from(self.rate.hz())
    }

    /// Appends the frames of the next record tick (a status frame first when a second of
    /// sync time has passed) and returns the tick's sync time. With `infant`, its leg's
    /// sensor carries its kicks.
    pub fn next_tick(&mut self, out: &mut Vec<u8>, mut infant: Option<&mut KickingInfant>) -> u64 {
        let t = self.next_time_us();
        if t >= self.next_status_us {
            emit(
                out,
                &Repr::Status(StatusRepr {
                    ap_time_us: t,
                    state: ApState::Streaming,
                    sensors_online: u8::try_from(self.sensors.len()).unwrap_or(u8::MAX),
                    rate: Some(self.rate),
                    dropped_records: 0,
                }),
            );
            self.next_status_us += 1_000_000;
        }
        let counter = u32::try_from((self.tick - self.start_tick) % (1 << 32)).unwrap_or_default();
        let powered_us = t - self.t0_us;
        for i in 0..self.sensors.len() {
            let s = &self.sensors[i];
            let (id, down, hinge, field) = (s.id, s.down, s.hinge, s.field);
            let (lift, turn) = match infant.as_deref_mut() {
                Some(infant) if infant.leg() == id => infant.at(powered_us, self.t0_us),
                _ => (0.0, 0.0),
            };
            let mut accel = down.map(|d| d * (STANDARD_GRAVITY + lift));
            let mut gyro = hinge.map(|h| h * turn);
            for a in &mut accel {
                *a += self.accel_noise.sample(&mut self.rng);
            }
            for g in &mut gyro {
                *g += self.gyro_noise.sample(&mut self.rng);
            }
            let mag = field.map(|m| m + self.rng.random_range(-0.5..0.5f32));
            emit(
                out,
                &Repr::Sample(SampleRepr {
                    sensor_id: id,
                    status: SampleStatus::empty(),
                    counter,
                    timestamp_us: t,
                    accel,
                    gyro,
                    mag,
                    temperature_cdeg: SKIN_TEMPERATURE_CDEG,
                    latency_us: RADIO_LATENCY_US,
                }),
            );
        }
        self.tick += 1;
        t
    }
}

/// A unit vector perpendicular to the unit vector `v`.
pub(crate) fn perpendicular(v: [f32; 3]) -> [f32; 3] {
    // Cross with the axis least aligned with v.
    let axis = if v[0].abs() < 0.6 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let c = [
        v[1] * axis[2] - v[2] * axis[1],
        v[2] * axis[0] - v[0] * axis[2],
        v[0] * axis[1] - v[1] * axis[0],
    ];
    let n = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    c.map(|x| x / n)
}

/// Appends one frame; the access point only builds frames its own kinds allow.
fn emit(out: &mut Vec<u8>, repr: &Repr<'_>) {
    let mut buf = [0u8; MAX_FRAME_LEN];
    match repr.emit(&mut buf) {
        Ok(n) => out.extend_from_slice(&buf[..n]),
        Err(e) => unreachable!("the simulator built an invalid {} frame: {e}", repr.kind()),
    }
}
