//! The continuous nonlinear benchmark turbine (DESIGN.md §3, thesis section 7.1), integrated
//! with fixed-step RK4.
//!
//! State (11): rotor speed `ω_r`, generator speed `ω_g`, torsion angle `θ_Δ`, per blade pitch
//! `β_k` and rate `β̇_k` (degrees), converter torque `τ_g`, rotor azimuth `ψ`.
//!
//! - Drive train (7-1-4):
//!   `J_r ω̇_r = τ_r − K_dt θ_Δ − (B_dt + B_r) ω_r + (B_dt/N_g) ω_g`,
//!   `J_g ω̇_g = (η_dt K_dt/N_g) θ_Δ + (η_dt B_dt/N_g) ω_r − (η_dt B_dt/N_g² + B_g) ω_g − τ_g`,
//!   `θ̇_Δ = ω_r − ω_g/N_g`.
//! - Pitch, each blade (7-1-3): `β̈_k = ω_n,k² (u_k − β_k) − 2 ζ_k ω_n,k β̇_k`.
//! - Converter (7-1-5): `τ̇_g = α_gc (u_τ − τ_g)`.
//! - Aerodynamics (7-1-1) per blade: `τ_r = Σ_k (ρ π R³/6) C_q(λ_k, β_k) v_k²`,
//!   `λ_k = ω_r R / v_k`, with `v_k` the blade's effective wind ([`crate::wind`]).
//!
//! The plant is continuous: its inputs (converter input, pitch-actuator inputs) are held by the
//! 100 Hz controller, the wind is interpolated linearly between its samples, and the step
//! `h` is a fraction of the sample time (1 ms by default: the drive-train torsion mode is at
//! about 28 rad/s; see the convergence test in `synth/tests/integration/plant.rs`).

use turbine::{AeroModel, TurbineParams};

use crate::wind::BladeWindFactor;

/// Number of plant states.
pub const PLANT_STATES: usize = 11;

const OMEGA_R: usize = 0;
const OMEGA_G: usize = 1;
const THETA: usize = 2;
const PITCH: [usize; 3] = [3, 5, 7];
const PITCH_RATE: [usize; 3] = [4, 6, 8];
const TAU_G: usize = 9;
const AZIMUTH: usize = 10;

/// Plant state vector.
pub type PlantState = [f64; PLANT_STATES];

/// Inputs and parameters held constant over one controller sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldInputs {
    /// Torque reference the converter receives `u_τ` [N·m].
    pub converter_input_nm: f64,
    /// Reference each pitch actuator receives `u_k` [deg].
    pub pitch_input_deg: [f64; 3],
    /// Pitch-actuator natural frequency per blade `ω_n,k` [rad/s].
    pub pitch_natural_frequency_rad_s: [f64; 3],
    /// Pitch-actuator damping `2 ζ_k ω_n,k` per blade [1/s].
    pub pitch_damping_coefficient: [f64; 3],
    /// Pitch-actuator stiffness `ω_n,k²` per blade [1/s²].
    pub pitch_stiffness: [f64; 3],
    /// Drive-train efficiency `η_dt` [-].
    pub drive_train_efficiency: f64,
    /// Hub wind at the start and the end of the sample [m/s].
    pub hub_wind_m_s: (f64, f64),
    /// Additive state disturbance `[ω_r, ω_g, θ_Δ, β̇, β, τ_g]` rates held over the sample
    /// (thesis 7.4 `B_d d`), in state units per second.
    pub held_disturbance: [f64; 6],
    /// Amplitude of the thesis 7.3.1 disturbances `B_u d_u(t)` (0 or 1): they are smooth
    /// functions of time, evaluated inside the step.
    pub thesis73_disturbance: bool,
}

/// Aerodynamic quantities at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AeroPoint {
    /// Effective wind of each blade [m/s].
    pub blade_wind_m_s: [f64; 3],
    /// Rotor torque `τ_r` [N·m].
    pub rotor_torque_nm: f64,
}

/// The benchmark turbine's continuous dynamics.
#[derive(Debug, Clone)]
pub struct Plant {
    params: TurbineParams,
    aero: AeroModel,
    blade_factor: BladeWindFactor,
    blade_constant: f64,
}

/// `B_u` of thesis section 7.3.1 (6×2), rows `[ω_r, ω_g, θ_Δ, β̇, β, τ_g]`.
const THESIS73_B_U: [[f64; 2]; 6] = turbine::linear::THESIS_7_3_B_U;

/// `d_u(t) = [0.01 sin t, 0.03 sin 2t]` of thesis section 7.3.1.
pub fn thesis73_state_disturbance(t_s: f64) -> [f64; 2] {
    [0.01 * t_s.sin(), 0.03 * (2.0 * t_s).sin()]
}

