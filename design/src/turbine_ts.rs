//! The Takagi-Sugeno model of the benchmark wind turbine, thesis section 7.2 (procedure 7.2.1)
//! with the faults and unknown inputs of section 7.3, built from the turbine's parameters and
//! any aerodynamic model.
//!
//! State `x = [ω_r ω_g θ_Δ β̇ β τ_g]`, input `u = [τ_g,r β_r]`, output `y = [ω_r ω_g β τ_g]`
//! ([`turbine::linear`], (7-1-7)). Premises `μ = [ω_r β λ]` with `λ = Rω_r/v`; one rule per
//! point `(W_l, N_τ, V_k)` of a [`TsGrid`] (first premise varying slowest, so rule
//! `i = (l·|N| + τ)·|V| + k` is the thesis's `A_lτk`); `A_i` is (7-1-7) with
//! `A_11 = −(B_dt+B_r)/J_r + ρπR⁵C_q(V_k, N_τ)W_l/(2J_rV_k²)` ([`turbine::linear::a11`], (7-2-1)).
//! Memberships are triangular on each premise's grid, clamped at the ends, multiplied across
//! premises ([`estimation::model::Fuzzy::weights`]); inside the grid these are the thesis's
//! `a_l(ω_r)`, `b_τ(β)`, `c_k(λ)` of (7-2-2).
//!
//! Section 7.3: actuator fault on `τ_g,r` (`B_fa = B[:, 1] = [0 0 0 0 0 α_gc]ᵀ`), sensor fault
//! on output 1 (`D_fs = e_1`); the modelling error `ε_1` enters `ω_r` and is decoupled
//! (`B_d1 = E_1 = e_1`, (7-2-4)); `d_u` (`B_d2 = B_u`, [`B_U`]) and the sensor disturbance
//! `d_su` (`D_d = D_u = I_4`) are attenuated.
//!
//! # Grids
//!
//! * [`TsGrid::thesis_text`]: `W = {0.0591, 2.5}`, `N = {−2, 5, 35, 70}°`, `V = {1, 7, 13}` as
//!   printed in section 7.2. With the benchmark's `C_q` table it reproduces only 3 of the 17
//!   `A_11` values printed in Appendix 3 (`A_111`, `A_112`, `A_113`).
//! * [`TsGrid::thesis_appendix`]: `W = {0.0591, 2.8}`, `N = {−2, 15, 35, 70}°`, `V = {1, 7, 13}`:
//!   with the benchmark's `C_q` table this reproduces **all 17** printed `A_11` values of
//!   Appendix 3 to the printed precision (the appendix omits `A_123` and `A_13k`, `A_14k`); the
//!   appendix was evidently computed with `W_2 = 2.8` and `N_2 = 15`, not the text's 2.5 and 5.
//! * [`TsGrid::operating_range`] (the [`Default`]): `W = {0.5, 1.75}` rad/s,
//!   `N = {−2, 5, 15, 25}°`, `V = {4, 6.5, 9}`, the envelope the simulated turbine
//!   (`synth`) actually visits (ω_r ≈ 0.5–1.75 rad/s, β ≈ −2…25°, λ ≈ 4–9). The thesis grids put
//!   most rules where the turbine never operates (λ = 1 or 13, β = 70°, ω_r = 0.06 rad/s), so
//!   their blend represents the plant worse where it matters. The observer design does not
//!   depend on the grid (see below), so this choice costs nothing in `γ`.
//!
//! # Why the observer is grid-independent
//!
//! The rules differ only in `A_11`, i.e. `Ā_i − Ā_j = δ e_1e_1ᵀ`, and `e_1 = B̄_d1` is the
//! decoupled direction: every admissible `H` gives `TB̄_d1 = 0`, hence `TĀ_i = TĀ_j`. The (4-13)
//! LMIs then coincide up to `Y_i`, the optimum is attained with one common `K_1`, and all
//! `R_i = TĀ_i − K_i1C̄` are equal: the modelling error `ε_1` (and any `A_11`) is decoupled.

use nalgebra::DMatrix;

use estimation::model::{Fault, FaultKind, Fuzzy, LocalModel, Model, Nonlinearity, Premise};
pub use turbine::{AeroModel, AeroTable, TurbineParams};

/// `B_u` of section 7.3 (`n×2`): the distribution of `d_u = [0.01 sin t, 0.03 sin 2t]`.
pub const B_U: [[f64; 2]; 6] = turbine::linear::THESIS_7_3_B_U;

/// Premise names, in the order of [`TsGrid`]'s axes and of `μ` at run time.
pub const PREMISES: [&str; 3] = ["omega_r", "beta_deg", "lambda"];

