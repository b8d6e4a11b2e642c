//! Alarm logic per fault channel on the fault estimate `f̂` of (4-21) (thesis section 7.3:
//! `f̂ = [f̂_a f̂_s]` for the turbine): thresholds on `|f̂_j|` with hysteresis, persistence,
//! two severity levels and latching until acknowledged.
//!
//! # Behaviour of one channel
//!
//! - **Raise**: the alarm becomes active on the `raise_samples`-th consecutive sample with
//!   `|f̂_j| > raise` (not one sample earlier).
//! - **Clear**: an active alarm becomes inactive on the `clear_samples`-th consecutive sample with
//!   `|f̂_j| < clear`, `clear < raise`. Samples between the two thresholds restart whichever run
//!   is being counted, so a signal wandering between `clear` and `raise` neither raises an
//!   inactive alarm nor clears an active one (hysteresis: no chattering).
//! - **Severity**: [`Severity::Warning`] when raised; [`Severity::Critical`] once `|f̂_j| >
//!   critical` for `raise_samples` consecutive samples (at the raise itself if the run above
//!   `critical` is already that long). Severity does not fall back during one activation; it
//!   returns to [`Severity::Normal`] when the alarm clears.
//! - **Latch**: a raise sets `latched`, and `latched_severity` keeps the highest severity since
//!   the last acknowledgement; both stay after the alarm clears until
//!   [`AlarmBank::acknowledge`], which only takes effect when the alarm is no longer active.
//! - **Invalid samples**: a NaN or infinite `f̂_j` (or one missing from the slice) neither
//!   raises nor clears. The state (active, latched, severity) is held, `valid` is `false` on
//!   that sample, `invalid_samples` counts it, and both persistence runs restart: a raise or
//!   clear needs its full run of valid consecutive samples after the gap. An active alarm keeps
//!   counting `samples_since_raise` and `active_samples` through invalid samples. Whether a
//!   stretch of invalid estimates is itself a problem is the compensator's and observer's
//!   health business ([`super::compensation::HealthIssue::NonFinite`]).
//!
//! # Defaults from the noise level
//!
//! [`AlarmConfig::from_noise`] sets `raise = 6σ`, `clear = 3σ`, `critical = 12σ`, persistence
//! 0.4 s to raise and 1 s to clear, with `σ` the fault-free standard deviation of `f̂_j`
//! ([`estimate_noise`]). The false-alarm figure, for Gaussian fault-free estimates over the
//! reference campaign of 10 runs × 4400 s × 100 Hz = 4.4·10⁶ samples:
//!
//! - `P(|f̂| > 6σ) = 2Q(6) = 1.97·10⁻⁹` per sample, so about `8.7·10⁻³` samples above the raise
//!   threshold are expected in the whole campaign.
//! - A raise needs 40 consecutive samples above it, and distinct raises use disjoint runs (an
//!   alarm must clear before it can be raised again), so the expected number of false raises
//!   is at most `8.7·10⁻³ / 40 ≈ 2.2·10⁻⁴` *whatever the correlation of the samples* (the
//!   observer's estimate is low-pass filtered noise, not white). For independent samples it is
//!   `≈ 4.4·10⁶ · (1.97·10⁻⁹)⁴⁰`, i.e. zero for every practical purpose.
//! - Why not 5σ: `2Q(5) = 5.7·10⁻⁷` gives about 2.5 exceedance samples per campaign, and the
//!   correlation-free bound is then 0.063 false raises, which relies on persistence and
//!   independence more than we want. With 6σ, even `σ` underestimated by 10 % (6σ̂ = 5.4σ,
//!   `2Q(5.4) = 6.7·10⁻⁸`) leaves the bound at `7·10⁻³`.
//! - Clearing at 3σ (`2Q(3) = 2.7·10⁻³` per sample) for 1 s means a cleared alarm really is
//!   back in the noise band, and the 3σ–6σ band is the hysteresis.
//!
//! The cost is sensitivity: a fault is raised when `|f̂|` exceeds 6σ for 0.4 s. Heavy-tailed
//! noise (outliers, transients the observer does not decouple) breaks the Gaussian figure; the
//! thresholds are then to be set from the measured distribution. `critical = 12σ` is a
//! placeholder; the physical fault sizes that matter belong in the daemon's configuration.
//!
//! [`AlarmBank::update`] allocates nothing and cannot panic.