impl Plant {
    /// A plant with the given parameters, aerodynamics and blade-wind factor.
    pub fn new(params: TurbineParams, aero: AeroModel, blade_factor: BladeWindFactor) -> Self {
        let blade_constant = params.blade_torque_constant();
        Self {
            params,
            aero,
            blade_factor,
            blade_constant,
        }
    }

    /// The turbine's parameters.
    pub fn params(&self) -> &TurbineParams {
        &self.params
    }

    /// The aerodynamic model.
    pub fn aero(&self) -> &AeroModel {
        &self.aero
    }

    /// Aerodynamic torque and blade winds for `state` under hub wind `hub_wind_m_s`.
    #[inline]
    pub fn aero_point(&self, state: &PlantState, hub_wind_m_s: f64) -> AeroPoint {
        let omega_r = state[OMEGA_R];
        let mut point = AeroPoint::default();
        for blade in 0..3 {
            let azimuth = state[AZIMUTH] + std::f64::consts::TAU * blade as f64 / 3.0;
            let v = (hub_wind_m_s * self.blade_factor.at(azimuth)).max(crate::wind::MIN_WIND_M_S);
            let lambda = omega_r * self.params.rotor_radius_m / v;
            let cq = self.aero.cq(lambda, state[PITCH[blade]]);
            point.blade_wind_m_s[blade] = v;
            point.rotor_torque_nm += self.blade_constant * cq * v * v;
        }
        point
    }

    /// Aerodynamic torque for a uniform wind `wind_m_s` on all blades (no shear, no shadow),
    /// used to find the initial operating point.
    pub fn uniform_rotor_torque(
        &self,
        rotor_speed_rad_s: f64,
        wind_m_s: f64,
        pitch_deg: f64,
    ) -> f64 {
        let lambda = rotor_speed_rad_s * self.params.rotor_radius_m / wind_m_s;
        3.0 * self.blade_constant * self.aero.cq(lambda, pitch_deg) * wind_m_s * wind_m_s
    }

    /// `dx/dt` at time `t_s` (for the smooth disturbances) with hub wind `hub_wind_m_s`.
    #[inline]
    fn derivative(
        &self,
        x: &PlantState,
        inputs: &HeldInputs,
        hub_wind_m_s: f64,
        t_s: f64,
    ) -> PlantState {
        let p = &self.params;
        let tau_r = self.aero_point(x, hub_wind_m_s).rotor_torque_nm;
        let eta = inputs.drive_train_efficiency;
        let (n_g, b_dt, k_dt) = (
            p.gear_ratio,
            p.drive_train_damping_nms_per_rad,
            p.drive_train_stiffness_nm_per_rad,
        );
        let (omega_r, omega_g, theta) = (x[OMEGA_R], x[OMEGA_G], x[THETA]);
        let mut dx = [0.0; PLANT_STATES];
        dx[OMEGA_R] = (tau_r - k_dt * theta - (b_dt + p.rotor_damping_nms_per_rad) * omega_r
            + b_dt / n_g * omega_g)
            / p.rotor_inertia_kg_m2;
        dx[OMEGA_G] = (eta * k_dt / n_g * theta + eta * b_dt / n_g * omega_r
            - (eta * b_dt / (n_g * n_g) + p.generator_damping_nms_per_rad) * omega_g
            - x[TAU_G])
            / p.generator_inertia_kg_m2;
        dx[THETA] = omega_r - omega_g / n_g;
        for blade in 0..3 {
            let (b, r) = (PITCH[blade], PITCH_RATE[blade]);
            dx[b] = x[r];
            dx[r] = inputs.pitch_stiffness[blade] * (inputs.pitch_input_deg[blade] - x[b])
                - inputs.pitch_damping_coefficient[blade] * x[r];
        }
        dx[TAU_G] = p.converter_bandwidth_rad_s * (inputs.converter_input_nm - x[TAU_G]);
        dx[AZIMUTH] = omega_r;

        // Unknown-input disturbances on the rows [ω_r, ω_g, θ_Δ, β̇, β, τ_g].
        let mut rows = inputs.held_disturbance;
        if inputs.thesis73_disturbance {
            let d = thesis73_state_disturbance(t_s);
            for (row, b_u) in rows.iter_mut().zip(THESIS73_B_U) {
                *row += b_u[0] * d[0] + b_u[1] * d[1];
            }
        }
        dx[OMEGA_R] += rows[0];
        dx[OMEGA_G] += rows[1];
        dx[THETA] += rows[2];
        for blade in 0..3 {
            dx[PITCH_RATE[blade]] += rows[3];
            dx[PITCH[blade]] += rows[4];
        }
        dx[TAU_G] += rows[5];
        dx
    }

