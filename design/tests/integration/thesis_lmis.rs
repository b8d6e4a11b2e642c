//! The thesis LMIs of `fdid_design::lmis` on the thesis's own examples and on small systems
//! made for the purpose.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::Model;
use estimation::analysis::{ConditionId, Verdict};
use estimation::gains::FixedGains;
use estimation::linalg::DEFAULT_RANK_TOLERANCE;
use fdid_design::lmis::{
    self, DesignError, DesignOptions, Disk, Gamma, Method, design_3_15, design_3_29, design_3_42,
    design_4_13, design_5_3_14, design_5_4_15, existence, verify_gains,
};
use nalgebra::DMatrix;

fn example(name: &str) -> Model {
    let path = format!("{}/../examples/{name}", env!("CARGO_MANIFEST_DIR"));
    Model::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn robot() -> Model {
    example("thesis-3.3.2-flexible-joint-robot.toml")
}

fn fixed(gamma: f64) -> DesignOptions {
    DesignOptions {
        gamma: Gamma::Fixed(gamma),
        ..DesignOptions::default()
    }
}

fn report(d: &lmis::Design) {
    eprintln!(
        "{}: γ = {:?} (γ_min {:?}), worst LMI eigenvalue {:e}, λ_min(P) {:e}, max Re λ(R_i) {:?}, time \
         constants (slowest, fastest) = ({:.4e}, {:.4e}) s, clarabel {:?} in {:?} ({} it.)",
        d.method,
        d.gamma,
        d.gamma_min,
        d.verification.worst_lmi_eigenvalue(),
        d.verification.p_min_eigenvalue,
        d.verification.max_re_r,
        d.time_constants_s.0,
        d.time_constants_s.1,
        d.info.status,
        d.info.solve_time,
        d.info.iterations,
    );
}

/// The thesis's printed `R` for section 3.3.2.
#[rustfmt::skip]
fn robot_r_printed() -> DMatrix<f64> {
    DMatrix::from_row_slice(6, 6, &[
        -1595.9, -7993.9, -19.440, 0.0, 0.0, -8.6400,
        210.82, 1232.3, 38.880, 0.0, 0.0, 17.280,
        1781.0, 8875.5, 9.7200, 10.0, 0.0, 4.3200,
        -924.22, -4496.9, 17.490, 0.0, 0.0, 8.6400,
        -3540.0, -17541.0, 0.0, 0.0, 0.0, 0.0,
        -8378.3, -41513.0, 0.0, 0.0, 1.0, 0.0,
    ])
}

#[test]
fn robot_3_29_feasible_with_thesis_parameters() {
    let model = robot();
    let d = design_3_29(&model, &fixed(0.58)).unwrap();
    report(&d);
    assert_eq!(d.kind, Method::Lipschitz3_29);
    assert_eq!(d.gamma, Some(0.58));
    assert!(d.verification.passed);
    assert!(d.verification.worst_lmi_eigenvalue() < 0.0);
    assert!(d.verification.max_re_r[0] < 0.0);
    let (slow, fast) = d.time_constants_s;
    assert!(slow >= fast && fast > 0.0);
}

#[test]
fn robot_3_29_minimised_gamma_below_thesis_value() {
    let d = design_3_29(&robot(), &DesignOptions::default()).unwrap();
    report(&d);
    let g = d.gamma_min.unwrap();
    assert!(g > 0.0 && g <= 0.58, "γ = {g}");
}

#[test]
fn robot_printed_gains_pass_3_29_and_broken_gains_fail() {
    let model = robot();
    let aug = model.augment().unwrap();
    let fixed_gains = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    // C̄ = [I_2 0]: the first p columns of R = Ā_1 − K_1C̄ give K_1.
    let k1 = fixed_gains.a1[0].columns(0, 2) - robot_r_printed().columns(0, 2);
    let gains = fixed_gains
        .complete(&aug, std::slice::from_ref(&k1))
        .unwrap();
    let d = verify_gains(&model, &fixed(0.58), Method::Lipschitz3_29, &gains).unwrap();
    report(&d);
    assert!(d.verification.passed);

    // A broken gain: K_1 = 0 leaves R = Ā_1 with the fault integrators, not Hurwitz.
    let broken = fixed_gains.complete(&aug, &[DMatrix::zeros(6, 2)]).unwrap();
    let err = verify_gains(&model, &fixed(0.58), Method::Lipschitz3_29, &broken).unwrap_err();
    assert!(
        matches!(
            err,
            DesignError::Infeasible { .. } | DesignError::Verification { .. }
        ),
        "{err}"
    );
    // And a sign error in one printed entry.
    let mut k1_bad = k1;
    k1_bad[(0, 0)] = -k1_bad[(0, 0)];
    let bad = fixed_gains.complete(&aug, &[k1_bad]).unwrap();
    assert!(verify_gains(&model, &fixed(0.58), Method::Lipschitz3_29, &bad).is_err());
}

#[test]
fn robot_3_15_and_3_42() {
    let model = robot();
    let d = design_3_15(&model, &DesignOptions::default()).unwrap();
    report(&d);
    assert!(d.verification.passed);
    let d = design_3_42(&model, &fixed(0.58)).unwrap();
    report(&d);
    assert!(d.verification.passed);
    let d = design_3_42(&model, &DesignOptions::default()).unwrap();
    report(&d);
    // The dispatcher picks (3-42) for a Lipschitz model with D_d.
    let d2 = lmis::design(&model, &DesignOptions::default()).unwrap();
    assert_eq!(d2.kind, Method::SensorNoise3_42);
}

#[test]
fn robot_decay_rate_and_disk() {
    let model = robot();
    let opts = DesignOptions {
        decay_rate: Some(0.3),
        disk: Some(Disk {
            centre: -5.0,
            radius: 4.0,
        }),
        ..DesignOptions::default()
    };
    let err = design_3_29(&model, &opts).unwrap_err();
    eprintln!("{err}");
    let opts = DesignOptions {
        disk: Some(Disk {
            centre: 0.0,
            radius: 300.0,
        }),
        ..opts
    };
    let d = design_3_29(&model, &opts).unwrap();
    report(&d);
    for eigs in &d.verification.r_eigenvalues {
        for (re, im) in eigs {
            assert!(*re < -0.3 * (1.0 - 1e-6), "{re}");
            assert!(re.hypot(*im) < 300.0 * (1.0 + 1e-6));
        }
    }
    assert!(d.time_constants_s.0 < (1.0 / 0.3) * 1.0001);
    assert!(d.time_constants_s.1 > (1.0 / 300.0) * 0.9999);
}

#[test]
fn invalid_option_is_refused() {
    let opts = DesignOptions {
        gamma: Gamma::Fixed(-1.0),
        ..DesignOptions::default()
    };
    assert!(matches!(
        design_3_29(&robot(), &opts),
        Err(DesignError::InvalidOption(_))
    ));
}

/// A 2-rule T-S system made for the test: 3 states, one actuator fault, one decoupled and one
/// attenuated disturbance, sensor noise on both outputs.
const TWO_RULE_TS: &str = r#"
name = "two-rule T-S test system"
[system]
C = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]

