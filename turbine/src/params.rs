//! Physical parameters of the benchmark turbine (DESIGN.md §3, thesis table 7.1.1).

/// Every constant of the benchmark plant and its baseline controller.
///
/// Field names carry their unit; pitch quantities are in degrees as in the benchmark.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurbineParams {
    /// Rotor radius `R` [m].
    pub rotor_radius_m: f64,
    /// Air density `ρ` [kg/m³].
    pub air_density_kg_m3: f64,
    /// Hub height `H` [m], used by the wind-shear model.
    pub hub_height_m: f64,
    /// Rotor moment of inertia `J_r` [kg·m²].
    pub rotor_inertia_kg_m2: f64,
    /// Generator moment of inertia `J_g` [kg·m²].
    pub generator_inertia_kg_m2: f64,
    /// Drive-train torsion stiffness `K_dt` [N·m/rad].
    pub drive_train_stiffness_nm_per_rad: f64,
    /// Drive-train torsion damping `B_dt` [N·m·s/rad].
    pub drive_train_damping_nms_per_rad: f64,
    /// Rotor external damping `B_r` [N·m·s/rad].
    pub rotor_damping_nms_per_rad: f64,
    /// Generator external damping `B_g` [N·m·s/rad].
    pub generator_damping_nms_per_rad: f64,
    /// Gear ratio `N_g` [-].
    pub gear_ratio: f64,
    /// Drive-train efficiency `η_dt` [-] (0.92 under benchmark fault 9).
    pub drive_train_efficiency: f64,
    /// Generator/converter bandwidth `α_gc` [rad/s] of `τ_g/τ_g,r = α_gc/(s+α_gc)` (7-1-5).
    pub converter_bandwidth_rad_s: f64,
    /// Generator efficiency `η_gc` [-] in `P_g = η_gc ω_g τ_g` (7-1-6).
    pub generator_efficiency: f64,
    /// Pitch actuator natural frequency `ω_n` [rad/s] of (7-1-3).
    pub pitch_natural_frequency_rad_s: f64,
    /// Pitch actuator damping ratio `ζ` [-] of (7-1-3).
    pub pitch_damping_ratio: f64,
    /// Lowest commanded pitch angle [deg].
    pub pitch_min_deg: f64,
    /// Highest commanded pitch angle [deg].
    pub pitch_max_deg: f64,
    /// Rated electrical power `P_r` [W].
    pub rated_power_w: f64,
    /// Rated generator speed `ω_nom` [rad/s].
    pub rated_generator_speed_rad_s: f64,
    /// Speed hysteresis `ω_Δ` [rad/s] for the switch from full load back to partial load.
    pub region_hysteresis_rad_s: f64,
    /// Maximum power coefficient `C_p,max` [-] used by the `K_opt` law.
    pub cp_max: f64,
    /// Tip-speed ratio at `C_p,max` [-].
    pub lambda_opt: f64,
    /// Proportional gain of the full-load pitch PI [deg per rad/s].
    pub pitch_pi_kp_deg_per_rad_s: f64,
    /// Integral gain of the full-load pitch PI [deg per rad].
    pub pitch_pi_ki_deg_per_rad: f64,
}

impl TurbineParams {
    /// The benchmark values (DESIGN.md §3; kk-electronic `FDIBenchMarkData.m`).
    pub const BENCHMARK: Self = Self {
        rotor_radius_m: 57.5,
        air_density_kg_m3: 1.225,
        hub_height_m: 87.0,
        rotor_inertia_kg_m2: 55e6,
        generator_inertia_kg_m2: 390.0,
        drive_train_stiffness_nm_per_rad: 2.7e9,
        drive_train_damping_nms_per_rad: 775.49,
        rotor_damping_nms_per_rad: 7.11,
        generator_damping_nms_per_rad: 45.6,
        gear_ratio: 95.0,
        drive_train_efficiency: 0.97,
        converter_bandwidth_rad_s: 50.0,
        generator_efficiency: 0.98,
        pitch_natural_frequency_rad_s: 11.11,
        pitch_damping_ratio: 0.6,
        pitch_min_deg: -2.0,
        pitch_max_deg: 90.0,
        rated_power_w: 4.8e6,
        rated_generator_speed_rad_s: 162.0,
        region_hysteresis_rad_s: 15.0,
        cp_max: 0.4554,
        lambda_opt: 8.0,
        pitch_pi_kp_deg_per_rad_s: 4.0,
        pitch_pi_ki_deg_per_rad: 1.0,
    };

    /// Gain of the partial-load law `τ_g,r = K_opt ω_g²` [N·m·s²/rad²]:
    /// `K_opt = ½ ρ π R⁵ η_dt C_p,max / (N_g λ_opt)³` (≈ 1.2171 for the benchmark).
    pub fn k_opt(&self) -> f64 {
        0.5 * self.air_density_kg_m3
            * std::f64::consts::PI
            * self.rotor_radius_m.powi(5)
            * self.drive_train_efficiency
            * self.cp_max
            / (self.gear_ratio * self.lambda_opt).powi(3)
    }

    /// Rated rotor speed `ω_nom / N_g` [rad/s] (≈ 1.705).
    pub fn rated_rotor_speed_rad_s(&self) -> f64 {
        self.rated_generator_speed_rad_s / self.gear_ratio
    }

    /// Constant of the aerodynamic torque per blade, `ρ π R³ / 6` [kg]; multiply by `C_q v²`
    /// (DESIGN.md §3; (7-1-1) split over three blades).
    pub fn blade_torque_constant(&self) -> f64 {
        self.air_density_kg_m3 * std::f64::consts::PI * self.rotor_radius_m.powi(3) / 6.0
    }
}

impl Default for TurbineParams {
    fn default() -> Self {
        Self::BENCHMARK
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn k_opt_matches_the_benchmark_value() {
        let k = TurbineParams::BENCHMARK.k_opt();
        assert!((k - 1.2171).abs() < 5e-4, "K_opt = {k}");
    }
}