    /// Advances `state` over one controller sample `[t_s, t_s + sample_time_s]` with `substeps`
    /// RK4 steps. `after_step` is called after every step with the step length, so that a
    /// caller can add stochastic increments (Euler–Maruyama) to the state.
    pub fn advance(
        &self,
        state: &mut PlantState,
        inputs: &HeldInputs,
        t_s: f64,
        sample_time_s: f64,
        substeps: usize,
        mut after_step: impl FnMut(&mut PlantState, f64),
    ) {
        let h = sample_time_s / substeps as f64;
        let (v_start, v_end) = inputs.hub_wind_m_s;
        let wind = |tau: f64| v_start + (v_end - v_start) * (tau / sample_time_s);
        for step in 0..substeps {
            let tau = step as f64 * h;
            let t = t_s + tau;
            let k1 = self.derivative(state, inputs, wind(tau), t);
            let x2 = add_scaled(state, &k1, 0.5 * h);
            let k2 = self.derivative(&x2, inputs, wind(tau + 0.5 * h), t + 0.5 * h);
            let x3 = add_scaled(state, &k2, 0.5 * h);
            let k3 = self.derivative(&x3, inputs, wind(tau + 0.5 * h), t + 0.5 * h);
            let x4 = add_scaled(state, &k3, h);
            let k4 = self.derivative(&x4, inputs, wind(tau + h), t + h);
            for i in 0..PLANT_STATES {
                state[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            after_step(state, h);
        }
        state[AZIMUTH] = state[AZIMUTH].rem_euclid(std::f64::consts::TAU);
    }
}

#[inline]
fn add_scaled(x: &PlantState, dx: &PlantState, h: f64) -> PlantState {
    let mut out = *x;
    for i in 0..PLANT_STATES {
        out[i] += h * dx[i];
    }
    out
}

/// Named access to the plant state.
pub trait PlantStateExt {
    /// Rotor speed `ω_r` [rad/s].
    fn rotor_speed(&self) -> f64;
    /// Generator speed `ω_g` [rad/s].
    fn generator_speed(&self) -> f64;
    /// Torsion angle `θ_Δ` [rad].
    fn torsion_angle(&self) -> f64;
    /// Pitch of blade `blade` (0-based) [deg].
    fn pitch(&self, blade: usize) -> f64;
    /// Pitch rate of blade `blade` (0-based) [deg/s].
    fn pitch_rate(&self, blade: usize) -> f64;
    /// Converter torque `τ_g` [N·m].
    fn generator_torque(&self) -> f64;
    /// Azimuth of blade 1 [rad].
    fn azimuth(&self) -> f64;
    /// Mutable drive-train states `[ω_r, ω_g, θ_Δ]` for stochastic increments.
    fn drive_train_mut(&mut self) -> [&mut f64; 3];
}

impl PlantStateExt for PlantState {
    fn rotor_speed(&self) -> f64 {
        self[OMEGA_R]
    }
    fn generator_speed(&self) -> f64 {
        self[OMEGA_G]
    }
    fn torsion_angle(&self) -> f64 {
        self[THETA]
    }
    fn pitch(&self, blade: usize) -> f64 {
        PITCH.get(blade).map_or(0.0, |&i| self[i])
    }
    fn pitch_rate(&self, blade: usize) -> f64 {
        PITCH_RATE.get(blade).map_or(0.0, |&i| self[i])
    }
    fn generator_torque(&self) -> f64 {
        self[TAU_G]
    }
    fn azimuth(&self) -> f64 {
        self[AZIMUTH]
    }
    fn drive_train_mut(&mut self) -> [&mut f64; 3] {
        let [omega_r, omega_g, theta, ..] = self;
        [omega_r, omega_g, theta]
    }
}

/// Builds a plant state from its parts.
#[allow(clippy::too_many_arguments)]
pub fn plant_state(
    rotor_speed_rad_s: f64,
    generator_speed_rad_s: f64,
    torsion_angle_rad: f64,
    pitch_deg: [f64; 3],
    generator_torque_nm: f64,
) -> PlantState {
    let mut x = [0.0; PLANT_STATES];
    x[OMEGA_R] = rotor_speed_rad_s;
    x[OMEGA_G] = generator_speed_rad_s;
    x[THETA] = torsion_angle_rad;
    for blade in 0..3 {
        x[PITCH[blade]] = pitch_deg[blade];
    }
    x[TAU_G] = generator_torque_nm;
    x
}