/// The operating points of the T-S model: the Cartesian product of the three premise grids.
#[derive(Debug, Clone, PartialEq)]
pub struct TsGrid {
    /// `W_l`: rotor speeds `ω_r` [rad/s], strictly increasing.
    pub rotor_speed_rad_s: Vec<f64>,
    /// `N_τ`: pitch angles `β` [deg], strictly increasing.
    pub pitch_deg: Vec<f64>,
    /// `V_k`: tip-speed ratios `λ = Rω_r/v` [-], strictly increasing and positive.
    pub tip_speed_ratio: Vec<f64>,
}

impl Default for TsGrid {
    /// [`TsGrid::operating_range`].
    fn default() -> Self {
        Self::operating_range()
    }
}

impl TsGrid {
    /// The grid printed in the text of section 7.2.
    #[must_use]
    pub fn thesis_text() -> Self {
        Self {
            rotor_speed_rad_s: vec![0.0591, 2.5],
            pitch_deg: vec![-2.0, 5.0, 35.0, 70.0],
            tip_speed_ratio: vec![1.0, 7.0, 13.0],
        }
    }

    /// The grid Appendix 3's numbers were computed on (`W_2 = 2.8`, `N_2 = 15`).
    #[must_use]
    pub fn thesis_appendix() -> Self {
        Self {
            rotor_speed_rad_s: vec![0.0591, 2.8],
            pitch_deg: vec![-2.0, 15.0, 35.0, 70.0],
            tip_speed_ratio: vec![1.0, 7.0, 13.0],
        }
    }

    /// The envelope of the simulated turbine: `ω_r ∈ {0.5, 1.75}`, `β ∈ {−2, 5, 15, 25}`,
    /// `λ ∈ {4, 6.5, 9}` (24 rules); the shipped default.
    #[must_use]
    pub fn operating_range() -> Self {
        Self {
            rotor_speed_rad_s: vec![0.5, 1.75],
            pitch_deg: vec![-2.0, 5.0, 15.0, 25.0],
            tip_speed_ratio: vec![4.0, 6.5, 9.0],
        }
    }

    /// Number of rules `|W|·|N|·|V|`.
    #[must_use]
    pub fn rules(&self) -> usize {
        self.rotor_speed_rad_s.len() * self.pitch_deg.len() * self.tip_speed_ratio.len()
    }

    /// The operating points `(ω_r, β, λ)` in rule order (first premise slowest).
    #[must_use]
    pub fn points(&self) -> Vec<[f64; 3]> {
        let mut out = Vec::with_capacity(self.rules());
        for &w in &self.rotor_speed_rad_s {
            for &b in &self.pitch_deg {
                for &l in &self.tip_speed_ratio {
                    out.push([w, b, l]);
                }
            }
        }
        out
    }

    /// The grid indices `[l, τ, k]` of every rule, in rule order.
    #[must_use]
    pub fn vertices(&self) -> Vec<Vec<usize>> {
        let (nw, nb, nl) = (
            self.rotor_speed_rad_s.len(),
            self.pitch_deg.len(),
            self.tip_speed_ratio.len(),
        );
        (0..nw)
            .flat_map(|l| (0..nb).flat_map(move |t| (0..nl).map(move |k| vec![l, t, k])))
            .collect()
    }

    /// Checks that every axis is non-empty, finite and strictly increasing, and `λ > 0`.
    ///
    /// # Errors
    /// [`TurbineTsError::Grid`] naming the axis.
    pub fn validate(&self) -> Result<(), TurbineTsError> {
        for (name, axis) in [
            ("rotor_speed_rad_s", &self.rotor_speed_rad_s),
            ("pitch_deg", &self.pitch_deg),
            ("tip_speed_ratio", &self.tip_speed_ratio),
        ] {
            let bad = |why: &str| {
                Err(TurbineTsError::Grid {
                    axis: name,
                    message: why.to_owned(),
                })
            };
            if axis.is_empty() {
                return bad("is empty");
            }
            if axis.iter().any(|v| !v.is_finite()) {
                return bad("has a non-finite value");
            }
            if axis.windows(2).any(|w| matches!(w, [a, b] if b <= a)) {
                return bad("is not strictly increasing");
            }
        }
        if self.tip_speed_ratio.iter().any(|&l| l <= 0.0) {
            return Err(TurbineTsError::Grid {
                axis: "tip_speed_ratio",
                message: "has a value ≤ 0 (λ appears squared in a denominator)".to_owned(),
            });
        }
        Ok(())
    }
}

/// Failure to build the turbine T-S model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TurbineTsError {
    /// A grid axis is unusable.
    #[error("T-S grid: `{axis}` {message}")]
    Grid {
        /// The axis (field of [`TsGrid`]).
        axis: &'static str,
        /// What is wrong.
        message: String,
    },
    /// `A_11` is not finite at an operating point (the aerodynamic model returned NaN/∞).
    #[error(
        "A_11 is not finite at ω_r = {rotor_speed_rad_s}, β = {pitch_deg}°, λ = {tip_speed_ratio}"
    )]
    NonFinite {
        /// `ω_r` [rad/s].
        rotor_speed_rad_s: f64,
        /// `β` [deg].
        pitch_deg: f64,
        /// `λ` [-].
        tip_speed_ratio: f64,
    },
}

