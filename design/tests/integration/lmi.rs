//! Small LMI problems with known answers: Lyapunov, bounded-real lemma, a Luenberger observer,
//! an equality-constrained Lyapunov equation, corrupted solutions and a badly scaled problem.
//!
//! Run with `cargo test -p fdid-design -- --nocapture` to see the solver reports and timings.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use fdid_design::sdp::{
    BlockMatrix, ConstraintKind, EarlyStop, Expr, LmiProblem, Scaling, SdpError, SolveSettings,
    SolverStatus, balancing_scale_io, he, stack,
};
use nalgebra::{Complex, DMatrix, DVector, dmatrix};

fn eye(n: usize) -> DMatrix<f64> {
    DMatrix::identity(n, n)
}

fn max_real_eigenvalue(a: &DMatrix<f64>) -> f64 {
    a.complex_eigenvalues()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// `‖C(jωI − A)⁻¹B + D‖₂` (largest singular value).
fn gain_at(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>, d: &DMatrix<f64>, w: f64) -> f64 {
    let n = a.nrows();
    let to_c = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
    let jw_minus_a = DMatrix::from_fn(n, n, |i, j| {
        Complex::new(-a[(i, j)], if i == j { w } else { 0.0 })
    });
    let x = jw_minus_a.lu().solve(&to_c(b)).unwrap();
    let g = to_c(c) * x + to_c(d);
    g.singular_values().max()
}

/// `‖G‖∞` by a logarithmic frequency sweep refined by golden-section search.
fn hinf_by_sweep(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>, d: &DMatrix<f64>) -> f64 {
    let f = |w: f64| gain_at(a, b, c, d, w);
    let grid: Vec<f64> = (0..=4000)
        .map(|k| 10f64.powf(-4.0 + 8.0 * f64::from(k) / 4000.0))
        .collect();
    let mut best = (0.0, f(0.0));
    for (k, &w) in grid.iter().enumerate() {
        let g = f(w);
        if g > best.1 {
            best = (k as f64, g);
        }
    }
    let k = best.0 as usize;
    let (mut lo, mut hi) = (grid[k.saturating_sub(1)], grid[(k + 1).min(grid.len() - 1)]);
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..200 {
        let m1 = hi - phi * (hi - lo);
        let m2 = lo + phi * (hi - lo);
        if f(m1) > f(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    best.1.max(f(0.5 * (lo + hi))).max(f(0.0))
}

/// `min γ²` subject to the bounded-real LMI and `P ≻ 0`; returns `(γ, the solution)`.
fn bounded_real(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    margin: f64,
) -> (f64, fdid_design::sdp::Solution) {
    let (n, m, p) = (a.nrows(), b.ncols(), c.nrows());
    let mut lmi = LmiProblem::new();
    let pv = lmi.symmetric("P", n);
    let gamma2 = lmi.scalar("gamma2");
    // [AᵀP + PA, PB, Cᵀ; *, −γ²I, Dᵀ; *, *, −I] ≺ 0
    let brl = BlockMatrix::new(&[n, m, p])
        .block(0, 0, he(pv * a))
        .block(0, 1, pv * b)
        .block(0, 2, c.transpose())
        .block(1, 1, -(gamma2 * &eye(m)))
        .block(1, 2, d.transpose())
        .block(2, 2, -Expr::identity(p));
    lmi.negative_definite("bounded real", brl, margin).unwrap();
    lmi.positive_definite("P > 0", pv, margin).unwrap();
    lmi.minimize(gamma2).unwrap();
    let solution = lmi.solve(&SolveSettings::default()).unwrap();
    let gamma = solution.scalar(gamma2).unwrap().sqrt();
    (gamma, solution)
}

fn stable_3x3() -> DMatrix<f64> {
    dmatrix![
        -1.0, 2.0, 0.5;
        0.0, -2.0, 1.0;
        0.3, 0.0, -3.0
    ]
}

/// `AᵀP + PA ⪯ −m·I`, `P ⪰ m·I`.
fn lyapunov(a: &DMatrix<f64>, margin: f64) -> (LmiProblem, fdid_design::sdp::Var) {
    let mut lmi = LmiProblem::new();
    let p = lmi.symmetric("P", a.nrows());
    lmi.negative_definite("A'P + PA < 0", he(p * a), margin)
        .unwrap();
    lmi.positive_definite("P > 0", p, margin).unwrap();
    (lmi, p)
}

#[test]
fn lyapunov_feasible_for_a_stable_matrix() {
    let a = stable_3x3();
    assert!(max_real_eigenvalue(&a) < 0.0);
    let (lmi, p) = lyapunov(&a, 1e-3);
    let solution = lmi.solve(&SolveSettings::default()).unwrap();
    println!("Lyapunov 3×3: {}\n{}", solution.info, solution.verification);
    assert_eq!(solution.info.status, SolverStatus::Solved);
    assert!(solution.verification.passed());

    // Independent of the report: recompute from P.
    let pv = solution.value(p).unwrap();
    let lyap = a.transpose() * pv + pv * &a;
    assert!(lyap.symmetric_eigenvalues().max() < -1e-3 * 0.999);
    assert!(pv.symmetric_eigenvalues().min() > 1e-3 * 0.999);
    let check = solution.verification.check("A'P + PA < 0").unwrap();
    assert_eq!(check.kind, ConstraintKind::NegativeDefinite);
    assert!((check.worst - lyap.symmetric_eigenvalues().max()).abs() < 1e-9);
}

/// `min t` subject to `t ≥ 1` (solved) and a verify-only `t ≥ bound`.
fn scalar_with_verify_only(bound: f64) -> (LmiProblem, fdid_design::sdp::Var) {
    let mut lmi = LmiProblem::new();
    let t = lmi.scalar("t");
    lmi.positive_definite("t ≥ 1", Expr::from(t) - Expr::identity(1), 0.0)
        .unwrap();
    let extra = lmi
        .positive_definite("t ≥ bound", Expr::from(t) - Expr::identity(1) * bound, 0.0)
        .unwrap();
    lmi.verify_only(extra).unwrap();
    lmi.minimize(t).unwrap();
    (lmi, t)
}

#[test]
fn verify_only_constraints_are_not_solved_but_are_checked() {
    // Implied (t ≥ 0.5): clarabel never sees it, the report lists and passes it.
    let (lmi, t) = scalar_with_verify_only(0.5);
    let s = lmi.solve(&SolveSettings::default()).unwrap();
    assert!((s.scalar(t).unwrap() - 1.0).abs() < 1e-6);
    assert_eq!(
        s.info.psd_sides.len() + s.info.rows - s.info.psd_sides.len(),
        1
    );
    let check = s.verification.check("t ≥ bound").unwrap();
    assert!(check.passed && (check.worst - 0.5).abs() < 1e-6);
    // Not implied (t ≥ 2): the solve ignores it, the verification catches it.
    let (lmi, _) = scalar_with_verify_only(2.0);
    let err = lmi.solve(&SolveSettings::default()).unwrap_err();
    assert!(
        matches!(err, SdpError::VerificationFailed { .. }),
        "{err:?}"
    );
    // A constraint of another problem is refused.
    let (mut other, _) = lyapunov(&stable_3x3(), 1e-3);
    let mut lmi = LmiProblem::new();
    let x = lmi.scalar("x");
    let foreign = lmi.positive_definite("x ≥ 0", x, 0.0).unwrap();
    assert!(matches!(
        other.verify_only(foreign),
        Err(SdpError::ForeignVariable { .. })
    ));
}

#[test]
fn early_stop_returns_a_verified_near_optimal_point() {
    // min γ² of the bounded-real LMI of 1/(s² + 0.2s + 1): ‖G‖∞ = 1/(2ζ√(1 − ζ²)), ζ = 0.1.
    let a = dmatrix![0.0, 1.0; -1.0, -0.2];
    let (b, c) = (dmatrix![0.0; 1.0], dmatrix![1.0, 0.0]);
    let mut lmi = LmiProblem::new();
    let pv = lmi.symmetric("P", 2);
    let g2 = lmi.scalar("gamma2");
    let brl = BlockMatrix::new(&[2, 1, 1])
        .block(0, 0, he(pv * &a))
        .block(0, 1, pv * &b)
        .block(0, 2, c.transpose())
        .block(1, 1, -(g2 * &eye(1)))
        .block(2, 2, -Expr::identity(1));
    lmi.negative_definite("bounded real", brl, 1e-6).unwrap();
    lmi.positive_definite("P > 0", pv, 1e-6).unwrap();
    lmi.minimize(g2).unwrap();
    let exact = 1.0 / (2.0 * 0.1 * (1.0_f64 - 0.01).sqrt());
    let full = lmi.solve(&SolveSettings::default()).unwrap();
    let early = lmi
        .solve(&SolveSettings {
            early_stop: Some(EarlyStop {
                gap_rel: 1e-3,
                primal_residual: 1e-9,
                dual_residual: 1e-6,
            }),
            ..SolveSettings::default()
        })
        .unwrap();
    println!("full: {}\nearly: {}", full.info, early.info);
    assert_eq!(early.info.status, SolverStatus::CallbackTerminated);
    assert_eq!(early.info.status_label(), "stopped early");
    // (On this small problem the stop comes at clarabel's own last iteration; the turbine's
    // 24-rule (4-13) saves about a third of them.)
    assert!(early.info.iterations <= full.info.iterations);
    assert!(early.verification.passed());
    // A feasible point: an upper bound, within the stopping gap of the optimum.
    let gamma = early.scalar(g2).unwrap().sqrt();
    assert!(
        gamma >= exact * (1.0 - 1e-6) && gamma < exact * (1.0 + 1e-3),
        "{gamma}"
    );
}

#[test]
fn lyapunov_infeasible_for_an_unstable_matrix() {
    let mut a = stable_3x3();
    a[(0, 0)] = 0.5; // eigenvalue near +0.5
    assert!(max_real_eigenvalue(&a) > 0.0);
    let (lmi, _) = lyapunov(&a, 1e-3);
    let err = lmi.solve(&SolveSettings::default()).unwrap_err();
    println!("unstable A: {err}");
    assert!(matches!(err, SdpError::Infeasible { .. }), "{err:?}");
    assert!(err.to_string().starts_with("infeasible"));
}

#[test]
fn bounded_real_first_order() {
    // G(s) = 1/(s + a): ‖G‖∞ = |G(0)| = 1/a.
    for a in [0.5, 2.0, 10.0] {
        let (gamma, solution) = bounded_real(
            &dmatrix![-a],
            &dmatrix![1.0],
            &dmatrix![1.0],
            &dmatrix![0.0],
            1e-6,
        );
        let exact = 1.0 / a;
        println!(
            "1/(s+{a}): γ = {gamma:.10} (exact {exact:.10}); {}",
            solution.info
        );
        assert!(
            ((gamma - exact) / exact).abs() < 1e-4,
            "a = {a}: γ = {gamma}, exact {exact}"
        );
    }
}

#[test]
fn bounded_real_lightly_damped_second_order() {
    // G(s) = 1/(s² + 2ζs + 1): ‖G‖∞ = 1/(2ζ√(1 − ζ²)) for ζ < 1/√2.
    let zeta: f64 = 0.1;
    let a = dmatrix![0.0, 1.0; -1.0, -2.0 * zeta];
    let (b, c, d) = (dmatrix![0.0; 1.0], dmatrix![1.0, 0.0], dmatrix![0.0]);
    let exact = 1.0 / (2.0 * zeta * (1.0 - zeta * zeta).sqrt());
    let (gamma, solution) = bounded_real(&a, &b, &c, &d, 1e-6);
    let sweep = hinf_by_sweep(&a, &b, &c, &d);
    println!(
        "2nd order ζ = {zeta}: γ = {gamma:.10}, exact {exact:.10}, sweep {sweep:.10}; {}\n{}",
        solution.info, solution.verification
    );
    assert!(((sweep - exact) / exact).abs() < 1e-8);
    assert!(((gamma - exact) / exact).abs() < 1e-4);
}

#[test]
fn bounded_real_mimo_with_feedthrough_matches_a_frequency_sweep() {
    let a = dmatrix![
        -1.0, 0.5, 0.0;
        -0.5, -0.8, 1.0;
        0.0, -1.0, -2.0
    ];
    let b = dmatrix![1.0, 0.0; 0.0, 1.0; 0.5, -0.3];
    let c = dmatrix![1.0, 0.0, 1.0; 0.0, 2.0, -1.0];
    let d = dmatrix![0.1, 0.0; 0.2, -0.1];
    let (gamma, solution) = bounded_real(&a, &b, &c, &d, 1e-6);
    let sweep = hinf_by_sweep(&a, &b, &c, &d);
    println!(
        "MIMO 3-2-2: γ = {gamma:.10}, sweep {sweep:.10}; {}",
        solution.info
    );
    assert!(
        ((gamma - sweep) / sweep).abs() < 1e-4,
        "γ = {gamma}, sweep {sweep}"
    );
}

#[test]
fn luenberger_observer_with_a_full_matrix_variable() {
    // Find L with A − LC Hurwitz: He(PA − YC) ≺ 0, P ≻ 0, L = P⁻¹Y (Y = PL is n×p).
    let a = dmatrix![0.0, 1.0, 0.0; 0.0, 0.0, 1.0; 1.0, -2.0, 0.5]; // unstable
    let c = dmatrix![1.0, 0.0, 0.0];
    assert!(max_real_eigenvalue(&a) > 0.0);
    let mut lmi = LmiProblem::new();
    let p = lmi.symmetric("P", 3);
    let y = lmi.matrix("Y", 3, 1);
    lmi.negative_definite("He(PA - YC) < 0", he(p * &a - y * &c), 1e-3)
        .unwrap();
    lmi.positive_definite("P > 0", p, 1e-3).unwrap();
    // Bound P to keep the gains moderate.
    lmi.negative_definite("P < 100 I", p - Expr::constant(100.0 * eye(3)), 0.0)
        .unwrap();
    let solution = lmi.solve(&SolveSettings::default()).unwrap();
    println!("Luenberger: {}", solution.info);
    let l = solution.value(p).unwrap().clone().try_inverse().unwrap() * solution.value(y).unwrap();
    let closed = &a - &l * &c;
    println!(
        "L = {l}  max Re λ(A − LC) = {}",
        max_real_eigenvalue(&closed)
    );
    assert!(max_real_eigenvalue(&closed) < 0.0);
}

#[test]
fn equality_constrained_lyapunov_equation() {
    // AᵀP + PA + Q = 0 has the unique solution P; found here as an equality constraint.
    let a = stable_3x3();
    let q = dmatrix![2.0, 0.5, 0.0; 0.5, 1.0, 0.0; 0.0, 0.0, 3.0];
    let mut lmi = LmiProblem::new();
    let p = lmi.symmetric("P", 3);
    lmi.equal(
        "A'P + PA + Q = 0",
        he(p * &a) + Expr::constant(q.clone()),
        Expr::zeros(3, 3),
    )
    .unwrap();
    lmi.minimize(Expr::from(p).trace()).unwrap();
    let solution = lmi.solve(&SolveSettings::default()).unwrap();
    println!(
        "Lyapunov equation: {}\n{}",
        solution.info, solution.verification
    );

    // Reference: (I ⊗ Aᵀ + Aᵀ ⊗ I) vec(P) = −vec(Q).
    let n = 3;
    let at = a.transpose();
    let k = eye(n).kronecker(&at) + at.kronecker(&eye(n));
    let vec_q = DVector::from_column_slice(q.as_slice());
    let vec_p = k.lu().solve(&(-vec_q)).unwrap();
    let reference = DMatrix::from_column_slice(n, n, vec_p.as_slice());
    let got = solution.value(p).unwrap();
    println!("P = {got}reference = {reference}");
    assert!((got - &reference).amax() < 1e-6 * reference.amax());
    let trace = solution.verification.objective.unwrap();
    assert!((trace - reference.trace()).abs() < 1e-6 * reference.trace());
}

#[test]
fn corrupted_solutions_fail_verification() {
    let a = stable_3x3();
    let (lmi, p) = lyapunov(&a, 1e-3);
    let solution = lmi.solve(&SolveSettings::default()).unwrap();
    let tol = SolveSettings::default().verify;

    // Flip the sign of P: both constraints fail.
    let mut values = solution.values.clone();
    values.set(p, -solution.value(p).unwrap()).unwrap();
    let report = lmi.verify(&values, None, tol).unwrap();
    println!("P → −P:\n{report}");
    assert!(!report.passed());
    assert_eq!(report.failures().count(), 2);

    // A small perturbation that only breaks the margin of P ≻ 0.
    let pv = solution.value(p).unwrap();
    let lambda_min = pv.symmetric_eigenvalues().min();
    let mut values = solution.values.clone();
    values.set(p, pv - eye(3) * (lambda_min - 0.5e-3)).unwrap();
    let report = lmi.verify(&values, None, tol).unwrap();
    println!("P − (λ_min − m/2)·I:\n{report}");
    assert!(!report.check("P > 0").unwrap().passed);

    // A NaN fails too.
    let mut values = solution.values.clone();
    let mut bad = pv.clone();
    bad[(1, 2)] = f64::NAN;
    bad[(2, 1)] = f64::NAN;
    values.set(p, bad).unwrap();
    assert!(!lmi.verify(&values, None, tol).unwrap().passed());
}

#[test]
fn badly_scaled_problem_solves_and_verifies_with_scaling() {
    // A well-scaled system seen in coordinates x = T0 x̃ with T0 spanning 1e-4 … 1e4: A's
    // entries span 1e-8 … 1e8, like the turbine's (DESIGN.md §5).
    let a0 = stable_3x3();
    let b0 = dmatrix![1.0; 0.5; -1.0];
    let c0 = dmatrix![1.0, 1.0, 0.0];
    let t0 = DVector::from_vec(vec![1e-4, 1.0, 1e4]);
    let a = DMatrix::from_fn(3, 3, |i, j| t0[i] * a0[(i, j)] / t0[j]);
    let b = DMatrix::from_fn(3, 1, |i, j| t0[i] * b0[(i, j)]);
    let c = DMatrix::from_fn(1, 3, |i, j| c0[(i, j)] / t0[j]);
    let d = dmatrix![0.0];
    println!("A = {a}");

    // Bounded-real LMI on the badly scaled data (the H∞ norm does not depend on coordinates).
    let build = || {
        let mut lmi = LmiProblem::new();
        let p = lmi.symmetric("P", 3);
        let gamma2 = lmi.scalar("gamma2");
        let brl = BlockMatrix::new(&[3, 1, 1])
            .block(0, 0, he(p * &a))
            .block(0, 1, p * &b)
            .block(0, 2, c.transpose())
            .block(1, 1, -(gamma2 * &eye(1)))
            .block(1, 2, d.transpose())
            .block(2, 2, -Expr::identity(1));
        let c_brl = lmi.negative_definite("bounded real", brl, 1e-6).unwrap();
        let c_pos = lmi.positive_definite("P > 0", p, 1e-6).unwrap();
        lmi.minimize(gamma2).unwrap();
        (lmi, p, gamma2, c_brl, c_pos)
    };
    let (lmi, p, gamma2, c_brl, c_pos) = build();
    let exact = hinf_by_sweep(&a0, &b0, &c0, &d);

    // Without scaling the margins m·I act in badly scaled coordinates: whatever clarabel
    // returns is not the H∞ norm (a feasible but very conservative γ, or a failure). Printed,
    // not asserted: its exact form depends on the solver version.
    let unscaled = lmi.solve(&SolveSettings::default());
    match &unscaled {
        Ok(s) => println!(
            "unscaled: γ = {:.8} (sweep {exact:.8}); {}\n{}",
            s.scalar(gamma2).unwrap().sqrt(),
            s.info,
            s.verification
        ),
        Err(e) => println!("unscaled: {e}"),
    }

    // With a balancing scaling x = T x̃: P = T⁻¹P̃T⁻¹, congruences diag(T, 1, 1) and T.
    let t = balancing_scale_io(&a, &b, &c).unwrap();
    println!("balancing t = {}", t.transpose());
    let t_inv = t.map(|v| 1.0 / v);
    let one = DVector::from_element(1, 1.0);
    let mut scaling = Scaling::new(&lmi);
    scaling.symmetric(p, &t_inv).unwrap();
    scaling
        .congruence(c_brl, &stack(&[&t, &one, &one]))
        .unwrap();
    scaling.congruence(c_pos, &t).unwrap();
    let solution = lmi
        .solve_scaled(&scaling, &SolveSettings::default())
        .unwrap();
    let gamma = solution.scalar(gamma2).unwrap().sqrt();
    println!(
        "scaled: γ = {gamma:.8} (sweep {exact:.8}); {}\n{}",
        solution.info, solution.verification
    );
    assert!(solution.verification.passed());
    assert!(((gamma - exact) / exact).abs() < 1e-4);
    // The mapped-back P is in the original (badly scaled) coordinates: T P T is well scaled.
    let pv = solution.value(p).unwrap();
    let p_tilde = DMatrix::from_fn(3, 3, |i, j| t[i] * pv[(i, j)] * t[j]);
    assert!(p_tilde.symmetric_eigenvalues().min() > 0.0);
    assert!(pv[(0, 0)] > 1e3 * pv[(2, 2)]);
}

#[test]
fn shape_errors_are_reported_not_panicked() {
    let mut lmi = LmiProblem::new();
    let p = lmi.symmetric("P", 3);
    let a = eye(2);
    let err = lmi.negative_definite("bad", he(p * &a), 1e-3).unwrap_err();
    println!("{err}");
    assert!(matches!(err, SdpError::Shape { .. }));

    let err = lmi
        .negative_definite(
            "bad blocks",
            BlockMatrix::new(&[3, 1]).block(0, 1, Expr::from(p)),
            0.0,
        )
        .unwrap_err();
    println!("{err}");
    assert!(matches!(err, SdpError::Shape { .. }));

    // A non-symmetric diagonal block: P·A without its transpose.
    let err = lmi
        .negative_definite("not symmetric", p * &stable_3x3(), 1e-3)
        .unwrap_err();
    println!("{err}");
    assert!(matches!(err, SdpError::NotSymmetric { .. }));

    let err = lmi
        .positive_definite("negative margin", p, -1.0)
        .unwrap_err();
    assert!(matches!(err, SdpError::InvalidMargin { .. }));

    let mut other = LmiProblem::new();
    let q = other.symmetric("Q", 3);
    let err = lmi.positive_definite("foreign", q, 1e-3).unwrap_err();
    assert!(matches!(err, SdpError::ForeignVariable { .. }));

    assert!(matches!(
        LmiProblem::new().solve(&SolveSettings::default()),
        Err(SdpError::Empty)
    ));
}

/// Deterministic pseudo-random numbers in [−1, 1).
fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

#[test]
fn timing_at_the_size_of_the_turbine_design() {
    // Size of DESIGN.md §8's anchor (24 coupled 20×20 LMIs sharing one 10×10 P, 55 + 24·40 + 1
    // = 1016 unknowns), on generic random data: [He(PAᵢ − YᵢC), PB, Czᵀ; *, −γ²I, 0; *, *, −I]
    // with a free Yᵢ (10×4) per rule, min γ². A timing check of the infrastructure only.
    let (n, m, p, rules) = (10, 6, 4, 24);
    let mut rnd = lcg(7);
    let a0 = DMatrix::from_fn(n, n, |i, j| if i == j { -1.0 } else { 0.3 * rnd() });
    let b = DMatrix::from_fn(n, m, |_, _| rnd());
    let c = DMatrix::from_fn(4, n, |_, _| rnd());
    let cz = DMatrix::from_fn(p, n, |_, _| rnd());
    let mut lmi = LmiProblem::new();
    let pv = lmi.symmetric("P", n);
    let gamma2 = lmi.scalar("gamma2");
    for i in 0..rules {
        let ai = &a0 + DMatrix::from_fn(n, n, |_, _| 0.2 * rnd());
        let yi = lmi.matrix(&format!("Y{i}"), n, 4);
        let block = BlockMatrix::new(&[n, m, p])
            .block(0, 0, he(pv * &ai - yi * &c))
            .block(0, 1, pv * &b)
            .block(0, 2, cz.transpose())
            .block(1, 1, -(gamma2 * &eye(m)))
            .block(2, 2, -Expr::identity(p));
        lmi.negative_definite(&format!("rule {i}"), block, 1e-4)
            .unwrap();
    }
    lmi.positive_definite("P > 0", pv, 1e-4).unwrap();
    lmi.minimize(gamma2).unwrap();
    assert_eq!(lmi.unknowns(), 1016);
    let solution = lmi.solve(&SolveSettings::default()).unwrap();
    let worst = solution
        .verification
        .checks
        .iter()
        .filter(|c| c.kind == ConstraintKind::NegativeDefinite)
        .map(|c| c.worst)
        .fold(f64::NEG_INFINITY, f64::max);
    println!(
        "24 × 20×20 LMIs: γ = {:.6}; worst λ_max over rules {worst:.3e}; {}",
        solution.scalar(gamma2).unwrap().sqrt(),
        solution.info
    );
    assert!(solution.verification.passed());
}
