//! The value parsers of hw-sim's options: each gives the typed value or says what the
//! option takes.

use contingency_protocol::imu::OutputRate;

/// An output rate the protocol has, in Hz.
pub fn parse_rate(text: &str) -> Result<OutputRate, String> {
    text.parse::<u16>()
        .ok()
        .and_then(OutputRate::from_hz)
        .ok_or_else(|| format!("`{text}` is not an output rate: {}", OutputRate::ALLOWED))
}

/// A duration from 0 to a day, s.
pub fn parse_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if (0.0..=86_400.0).contains(&s) => Ok(s),
        _ => Err(format!(
            "`{text}` is not a duration from 0 to 86400 seconds"
        )),
    }
}

/// A speed factor in (0, 1000].
pub fn parse_speed(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x > 0.0 && x <= 1000.0 => Ok(x),
        _ => Err(format!(
            "`{text}` is not a speed factor above 0 and at most 1000"
        )),
    }
}

/// A probability from 0 to 1.
pub fn parse_probability(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(p) if (0.0..=1.0).contains(&p) => Ok(p),
        _ => Err(format!("`{text}` is not a probability from 0 to 1")),
    }
}
