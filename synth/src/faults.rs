//! Applying the scenario's faults at one controller tick.
//!
//! Every fault acts through its ramp factor `s(t) ∈ [0, 1]` ([`crate::scenario::FaultWindow::severity`]):
//! - sensor faults move the noise-free reading `y` to `y + s (F(y) − y)`, where `F` is the full
//!   fault (stuck value, gain, offset, drift); a stuck sensor's noise fades with `1 − s`;
//! - actuator faults add `s (F(u) − u)` to the actuator input `u` (loss of effectiveness:
//!   `F(u) = (1 − loss) u`; offset: `F(u) = u + offset`), i.e. the additive `f_a` of thesis
//!   (4-2) entering through `B_fa` (section 7.3: `B_fa = [0 0 0 0 0 α_gc]ᵀ` for the converter);
//! - pitch-dynamics changes move `ω_n²` and `2ζω_n` linearly with `s`;
//! - the drive-train efficiency moves linearly with `s`.
//!
//! The additive value of each fault (what it adds to the signal it corrupts) is its
//! [`FaultValue::magnitude`], the truth that fault estimators are scored against.

use turbine::TurbineParams;

use crate::record::FaultValue;
use crate::scenario::{ActuatorFault, ActuatorId, FaultKind, FaultSpec, SensorFault};
use crate::sensors::SENSOR_COUNT;

/// Noise-free sensor readings after faults, and how much of the noise still applies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultySensors {
    /// Readings without noise [sensor units].
    pub clean: [f64; SENSOR_COUNT],
    /// Factor on each sensor's noise, bias and disturbance (0 for a fully stuck sensor).
    pub noise_scale: [f64; SENSOR_COUNT],
}

/// Plant parameters at one tick, after parameter faults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultyParameters {
    /// `ω_n,k` per blade [rad/s].
    pub pitch_natural_frequency_rad_s: [f64; 3],
    /// `ω_n,k²` per blade [1/s²].
    pub pitch_stiffness: [f64; 3],
    /// `2 ζ_k ω_n,k` per blade [1/s].
    pub pitch_damping_coefficient: [f64; 3],
    /// `η_dt` [-].
    pub drive_train_efficiency: f64,
}

/// The scenario's faults, evaluated tick by tick.
#[derive(Debug, Clone)]
pub struct FaultSet {
    faults: Vec<FaultSpec>,
    nominal: TurbineParams,
    severity: Vec<f64>,
}

impl FaultSet {
    /// The faults of a scenario on a turbine with nominal parameters `nominal`.
    pub fn new(faults: &[FaultSpec], nominal: TurbineParams) -> Self {
        Self {
            faults: faults.to_vec(),
            nominal,
            severity: vec![0.0; faults.len()],
        }
    }

    /// Number of faults.
    pub fn len(&self) -> usize {
        self.faults.len()
    }

    /// `true` when the scenario declares no fault.
    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// Evaluates every fault's ramp factor at `t_s`; call once per tick before the others.
    pub fn update(&mut self, t_s: f64, values: &mut [FaultValue]) {
        for ((fault, severity), value) in self
            .faults
            .iter()
            .zip(self.severity.iter_mut())
            .zip(values.iter_mut())
        {
            *severity = fault.window.severity(t_s);
            *value = FaultValue {
                active: fault.window.contains(t_s),
                severity: *severity,
                magnitude: 0.0,
            };
        }
    }

    /// Applies the sensor faults to the noise-free readings `healthy` at `t_s`.
    pub fn sensors(
        &self,
        healthy: &[f64; SENSOR_COUNT],
        t_s: f64,
        values: &mut [FaultValue],
    ) -> FaultySensors {
        let mut out = FaultySensors {
            clean: *healthy,
            noise_scale: [1.0; SENSOR_COUNT],
        };
        for ((fault, &s), value) in self
            .faults
            .iter()
            .zip(&self.severity)
            .zip(values.iter_mut())
        {
            let FaultKind::Sensor { sensor, mode } = fault.kind else {
                continue;
            };
            if s <= 0.0 {
                continue;
            }
            let i = sensor.index();
            let (Some(reading), Some(noise)) = (out.clean.get_mut(i), out.noise_scale.get_mut(i))
            else {
                continue;
            };
            let y = *reading;
            let full = match mode {
                SensorFault::FixedValue(v) => {
                    *noise *= 1.0 - s;
                    v
                }
                SensorFault::Gain(g) => g * y,
                SensorFault::Offset(o) => y + o,
                SensorFault::Drift { rate_per_s } => y + rate_per_s * (t_s - fault.window.start_s),
            };
            *reading = y + s * (full - y);
            value.magnitude = *reading - y;
        }
        out
    }

    /// Applies the actuator faults to `input` of `actuator` and returns the faulty input.
    pub fn actuator(&self, actuator: ActuatorId, input: f64, values: &mut [FaultValue]) -> f64 {
        let mut out = input;
        for ((fault, &s), value) in self
            .faults
            .iter()
            .zip(&self.severity)
            .zip(values.iter_mut())
        {
            let FaultKind::Actuator {
                actuator: target,
                mode,
            } = fault.kind
            else {
                continue;
            };
            if target != actuator || s <= 0.0 {
                continue;
            }
            let u = out;
            let full = match mode {
                ActuatorFault::LossOfEffectiveness { loss } => (1.0 - loss) * u,
                ActuatorFault::Offset(o) => u + o,
            };
            out = u + s * (full - u);
            value.magnitude = out - u;
        }
        out
    }

    /// Plant parameters after the parameter faults.
    pub fn parameters(&self, values: &mut [FaultValue]) -> FaultyParameters {
        let p = &self.nominal;
        let w_n = p.pitch_natural_frequency_rad_s;
        let mut out = FaultyParameters {
            pitch_natural_frequency_rad_s: [w_n; 3],
            pitch_stiffness: [w_n * w_n; 3],
            pitch_damping_coefficient: [2.0 * p.pitch_damping_ratio * w_n; 3],
            drive_train_efficiency: p.drive_train_efficiency,
        };
        for ((fault, &s), value) in self
            .faults
            .iter()
            .zip(&self.severity)
            .zip(values.iter_mut())
        {
            if s <= 0.0 {
                continue;
            }
            match fault.kind {
                FaultKind::PitchDynamics {
                    blade,
                    natural_frequency_rad_s,
                    damping_ratio,
                } => {
                    let i = blade.saturating_sub(1).min(2);
                    let stiffness = natural_frequency_rad_s * natural_frequency_rad_s;
                    let damping = 2.0 * damping_ratio * natural_frequency_rad_s;
                    out.pitch_stiffness[i] += s * (stiffness - out.pitch_stiffness[i]);
                    out.pitch_damping_coefficient[i] +=
                        s * (damping - out.pitch_damping_coefficient[i]);
                    out.pitch_natural_frequency_rad_s[i] = out.pitch_stiffness[i].sqrt();
                    value.magnitude = out.pitch_natural_frequency_rad_s[i] - w_n;
                }
                FaultKind::DriveTrainEfficiency { efficiency } => {
                    out.drive_train_efficiency += s * (efficiency - out.drive_train_efficiency);
                    value.magnitude = out.drive_train_efficiency - p.drive_train_efficiency;
                }
                FaultKind::Sensor { .. } | FaultKind::Actuator { .. } => {}
            }
        }
        out
    }

    /// The declared faults.
    pub fn specs(&self) -> &[FaultSpec] {
        &self.faults
    }
}
