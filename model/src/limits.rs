//! The limits of the model's numbers, each written once and applied by every loader (a
//! profile) and every command that takes the number (`fit`, `train`, `sim`), so that `fit`
//! can never write what `train` refuses. An error names the field (`--summary N`,
//! `thresholds.values`) as the caller knows it.
//!
//! Limits that protect memory and time: a summary fit samples at most [`MAX_SUMMARY_N`]
//! quantiles; a profile moves at most [`MAX_MOVEMENTS_PER_SEGMENT`] times a segment; no
//! accelerometer reads more than [`MAX_PEAK_MPS2`].

use crate::LEVELS;
use crate::summary::Summary;

/// The most peaks a summary may count: a fit from a summary samples this many quantiles.
pub const MAX_SUMMARY_N: u32 = 100_000;
/// The largest peak of |a| − g believed, m/s² (an Opal's high-g accelerometer reads ±200 g).
pub const MAX_PEAK_MPS2: f64 = 2000.0;
/// The most movements a 40 s segment may hold on average (one every 40 ms).
pub const MAX_MOVEMENTS_PER_SEGMENT: f64 = 1000.0;

/// A number outside its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value} {rule}")]
pub struct OutOfRange {
    /// The field, as the caller names it.
    pub field: String,
    /// The value given.
    pub value: String,
    /// The rule it breaks.
    pub rule: &'static str,
}

/// A stored model (a profile, a peak distribution) that breaks one of its rules, naming the
/// key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Invalid {
    /// A number outside its range.
    #[error(transparent)]
    Range(#[from] OutOfRange),
    /// A distribution's parameter that its family does not take.
    #[error("{key}.params[{index}] = {value:?} ({family} {name}) must be {must}")]
    Parameter {
        /// The distribution's key.
        key: String,
        /// 0 or 1.
        index: usize,
        /// The value.
        value: f64,
        /// The family's name.
        family: &'static str,
        /// The parameter's name in the family (`μ`, `shape`, ...).
        name: &'static str,
        /// What it must be.
        must: &'static str,
    },
    /// A distribution whose tail no infant kicks.
    #[error("{key}.params = {params:?} put the 99.9th percentile at {tail:?} m/s², above 2000")]
    Tail {
        /// The distribution's key.
        key: String,
        /// Its parameters.
        params: [f64; 2],
        /// Its 99.9th percentile, m/s².
        tail: f64,
    },
    /// A detection floor above the lowest threshold.
    #[error("distribution.floor = {floor:?} is above the lowest threshold {lowest:?}")]
    FloorAboveThreshold {
        /// The floor, m/s².
        floor: f64,
        /// θ_1, m/s².
        lowest: f64,
    },
    /// A hard group's share outside (0, 1).
    #[error("hard_group.share must lie between 0 and 1: {0}")]
    HardShare(f64),
}

/// An error for `field` = `value`, the value as `Debug` writes it (`1e308`, `NaN`, `inf`:
/// short, however extreme).
pub fn out_of_range(field: &str, value: impl std::fmt::Debug, rule: &'static str) -> OutOfRange {
    OutOfRange {
        field: field.to_owned(),
        value: format!("{value:?}"),
        rule,
    }
}

/// A peak: finite, 0 to [`MAX_PEAK_MPS2`].
pub fn check_peak(field: &str, value: f64) -> Result<(), OutOfRange> {
    if (0.0..=MAX_PEAK_MPS2).contains(&value) {
        Ok(())
    } else {
        Err(out_of_range(
            field,
            value,
            "is not a peak from 0 to 2000 m/s²",
        ))
    }
}

/// Thresholds Γ: positive peaks, strictly increasing.
pub fn check_thresholds(field: &str, values: &[f64; LEVELS]) -> Result<(), OutOfRange> {
    for (i, v) in values.iter().enumerate() {
        check_peak(&format!("{field}[{i}]"), *v)?;
    }
    if values.iter().any(|v| *v <= 0.0) || !values.windows(2).all(|w| w[0] < w[1]) {
        return Err(out_of_range(
            field,
            values,
            "must be positive and increase, low to high",
        ));
    }
    Ok(())
}

/// Shares of peaks per level: each from 0 to 1, together 1 (within the rounding of a profile
/// written by hand to two decimals).
pub fn check_shares(field: &str, shares: &[f64; LEVELS]) -> Result<(), OutOfRange> {
    for (i, v) in shares.iter().enumerate() {
        if !(0.0..=1.0).contains(v) {
            return Err(out_of_range(
                &format!("{field}[{i}]"),
                v,
                "is not a share from 0 to 1",
            ));
        }
    }
    let sum: f64 = shares.iter().sum();
    if (sum - 1.0).abs() > 0.03 {
        return Err(out_of_range(field, shares, "must add up to 1"));
    }
    Ok(())
}

