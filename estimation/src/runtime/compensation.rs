//! Signal compensation with a fail-safe pass-through (thesis section 4.2, applied to the turbine
//! in section 7.3.2).
//!
//! With the fault estimate `f̂ = J x̂` of (4-21) (`l_f` channels, one per column of `B_f`/`D_f`):
//!
//! - the measurement is corrected as in (4-22): `y_c = y − D_f f̂` (`D_f` is `p×l_f`; for a
//!   sensor fault on output `o`, column `j` of `D_f` is `e_o`);
//! - the controller's command is compensated as in (4-26): `u_c = u − K_f f̂`, with
//!   `K_f = B_h⁺ B_fh` of (4-24) (`m×l_f`), which cancels the fault in the state equation when
//!   the matching condition (4-23) `rank[B_h B_fh] = rank B_h` holds, see (4-25). For an
//!   actuator fault on input `i` the fault column is `B e_i`, so `K_f` has a 1 at `(i, j)`.
//!
//! The compensator does not apply `f̂` itself but an *applied correction* `c` per fault channel,
//! `u_c = u − K_f c`, `y_c = y − D_f c`, where `c` follows `f̂` through a magnitude clamp
//! (`|c_j| ≤ max_correction`) and a rate limiter (`|Δc_j| ≤ max_rate_per_s · dt`). With the
//! usual unit columns of `K_f`/`D_f` the correction of channel `j` is in the unit of the command
//! or measurement it corrects (e.g. N·m for `τ_g,r`, rad/s for `ω_r`).
//!
//! # Fail-safe
//!
//! Every [`Compensator::step`] receives a [`HealthFlags`] summary from the observer and the
//! tick assembly, and adds what it sees itself (non-finite `u`, `y` or `f̂`, an implausible
//! `f̂`, a bad `dt`, wrong slice lengths). On any issue the compensator passes the controller's
//! signals through unchanged (`u_c = u`, `y_c = y`, bit for bit), zeroes its applied
//! correction and reports the issues on every sample they persist. When the summary is healthy
//! again, the first [`CompensationConfig::reengage_samples`] healthy samples are still passed
//! through; the correction is applied again from the next healthy sample on, starting from
//! zero and ramping in under the rate limit (no step). The compensator starts in that same
//! hold-off, so the observer's initial transient is never fed to the turbine.
//!
//! Dropping the correction on an issue is itself a step in `u_c`; that is deliberate: a
//! correction computed from an estimate we no longer trust is worse than the uncorrected
//! controller, which the turbine was designed to run with (4-20).
//!
//! # Riding through stale samples
//!
//! A sample whose only issue is [`HealthIssue::InputStale`] (a frame of the tick missing or
//! late at the deadline, the others in) does not stop the compensation while the run of such
//! samples is at most [`CompensationConfig::stale_hold_samples`] long: the applied correction is
//! *held* at its last value (not moved towards `f̂`, which the stale sample cannot confirm) and
//! applied to this sample's signals. The next fresh sample moves it on under the rate limit, so
//! there is no bump. A longer run, any other issue, and [`HealthIssue::InputSilent`] (no frame at
//! all) end it as above. During the re-engage hold-off such a sample passes through and neither
//! counts towards the hold-off nor restarts it.
//!
//! Why the hold is safe for the bound: the correction is built to follow the fault only slowly.
//! It is rate limited to `max_rate_per_s`, and the estimate it follows is low-pass filtered
//! (time constant 1 s in the shipped configuration). Over a hold of `N` samples a fresh
//! correction could have moved at most `max_rate_per_s · N · Ts` (1 kN·m for the torque channel
//! at the default 10 samples), the same lag the rate limit already accepts in normal operation,
//! and the filtered estimate by at most `1 − e^{−N Ts/τ}` (10 %) of its distance to the raw one.
//! Falling back instead would remove the whole correction at once: with the thesis's 50 %
//! torque loss, half the torque for the 1 s re-engage hold-off.
//!
//! A NaN (or infinite) command is passed through unchanged: the daemon never invents a
//! setpoint, and the controller's own NaN is the honest signal to whatever reads `u_c`. Where
//! the input slice is too short, the missing outputs are NaN for the same reason.
//!
//! [`Compensator::step`] allocates nothing and cannot panic.

use nalgebra::{DMatrix, DVector};

use crate::linalg;
use crate::model::{FaultKind, Model};

