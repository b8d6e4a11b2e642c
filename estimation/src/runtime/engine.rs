//! The estimation engine: observer, compensation and alarms for one sample, with the health
//! bookkeeping between them (thesis chapter 4 applied as in section 7.3).
//!
//! Order within sample `k`:
//!
//! 1. **Compensation** from the latest accepted fault estimate `f̂_{k−1}`: `u_c,k`, `y_c,k`
//!    ([`super::compensation`]), with the health of this sample (stale inputs reported by the
//!    caller, non-finite values, the observer's state after sample `k − 1`). Using `f̂_{k−1}`
//!    keeps the loop causal (the observer's update needs the command actually applied) at the
//!    price of one sample (10 ms) of delay, far below the fault dynamics.
//! 2. **Observer** ([`super::observer`]) with the command the plant actually receives: `u_c,k`
//!    when the compensated command is applied ([`AppliedCommand::Compensated`], the daemon in
//!    the loop), the controller's `u_k` otherwise ([`AppliedCommand::Raw`], e.g. the offline
//!    analysis of a recording, whose plant never saw our commands). Its failures and a residual
//!    above its bound become health issues of the next sample.
//! 3. **Alarms** ([`super::alarm`]) on `f̂_k`. With
//!    [`Engagement::WhileDiagnosed`](super::compensation::Engagement) a channel's correction is
//!    engaged from the next sample on while its alarm is raised or the caller's diagnosis
//!    ([`Engine::set_diagnosed`]) holds its fault present, and ramps back to zero otherwise.
//!
//! [`Engine::step`] allocates nothing and cannot panic.

use crate::gains_file::GainsFile;
use crate::model::Model;

use super::alarm::{AlarmBank, AlarmBankError, AlarmConfig, AlarmState};
use super::compensation::{
    CompensationConfig, CompensationError, Compensator, Engagement, HealthFlags, HealthIssue,
    Limiting,
};
use super::observer::{ObserverError, RuntimeObserver, StepError};

/// How complete a sample's inputs are, as the tick assembly saw them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickInputs {
    /// Every input of the sample came in time.
    Fresh,
    /// Some input came late or not at all; the others are this sample's
    /// ([`HealthIssue::InputStale`], ridden through for a bounded run: see
    /// [`super::compensation`]).
    Stale,
    /// No input frame at all for the input timeout ([`HealthIssue::InputSilent`]: pass-through
    /// at once).
    Silent,
}

/// Which command the plant receives, and therefore which one the observer must be fed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AppliedCommand {
    /// The engine's compensated command `u_c` (the daemon in the loop).
    Compensated,
    /// The controller's own command `u` (a recording replayed offline).
    Raw,
}

/// Configuration of an [`Engine`].
#[derive(Debug, Clone, PartialEq)]
pub struct EngineConfig {
    /// Limits and re-engagement of the compensation.
    pub compensation: CompensationConfig,
    /// One alarm configuration per fault channel.
    pub alarms: Vec<AlarmConfig>,
    /// Largest plausible `|r_j|` of each output residual `r = y − C̄x̂` [unit of output `j`];
    /// a larger residual stops the compensation (the model no longer explains the data).
    /// Empty: no check.
    pub residual_bound: Vec<f64>,
    /// Which command the plant receives.
    pub applied: AppliedCommand,
    /// Time constant `τ` [s] of the low-pass on `f̂` (see the module documentation); `None`:
    /// the raw estimate.
    pub fault_filter_s: Option<f64>,
    /// Samples after start-up during which the alarms are not evaluated (the observer starts
    /// from `z = 0` and needs a few of its time constants to converge).
    pub alarm_startup_samples: u64,
}

