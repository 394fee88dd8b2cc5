//! Shimmer3 SD logs (`.bin`, as LogAndStream and SDLog write them) read into raw values,
//! calibrated values and the program's own samples: `contingency decode shimmer` and
//! `contingency import shimmer`.
//!
//! The decoding is the protocol crate's ([`SdLog`]); this module adds the file, the device's
//! own calibration from the header (c = (K·A)⁻¹(u − b)), the vendor software's time (Unix ms
//! = ticks / 32.768, the sync records' line taken off a synchronised trial's), and the
//! columns as the vendor software (Consensys) names them.

use crate::pipeline::ImuSample;
use contingency_protocol::shimmer::{ChannelId, MagChip, SdLog, ShimmerError, TRIADS, Triads};
use std::path::{Path, PathBuf};

/// Why an SD log could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ShimmerFileError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The bytes are not a Shimmer3 SD log.
    #[error("{path}: {source}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, and where.
        source: ShimmerError,
    },
    /// A file of a series whose channels differ from the first file's.
    #[error(
        "{path}: its channels ({this}) differ from the first file's ({first}): one table holds one device's series"
    )]
    Channels {
        /// The file.
        path: PathBuf,
        /// The first file's columns.
        first: String,
        /// This file's.
        this: String,
    },
    /// A Shimmer3R's log (its 384-byte header is not read here).
    #[error(
        "{path}: hardware version {hardware} is not a Shimmer3 (a Shimmer3R's log has a 384-byte header this program does not read)"
    )]
    Hardware {
        /// The file.
        path: PathBuf,
        /// The header's hardware version.
        hardware: u16,
    },
}

/// The battery channel's conversion to mV, as the vendor software's: raw × 3000/4095 × 2.
const VBATT_MV_PER_LSB: f64 = 3000.0 / 4095.0 * 2.0;

/// One SD log, read and ready to calibrate.
#[derive(Debug, Clone)]
pub struct ShimmerFile {
    /// The file.
    pub path: PathBuf,
    /// What it holds.
    pub log: SdLog,
    triads: Triads,
    vbatt: Option<usize>,
}

impl ShimmerFile {
    /// Reads `path`, a log of a board with magnetometer `chip`.
    pub fn open(path: &Path, chip: MagChip) -> Result<ShimmerFile, ShimmerFileError> {
        let bytes =
            contingency_drivers::regular::read(path).map_err(|source| ShimmerFileError::Read {
                path: path.to_owned(),
                source,
            })?;
        let format = |source| ShimmerFileError::Format {
            path: path.to_owned(),
            source,
        };
        let log = SdLog::parse(&bytes, chip).map_err(format)?;
        if log.header.hardware != 3 && log.header.hardware != 0 {
            return Err(ShimmerFileError::Hardware {
                path: path.to_owned(),
                hardware: log.header.hardware,
            });
        }
        let triads = Triads::new(&log.layout, |s| log.header.block(s)).map_err(format)?;
        let vbatt = log.layout.position(ChannelId::VBATT);
        Ok(ShimmerFile {
            path: path.to_owned(),
            log,
            triads,
            vbatt,
        })
    }

    /// Each sample's time, Unix ms (boot-relative if the device's clock was never set), the
    /// sync records' line taken off if `sync` and the trial was synchronised.
    pub fn unix_ms(&self, sync: bool) -> Vec<f64> {
        self.log
            .ticks(sync)
            .into_iter()
            .map(|t| t / 32.768)
            .collect()
    }

    /// The calibrated columns: (Consensys column stem, unit), in the order
    /// [`ShimmerFile::calibrated`] writes them.
    pub fn calibrated_columns(&self) -> Vec<(&'static str, &'static str)> {
        let mut columns = Vec::new();
        for t in self.triads.all() {
            let ids = TRIADS
                .iter()
                .find(|(s, _)| *s == t.sensor)
                .map(|(_, ids)| ids);
            for id in ids.into_iter().flatten() {
                columns.push((id.name(), t.sensor.unit()));
            }
        }
        if self.vbatt.is_some() {
            columns.push(("Battery", "mV"));
        }
        columns
    }

