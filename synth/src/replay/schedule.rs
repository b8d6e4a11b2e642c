//! When each frame is due, and how late the frames went out.

use std::time::Duration;

/// The deadlines of a replay, as offsets from the start instant `t0`: frame at recording time
/// `ts` of pass `p` (from 0) is due at `t0 + ((ts − first) + p · span) / speed`, where `span`
/// is the recording's length plus the gap before the next pass. Every deadline is computed from
/// `t0`, never from the previous send, so errors do not accumulate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    first_ns: u64,
    pass_span_ns: u64,
    speed: f64,
}

impl Schedule {
    /// The schedule of a recording from `first_ns` to `last_ns` (times of its first and last
    /// frames), the next pass starting `gap_ns` after the last frame, played at `speed` (> 0;
    /// anything else plays at 1).
    #[must_use]
    pub fn new(first_ns: u64, last_ns: u64, gap_ns: u64, speed: f64) -> Self {
        Self {
            first_ns,
            pass_span_ns: last_ns.saturating_sub(first_ns).saturating_add(gap_ns),
            speed: if speed.is_finite() && speed > 0.0 {
                speed
            } else {
                1.0
            },
        }
    }

    /// Recording time from the start of one pass to the start of the next [ns].
    #[must_use]
    pub fn pass_span_ns(&self) -> u64 {
        self.pass_span_ns
    }

    /// The deadline of the frame at recording time `time_ns` in pass `pass`, after `t0`.
    #[must_use]
    pub fn offset(&self, time_ns: u64, pass: u64) -> Duration {
        let recorded = u128::from(time_ns.saturating_sub(self.first_ns))
            + u128::from(pass) * u128::from(self.pass_span_ns);
        let ns = recorded as f64 / self.speed;
        // Saturating float-to-int conversion; 2⁶⁴ ns is 584 years.
        Duration::from_nanos(ns.round() as u64)
    }
}

/// Width of a histogram bin [ns].
const BIN_NS: i64 = 1_000;
/// Lower edge of the first bin [ns] (errors below it count in it).
const LOW_NS: i64 = -1_000_000;
/// Bins: 1 µs each from −1 ms to +199 ms (errors above count in the last).
const BINS: usize = 200_000;
/// A frame later than this is counted as late [ns].
const LATE_NS: i64 = 1_000_000;

/// Statistics of the timing errors (actual − due, signed) of any number of frames, in fixed
/// memory: exact count, mean, minimum and maximum, and a histogram of 1 µs bins for the
/// quantiles (exact to 1 µs between −1 ms and 199 ms). Recording allocates nothing.
#[derive(Debug, Clone)]
pub struct TimingStats {
    count: u64,
    sum_ns: i128,
    min_ns: i64,
    max_ns: i64,
    late: u64,
    bins: Box<[u64]>,
}

impl Default for TimingStats {
    fn default() -> Self {
        Self::new()
    }
}

impl TimingStats {
    /// No frames yet (allocates the histogram).
    #[must_use]
    pub fn new() -> Self {
        Self {
            count: 0,
            sum_ns: 0,
            min_ns: i64::MAX,
            max_ns: i64::MIN,
            late: 0,
            bins: vec![0; BINS].into_boxed_slice(),
        }
    }

    /// Adds the error of one frame [ns].
    pub fn record(&mut self, error_ns: i64) {
        self.count += 1;
        self.sum_ns += i128::from(error_ns);
        self.min_ns = self.min_ns.min(error_ns);
        self.max_ns = self.max_ns.max(error_ns);
        if error_ns > LATE_NS {
            self.late += 1;
        }
        let bin = (error_ns.saturating_sub(LOW_NS) / BIN_NS).clamp(0, BINS as i64 - 1);
        if let Some(b) = self.bins.get_mut(bin as usize) {
            *b += 1;
        }
    }

    /// Frames recorded.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Mean error [ns].
    #[must_use]
    pub fn mean_ns(&self) -> Option<f64> {
        (self.count > 0).then(|| self.sum_ns as f64 / self.count as f64)
    }

    /// Largest error [ns].
    #[must_use]
    pub fn max_ns(&self) -> Option<i64> {
        (self.count > 0).then_some(self.max_ns)
    }

    /// Frames later than 1 ms.
    #[must_use]
    pub fn late_over_1ms(&self) -> u64 {
        self.late
    }

    /// The `q`-quantile (nearest rank: the smallest error that at least `q · count` errors do
    /// not exceed) [ns], as the upper edge of its 1 µs bin, kept within [min, max]; the
    /// maximum for a quantile above the histogram's range.
    #[must_use]
    pub fn quantile_ns(&self, q: f64) -> Option<i64> {
        if self.count == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= rank {
                if i + 1 == BINS {
                    // Above the histogram's range: only the maximum is known.
                    return Some(self.max_ns);
                }
                let upper = LOW_NS + (i as i64 + 1) * BIN_NS - 1;
                return Some(upper.clamp(self.min_ns, self.max_ns));
            }
        }
        Some(self.max_ns)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    #[test]
    fn stats_of_known_errors() {
        let mut s = TimingStats::new();
        assert_eq!(s.mean_ns(), None);
        assert_eq!(s.quantile_ns(0.99), None);
        for us in 1..=100 {
            s.record(us * 1_000 + 500);
        }
        assert_eq!(s.count(), 100);
        assert!((s.mean_ns().unwrap() - 51_000.0).abs() < 1e-9);
        assert_eq!(s.max_ns(), Some(100_500));
        let p99 = s.quantile_ns(0.99).unwrap();
        assert!((99_500..100_000).contains(&p99), "{p99}");
        assert_eq!(s.quantile_ns(1.0), Some(100_500));
        assert_eq!(s.late_over_1ms(), 0);
    }

    #[test]
    fn stats_late_frames_and_out_of_range_errors() {
        let mut s = TimingStats::new();
        for e in [-5_000_000, 0, 1_000_000, 1_000_001, 500_000_000] {
            s.record(e);
        }
        assert_eq!(s.late_over_1ms(), 2);
        assert_eq!(s.max_ns(), Some(500_000_000));
        // Below −1 ms the histogram only knows "below": the first bin's upper edge.
        assert_eq!(s.quantile_ns(0.0), Some(-999_001));
        assert_eq!(s.quantile_ns(1.0), Some(500_000_000));
        assert_eq!(s.mean_ns(), Some(99_400_000.2));
    }

    #[test]
    fn schedule_deadlines_absolute_scaled_and_looped() {
        let s = Schedule::new(5_000_000_000, 7_000_000_000, 10_000_000, 1.0);
        assert_eq!(s.offset(5_000_000_000, 0), Duration::ZERO);
        assert_eq!(s.offset(6_500_000_000, 0), Duration::from_millis(1500));
        assert_eq!(s.pass_span_ns(), 2_010_000_000);
        assert_eq!(s.offset(5_000_000_000, 1), Duration::from_millis(2010));
        assert_eq!(s.offset(5_010_000_000, 3), Duration::from_millis(6040));
        let fast = Schedule::new(5_000_000_000, 7_000_000_000, 10_000_000, 4.0);
        assert_eq!(fast.offset(6_000_000_000, 0), Duration::from_millis(250));
        assert_eq!(fast.offset(5_000_000_000, 2), Duration::from_millis(1005));
        let slow = Schedule::new(0, 1_000, 0, 0.5);
        assert_eq!(slow.offset(1_000, 0), Duration::from_nanos(2_000));
    }
}