/// Raise threshold of [`AlarmConfig::from_noise`], in multiples of `σ` (see the module
/// documentation for the false-alarm figure).
pub const RAISE_SIGMAS: f64 = 6.0;
/// Clear threshold of [`AlarmConfig::from_noise`], in multiples of `σ`.
pub const CLEAR_SIGMAS: f64 = 3.0;
/// Critical threshold of [`AlarmConfig::from_noise`], in multiples of `σ`.
pub const CRITICAL_SIGMAS: f64 = 12.0;
/// Persistence to raise of [`AlarmConfig::from_noise`], in s (40 samples at 100 Hz).
pub const RAISE_PERSISTENCE_S: f64 = 0.4;
/// Persistence to clear of [`AlarmConfig::from_noise`], in s (100 samples at 100 Hz).
pub const CLEAR_PERSISTENCE_S: f64 = 1.0;
/// `1/Φ⁻¹(3/4)`: the median absolute deviation of a Gaussian times this is its `σ`.
pub const MAD_TO_SIGMA: f64 = 1.482_602_218_505_602;

/// Thresholds and persistence of one fault channel's alarm (units of `f̂_j`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlarmConfig {
    /// Raise threshold on `|f̂_j|` [channel unit], `> 0`.
    pub raise: f64,
    /// Clear threshold on `|f̂_j|` [channel unit], `0 < clear < raise`.
    pub clear: f64,
    /// Critical threshold on `|f̂_j|` [channel unit], `≥ raise`; `∞` for no critical level.
    pub critical: f64,
    /// Consecutive samples above `raise` to raise (and above `critical` to escalate), `≥ 1`.
    pub raise_samples: u32,
    /// Consecutive samples below `clear` to clear, `≥ 1`.
    pub clear_samples: u32,
}

/// Invalid alarm configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AlarmConfigError {
    /// A threshold is NaN, not positive, or (raise, clear) infinite.
    #[error("{what} threshold must be finite and > 0, got {value}")]
    Threshold {
        /// Which threshold.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// `clear ≥ raise`: no hysteresis.
    #[error("clear threshold {clear} must be below the raise threshold {raise} (hysteresis)")]
    Hysteresis {
        /// Clear threshold.
        clear: f64,
        /// Raise threshold.
        raise: f64,
    },
    /// `critical < raise`, or NaN.
    #[error("critical threshold {critical} must be at least the raise threshold {raise}")]
    Critical {
        /// Critical threshold.
        critical: f64,
        /// Raise threshold.
        raise: f64,
    },
    /// A persistence of zero samples.
    #[error("{what} persistence must be at least 1 sample")]
    Persistence {
        /// `raise` or `clear`.
        what: &'static str,
    },
    /// `σ` for [`AlarmConfig::from_noise`] is NaN, infinite or not positive.
    #[error("noise level σ must be finite and > 0, got {sigma}")]
    Sigma {
        /// The value given.
        sigma: f64,
    },
    /// The sample rate for [`AlarmConfig::from_noise`] is NaN, infinite or not positive.
    #[error("sample rate must be finite and > 0 Hz, got {rate_hz}")]
    SampleRate {
        /// The value given, in Hz.
        rate_hz: f64,
    },
}

/// A channel's configuration rejected by [`AlarmBank::new`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("alarm channel {channel}: {error}")]
pub struct AlarmBankError {
    /// Fault channel (0-based).
    pub channel: usize,
    /// What is wrong.
    #[source]
    pub error: AlarmConfigError,
}

impl AlarmConfig {
    /// Defaults from the fault-free noise level `sigma` of `f̂_j` [channel unit] and the sample
    /// rate in Hz: raise at [`RAISE_SIGMAS`]`·σ`, clear at [`CLEAR_SIGMAS`]`·σ`, critical at
    /// [`CRITICAL_SIGMAS`]`·σ`, persistence [`RAISE_PERSISTENCE_S`] and
    /// [`CLEAR_PERSISTENCE_S`] rounded to whole samples (at least 1). At 100 Hz: 40 and 100
    /// samples. The module documentation gives the false-alarm figure.
    ///
    /// # Errors
    /// [`AlarmConfigError::Sigma`] or [`AlarmConfigError::SampleRate`].
    pub fn from_noise(sigma: f64, sample_rate_hz: f64) -> Result<Self, AlarmConfigError> {
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(AlarmConfigError::Sigma { sigma });
        }
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(AlarmConfigError::SampleRate {
                rate_hz: sample_rate_hz,
            });
        }
        let config = Self {
            raise: RAISE_SIGMAS * sigma,
            clear: CLEAR_SIGMAS * sigma,
            critical: CRITICAL_SIGMAS * sigma,
            raise_samples: samples_for(RAISE_PERSISTENCE_S, sample_rate_hz),
            clear_samples: samples_for(CLEAR_PERSISTENCE_S, sample_rate_hz),
        };
        config.validate()?;
        Ok(config)
    }

    /// Checks the rules listed on the fields.
    ///
    /// # Errors
    /// The first [`AlarmConfigError`] found.
    pub fn validate(&self) -> Result<(), AlarmConfigError> {
        for (what, value) in [("raise", self.raise), ("clear", self.clear)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(AlarmConfigError::Threshold { what, value });
            }
        }
        if self.clear >= self.raise {
            return Err(AlarmConfigError::Hysteresis {
                clear: self.clear,
                raise: self.raise,
            });
        }
        if self.critical.is_nan() || self.critical < self.raise {
            return Err(AlarmConfigError::Critical {
                critical: self.critical,
                raise: self.raise,
            });
        }
        if self.raise_samples == 0 {
            return Err(AlarmConfigError::Persistence { what: "raise" });
        }
        if self.clear_samples == 0 {
            return Err(AlarmConfigError::Persistence { what: "clear" });
        }
        Ok(())
    }
}

