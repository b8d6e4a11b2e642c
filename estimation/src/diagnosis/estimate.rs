//! Fault class and size of each isolated component, from its error against a healthy reference.
//!
//! While a component is isolated, each sample gives its error `e` against a reference `x`
//! (the healthy twin, the gear-ratio image of the other speed sensors, the converter model, the
//! power balance: [`super::bank`] picks them). Three models are fitted by least squares over
//! the isolation so far, from running sums (allocation-free):
//!
//! - offset `e = b` (the estimate is `b`);
//! - gain `e = (g − 1) x` (the estimate is `g`; for the converter a loss of effectiveness
//!   `1 − g`);
//! - drift `e = c + a t`, `t` the time since isolation (the estimate is the rate `a` per
//!   second; the intercept `c` is what the drift had reached when it was isolated, so that a
//!   drift found late is not read too fast).
//!
//! The class is the model with the smallest residual sum of squares; gain and drift must beat
//! the offset by [`PREFERENCE`] (with a reference or a time that barely moves, they fit as well
//! as an offset, and the offset is the simpler statement). A sensor whose frozen-reading test
//! is active is *fixed value*, estimate the value it repeats.

/// Factor by which a gain or drift fit must reduce the offset fit's residual sum of squares to
/// be preferred.
pub const PREFERENCE: f64 = 0.7;
/// Fewest samples before a class is stated.
pub const MIN_SAMPLES: u32 = 10;

/// What kind of fault the evidence shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FaultClass {
    /// Not isolated, or too little evidence yet.
    #[default]
    Unknown,
    /// A sensor repeating one value.
    FixedValue,
    /// A constant error.
    Offset,
    /// An error proportional to the reference (sensor gain; converter effectiveness).
    Gain,
    /// An error growing with time.
    Drift,
    /// Changed dynamics (a pitch actuator: its variance tests fired).
    Dynamics,
    /// A changed efficiency (the drive train: its torque balance; the size is the efficiency).
    Efficiency,
}

impl FaultClass {
    /// Every class, in code order (the DBC value table of the alarm frames).
    pub const ALL: [Self; 7] = [
        Self::Unknown,
        Self::FixedValue,
        Self::Offset,
        Self::Gain,
        Self::Drift,
        Self::Dynamics,
        Self::Efficiency,
    ];

    /// Name in logs and outputs.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Unknown => "unknown",
            Self::FixedValue => "fixed_value",
            Self::Offset => "offset",
            Self::Gain => "gain",
            Self::Drift => "drift",
            Self::Dynamics => "dynamics",
            Self::Efficiency => "efficiency",
        }
    }

    /// Code on the bus.
    #[must_use]
    pub fn code(self) -> u8 {
        match self {
            Self::Unknown => 0,
            Self::FixedValue => 1,
            Self::Offset => 2,
            Self::Gain => 3,
            Self::Drift => 4,
            Self::Dynamics => 5,
            Self::Efficiency => 6,
        }
    }
}

/// The class and size of one component's fault.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultEstimate {
    /// The class.
    pub class: FaultClass,
    /// Its size: the repeated value (fixed value), the offset, the gain, the drift rate per
    /// second [unit of the signal, or 1 for a gain], the natural frequency `ω_n` of a pitch
    /// actuator with changed dynamics [rad/s] (`super::actuator`), the drive train's efficiency
    /// [1]; NaN when unknown.
    pub value: f64,
    /// The damping ratio `ζ` of a pitch actuator with changed dynamics [1]; NaN when unknown,
    /// 0 for every other class.
    pub damping_ratio: f64,
    /// The error against the reference at the last sample [unit of the signal].
    pub error: f64,
}

/// Running least-squares sums of one component.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorFit {
    n: u32,
    sum_e: f64,
    sum_ee: f64,
    sum_xe: f64,
    sum_xx: f64,
    sum_t: f64,
    sum_te: f64,
    sum_tt: f64,
    last_error: f64,
}