/// Why an [`Engine`] cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The observer cannot be built from the model and gains.
    #[error(transparent)]
    Observer(#[from] ObserverError),
    /// The compensation does not fit the model.
    #[error(transparent)]
    Compensation(#[from] CompensationError),
    /// An alarm configuration is invalid.
    #[error(transparent)]
    Alarm(#[from] AlarmBankError),
    /// The fault filter's time constant is not finite and positive.
    #[error("the fault filter's time constant must be finite and > 0 s, got {0}")]
    FaultFilter(f64),
    /// The configuration does not fit the model's sizes.
    #[error("{what}: {got} entries, the model has {expected}")]
    Size {
        /// Which list.
        what: &'static str,
        /// Entries given.
        got: usize,
        /// Entries expected.
        expected: usize,
    },
}

/// The engine's result for one sample (buffers owned by the engine, overwritten each step).
///
/// [`Clone::clone_from`] copies a step into another one in place, reusing the destination's
/// vectors (no allocation once their lengths match): how the daemon keeps its last report. It
/// names every field (a new field that it does not copy does not compile).
#[derive(Debug, PartialEq)]
pub struct EngineStep {
    /// Sample index `k` (counts every call, accepted or not).
    pub sample: u64,
    /// Whether the observer accepted this sample (if not, `fault`, `x_hat` and
    /// `output_residual` are those of the last accepted sample).
    pub observer_ok: bool,
    /// The observer's refusal of this sample, if any.
    pub observer_error: Option<StepError>,
    /// `x̂` (`n̄`), the last accepted estimate.
    pub x_hat: Vec<f64>,
    /// `f̂` (`l_f`), the last accepted fault estimate, low-pass filtered when configured:
    /// what the compensation and the alarms use.
    pub fault: Vec<f64>,
    /// The observer's raw `f̂` (`l_f`) of the last accepted sample.
    pub fault_raw: Vec<f64>,
    /// Output residual `y − C̄x̂` (`p`), of the last accepted sample.
    pub output_residual: Vec<f64>,
    /// Compensated command sent on (`m`): `u_c`, or `u` in pass-through.
    pub u_c: Vec<f64>,
    /// Corrected measurement (`p`): `y_c`, or `y` in pass-through.
    pub y_c: Vec<f64>,
    /// Whether the compensation is applied on this sample.
    pub compensating: bool,
    /// Whether this sample is stale and the last correction is held through it (then
    /// `compensating` is `true`; see [`super::compensation`]).
    pub riding_through: bool,
    /// Why not, if it is not (empty while re-engaging after an issue).
    pub pass_through: HealthFlags,
    /// Everything that went wrong since the compensation last stopped.
    pub episode: HealthFlags,
    /// Healthy samples still to pass through before the compensation re-engages.
    pub holdoff_remaining: u32,
    /// Per fault channel, the correction applied (`c_j`).
    pub applied: Vec<f64>,
    /// Per fault channel, whether a limit shaped it.
    pub limiting: Vec<Limiting>,
    /// Per fault channel, the alarm state.
    pub alarms: Vec<AlarmState>,
}

impl Clone for EngineStep {
    fn clone(&self) -> Self {
        let mut out = Self {
            sample: 0,
            observer_ok: false,
            observer_error: None,
            x_hat: Vec::new(),
            fault: Vec::new(),
            fault_raw: Vec::new(),
            output_residual: Vec::new(),
            u_c: Vec::new(),
            y_c: Vec::new(),
            compensating: false,
            riding_through: false,
            pass_through: HealthFlags::default(),
            episode: HealthFlags::default(),
            holdoff_remaining: 0,
            applied: Vec::new(),
            limiting: Vec::new(),
            alarms: Vec::new(),
        };
        out.clone_from(self);
        out
    }

    /// Copies `source` field by field; the `Vec`s keep their allocation (`Vec::clone_from`).
    fn clone_from(&mut self, source: &Self) {
        // Destructured without `..`: a field added to the struct must be added here.
        let Self {
            sample,
            observer_ok,
            observer_error,
            x_hat,
            fault,
            fault_raw,
            output_residual,
            u_c,
            y_c,
            compensating,
            riding_through,
            pass_through,
            episode,
            holdoff_remaining,
            applied,
            limiting,
            alarms,
        } = self;
        *sample = source.sample;
        *observer_ok = source.observer_ok;
        observer_error.clone_from(&source.observer_error);
        x_hat.clone_from(&source.x_hat);
        fault.clone_from(&source.fault);
        fault_raw.clone_from(&source.fault_raw);
        output_residual.clone_from(&source.output_residual);
        u_c.clone_from(&source.u_c);
        y_c.clone_from(&source.y_c);
        *compensating = source.compensating;
        *riding_through = source.riding_through;
        *pass_through = source.pass_through;
        *episode = source.episode;
        *holdoff_remaining = source.holdoff_remaining;
        applied.clone_from(&source.applied);
        limiting.clone_from(&source.limiting);
        alarms.clone_from(&source.alarms);
    }
}

/// Observer + compensation + alarms; see the module documentation.
pub struct Engine {
    observer: RuntimeObserver,
    compensator: Compensator,
    alarms: AlarmBank,
    residual_bound: Vec<f64>,
    applied: AppliedCommand,
    /// Health carried from the observer's last step into the next compensation.
    carried: HealthFlags,
    /// `f̂` of the last accepted sample (filtered when configured).
    last_fault: Vec<f64>,
    /// `a = e^{−Ts/τ}` of the fault filter, `None` without one.
    filter_pole: Option<f64>,
    alarm_startup_samples: u64,
    engagement: Engagement,
    /// Per fault channel, whether the caller's diagnosis holds its fault present
    /// ([`Engine::set_diagnosed`]).
    diagnosed: Vec<bool>,
    /// Whether the filter has been initialised with a first estimate.
    filter_started: bool,
    next_sample: u64,
    out: EngineStep,
}

impl Engine {
    /// Builds the engine for `model` with its `gains` (see [`RuntimeObserver::new`]), the
    /// compensation from the model's fault list ([`Compensator::from_model`]) and `config`.
    ///
    /// # Errors
    /// [`EngineError`].
    pub fn new(
        model: &Model,
        gains: &GainsFile,
        config: EngineConfig,
    ) -> Result<Self, EngineError> {
        let observer = RuntimeObserver::new(model, gains)?;
        let engagement = config.compensation.engagement;
        let mut compensator = Compensator::from_model(model, config.compensation)?;
        if engagement == Engagement::WhileDiagnosed {
            for j in 0..compensator.l_f() {
                compensator.set_engaged(j, false);
            }
        }
        let l_f = observer.l_f();
        if config.alarms.len() != l_f {
            return Err(EngineError::Size {
                what: "alarm configurations",
                got: config.alarms.len(),
                expected: l_f,
            });
        }
        if !config.residual_bound.is_empty() && config.residual_bound.len() != observer.p() {
            return Err(EngineError::Size {
                what: "residual bounds",
                got: config.residual_bound.len(),
                expected: observer.p(),
            });
        }
        let filter_pole = match config.fault_filter_s {
            Some(tau) if tau.is_finite() && tau > 0.0 => Some((-observer.ts_s() / tau).exp()),
            Some(tau) => return Err(EngineError::FaultFilter(tau)),
            None => None,
        };
        let alarms = AlarmBank::new(config.alarms)?;
        let (n_bar, m, p) = (observer.n_bar(), observer.m(), observer.p());
        let out = EngineStep {
            sample: 0,
            observer_ok: false,
            observer_error: None,
            x_hat: vec![0.0; n_bar],
            fault: vec![0.0; l_f],
            fault_raw: vec![0.0; l_f],
            output_residual: vec![0.0; p],
            u_c: vec![0.0; m],
            y_c: vec![0.0; p],
            compensating: false,
            riding_through: false,
            pass_through: HealthFlags::HEALTHY,
            episode: HealthFlags::HEALTHY,
            holdoff_remaining: 0,
            applied: vec![0.0; l_f],
            limiting: vec![Limiting::default(); l_f],
            alarms: alarms.states().to_vec(),
        };
        Ok(Self {
            observer,
            compensator,
            alarms,
            residual_bound: config.residual_bound,
            applied: config.applied,
            carried: HealthFlags::HEALTHY,
            last_fault: vec![0.0; l_f],
            filter_pole,
            alarm_startup_samples: config.alarm_startup_samples,
            engagement,
            diagnosed: vec![false; l_f],
            filter_started: false,
            next_sample: 0,
            out,
        })
    }

    /// The observer (sizes, names, sample time).
    #[must_use]
    pub fn observer(&self) -> &RuntimeObserver {
        &self.observer
    }

    /// With [`Engagement::WhileDiagnosed`]: whether an outside diagnosis (the daemon's bank)
    /// holds fault channel `channel`'s fault present, which engages its correction from the
    /// next sample on as its raised alarm does. An unknown channel is ignored.
    pub fn set_diagnosed(&mut self, channel: usize, diagnosed: bool) {
        if let Some(d) = self.diagnosed.get_mut(channel) {
            *d = diagnosed;
        }
        self.update_engagement();
    }

    /// The size of channel `channel`'s fault as an outside diagnosis knows it, better than the
    /// observer's `f̂` (the bank's fitted converter offset): the correction follows it instead
    /// while engaged ([`Compensator::set_known_fault`]). `None`: follow `f̂`.
    pub fn set_known_fault(&mut self, channel: usize, size: Option<f64>) {
        self.compensator.set_known_fault(channel, size);
    }

    /// Engages each channel's correction per [`Engagement`].
    fn update_engagement(&mut self) {
        if self.engagement == Engagement::WhileDiagnosed {
            for (j, (alarm, &diagnosed)) in
                self.alarms.states().iter().zip(&self.diagnosed).enumerate()
            {
                self.compensator.set_engaged(j, alarm.active || diagnosed);
            }
        }
    }

    /// Acknowledges the latched alarm of fault channel `channel`.
    pub fn acknowledge(&mut self, channel: usize) -> super::alarm::Acknowledge {
        self.alarms.acknowledge(channel)
    }

    /// One sample: the controller's command `u` (`m`), the measurement `y` (`p`), the premise
    /// values (the model's order), how complete the sample's inputs are, and the time since the
    /// previous sample `dt_s` [s]. See the module documentation for the order of the stages.
    pub fn step(
        &mut self,
        u: &[f64],
        y: &[f64],
        premises: &[f64],
        inputs: TickInputs,
        dt_s: f64,
    ) -> &EngineStep {
        let mut health = self.carried;
        match inputs {
            TickInputs::Fresh => {}
            TickInputs::Stale => health.insert(HealthIssue::InputStale),
            TickInputs::Silent => health.insert(HealthIssue::InputSilent),
        }
        // 1. Compensation from f̂_{k−1}.
        let c = self.compensator.step(u, y, &self.last_fault, health, dt_s);
        copy(&mut self.out.u_c, c.u_c);
        copy(&mut self.out.y_c, c.y_c);
        self.out.compensating = c.active;
        self.out.riding_through = c.riding_through;
        // The issues that made it pass through (none while riding through a stale sample).
        self.out.pass_through = if c.active {
            HealthFlags::HEALTHY
        } else {
            c.reasons
        };
        self.out.episode = c.episode;
        self.out.holdoff_remaining = c.holdoff_remaining;
        copy(&mut self.out.applied, c.applied);
        for (dst, src) in self.out.limiting.iter_mut().zip(c.limiting) {
            *dst = *src;
        }

        // 2. Observer with the command the plant receives.
        let fed: &[f64] = match self.applied {
            AppliedCommand::Compensated => &self.out.u_c,
            AppliedCommand::Raw => u,
        };
        self.carried = HealthFlags::HEALTHY;
        match self.observer.step(fed, y, premises) {
            Ok(estimate) => {
                self.out.observer_ok = true;
                self.out.observer_error = None;
                copy(&mut self.out.x_hat, estimate.x_hat.as_slice());
                copy(&mut self.out.fault_raw, estimate.fault.as_slice());
                copy(
                    &mut self.out.output_residual,
                    estimate.output_residual.as_slice(),
                );
                match self.filter_pole {
                    Some(a) if self.filter_started => {
                        for (f, raw) in self.last_fault.iter_mut().zip(estimate.fault.iter()) {
                            *f = a * *f + (1.0 - a) * raw;
                        }
                    }
                    _ => {
                        copy(&mut self.last_fault, estimate.fault.as_slice());
                        self.filter_started = true;
                    }
                }
                copy(&mut self.out.fault, &self.last_fault);
                let over = self
                    .residual_bound
                    .iter()
                    .zip(estimate.output_residual.iter())
                    .any(|(bound, r)| r.abs() > *bound);
                if over {
                    self.carried.insert(HealthIssue::ResidualExceeded);
                }
            }
            Err(e) => {
                self.carried.insert(match e {
                    StepError::NonFinite { .. } => HealthIssue::NonFinite,
                    _ => HealthIssue::ObserverFailed,
                });
                self.out.observer_ok = false;
                self.out.observer_error = Some(e);
            }
        }

        // 3. Alarms on the last accepted f̂ (after the start-up).
        if self.next_sample >= self.alarm_startup_samples {
            let states = self.alarms.update(&self.last_fault);
            for (dst, src) in self.out.alarms.iter_mut().zip(states) {
                *dst = *src;
            }
            self.update_engagement();
        }
        self.out.sample = self.next_sample;
        self.next_sample = self.next_sample.wrapping_add(1);
        &self.out
    }
}

/// Copies as much of `src` into `dst` as fits (both are sized at construction).
fn copy(dst: &mut [f64], src: &[f64]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s;
    }
}