/// `A_11` of every rule of `grid`, in rule order (7-2-1).
///
/// # Errors
/// [`TurbineTsError`] for a bad grid or a non-finite value.
pub fn rule_a11(
    params: &TurbineParams,
    aero: &AeroModel,
    grid: &TsGrid,
) -> Result<Vec<f64>, TurbineTsError> {
    grid.validate()?;
    grid.points()
        .into_iter()
        .map(|[w, b, l]| {
            let value = turbine::linear::a11(params, aero.cq(l, b), w, l);
            if value.is_finite() {
                Ok(value)
            } else {
                Err(TurbineTsError::NonFinite {
                    rotor_speed_rad_s: w,
                    pitch_deg: b,
                    tip_speed_ratio: l,
                })
            }
        })
        .collect()
}

fn to_dmatrix<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |i, j| m[(i, j)])
}

/// Builds the 24-rule (for the default grids) T-S model of sections 7.2–7.3 (procedure 7.2.1):
/// rules on `grid` with `A_11` from `aero`, faults `f = [f_a f_s]` (actuator on `τ_g,r`,
/// sensor on `ω_r`), `B_d1 = E_1`, `B_d2 = B_u`, `D_d = I_4`. The result passes
/// [`Model::validate`].
///
/// # Errors
/// [`TurbineTsError`] for a bad grid or a non-finite `A_11`.
pub fn build_model(
    params: &TurbineParams,
    aero: &AeroModel,
    grid: &TsGrid,
) -> Result<Model, TurbineTsError> {
    let a11 = rule_a11(params, aero, grid)?;
    let n = turbine::linear::STATES;
    let p = turbine::linear::OUTPUTS;
    let mut b_d1 = DMatrix::zeros(n, 1);
    b_d1[(0, 0)] = 1.0;
    let b_d2 = DMatrix::from_fn(n, 2, |i, j| B_U[i][j]);
    let mut d_f = DMatrix::zeros(p, 2);
    d_f[(0, 1)] = 1.0;
    let rules = a11
        .iter()
        .map(|&a| {
            let lin = turbine::LinearModel::with_a11(params, a);
            let b = to_dmatrix(&lin.b);
            let mut b_f = DMatrix::zeros(n, 2);
            b_f.set_column(0, &b.column(0));
            LocalModel {
                a: to_dmatrix(&lin.a),
                b,
                c: to_dmatrix(&lin.c),
                b_f,
                b_d1: b_d1.clone(),
                b_d2: b_d2.clone(),
                w: None,
            }
        })
        .collect();
    let premises = PREMISES
        .iter()
        .zip([
            &grid.rotor_speed_rad_s,
            &grid.pitch_deg,
            &grid.tip_speed_ratio,
        ])
        .map(|(name, axis)| Premise {
            name: (*name).to_owned(),
            grid: axis.clone(),
        })
        .collect();
    let names = |v: &[&str]| v.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>();
    Ok(Model {
        name: Some("benchmark wind turbine, T-S fuzzy (24 rules)".to_owned()),
        source: Some("Liu 2017, sections 7.2-7.3 (procedure 7.2.1, (7-2-5), (7-2-6))".to_owned()),
        origin: "turbine_ts::build_model".to_owned(),
        state_names: names(&[
            "omega_r",
            "omega_g",
            "theta_delta",
            "beta_dot",
            "beta",
            "tau_g",
        ]),
        input_names: names(&["tau_g_ref", "beta_ref"]),
        output_names: names(&["omega_r", "omega_g", "beta", "tau_g"]),
        rules,
        d: DMatrix::zeros(p, 2),
        d_f,
        d_d: DMatrix::identity(p, p),
        faults: vec![
            Fault {
                name: Some("generator torque actuator (tau_g_ref)".to_owned()),
                kind: FaultKind::Actuator { input: Some(0) },
            },
            Fault {
                name: Some("rotor speed sensor (omega_r)".to_owned()),
                kind: FaultKind::Sensor { output: 0 },
            },
        ],
        nonlinearity: Nonlinearity::TsFuzzy(Fuzzy {
            premises,
            vertices: grid.vertices(),
            output_rule: 0,
        }),
        stochastic: None,
    })
}

/// A float as TOML (shortest round-trip representation, always with `.` or an exponent).
fn num(v: f64) -> String {
    let s = format!("{v:?}");
    if s.contains(['.', 'e', 'E']) {
        s
    } else {
        format!("{s}.0")
    }
}