    /// Sample `i`'s calibrated values, in [`ShimmerFile::calibrated_columns`]' order.
    pub fn calibrated(&self, i: usize, out: &mut Vec<f64>) {
        out.clear();
        let row = self.log.sample(i);
        for t in self.triads.all() {
            out.extend_from_slice(&t.apply(row));
        }
        if let Some(p) = self.vbatt {
            out.push(f64::from(row[p]) * VBATT_MV_PER_LSB);
        }
    }

    /// The samples as the movement detector takes them: acceleration from the wide-range
    /// accelerometer (else the low-noise one), angular velocity from the gyroscope (0 without
    /// one), in m/s² and rad/s, at µs since 1970 (the sync applied). `None` without an
    /// accelerometer.
    pub fn imu_samples(&self) -> Option<Vec<ImuSample>> {
        self.triads.accel()?;
        let times = self.log.ticks(true);
        let samples = times
            .iter()
            .enumerate()
            .filter_map(|(i, &ticks)| {
                let (a, g) = self.triads.motion(self.log.sample(i))?;
                Some(ImuSample {
                    sensor_id: 0,
                    counter: 0,
                    t_us: (ticks.max(0.0) / 32_768.0 * 1e6).round() as u64,
                    accel: a.map(|v| v as f32),
                    gyro: g.map(|v| v.to_radians() as f32),
                })
            })
            .collect();
        Some(samples)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use contingency_protocol::shimmer::{Block, SdHeader, Sensor, SensorSet};

    fn write_log(dir: &Path, sensors: SensorSet) -> PathBuf {
        let header = SdHeader {
            divider: 640,
            buffer_size: 1,
            sensors,
            config: [0; 4],
            trial_config: [0; 2],
            mac: [0, 6, 0x66, 0, 0x12, 0x34],
            hardware: 3,
            firmware: (3, 0, 16, 0),
            rtc_diff: 1_700_000_000 * 32_768,
            config_time: 0,
            calibration: [Sensor::WrAccel, Sensor::Gyro, Sensor::Mag, Sensor::LnAccel]
                .map(|s| (s, Block::firmware_default(s, 0))),
            initial_ts: 0,
        };
        let layout = sensors.layout(MagChip::Ahtr);
        let width = layout.channels().len();
        let ts: Vec<u32> = (0..10).map(|i| i * 640).collect();
        // The low-noise accelerometer at rest, z up: raw 2047 − 83 × 9.81 on z (default
        // alignment negates z).
        let mut values = Vec::new();
        for _ in 0..10 {
            let mut row = vec![2047; width];
            if let Some(z) = row.get_mut(2) {
                *z = 2047 + 814;
            }
            values.extend(row);
        }
        let bytes = SdLog::write(&header, MagChip::Ahtr, &ts, &values, &[]).unwrap();
        let path = dir.join("log.bin");
        std::fs::write(&path, bytes).unwrap();
        path
    }

    #[test]
    fn a_log_becomes_samples_in_units_at_unix_time() {
        let dir = std::env::temp_dir().join(format!("shimmer-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = write_log(&dir, SensorSet([0x80, 0x20, 0x00]));
        let file = ShimmerFile::open(&path, MagChip::Ahtr).unwrap();
        assert_eq!(file.calibrated_columns().len(), 4);
        let samples = file.imu_samples().unwrap();
        assert_eq!(samples.len(), 10);
        assert_eq!(samples[0].t_us, 1_700_000_000_000_000);
        assert_eq!(samples[1].t_us - samples[0].t_us, 19_531);
        assert!(
            (samples[0].accel[2] + 814.0 / 83.0).abs() < 1e-5,
            "{:?}",
            samples[0].accel
        );
        let no_accel = write_log(&dir, SensorSet([0x00, 0x20, 0x00]));
        assert!(
            ShimmerFile::open(&no_accel, MagChip::Ahtr)
                .unwrap()
                .imu_samples()
                .is_none()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