/// Default number of healthy samples passed through before the correction is re-engaged:
/// 1 s at the 100 Hz controller rate.
pub const DEFAULT_REENGAGE_SAMPLES: u32 = 100;

/// Default longest run of stale samples the applied correction is held through (see the
/// module documentation): 100 ms at the 100 Hz controller rate.
pub const DEFAULT_STALE_HOLD_SAMPLES: u32 = 10;

/// Relative tolerance of the matching condition (4-23)/(4-25) when `K_f` is computed from a
/// model: `‖B K_f e_j − B_f e_j‖ ≤ tol · ‖B_f e_j‖`.
const MATCHING_TOLERANCE: f64 = 1e-9;

/// One reason not to compensate (a bit of [`HealthFlags`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HealthIssue {
    /// An input of the tick is older than allowed (reported by the tick assembly).
    InputStale,
    /// A value is NaN or infinite: in `u`, `y`, `f̂` (seen by the compensator) or inside the
    /// observer (reported by it).
    NonFinite,
    /// The output residual exceeds its bound (reported by the observer).
    ResidualExceeded,
    /// An estimate is outside its plausible range: reported by the observer, or
    /// `|f̂_j| > ChannelLimits::plausible_max` seen by the compensator.
    EstimateImplausible,
    /// The observer diverged or failed internally (reported by it).
    ObserverFailed,
    /// The time step `dt` is not finite or not positive (seen by the compensator).
    TimeStep,
    /// A slice handed to [`Compensator::step`] has the wrong length (seen by the compensator).
    Shape,
    /// No input frame at all for the input timeout (reported by the tick assembly): the bus or
    /// the turbine went silent. Unlike [`HealthIssue::InputStale`] it is never ridden through.
    InputSilent,
}

impl HealthIssue {
    /// Every issue, in bit order.
    pub const ALL: [Self; 8] = [
        Self::InputStale,
        Self::NonFinite,
        Self::ResidualExceeded,
        Self::EstimateImplausible,
        Self::ObserverFailed,
        Self::TimeStep,
        Self::Shape,
        Self::InputSilent,
    ];

    /// The issue's bit in [`HealthFlags::bits`].
    pub const fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// A set of [`HealthIssue`]s; empty means healthy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct HealthFlags(u8);

impl HealthFlags {
    /// No issue.
    pub const HEALTHY: Self = Self(0);

    /// The set holding `issue` only.
    pub const fn from_issue(issue: HealthIssue) -> Self {
        Self(issue.bit())
    }

    /// This set with `issue` added.
    #[must_use]
    pub const fn with(self, issue: HealthIssue) -> Self {
        Self(self.0 | issue.bit())
    }

    /// The union of two sets.
    #[must_use]
    pub const fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }

    /// Adds `issue`.
    pub fn insert(&mut self, issue: HealthIssue) {
        self.0 |= issue.bit();
    }

    /// Whether `issue` is in the set.
    pub const fn contains(self, issue: HealthIssue) -> bool {
        self.0 & issue.bit() != 0
    }

    /// Whether the set is empty.
    pub const fn is_healthy(self) -> bool {
        self.0 == 0
    }

    /// The raw bits (bit `k` is `HealthIssue::ALL[k]`), for logs.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// The issues in the set, in bit order.
    pub fn iter(self) -> impl Iterator<Item = HealthIssue> {
        HealthIssue::ALL
            .into_iter()
            .filter(move |&issue| self.contains(issue))
    }
}

impl FromIterator<HealthIssue> for HealthFlags {
    fn from_iter<I: IntoIterator<Item = HealthIssue>>(iter: I) -> Self {
        iter.into_iter().fold(Self::HEALTHY, Self::with)
    }
}

/// What a fault channel's correction acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelTarget {
    /// An actuator channel: `u_c[input] = u[input] − c_j` ((4-26) with `K_f e_j = e_input`).
    Actuator {
        /// The command index (0-based).
        input: usize,
    },
    /// A sensor channel: `y_c[output] = y[output] − (D_f e_j)[output] · c_j` ((4-22); with
    /// `D_f e_j = e_output` this is `y[output] − c_j`).
    Sensor {
        /// The measurement index (0-based).
        output: usize,
    },
    /// Column `j` of `K_f` and `D_f` as given or computed from (4-24); any pattern.
    Matrix,
}

