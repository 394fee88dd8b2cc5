//! `contingency import apdm` on APDM Opal recordings written by h5py in the APDM layout
//! (`tests/apdm/write_apdm.py`: two sensors, NUL-padded labels, a gap of missing samples):
//! the known peaks come back, from contiguous and chunked, gzip-compressed datasets, in file
//! format 5's layout and the older one, in HDF5's oldest and newest formats; `fit` takes the
//! result; broken and damaged files are refused by name, never with a panic. No HDF5
//! library is involved on the program's side: every build reads them.
//!
//! h5py is installed with pip into `target/tmp/h5py` (once), or taken from the interpreter
//! named by `CONTINGENCY_H5PY_PYTHON`.

mod common;

use common::{contingency, said, tmp};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// A python3 that can import h5py, and the PYTHONPATH it needs.
fn h5py() -> &'static (PathBuf, Option<PathBuf>) {
    static PYTHON: OnceLock<(PathBuf, Option<PathBuf>)> = OnceLock::new();
    PYTHON.get_or_init(|| {
        if let Some(python) = std::env::var_os("CONTINGENCY_H5PY_PYTHON") {
            return (python.into(), None);
        }
        let dir = common::pip_package("h5py", "h5py", "h5py==3.16.0");
        ("python3".into(), Some(dir))
    })
}

/// The peaks a recording written by `write_apdm.py` holds for each sensor.
#[derive(serde::Deserialize)]
struct Written {
    right: Truth,
    left: Truth,
}

#[derive(serde::Deserialize)]
struct Truth {
    case_id: String,
    peaks: Vec<f64>,
    t_peak_us: Vec<u64>,
}

/// Writes a recording at `path` with `write_apdm.py`'s `args`.
fn write_recording(path: &Path, args: &[&str]) -> Written {
    let (python, pythonpath) = h5py();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/apdm/write_apdm.py");
    let mut command = Command::new(python);
    command.arg(script).arg(path).args(args);
    if let Some(dir) = pythonpath {
        command.env("PYTHONPATH", dir);
    }
    let out = command.output().unwrap();
    assert!(out.status.success(), "{}", said(&out));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn import(files: &[&Path], extra: &[&str], out: &Path) -> std::process::Output {
    contingency()
        .args(["import", "apdm"])
        .args(files)
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// `peaks.csv`'s rows: (t_peak_us, sensor, peak, file).
fn peaks(dir: &Path) -> Vec<(u64, String, f64, String)> {
    let mut reader = csv::Reader::from_path(dir.join("peaks.csv")).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header[..3], ["t_peak_us", "sensor", "peak_mps2"]);
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            (
                r[0].parse().unwrap(),
                r[1].into(),
                r[2].parse().unwrap(),
                r[5].into(),
            )
        })
        .collect()
}

/// Each known kick is found once, at its time, with its peak within 2 %.
fn assert_recovers(found: &[(u64, String, f64, String)], truth: &Truth) {
    assert_eq!(found.len(), truth.peaks.len(), "one movement per kick");
    for ((t, sensor, peak, _), (want_t, want)) in
        found.iter().zip(truth.t_peak_us.iter().zip(&truth.peaks))
    {
        assert_eq!(sensor, &truth.case_id);
        assert_eq!(t, want_t, "the peak's time");
        assert!(
            (peak - want).abs() <= 0.02 * want,
            "peak {peak} against {want}"
        );
    }
}

#[test]
fn the_known_peaks_of_a_recording_come_back_and_fit_takes_them() {
    let dir = tmp("import-known");
    let file = dir.join("U20-2026-11-02.h5");
    let written = write_recording(&file, &[]);
    let out = dir.join("out");
    // Two sensors: the choice is needed, and the error lists both with their labels.
    let refused = import(&[&file], &[], &out);
    assert_eq!(refused.status.code(), Some(2));
    let text = said(&refused);
    assert!(text.contains("--sensor"), "{text}");
    assert!(
        text.contains("XI-000101 (\"Right Foot\")"),
        "NUL bytes stripped: {text}"
    );
    assert!(text.contains("XI-000102 (\"Left Foot\")"), "{text}");

    let done = import(&[&file], &["--sensor", "right foot"], &out);
    assert!(done.status.success(), "{}", said(&done));
    assert_recovers(&peaks(&out), &written.right);
    assert!(said(&done).contains("40 movements"), "{}", said(&done));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("import.json")).unwrap()).unwrap();
    assert_eq!(summary["peaks"]["n"], 40);
    let max = written.right.peaks.iter().copied().fold(0.0, f64::max);
    let got = summary["peaks"]["max"].as_f64().unwrap();
    assert!((got - max).abs() <= 0.02 * max, "max {got} against {max}");

    // By case id, the other sensor.
    let left = dir.join("left");
    let done = import(&[&file], &["--sensor", "XI-000102"], &left);
    assert!(done.status.success(), "{}", said(&done));
    assert_recovers(&peaks(&left), &written.left);

    let fitted = contingency()
        .args(["fit", "--infant", "U20", "--peaks"])
        .arg(out.join("peaks.csv"))
        .arg("--out")
        .arg(dir.join("U20.toml"))
        .output()
        .unwrap();
    assert!(fitted.status.success(), "{}", said(&fitted));
    let profile = std::fs::read_to_string(dir.join("U20.toml")).unwrap();
    assert!(profile.contains("n = 40"), "{profile}");
}

