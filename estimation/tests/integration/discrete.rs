//! Exact discretisation (`estimation::discrete`): the matrix exponential against closed forms
//! (diagonal, nilpotent, rotation, a 2×2 with complex poles, a large-norm case that needs
//! squaring), the zero-order hold `Γ = ∫₀^Ts e^{Rτ}dτ·G` against closed forms, spectral radii,
//! time constants and the refusal of designs unusable at `Ts`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::discrete::{
    self, DiscreteError, SampleCheck, analyse_rule, expm, spectral_radius, time_constants, zoh,
};
use estimation::gains::FixedGains;
use estimation::linalg::{DEFAULT_RANK_TOLERANCE, max_abs_diff};
use estimation::{Augmented, Model};
use nalgebra::{Complex, DMatrix};

fn m(rows: usize, cols: usize, entries: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, entries)
}

fn close(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64) {
    let scale = b.amax().max(1.0);
    let diff = max_abs_diff(a, b);
    assert!(
        diff <= tol * scale,
        "difference {diff:e} > {tol:e}·{scale}\n{a}\n{b}"
    );
}

#[test]
fn expm_diagonal() {
    let a = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-3.0, 0.5, 2.0, -40.0]));
    let e = expm(&a, "A").unwrap();
    let want = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
        (-3f64).exp(),
        0.5f64.exp(),
        2f64.exp(),
        (-40f64).exp(),
    ]));
    close(&e, &want, 1e-14);
}

#[test]
fn expm_nilpotent() {
    // N³ = 0: e^N = I + N + N²/2 exactly.
    let n = m(3, 3, &[0.0, 2.0, 3.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0]);
    let want = m(3, 3, &[1.0, 2.0, 3.0 + 5.0, 0.0, 1.0, 5.0, 0.0, 0.0, 1.0]);
    close(&expm(&n, "N").unwrap(), &want, 1e-15);
}

#[test]
fn expm_rotation() {
    for &t in &[0.1, 1.0, 3.0, 25.0] {
        let a = m(2, 2, &[0.0, -t, t, 0.0]);
        let want = m(2, 2, &[t.cos(), -t.sin(), t.sin(), t.cos()]);
        close(&expm(&a, "A").unwrap(), &want, 1e-13);
    }
}

#[test]
fn expm_complex_poles() {
    // A = [[σ, ω], [−ω, σ]] has poles σ ± jω; e^{At} = e^{σt}[[cos ωt, sin ωt], [−sin ωt, cos ωt]].
    // With the thesis's poles −145 ± 96j and t = 0.01 s.
    let (s, w, t) = (-145.0, 96.0, 0.01);
    let a = m(2, 2, &[s * t, w * t, -w * t, s * t]);
    let g = (s * t).exp();
    let want = m(
        2,
        2,
        &[
            g * (w * t).cos(),
            g * (w * t).sin(),
            -g * (w * t).sin(),
            g * (w * t).cos(),
        ],
    );
    close(&expm(&a, "A").unwrap(), &want, 1e-14);
    // A similarity-transformed version (non-normal): e^{SAS⁻¹} = S e^A S⁻¹.
    let sm = m(2, 2, &[1.0, 3.0, 0.0, 2.0]);
    let si = sm.clone().try_inverse().unwrap();
    let e = expm(&(&sm * &a * &si), "SAS⁻¹").unwrap();
    close(&e, &(&sm * &want * &si), 1e-13);
}

#[test]
fn expm_large_norm_uses_squaring() {
    // ‖A‖₁ ≫ θ_13: [[a, b], [0, c]] has e^A = [[e^a, b(e^a − e^c)/(a − c)], [0, e^c]].
    let (a, b, c) = (-20.0, 300.0, -35.0);
    let mat = m(2, 2, &[a, b, 0.0, c]);
    let want = m(
        2,
        2,
        &[a.exp(), b * (a.exp() - c.exp()) / (a - c), 0.0, c.exp()],
    );
    let e = expm(&mat, "A").unwrap();
    for (x, y) in e.iter().zip(want.iter()) {
        assert!(
            (x - y).abs() <= 1e-12 * y.abs().max(1e-300),
            "{x:e} vs {y:e}"
        );
    }
}

#[test]
fn expm_refuses_bad_input() {
    assert!(matches!(
        expm(&DMatrix::zeros(2, 3), "X"),
        Err(DiscreteError::Dimension { .. })
    ));
    let mut nan = DMatrix::zeros(2, 2);
    nan[(0, 1)] = f64::NAN;
    assert!(matches!(
        expm(&nan, "X"),
        Err(DiscreteError::NonFinite { .. })
    ));
}

