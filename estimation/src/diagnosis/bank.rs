//! The diagnosis bank: residual generators → detectors → isolation, once per sample.

use super::SENSOR_COUNT;
use super::actuator::{ActuatorFit, ActuatorGrid, ActuatorVerdict};
use super::detect::{FrozenReading, LLR_THRESHOLD, MeanShift, SLOW_SHIFT_SIGMAS, VarianceIncrease};
use super::estimate::{ErrorFit, FaultClass, FaultEstimate};
use super::isolate::{
    COMPONENT_COUNT, CONVERTER, Components, DRIVE_TRAIN, Diagnosis, POWER_SENSOR, SENSOR_COMPONENT,
    SUPPORT, Silence, TORQUE_SENSOR, WIND_SENSOR, diagnose, generator_speed, pitch_actuator,
    pitch_sensor, rotor_speed,
};
use super::plant::{PlantConstants, PlantSample};
use super::residuals::{
    CONVERTER_MODEL, DRIVE_TRAIN_BALANCE, RESIDUAL_COUNT, ResidualBank, pitch_base,
};
use super::substitute::{CorrectedSensors, SensorSource};

/// Number of variance tests: the three model residuals of each blade.
const VARIANCE_TESTS: usize = 9;
/// Number of detectors: a fast mean test per residual, the variance tests, a frozen-reading
/// test per sensor, a slow mean test per residual (in that order of the detector bits).
pub const DETECTOR_COUNT: usize = 2 * RESIDUAL_COUNT + VARIANCE_TESTS + SENSOR_COUNT;
/// First detector bit of the slow mean tests.
const SLOW_TESTS: usize = RESIDUAL_COUNT + VARIANCE_TESTS + SENSOR_COUNT;

/// How long a pitch actuator's dynamics fit goes on after its alarm was last seen [s]
/// (three forgetting times of `super::actuator`: the alarm of a fault that shows only while
/// the blade moves comes and goes).
pub const ACTUATOR_FIT_HOLD_S: f64 = 30.0;

/// A set of detectors, one bit each.
pub type Detectors = u128;

/// The drive train is named for a balance shift that reads as an efficiency between this
/// fraction of the nominal and the nominal; any other shift (a larger drop, or a rise, which a
/// drive train cannot produce) names the anemometer (DIAGNOSIS.md, "Drive train").
pub const MIN_EFFICIENCY_RATIO: f64 = 0.8;

/// The detector bit of the drive-train balance's test (its fast mean test; the slow one is not
/// run on it).
const BALANCE_TEST: Detectors = 1 << DRIVE_TRAIN_BALANCE;

/// Per-sample false-alarm probability the frozen-reading tests are sized for (13 sensors over
/// 8.8·10⁶ samples: 10⁻⁴ expected false alarms).
pub const FROZEN_FALSE_ALARM_PER_SAMPLE: f64 = 1.0e-12;
/// Shortest run of equal readings the frozen-reading test accepts.
pub const FROZEN_MIN_SAMPLES: u32 = 3;
/// A sensor whose fault-free noise is below this many bus resolutions gets no frozen-reading
/// test (its healthy readings repeat).
pub const FROZEN_MIN_NOISE_QUANTA: f64 = 10.0;

/// A quiet residual less sensitive to a component than this fraction of the most sensitive
/// residual that fired for it does not count against it (it may simply not have reacted yet).
pub const MIN_SILENCE_RATIO: f64 = 0.5;
/// Cap of one quiet residual's weight against a component.
pub const MAX_SILENCE_WEIGHT: f64 = 10.0;

/// Configuration of the bank: the plant, the calibrated noise of each residual and sensor,
/// the bus resolution of each sensor and the clearing time.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosisConfig {
    /// Plant constants of the residual generators.
    pub constants: PlantConstants,
    /// Fault-free standard deviation of each residual after its operating-point scale [unit of
    /// the residual], by [`super::RESIDUAL_NAMES`].
    pub residual_sigma: [f64; RESIDUAL_COUNT],
    /// Fault-free noise of each sensor [sensor unit], by [`super::SENSOR_NAMES`].
    pub sensor_sigma: [f64; SENSOR_COUNT],
    /// Resolution of each sensor on the bus [sensor unit] (the DBC factor).
    pub sensor_quantum: [f64; SENSOR_COUNT],
    /// Time from start-up during which no detector runs (the observers settle) [s].
    pub warm_up_s: f64,
    /// Time without any active detector after which an episode ends and its alarms clear [s].
    pub clear_after_s: f64,
}

