//! What one 100 Hz sample of a run contains: the truth, the sensors, the controller and the
//! setpoints sent to the actuators.
//!
//! A [`Sample`] is produced by [`crate::sim::Simulation`] at every controller tick `t_k = k·Ts`
//! and handed by reference to the output writers; the simulation reuses it, so a writer copies
//! what it keeps.

use crate::sensors::SENSOR_COUNT;

/// Operating region of the baseline controller (DESIGN.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Region {
    /// Partial load: `β_r = 0`, `τ_g,r = K_opt ω_g²`.
    PartialLoad,
    /// Full load: pitch PI on the generator speed, constant power torque.
    FullLoad,
}

/// The continuous plant state at `t_k`, as simulated (no noise, faults included).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TruthState {
    /// Rotor speed `ω_r` [rad/s].
    pub rotor_speed_rad_s: f64,
    /// Generator speed `ω_g` [rad/s].
    pub generator_speed_rad_s: f64,
    /// Drive-train torsion angle `θ_Δ` [rad].
    pub torsion_angle_rad: f64,
    /// Pitch angle of each blade `β_k` [deg].
    pub pitch_deg: [f64; 3],
    /// Pitch rate of each blade `β̇_k` [deg/s].
    pub pitch_rate_deg_s: [f64; 3],
    /// Generator torque `τ_g` [N·m] (converter output).
    pub generator_torque_nm: f64,
    /// Rotor azimuth of blade 1 [rad], 0 pointing up, in `[0, 2π)`.
    pub azimuth_rad: f64,
}

/// Quantities derived from the truth at `t_k` that an analyst wants beside it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TruthSignals {
    /// Hub-height wind speed (mean + turbulence + gusts) [m/s], what a perfect anemometer sees.
    pub hub_wind_m_s: f64,
    /// Mean (slow) part of the hub wind [m/s].
    pub mean_wind_m_s: f64,
    /// Effective wind on each blade, with wind shear and tower shadow [m/s].
    pub blade_wind_m_s: [f64; 3],
    /// Tip-speed ratio `λ = R ω_r / v_hub` [-] (7-1-2).
    pub tip_speed_ratio: f64,
    /// Aerodynamic torque on the rotor `τ_r` [N·m] (7-1-1), summed over the blades.
    pub aero_torque_nm: f64,
    /// Aerodynamic power `τ_r ω_r` [W].
    pub aero_power_w: f64,
    /// Electrical power `P_g = η_gc ω_g τ_g` [W] (7-1-6).
    pub generator_power_w: f64,
    /// The value each of the 13 sensors would read without noise and without faults,
    /// indexed by [`crate::sensors::SensorId`].
    pub sensors: [f64; SENSOR_COUNT],
}

/// What the baseline controller read and commanded at `t_k`, the setpoints sent to the actuators,
/// and what reached them.
///
/// Without a [`LoopElement`](crate::closed_loop::LoopElement) the controller reads the measured
/// values and its references are the setpoints: `input_generator_speed_rad_s` equals
/// `measured[GeneratorSpeed1]`, `input_generator_power_w` equals `measured[GeneratorPower]`,
/// `generator_torque_setpoint_nm` equals `generator_torque_ref_nm` and each `pitch_setpoint_deg`
/// equals `pitch_ref_deg`. With one, these fields show the element's corrections and
/// compensations beside the raw values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commands {
    /// Generator-torque reference `τ_g,r` from the controller [N·m].
    pub generator_torque_ref_nm: f64,
    /// Collective pitch reference `β_r` from the controller [deg].
    pub pitch_ref_deg: f64,
    /// Controller region at this tick.
    pub region: Region,
    /// Torque reference the converter actually receives, after actuator faults [N·m].
    pub converter_input_nm: f64,
    /// Reference each pitch actuator receives, `β_k,s + β_k − ½(β_k,m1 + β_k,m2)` after actuator
    /// faults, `β_k,s` the blade's [setpoint](Self::pitch_setpoint_deg) [deg] (DESIGN.md §3).
    pub pitch_actuator_input_deg: [f64; 3],
    /// Generator speed the controller read, `ω_g,m1` after the loop element's correction
    /// [rad/s].
    pub input_generator_speed_rad_s: f64,
    /// Generator power the controller read, `P_g,m` after the loop element's correction [W].
    pub input_generator_power_w: f64,
    /// Generator-torque setpoint sent to the converter, before actuator faults: `τ_g,r` or the
    /// loop element's compensated value [N·m].
    pub generator_torque_setpoint_nm: f64,
    /// Pitch setpoint of each blade, before actuator faults: `β_r` or the loop element's
    /// compensated value [deg].
    pub pitch_setpoint_deg: [f64; 3],
}

impl Default for Commands {
    fn default() -> Self {
        Self {
            generator_torque_ref_nm: 0.0,
            pitch_ref_deg: 0.0,
            region: Region::PartialLoad,
            converter_input_nm: 0.0,
            pitch_actuator_input_deg: [0.0; 3],
            input_generator_speed_rad_s: 0.0,
            input_generator_power_w: 0.0,
            generator_torque_setpoint_nm: 0.0,
            pitch_setpoint_deg: [0.0; 3],
        }
    }
}

/// State of one declared fault at `t_k`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultValue {
    /// Inside the declared window (including ramps).
    pub active: bool,
    /// Ramp factor in `[0, 1]`: 0 outside the window, 1 when fully developed.
    pub severity: f64,
    /// The fault as an additive signal in the unit of what it affects: for a sensor fault the
    /// faulty reading minus the healthy reading (noise excluded); for an actuator fault the
    /// faulty input minus the commanded input (`f_a` of thesis (4-2) with `B_fa` of section 7.3);
    /// for a parameter change the parameter's deviation from nominal.
    pub magnitude: f64,
}

/// One 100 Hz sample of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Sample index `k`.
    pub index: u64,
    /// Simulation time `t_k = k·Ts` [s].
    pub time_s: f64,
    /// Plant state.
    pub truth: TruthState,
    /// Derived true signals.
    pub signals: TruthSignals,
    /// Sensor readings, with noise, bias, disturbances and faults, indexed by
    /// [`crate::sensors::SensorId`]: what the bus carries, before any correction by a loop
    /// element.
    pub measured: [f64; SENSOR_COUNT],
    /// Controller inputs and commands, setpoints and actuator inputs.
    pub commands: Commands,
    /// One entry per declared fault, in the order of the scenario.
    pub faults: Vec<FaultValue>,
}