/// Limits of one fault channel's applied correction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelLimits {
    /// Largest magnitude of the applied correction `|c_j|` [channel unit]; `∞` for no clamp.
    pub max_correction: f64,
    /// Largest rate of change of the applied correction `|dc_j/dt|` [channel unit/s]; `∞` for
    /// no rate limit. Ramping from zero to `max_correction` takes `max_correction /
    /// max_rate_per_s` seconds; without a rate limit a re-engagement is a step.
    pub max_rate_per_s: f64,
    /// Largest plausible `|f̂_j|` [channel unit]; a larger estimate is an
    /// [`HealthIssue::EstimateImplausible`] and stops the compensation. `∞` for no check.
    pub plausible_max: f64,
}

impl ChannelLimits {
    /// No clamp, no rate limit, no plausibility check.
    pub const UNLIMITED: Self = Self {
        max_correction: f64::INFINITY,
        max_rate_per_s: f64::INFINITY,
        plausible_max: f64::INFINITY,
    };

    /// Magnitude [unit] and rate [unit/s] limits, without a plausibility check.
    pub const fn new(max_correction: f64, max_rate_per_s: f64) -> Self {
        Self {
            max_correction,
            max_rate_per_s,
            plausible_max: f64::INFINITY,
        }
    }
}

/// When a fault channel's correction is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Engagement {
    /// Always: `c` follows `f̂` whenever the compensation is active (the thesis's (4-22),
    /// (4-26) as written).
    #[default]
    Always,
    /// Only while the channel's fault is diagnosed: its alarm is raised or the diagnosis bank
    /// isolated its component (the engine decides, [`Compensator::set_engaged`]); otherwise the
    /// target of `c` is zero. On the healthy plant the commands and readings then pass
    /// unchanged, bit for bit, instead of carrying the estimate's noise; the rate limit ramps a
    /// correction in and out without a step.
    WhileDiagnosed,
}

/// Configuration of a [`Compensator`] (the daemon fills it from its TOML file).
#[derive(Debug, Clone, PartialEq)]
pub struct CompensationConfig {
    /// One entry per fault channel, in the order of `f`.
    pub channels: Vec<ChannelLimits>,
    /// Healthy samples passed through after an issue (and after start) before the correction is
    /// applied again.
    pub reengage_samples: u32,
    /// Longest run of samples whose only issue is [`HealthIssue::InputStale`] that the applied
    /// correction is held through (see the module documentation); 0: none.
    pub stale_hold_samples: u32,
    /// When a channel's correction is applied (read by the engine).
    pub engagement: Engagement,
}

impl CompensationConfig {
    /// `l_f` channels with the same limits and [`DEFAULT_REENGAGE_SAMPLES`].
    pub fn uniform(l_f: usize, limits: ChannelLimits) -> Self {
        Self {
            channels: vec![limits; l_f],
            reengage_samples: DEFAULT_REENGAGE_SAMPLES,
            stale_hold_samples: DEFAULT_STALE_HOLD_SAMPLES,
            engagement: Engagement::Always,
        }
    }
}

/// Which limit shaped a channel's applied correction on the last step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Limiting {
    /// `|f̂_j| > max_correction`: the target was clamped.
    pub magnitude: bool,
    /// The change towards the target exceeded `max_rate_per_s · dt`.
    pub rate: bool,
}

/// A configuration or model that cannot make a [`Compensator`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompensationError {
    /// The number of channel limits differs from the number of fault channels.
    #[error("{got} channel limits given for {expected} fault channels")]
    ChannelCount {
        /// Fault channels `l_f`.
        expected: usize,
        /// Limits given.
        got: usize,
    },
    /// `K_f` and `D_f` disagree on the number of fault channels.
    #[error("K_f has {k_f} columns but D_f has {d_f}: both need one per fault channel")]
    MatrixColumns {
        /// Columns of `K_f`.
        k_f: usize,
        /// Columns of `D_f`.
        d_f: usize,
    },
    /// A matrix entry is NaN or infinite.
    #[error("{what} has a non-finite entry")]
    NonFinite {
        /// Which matrix.
        what: &'static str,
    },
    /// A limit is NaN, negative, or a zero rate (which would never let the correction in).
    #[error("channel {channel}: {what} must be {expected}, got {value}")]
    Limit {
        /// Fault channel (0-based).
        channel: usize,
        /// Which limit.
        what: &'static str,
        /// What it must be.
        expected: &'static str,
        /// The value given.
        value: f64,
    },
    /// A channel names a command or measurement that does not exist.
    #[error("channel {channel}: {what} {index} does not exist ({count} available)")]
    Index {
        /// Fault channel (0-based).
        channel: usize,
        /// `input` or `output`.
        what: &'static str,
        /// The index given (0-based).
        index: usize,
        /// Inputs `m` or outputs `p`.
        count: usize,
    },
    /// `K_f` cannot be computed from the model for this channel by (4-24).
    #[error("channel {channel}: no actuator compensation K_f = B⁺B_f (4-24): {reason}")]
    NotCompensable {
        /// Fault channel (0-based).
        channel: usize,
        /// Why.
        reason: String,
    },
}

