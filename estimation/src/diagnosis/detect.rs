//! Change detectors on the whitened residuals: CUSUM tests of a mean shift and of a variance
//! increase, and a test for a reading that stopped changing (a stuck sensor has no noise).
//!
//! # False-alarm bound
//!
//! Each CUSUM accumulates the log-likelihood ratio of a designed change against the healthy
//! model `z ~ N(0, 1)` (the residual divided by its calibrated fault-free σ and operating-point
//! scale): `S_k = max(0, S_{k−1} + ℓ(z_k))`, alarm when `S_k > h`. For a true log-likelihood
//! ratio the mean time between false alarms is at least `e^h` samples (Lorden 1971), whatever
//! the change looked for. With [`LLR_THRESHOLD`] `h = 27`, `e^h = 5.3·10¹¹` samples: over the
//! acceptance campaign of 20 fault-free runs of 4400 s at 100 Hz (8.8·10⁶ samples) and the
//! bank's 101 one-sided per-sample tests (23 residuals × 2 sides × 2 designs, 9 variance
//! tests), the expected number of false alarms is at most `8.9·10⁸ / 5.3·10¹¹ = 1.7·10⁻³`
//! (the drive-train balance's test sees one value per 10 s block and adds nothing to that). The margin
//! over `ln(8.9·10⁸ / 10⁻²) = 25.2` covers a σ underestimated by a few percent. The bound needs the residuals white and Gaussian on the
//! healthy plant; `estimation/DIAGNOSIS.md` shows that they are (lag-1 correlation below 0.01,
//! largest |z| near 5 in 4.4·10⁵ samples).
//!
//! - Mean shift, two-sided, designed for `|δ| = 2σ`: `ℓ(z) = δ z − δ²/2`, i.e. the classic
//!   CUSUM with reference `k = 1` and threshold `h/δ = 13.5` in units of σ. A shift of `d σ`
//!   is found after about `13.5/(d − 1)` samples.
//! - Slow mean shift, two-sided, designed for `|δ| = 0.5σ` (`k = 0.25`, `h/δ = 54`): a shift
//!   of `d σ` after about `54/(d − 0.25)` samples; for the small faults the fast test cannot
//!   see (a gain on a sensor reading a small value, a slow drift).
//! - Variance, designed for `σ_1 = 2σ`: `ℓ(z) = ½(1 − 1/4) z² − ln 2`.
//!
//! The sum is capped at [`CAP_FACTOR`]` · h` so that a test falls back below `h` soon after a
//! fault ends: `0.2 h/(δ²/2)` samples once `z` is back to 0, 3 for the fast mean test, 44 for
//! the slow one. (The cap does not change the false-alarm bound: a capped sum is never above
//! the uncapped one.)

/// Threshold `h` on every CUSUM's log-likelihood ratio (see the module documentation).
pub const LLR_THRESHOLD: f64 = 27.0;
/// Cap of every CUSUM's sum, as a multiple of the threshold.
pub const CAP_FACTOR: f64 = 1.2;
/// Mean shift the fast mean test is designed for, in σ.
pub const DESIGN_SHIFT_SIGMAS: f64 = 2.0;
/// Mean shift the slow mean test is designed for, in σ (small faults: gains at low signal,
/// slow drifts).
pub const SLOW_SHIFT_SIGMAS: f64 = 0.5;
/// Variance ratio `σ_1²/σ²` the variance test is designed for.
pub const DESIGN_VARIANCE_RATIO: f64 = 4.0;

/// Two-sided CUSUM of a mean shift of ±`shift` σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanShift {
    up: f64,
    down: f64,
    shift: f64,
    cap: f64,
}

impl Default for MeanShift {
    /// The fast test, designed for [`DESIGN_SHIFT_SIGMAS`].
    fn default() -> Self {
        Self::designed_for(DESIGN_SHIFT_SIGMAS)
    }
}

impl MeanShift {
    /// A test designed for a shift of `shift` σ (> 0).
    #[must_use]
    pub fn designed_for(shift: f64) -> Self {
        Self {
            up: 0.0,
            down: 0.0,
            shift,
            cap: CAP_FACTOR * LLR_THRESHOLD,
        }
    }

