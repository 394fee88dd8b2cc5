//! `contingency decode shimmer`: a Shimmer3 SD log as CSV, every sample raw and calibrated,
//! in the column names of the vendor software (Consensys), so the two can be set side by side.

use super::DecodeError;
use crate::import::shimmer::{ShimmerFile, ShimmerFileError};
use contingency_protocol::shimmer::MagChip;
use std::io::Write;
use std::path::PathBuf;

/// `decode shimmer`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ShimmerArgs {
    /// The SD logs (`.bin`), decoded one after the other into one table (the files of an
    /// hour-split recording in their order).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Print CSV: `Timestamp_Unix_CAL` (ms since 1970, the device's clock; boot-relative if it
    /// was never set), every channel's raw value as `<name>_UNCAL` in packet order, then the
    /// calibrated inertial channels and the battery as `<name>_CAL` (m/(s^2), deg/s,
    /// local_flux, mV) through the calibration in the file's header.
    #[arg(long, required = true)]
    pub csv: bool,
    /// The board's magnetometer chip: `ahtr` (X, Y, Z little-endian) or `dlhc` (X, Z, Y
    /// big-endian). An SD log does not say which; the vendor's recent boards are AHTR.
    #[arg(long, default_value = "ahtr")]
    pub mag: MagChip,
    /// Leave a synchronised trial's clock as the device kept it (the sync records' line is
    /// otherwise taken off every timestamp, as the vendor software does).
    #[arg(long)]
    pub no_sync: bool,
    /// Start every column name with the device's name, as Consensys does (`Shimmer_952D_`).
    #[arg(long)]
    pub prefix: bool,
}

/// Decodes every file of `args` to `out`; a file that cannot be read stops the table.
pub fn decode(args: &ShimmerArgs, out: &mut dyn Write) -> Result<(), DecodeError> {
    let mut header: Option<Vec<String>> = None;
    let mut cal = Vec::new();
    for path in &args.files {
        let file = ShimmerFile::open(path, args.mag)?;
        let names = columns(&file, args.prefix);
        match &header {
            None => {
                writeln!(out, "{}", names.join(","))?;
                header = Some(names);
            }
            Some(h) if *h != names => {
                return Err(ShimmerFileError::Channels {
                    path: path.clone(),
                    first: h[1..].join(","),
                    this: names[1..].join(","),
                }
                .into());
            }
            Some(_) => {}
        }
        let times = file.unix_ms(!args.no_sync);
        let mut line = String::new();
        for (i, t) in times.iter().enumerate() {
            line.clear();
            line.push_str(&t.to_string());
            for v in file.log.sample(i) {
                line.push(',');
                line.push_str(&v.to_string());
            }
            file.calibrated(i, &mut cal);
            for v in &cal {
                line.push(',');
                line.push_str(&v.to_string());
            }
            writeln!(out, "{line}")?;
        }
    }
    Ok(())
}

/// The CSV's column names.
fn columns(file: &ShimmerFile, prefix: bool) -> Vec<String> {
    let p = if prefix {
        format!("{}_", file.log.header.device_name())
    } else {
        String::new()
    };
    let mut names = vec![format!("{p}Timestamp_Unix_CAL")];
    names.extend(
        file.log
            .layout
            .channels()
            .iter()
            .map(|c| format!("{p}{}_UNCAL", c.name())),
    );
    names.extend(
        file.calibrated_columns()
            .iter()
            .map(|(n, _)| format!("{p}{n}_CAL")),
    );
    names
}