[[fault]]
name = "f_a"
kind = "actuator"
input = 1

[unknown_inputs]
B_d1 = [[0.1], [0.2], [-0.1]]
B_d2 = [[0.05], [0.0], [0.1]]
D_d = [[0.1], [0.0], [0.05]]

[nonlinearity]
class = "ts_fuzzy"

[ts_fuzzy]
membership = "triangular"

[[ts_fuzzy.premise]]
name = "x1"
grid = [-3.0, 3.0]

[[ts_fuzzy.rule]]
at = [3.0]
A = [[-5.0, -1.5, 0.0], [2.0, -1.0, -3.0], [0.0, 3.0, -3.0]]
B = [[1.0], [0.5], [0.0]]

[[ts_fuzzy.rule]]
at = [-3.0]
A = [[-5.0, 1.5, 0.0], [2.0, 1.0, 3.0], [0.0, -3.0, -3.0]]
B = [[0.4], [1.0], [0.0]]
"#;

fn two_rule() -> Model {
    Model::from_toml_str(TWO_RULE_TS, "two-rule test").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn ts_4_13_minimised_fixed_and_free_n() {
    let model = two_rule();
    let d = design_4_13(&model, &DesignOptions::default()).unwrap();
    report(&d);
    assert_eq!(d.gains.rules.len(), 2);
    // The two rules' LMI data differ: both are solved (two rule LMIs and P ≻ 0).
    assert_eq!(d.info.psd_sides.len(), 3, "{:?}", d.info.psd_sides);
    assert!(d.verification.max_re_r.iter().all(|m| *m < 0.0));
    let g_min = d.gamma_min.unwrap();
    assert!((d.gamma.unwrap() / g_min - 1.01).abs() < 1e-9);
    // Fixed γ slightly above the minimum is feasible, below is not.
    assert!(design_4_13(&model, &fixed(g_min * 1.05)).is_ok());
    // (clarabel stops with a numerical error there rather than a certificate: reported as
    // "no answer", not as infeasible.)
    assert!(matches!(
        design_4_13(&model, &fixed(g_min * 0.8)),
        Err(DesignError::Infeasible { .. } | DesignError::NotSolved { .. })
    ));
    // N free cannot do worse than N = 0.
    let free = DesignOptions {
        free_n: true,
        ..DesignOptions::default()
    };
    let d_free = design_4_13(&model, &free).unwrap();
    report(&d_free);
    assert!(d_free.n.is_some());
    assert!(d_free.gamma_min.unwrap() <= g_min * 1.001);
    // H of (4-12) still decouples d_1.
    for r in &d_free.gains.fixed.decoupling_residual {
        assert!(*r < 1e-7, "{r}");
    }
    // Dispatcher.
    assert_eq!(
        lmis::design(&model, &DesignOptions::default())
            .unwrap()
            .kind,
        Method::TsFuzzy4_13
    );
}

#[test]
fn ts_4_13_decay_rate_and_disk() {
    let model = two_rule();
    let opts = DesignOptions {
        decay_rate: Some(1.0),
        disk: Some(Disk {
            centre: -20.0,
            radius: 19.5,
        }),
        free_n: true,
        ..DesignOptions::default()
    };
    let d = design_4_13(&model, &opts).unwrap();
    report(&d);
    assert!(d.verification.max_re_r.iter().all(|m| *m < -1.0 + 1e-6));
    assert!(d.time_constants_s.0 <= 1.0 + 1e-6);
}

#[test]
fn condition_iii_unstable_zero_is_named() {
    // (A, B_d1, C) with one invariant zero at s = 2: G(s) = (s − 2)/((s + 1)(s + 3)).
    let toml = r#"
[system]
A = [[0.0, 1.0], [-3.0, -4.0]]
B = [[0.0], [1.0]]
C = [[-2.0, 1.0]]
[unknown_inputs]
B_d1 = [[0.0], [1.0]]
[nonlinearity]
class = "linear"
"#;
    let model = Model::from_toml_str(toml, "unstable zero").unwrap_or_else(|e| panic!("{e}"));
    let ex = existence(&model).unwrap();
    let c = ex
        .condition(ConditionId::Theorem311III, None)
        .unwrap_or_else(|| panic!("{ex}"));
    assert_eq!(c.verdict, Verdict::Fail, "{c}");
    assert!(c.reason.contains("s = 2.0000"), "{}", c.reason);

    // The same with the zero mirrored to s = −2 passes.
    let stable = toml.replace("[[-2.0, 1.0]]", "[[2.0, 1.0]]");
    let model = Model::from_toml_str(&stable, "stable zero").unwrap_or_else(|e| panic!("{e}"));
    let ex = existence(&model).unwrap();
    let c = ex.condition(ConditionId::Theorem311III, None).unwrap();
    assert_eq!(c.verdict, Verdict::Pass, "{c}");
    assert!(c.reason.contains("s = -2.0000"), "{}", c.reason);
}

#[test]
fn existence_of_thesis_examples_has_nothing_deferred() {
    for name in [
        "thesis-3.3.2-flexible-joint-robot.toml",
        "thesis-5.5.1-stochastic-robot.toml",
        "thesis-5.5.2-quadratic-inner-bounded.toml",
        "thesis-6.4.1-ts-fuzzy-stochastic.toml",
    ] {
        let ex = existence(&example(name)).unwrap();
        eprintln!("{name}:\n{ex}");
        assert!(ex.deferred().next().is_none(), "{name}: {ex}");
    }
}

#[test]
fn example_6_4_1_with_5_4_15() {
    let model = example("thesis-6.4.1-ts-fuzzy-stochastic.toml");
    let d = lmis::design(&model, &DesignOptions::default()).unwrap();
    report(&d);
    assert_eq!(d.kind, Method::StochasticTs5_4_15);
    assert_eq!(d.gains.rules.len(), 2);
    let g = d.gamma_min.unwrap();
    let d = design_5_4_15(&model, &fixed(g * 1.2)).unwrap();
    report(&d);
    assert!(matches!(
        design_5_4_15(&model, &fixed(g * 0.8)),
        Err(DesignError::Infeasible { .. })
    ));
}

/// The thesis's printed `R` of example 5.5.2 (thesis line 1874), as printed.
#[rustfmt::skip]
fn qib_r_printed() -> DMatrix<f64> {
    DMatrix::from_row_slice(7, 7, &[
        -0.7785, -227.1, -159.5, 0.0, -0.6429, 0.3571, -0.8500,
        6.350, 1094.0, -830.7, 0.0, 0.2143, 0.2143, 4.707,
        7.401, -813.1, -792.8, 0.0, -0.4286, -0.4286, 6.687,
        0.0428, -5.904, -2.080, 0.0, 0.0, 0.0, 0.0428,
        -0.9818, 100.2, 97.52, 0.0, 0.0, 0.0, -0.9818,
        -0.0644, -33.69, -11.08, 1.0, 0.0, 0.0, -0.0644,
        -3.555, 367.9, 365.5, 0.0, 1.0, 0.0, -3.555,
    ])
}

/// The thesis's printed `K = K_1 + K_2` of example 5.5.2 (thesis line 1872).
#[rustfmt::skip]
fn qib_k_printed() -> DMatrix<f64> {
    DMatrix::from_row_slice(7, 3, &[
        -19.35, -230.8, 147.7,
        -122.2, 1131.0, 754.2,
        -167.5, 870.0, 684.1,
        0.3586, 5.770, 2.347,
        20.67, -106.8, -84.39,
        2.493, 32.88, 12.70,
        79.06, -393.1, -315.1,
    ])
}

fn max_re(m: &DMatrix<f64>) -> f64 {
    nalgebra::Schur::new(m.clone())
        .complex_eigenvalues()
        .iter()
        .map(|c| c.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Which form of the `g̃` blocks of (5-3-14).
#[derive(Clone, Copy, Debug, PartialEq)]
enum QibForm {
    /// As printed: `g̃ ∈ R^n̄`, `2τρ₁I_n̄` in `Λ`, `PT + τρ₂I_n̄`, `−2τI_n̄`.
    Printed,
    /// As re-derived (and built by `design_5_3_14`): `g̃ = Ēg̃_x`, `2τρ₁ĒĒᵀ`, `PTĒ + τρ₂Ē`,
    /// `−2τI_n`.
    StatesOnly,
}

struct QibCheck {
    tau: f64,
    worst: f64,
    q_min: f64,
    max_re_r: f64,
}

/// (5-3-14) for `model` (one rule, QIB, `W`, `G`), `Q ⪰ I`, with `K_1` given (a certificate
/// search for printed gains) or free (`Y = PK_1` a variable), `γ̄₁` given or minimised, `τ`
/// given or free. Mirrors `design_5_3_14` (without `α`, disk, and the extra Hurwitz LMI) so that
/// both forms can be compared.
fn lmi_5_3_14(
    model: &Model,
    form: QibForm,
    k1: Option<&DMatrix<f64>>,
    gamma: Option<f64>,
    tau: Option<f64>,
) -> Result<QibCheck, String> {
    use estimation::model::Nonlinearity;
    use fdid_design::sdp::{BlockMatrix, Expr, LmiProblem, SolveSettings, he};
    let aug = model.augment().unwrap();
    let fg = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    let Nonlinearity::QuadraticInnerBounded { rho1, rho2 } = model.nonlinearity else {
        panic!("not quadratic inner-bounded");
    };
    let (nb, rule) = (aug.n_bar(), &aug.rules[0]);
    let (w_bar, g_mat) = (rule.w_bar.clone().unwrap(), aug.g.clone().unwrap());
    let q = g_mat.ncols();
    let mut w_tilde = DMatrix::zeros(nb, nb + q);
    w_tilde
        .view_mut((0, 0), (nb, nb))
        .copy_from(&(&fg.t * &w_bar));
    w_tilde
        .view_mut((0, nb), (nb, q))
        .copy_from(&(-(&fg.h * &g_mat)));
    let ng = if form == QibForm::Printed { nb } else { aug.n };
    let mut e = DMatrix::zeros(nb, ng);
    e.view_mut((0, 0), (ng, ng)).fill_with_identity();

    let mut lmi = LmiProblem::new();
    let p = lmi.symmetric("P", nb);
    let qv = lmi.symmetric("Q", nb);
    let y = lmi.matrix("Y", nb, aug.p);
    let tau_v = lmi.scalar("τ");
    let g2 = gamma.is_none().then(|| lmi.scalar("γ̄₁²"));
    let neg = |k: usize| -> Expr {
        let eye = DMatrix::identity(k, k);
        match (g2, gamma) {
            (Some(v), _) => -(v * &eye),
            (None, Some(g)) => Expr::constant(eye * (-g * g)),
            (None, None) => unreachable!(),
        }
    };
    let tau_times = |m: DMatrix<f64>| -> Expr {
        match tau {
            Some(t) => Expr::constant(m * t),
            None => tau_v * &m,
        }
    };
    let (pr, yg): (Expr, Expr) = match k1 {
        Some(k1) => (p * &(&fg.a1[0] - k1 * &aug.c_bar), p * &(k1 * &g_mat)),
        None => (p * &fg.a1[0] - y * &aug.c_bar, y * &g_mat),
    };
    let l_d2 = rule.b_d2_bar.ncols();
    let lam = he(pr) + Expr::from(qv) + tau_times(&e * e.transpose() * (2.0 * rho1));
    let bm = BlockMatrix::new(&[nb, ng, l_d2, q, nb + q])
        .block(0, 0, lam)
        .block(0, 1, p * &(&fg.t * &e) + tau_times(&e * rho2))
        .block(1, 1, -tau_times(DMatrix::identity(ng, ng) * 2.0))
        .block(0, 2, p * &(&fg.t * &rule.b_d2_bar))
        .block(2, 2, neg(l_d2))
        .block(0, 3, -yg)
        .block(3, 3, neg(q))
        .block(
            4,
            4,
            Expr::product(&w_tilde.transpose(), p, &w_tilde) + neg(nb + q),
        );
    lmi.negative_definite("(5-3-14)", bm, 1e-7).unwrap();
    lmi.positive_definite("P ≻ 0", p, 1e-7).unwrap();
    lmi.positive_definite("Q ⪰ I", Expr::from(qv) - Expr::identity(nb), 0.0)
        .unwrap();
    if tau.is_none() {
        lmi.positive_definite("τ > 0", tau_v, 1e-7).unwrap();
    }
    if let Some(v) = g2 {
        lmi.minimize(v).unwrap();
    }
    let s = lmi
        .solve(&SolveSettings::default())
        .map_err(|e| e.to_string())?;
    let k1_val = match k1 {
        Some(k1) => k1.clone(),
        None => s.value(p).unwrap().clone().try_inverse().unwrap() * s.value(y).unwrap(),
    };
    Ok(QibCheck {
        tau: tau.unwrap_or_else(|| s.scalar(tau_v).unwrap()),
        worst: s.verification.check("(5-3-14)").unwrap().worst,
        q_min: nalgebra::SymmetricEigen::new(s.value(qv).unwrap().clone())
            .eigenvalues
            .min(),
        max_re_r: max_re(&(&fg.a1[0] - k1_val * &aug.c_bar)),
    })
}

/// Example 5.5.2 (printed "Example 5.3.2", thesis lines 1844-1878): what the printed gains
/// satisfy.
///
/// * The printed `R` has a sign typo in entry (2,2): printed `1094`, but `K = K_1 + RH`
///   (printed `K`, line 1872) with `K_1` read off `R = TĀ − K_1C̄` matches row 2 only for
///   `−1094` (residual ≈ 0.5 against ≈ 2000 as printed). As printed `R` has an eigenvalue
///   +1401.7; corrected, max Re λ(R) = −0.0695. (Entry (1,2) of `K` has the opposite sign
///   typo: printed −230.8, consistent value +230.76; `R` row 1 agrees with `K(1,1)`.)
/// * With that correction, the printed gains satisfy (5-3-14) in its printed form
///   (`2τρ₁I_n̄`, `g̃ ∈ R^n̄`) at the thesis's `γ̄₁ = 9`, `τ = 82.12`: worst eigenvalue ≈ −1.59
///   with `Q ⪰ I`. So the transcription of the print is right.
/// * They do not satisfy the re-derived form (`2τρ₁ĒĒᵀ`, `g̃ = Ēg̃_x`, see `design_5_3_14`),
///   for any `P`, `Q`, `τ`: with `R' = R + (ρ₂/2)TĒĒᵀ` the LMI needs (bounded-real lemma)
///   `‖Ēᵀ(sI − R')⁻¹TĒ‖∞ < 1/√(ρ₁ + ρ₂²/4) = 0.3066`, and already at `s = 0` the printed
///   gains give 0.5590.
#[test]
fn example_5_5_2_printed_gains_satisfy_the_printed_lmi_only() {
    let model = example("thesis-5.5.2-quadratic-inner-bounded.toml");
    let aug = model.augment().unwrap();
    let fg = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    // C̄ = [I_3 0 0 0 e_1]: columns 1-3 of R = TĀ − K_1C̄ give K_1.
    let k1_of = |r: &DMatrix<f64>| fg.a1[0].columns(0, 3) - r.columns(0, 3);
    let as_printed = qib_r_printed();
    let mut corrected = as_printed.clone();
    corrected[(1, 1)] = -1094.0;
    let row2_residual = |r: &DMatrix<f64>| {
        let g = fg.complete(&aug, &[k1_of(r)]).unwrap();
        (g.rules[0].k.row(1) - qib_k_printed().row(1)).abs().max()
    };
    let (res_printed, res_corrected) = (row2_residual(&as_printed), row2_residual(&corrected));
    eprintln!("K row 2 residual: as printed {res_printed}, R(2,2) = −1094: {res_corrected}");
    assert!(res_printed > 400.0 && res_corrected < 0.6);
    let (re_printed, re_corrected) = (max_re(&as_printed), max_re(&corrected));
    eprintln!("max Re λ(R): as printed {re_printed}, corrected {re_corrected}");
    assert!(re_printed > 1000.0);
    assert!((-0.08..-0.06).contains(&re_corrected), "{re_corrected}");

    let k1 = k1_of(&corrected);
    let c = lmi_5_3_14(&model, QibForm::Printed, Some(&k1), Some(9.0), Some(82.12)).unwrap();
    eprintln!(
        "printed form, printed gains, γ̄₁ = 9, τ = 82.12: worst {:e}, λ_min(Q) {}",
        c.worst, c.q_min
    );
    assert!(c.worst < -1.0 && c.q_min >= 1.0 - 1e-6);
    // A broken gain fails the same check (K_1 = 0 leaves the fault integrators in R).
    assert!(
        lmi_5_3_14(
            &model,
            QibForm::Printed,
            Some(&DMatrix::zeros(7, 3)),
            Some(9.0),
            Some(82.12)
        )
        .is_err()
    );
    for tau in [Some(82.12), None] {
        let r = lmi_5_3_14(&model, QibForm::StatesOnly, Some(&k1), Some(9.0), tau);
        assert!(
            r.is_err(),
            "re-derived form, printed gains, τ {tau:?}: accepted"
        );
    }
    // The bounded-real necessary condition at s = 0.
    let (rho1, rho2) = (-7.0_f64, -8.4_f64);
    let mut e = DMatrix::zeros(7, 3);
    e.view_mut((0, 0), (3, 3)).fill_with_identity();
    let r = &fg.a1[0] - &k1 * &aug.c_bar;
    let r_shifted = r + &fg.t * &e * e.transpose() * (rho2 / 2.0);
    let g0 = -(e.transpose() * r_shifted.try_inverse().unwrap() * &fg.t * &e);
    let gain = g0.singular_values().max();
    let bound = 1.0 / (rho1 + rho2 * rho2 / 4.0).sqrt();
    eprintln!("‖G(0)‖ = {gain}, bound 1/√(ρ₁ + ρ₂²/4) = {bound}");
    assert!(gain > bound);
}

/// Example 5.5.2 cannot be designed with a sound (5-3-14) (conclusion: the thesis example is
/// not solvable as printed).
///
/// * `ρ₁ = −7`, `ρ₂ = −8.4` (thesis line 1866) do not satisfy (5-3-3) for `g(x) = −x‖x‖²`:
///   near the origin `‖g(x₁) − g(x₂)‖² = O(‖x‖⁴‖x₁ − x₂‖²)` while the right side is
///   `≈ ρ₁‖x₁ − x₂‖² < 0`; (5-3-3) near 0 needs `ρ₁ ≥ 0`. The print's "ρ₁ ≥ ϑ⁴ − ρ₂²/4" bounds
///   `ρ₁ − (ρ₂/2)(‖x₁‖² + ‖x₂‖²)` from above where a lower bound is needed; with the thesis's
///   own decomposition (lines 1860-1864), `ρ₁ = 0`, `ρ₂ = −8.4` is valid on `‖x‖ ≤ 1.4`.
/// * The printed form of (5-3-14) with `ρ₁ = −7` is feasible (γ̄₁ = 9: τ ≈ 37.8) but its
///   solution has an unstable `R` (max Re λ ≈ +0.077): the `2τρ₁I_n̄` term credits the
///   fault-estimate errors with dissipation the nonlinearity does not provide.
/// * The re-derived form (`design_5_3_14`) is infeasible at `γ̄₁ = 9` and with `γ̄₁` minimised,
///   for `ρ₁ = −7` and for the valid `ρ₁ = 0`.
#[test]
fn example_5_5_2_is_infeasible_with_the_rederived_lmi() {
    use estimation::model::Nonlinearity;
    let model = example("thesis-5.5.2-quadratic-inner-bounded.toml");
    let Nonlinearity::QuadraticInnerBounded { rho1, rho2 } = model.nonlinearity else {
        panic!("the model file should give ρ₁, ρ₂");
    };
    assert_eq!((rho1, rho2), (-7.0, -8.4));
    let g = |x: &[f64; 3]| {
        let s = x.iter().map(|v| v * v).sum::<f64>();
        x.map(|v| -v * s)
    };
    // (5-3-3) residual: ρ₁‖Δx‖² + ρ₂⟨Δx, Δg⟩ − ‖Δg‖² (must be ≥ 0).
    let slack = |rho1: f64, x1: &[f64; 3], x2: &[f64; 3]| {
        let (g1, g2) = (g(x1), g(x2));
        let (mut dx2, mut dxdg, mut dg2) = (0.0, 0.0, 0.0);
        for i in 0..3 {
            let (dx, dg) = (x1[i] - x2[i], g1[i] - g2[i]);
            dx2 += dx * dx;
            dxdg += dx * dg;
            dg2 += dg * dg;
        }
        rho1 * dx2 + rho2 * dxdg - dg2
    };
    let s = slack(rho1, &[0.1, 0.0, 0.0], &[0.0; 3]);
    eprintln!("(5-3-3) slack with ρ₁ = −7 at x₁ = 0.1e₁, x₂ = 0: {s}");
    assert!(s < -0.06);
    // ρ₁ = 0 holds on a grid of pairs in ‖x‖ ≤ 1.4.
    let mut points = Vec::new();
    for i in 0..7 {
        for j in 0..7 {
            let (th, ph) = (f64::from(i) * 0.9, f64::from(j) * 0.45);
            let r = 1.4 * f64::from(j + 1) / 7.0;
            points.push([
                r * ph.sin() * th.cos(),
                r * ph.sin() * th.sin(),
                r * ph.cos(),
            ]);
        }
    }
    let worst = points
        .iter()
        .flat_map(|a| points.iter().map(move |b| slack(0.0, a, b)))
        .fold(f64::INFINITY, f64::min);
    assert!(worst >= -1e-12, "{worst}");

    // The printed form admits an unstable R.
    let c = lmi_5_3_14(&model, QibForm::Printed, None, Some(9.0), None).unwrap();
    eprintln!(
        "printed form, free K_1, γ̄₁ = 9: τ = {}, worst {:e}, max Re λ(R) = {}",
        c.tau, c.worst, c.max_re_r
    );
    assert!(c.worst < 0.0 && c.max_re_r > 0.0);

    let mut valid = model.clone();
    valid.nonlinearity = Nonlinearity::QuadraticInnerBounded { rho1: 0.0, rho2 };
    for (m, what) in [(&model, "ρ₁ = −7"), (&valid, "ρ₁ = 0")] {
        for opts in [fixed(9.0), DesignOptions::default()] {
            let err = design_5_3_14(m, &opts).unwrap_err();
            eprintln!("5.5.2, {what}, {:?}: {err}", opts.gamma);
            assert!(
                matches!(err, DesignError::Infeasible { .. }),
                "{what}: {err}"
            );
        }
        assert!(lmi_5_3_14(m, QibForm::StatesOnly, None, None, None).is_err());
    }
}

#[test]
fn example_5_5_1_with_thesis_gamma() {
    // γ̄ = 3 (the thesis prints τ = 20 for it).
    let model = example("thesis-5.5.1-stochastic-robot.toml");
    let d = lmis::design(&model, &fixed(3.0)).unwrap();
    report(&d);
    assert_eq!(d.kind, Method::StochasticQib5_3_14);
    let d = design_5_3_14(&model, &DesignOptions::default()).unwrap();
    report(&d);
}

#[test]
fn section_6_1_pole_region_controller_and_joint_observer() {
    use fdid_design::lmis::{PoleRegion, design_6_1_21, design_controller_6_1_41};
    for (name, region) in [
        (
            "thesis-5.5.1-stochastic-robot.toml",
            PoleRegion {
                c: 0.25,
                mu: 2.0,
                delta_deg: 60.0,
            },
        ),
        (
            "thesis-5.5.2-quadratic-inner-bounded.toml",
            PoleRegion {
                c: 0.2,
                mu: 2.8,
                delta_deg: 55.0,
            },
        ),
    ] {
        let model = example(name);
        let rule = &model.rules[0];
        let ctrl = design_controller_6_1_41(&rule.a, &rule.b, region, 1e-6).unwrap();
        eprintln!(
            "{name}: K = {:?}, eig(A + BK) = {:?}, θ_l = {}",
            ctrl.k.as_slice(),
            ctrl.eigenvalues,
            ctrl.theta_l
        );
        let tan = region.delta_deg.to_radians().tan();
        for (re, im) in &ctrl.eigenvalues {
            assert!(*re < -region.c && re.hypot(*im) < region.mu && tan * re <= -im.abs());
        }
        let robot = name.contains("5.5.1");
        for beta in [2.0, 1.2] {
            let r = design_6_1_21(&model, &ctrl.k, beta, &fixed(1.0));
            match &r {
                Ok(d) => {
                    eprint!("{name}, β = {beta}: ");
                    report(d);
                    for m in &d.verification.max_re_r {
                        assert!(*m < -beta * ctrl.theta_l * (1.0 - 1e-6));
                    }
                }
                Err(e) => eprintln!("{name}, β = {beta}: {e}"),
            }
            // The robot plant is infeasible for every β (see
            // `section_6_1_robot_is_infeasible_because_of_the_state_noise`), the 5.5.2 plant is
            // feasible for β = 1.2 and not for β = 2.
            let expect_ok = !robot && beta < 1.5;
            assert_eq!(r.is_ok(), expect_ok, "{name}, β = {beta}");
        }
        if !robot {
            let d = design_6_1_21(&model, &ctrl.k, 1.2, &DesignOptions::default()).unwrap();
            eprint!("{name}, β = 1.2, γ minimised: ");
            report(&d);
            assert!(d.gamma_min.unwrap() < 1.0);
        }
    }
}

/// (6-1-21)+(6-1-22) on the 5.5.1 robot plant (the thesis applies section 6.1 to no robot
/// example, so there are no printed gains to check): infeasible because of the
/// state-multiplicative noise `W`, not because of a transcription error.
///
/// The builder matches the proof term by term (thesis lines 2152-2218: `LV₁` (6-1-25),
/// `LV₂` (6-1-26), `y_cᵀy_c` (6-1-36), `B_e = BKJ₀ − B_fJ₂`, `D_e = D_fJ₂` of (6-1-18)), and the
/// model's `A`, `B`, `C`, `W`, `B_d` are the printed ones (lines 1789-1799). With `K` from
/// `D(0.25, 2, 60)`: feasible (γ minimised) with `W` scaled by 0.03, feasible up to 0.06 (γ ≈ 90), certified infeasible from 0.07
/// on, and with the printed `W` for `β = 1.2`, `β = 2` and for `a = 0` (i.e.
/// (6-1-22) reduced to `R` Hurwitz); the same for `K` from `D(0.1, 1, 80)`, `D(0.25, 5, 60)`,
/// `D(0.5, 10, 70)`. The mechanism: `V = xᵀPx + ēᵀP̄ē` must absorb the noise `TW̄x dw` injected
/// into the error dynamics, whose fault part is fed back into the plant through
/// `B_e = B[K 0 −1]` with `‖B‖ = 21.6`.
#[test]
fn section_6_1_robot_is_infeasible_because_of_the_state_noise() {
    use fdid_design::lmis::{PoleRegion, design_6_1_21, design_controller_6_1_41};
    let model = example("thesis-5.5.1-stochastic-robot.toml");
    let rule = &model.rules[0];
    let w = rule.w.clone().unwrap();
    assert_eq!(w[(3, 1)], -0.3);
    let with_w = |k: f64| {
        let mut m = model.clone();
        m.rules[0].w = Some(&w * k);
        m
    };
    let minimise = DesignOptions::default();
    let strip_only = DesignOptions {
        decay_rate: Some(0.0),
        ..DesignOptions::default()
    };
    for region in [
        PoleRegion {
            c: 0.25,
            mu: 2.0,
            delta_deg: 60.0,
        },
        PoleRegion {
            c: 0.5,
            mu: 10.0,
            delta_deg: 70.0,
        },
    ] {
        let ctrl = design_controller_6_1_41(&rule.a, &rule.b, region, 1e-6).unwrap();
        for (beta, opts) in [(1.2, &minimise), (2.0, &minimise), (1.2, &strip_only)] {
            let err = design_6_1_21(&model, &ctrl.k, beta, opts).unwrap_err();
            assert!(matches!(err, DesignError::Infeasible { .. }), "{err}");
        }
        let d = design_6_1_21(&with_w(0.03), &ctrl.k, 1.2, &minimise).unwrap();
        eprint!("{region:?}, W×0.03, β = 1.2: ");
        report(&d);
        assert!(d.verification.max_re_r[0] < -1.2 * ctrl.theta_l * (1.0 - 1e-6));
    }
    let ctrl = design_controller_6_1_41(
        &rule.a,
        &rule.b,
        PoleRegion {
            c: 0.25,
            mu: 2.0,
            delta_deg: 60.0,
        },
        1e-6,
    )
    .unwrap();
    let feasible = |k: f64| {
        let r = design_6_1_21(&with_w(k), &ctrl.k, 1.2, &minimise);
        eprintln!(
            "W×{k}: {:?}",
            r.as_ref().map(|d| d.gamma).map_err(ToString::to_string)
        );
        r.is_ok()
    };
    // γ (the scale s of γ₁, γ₂) grows from about 15 at W×0.055 to about 90 at W×0.06;
    // from W×0.07 up clarabel certifies infeasibility.
    assert!(feasible(0.06) && !feasible(0.07));
}

#[test]
fn section_6_4_sliding_mode_on_example_6_4_1() {
    use fdid_design::lmis::{SlidingParams, design_6_4_sliding};
    let model = example("thesis-6.4.1-ts-fuzzy-stochastic.toml");
    let params = SlidingParams {
        sigma: 0.1,
        gamma: 2.0,
        gamma1: 1.0,
    };
    let d = design_6_4_sliding(&model, params, &DesignOptions::default()).unwrap();
    eprintln!(
        "K_j = {:?}, θ = {:e}, surface residual {:e}, N = {}",
        d.k.iter()
            .map(|k| k.as_slice().to_vec())
            .collect::<Vec<_>>(),
        d.theta,
        d.surface_residual,
        d.n
    );
    report(&d.observer);
    assert_eq!(d.k.len(), 2);
    assert_eq!(d.observer.gains.rules.len(), 2);
    assert!(d.observer.verification.max_re_r.iter().all(|m| *m < 0.0));
    assert_eq!(d.l_s.shape(), (7, 2));
    // γ₁ ≥ γ is refused.
    let bad = SlidingParams {
        gamma1: 3.0,
        ..params
    };
    assert!(matches!(
        design_6_4_sliding(&model, bad, &DesignOptions::default()),
        Err(DesignError::InvalidOption(_))
    ));
}