    /// The same test with its sums capped just above the threshold (`h (1 + 10⁻³)`) instead of
    /// at [`CAP_FACTOR`]` · h`: any value with a negative log-likelihood ratio (`z` on the
    /// healthy side of the reference `δ/2`, probability `Φ(1) = 0.84` on the healthy plant)
    /// brings it back below the threshold. For a test that sees one value per block of seconds
    /// (`super::drive_train`), whose alarm would otherwise outlast its fault by several blocks.
    /// The bound is the same (a capped sum is never above the uncapped one).
    #[must_use]
    pub fn capped_at_threshold(mut self) -> Self {
        self.cap = LLR_THRESHOLD * (1.0 + 1e-3);
        self
    }

    /// Adds one whitened residual; returns `true` while either side is above the threshold.
    pub fn update(&mut self, z: f64) -> bool {
        if !z.is_finite() {
            return self.active();
        }
        let d = self.shift;
        let cap = self.cap;
        self.up = (self.up + d * z - 0.5 * d * d).clamp(0.0, cap);
        self.down = (self.down - d * z - 0.5 * d * d).clamp(0.0, cap);
        self.active()
    }

    /// `true` while either side is above the threshold.
    #[must_use]
    pub fn active(&self) -> bool {
        self.up > LLR_THRESHOLD || self.down > LLR_THRESHOLD
    }

    /// The larger of the two sums, signed: positive for an upward shift [log-likelihood].
    #[must_use]
    pub fn statistic(&self) -> f64 {
        if self.up >= self.down {
            self.up
        } else {
            -self.down
        }
    }

    /// Starts again from 0.
    pub fn reset(&mut self) {
        self.up = 0.0;
        self.down = 0.0;
    }
}

/// One-sided CUSUM of a variance increase by [`DESIGN_VARIANCE_RATIO`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VarianceIncrease {
    sum: f64,
}

impl VarianceIncrease {
    /// Adds one whitened residual; returns `true` while the sum is above the threshold.
    pub fn update(&mut self, z: f64) -> bool {
        if !z.is_finite() {
            return self.active();
        }
        let rho = DESIGN_VARIANCE_RATIO;
        let llr = 0.5 * (1.0 - 1.0 / rho) * z * z - 0.5 * rho.ln();
        self.sum = (self.sum + llr).clamp(0.0, CAP_FACTOR * LLR_THRESHOLD);
        self.active()
    }

    /// `true` while the sum is above the threshold.
    #[must_use]
    pub fn active(&self) -> bool {
        self.sum > LLR_THRESHOLD
    }

    /// The sum [log-likelihood].
    #[must_use]
    pub fn statistic(&self) -> f64 {
        self.sum
    }

    /// Starts again from 0.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

/// A reading that stopped changing: active once `samples` consecutive readings stay within half
/// a bus resolution of the first of them (a stuck sensor's value carries no noise; on the bus
/// it repeats exactly, in a recording it may differ in the last bit).
///
/// False alarms: with noise σ and a bus resolution `q`, two consecutive healthy readings are
/// equal with probability at most `q / (2σ√π)` (the difference has σ√2), so a run of
/// `samples` equal readings has probability about `(q / (2σ√π))^(samples − 1)`
/// ([`FrozenReading::false_alarm_probability`]); the bank sets `samples` from that figure
/// and turns the test off for a sensor whose calibrated noise is below 10 resolutions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrozenReading {
    last: f64,
    run: u32,
    samples: u32,
    tolerance: f64,
}

impl FrozenReading {
    /// A test that is active after `samples` (≥ 2) readings within `quantum / 2` of the first
    /// of them (`quantum` the bus resolution, 0 for exact equality up to rounding); 0 samples
    /// turn it off.
    #[must_use]
    pub fn new(samples: u32, quantum: f64) -> Self {
        Self {
            last: f64::NAN,
            run: 0,
            samples,
            tolerance: 0.5 * quantum.max(0.0),
        }
    }