/// The outcome of one [`Compensator::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompensationStep<'a> {
    /// The command to send, `u_c = u − K_f c` (4-26), or `u` on pass-through (`m` entries).
    pub u_c: &'a [f64],
    /// The measurement for the controller, `y_c = y − D_f c` (4-22), or `y` on pass-through
    /// (`p` entries).
    pub y_c: &'a [f64],
    /// Whether the correction is applied this sample (`false`: pass-through).
    pub active: bool,
    /// Whether this sample is stale and the last correction is held through it (`active` is
    /// then `true` and `reasons` is [`HealthIssue::InputStale`]).
    pub riding_through: bool,
    /// The issues of this sample (the given health plus what the compensator saw); empty while
    /// active, except when riding through, and during the hold-off.
    pub reasons: HealthFlags,
    /// Every issue since the compensation last stopped; cleared when it re-engages. Empty with
    /// `active == false` means the start-up hold-off.
    pub episode: HealthFlags,
    /// Healthy samples still to pass through after this one before the correction re-engages
    /// (0 while active; `reengage_samples` on a sample with an issue).
    pub holdoff_remaining: u32,
    /// The applied correction `c` per fault channel [channel unit]; zero on pass-through.
    pub applied: &'a [f64],
    /// Which limits shaped each channel's correction this sample (all `false` on pass-through).
    pub limiting: &'a [Limiting],
}

/// Signal compensation (4-22), (4-26) with limits and the fail-safe pass-through; see the
/// module documentation. All buffers are allocated at construction.
#[derive(Debug, Clone)]
pub struct Compensator {
    /// `K_f` (`m×l_f`) of (4-24).
    k_f: DMatrix<f64>,
    /// `D_f` (`p×l_f`) of (4-22).
    d_f: DMatrix<f64>,
    targets: Vec<ChannelTarget>,
    limits: Vec<ChannelLimits>,
    reengage_samples: u32,
    stale_hold_samples: u32,
    active: bool,
    healthy_streak: u32,
    /// Stale samples ridden through since the last fresh one.
    stale_run: u32,
    episode: HealthFlags,
    applied: Vec<f64>,
    limiting: Vec<Limiting>,
    /// Per channel, whether its correction follows `f̂` (else it goes to zero).
    engaged: Vec<bool>,
    /// Per channel, a fault size known better than `f̂` that the correction follows instead.
    known: Vec<Option<f64>>,
    u_c: Vec<f64>,
    y_c: Vec<f64>,
}

impl Compensator {
    /// A compensator from explicit `K_f` (`m×l_f`, (4-24)) and `D_f` (`p×l_f`, (4-22)).
    ///
    /// A channel whose `K_f` column is a unit vector `e_i` and whose `D_f` column is zero is
    /// reported as [`ChannelTarget::Actuator`]; a zero `K_f` column with `D_f` column `e_o` as
    /// [`ChannelTarget::Sensor`]; anything else as [`ChannelTarget::Matrix`].
    ///
    /// # Errors
    /// [`CompensationError`] for mismatched columns, non-finite entries or invalid limits.
    pub fn new(
        k_f: DMatrix<f64>,
        d_f: DMatrix<f64>,
        config: CompensationConfig,
    ) -> Result<Self, CompensationError> {
        if k_f.ncols() != d_f.ncols() {
            return Err(CompensationError::MatrixColumns {
                k_f: k_f.ncols(),
                d_f: d_f.ncols(),
            });
        }
        let targets = (0..k_f.ncols())
            .map(|j| infer_target(&k_f, &d_f, j))
            .collect();
        Self::build(k_f, d_f, targets, config)
    }

