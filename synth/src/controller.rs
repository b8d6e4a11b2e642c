//! The benchmark's baseline controller (DESIGN.md §3), sampled at 100 Hz on the measured signals
//! `ω_g,m1` and `P_g,m`, like the original.
//!
//! - Partial load: `β_r = 0`, `τ_g,r = K_opt ω_g,m1²`.
//! - Full load: PI on `e = ω_g,m1 − ω_nom` gives `β_r = K_p e + K_i ∫e`, output and integrator
//!   clamped to `[β_min, β_max]`; `τ_g,r = P_r / (η_gc ω_g,m1)`.
//! - Switch to full load when `P_g,m ≥ P_r` or `ω_g,m1 ≥ ω_nom`; back when
//!   `ω_g,m1 < ω_nom − ω_Δ`.

use turbine::TurbineParams;

use crate::record::Region;

/// Lowest generator speed used in the constant-power law [rad/s], so a faulty zero reading
/// cannot command an unbounded torque.
const MIN_SPEED_FOR_POWER_LAW_RAD_S: f64 = 1.0;

/// One controller output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerOutput {
    /// Generator-torque reference `τ_g,r` [N·m].
    pub generator_torque_ref_nm: f64,
    /// Collective pitch reference `β_r` [deg].
    pub pitch_ref_deg: f64,
    /// Region after this tick.
    pub region: Region,
}

/// The baseline controller's state.
#[derive(Debug, Clone)]
pub struct BaselineController {
    params: TurbineParams,
    k_opt: f64,
    sample_time_s: f64,
    region: Region,
    integrator_deg: f64,
}

impl BaselineController {
    /// A controller in `region` with the PI integrator at `integrator_deg`.
    pub fn new(
        params: TurbineParams,
        sample_time_s: f64,
        region: Region,
        integrator_deg: f64,
    ) -> Self {
        Self {
            k_opt: params.k_opt(),
            params,
            sample_time_s,
            region,
            integrator_deg,
        }
    }

    /// Current region.
    pub fn region(&self) -> Region {
        self.region
    }

    /// One tick on the measured generator speed `ω_g,m1` [rad/s] and power `P_g,m` [W].
    pub fn step(&mut self, generator_speed_rad_s: f64, generator_power_w: f64) -> ControllerOutput {
        let p = &self.params;
        let nominal = p.rated_generator_speed_rad_s;
        self.region = match self.region {
            Region::PartialLoad
                if generator_power_w >= p.rated_power_w || generator_speed_rad_s >= nominal =>
            {
                Region::FullLoad
            }
            Region::FullLoad if generator_speed_rad_s < nominal - p.region_hysteresis_rad_s => {
                self.integrator_deg = 0.0;
                Region::PartialLoad
            }
            region => region,
        };
        match self.region {
            Region::PartialLoad => ControllerOutput {
                generator_torque_ref_nm: self.k_opt * generator_speed_rad_s * generator_speed_rad_s,
                pitch_ref_deg: 0.0,
                region: Region::PartialLoad,
            },
            Region::FullLoad => {
                let error = generator_speed_rad_s - nominal;
                self.integrator_deg = (self.integrator_deg
                    + p.pitch_pi_ki_deg_per_rad * error * self.sample_time_s)
                    .clamp(p.pitch_min_deg, p.pitch_max_deg);
                let pitch = (p.pitch_pi_kp_deg_per_rad_s * error + self.integrator_deg)
                    .clamp(p.pitch_min_deg, p.pitch_max_deg);
                let speed = generator_speed_rad_s.max(MIN_SPEED_FOR_POWER_LAW_RAD_S);
                ControllerOutput {
                    generator_torque_ref_nm: p.rated_power_w / (p.generator_efficiency * speed),
                    pitch_ref_deg: pitch,
                    region: Region::FullLoad,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_load_follows_k_opt_and_switches_with_hysteresis() {
        let p = TurbineParams::BENCHMARK;
        let mut c = BaselineController::new(p, 0.01, Region::PartialLoad, 0.0);
        let out = c.step(120.0, 2.0e6);
        assert_eq!(out.region, Region::PartialLoad);
        assert!((out.generator_torque_ref_nm - p.k_opt() * 120.0 * 120.0).abs() < 1e-9);
        assert_eq!(out.pitch_ref_deg, 0.0);
        assert_eq!(c.step(150.0, 4.8e6).region, Region::FullLoad);
        // Inside the hysteresis band the controller stays in full load.
        assert_eq!(c.step(150.0, 4.0e6).region, Region::FullLoad);
        assert_eq!(c.step(146.9, 4.0e6).region, Region::PartialLoad);
    }

    #[test]
    fn full_load_pi_is_clamped() {
        let p = TurbineParams::BENCHMARK;
        let mut c = BaselineController::new(p, 0.01, Region::FullLoad, 89.9);
        let out = c.step(400.0, 4.8e6);
        assert_eq!(out.pitch_ref_deg, 90.0);
        assert!((out.generator_torque_ref_nm - 4.8e6 / (0.98 * 400.0)).abs() < 1e-6);
        let out = c.step(150.0, 4.8e6);
        assert!(out.pitch_ref_deg < 90.0 && out.pitch_ref_deg >= -2.0);
    }
}