    /// Adds one reading; returns `true` while the last `samples` readings are equal.
    pub fn update(&mut self, reading: f64) -> bool {
        if self.samples == 0 {
            return false;
        }
        // Rounding of a stuck value through `y + s (v − y)` leaves a few ulps.
        let rounding = 8.0 * f64::EPSILON * reading.abs().max(1.0);
        if (reading - self.last).abs() <= self.tolerance + rounding {
            self.run = self.run.saturating_add(1);
        } else {
            self.run = 1;
            self.last = reading;
        }
        self.active()
    }

    /// `true` while the last `samples` readings are equal.
    #[must_use]
    pub fn active(&self) -> bool {
        self.samples >= 2 && self.run >= self.samples
    }

    /// The repeated value while active.
    #[must_use]
    pub fn value(&self) -> Option<f64> {
        self.active().then_some(self.last)
    }

    /// Probability per sample that a healthy reading with noise `sigma` on a bus resolution
    /// `quantum` completes a run of `samples` equal readings.
    #[must_use]
    pub fn false_alarm_probability(sigma: f64, quantum: f64, samples: u32) -> f64 {
        let pair = (quantum / (2.0 * sigma * core::f64::consts::PI.sqrt())).min(1.0);
        pair.powi(samples.saturating_sub(1) as i32)
    }

    /// Starts again.
    pub fn reset(&mut self) {
        self.last = f64::NAN;
        self.run = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_shift_of_four_sigma_is_found_within_five_samples_and_noise_free_zero_never() {
        let mut test = MeanShift::default();
        for _ in 0..10_000 {
            assert!(!test.update(0.0));
        }
        let found = (1..=20).find(|_| test.update(4.0));
        // 13.5 / (4 − 1) = 4.5 samples.
        assert_eq!(found, Some(5));
        assert!(test.statistic() > 0.0);
        let mut down = MeanShift::default();
        let found = (1..=20).find(|_| down.update(-4.0));
        assert_eq!(found, Some(5));
        assert!(down.statistic() < 0.0);
    }

    #[test]
    fn capped_sum_falls_back_within_three_samples() {
        let mut test = MeanShift::default();
        for _ in 0..1000 {
            test.update(50.0);
        }
        assert!(test.active());
        // (1.2 − 1) · 27 / 2 = 2.7 samples at z = 0.
        let back = (1..=50).find(|_| !test.update(0.0));
        assert_eq!(back, Some(3));
    }

    #[test]
    fn variance_test_reacts_to_a_tripled_noise_and_not_to_unit_noise() {
        let mut test = VarianceIncrease::default();
        // |z| = 1 on every sample: llr = 0.375 − 0.693 < 0, the sum stays at 0.
        for k in 0..100_000 {
            let z = if k % 2 == 0 { 1.0 } else { -1.0 };
            assert!(!test.update(z));
        }
        let found = (1..=100).find(|k| test.update(if k % 2 == 0 { 3.0 } else { -3.0 }));
        // llr = 0.375·9 − 0.693 = 2.68 per sample: 27 / 2.68 → 11 samples.
        assert_eq!(found, Some(11));
    }

    #[test]
    fn frozen_reading_needs_its_run_and_can_be_off() {
        let mut test = FrozenReading::new(4, 0.0);
        assert!(!test.update(1.0));
        assert!(!test.update(1.0));
        assert!(!test.update(1.0));
        assert!(test.update(1.0));
        assert_eq!(test.value(), Some(1.0));
        assert!(!test.update(1.5));
        // Within half a resolution of the run's first value.
        let mut bus = FrozenReading::new(3, 0.01);
        assert!(!bus.update(5.0));
        assert!(!bus.update(5.004));
        assert!(bus.update(4.996));
        assert!(!bus.update(5.006));
        let mut off = FrozenReading::new(0, 0.0);
        for _ in 0..10 {
            assert!(!off.update(2.0));
        }
        let p = FrozenReading::false_alarm_probability(0.447, 0.01, 6);
        assert!(p < 1.0e-10 && p > 1.0e-12, "{p}");
    }

    #[test]
    fn non_finite_input_holds_the_state() {
        let mut test = MeanShift::default();
        for _ in 0..10 {
            test.update(10.0);
        }
        let before = test;
        test.update(f64::NAN);
        assert_eq!(test, before);
    }
}
