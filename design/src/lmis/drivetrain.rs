//! Thesis section 7.4: the stochastic drive train (7-4-1) of the benchmark turbine as a model
//! file (`estimation/MODELS.md`), generated from the turbine parameters, and the scaling that
//! makes its joint observer-controller LMIs (6-1-21)/(6-1-22) solvable.
//!
//! ```text
//! dω_r = (−(B_dt+B_r)/J_r ω_r + B_dt/(N_g J_r) ω_g − K_dt/J_r θ_Δ + τ_r/J_r) dt + 0.02 ω_r dw
//! dω_g = (η_dt B_dt/(N_g J_g) ω_r − (η_dt B_dt/N_g² + B_g)/J_g ω_g
//!         + η_dt K_dt/(N_g J_g) θ_Δ − τ_g/J_g) dt + 0.05 ω_g dw
//! dθ_Δ = (ω_r − ω_g/N_g) dt + 0.01 θ_Δ dw,      y = [ω_r ω_g]      (7-4-1)
//! ```
//!
//! `x = [ω_r ω_g θ_Δ]` (rad/s, rad/s, rad), `u = [τ_r τ_g]` (N·m), `B_f = [0 −1/J_g 0]ᵀ`
//! (the generator-torque actuator, `f` in N·m), `D_f = 0`, `W = diag(0.02, 0.05, 0.01)` [1/√s],
//! and `B_d` as printed (3×3) with its first column decoupled (`B_d1`) and the other two
//! attenuated (`B_d2`), the split of the thesis's other examples (3.3.2, 5.5.1).

use estimation::model::Model;
use turbine::TurbineParams;

/// `B_d` of (7-4-1) as printed (thesis section 7.4), on `[ω_r, ω_g, θ_Δ]`; `d` is in `±10⁻²`.
pub const THESIS_7_4_B_D: [[f64; 3]; 3] =
    [[-0.6, 0.04, -0.08], [0.2, -0.02, 0.04], [-0.3, -0.01, 0.02]];

/// Diagonal of `W` in `W x dw` of (7-4-1) [1/√s].
pub const THESIS_7_4_W: [f64; 3] = [0.02, 0.05, 0.01];

/// `γ₁ = 10`, `γ₂ = 5` of section 7.4 (attenuation of `d_1`, `d_2` in (6-1-19)).
pub const THESIS_7_4_GAMMAS: (f64, f64) = (10.0, 5.0);

/// The drift matrices of (7-4-1) from the turbine parameters: `(A, B)` (3×3, 3×2) in SI
/// units (`A` in 1/s and (1/s)/(rad) mixes, `B` in 1/(kg·m²)).
#[must_use]
pub fn drivetrain_7_4_1(p: &TurbineParams) -> ([[f64; 3]; 3], [[f64; 2]; 3]) {
    // The drive-train block of (7-1-7) without the aerodynamic damping: A_11 = −(B_dt + B_r)/J_r.
    let a11 =
        -(p.drive_train_damping_nms_per_rad + p.rotor_damping_nms_per_rad) / p.rotor_inertia_kg_m2;
    let full = turbine::LinearModel::with_a11(p, a11).a;
    let a = std::array::from_fn(|i| std::array::from_fn(|j| full[(i, j)]));
    let b = [
        [1.0 / p.rotor_inertia_kg_m2, 0.0],
        [0.0, -1.0 / p.generator_inertia_kg_m2],
        [0.0, 0.0],
    ];
    (a, b)
}

/// A TOML matrix of `rows` (shortest round-trip decimal for every entry).
fn matrix<const C: usize>(rows: &[[f64; C]]) -> String {
    let lines: Vec<String> = rows
        .iter()
        .map(|r| {
            let cells: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
            format!("    [{}],", cells.join(", "))
        })
        .collect();
    format!("[\n{}\n]", lines.join("\n"))
}