    /// A compensator from a list of channel targets: `m` commands, `p` measurements, one
    /// [`ChannelTarget::Actuator`] or [`ChannelTarget::Sensor`] per fault channel (`K_f`
    /// and `D_f` get the unit columns described there).
    ///
    /// # Errors
    /// [`CompensationError::Index`] for an index out of range,
    /// [`CompensationError::NotCompensable`] for a [`ChannelTarget::Matrix`] (use
    /// [`Compensator::new`]), otherwise as [`Compensator::new`].
    pub fn from_targets(
        m: usize,
        p: usize,
        targets: &[ChannelTarget],
        config: CompensationConfig,
    ) -> Result<Self, CompensationError> {
        let l_f = targets.len();
        let mut k_f = DMatrix::zeros(m, l_f);
        let mut d_f = DMatrix::zeros(p, l_f);
        for (channel, target) in targets.iter().enumerate() {
            match *target {
                ChannelTarget::Actuator { input } => {
                    set_unit(&mut k_f, input, channel, "input")?;
                }
                ChannelTarget::Sensor { output } => {
                    set_unit(&mut d_f, output, channel, "output")?;
                }
                ChannelTarget::Matrix => {
                    return Err(CompensationError::NotCompensable {
                        channel,
                        reason: "a matrix channel needs explicit K_f and D_f columns".to_owned(),
                    });
                }
            }
        }
        Self::build(k_f, d_f, targets.to_vec(), config)
    }

    /// A compensator for a model's fault list ([`Model::faults`], in the order of `f`):
    ///
    /// - [`FaultKind::Actuator`] on input `i`: `K_f e_j = e_i` (the exact `B⁺B_f e_j` of (4-24)
    ///   for `B_f e_j = B e_i`, whether or not `B` has full column rank, and for every T-S
    ///   rule); `D_f e_j` from the model (zero).
    /// - [`FaultKind::Sensor`]: `K_f e_j = 0`, `D_f e_j` from the model (normally `e_output`).
    /// - [`FaultKind::Given`] and an actuator fault given only as a column (target inferred as
    ///   in [`Compensator::new`]): `D_f e_j` from the model and `K_f e_j = B⁺ B_f e_j` (4-24),
    ///   zero when `B_f e_j = 0`. This needs `B` of full column rank, the same `B` and
    ///   `B_f e_j` in every rule (a rule-dependent `K_f` would have to be blended per sample)
    ///   and the matching condition (4-23), checked as
    ///   `‖B K_f e_j − B_f e_j‖ ≤ 1e-9 ‖B_f e_j‖` so that (4-25) holds.
    ///
    /// # Errors
    /// [`CompensationError::NotCompensable`] when (4-24) cannot be used for a channel,
    /// [`CompensationError::Index`] for an input index beyond `m`, otherwise as
    /// [`Compensator::new`].
    pub fn from_model(
        model: &Model,
        config: CompensationConfig,
    ) -> Result<Self, CompensationError> {
        let m = model.m();
        let l_f = model.l_f();
        let d_f = model.d_f.clone();
        let mut k_f = DMatrix::zeros(m, l_f);
        let mut targets = Vec::with_capacity(l_f);
        let mut b_pinv: Option<DMatrix<f64>> = None;
        for channel in 0..l_f {
            let kind = model.faults.get(channel).map(|fault| fault.kind);
            let target = match kind {
                Some(FaultKind::Actuator { input: Some(input) }) => {
                    set_unit(&mut k_f, input, channel, "input")?;
                    ChannelTarget::Actuator { input }
                }
                Some(FaultKind::Sensor { output }) => ChannelTarget::Sensor { output },
                Some(FaultKind::Actuator { input: None } | FaultKind::Given) | None => {
                    let column = matched_column(model, channel, &mut b_pinv)?;
                    k_f.set_column(channel, &column);
                    infer_target(&k_f, &d_f, channel)
                }
            };
            targets.push(target);
        }
        Self::build(k_f, d_f, targets, config)
    }

