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

    /// Records lost (0 for a restart, whose loss is unknown).
    pub fn lost(self) -> u32 {
        match self {
            CounterStep::Lost(n) => n,
            CounterStep::Next | CounterStep::Restarted => 0,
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
}