/// The model file `examples/drivetrain-stochastic-model.toml` of (7-4-1) for turbine
/// parameters `p` (the shipped file is this text for [`TurbineParams::BENCHMARK`]; the test
/// `design/tests/integration/drivetrain_stochastic.rs` regenerates and compares it).
#[must_use]
pub fn drivetrain_7_4_toml(p: &TurbineParams) -> String {
    let (a, b) = drivetrain_7_4_1(p);
    let b_d1: Vec<[f64; 1]> = THESIS_7_4_B_D.iter().map(|r| [r[0]]).collect();
    let b_d2: Vec<[f64; 2]> = THESIS_7_4_B_D.iter().map(|r| [r[1], r[2]]).collect();
    let [w1, w2, w3] = THESIS_7_4_W;
    let w = [[w1, 0.0, 0.0], [0.0, w2, 0.0], [0.0, 0.0, w3]];
    format!(
        "# Stochastic drive train of the benchmark wind turbine, Liu 2017 section 7.4, (7-4-1), in the
# form (6-1-1): dx = (Ax + Bu + B_d d + B_f f) dt + W x dw, y = Cx + D_f f.
# GENERATED from the turbine parameters (turbine::TurbineParams::BENCHMARK: J_r = {j_r:e},
# J_g = {j_g}, K_dt = {k_dt:e}, B_dt = {b_dt}, B_r = {b_r}, B_g = {b_g}, N_g = {n_g},
# eta_dt = {eta}) by fdid_design::lmis::drivetrain_7_4_toml; the test
# design/tests/integration/drivetrain_stochastic.rs regenerates it and compares.
# Do not edit by hand.
#
# x = [omega_r omega_g theta_delta] (rad/s, rad/s, rad), u = [tau_r tau_g] (N m),
# y = [omega_r omega_g]. A and B as printed in section 7.4 (row 2 divided by J_g, as
# Appendix 1's A_1 block shows). The fault is the generator-torque actuator: B_f = B[:, 2] =
# [0 -1/J_g 0]', D_f = 0, f in N m (50 % loss of tau_g from 2000 s to 3500 s in the thesis).
# B_d is the printed 3x3 matrix, d = [d_1 d_2 d_3] in +-1e-2; its first column is decoupled
# (B_d1) and the other two attenuated (B_d2), the split of the thesis's examples 3.3.2 and
# 5.5.1 (section 7.4 does not say which part is decoupled). W = diag(0.02, 0.05, 0.01) 1/sqrt(s).
# Design parameters of the thesis (not plant data): K = 0, gamma_1 = 10, gamma_2 = 5, beta in
# [2, 5] (procedure 6.1.1); see examples/README.md for the gains.

name = \"stochastic drive train (7-4-1)\"
source = \"Liu 2017, section 7.4, (7-4-1)\"
states = [\"omega_r\", \"omega_g\", \"theta_delta\"]
inputs = [\"tau_r\", \"tau_g\"]
outputs = [\"omega_r\", \"omega_g\"]

[system]
A = {a}
B = {b}
C = [
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
]

[[fault]]
name = \"generator torque actuator (tau_g)\"
kind = \"actuator\"
input = 2

[unknown_inputs]
# B_d = [B_d1 B_d2] as printed; d_1 (first column) decoupled, d_2, d_3 attenuated.
B_d1 = {b_d1}
B_d2 = {b_d2}

[nonlinearity]
class = \"stochastic\"

[stochastic]
W = {w}
",
        j_r = p.rotor_inertia_kg_m2,
        j_g = p.generator_inertia_kg_m2,
        k_dt = p.drive_train_stiffness_nm_per_rad,
        b_dt = p.drive_train_damping_nms_per_rad,
        b_r = p.rotor_damping_nms_per_rad,
        b_g = p.generator_damping_nms_per_rad,
        n_g = p.gear_ratio,
        eta = p.drive_train_efficiency,
        a = matrix(&a),
        b = matrix(&b),
        b_d1 = matrix(&b_d1),
        b_d2 = matrix(&b_d2),
        w = matrix(&w),
    )
}

/// The model of [`drivetrain_7_4_toml`], parsed.
///
/// # Errors
/// The model-file errors of [`Model::from_toml_str`] (none for finite parameters).
pub fn drivetrain_7_4_model(p: &TurbineParams) -> Result<Model, estimation::ModelError> {
    Model::from_toml_str(&drivetrain_7_4_toml(p), "drivetrain (7-4-1)")
}
