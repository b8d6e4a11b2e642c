//! The turbine in the state-space form of thesis (7-1-7), the starting point of the T-S model
//! (section 7.2).
//!
//! State `x = [ω_r ω_g θ_Δ β̇ β τ_g]` (rad/s, rad/s, rad, deg/s, deg, N·m), input
//! `u = [τ_g,r β_r]` (N·m, deg), output `y = [ω_r ω_g β τ_g]`.
//!
//! Row 2 of `A` in the thesis's printed formula omits the division by `J_g` that its numbers
//! (Appendix 3) include; this module divides, so that the entries equal Appendix 3.

use nalgebra::{SMatrix, SVector};

use crate::params::TurbineParams;

/// Number of states of (7-1-7).
pub const STATES: usize = 6;
/// Number of inputs of (7-1-7).
pub const INPUTS: usize = 2;
/// Number of outputs of (7-1-7).
pub const OUTPUTS: usize = 4;

/// `B_u` of thesis section 7.3.1 (6×2) on the state of (7-1-7): how the disturbances
/// `d_u = [0.01 sin t, 0.03 sin 2t]` enter `ẋ`. Shared by the simulator (which applies them) and
/// the T-S model builder (which declares them as un-decoupled unknown inputs).
pub const THESIS_7_3_B_U: [[f64; 2]; STATES] = [
    [0.2, 0.4],
    [0.25, 0.5],
    [0.0, 0.0],
    [0.0, 0.0],
    [-0.3, -0.6],
    [0.4, 0.8],
];

/// `ẋ = A x + B u`, `y = C x` at one operating point (7-1-7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearModel {
    /// State matrix `A` (6×6).
    pub a: SMatrix<f64, STATES, STATES>,
    /// Input matrix `B` (6×2).
    pub b: SMatrix<f64, STATES, INPUTS>,
    /// Output matrix `C` (4×6).
    pub c: SMatrix<f64, OUTPUTS, STATES>,
}

impl LinearModel {
    /// Builds (7-1-7) with the given operating-point entry `A_11` (see [`a11`]).
    pub fn with_a11(p: &TurbineParams, a11: f64) -> Self {
        let j_r = p.rotor_inertia_kg_m2;
        let j_g = p.generator_inertia_kg_m2;
        let n_g = p.gear_ratio;
        let eta = p.drive_train_efficiency;
        let b_dt = p.drive_train_damping_nms_per_rad;
        let k_dt = p.drive_train_stiffness_nm_per_rad;
        let w_n = p.pitch_natural_frequency_rad_s;
        let zeta = p.pitch_damping_ratio;
        let alpha = p.converter_bandwidth_rad_s;

        let mut a = SMatrix::<f64, STATES, STATES>::zeros();
        a[(0, 0)] = a11;
        a[(0, 1)] = b_dt / (n_g * j_r);
        a[(0, 2)] = -k_dt / j_r;
        a[(1, 0)] = eta * b_dt / (n_g * j_g);
        a[(1, 1)] = (-eta * b_dt / (n_g * n_g) - p.generator_damping_nms_per_rad) / j_g;
        a[(1, 2)] = eta * k_dt / (n_g * j_g);
        a[(1, 5)] = -1.0 / j_g;
        a[(2, 0)] = 1.0;
        a[(2, 1)] = -1.0 / n_g;
        a[(3, 3)] = -2.0 * zeta * w_n;
        a[(3, 4)] = -w_n * w_n;
        a[(4, 3)] = 1.0;
        a[(5, 5)] = -alpha;

        let mut b = SMatrix::<f64, STATES, INPUTS>::zeros();
        b[(5, 0)] = alpha;
        b[(3, 1)] = w_n * w_n;

        let mut c = SMatrix::<f64, OUTPUTS, STATES>::zeros();
        c[(0, 0)] = 1.0;
        c[(1, 1)] = 1.0;
        c[(2, 4)] = 1.0;
        c[(3, 5)] = 1.0;
        Self { a, b, c }
    }

    /// `ẋ = A x + B u` for this model.
    pub fn derivative(
        &self,
        x: &SVector<f64, STATES>,
        u: &SVector<f64, INPUTS>,
    ) -> SVector<f64, STATES> {
        self.a * x + self.b * u
    }
}

/// The operating-point entry of (7-1-7):
/// `A_11 = −(B_dt + B_r)/J_r + ρ π R⁵ C_q(λ, β) ω_r / (2 J_r λ²)` [1/s],
/// so that `A_11 ω_r` contains the aerodynamic torque (7-1-1) divided by `J_r`.
///
/// `cq` is the torque coefficient at the operating point, `rotor_speed_rad_s` is `ω_r` and
/// `tip_speed_ratio` is `λ = R ω_r / v` (7-1-2).
pub fn a11(p: &TurbineParams, cq: f64, rotor_speed_rad_s: f64, tip_speed_ratio: f64) -> f64 {
    let j_r = p.rotor_inertia_kg_m2;
    -(p.drive_train_damping_nms_per_rad + p.rotor_damping_nms_per_rad) / j_r
        + p.air_density_kg_m3
            * std::f64::consts::PI
            * p.rotor_radius_m.powi(5)
            * cq
            * rotor_speed_rad_s
            / (2.0 * j_r * tip_speed_ratio * tip_speed_ratio)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `true` when `value` rounds to `printed` at the precision the thesis printed it with,
    /// capped at 4 significant digits.
    fn matches_printed(value: f64, printed: f64, printed_significant_digits: i32) -> bool {
        let digits = printed_significant_digits.min(4);
        let magnitude = printed.abs().log10().floor() as i32;
        let half_unit = 0.5 * 10f64.powi(magnitude - digits + 1);
        (value - printed).abs() <= half_unit * (1.0 + 1e-9)
    }

    /// Thesis Appendix 3: the entries of `A_lτk` and `B` that do not depend on the operating
    /// point, with the number of significant digits the thesis printed.
    #[test]
    fn constant_entries_equal_thesis_appendix_3() {
        let m = LinearModel::with_a11(&TurbineParams::BENCHMARK, 0.0);
        let expected: [((usize, usize), f64, i32); 10] = [
            ((0, 1), 1.484e-7, 4),
            ((0, 2), -49.0909, 6),
            ((1, 0), 0.0203, 3),
            ((1, 1), -0.1171, 4),
            ((1, 2), 7.0688e4, 5),
            ((1, 5), -0.0026, 2),
            ((2, 1), -0.0105, 3),
            ((3, 3), -13.332, 5),
            ((3, 4), -123.4321, 7),
            ((5, 5), -50.0, 2),
        ];
        for ((i, j), printed, digits) in expected {
            let value = m.a[(i, j)];
            assert!(
                matches_printed(value, printed, digits),
                "A[{i},{j}] = {value:e}, thesis prints {printed:e}"
            );
        }
        assert_eq!(m.a[(2, 0)], 1.0);
        assert!(matches_printed(m.b[(3, 1)], 123.4321, 7));
        assert!(matches_printed(m.b[(5, 0)], 50.0, 2));
    }

    /// Appendix 3's `A_111 (1,1) = 0.0152` at `ω_r = W_1 = 0.0591`, `λ = V_1 = 1` with the
    /// benchmark's `C_q(1, −2°) = 0.0117`.
    #[test]
    fn a11_reproduces_the_first_local_model() {
        let value = a11(&TurbineParams::BENCHMARK, 0.0117, 0.0591, 1.0);
        assert!(matches_printed(value, 0.0152, 3), "A_11 = {value}");
    }
}
