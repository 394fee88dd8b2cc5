//! APDM Opal recordings (HDF5, as the APDM software writes them), in either layout:
//!
//! - **file format 5** (today's Motion Studio and Mobility Lab): `/Sensors/<case id>/`
//!   `Accelerometer` (N × 3, m/s²), `Gyroscope` (N × 3, rad/s) and `Time` (N, µs since the
//!   Unix epoch); `/Sensors/<case id>/Configuration`'s attributes hold `Label 0` (where the
//!   sensor was worn; fixed-length and often padded with NUL bytes) and `Sample Rate`.
//!   `Processed` and `Annotations` beside `Sensors` are not read.
//! - **formats 1–3** (older software): `/<case id>/Calibrated/Accelerometers`, `Gyroscopes`
//!   and `/<case id>/Time`, the attributes on the `/<case id>` group itself.
//!
//! Read with `rust-hdf5`, a reader in Rust: no HDF5 library is needed, so every build reads
//! them. Contiguous and chunked datasets, gzip-compressed chunks, and the object headers of
//! HDF5 1.8 to 2.0 all read (docs/devices.md, "Past recordings"). A file it cannot read is
//! refused with what the reader said, never a panic.

use crate::pipeline::ImuSample;
use rust_hdf5::{H5Attribute, H5File, H5Group};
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
    /// Where its datasets are.
    layout: Layout,
}

/// Which of APDM's layouts a file has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    /// File format 5: `/Sensors/<case id>/…`.
    Sensors,
    /// Formats 1–3: `/<case id>/Calibrated/…`.
    Cases,
}

impl Layout {
    /// The group of `case_id`'s datasets, and its accelerometer's and gyroscope's names.
    fn datasets(self, case_id: &str) -> (String, &'static str, &'static str) {
        match self {
            Layout::Sensors => (format!("/Sensors/{case_id}"), "Accelerometer", "Gyroscope"),
            Layout::Cases => (
                format!("/{case_id}"),
                "Calibrated/Accelerometers",
                "Calibrated/Gyroscopes",
            ),
        }
    }

    /// The group whose attributes describe `case_id`.
    fn configuration(self, case_id: &str) -> String {
        match self {
            Layout::Sensors => format!("/Sensors/{case_id}/Configuration"),
            Layout::Cases => format!("/{case_id}"),
        }
    }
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
    /// Not an HDF5 file, or one the reader cannot open.
    #[error("{path}: not an HDF5 file this program can read ({reason})")]
    NotHdf5 {
        /// The file.
        path: PathBuf,
        /// What the reader said.
        reason: String,
    },
    /// A group, dataset or attribute the layout needs is missing or unreadable.
    #[error("{path}: {what}: {reason}")]
    Missing {
        /// The file.
        path: PathBuf,
        /// The object, as an HDF5 path.
        what: String,
        /// What the reader said.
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
        return "no sensors (no /Sensors/<case id> and no /<case id>/Calibrated)".into();
    }
    let names: Vec<String> = sensors.iter().map(ToString::to_string).collect();
    names.join(", ")
}

/// An open recording.
pub struct Recording {
    path: PathBuf,
    file: H5File,
}