    fn build(
        k_f: DMatrix<f64>,
        d_f: DMatrix<f64>,
        targets: Vec<ChannelTarget>,
        config: CompensationConfig,
    ) -> Result<Self, CompensationError> {
        let l_f = k_f.ncols();
        if config.channels.len() != l_f {
            return Err(CompensationError::ChannelCount {
                expected: l_f,
                got: config.channels.len(),
            });
        }
        if k_f.iter().any(|v| !v.is_finite()) {
            return Err(CompensationError::NonFinite { what: "K_f" });
        }
        if d_f.iter().any(|v| !v.is_finite()) {
            return Err(CompensationError::NonFinite { what: "D_f" });
        }
        for (channel, limits) in config.channels.iter().enumerate() {
            check_limit(channel, "max_correction", limits.max_correction, false)?;
            check_limit(channel, "max_rate_per_s", limits.max_rate_per_s, true)?;
            check_limit(channel, "plausible_max", limits.plausible_max, false)?;
        }
        let (m, p) = (k_f.nrows(), d_f.nrows());
        Ok(Self {
            k_f,
            d_f,
            targets,
            limits: config.channels,
            reengage_samples: config.reengage_samples,
            stale_hold_samples: config.stale_hold_samples,
            active: false,
            healthy_streak: 0,
            stale_run: 0,
            episode: HealthFlags::HEALTHY,
            applied: vec![0.0; l_f],
            limiting: vec![Limiting::default(); l_f],
            engaged: vec![true; l_f],
            known: vec![None; l_f],
            u_c: vec![0.0; m],
            y_c: vec![0.0; p],
        })
    }

    /// Number of commands `m`.
    pub fn m(&self) -> usize {
        self.k_f.nrows()
    }

    /// Number of measurements `p`.
    pub fn p(&self) -> usize {
        self.d_f.nrows()
    }

    /// Number of fault channels `l_f`.
    pub fn l_f(&self) -> usize {
        self.k_f.ncols()
    }

    /// `K_f` (`m×l_f`) of (4-24).
    pub fn k_f(&self) -> &DMatrix<f64> {
        &self.k_f
    }

    /// `D_f` (`p×l_f`) of (4-22).
    pub fn d_f(&self) -> &DMatrix<f64> {
        &self.d_f
    }

    /// What each fault channel corrects.
    pub fn targets(&self) -> &[ChannelTarget] {
        &self.targets
    }

    /// The limits of each fault channel.
    pub fn limits(&self) -> &[ChannelLimits] {
        &self.limits
    }

    /// Whether channel `channel`'s correction follows its estimate (`true`, the default) or
    /// goes to zero under the rate limit (`false`); plausibility is checked either way. An
    /// unknown channel is ignored.
    pub fn set_engaged(&mut self, channel: usize, engaged: bool) {
        if let Some(e) = self.engaged.get_mut(channel) {
            *e = engaged;
        }
    }

    /// A size of channel `channel`'s fault known better than its estimate `f̂` (e.g. the
    /// diagnosis bank's fitted converter offset, a mean over the whole episode instead of a
    /// 1 s filter): while engaged the correction follows it instead of `f̂`. `None`: follow
    /// `f̂`. Plausibility is still checked on `f̂`. An unknown channel, or a non-finite size, is
    /// ignored.
    pub fn set_known_fault(&mut self, channel: usize, size: Option<f64>) {
        if let Some(k) = self.known.get_mut(channel) {
            *k = size.filter(|v| v.is_finite());
        }
    }

    /// Back to the start-up state: pass-through, zero correction, hold-off from the beginning.
    pub fn reset(&mut self) {
        self.active = false;
        self.healthy_streak = 0;
        self.stale_run = 0;
        self.episode = HealthFlags::HEALTHY;
        self.applied.fill(0.0);
        self.limiting.fill(Limiting::default());
    }

    /// One sample: the controller's command `u` (`m`), the measurement `y` (`p`), the fault
    /// estimate `f̂` (`l_f`, (4-21)), the health summary from the observer and tick assembly,
    /// and the time since the previous step `dt_s` in s. Returns `u_c` (4-26), `y_c` (4-22)
    /// and the state of the fail-safe; see the module documentation.
    ///
    /// Allocates nothing and never panics: wrong lengths, NaN or infinite values and a bad
    /// `dt_s` are reported as [`HealthIssue`]s and lead to pass-through.
    pub fn step(
        &mut self,
        u: &[f64],
        y: &[f64],
        f_hat: &[f64],
        health: HealthFlags,
        dt_s: f64,
    ) -> CompensationStep<'_> {
        let mut reasons = health;
        if u.len() != self.u_c.len()
            || y.len() != self.y_c.len()
            || f_hat.len() != self.applied.len()
        {
            reasons.insert(HealthIssue::Shape);
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            reasons.insert(HealthIssue::TimeStep);
        }
        let finite = |values: &[f64]| values.iter().all(|v| v.is_finite());
        if !(finite(u) && finite(y) && finite(f_hat)) {
            reasons.insert(HealthIssue::NonFinite);
        }
        if self
            .limits
            .iter()
            .zip(f_hat)
            .any(|(limits, f)| f.abs() > limits.plausible_max)
        {
            reasons.insert(HealthIssue::EstimateImplausible);
        }
        pass_through(&mut self.u_c, u);
        pass_through(&mut self.y_c, y);