/// A mean rate of movements per segment: finite, 0 to [`MAX_MOVEMENTS_PER_SEGMENT`].
pub fn check_movements_per_segment(field: &str, value: f64) -> Result<(), OutOfRange> {
    if (0.0..=MAX_MOVEMENTS_PER_SEGMENT).contains(&value) {
        Ok(())
    } else {
        Err(out_of_range(
            field,
            value,
            "is not a rate from 0 to 1000 per segment",
        ))
    }
}

/// A count of peaks as a summary gives it (a float on the command line): whole, at least
/// [`LEVELS`] (five levels need five peaks), at most [`MAX_SUMMARY_N`].
pub fn summary_n(field: &str, value: f64) -> Result<u32, OutOfRange> {
    let whole = value.fract() == 0.0;
    if whole && (LEVELS as f64..=f64::from(MAX_SUMMARY_N)).contains(&value) {
        Ok(value as u32)
    } else {
        Err(out_of_range(
            field,
            value,
            "is not a whole number of peaks from 5 to 100000",
        ))
    }
}

/// Summary statistics: N as [`summary_n`] allows, finite peaks, a positive spread, and
/// `Q1 ≤ median ≤ Q3 ≤ max` with the mean at most the max. `field` prefixes the names
/// (`summary` in a profile: `summary.sd`).
pub fn check_summary(field: &str, s: &Summary) -> Result<(), OutOfRange> {
    let name = |part: &str| format!("{field}.{part}");
    summary_n(&name("n"), f64::from(s.n))?;
    for (part, v) in [
        ("mean", s.mean),
        ("q1", s.q1),
        ("median", s.median),
        ("q3", s.q3),
        ("max", s.max),
    ] {
        check_peak(&name(part), v)?;
    }
    if !(s.sd.is_finite() && s.sd > 0.0 && s.sd <= MAX_PEAK_MPS2) {
        return Err(out_of_range(
            &name("sd"),
            s.sd,
            "is not a spread above 0 and at most 2000 m/s²",
        ));
    }
    let ordered = s.q1 <= s.median && s.median <= s.q3 && s.q3 <= s.max && s.mean <= s.max;
    if !ordered {
        return Err(out_of_range(
            field,
            [s.q1, s.median, s.q3, s.max, s.mean],
            "(Q1, median, Q3, max, mean) must have Q1 ≤ median ≤ Q3 ≤ max and mean ≤ max",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn u05() -> Summary {
        Summary {
            n: 311,
            mean: 5.95,
            sd: 4.2,
            q1: 3.6,
            median: 4.38,
            q3: 6.44,
            max: 38.11,
        }
    }

    #[test]
    fn a_table_1_summary_passes_and_each_broken_field_is_named() {
        check_summary("summary", &u05()).unwrap();
        type Spoil = fn(&mut Summary);
        let cases: [(Spoil, &str); 6] = [
            (|s| s.n = 2, "summary.n = 2"),
            (|s| s.n = 200_000, "summary.n = 200000"),
            (|s| s.mean = f64::NAN, "summary.mean = NaN"),
            (|s| s.sd = f64::INFINITY, "summary.sd = inf"),
            (|s| s.sd = 0.0, "summary.sd = 0.0"),
            (|s| s.max = 5.0, "must have Q1 ≤ median ≤ Q3 ≤ max"),
        ];
        for (spoil, expected) in cases {
            let mut s = u05();
            spoil(&mut s);
            let e = check_summary("summary", &s).unwrap_err().to_string();
            assert!(e.contains(expected), "{e}");
        }
    }

    #[test]
    fn counts_thresholds_and_peaks_have_their_ranges() {
        for bad in [f64::NAN, 0.0, -5.0, 1.5, 1e308] {
            assert!(summary_n("--summary N", bad).is_err(), "{bad}");
        }
        assert_eq!(summary_n("n", 311.0), Ok(311));
        let e = check_thresholds("--thresholds", &[5.0, 4.0, 3.0, 2.0, 1.0]).unwrap_err();
        assert_eq!(e.field, "--thresholds");
        for bad in [
            [-5.0, 0.5, 0.5, 0.5, 0.5],
            [f64::NAN, 0.25, 0.25, 0.25, 0.25],
        ] {
            let e = check_shares("thresholds.shares", &bad).unwrap_err();
            assert_eq!(e.field, "thresholds.shares[0]");
        }
        let e = check_shares("s", &[0.5, 0.5, 0.5, 0.0, 0.0]).unwrap_err();
        assert_eq!(e.field, "s");
        check_shares("s", &[0.40, 0.27, 0.17, 0.10, 0.06]).unwrap();
        let e = check_thresholds("t", &[1.0, 2.0, 3.0, 4.0, 1e308]).unwrap_err();
        assert_eq!(e.field, "t[4]");
        assert!(check_peak("p", 1e308).is_err() && check_peak("p", -1.0).is_err());
        assert!(check_movements_per_segment("m", 1e308).is_err());
    }
}
