//! Real Shimmer3 SD logs against the vendor software's own numbers: the recordings in
//! pyshimmer 1.0.0's sdist and the Consensys CSVs that ship with them, decoded by
//! `contingency decode shimmer --csv`.
//!
//! Raw values must equal the "uncalibrated" CSVs exactly, calibrated inertial values the
//! calibrated CSV within 1e-9 relative, and timestamps the CSVs' Unix ms within 0.001 ms (the
//! sync records applied for the synchronised file). `cargo test --test shimmer_vendor --
//! --nocapture` prints the comparison table docs/devices.md shows.

mod common;

use std::collections::HashMap;
use std::path::Path;

/// A CSV as columns by name.
struct Table {
    columns: HashMap<String, Vec<f64>>,
    rows: usize,
}

/// Reads Consensys' export (a `"sep=X"` line, names, units, rows; a trailing separator).
fn consensys(path: &Path) -> Table {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let sep = if lines.next().unwrap().contains('\t') {
        '\t'
    } else {
        ','
    };
    let names: Vec<String> = lines.next().unwrap().split(sep).map(String::from).collect();
    lines.next(); // units
    table(
        names,
        lines.map(|l| l.split(sep).map(String::from).collect()),
    )
}

/// Reads `decode shimmer --csv`'s output.
fn ours(csv: &str) -> Table {
    let mut lines = csv.lines();
    let names: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    table(
        names,
        lines.map(|l| l.split(',').map(String::from).collect()),
    )
}

fn table(names: Vec<String>, rows: impl Iterator<Item = Vec<String>>) -> Table {
    let mut columns: HashMap<String, Vec<f64>> = HashMap::new();
    let mut n = 0;
    for row in rows {
        n += 1;
        for (name, v) in names.iter().zip(row) {
            if name.is_empty() {
                continue;
            }
            columns
                .entry(name.clone())
                .or_default()
                .push(v.parse().unwrap());
        }
    }
    Table { columns, rows: n }
}

/// Our column for one of Consensys': the device prefix dropped (the longest tail of the name,
/// cut at an underscore, that we have), a channel the lab renamed in Consensys (EMG, PPG) by
/// its channel's name.
fn our_name(theirs: &str, ours: &Table) -> String {
    const ALIASES: [(&str, &str); 5] = [
        ("PPG_TimestampSync_Unix_CAL", "Timestamp_Unix_CAL"),
        ("EMG_CH1_24BIT", "EXG1_CH1_24BIT"),
        ("EMG_CH2_24BIT", "EXG1_CH2_24BIT"),
        ("PPG_Int_Exp_A13", "Int_Exp_A13"),
        ("PPG_A13", "Int_Exp_A13"),
    ];
    let aliased = |stem: &str| {
        ALIASES
            .iter()
            .find_map(|(from, to)| stem.strip_prefix(from).map(|rest| format!("{to}{rest}")))
            .unwrap_or_else(|| stem.to_owned())
    };
    let tails = std::iter::once(0).chain(theirs.match_indices('_').map(|(i, _)| i + 1));
    tails
        .map(|i| aliased(&theirs[i..]))
        .find(|name| ours.columns.contains_key(name))
        .unwrap_or_else(|| panic!("no column of ours for {theirs}"))
}