#[test]
fn zoh_scalar_and_integrator() {
    // ẋ = a x + g v: Φ = e^{aTs}, Γ = g (e^{aTs} − 1)/a.
    let (a, g, ts) = (-7.0, 2.0, 0.01);
    let z = zoh(&m(1, 1, &[a]), &m(1, 1, &[g]), ts).unwrap();
    assert!((z.phi[(0, 0)] - (a * ts).exp()).abs() < 1e-15);
    assert!((z.gamma[(0, 0)] - g * ((a * ts).exp() - 1.0) / a).abs() < 1e-15);
    // Double integrator (R singular): Φ = [[1, Ts], [0, 1]], Γ = [Ts²/2; Ts].
    let z = zoh(&m(2, 2, &[0.0, 1.0, 0.0, 0.0]), &m(2, 1, &[0.0, 1.0]), 0.1).unwrap();
    close(&z.phi, &m(2, 2, &[1.0, 0.1, 0.0, 1.0]), 1e-15);
    close(&z.gamma, &m(2, 1, &[0.005, 0.1]), 1e-15);
    assert!(matches!(
        zoh(&m(1, 1, &[a]), &m(1, 1, &[g]), 0.0),
        Err(DiscreteError::SampleTime { .. })
    ));
    assert!(matches!(
        zoh(&m(1, 1, &[a]), &m(2, 1, &[g, g]), 0.1),
        Err(DiscreteError::Dimension { .. })
    ));
}

#[test]
fn zoh_matches_fine_integration() {
    // Γ = ∫₀^Ts e^{Rτ}dτ G by the trapezoidal rule on 20 000 steps.
    let r = m(2, 2, &[-145.0, 96.0, -96.0, -145.0]);
    let g = m(2, 2, &[1.0, -2.0, 0.5, 3.0]);
    let ts = 0.01;
    let z = zoh(&r, &g, ts).unwrap();
    let steps = 20_000;
    let h = ts / f64::from(steps);
    let mut integral = DMatrix::zeros(2, 2);
    for k in 0..=steps {
        let w = if k == 0 || k == steps { 0.5 } else { 1.0 };
        integral += expm(&(&r * (h * f64::from(k))), "Rτ").unwrap() * (w * h);
    }
    close(&z.gamma, &(integral * &g), 1e-9);
}

#[test]
fn spectral_radius_and_time_constants() {
    let r = m(2, 2, &[-145.0, 96.0, -96.0, -145.0]);
    let ev = discrete::eigenvalues(&r, "R").unwrap();
    assert_eq!(ev.len(), 2);
    for z in &ev {
        assert!(
            (z.re + 145.0).abs() < 1e-9 && (z.im.abs() - 96.0).abs() < 1e-9,
            "{z}"
        );
    }
    let ts = 0.01;
    let rho = spectral_radius(&expm(&(&r * ts), "RTs").unwrap(), "Φ").unwrap();
    assert!((rho - (-145.0 * ts).exp()).abs() < 1e-12);
    // Explicit Euler is unstable here, exact discretisation is not.
    let euler = DMatrix::identity(2, 2) + &r * ts;
    let rho_euler = spectral_radius(&euler, "I + TsR").unwrap();
    assert!((rho_euler - ((1.0f64 - 1.45).powi(2) + 0.96f64.powi(2)).sqrt()).abs() < 1e-12);
    let (slow, fast) = time_constants(&[Complex::new(-2.0, 0.0), Complex::new(-100.0, 5.0)]);
    assert_eq!((slow, fast), (0.5, 0.01));
    assert!(time_constants(&[Complex::new(0.0, 1.0)]).0.is_infinite());
}

