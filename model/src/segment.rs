//! Segment statistics: what the adaptation agent learns from (paper, Eq. 1 and Eq. 3).
//!
//! A movement belongs to the segment that contains its peak. Per segment, with θ the
//! segment's threshold: countHits counts its movements, countSuccHits those whose peak is
//! above θ, avgSuccAcc is their mean peak (0 when there are none), the reward is
//! r = avgSuccAcc · countSuccHits / countHits (0 when countHits = 0), and the infant counts as
//! disengaged after the segment when countHits < 2.

/// Fewer movements than this in a segment mean the infant disengaged (Eq. 1).
pub const ENGAGED_MIN_HITS: u32 = 2;

/// The closed record of one segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentRecord {
    /// Segment number, from 0.
    pub index: u32,
    /// Start, µs of sensor time.
    pub start_us: u64,
    /// End (exclusive), µs.
    pub end_us: u64,
    /// The threshold θ in force, m/s².
    pub threshold_mps2: f32,
    /// Movements whose peak lies in the segment.
    pub count_hits: u32,
    /// Those with peak above θ.
    pub count_succ_hits: u32,
    /// Mean peak of those above θ, m/s² (0 when none).
    pub avg_succ_acc: f64,
    /// Mean peak of all its movements, m/s² (0 when none): how hard the infant kicks,
    /// rewarded or not.
    pub avg_acc: f64,
    /// r of Eq. 3.
    pub reward: f64,
    /// ξ of Eq. 1: the infant is disengaged after this segment.
    pub disengaged: bool,
}

/// The running counts of the open segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentTally {
    threshold: f32,
    hits: u32,
    succ: u32,
    succ_sum: f64,
    sum: f64,
}

impl SegmentTally {
    /// An empty tally for a segment with threshold `threshold`.
    pub fn new(threshold: f32) -> SegmentTally {
        SegmentTally {
            threshold,
            hits: 0,
            succ: 0,
            succ_sum: 0.0,
            sum: 0.0,
        }
    }

    /// The segment's threshold.
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// Counts a movement with peak `peak_mps2`; returns whether it is a successful hit.
    pub fn add(&mut self, peak_mps2: f32) -> bool {
        self.hits += 1;
        self.sum += f64::from(peak_mps2);
        let succ = peak_mps2 > self.threshold;
        if succ {
            self.succ += 1;
            self.succ_sum += f64::from(peak_mps2);
        }
        succ
    }

    /// The record of the segment `index` spanning `start_us..end_us`.
    pub fn close(&self, index: u32, start_us: u64, end_us: u64) -> SegmentRecord {
        let avg_succ_acc = if self.succ == 0 {
            0.0
        } else {
            self.succ_sum / f64::from(self.succ)
        };
        let (reward, avg_acc) = if self.hits == 0 {
            (0.0, 0.0)
        } else {
            let hits = f64::from(self.hits);
            (avg_succ_acc * f64::from(self.succ) / hits, self.sum / hits)
        };
        SegmentRecord {
            index,
            start_us,
            end_us,
            threshold_mps2: self.threshold,
            count_hits: self.hits,
            count_succ_hits: self.succ,
            avg_succ_acc,
            avg_acc,
            reward,
            disengaged: self.hits < ENGAGED_MIN_HITS,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_segment_keeps_the_mean_of_all_its_peaks_beside_that_of_the_successful_ones() {
        let mut tally = SegmentTally::new(5.0);
        for peak in [4.0, 6.0, 8.0] {
            tally.add(peak);
        }
        let record = tally.close(0, 0, 40_000_000);
        assert_eq!((record.count_hits, record.count_succ_hits), (3, 2));
        assert_eq!(record.avg_succ_acc, 7.0);
        assert_eq!(record.avg_acc, 6.0);
        assert!((record.reward - 7.0 * 2.0 / 3.0).abs() < 1e-12);
        let empty = SegmentTally::new(5.0).close(1, 0, 1);
        assert_eq!(
            (empty.avg_acc, empty.reward, empty.disengaged),
            (0.0, 0.0, true)
        );
    }
}