fn matrix(m: &DMatrix<f64>) -> String {
    let rows: Vec<String> = m
        .row_iter()
        .map(|r| {
            let entries: Vec<String> = r.iter().map(|&v| num(v)).collect();
            format!("    [{}],", entries.join(", "))
        })
        .collect();
    format!("[\n{}\n]", rows.join("\n"))
}

fn quoted(s: &str) -> String {
    let escaped: String = s
        .chars()
        .flat_map(|c| match c {
            '"' => vec!['\\', '"'],
            '\\' => vec!['\\', '\\'],
            c => vec![c],
        })
        .collect();
    format!("\"{escaped}\"")
}

fn list(v: &[String]) -> String {
    let items: Vec<String> = v.iter().map(|s| quoted(s)).collect();
    format!("[{}]", items.join(", "))
}

/// Renders a model made by [`build_model`] in the model-file format (`MODELS.md`), preceded by
/// `header` (each line prefixed with `# `). `B`, `C`, `B_f` (as `[[fault]]`), `B_d1`, `B_d2`,
/// `D_d` are shared; each rule gives `at`, `name` and `A`. Reading the text back with
/// [`Model::from_toml_str`] gives the same matrices bit for bit.
#[must_use]
pub fn to_toml(model: &Model, grid: &TsGrid, header: &str) -> String {
    let mut out = String::new();
    for line in header.lines() {
        out.push_str(if line.is_empty() { "#" } else { "# " });
        out.push_str(line);
        out.push('\n');
    }
    out.push('\n');
    if let Some(name) = &model.name {
        out.push_str(&format!("name = {}\n", quoted(name)));
    }
    if let Some(source) = &model.source {
        out.push_str(&format!("source = {}\n", quoted(source)));
    }
    out.push_str(&format!("states = {}\n", list(&model.state_names)));
    out.push_str(&format!("inputs = {}\n", list(&model.input_names)));
    out.push_str(&format!("outputs = {}\n", list(&model.output_names)));
    if let Some(first) = model.rules.first() {
        out.push_str("\n[system]\n");
        out.push_str(&format!("B = {}\n", matrix(&first.b)));
        out.push_str(&format!("C = {}\n", matrix(&first.c)));
        for fault in &model.faults {
            out.push_str("\n[[fault]]\n");
            if let Some(name) = &fault.name {
                out.push_str(&format!("name = {}\n", quoted(name)));
            }
            match fault.kind {
                FaultKind::Actuator { input } => {
                    out.push_str("kind = \"actuator\"\n");
                    if let Some(j) = input {
                        out.push_str(&format!("input = {}\n", j + 1));
                    }
                }
                FaultKind::Sensor { output } => {
                    out.push_str(&format!("kind = \"sensor\"\noutput = {}\n", output + 1));
                }
                FaultKind::Given => {}
            }
        }
        out.push_str("\n[unknown_inputs]\n");
        out.push_str("# B_d1 = E_1: the T-S modelling error on omega_r, decoupled (7-2-4).\n");
        out.push_str(&format!("B_d1 = {}\n", matrix(&first.b_d1)));
        out.push_str("# B_d2 = B_u of section 7.3, attenuated.\n");
        out.push_str(&format!("B_d2 = {}\n", matrix(&first.b_d2)));
        out.push_str("# D_d = D_u = I of section 7.3 (sensor disturbance d_su), attenuated.\n");
        out.push_str(&format!("D_d = {}\n", matrix(&model.d_d)));
    }
    out.push_str("\n[nonlinearity]\nclass = \"ts_fuzzy\"\n");
    out.push_str("\n[ts_fuzzy]\nmembership = \"triangular\"\n");
    for (name, axis) in PREMISES.iter().zip([
        &grid.rotor_speed_rad_s,
        &grid.pitch_deg,
        &grid.tip_speed_ratio,
    ]) {
        let values: Vec<String> = axis.iter().map(|&v| num(v)).collect();
        out.push_str(&format!(
            "\n[[ts_fuzzy.premise]]\nname = {}\ngrid = [{}]\n",
            quoted(name),
            values.join(", ")
        ));
    }
    for (i, (rule, (point, vertex))) in model
        .rules
        .iter()
        .zip(grid.points().into_iter().zip(grid.vertices()))
        .enumerate()
    {
        let label: String = vertex.iter().map(|k| (k + 1).to_string()).collect();
        out.push_str(&format!(
            "\n[[ts_fuzzy.rule]]\nname = \"rule {} (A_{label}: omega_r = {}, beta = {} deg, lambda = {})\"\nat = [{}, {}, {}]\nA = {}\n",
            i + 1,
            point[0],
            point[1],
            point[2],
            num(point[0]),
            num(point[1]),
            num(point[2]),
            matrix(&rule.a)
        ));
    }
    out
}
