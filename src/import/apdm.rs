//! APDM Opal recordings (HDF5, the layout the APDM software writes, file format 5):
//! `/Sensors/<case id>/Accelerometer` (N × 3, m/s²), `Gyroscope` (N × 3, rad/s), `Time` (N,
//! µs since the Unix epoch) and `/Sensors/<case id>/Configuration`, whose attributes hold
//! `Label 0` (where the sensor was worn; fixed-length and often padded with NUL bytes) and
//! `Sample Rate`. `Processed` and `Annotations` beside `Sensors` are not read.
//!
//! Read through the HDF5 C library (the `hdf5-metno` binding), so this module is in builds
//! with the `apdm` feature only.

use crate::pipeline::ImuSample;
use hdf5::types::{FixedAscii, FixedUnicode, TypeDescriptor, VarLenAscii, VarLenUnicode};
use std::path::{Path, PathBuf};

/// A sensor of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorInfo {
    /// Its case id (the group's name under `/Sensors`).
    pub case_id: String,
    /// `Label 0`, NUL bytes and spaces stripped ("" when absent).
    pub label: String,
    /// `Sample Rate`, Hz, when given.
    pub rate_hz: Option<f64>,
}

impl std::fmt::Display for SensorInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.label.as_str() {
            "" => write!(f, "{} (no label)", self.case_id),
            label => write!(f, "{} ({label:?})", self.case_id),
        }
    }
}

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ApdmError {
    /// Not an HDF5 file, or one the library cannot open.
    #[error("{path}: not an HDF5 file the HDF5 library can open ({reason})")]
    NotHdf5 {
        /// The file.
        path: PathBuf,
        /// What the library said.
        reason: String,
    },
    /// A group, dataset or attribute the layout needs is missing or unreadable.
    #[error("{path}: {what}: {reason}")]
    Missing {
        /// The file.
        path: PathBuf,
        /// The object, as an HDF5 path.
        what: String,
        /// What the library said.
        reason: String,
    },
    /// A dataset of the wrong shape.
    #[error("{path}: {dataset} has shape {found:?}, expected {expected}")]
    Shape {
        /// The file.
        path: PathBuf,
        /// The dataset.
        dataset: String,
        /// Its shape.
        found: Vec<usize>,
        /// What it should be.
        expected: String,
    },
    /// A value no sensor gives, or time that does not increase.
    #[error("{path}: {dataset} row {row}: {problem}")]
    Value {
        /// The file.
        path: PathBuf,
        /// The dataset.
        dataset: String,
        /// Row, from 0.
        row: usize,
        /// What is wrong.
        problem: String,
    },
    /// The sensor asked for is not in the file, or `--sensor` is needed.
    #[error("{path}: {problem}; the file has {}", list(.sensors))]
    Choice {
        /// The file.
        path: PathBuf,
        /// What is wrong with the choice.
        problem: String,
        /// The sensors the file has.
        sensors: Vec<SensorInfo>,
    },
}

fn list(sensors: &[SensorInfo]) -> String {
    if sensors.is_empty() {
        return "no sensors under /Sensors".into();
    }
    let names: Vec<String> = sensors.iter().map(ToString::to_string).collect();
    names.join(", ")
}

/// An open recording.
pub struct Recording {
    path: PathBuf,
    file: hdf5::File,
}