        let stale_only = reasons == HealthFlags::from_issue(HealthIssue::InputStale);
        let holdable = stale_only && self.stale_run < self.stale_hold_samples;
        let riding_through = holdable && self.active;
        if reasons.is_healthy() {
            self.stale_run = 0;
            self.healthy_streak = self.healthy_streak.saturating_add(1);
            if !self.active && self.healthy_streak > self.reengage_samples {
                self.active = true;
                self.episode = HealthFlags::HEALTHY;
            }
        } else if holdable {
            // Active: the correction stays as it is, the stale sample cannot confirm a change.
            // In the hold-off: the sample neither counts towards it nor restarts it.
            self.stale_run += 1;
            self.limiting.fill(Limiting::default());
        } else {
            self.disengage(reasons);
        }

        if self.active {
            if !riding_through {
                self.limit_towards(f_hat, dt_s);
            }
            subtract_product(&mut self.u_c, &self.k_f, &self.applied);
            subtract_product(&mut self.y_c, &self.d_f, &self.applied);
            if !(finite(&self.u_c) && finite(&self.y_c)) {
                // Overflow of a finite correction (only possible without a magnitude clamp).
                reasons.insert(HealthIssue::NonFinite);
                self.disengage(reasons);
                pass_through(&mut self.u_c, u);
                pass_through(&mut self.y_c, y);
            }
        }

        let holdoff_remaining = if self.active {
            0
        } else {
            self.reengage_samples.saturating_sub(self.healthy_streak)
        };
        CompensationStep {
            u_c: &self.u_c,
            y_c: &self.y_c,
            active: self.active,
            riding_through: riding_through && self.active,
            reasons,
            episode: self.episode,
            holdoff_remaining,
            applied: &self.applied,
            limiting: &self.limiting,
        }
    }

    /// Stops correcting: pass-through from this sample on, correction back to zero.
    fn disengage(&mut self, reasons: HealthFlags) {
        self.active = false;
        self.healthy_streak = 0;
        self.stale_run = 0;
        self.episode = self.episode.union(reasons);
        self.applied.fill(0.0);
        self.limiting.fill(Limiting::default());
    }

    /// Moves each applied correction towards the clamped estimate (zero for a channel not
    /// engaged) under the rate limit.
    fn limit_towards(&mut self, f_hat: &[f64], dt_s: f64) {
        for (((((applied, limiting), limits), &f), &engaged), &known) in self
            .applied
            .iter_mut()
            .zip(self.limiting.iter_mut())
            .zip(&self.limits)
            .zip(f_hat)
            .zip(&self.engaged)
            .zip(&self.known)
        {
            let f = if engaged { known.unwrap_or(f) } else { 0.0 };
            let target = f.clamp(-limits.max_correction, limits.max_correction);
            let max_change = limits.max_rate_per_s * dt_s;
            let change = target - *applied;
            limiting.magnitude = f.abs() > limits.max_correction;
            limiting.rate = change.abs() > max_change;
            *applied = if limiting.rate {
                *applied + max_change.copysign(change)
            } else {
                target
            };
        }
    }
}

/// The target a pair of columns describes (for reporting).
fn infer_target(k_f: &DMatrix<f64>, d_f: &DMatrix<f64>, j: usize) -> ChannelTarget {
    let column = |matrix: &DMatrix<f64>| -> Vec<f64> {
        matrix
            .column_iter()
            .nth(j)
            .map(|c| c.iter().copied().collect())
            .unwrap_or_default()
    };
    let (k, d) = (column(k_f), column(d_f));
    let zero = |values: &[f64]| values.iter().all(|&v| v == 0.0);
    let unit_index = |values: &[f64]| {
        let ones: Vec<usize> = (0..values.len())
            .filter(|&i| values.get(i) == Some(&1.0))
            .collect();
        match ones.as_slice() {
            [i] if values.iter().filter(|&&v| v != 0.0).count() == 1 => Some(*i),
            _ => None,
        }
    };
    match (unit_index(&k), unit_index(&d)) {
        (Some(input), _) if zero(&d) => ChannelTarget::Actuator { input },
        (_, Some(output)) if zero(&k) => ChannelTarget::Sensor { output },
        _ => ChannelTarget::Matrix,
    }
}