impl ErrorFit {
    /// Adds the error `e` against the reference `x` at `t_s` after isolation.
    pub fn add(&mut self, e: f64, x: f64, t_s: f64) {
        if !(e.is_finite() && x.is_finite() && t_s.is_finite()) {
            return;
        }
        self.n = self.n.saturating_add(1);
        self.sum_e += e;
        self.sum_ee += e * e;
        self.sum_xe += x * e;
        self.sum_xx += x * x;
        self.sum_t += t_s;
        self.sum_te += t_s * e;
        self.sum_tt += t_s * t_s;
        self.last_error = e;
    }

    /// The best of the three models (see the module documentation).
    #[must_use]
    pub fn estimate(&self) -> FaultEstimate {
        if self.n < MIN_SAMPLES {
            return FaultEstimate {
                class: FaultClass::Unknown,
                value: f64::NAN,
                damping_ratio: 0.0,
                error: self.last_error,
            };
        }
        let n = f64::from(self.n);
        let offset = self.sum_e / n;
        let rss_offset = (self.sum_ee - self.sum_e * offset).max(0.0);
        let fit = |sum_cross: f64, sum_sq: f64| {
            if sum_sq > 0.0 {
                let slope = sum_cross / sum_sq;
                Some((slope, (self.sum_ee - sum_cross * slope).max(0.0)))
            } else {
                None
            }
        };
        // The drift with its intercept: the slope of `e` over `t`, both about their means.
        let t_mean = self.sum_t / n;
        let drift = fit(
            self.sum_te - self.sum_t * offset,
            self.sum_tt - self.sum_t * t_mean,
        )
        .map(|(rate, _)| {
            let explained = rate * (self.sum_te - self.sum_t * offset);
            (rate, (rss_offset - explained).max(0.0))
        });
        let mut best = (FaultClass::Offset, offset, rss_offset);
        for (class, candidate) in [
            (FaultClass::Gain, fit(self.sum_xe, self.sum_xx)),
            (FaultClass::Drift, drift),
        ] {
            let Some((slope, rss)) = candidate else {
                continue;
            };
            if rss < PREFERENCE * rss_offset && rss < best.2 {
                let value = if class == FaultClass::Gain {
                    1.0 + slope
                } else {
                    slope
                };
                best = (class, value, rss);
            }
        }
        FaultEstimate {
            class: best.0,
            value: best.1,
            damping_ratio: 0.0,
            error: self.last_error,
        }
    }

    /// Forgets the sums.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fitted(f: impl Fn(f64, f64) -> f64) -> FaultEstimate {
        let mut fit = ErrorFit::default();
        for k in 0..500 {
            let t = f64::from(k) * 0.01;
            let x = 10.0 + 3.0 * (t * 2.0).sin();
            // Deterministic ±0.05 "noise".
            let noise = if k % 2 == 0 { 0.05 } else { -0.05 };
            fit.add(f(x, t) + noise, x, t);
        }
        fit.estimate()
    }

    #[test]
    fn each_model_is_told_apart_with_its_size() {
        let offset = fitted(|_, _| 2.0);
        assert_eq!(offset.class, FaultClass::Offset);
        assert!((offset.value - 2.0).abs() < 0.01);
        let gain = fitted(|x, _| 0.2 * x);
        assert_eq!(gain.class, FaultClass::Gain);
        assert!((gain.value - 1.2).abs() < 0.01);
        let drift = fitted(|_, t| 0.5 * t);
        assert_eq!(drift.class, FaultClass::Drift);
        assert!((drift.value - 0.5).abs() < 0.01);
        // A drift isolated 3 s after its onset: the rate, not the rate × (1 + 1.5 · 3 / 5).
        let late = fitted(|_, t| 0.5 * (t + 3.0));
        assert_eq!(late.class, FaultClass::Drift);
        assert!((late.value - 0.5).abs() < 0.01, "{}", late.value);
    }

    #[test]
    fn too_few_samples_are_unknown() {
        let mut fit = ErrorFit::default();
        for _ in 0..MIN_SAMPLES - 1 {
            fit.add(1.0, 1.0, 0.0);
        }
        assert_eq!(fit.estimate().class, FaultClass::Unknown);
        fit.add(1.0, 1.0, 0.0);
        assert_ne!(fit.estimate().class, FaultClass::Unknown);
    }
}