/// Error in a [`DiagnosisConfig`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiagnosisConfigError {
    /// A plant constant is out of range (`PlantConstants::expectation`).
    #[error("plant constant `{0}` is out of range (finite; > 0, frictions ≥ 0)")]
    Constant(&'static str),
    /// A residual's σ is not finite and positive.
    #[error("noise of residual `{name}` must be finite and positive, found {value}")]
    ResidualSigma {
        /// Residual name.
        name: &'static str,
        /// The value found.
        value: f64,
    },
    /// A sensor's σ or resolution is negative or not finite.
    #[error("noise and resolution of sensor `{name}` must be finite and ≥ 0")]
    Sensor {
        /// Sensor name.
        name: &'static str,
    },
    /// A time is negative or not finite.
    #[error("`{0}` must be finite and ≥ 0")]
    Time(&'static str),
}

impl DiagnosisConfig {
    /// Checks every value.
    ///
    /// # Errors
    ///
    /// The first value out of range.
    pub fn validate(&self) -> Result<(), DiagnosisConfigError> {
        if let Some(name) = self.constants.problem() {
            return Err(DiagnosisConfigError::Constant(name));
        }
        for (name, &value) in super::RESIDUAL_NAMES.iter().zip(&self.residual_sigma) {
            if !(value.is_finite() && value > 0.0) {
                return Err(DiagnosisConfigError::ResidualSigma { name, value });
            }
        }
        for ((name, sigma), quantum) in super::SENSOR_NAMES
            .iter()
            .zip(&self.sensor_sigma)
            .zip(&self.sensor_quantum)
        {
            if !(sigma.is_finite() && *sigma >= 0.0 && quantum.is_finite() && *quantum >= 0.0) {
                return Err(DiagnosisConfigError::Sensor { name });
            }
        }
        for (value, name) in [
            (self.warm_up_s, "warm_up_s"),
            (self.clear_after_s, "clear_after_s"),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(DiagnosisConfigError::Time(name));
            }
        }
        Ok(())
    }

    /// Length of the frozen-reading test of each sensor: the shortest run (at least
    /// [`FROZEN_MIN_SAMPLES`]) whose false-alarm probability per sample is at most
    /// [`FROZEN_FALSE_ALARM_PER_SAMPLE`]; 0 (off) when the sensor's noise is below
    /// [`FROZEN_MIN_NOISE_QUANTA`] resolutions.
    #[must_use]
    pub fn frozen_samples(&self) -> [u32; SENSOR_COUNT] {
        core::array::from_fn(|s| {
            let (sigma, quantum) = (self.sensor_sigma[s], self.sensor_quantum[s]);
            if sigma.is_nan() || sigma <= 0.0 || sigma < FROZEN_MIN_NOISE_QUANTA * quantum {
                return 0;
            }
            (FROZEN_MIN_SAMPLES..=64)
                .find(|&n| {
                    FrozenReading::false_alarm_probability(sigma, quantum, n)
                        <= FROZEN_FALSE_ALARM_PER_SAMPLE
                })
                .unwrap_or(0)
        })
    }
}

/// What the bank concluded at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiagnosisStep {
    /// Components isolated as faulty (bits by [`super::COMPONENT_NAMES`]).
    pub faulty: Components,
    /// Components still in question when the evidence does not yet single them out.
    pub ambiguous: Components,
    /// The evidence of the episode cannot be explained by up to three faults.
    pub unexplained: bool,
    /// Detectors active at this sample (bits by detector index).
    pub active_detectors: Detectors,
    /// Detectors that fired since the episode began.
    pub episode_detectors: Detectors,
    /// Whether the detectors ran (after the warm-up, on a finite sample).
    pub valid: bool,
    /// Class and size of each isolated component's fault, by component.
    pub estimates: [FaultEstimate; COMPONENT_COUNT],
}

impl DiagnosisStep {
    /// Whether `component` is isolated as faulty.
    #[must_use]
    pub fn is_faulty(&self, component: usize) -> bool {
        component < COMPONENT_COUNT && self.faulty & (1 << component) != 0
    }
}

