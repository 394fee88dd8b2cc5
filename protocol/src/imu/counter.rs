//! The record counter's rule (docs/imu-protocol.md, sample frames): +1 per record at the
//! output rate, wrapping at 2³²; a jump of more than 1 means records were lost; a counter
//! that goes back (or repeats) means the sensor's stream restarted. The one place the rule
//! is written: the driver's gap counts and the pipeline's gap handling both ask it.

/// How a sensor's counter moved from one record to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CounterStep {
    /// The next record: nothing lost.
    Next,
    /// This many records were lost between the two.
    Lost(u32),
    /// The counter went back or repeated: the stream restarted, and how much was lost is not
    /// known.
    Restarted,
}

impl CounterStep {
    /// The step from `previous` to `now`. A jump of 2³¹ or more, forward modulo 2³², is
    /// taken for a step back (no link loses two thousand million records).
    pub fn between(previous: u32, now: u32) -> CounterStep {
        match now.wrapping_sub(previous) {
            1 => CounterStep::Next,
            d if d == 0 || d >= 1 << 31 => CounterStep::Restarted,
            d => CounterStep::Lost(d - 1),
        }
    }

    /// Records lost (0 for a restart, whose loss the counters do not tell).
    pub fn lost(self) -> u32 {
        match self {
            CounterStep::Lost(n) => n,
            CounterStep::Next | CounterStep::Restarted => 0,
        }
    }

    /// Records lost between a record at sync time `previous_us` and one at `now_us`, at
    /// `rate_hz`: by the counters, or, across a restart (counters begin at 0 again on each
    /// `start`), by the record ticks the sync clock passed.
    pub fn lost_at(self, previous_us: u64, now_us: u64, rate_hz: u16) -> u32 {
        match self {
            CounterStep::Restarted => {
                let ticks = now_us.saturating_sub(previous_us) as f64 * f64::from(rate_hz) / 1e6;
                // `as` saturates: no link loses 2³² records.
                (ticks.round() as u32).saturating_sub(1)
            }
            step => step.lost(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::CounterStep::{self, *};

    #[test]
    fn steps_follow_the_specification_across_the_wrap() {
        assert_eq!(CounterStep::between(41, 42), Next);
        assert_eq!(CounterStep::between(41, 45), Lost(3));
        assert_eq!(CounterStep::between(u32::MAX, 0), Next);
        assert_eq!(CounterStep::between(u32::MAX - 1, 2), Lost(3));
        assert_eq!(CounterStep::between(42, 42), Restarted);
        assert_eq!(CounterStep::between(42, 3), Restarted);
        assert_eq!(CounterStep::between(3, 0), Restarted);
        assert_eq!(Lost(3).lost(), 3);
        assert_eq!(Restarted.lost(), 0);
    }

    #[test]
    fn a_restart_loses_the_record_ticks_its_sync_clock_passed() {
        // 128 Hz: records 7 812.5 µs apart; 1 s away is 127 records lost.
        assert_eq!(Restarted.lost_at(1_000_000, 2_000_000, 128), 127);
        assert_eq!(Restarted.lost_at(1_000_000, 1_007_812, 128), 0);
        assert_eq!(Restarted.lost_at(2_000_000, 1_000_000, 128), 0);
        assert_eq!(Restarted.lost_at(0, u64::MAX, 128), u32::MAX - 1);
        assert_eq!(Lost(3).lost_at(0, 10, 128), 3);
    }
}