impl Recording {
    /// Opens `path` read-only.
    pub fn open(path: &Path) -> Result<Recording, ApdmError> {
        let file = hdf5::File::open(path).map_err(|e| ApdmError::NotHdf5 {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
        Ok(Recording {
            path: path.to_owned(),
            file,
        })
    }

    fn missing(&self, what: &str) -> impl FnOnce(hdf5::Error) -> ApdmError + '_ {
        let what = what.to_owned();
        move |e| ApdmError::Missing {
            path: self.path.clone(),
            what,
            reason: e.to_string(),
        }
    }

    /// The sensors under `/Sensors`, in the file's order.
    pub fn sensors(&self) -> Result<Vec<SensorInfo>, ApdmError> {
        let group = self
            .file
            .group("Sensors")
            .map_err(self.missing("/Sensors"))?;
        let names = group.member_names().map_err(self.missing("/Sensors"))?;
        names.into_iter().map(|id| self.sensor(&id)).collect()
    }

    fn sensor(&self, case_id: &str) -> Result<SensorInfo, ApdmError> {
        let at = format!("/Sensors/{case_id}/Configuration");
        let conf = self.file.group(&at).map_err(self.missing(&at))?;
        let label = match conf.attr("Label 0") {
            Ok(attr) => read_text(&attr).map_err(self.missing(&format!("{at} `Label 0`")))?,
            Err(_) => String::new(),
        };
        let rate_hz = conf
            .attr("Sample Rate")
            .and_then(|a| a.read_scalar::<f64>())
            .ok();
        Ok(SensorInfo {
            case_id: case_id.to_owned(),
            label,
            rate_hz,
        })
    }

    /// The sensor `wanted` names, by case id or by label (case and surrounding spaces
    /// ignored); with no name, the file's only sensor.
    pub fn choose(&self, wanted: Option<&str>) -> Result<SensorInfo, ApdmError> {
        let sensors = self.sensors()?;
        let refuse = |problem: String, sensors: Vec<SensorInfo>| ApdmError::Choice {
            path: self.path.clone(),
            problem,
            sensors,
        };
        let Some(wanted) = wanted else {
            return match sensors.as_slice() {
                [one] => Ok(one.clone()),
                _ => Err(refuse("name the sensor with --sensor".into(), sensors)),
            };
        };
        if let Some(s) = sensors.iter().find(|s| s.case_id == wanted) {
            return Ok(s.clone());
        }
        let key = wanted.trim().to_lowercase();
        let matching: Vec<&SensorInfo> = sensors
            .iter()
            .filter(|s| s.label.to_lowercase() == key)
            .collect();
        match matching.as_slice() {
            [one] => Ok((*one).clone()),
            [] => Err(refuse(format!("no sensor is {wanted:?}"), sensors)),
            _ => Err(refuse(
                format!("{wanted:?} is the label of several sensors: name one by case id"),
                sensors,
            )),
        }
    }

    /// The samples of `sensor`, in the file's order, counters numbered from time (so a
    /// stretch the radio lost is a gap, as in a live session).
    pub fn samples(&self, sensor: &SensorInfo) -> Result<Vec<ImuSample>, ApdmError> {
        let base = format!("/Sensors/{}", sensor.case_id);
        let time: Vec<u64> = self.dataset(&format!("{base}/Time"), None)?;
        let accel = self.dataset::<f64>(&format!("{base}/Accelerometer"), Some(time.len()))?;
        let gyro = self.dataset::<f64>(&format!("{base}/Gyroscope"), Some(time.len()))?;
        let value = |dataset: &str, row: usize, problem: String| ApdmError::Value {
            path: self.path.clone(),
            dataset: format!("{base}/{dataset}"),
            row,
            problem,
        };
        if let Some(row) = time.windows(2).position(|w| w[1] <= w[0]) {
            let problem = format!("{} does not come after {}", time[row + 1], time[row]);
            return Err(value("Time", row + 1, problem));
        }
        let mut samples = Vec::with_capacity(time.len());
        for (row, &t_us) in time.iter().enumerate() {
            let a = reading(&accel[row * 3..row * 3 + 3])
                .ok_or_else(|| value("Accelerometer", row, not_a_reading(&accel, row)))?;
            let g = reading(&gyro[row * 3..row * 3 + 3])
                .ok_or_else(|| value("Gyroscope", row, not_a_reading(&gyro, row)))?;
            samples.push(ImuSample {
                sensor_id: 0,
                counter: 0,
                t_us,
                accel: a,
                gyro: g,
            });
        }
        Ok(samples)
    }

    /// A dataset's values in memory order: N values, or N × 3 when `rows` is given (N must
    /// be `rows`).
    fn dataset<T: hdf5::H5Type>(&self, at: &str, rows: Option<usize>) -> Result<Vec<T>, ApdmError> {
        let ds = self.file.dataset(at).map_err(self.missing(at))?;
        let shape = ds.shape();
        let expected = match rows {
            None => (shape.len() == 1).then_some(()).ok_or("N".to_owned()),
            Some(n) => (shape == [n, 3]).then_some(()).ok_or(format!("{n} × 3")),
        };
        if let Err(expected) = expected {
            return Err(ApdmError::Shape {
                path: self.path.clone(),
                dataset: at.to_owned(),
                found: shape,
                expected,
            });
        }
        ds.read_raw::<T>().map_err(self.missing(at))
    }
}

/// Three finite values within ±10 000 (SI units), as `f32`.
fn reading(v: &[f64]) -> Option<[f32; 3]> {
    let ok = |x: f64| x.is_finite() && x.abs() <= 1e4;
    v.iter()
        .all(|x| ok(*x))
        .then(|| [v[0] as f32, v[1] as f32, v[2] as f32])
}

fn not_a_reading(values: &[f64], row: usize) -> String {
    format!(
        "{:?} is not a reading a sensor gives (finite, within ±10000)",
        &values[row * 3..row * 3 + 3]
    )
}

/// A string attribute of any of HDF5's string types, NUL bytes and spaces stripped.
fn read_text(attr: &hdf5::Attribute) -> hdf5::Result<String> {
    let text = match attr.dtype()?.to_descriptor()? {
        TypeDescriptor::FixedAscii(_) => attr.read_scalar::<FixedAscii<1024>>()?.to_string(),
        TypeDescriptor::FixedUnicode(_) => attr.read_scalar::<FixedUnicode<1024>>()?.to_string(),
        TypeDescriptor::VarLenAscii => attr.read_scalar::<VarLenAscii>()?.to_string(),
        TypeDescriptor::VarLenUnicode => attr.read_scalar::<VarLenUnicode>()?.to_string(),
        other => return Err(format!("is {other}, not a string").into()),
    };
    Ok(text
        .trim_matches(|c: char| c == '\0' || c.is_whitespace())
        .to_owned())
}
