//! The summary statistics of a sample of peaks, Table 1's row: what a profile stores, what a
//! fit is fitted to and checked against.

/// The summary statistics of a sample of peaks, as in Table 1.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// Number of peaks.
    pub n: u32,
    /// Mean, m/s².
    pub mean: f64,
    /// Standard deviation, m/s².
    pub sd: f64,
    /// First quartile, m/s².
    pub q1: f64,
    /// Median, m/s².
    pub median: f64,
    /// Third quartile, m/s².
    pub q3: f64,
    /// Largest peak, m/s².
    pub max: f64,
}

impl Summary {
    /// The summary statistics of `peaks` (quartiles by linear interpolation); none of no
    /// peaks.
    pub fn of(peaks: &[f64]) -> Option<Summary> {
        let mut x = peaks.to_vec();
        x.sort_by(f64::total_cmp);
        let n = x.len();
        if n == 0 {
            return None;
        }
        let q = |p: f64| {
            let pos = p * (n.saturating_sub(1)) as f64;
            let (lo, frac) = (pos.floor() as usize, pos.fract());
            x[lo] + frac * (x[(lo + 1).min(n - 1)] - x[lo])
        };
        let mean = x.iter().sum::<f64>() / n as f64;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n.max(2) - 1) as f64;
        Some(Summary {
            n: n as u32,
            mean,
            sd: var.sqrt(),
            q1: q(0.25),
            median: q(0.5),
            q3: q(0.75),
            max: x[n - 1],
        })
    }
}
