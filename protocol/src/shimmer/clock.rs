//! The Shimmer3's clock: a 32768 Hz counter. Sampling rates as dividers of it, the 24-bit
//! packet timestamps unwrapped into the full count, ticks into microseconds, and the line
//! an SD log's sync records fit.

use super::error::ShimmerError;

/// Ticks per second of the device clock.
pub const TICKS_PER_S: u64 = 32_768;
/// A 24-bit timestamp wraps after this many ticks (512 s).
pub const WRAP: u64 = 1 << 24;

/// The divider nearest `hz` (rate = 32768 Hz / divider), as the vendor's tools round it.
pub fn divider_of(hz: f64) -> Result<u16, ShimmerError> {
    if !(0.5..=32768.0).contains(&hz) {
        return Err(ShimmerError::Rate(hz));
    }
    Ok((TICKS_PER_S as f64 / hz).round().clamp(1.0, 65535.0) as u16)
}

/// The rate of divider `divider`, Hz.
pub fn rate_of(divider: u16) -> Result<f64, ShimmerError> {
    if divider == 0 {
        return Err(ShimmerError::ZeroDivider);
    }
    Ok(TICKS_PER_S as f64 / f64::from(divider))
}

/// Ticks to whole microseconds (rounded to nearest).
pub fn ticks_to_us(ticks: u64) -> u64 {
    ((u128::from(ticks) * 1_000_000 + u128::from(TICKS_PER_S / 2)) / u128::from(TICKS_PER_S)) as u64
}

/// Turns 24-bit timestamps into a count that does not wrap: every step backwards is a wrap
/// (the vendor software's rule, and the firmware's: the counter only runs forwards).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Unwrap24 {
    last: Option<u32>,
    wraps: u64,
}

impl Unwrap24 {
    /// The unwrapped count of `ts` (its low 24 bits), which follows the one before.
    pub fn next(&mut self, ts: u32) -> u64 {
        let ts = ts & 0xFF_FFFF;
        if self.last.is_some_and(|last| ts < last) {
            self.wraps += 1;
        }
        self.last = Some(ts);
        self.wraps * WRAP + u64::from(ts)
    }
}

/// The least-squares line through `(x, y)` pairs, as `(slope, intercept)`: the sync records'
/// offsets against the time they were taken. One pair gives a constant; none gives zero.
pub fn fit_line(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    match points.len() {
        0 => return (0.0, 0.0),
        1 => return (0.0, points[0].1),
        _ => {}
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx == 0.0 {
        return (0.0, my);
    }
    let slope = sxy / sxx;
    (slope, my - slope * mx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dividers_round_as_the_vendor_tools_do() {
        for (hz, div) in [
            (512.0, 64),
            (504.12, 65),
            (256.0, 128),
            (73.14, 448),
            (51.2, 640),
        ] {
            assert_eq!(divider_of(hz).unwrap(), div, "{hz}");
        }
        assert!(divider_of(0.1).is_err());
        assert_eq!(rate_of(640).unwrap(), 51.2);
        assert_eq!(rate_of(0), Err(ShimmerError::ZeroDivider));
    }

    #[test]
    fn a_step_back_is_a_wrap() {
        let mut u = Unwrap24::default();
        assert_eq!(u.next(0xFF_FF00), 0xFF_FF00);
        assert_eq!(u.next(0x00_0040), WRAP + 0x40);
        assert_eq!(u.next(0x00_0080), WRAP + 0x80);
        assert_eq!(ticks_to_us(TICKS_PER_S), 1_000_000);
        assert_eq!(ticks_to_us(1), 31);
    }

    #[test]
    fn the_line_through_points() {
        let (m, c) = fit_line(&[(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)]);
        assert!((m - 2.0).abs() < 1e-12 && (c - 1.0).abs() < 1e-12);
        assert_eq!(fit_line(&[(5.0, 7.0)]), (0.0, 7.0));
        assert_eq!(fit_line(&[]), (0.0, 0.0));
    }
}
