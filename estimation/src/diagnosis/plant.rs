//! What the bank reads each sample, and the plant constants its residual generators are built
//! from (the benchmark turbine's structure, DESIGN.md §3; values from the configuration).

/// One sample of the signals the gateway sees: the thirteen benchmark sensors and the setpoints
/// sent to the actuators at the same tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantSample {
    /// Anemometer `v_hub,m` [m/s].
    pub wind_speed_m_s: f64,
    /// Rotor speed sensors `ω_r,m1`, `ω_r,m2` [rad/s].
    pub rotor_speed_rad_s: [f64; 2],
    /// Generator speed sensors `ω_g,m1`, `ω_g,m2` [rad/s].
    pub generator_speed_rad_s: [f64; 2],
    /// Generator torque sensor `τ_g,m` [N·m].
    pub generator_torque_nm: f64,
    /// Generator power sensor `P_g,m` [W].
    pub generator_power_w: f64,
    /// Pitch sensors `β_k,m1`, `β_k,m2` of blades k = 1..3 [deg].
    pub pitch_deg: [[f64; 2]; 3],
    /// Generator-torque setpoint sent to the converter at this tick [N·m] (the controller's
    /// `τ_g,r`, or the compensated value when the daemon compensates).
    pub torque_setpoint_nm: f64,
    /// Pitch setpoint sent to each blade's actuator at this tick [deg].
    pub pitch_setpoint_deg: [f64; 3],
    /// Per blade, the mean of the two readings its actuator's position loop closes on [deg]:
    /// the loop receives `β_s + β − pitch_feedback` (DESIGN.md §3). `½(β_m1 + β_m2)` of the
    /// readings above ([`Self::from_sensors`]), unless the loop reads a gateway's substitutes
    /// for faulty sensors ([`super::substitute`]).
    pub pitch_feedback_deg: [f64; 3],
}

impl PlantSample {
    /// `true` when every value is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        let scalars = [
            self.wind_speed_m_s,
            self.generator_torque_nm,
            self.generator_power_w,
            self.torque_setpoint_nm,
        ];
        scalars
            .iter()
            .chain(&self.rotor_speed_rad_s)
            .chain(&self.generator_speed_rad_s)
            .chain(self.pitch_deg.iter().flatten())
            .chain(&self.pitch_setpoint_deg)
            .chain(&self.pitch_feedback_deg)
            .all(|v| v.is_finite())
    }

    /// The sample of the thirteen sensor readings `sensors` in the order of
    /// [`super::SENSOR_NAMES`] (the inverse of [`Self::sensors`]) and the setpoints, the pitch
    /// loops closed on the mean of each blade's two readings.
    #[must_use]
    pub fn from_sensors(
        sensors: &[f64; 13],
        torque_setpoint_nm: f64,
        pitch_setpoint_deg: [f64; 3],
    ) -> Self {
        let [v, wr1, wr2, wg1, wg2, tau, p, p11, p12, p21, p22, p31, p32] = *sensors;
        Self {
            wind_speed_m_s: v,
            rotor_speed_rad_s: [wr1, wr2],
            generator_speed_rad_s: [wg1, wg2],
            generator_torque_nm: tau,
            generator_power_w: p,
            pitch_deg: [[p11, p12], [p21, p22], [p31, p32]],
            torque_setpoint_nm,
            pitch_setpoint_deg,
            pitch_feedback_deg: [0.5 * (p11 + p12), 0.5 * (p21 + p22), 0.5 * (p31 + p32)],
        }
    }

    /// The thirteen sensor readings in the order of [`super::SENSOR_NAMES`].
    #[must_use]
    pub fn sensors(&self) -> [f64; 13] {
        let [[p11, p12], [p21, p22], [p31, p32]] = self.pitch_deg;
        [
            self.wind_speed_m_s,
            self.rotor_speed_rad_s[0],
            self.rotor_speed_rad_s[1],
            self.generator_speed_rad_s[0],
            self.generator_speed_rad_s[1],
            self.generator_torque_nm,
            self.generator_power_w,
            p11,
            p12,
            p21,
            p22,
            p31,
            p32,
        ]
    }
}