impl Recording {
    /// Opens `path` read-only.
    pub fn open(path: &Path) -> Result<Recording, ApdmError> {
        let file = H5File::open(path).map_err(|e| ApdmError::NotHdf5 {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
        Ok(Recording {
            path: path.to_owned(),
            file,
        })
    }

    fn missing(&self, what: &str) -> impl FnOnce(rust_hdf5::Hdf5Error) -> ApdmError + '_ {
        let what = what.to_owned();
        move |e| ApdmError::Missing {
            path: self.path.clone(),
            what,
            reason: e.to_string(),
        }
    }

    fn group(&self, at: &str) -> Result<H5Group, ApdmError> {
        let root = self.file.root_group();
        match at.trim_start_matches('/') {
            "" => Ok(root),
            inner => root.group(inner).map_err(self.missing(at)),
        }
    }

    /// The sensors, in the file's order: under `/Sensors` (format 5), or else the root's
    /// groups that hold `Calibrated` data (formats 1–3).
    pub fn sensors(&self) -> Result<Vec<SensorInfo>, ApdmError> {
        let root = self.group("/")?;
        let top = root.group_names().map_err(self.missing("/"))?;
        if top.iter().any(|g| g == "Sensors") {
            let sensors = self.group("/Sensors")?;
            let names = sensors.group_names().map_err(self.missing("/Sensors"))?;
            return names
                .iter()
                .map(|id| self.sensor(id, Layout::Sensors))
                .collect();
        }
        let mut found = Vec::new();
        for id in &top {
            let holds = self
                .group(&format!("/{id}"))
                .and_then(|g| g.group_names().map_err(self.missing(&format!("/{id}"))))?;
            if holds.iter().any(|g| g == "Calibrated") {
                found.push(self.sensor(id, Layout::Cases)?);
            }
        }
        Ok(found)
    }

    fn sensor(&self, case_id: &str, layout: Layout) -> Result<SensorInfo, ApdmError> {
        let at = layout.configuration(case_id);
        let conf = self.group(&at)?;
        let names = conf.attr_names().map_err(self.missing(&at))?;
        let attr = |name: &str| {
            names
                .iter()
                .any(|n| n == name)
                .then(|| conf.attr(name))
                .transpose()
                .map_err(self.missing(&format!("{at} `{name}`")))
        };
        let label = match attr("Label 0")? {
            Some(a) => read_text(&a).map_err(self.missing(&format!("{at} `Label 0`")))?,
            None => String::new(),
        };
        let rate = match attr("Sample Rate")? {
            Some(a) => Some(a),
            None => attr("SampleRate")?,
        };
        Ok(SensorInfo {
            case_id: case_id.to_owned(),
            label,
            rate_hz: rate.as_ref().and_then(read_number),
            layout,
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
        let (base, accel_at, gyro_at) = sensor.layout.datasets(&sensor.case_id);
        let time: Vec<u64> = self.dataset(&format!("{base}/Time"), None)?;
        let accel = self.dataset::<f64>(&format!("{base}/{accel_at}"), Some(time.len()))?;
        let gyro = self.dataset::<f64>(&format!("{base}/{gyro_at}"), Some(time.len()))?;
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
                .ok_or_else(|| value(accel_at, row, not_a_reading(&accel, row)))?;
            let g = reading(&gyro[row * 3..row * 3 + 3])
                .ok_or_else(|| value(gyro_at, row, not_a_reading(&gyro, row)))?;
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

    /// A dataset's values in memory order, converted to `T` (a float dataset of either
    /// width as `f64`; an integer one as `u64`): N values, or N × 3 when `rows` is given (N
    /// must be `rows`).
    fn dataset<T: rust_hdf5::dataset::ReadNumeric>(
        &self,
        at: &str,
        rows: Option<usize>,
    ) -> Result<Vec<T>, ApdmError> {
        let ds = self.file.dataset(at).map_err(self.missing(at))?;
        let shape: Vec<usize> = ds
            .shape()
            .map_err(self.missing(at))?
            .into_iter()
            .map(|d| usize::try_from(d).unwrap_or(usize::MAX))
            .collect();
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
        ds.read_numeric_as::<T>().map_err(self.missing(at))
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
fn read_text(attr: &H5Attribute) -> rust_hdf5::Result<String> {
    let text = attr.read_string()?;
    Ok(text
        .trim_matches(|c: char| c == '\0' || c.is_whitespace())
        .to_owned())
}

/// A numeric attribute's one value, integer or float, as `f64`.
fn read_number(attr: &H5Attribute) -> Option<f64> {
    let one = |v: Vec<f64>| (v.len() == 1).then(|| v[0]);
    match attr.read_numeric_as::<f64>() {
        Ok(v) => one(v),
        Err(_) => one(attr
            .read_numeric_as::<u64>()
            .ok()?
            .into_iter()
            .map(|x| x as f64)
            .collect()),
    }
}