#[test]
fn check_refuses_unstable_and_unresolved() {
    let g = m(2, 1, &[1.0, 0.0]);
    // Hurwitz and slow: accepted at 10 ms.
    let ok = analyse_rule(&m(2, 2, &[-1.0, 2.0, 0.0, -3.0]), &g, 0.01).unwrap();
    let report = discrete::DiscreteReport {
        ts: 0.01,
        rules: vec![ok.clone()],
    };
    report.check(&SampleCheck::default()).unwrap();
    assert_eq!(report.time_constants_s(), (1.0, 1.0 / 3.0));
    // Not Hurwitz: refused with the radius.
    let bad = analyse_rule(&m(2, 2, &[0.5, 0.0, 0.0, -3.0]), &g, 0.01).unwrap();
    let report = discrete::DiscreteReport {
        ts: 0.01,
        rules: vec![ok.clone(), bad],
    };
    let err = report.check(&SampleCheck::default()).unwrap_err();
    assert!(
        matches!(err, DiscreteError::Unstable { rule: 2, .. }),
        "{err}"
    );
    let text = err.to_string();
    assert!(
        text.contains("spectral radius") && text.contains("1.005"),
        "{text}"
    );
    // Fast poles at a coarse Ts: stable, but the sample rate does not resolve them.
    let fast = m(2, 2, &[-145.0, 96.0, -96.0, -145.0]);
    let coarse = analyse_rule(&fast, &g, 0.05).unwrap();
    assert!(coarse.radius < 1.0 && coarse.euler_radius > 1.0);
    let report = discrete::DiscreteReport {
        ts: 0.05,
        rules: vec![coarse],
    };
    let err = report.check(&SampleCheck::default()).unwrap_err();
    assert!(
        matches!(err, DiscreteError::Unresolved { rule: 1, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("spectral radius"), "{err}");
    report
        .check(&SampleCheck {
            nyquist: false,
            ..SampleCheck::default()
        })
        .unwrap();
    // The same poles at 10 ms are fine.
    let fine = discrete::DiscreteReport {
        ts: 0.01,
        rules: vec![analyse_rule(&fast, &g, 0.01).unwrap()],
    };
    fine.check(&SampleCheck::default()).unwrap();
}

#[test]
fn discretise_observer_gains() {
    // The robot of section 3.3.2 with a hand-picked K_1 (R = TĀ − K_1C̄; not a designed one).
    let path = format!(
        "{}/../examples/thesis-3.3.2-flexible-joint-robot.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let model = Model::load(&path).unwrap();
    let aug = Augmented::new(&model).unwrap();
    let fixed = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    let n_bar = aug.n_bar();
    let k1 = DMatrix::from_fn(n_bar, aug.p, |i, j| if i == j { 20.0 } else { 0.0 });
    let gains = fixed.complete(&aug, &[k1]).unwrap();
    let report = discrete::discretise(&gains, 0.01).unwrap();
    assert_eq!(report.rules.len(), 1);
    let rule = &report.rules[0];
    assert_eq!(rule.phi.shape(), (n_bar, n_bar));
    assert_eq!(rule.gamma.shape(), (n_bar, aug.m + aug.p));
    close(
        &rule.phi,
        &expm(&(&gains.rules[0].r * 0.01), "RTs").unwrap(),
        1e-14,
    );
    // The y-columns of Γ are ∫e^{Rτ}dτ·K: check the first-order term Ts·K.
    let k_part = rule.gamma.columns(aug.m, aug.p).into_owned();
    close(&k_part, &(&gains.rules[0].k * 0.01), 0.2);
}

#[test]
fn lyapunov_margin_certifies_blends() {
    // Two Hurwitz vertices sharing P = I (both have negative-definite symmetric parts).
    let r1 = m(2, 2, &[-1.0, 5.0, -5.0, -2.0]);
    let r2 = m(2, 2, &[-3.0, 0.0, 0.0, -0.5]);
    let p = DMatrix::identity(2, 2);
    let phi1 = expm(&(&r1 * 0.1), "R1Ts").unwrap();
    let phi2 = expm(&(&r2 * 0.1), "R2Ts").unwrap();
    let margin = discrete::lyapunov_margin(&[&phi1, &phi2], &p).unwrap();
    assert!(margin < 0.0, "{margin}");
    // Exactly: max over i of e^{2 Re λ_max Ts} − 1 for these normal-ish matrices' sym parts.
    assert!(
        (margin - ((-2.0f64 * 0.5 * 0.1).exp() - 1.0)).abs() < 1e-12,
        "{margin}"
    );
    // An unstable vertex breaks it.
    let phi3 = expm(&(m(2, 2, &[0.2, 0.0, 0.0, -1.0]) * 0.1), "R3Ts").unwrap();
    assert!(discrete::lyapunov_margin(&[&phi1, &phi3], &p).unwrap() > 0.0);
    assert!(discrete::lyapunov_margin(&[&phi1], &DMatrix::identity(3, 3)).is_err());
}

#[test]
fn expm_agrees_with_nalgebra_on_dense_matrices() {
    // An independent implementation (nalgebra's own `exp`) on dense, non-normal matrices of
    // growing norm, including the 6×6 size of the robot's augmented state.
    for (n, scale) in [(3, 0.1), (4, 1.0), (6, 10.0), (6, 80.0)] {
        let a = DMatrix::from_fn(n, n, |i, j| {
            let x = ((i * 7 + j * 13 + 3) % 11) as f64 - 5.0;
            scale * x / 5.0 - if i == j { 2.0 * scale } else { 0.0 }
        });
        let ours = expm(&a, "A").unwrap();
        let theirs = a.clone().exp();
        let tol = 1e-10 * theirs.amax().max(1e-300);
        let diff = max_abs_diff(&ours, &theirs);
        assert!(diff <= tol, "n = {n}, scale {scale}: {diff:e} > {tol:e}");
    }
}