fn decode(file: &Path, extra: &[&str]) -> String {
    let out = common::contingency()
        .args(["decode", "shimmer", "--csv"])
        .args(extra)
        .arg(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Compares every column of Consensys' file with ours; returns the table's lines.
fn compare(bin: &Path, csv: &Path, tolerance: impl Fn(&str) -> (f64, f64)) -> Vec<String> {
    let ours = ours(&decode(bin, &[]));
    let theirs = consensys(csv);
    assert_eq!(ours.rows, theirs.rows, "{}", bin.display());
    let mut lines = Vec::new();
    let mut names: Vec<&String> = theirs.columns.keys().collect();
    names.sort();
    for name in names {
        let mine = our_name(name, &ours);
        let a = &ours.columns[&mine];
        let b = &theirs.columns[name];
        let (abs_tol, rel_tol) = tolerance(&mine);
        let (mut max_abs, mut max_rel) = (0.0f64, 0.0f64);
        for (row, (x, y)) in a.iter().zip(b).enumerate() {
            let d = (x - y).abs();
            max_abs = max_abs.max(d);
            if *y != 0.0 {
                max_rel = max_rel.max(d / y.abs());
            }
            assert!(
                d <= abs_tol || d <= rel_tol * y.abs(),
                "{} row {row} {mine}: {x} against Consensys' {y}",
                bin.display()
            );
        }
        let file = bin.file_name().unwrap().to_string_lossy();
        lines.push(format!(
            "| {file} | {mine} | {} | {max_abs:.2e} | {max_rel:.2e} |",
            a.len()
        ));
    }
    lines
}

/// Raw values exact, timestamps within 0.001 ms, calibrated values within 1e-9 relative.
fn tolerance(column: &str) -> (f64, f64) {
    if column.starts_with("Timestamp") {
        (0.001, 0.0)
    } else if column.ends_with("_CAL") {
        (1e-12, 1e-9)
    } else {
        (0.0, 0.0)
    }
}

#[test]
fn the_vendor_software_numbers_are_reproduced() {
    let r = common::pyshimmer_resources();
    let mut table = vec![
        "| file | column | rows | max abs diff | max rel diff |".to_owned(),
        "|---|---|---:|---:|---:|".to_owned(),
    ];
    for (bin, csv) in [
        ("triaxcal_sample.bin", "triaxcal_uncalibrated.csv"),
        ("triaxcal_sample.bin", "triaxcal_calibrated.csv"),
        ("sdlog_sync_slave.bin", "sdlog_sync_slave.csv"),
        ("ecg.bin", "ecg_uncalibrated.csv"),
        ("pair_raw.bin", "pair_consensys.csv"),
    ] {
        table.extend(compare(&r.join(bin), &r.join(csv), tolerance));
    }
    // No vendor CSV comes with it: decoded whole, without error.
    let single = ours(&decode(&r.join("single_sample.bin"), &[]));
    assert!(single.rows > 20_000, "{} rows", single.rows);
    table.push(format!(
        "| single_sample.bin | (no vendor CSV) | {} | – | – |",
        single.rows
    ));
    println!("{}", table.join("\n"));
}

#[test]
fn the_device_prefix_is_the_vendor_softwares() {
    let r = common::pyshimmer_resources();
    let csv = decode(&r.join("triaxcal_sample.bin"), &["--prefix"]);
    let header = csv.lines().next().unwrap();
    let theirs = std::fs::read_to_string(r.join("triaxcal_uncalibrated.csv")).unwrap();
    let theirs: Vec<&str> = theirs
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .filter(|c| !c.is_empty())
        .collect();
    for name in theirs {
        assert!(
            header.split(',').any(|c| c == name),
            "{name} not in {header}"
        );
    }
}

#[test]
fn without_sync_the_synchronised_file_keeps_the_devices_clock() {
    let r = common::pyshimmer_resources();
    let synced = ours(&decode(&r.join("sdlog_sync_slave.bin"), &[]));
    let raw = ours(&decode(&r.join("sdlog_sync_slave.bin"), &["--no-sync"]));
    let (a, b) = (
        &synced.columns["Timestamp_Unix_CAL"],
        &raw.columns["Timestamp_Unix_CAL"],
    );
    // Offsets of 351–372 ticks: about 11 ms between the two clocks.
    let shift = b[0] - a[0];
    assert!((10.0..12.0).contains(&shift), "{shift} ms");
}

#[test]
fn a_file_that_is_not_a_log_is_named() {
    let dir = common::tmp("shimmer-vendor-bad");
    let bad = dir.join("short.bin");
    std::fs::write(&bad, [0u8; 100]).unwrap();
    let out = common::contingency()
        .args(["decode", "shimmer", "--csv"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("short.bin: SD log header: 256 bytes needed, 100 given"),
        "{err}"
    );
}

/// `import shimmer`'s summary line of `file`: samples, rate and movements.
fn import(files: &[&Path], out: &Path) -> (String, String) {
    let result = common::contingency()
        .args(["import", "shimmer"])
        .args(files)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let stdout = common::ok(&result);
    let peaks = std::fs::read_to_string(out.join("peaks.csv")).unwrap();
    (stdout, peaks)
}

#[test]
fn the_detector_finds_the_movements_of_a_real_recording() {
    let r = common::pyshimmer_resources();
    let dir = common::tmp("shimmer-import");
    let (said, peaks) = import(&[&r.join("triaxcal_sample.bin")], &dir.join("one"));
    assert!(said.contains("sensor Shimmer_952D"), "{said}");
    assert!(said.contains("2149 samples at 73 Hz over 29.4 s"), "{said}");
    let rows = peaks.lines().count() - 1;
    assert!(
        rows >= 10,
        "{rows} movements in 29 s of a handled sensor:\n{said}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("one/import.json")).unwrap())
            .unwrap();
    assert_eq!(summary["peaks"]["n"].as_u64(), Some(rows as u64));

    // The same recording cut in two as the firmware splits its files (each with its own
    // header and initial timestamp) is read as one: the same movements.
    use contingency_protocol::shimmer::{MagChip, SdLog};
    let bytes = std::fs::read(r.join("triaxcal_sample.bin")).unwrap();
    let log = SdLog::parse(&bytes, MagChip::Ahtr).unwrap();
    let half = log.len() / 2;
    let width = log.layout.channels().len();
    let mut second = log.header.clone();
    let unwrapped = |i: usize| {
        let t0 = u64::from(log.timestamps[0]);
        let mut u = contingency_protocol::shimmer::clock::Unwrap24::default();
        (0..=i).map(|k| u.next(log.timestamps[k])).last().unwrap() - t0
    };
    second.initial_ts = log.header.initial_ts + unwrapped(half);
    let a = SdLog::write(
        &log.header,
        MagChip::Ahtr,
        &log.timestamps[..half],
        &log.values[..half * width],
        &[],
    )
    .unwrap();
    let b = SdLog::write(
        &second,
        MagChip::Ahtr,
        &log.timestamps[half..],
        &log.values[half * width..],
        &[],
    )
    .unwrap();
    let (pa, pb) = (dir.join("000.bin"), dir.join("001.bin"));
    std::fs::write(&pa, a).unwrap();
    std::fs::write(&pb, b).unwrap();
    let (said_split, peaks_split) = import(&[&pa, &pb], &dir.join("split"));
    assert!(said_split.contains("2149 samples"), "{said_split}");
    let strip = |p: &str| {
        p.lines()
            .map(|l| l.rsplit_once(',').unwrap().0.to_owned())
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&peaks_split), strip(&peaks), "the file column aside");
}
