//! 95 % intervals for what the simulation reports: a share (Wilson's score interval, which
//! stays inside [0, 1] and is honest near 0 and 1) and a mean (normal approximation).

/// The normal quantile of a two-sided 95 % interval.
const Z95: f64 = 1.959_963_984_540_054;

/// Wilson's 95 % interval of `successes` in `n`: [0, 1] when `n` is 0.
pub fn wilson95(successes: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let n = n as f64;
    let p = successes as f64 / n;
    let z2 = Z95 * Z95;
    let denominator = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denominator;
    let half = Z95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denominator;
    // At either extreme the bound is the extreme itself, not what rounding leaves of it.
    let lo = if successes == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if p >= 1.0 {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    [lo, hi]
}

/// The mean of `values` and its 95 % interval (mean ± 1.96 standard errors; the mean alone
/// for fewer than two values).
pub fn mean95(values: &[f64]) -> (f64, [f64; 2]) {
    let n = values.len() as f64;
    if values.is_empty() {
        return (0.0, [0.0, 0.0]);
    }
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, [mean, mean]);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let half = Z95 * (var / n).sqrt();
    (mean, [mean - half, mean + half])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_the_textbook_and_stays_in_the_unit_interval() {
        // 334 of 600: 0.5567, interval 0.5166..0.5959 (Wilson).
        let [lo, hi] = wilson95(334, 600);
        assert!(
            (lo - 0.5166).abs() < 1e-3 && (hi - 0.5959).abs() < 1e-3,
            "{lo} {hi}"
        );
        let [lo, hi] = wilson95(0, 20);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.1611).abs() < 1e-3, "{hi}");
        assert_eq!(wilson95(20, 20)[1], 1.0);
        assert_eq!(wilson95(0, 0), [0.0, 1.0]);
    }

    #[test]
    fn a_mean_has_its_standard_error_interval() {
        let (m, [lo, hi]) = mean95(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        // sd = 1.291, se = 0.6455.
        assert!((hi - lo - 2.0 * Z95 * 0.645_497).abs() < 1e-5);
        assert_eq!(mean95(&[7.0]), (7.0, [7.0, 7.0]));
    }
}