/// The bank of residual generators with their detectors and the isolation logic.
#[derive(Debug, Clone)]
pub struct DiagnosisBank {
    config: DiagnosisConfig,
    residuals: ResidualBank,
    mean_tests: [MeanShift; RESIDUAL_COUNT],
    slow_tests: [MeanShift; RESIDUAL_COUNT],
    variance_tests: [VarianceIncrease; VARIANCE_TESTS],
    frozen_tests: [FrozenReading; SENSOR_COUNT],
    z: [f64; RESIDUAL_COUNT],
    sample: u64,
    warm_up_samples: u64,
    clear_samples: u64,
    last_active: u64,
    step: DiagnosisStep,
    fits: [ErrorFit; COMPONENT_COUNT],
    /// Sample at which each component was isolated.
    isolated_at: [u64; COMPONENT_COUNT],
    /// Candidate actuators of the dynamics fits.
    actuator_grid: ActuatorGrid,
    /// Per blade: the output-error fit of its actuator while it is isolated.
    actuator_fits: [ActuatorFit; 3],
    /// Per blade: last sample its actuator was isolated.
    actuator_seen_at: [u64; 3],
    /// Per blade: the class its fit settled on (changed dynamics is kept while the blade
    /// stands still; an offset or gain replaces it only when told with the blade moving).
    actuator_verdicts: [Option<ActuatorVerdict>; 3],
    /// The component the balance's test names, as last used in the conflicts.
    balance_names: Components,
    /// Sum and number of the balance's log ratios since the drive train was isolated.
    balance_since_isolated: (f64, u32),
}