/// Nominal plant constants the residual generators use (benchmark values in
/// [`PlantConstants::benchmark`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantConstants {
    /// Sample time `T_s` [s].
    pub sample_time_s: f64,
    /// Gear ratio `N_g` [-]: `ω_g = N_g ω_r` up to the drive train's torsion.
    pub gear_ratio: f64,
    /// Converter bandwidth `α_gc` [rad/s] of `τ_g/τ_g,r = α_gc/(s + α_gc)` (7-1-5).
    pub converter_bandwidth_rad_s: f64,
    /// Generator efficiency `η_gc` [-] of `P_g = η_gc ω_g τ_g` (7-1-6).
    pub generator_efficiency: f64,
    /// Pitch actuator natural frequency `ω_n` [rad/s] (7-1-3).
    pub pitch_natural_frequency_rad_s: f64,
    /// Pitch actuator damping ratio `ζ` [-] (7-1-3).
    pub pitch_damping_ratio: f64,
    /// Rotor radius `R` [m] of `λ = ω_r R / v` (7-1-2).
    pub rotor_radius_m: f64,
    /// Air density `ρ` [kg/m³] of the aerodynamic torque `½ ρ π R³ C_q v²` (7-1-1).
    pub air_density_kg_m3: f64,
    /// Rotor inertia `J_r` [kg·m²] (7-1-4).
    pub rotor_inertia_kg_m2: f64,
    /// Generator inertia `J_g` [kg·m²] (7-1-4).
    pub generator_inertia_kg_m2: f64,
    /// Rotor viscous friction `B_r` [N·m·s/rad] (7-1-4).
    pub rotor_damping_nms_per_rad: f64,
    /// Generator viscous friction `B_g` [N·m·s/rad] (7-1-4).
    pub generator_damping_nms_per_rad: f64,
    /// Nominal drive-train efficiency `η_dt` [-] (7-1-4).
    pub drive_train_efficiency: f64,
    /// The anemometer's calibration, `v = gain · (v_m − offset)`: the rotor-effective wind from
    /// the reading (a nacelle transfer function). Offset [m/s], found by
    /// `super::Calibration` from fault-free runs (0 uncalibrated).
    pub wind_offset_m_s: f64,
    /// Gain of the same calibration [-] (1 uncalibrated).
    pub wind_gain: f64,
    /// Aerodynamic torque coefficient `C_q(λ, β)` of the rotor (the model shipped with the
    /// product unless configured otherwise).
    pub aero: turbine::AnalyticAero,
}

impl PlantConstants {
    /// The benchmark turbine (DESIGN.md §3, `turbine::TurbineParams::BENCHMARK`) sampled at
    /// 100 Hz, with the shipped aerodynamic model and an uncalibrated anemometer.
    #[must_use]
    pub fn benchmark() -> Self {
        let p = turbine::TurbineParams::BENCHMARK;
        Self {
            sample_time_s: 0.01,
            gear_ratio: p.gear_ratio,
            converter_bandwidth_rad_s: p.converter_bandwidth_rad_s,
            generator_efficiency: p.generator_efficiency,
            pitch_natural_frequency_rad_s: p.pitch_natural_frequency_rad_s,
            pitch_damping_ratio: p.pitch_damping_ratio,
            rotor_radius_m: p.rotor_radius_m,
            air_density_kg_m3: p.air_density_kg_m3,
            rotor_inertia_kg_m2: p.rotor_inertia_kg_m2,
            generator_inertia_kg_m2: p.generator_inertia_kg_m2,
            rotor_damping_nms_per_rad: p.rotor_damping_nms_per_rad,
            generator_damping_nms_per_rad: p.generator_damping_nms_per_rad,
            drive_train_efficiency: p.drive_train_efficiency,
            wind_offset_m_s: 0.0,
            wind_gain: 1.0,
            aero: turbine::AnalyticAero::SHIPPED,
        }
    }

    /// The first problem with the constants, if any, by field name: every value finite,
    /// the frictions ≥ 0, the anemometer offset any finite value, the others > 0
    /// ([`Self::expectation`]).
    #[must_use]
    pub fn problem(&self) -> Option<&'static str> {
        let sizes = [
            (self.sample_time_s, "sample_time_s"),
            (self.gear_ratio, "gear_ratio"),
            (self.converter_bandwidth_rad_s, "converter_bandwidth_rad_s"),
            (self.generator_efficiency, "generator_efficiency"),
            (
                self.pitch_natural_frequency_rad_s,
                "pitch_natural_frequency_rad_s",
            ),
            (self.pitch_damping_ratio, "pitch_damping_ratio"),
            (self.rotor_radius_m, "rotor_radius_m"),
            (self.air_density_kg_m3, "air_density_kg_m3"),
            (self.rotor_inertia_kg_m2, "rotor_inertia_kg_m2"),
            (self.generator_inertia_kg_m2, "generator_inertia_kg_m2"),
            (self.drive_train_efficiency, "drive_train_efficiency"),
            (self.wind_gain, "wind_gain"),
        ];
        let frictions = [
            (self.rotor_damping_nms_per_rad, "rotor_damping_nms_per_rad"),
            (
                self.generator_damping_nms_per_rad,
                "generator_damping_nms_per_rad",
            ),
        ];
        let offset = [(self.wind_offset_m_s, "wind_offset_m_s")];
        sizes
            .iter()
            .find(|(v, _)| !(v.is_finite() && *v > 0.0))
            .or_else(|| {
                frictions
                    .iter()
                    .find(|(v, _)| !(v.is_finite() && *v >= 0.0))
            })
            .or_else(|| offset.iter().find(|(v, _)| !v.is_finite()))
            .map(|&(_, name)| name)
    }

    /// What the constant `name` must be (for the message of [`Self::problem`]).
    #[must_use]
    pub fn expectation(name: &str) -> &'static str {
        if name.ends_with("_damping_nms_per_rad") {
            "must be a finite number ≥ 0"
        } else if name == "wind_offset_m_s" {
            "must be a finite number [m/s]"
        } else {
            "must be a finite number > 0"
        }
    }
}