/// Whole samples for a duration at a rate, at least 1.
fn samples_for(duration_s: f64, rate_hz: f64) -> u32 {
    let samples = (duration_s * rate_hz).round();
    if samples >= f64::from(u32::MAX) {
        u32::MAX
    } else if samples >= 1.0 {
        // In range and integral: the conversion is exact.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let whole = samples as u32;
        whole
    } else {
        1
    }
}

/// Severity of an alarm, ordered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub enum Severity {
    /// No alarm.
    #[default]
    Normal,
    /// Raised: `|f̂| > raise` persistently.
    Warning,
    /// `|f̂| > critical` persistently.
    Critical,
}

/// The state of one channel's alarm after an update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AlarmState {
    /// Whether the alarm is raised now.
    pub active: bool,
    /// Whether a raise has not been acknowledged yet (stays after the alarm clears).
    pub latched: bool,
    /// Current severity ([`Severity::Normal`] when inactive).
    pub severity: Severity,
    /// Highest severity since the last acknowledgement.
    pub latched_severity: Severity,
    /// Samples since the raise (0 on the raising sample) while active; `None` when inactive.
    pub samples_since_raise: Option<u64>,
    /// Whether the last sample was finite (see the module documentation for invalid samples).
    pub valid: bool,
    /// `|f̂_j|` of the last valid sample [channel unit].
    pub magnitude: f64,
    /// Raises since construction.
    pub raises: u64,
    /// Samples spent active since construction.
    pub active_samples: u64,
    /// Invalid (non-finite or missing) samples since construction.
    pub invalid_samples: u64,
}

/// The outcome of [`AlarmBank::acknowledge`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Acknowledge {
    /// The latch was cleared.
    Cleared,
    /// The alarm is still active: nothing changed.
    StillActive,
    /// Nothing was latched.
    NotLatched,
    /// No such channel.
    NoSuchChannel,
}

/// Persistence runs of one channel (private counters).
#[derive(Debug, Clone, Copy, Default)]
struct Runs {
    above_raise: u32,
    above_critical: u32,
    below_clear: u32,
}

impl Runs {
    fn restart(&mut self) {
        *self = Self::default();
    }
}

/// The alarms of all fault channels; see the module documentation.
#[derive(Debug, Clone)]
pub struct AlarmBank {
    configs: Vec<AlarmConfig>,
    states: Vec<AlarmState>,
    runs: Vec<Runs>,
}

impl AlarmBank {
    /// One alarm per configuration, in the order of `f`.
    ///
    /// # Errors
    /// [`AlarmBankError`] naming the first invalid channel.
    pub fn new(configs: Vec<AlarmConfig>) -> Result<Self, AlarmBankError> {
        for (channel, config) in configs.iter().enumerate() {
            config
                .validate()
                .map_err(|error| AlarmBankError { channel, error })?;
        }
        let l_f = configs.len();
        Ok(Self {
            configs,
            states: vec![AlarmState::default(); l_f],
            runs: vec![Runs::default(); l_f],
        })
    }

    /// The configurations, one per channel.
    pub fn configs(&self) -> &[AlarmConfig] {
        &self.configs
    }

    /// The states after the last update.
    pub fn states(&self) -> &[AlarmState] {
        &self.states
    }