/// Sets entry `(index, channel)` of `matrix` to 1, or reports the index out of range.
fn set_unit(
    matrix: &mut DMatrix<f64>,
    index: usize,
    channel: usize,
    what: &'static str,
) -> Result<(), CompensationError> {
    let count = matrix.nrows();
    let Some(entry) = matrix.get_mut((index, channel)) else {
        return Err(CompensationError::Index {
            channel,
            what,
            index,
            count,
        });
    };
    *entry = 1.0;
    Ok(())
}

/// `K_f e_j = B⁺ B_f e_j` of (4-24) for a channel without an input index, with the checks listed
/// on [`Compensator::from_model`]. `b_pinv` caches `B⁺` across channels.
fn matched_column(
    model: &Model,
    channel: usize,
    b_pinv: &mut Option<DMatrix<f64>>,
) -> Result<DVector<f64>, CompensationError> {
    let not_compensable = |reason: String| CompensationError::NotCompensable { channel, reason };
    let Some(first) = model.rules.first() else {
        return Err(not_compensable("the model has no local model".to_owned()));
    };
    if channel >= first.b_f.ncols() {
        return Err(not_compensable(format!(
            "B_f has {} columns",
            first.b_f.ncols()
        )));
    }
    let b_f = first.b_f.column(channel).into_owned();
    if b_f.iter().all(|&v| v == 0.0) {
        return Ok(DVector::zeros(first.b.ncols()));
    }
    let same_everywhere = model.rules.iter().all(|rule| {
        rule.b == first.b && channel < rule.b_f.ncols() && rule.b_f.column(channel) == b_f.column(0)
    });
    if !same_everywhere {
        return Err(not_compensable(
            "B or this column of B_f differs between rules, so K_f = B_h⁺B_fh depends on the \
             T-S weights"
                .to_owned(),
        ));
    }
    if b_pinv.is_none() {
        let pinv = linalg::full_column_pinv(&first.b, linalg::DEFAULT_RANK_TOLERANCE, "B")
            .map_err(|error| not_compensable(error.to_string()))?;
        *b_pinv = Some(pinv);
    }
    let Some(pinv) = b_pinv.as_ref() else {
        return Err(not_compensable("B⁺ unavailable".to_owned()));
    };
    let k = pinv * &b_f;
    let mismatch = (&first.b * &k - &b_f).norm();
    let matched = mismatch.is_finite() && mismatch <= MATCHING_TOLERANCE * b_f.norm();
    if !matched {
        return Err(not_compensable(format!(
            "the matching condition (4-23) rank[B B_f] = rank B fails: ‖B K_f − B_f‖ = \
             {mismatch:e} for ‖B_f‖ = {:e}",
            b_f.norm()
        )));
    }
    Ok(k)
}

/// Checks one limit: not NaN, `≥ 0`, and `> 0` when `positive`.
fn check_limit(
    channel: usize,
    what: &'static str,
    value: f64,
    positive: bool,
) -> Result<(), CompensationError> {
    let ok = if positive { value > 0.0 } else { value >= 0.0 };
    if ok {
        Ok(())
    } else {
        Err(CompensationError::Limit {
            channel,
            what,
            expected: if positive {
                "> 0 (or ∞)"
            } else {
                "≥ 0 (or ∞)"
            },
            value,
        })
    }
}

/// Copies `input` into `out`; entries missing from `input` become NaN (never an invented value).
fn pass_through(out: &mut [f64], input: &[f64]) {
    for (i, o) in out.iter_mut().enumerate() {
        *o = input.get(i).copied().unwrap_or(f64::NAN);
    }
}

/// `out −= matrix · x`, skipping zero entries of `x` so that an untouched signal stays bit-exact.
fn subtract_product(out: &mut [f64], matrix: &DMatrix<f64>, x: &[f64]) {
    for (column, &xj) in matrix.column_iter().zip(x) {
        if xj == 0.0 {
            continue;
        }
        for (o, &a) in out.iter_mut().zip(column.iter()) {
            if a != 0.0 {
                *o -= a * xj;
            }
        }
    }
}