impl DiagnosisBank {
    /// A bank with `config`.
    ///
    /// # Errors
    ///
    /// A value of `config` out of range ([`DiagnosisConfig::validate`]).
    pub fn new(config: DiagnosisConfig) -> Result<Self, DiagnosisConfigError> {
        config.validate()?;
        let ts = config.constants.sample_time_s;
        let frozen = config.frozen_samples();
        Ok(Self {
            residuals: ResidualBank::new(config.constants),
            mean_tests: core::array::from_fn(|r| {
                if r == DRIVE_TRAIN_BALANCE {
                    MeanShift::default().capped_at_threshold()
                } else {
                    MeanShift::default()
                }
            }),
            slow_tests: [MeanShift::designed_for(SLOW_SHIFT_SIGMAS); RESIDUAL_COUNT],
            variance_tests: [VarianceIncrease::default(); VARIANCE_TESTS],
            frozen_tests: core::array::from_fn(|s| {
                FrozenReading::new(frozen[s], config.sensor_quantum[s])
            }),
            z: [0.0; RESIDUAL_COUNT],
            sample: 0,
            warm_up_samples: (config.warm_up_s / ts).round() as u64,
            clear_samples: (config.clear_after_s / ts).round().max(1.0) as u64,
            last_active: 0,
            step: DiagnosisStep {
                faulty: 0,
                ambiguous: 0,
                unexplained: false,
                active_detectors: 0,
                episode_detectors: 0,
                valid: false,
                estimates: [FaultEstimate::default(); COMPONENT_COUNT],
            },
            fits: [ErrorFit::default(); COMPONENT_COUNT],
            isolated_at: [0; COMPONENT_COUNT],
            actuator_grid: ActuatorGrid::new(&config.constants),
            actuator_fits: core::array::from_fn(|_| ActuatorFit::default()),
            actuator_seen_at: [0; 3],
            actuator_verdicts: [None; 3],
            balance_names: 1 << DRIVE_TRAIN,
            balance_since_isolated: (0.0, 0),
            config,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &DiagnosisConfig {
        &self.config
    }

    /// The residuals of the last step (raw, in their units).
    #[must_use]
    pub fn residuals(&self) -> &[f64; RESIDUAL_COUNT] {
        self.residuals.residuals()
    }

    /// The operating-point scale of each residual's noise at the last step (1 except for the
    /// power residuals and the drive train's balance): `whitened = residual / (scale × σ)`.
    #[must_use]
    pub fn residual_scales(&self) -> &[f64; RESIDUAL_COUNT] {
        self.residuals.scales()
    }

    /// The whitened residuals of the last step (standard normal on the healthy plant).
    #[must_use]
    pub fn whitened(&self) -> &[f64; RESIDUAL_COUNT] {
        &self.z
    }

    /// The last step's conclusion.
    #[must_use]
    pub fn last(&self) -> &DiagnosisStep {
        &self.step
    }

    /// Support of detector `d` (components whose faults can fire it). The balance's test has
    /// both the drive train and the anemometer; the bank names one of them by the shift
    /// ([`MIN_EFFICIENCY_RATIO`]).
    #[must_use]
    pub fn detector_support(d: usize) -> Components {
        if d < RESIDUAL_COUNT {
            SUPPORT[d]
        } else if d < RESIDUAL_COUNT + VARIANCE_TESTS {
            SUPPORT[variance_residual(d - RESIDUAL_COUNT)]
        } else if d < SLOW_TESTS {
            SENSOR_COMPONENT
                .get(d - RESIDUAL_COUNT - VARIANCE_TESTS)
                .map_or(0, |&c| 1 << c)
        } else {
            SUPPORT.get(d - SLOW_TESTS).copied().unwrap_or(0)
        }
    }

    /// Starts again as at power-up.
    pub fn reset(&mut self) {
        if let Ok(fresh) = Self::new(self.config.clone()) {
            *self = fresh;
        }
    }

    /// A sample whose readings are not all the plant's (a stale tick, some inputs held from
    /// the sample before): time moves on (the warm-up and the clearing count it) and the
    /// residual generators' models advance on their known inputs
    /// ([`ResidualBank::skip`](super::residuals::ResidualBank::skip)), but no detector sees
    /// it and every verdict stays as it was.
    pub fn skip(&mut self, sample: &PlantSample) {
        self.sample += 1;
        if sample.is_finite() {
            self.residuals.skip(sample);
        }
    }

    /// Runs the bank on one sample. A sample with a non-finite value restarts the generators
    /// and the dynamics fits (their simulated actuators would lose step with the blade) and
    /// holds the conclusion, marked invalid.
    pub fn step(&mut self, sample: &PlantSample) -> &DiagnosisStep {
        self.sample += 1;
        if !sample.is_finite() {
            self.residuals.reset();
            for fit in &mut self.actuator_fits {
                fit.stop();
            }
            self.step.valid = false;
            return &self.step;
        }
        let raw = *self.residuals.step(sample);
        let scales = *self.residuals.scales();
        for r in 0..RESIDUAL_COUNT {
            self.z[r] = raw[r] / (scales[r] * self.config.residual_sigma[r]);
        }
        if self.sample <= self.warm_up_samples {
            self.residuals.spoil_balance();
            self.step.valid = false;
            return &self.step;
        }
        let mut active: Detectors = 0;
        for r in (0..RESIDUAL_COUNT).filter(|&r| r != DRIVE_TRAIN_BALANCE) {
            if self.mean_tests[r].update(self.z[r]) {
                active |= 1 << r;
            }
            if self.slow_tests[r].update(self.z[r]) {
                active |= 1 << (SLOW_TESTS + r);
            }
        }
        for v in 0..VARIANCE_TESTS {
            if self.variance_tests[v].update(self.z[variance_residual(v)]) {
                active |= 1 << (RESIDUAL_COUNT + v);
            }
        }
        for (s, reading) in sample.sensors().into_iter().enumerate() {
            if self.frozen_tests[s].update(reading) {
                active |= 1 << (RESIDUAL_COUNT + VARIANCE_TESTS + s);
            }
        }
        if self.balance_test(active) {
            active |= BALANCE_TEST;
        }
        if active != 0 {
            self.last_active = self.sample;
        } else if self.step.episode_detectors != 0
            && self.sample - self.last_active >= self.clear_samples
        {
            self.step.episode_detectors = 0;
            self.step.faulty = 0;
            self.step.ambiguous = 0;
            self.step.unexplained = false;
        }
        let names = self.balance_names(active & BALANCE_TEST != 0);
        let renamed = active & BALANCE_TEST != 0 && names != self.balance_names;
        self.balance_names = names;
        let grown = active & !self.step.episode_detectors != 0 || renamed;
        self.step.active_detectors = active;
        self.step.episode_detectors |= active;
        self.step.valid = true;
        let before = self.step.faulty;
        if grown {
            self.isolate(sample);
        }
        self.estimate(sample, before);
        self.dead_reckoning(before);
        &self.step
    }

    /// Per blade: while both pitch sensors are isolated and the actuator is not, its pitch is
    /// dead-reckoned from the estimate of the sensor isolated last (the mean's if both at
    /// once; `before` is the faulty set of the previous step), for the corrected readings.
    fn dead_reckoning(&mut self, before: Components) {
        let now = self.step.faulty;
        for blade in 0..3 {
            let sensors = [pitch_sensor(blade, 0), pitch_sensor(blade, 1)];
            let both = sensors.iter().all(|&c| now & (1 << c) != 0);
            if both && now & (1 << pitch_actuator(blade)) == 0 {
                let from = sensors
                    .iter()
                    .position(|&c| before & (1 << c) == 0)
                    .filter(|_| sensors.iter().any(|&c| before & (1 << c) != 0))
                    .unwrap_or(2);
                self.residuals.start_pitch_dead_reckoning(blade, from);
            } else {
                self.residuals.stop_pitch_dead_reckoning(blade);
            }
        }
    }

    /// Runs the balance's test on the block that this sample finished, if any, and says
    /// whether the test is active. `others` are this sample's other active detectors. The
    /// balance reads every sensor of the drive train's torque: while any other detector is
    /// active or in the episode, its blocks are not used (a faulty input would move it, and
    /// that fault is named by its own residuals, within samples where the balance needs a
    /// block).
    fn balance_test(&mut self, others: Detectors) -> bool {
        let doubt = (others | self.step.episode_detectors) & !BALANCE_TEST != 0;
        let test = &mut self.mean_tests[DRIVE_TRAIN_BALANCE];
        if doubt {
            self.residuals.spoil_balance();
            return test.active();
        }
        let Some(block) = self.residuals.balance_block() else {
            return test.active();
        };
        let z = self.z[DRIVE_TRAIN_BALANCE];
        let active = test.update(z);
        if self.step.faulty & (1 << DRIVE_TRAIN) != 0 {
            let (sum, count) = self.balance_since_isolated;
            self.balance_since_isolated = (sum + block.log_ratio, count + 1);
        }
        active
    }

    /// The component the balance's test names: the drive train for a fall of the efficiency
    /// read from the last block to at least [`MIN_EFFICIENCY_RATIO`] of the nominal, else the
    /// anemometer. While the test stays `active`, the name changes only from the drive train to
    /// the anemometer (an error that grows out of the plausible range, e.g. an anemometer
    /// drift); the other way round is an anemometer fault fading out.
    fn balance_names(&self, active: bool) -> Components {
        let was_active = self.step.active_detectors & BALANCE_TEST != 0;
        if active && was_active && self.balance_names == 1 << WIND_SENSOR {
            return self.balance_names;
        }
        let falling = self.mean_tests[DRIVE_TRAIN_BALANCE].statistic() < 0.0;
        let ratio = self.residuals.residuals()[DRIVE_TRAIN_BALANCE].exp();
        if falling && ratio >= MIN_EFFICIENCY_RATIO {
            1 << DRIVE_TRAIN
        } else {
            1 << WIND_SENSOR
        }
    }

    /// Updates the class and size of every isolated component; `before` is the set isolated
    /// at the previous sample (a newly isolated component starts its fit).
    fn estimate(&mut self, sample: &PlantSample, before: Components) {
        let ts = self.config.constants.sample_time_s;
        // A dynamics fit goes on through gaps in its actuator's alarm (a fault that ramps or
        // shows only while the blade moves raises and clears in turn) and ends
        // `ACTUATOR_FIT_HOLD_S` after the alarm was last seen.
        let hold = (ACTUATOR_FIT_HOLD_S / ts).round() as u64;
        for blade in 0..3 {
            let fit = &mut self.actuator_fits[blade];
            if !fit.running() {
                continue;
            }
            if self.sample - self.actuator_seen_at[blade] > hold {
                fit.stop();
                continue;
            }
            let [m1, m2] = sample.pitch_deg[blade];
            fit.add(
                &self.actuator_grid,
                0.5 * (m1 + m2),
                sample.pitch_setpoint_deg[blade],
            );
        }
        for c in 0..COMPONENT_COUNT {
            let bit = 1 << c;
            if self.step.faulty & bit == 0 {
                self.step.estimates[c] = FaultEstimate::default();
                continue;
            }
            if before & bit == 0 {
                self.fits[c].reset();
                self.isolated_at[c] = self.sample;
            }
            let t_s = (self.sample - self.isolated_at[c]) as f64 * ts;
            if let Some((e, x)) = self.component_error(c, sample) {
                self.fits[c].add(e, x, t_s);
            }
            let mut estimate = self.fits[c].estimate();
            if let Some(s) = SENSOR_COMPONENT.iter().position(|&sc| sc == c) {
                if let Some(value) = self.frozen_tests[s].value() {
                    estimate.class = FaultClass::FixedValue;
                    estimate.value = value;
                }
            }
            if let Some(blade) = (0..3).find(|&b| pitch_actuator(b) == c) {
                self.actuator_estimate(blade, sample, &mut estimate);
            }
            if c == DRIVE_TRAIN {
                if before & bit == 0 {
                    // The block that isolated it is the first of the estimate.
                    self.balance_since_isolated =
                        (self.residuals.residuals()[DRIVE_TRAIN_BALANCE], 1);
                }
                let (sum, count) = self.balance_since_isolated;
                estimate.class = FaultClass::Efficiency;
                estimate.value = self.config.constants.drive_train_efficiency
                    * (sum / f64::from(count.max(1))).exp();
                estimate.damping_ratio = 0.0;
            }
            self.step.estimates[c] = estimate;
        }
    }

    /// Class and size of isolated pitch actuator `blade` from its output-error fit
    /// (`super::actuator`), which starts at isolation; before the fit can tell, changed
    /// dynamics when the blade's variance tests fired, else `estimate` as the mean residual's
    /// fit gave it.
    fn actuator_estimate(
        &mut self,
        blade: usize,
        sample: &PlantSample,
        estimate: &mut FaultEstimate,
    ) {
        self.actuator_seen_at[blade] = self.sample;
        let fit = &mut self.actuator_fits[blade];
        if !fit.running() {
            let [position, rate] = self.residuals.pitch_mean_state(blade).unwrap_or([0.0; 2]);
            fit.start(position, rate);
            self.actuator_verdicts[blade] = None;
            let [m1, m2] = sample.pitch_deg[blade];
            fit.add(
                &self.actuator_grid,
                0.5 * (m1 + m2),
                sample.pitch_setpoint_deg[blade],
            );
        }
        let kept = &mut self.actuator_verdicts[blade];
        match fit.verdict() {
            Some((v @ ActuatorVerdict::Dynamics { .. }, _)) => *kept = Some(v),
            Some((v, moving))
                if moving || !matches!(kept, Some(ActuatorVerdict::Dynamics { .. })) =>
            {
                *kept = Some(v);
            }
            _ => {}
        }
        let variance_fired = (0..3)
            .any(|j| self.step.episode_detectors & (1 << (RESIDUAL_COUNT + 3 * blade + j)) != 0);
        match *kept {
            Some(ActuatorVerdict::Offset(b)) => {
                estimate.class = FaultClass::Offset;
                estimate.value = b;
                estimate.damping_ratio = 0.0;
            }
            Some(ActuatorVerdict::Gain(g)) => {
                estimate.class = FaultClass::Gain;
                estimate.value = g;
                estimate.damping_ratio = 0.0;
            }
            Some(ActuatorVerdict::Dynamics { .. }) | None if kept.is_some() || variance_fired => {
                // While the blade stands still the dynamics are not told: no size then.
                let (omega, zeta) = fit.estimate().unwrap_or((f64::NAN, f64::NAN));
                estimate.class = FaultClass::Dynamics;
                estimate.value = omega;
                estimate.damping_ratio = zeta;
            }
            _ => {}
        }
    }

    /// The corrected readings of `sample` after the bank's last step (see
    /// [`super::substitute`]). Allocates nothing.
    #[must_use]
    pub fn corrected(&self, sample: &PlantSample) -> CorrectedSensors {
        let mut out = CorrectedSensors::readings(sample);
        let step = self.last();
        for (sensor, &component) in SENSOR_COMPONENT.iter().enumerate() {
            if !step.is_faulty(component) {
                continue;
            }
            let (value, source) = self
                .pitch_substitute(component)
                .or_else(|| self.reference(component, sample))
                .filter(|(value, _)| value.is_finite())
                .unwrap_or((out.values[sensor], SensorSource::Unavailable));
            out.values[sensor] = value;
            out.sources[sensor] = source;
        }
        out
    }

    /// The substitute of pitch sensor component `c` while its twin and the blade's actuator are
    /// held healthy: the twin's dedicated observer (the actuator model driven by the loop's
    /// known input, corrected with the twin only; [`ResidualBank::pitch_sensor_estimate_deg`]).
    /// A position loop closing on it and the twin's reading moves the blade by `½(ε − n)` more
    /// than the healthy mean, `n` the faulty sensor's lost noise and `ε` the observer's error
    /// (a tenth of the noise), against `½(n_twin − n)` with the twin's reading twice: √2 less,
    /// which is the least any substitute can leave, as `n` is independent of every reading
    /// (FAULT_TOLERANCE.md §1). With the twin in doubt too, the actuator model alone from the
    /// last trusted estimate (dead reckoning, source `model`). With the actuator in doubt its
    /// model is too, and the twin's reading is the substitute ([`Self::reference`]).
    fn pitch_substitute(&self, c: usize) -> Option<(f64, SensorSource)> {
        let healthy = |component: usize| self.step.faulty & (1 << component) == 0;
        let (blade, sensor) = (0..3)
            .flat_map(|blade| [(blade, 0), (blade, 1)])
            .find(|&(blade, sensor)| pitch_sensor(blade, sensor) == c)?;
        let twin = 1 - sensor;
        if !healthy(pitch_actuator(blade)) {
            return None;
        }
        if !healthy(pitch_sensor(blade, twin)) {
            return self
                .residuals
                .pitch_dead_reckoning_deg(blade)
                .map(|estimate| (estimate, SensorSource::Model));
        }
        let estimate = self.residuals.pitch_sensor_estimate_deg(blade, twin)?;
        Some((estimate, SensorSource::Twin))
    }

    /// Error of component `c` against a reference that the current diagnosis holds healthy,
    /// and that reference: `(e, x)`.
    fn component_error(&self, c: usize, s: &PlantSample) -> Option<(f64, f64)> {
        for blade in 0..3 {
            if c == pitch_actuator(blade) {
                let e = self.residuals.residuals()[pitch_base(blade) + 3];
                return Some((e, s.pitch_setpoint_deg[blade]));
            }
        }
        if c == CONVERTER {
            let healthy = self.step.faulty & (1 << TORQUE_SENSOR) == 0;
            let e = self.residuals.residuals()[CONVERTER_MODEL];
            return healthy.then_some((e, s.generator_torque_nm - e));
        }
        let sensor = SENSOR_COMPONENT.iter().position(|&sc| sc == c)?;
        let (x, _) = self.reference(c, s)?;
        Some((s.sensors()[sensor] - x, x))
    }

    /// What sensor component `c` should read, from sensors the current diagnosis holds healthy
    /// (the table of [`super::substitute`]), and where it comes from; `None` for a component
    /// that is not a sensor or without a healthy reference.
    fn reference(&self, c: usize, s: &PlantSample) -> Option<(f64, SensorSource)> {
        let healthy = |component: usize| self.step.faulty & (1 << component) == 0;
        let n_g = self.config.constants.gear_ratio;
        let eta = self.config.constants.generator_efficiency;
        let mean_of = |values: [f64; 2], ok: [bool; 2]| {
            let (sum, count) = values
                .iter()
                .zip(ok)
                .filter(|(_, ok)| *ok)
                .fold((0.0, 0.0), |(s, n), (v, _)| (s + v, n + 1.0));
            (count > 0.0).then(|| sum / count)
        };
        let generators_ok = [healthy(generator_speed(0)), healthy(generator_speed(1))];
        let rotors_ok = [healthy(rotor_speed(0)), healthy(rotor_speed(1))];
        let generator_speed_ok = mean_of(s.generator_speed_rad_s, generators_ok);
        for blade in 0..3 {
            for j in 0..2 {
                if c == pitch_sensor(blade, j) {
                    let other = 1 - j;
                    return healthy(pitch_sensor(blade, other))
                        .then(|| (s.pitch_deg[blade][other], SensorSource::Twin));
                }
            }
        }
        for i in 0..2 {
            if c == rotor_speed(i) {
                return generator_speed_ok
                    .map(|g| (g / n_g, SensorSource::Model))
                    .or_else(|| {
                        rotors_ok[1 - i].then(|| (s.rotor_speed_rad_s[1 - i], SensorSource::Twin))
                    });
            }
            if c == generator_speed(i) {
                return if generators_ok[1 - i] {
                    Some((s.generator_speed_rad_s[1 - i], SensorSource::Twin))
                } else {
                    mean_of(s.rotor_speed_rad_s, rotors_ok).map(|r| (n_g * r, SensorSource::Model))
                };
            }
        }
        let omega = generator_speed_ok.filter(|w| w.abs() > 1.0);
        match c {
            TORQUE_SENSOR if healthy(POWER_SENSOR) => {
                Some((s.generator_power_w / (eta * omega?), SensorSource::Model))
            }
            POWER_SENSOR if healthy(TORQUE_SENSOR) => {
                Some((eta * omega? * s.generator_torque_nm, SensorSource::Model))
            }
            _ => None,
        }
    }

    /// How far residual `r`'s tests are towards their threshold, in `[0, 1]`.
    fn progress(&self, r: usize) -> f64 {
        let mean = self
            .mean_tests
            .get(r)
            .into_iter()
            .chain(self.slow_tests.get(r))
            .map(|t| t.statistic().abs())
            .fold(0.0, f64::max);
        let variance = (0..VARIANCE_TESTS)
            .filter(|&v| variance_residual(v) == r)
            .filter_map(|v| self.variance_tests.get(v))
            .map(VarianceIncrease::statistic)
            .fold(0.0, f64::max);
        (mean.max(variance) / LLR_THRESHOLD).min(1.0)
    }

    /// Diagnoses the episode's conflicts; a component isolated earlier in the episode stays
    /// while the new evidence leaves it among the candidates.
    fn isolate(&mut self, sample: &PlantSample) {
        let mut conflicts = [0 as Components; DETECTOR_COUNT];
        let mut count = 0;
        // Per component, the largest whitened sensitivity among the residuals that fired.
        // A residual reacted when its mean test or (pitch model residuals) its variance test
        // fired.
        let episode = self.step.episode_detectors;
        let fired = |r: usize| {
            episode & (1 << r) != 0
                || episode & (1 << (SLOW_TESTS + r)) != 0
                || (0..VARIANCE_TESTS).any(|v| {
                    variance_residual(v) == r && episode & (1 << (RESIDUAL_COUNT + v)) != 0
                })
        };
        let z_sensitivity = |r: usize, c: usize| {
            super::isolate::sensitivity(&self.residuals, r, c, sample)
                / self.config.residual_sigma[r]
        };
        let mut strongest = [0.0_f64; COMPONENT_COUNT];
        for r in (0..RESIDUAL_COUNT).filter(|&r| fired(r)) {
            for (c, best) in strongest.iter_mut().enumerate() {
                *best = best.max(z_sensitivity(r, c));
            }
        }
        let mut silent = [Silence::uniform(0); RESIDUAL_COUNT];
        let mut quiet = 0;
        for r in (0..RESIDUAL_COUNT).filter(|&r| !fired(r)) {
            let mut silence = Silence::uniform(0);
            for (c, weight) in silence.weight.iter_mut().enumerate() {
                let ratio = if strongest[c] > 0.0 {
                    z_sensitivity(r, c) / strongest[c]
                } else {
                    0.0
                };
                // A residual far less sensitive than the ones that fired says nothing yet; one
                // whose test is already part-way to its threshold is only part silent.
                *weight = if ratio >= MIN_SILENCE_RATIO {
                    ratio.min(MAX_SILENCE_WEIGHT) * (1.0 - self.progress(r)).max(0.0)
                } else {
                    0.0
                };
            }
            silent[quiet] = silence;
            quiet += 1;
        }
        for d in 0..DETECTOR_COUNT {
            if self.step.episode_detectors & (1 << d) == 0 {
                continue;
            }
            let support = if 1 << d == BALANCE_TEST {
                self.balance_names
            } else {
                Self::detector_support(d)
            };
            if !conflicts[..count].contains(&support) {
                conflicts[count] = support;
                count += 1;
            }
        }
        match diagnose(&conflicts[..count], &silent[..quiet]) {
            Diagnosis::Healthy => {}
            Diagnosis::Isolated(set) => {
                self.step.faulty = set;
                self.step.ambiguous = 0;
                self.step.unexplained = false;
            }
            Diagnosis::Ambiguous(union) => {
                self.step.faulty &= union;
                self.step.ambiguous = union & !self.step.faulty;
            }
            Diagnosis::Unexplained => self.step.unexplained = true,
        }
    }
}

/// Residual watched by variance test `v`: blade `v / 3`, observer `v % 3` (m1, m2, mean).
const fn variance_residual(v: usize) -> usize {
    pitch_base(v / 3) + 1 + v % 3
}