    /// One sample of `f̂` (4-21), one entry per channel [channel unit]. Entries beyond the
    /// number of channels are ignored; missing entries count as invalid samples.
    pub fn update(&mut self, f_hat: &[f64]) -> &[AlarmState] {
        for (channel, ((state, runs), config)) in self
            .states
            .iter_mut()
            .zip(self.runs.iter_mut())
            .zip(&self.configs)
            .enumerate()
        {
            let value = f_hat.get(channel).copied().unwrap_or(f64::NAN);
            step_channel(state, runs, config, value);
        }
        &self.states
    }

    /// Clears the latch of `channel` if its alarm is no longer active.
    pub fn acknowledge(&mut self, channel: usize) -> Acknowledge {
        let Some(state) = self.states.get_mut(channel) else {
            return Acknowledge::NoSuchChannel;
        };
        if state.active {
            Acknowledge::StillActive
        } else if state.latched {
            state.latched = false;
            state.latched_severity = Severity::Normal;
            Acknowledge::Cleared
        } else {
            Acknowledge::NotLatched
        }
    }
}

/// One sample of one channel.
fn step_channel(state: &mut AlarmState, runs: &mut Runs, config: &AlarmConfig, value: f64) {
    if state.active {
        state.samples_since_raise = state.samples_since_raise.map(|n| n.saturating_add(1));
    }
    if value.is_finite() {
        state.valid = true;
        let magnitude = value.abs();
        state.magnitude = magnitude;
        runs.above_raise = bump_if(runs.above_raise, magnitude > config.raise);
        runs.above_critical = bump_if(runs.above_critical, magnitude > config.critical);
        runs.below_clear = bump_if(runs.below_clear, magnitude < config.clear);
        if state.active {
            if runs.above_critical >= config.raise_samples {
                state.severity = Severity::Critical;
            }
            if runs.below_clear >= config.clear_samples {
                state.active = false;
                state.severity = Severity::Normal;
                state.samples_since_raise = None;
                runs.restart();
            }
        } else if runs.above_raise >= config.raise_samples {
            state.active = true;
            state.latched = true;
            state.raises = state.raises.saturating_add(1);
            state.samples_since_raise = Some(0);
            state.severity = if runs.above_critical >= config.raise_samples {
                Severity::Critical
            } else {
                Severity::Warning
            };
            runs.below_clear = 0;
        }
    } else {
        state.valid = false;
        state.invalid_samples = state.invalid_samples.saturating_add(1);
        runs.restart();
    }
    if state.active {
        state.active_samples = state.active_samples.saturating_add(1);
    }
    state.latched_severity = state.latched_severity.max(state.severity);
}

/// `run + 1` when `condition`, else 0.
fn bump_if(run: u32, condition: bool) -> u32 {
    if condition { run.saturating_add(1) } else { 0 }
}

/// A robust noise level of a fault-free stretch of estimates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseEstimate {
    /// Median of the finite samples [channel unit]; should be near zero for an unbiased
    /// estimate (the alarm thresholds are on `|f̂|`, not on `|f̂ − median|`).
    pub median: f64,
    /// `1.4826 · median(|x − median|)` ([`MAD_TO_SIGMA`]), `σ` for Gaussian samples
    /// [channel unit].
    pub sigma: f64,
    /// Finite samples used.
    pub samples: usize,
}

/// The median and the median-absolute-deviation estimate of `σ` of the finite entries of
/// `samples` (non-finite entries are skipped); `None` when there are none. A handful of fault
/// samples or outliers in the stretch moves this far less than the standard deviation.
///
/// Pure; works on one internal copy of the finite samples (not meant for the per-sample path).
pub fn estimate_noise(samples: &[f64]) -> Option<NoiseEstimate> {
    let mut values: Vec<f64> = samples.iter().copied().filter(|v| v.is_finite()).collect();
    let median = median_in_place(&mut values)?;
    for v in &mut values {
        *v = (*v - median).abs();
    }
    let mad = median_in_place(&mut values)?;
    Some(NoiseEstimate {
        median,
        sigma: MAD_TO_SIGMA * mad,
        samples: values.len(),
    })
}

/// Median of finite values (reorders them); the mean of the two middle ones for an even count.
fn median_in_place(values: &mut [f64]) -> Option<f64> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let (_, &mut upper, _) = values.select_nth_unstable_by(n / 2, f64::total_cmp);
    if n % 2 == 1 {
        return Some(upper);
    }
    let lower = values
        .get(..n / 2)?
        .iter()
        .copied()
        .max_by(f64::total_cmp)?;
    Some(lower + (upper - lower) / 2.0)
}