#[test]
fn several_recordings_of_one_infant_go_into_one_peaks_file() {
    let dir = tmp("import-several");
    let first = dir.join("first.h5");
    let second = dir.join("second.h5");
    let a = write_recording(&first, &["--seed", "1"]);
    let b = write_recording(&second, &["--seed", "2", "--start-unix-s", "1767830400"]);
    let out = dir.join("out");
    let done = import(&[&first, &second], &["--sensor", "Right Foot"], &out);
    assert!(done.status.success(), "{}", said(&done));
    let rows = peaks(&out);
    let (from_first, from_second): (Vec<_>, Vec<_>) =
        rows.into_iter().partition(|r| r.3 == "first.h5");
    assert_recovers(&from_first, &a.right);
    assert_recovers(&from_second, &b.right);
}

#[test]
fn broken_recordings_are_refused_naming_what_is_missing() {
    let dir = tmp("import-broken");
    let out = dir.join("out");
    let not_hdf5 = dir.join("notes.h5");
    std::fs::write(&not_hdf5, "infant slept through the session\n").unwrap();
    let refused = import(&[&not_hdf5], &[], &out);
    assert_eq!(refused.status.code(), Some(2));
    assert!(
        said(&refused).contains("notes.h5: not an HDF5 file"),
        "{}",
        said(&refused)
    );

    let no_gyro = dir.join("no-gyro.h5");
    write_recording(&no_gyro, &["--drop", "Gyroscope"]);
    let refused = import(&[&no_gyro], &["--sensor", "Right Foot"], &out);
    assert_eq!(refused.status.code(), Some(2));
    let text = said(&refused);
    assert!(text.contains("/Sensors/XI-000101/Gyroscope"), "{text}");

    let same = dir.join("same-labels.h5");
    write_recording(&same, &["--left-label", "Right Foot"]);
    let refused = import(&[&same], &["--sensor", "Right Foot"], &out);
    assert_eq!(refused.status.code(), Some(2));
    assert!(
        said(&refused).contains("several sensors"),
        "{}",
        said(&refused)
    );
    let refused = import(&[&same], &["--sensor", "Left Hand"], &out);
    assert!(
        said(&refused).contains("no sensor is \"Left Hand\""),
        "{}",
        said(&refused)
    );
    assert!(
        !out.join("peaks.csv").exists(),
        "nothing is written for a refused import"
    );
}

#[test]
fn every_layout_and_storage_an_apdm_file_uses_reads_the_same_peaks() {
    let dir = tmp("import-layouts");
    let variants: [(&str, &[&str]); 5] = [
        ("chunked-gzip", &["--chunked"]),
        ("old-layout", &["--old-layout"]),
        ("old-layout-chunked", &["--old-layout", "--chunked"]),
        ("hdf5-1.10", &["--chunked", "--libver", "v110"]),
        ("hdf5-latest", &["--chunked", "--libver", "latest"]),
    ];
    for (name, args) in variants {
        let file = dir.join(format!("{name}.h5"));
        let written = write_recording(&file, args);
        let out = dir.join(name);
        let done = import(&[&file], &["--sensor", "Right Foot"], &out);
        assert!(done.status.success(), "{name}: {}", said(&done));
        assert_recovers(&peaks(&out), &written.right);
        let refused = import(&[&file], &[], &out);
        assert!(
            said(&refused).contains("XI-000102 (\"Left Foot\")"),
            "{name}: {}",
            said(&refused)
        );
    }
}

#[test]
fn a_damaged_recording_is_refused_never_a_panic() {
    let dir = tmp("import-damaged");
    let file = dir.join("whole.h5");
    write_recording(&file, &["--chunked", "--kicks", "8"]);
    let bytes = std::fs::read(&file).unwrap();
    // A seeded walk over the damage a disk or a transfer does: bytes overwritten in the
    // metadata at the front and anywhere, the file cut short.
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = |below: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % below as u64) as usize
    };
    let out = dir.join("out");
    for i in 0..60 {
        let mut damaged = bytes.clone();
        match i % 3 {
            0 => {
                for _ in 0..1 + next(16) {
                    let at = next(4096.min(damaged.len()));
                    damaged[at] = next(256) as u8;
                }
            }
            1 => damaged.truncate(next(damaged.len())),
            _ => {
                let at = next(damaged.len() - 8);
                for b in &mut damaged[at..at + 8] {
                    *b = next(256) as u8;
                }
            }
        }
        let path = dir.join(format!("damaged-{i}.h5"));
        std::fs::write(&path, &damaged).unwrap();
        let done = import(&[&path], &["--sensor", "Right Foot"], &out);
        let code = done.status.code();
        assert!(
            matches!(code, Some(0) | Some(2)),
            "{i}: {code:?} {}",
            said(&done)
        );
        if code == Some(2) {
            assert!(
                said(&done).contains(&format!("damaged-{i}.h5")),
                "{}",
                said(&done)
            );
        }
    }
}
