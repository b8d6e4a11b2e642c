//! Thesis section 7.4: the stochastic drive train (7-4-1) and its joint observer-controller
//! design with (6-1-21)/(6-1-22), `K = 0`, `γ₁ = 10`, `γ₂ = 5`.
//!
//! What these tests establish (numbers printed with `--nocapture`):
//!
//! * The model file `examples/drivetrain-stochastic-model.toml` is the generator's text for the
//!   benchmark parameters, and its `A`, `B` equal the thesis's printed block (Appendix 1).
//! * `γ₁ = 10`, `γ₂ = 5` cannot be met by any observer: (6-1-21) contains, as a principal
//!   submatrix, the bounded-real inequality of `(A, [B_d1 B_d2], C)` (rows `x`, `d_1`, `d_2`;
//!   the other terms there are positive semidefinite), so `‖C(sI − A)⁻¹B_di‖_∞ < γ_i` is
//!   necessary; with `K = 0` the DC gains alone are 7388 (`d_1`) and 1101 (`d_2`).
//! * The thesis's printed `L_1` (5×2: the augmented state `x̄ = [ω_r ω_g θ_Δ ḟ f]` of (6-1-2),
//!   `n̄ = n + 2l_f = 5`) gives an `R` (6-1-6) with eigenvalues in the right half-plane under
//!   every reading tried (either column of `B_d` decoupled or none, `[ḟ f]` or `[f ḟ]`, either
//!   sign), so it cannot satisfy (6-1-22).
//! * With the printed `W`, clarabel finds no answer (and no certificate) for any `β` or disk
//!   tried; the LMIs are solved with `W` scaled by 0.5 (the shipped gains: `β = 2`, every
//!   eigenvalue of `R` in `|s + 150| < 150`, `γ` minimised), which the noise of the error
//!   dynamics (6-1-9), `TW̄x dw`, makes the limit (as for the 5.5.1 robot in
//!   `thesis_lmis.rs`). Before the joint scaling of `design_6_1_21` (states balanced, the
//!   fault sized to unit gain into the plant, the Lyapunov level set by the output Gramian)
//!   clarabel stopped with `NumericalError`/`InsufficientProgress` even for `W = 0`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::Model;
use estimation::discrete::{self, SampleCheck};
use estimation::gains::FixedGains;
use estimation::gains_file::{GainsFile, Value, model_hash};
use estimation::{Augmented, DecouplingBasis};
use fdid_design::lmis::{
    self, ClassParams, Design, DesignError, DesignOptions, Disk, Gamma, THESIS_7_4_B_D,
    THESIS_7_4_GAMMAS,
};
use fdid_design::turbine_ts::TurbineParams;
use nalgebra::DMatrix;

const TS: f64 = 0.01;
/// The shipped design's options (examples/README.md).
const BETA: f64 = 2.0;
const NOISE_SCALE: f64 = 0.5;
const DISK: Disk = Disk {
    centre: -150.0,
    radius: 150.0,
};

fn model_path() -> String {
    format!(
        "{}/../examples/drivetrain-stochastic-model.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn shipped_model() -> Model {
    Model::load(model_path()).unwrap_or_else(|e| panic!("{e}"))
}

fn k_zero() -> DMatrix<f64> {
    DMatrix::zeros(2, 3)
}

fn options(gamma: Gamma, disk: Option<Disk>) -> DesignOptions {
    let (gamma1, gamma2) = THESIS_7_4_GAMMAS;
    DesignOptions {
        gamma,
        disk,
        extra: ClassParams {
            gamma1,
            gamma2,
            ..ClassParams::default()
        },
        ..DesignOptions::default()
    }
}

fn with_noise(model: &Model, k: f64) -> Model {
    let mut m = model.clone();
    for rule in &mut m.rules {
        rule.w = rule.w.as_ref().map(|w| w * k);
    }
    m
}

/// The printed `L_1` of section 7.4.
fn printed_l1() -> DMatrix<f64> {
    DMatrix::from_row_slice(
        5,
        2,
        &[
            539.86, -2271.4, -1618.7, 6827.8, 229.79, -1047.9, -14181.0, 24558.0, 11792.0, 25226.0,
        ],
    )
}

fn report(label: &str, d: &Design) {
    eprintln!(
        "{label}: γ factor s = {:?} (γ_min {:?}; γ₁ = 10·s, γ₂ = 5·s), λ(R) = {:?}, time \
         constants {:?} s, worst LMI eigenvalue {:.3e}, λ_min(P̄) {:.3e}, clarabel {:?} {} it.",
        d.gamma,
        d.gamma_min,
        d.verification.r_eigenvalues,
        d.time_constants_s,
        d.verification.worst_lmi_eigenvalue(),
        d.verification.p_min_eigenvalue,
        d.info.status,
        d.info.iterations
    );
}

/// The shipped model file is the generator's output (regenerate it with
/// `FDID_REGENERATE=1 cargo test -p fdid-design --test integration drivetrain_stochastic::`).
#[test]
fn model_file_is_generated_from_the_turbine_parameters() {
    let text = lmis::drivetrain_7_4_toml(&TurbineParams::BENCHMARK);
    if std::env::var_os("FDID_REGENERATE").is_some() {
        std::fs::write(model_path(), &text).unwrap();
    }
    let shipped = std::fs::read_to_string(model_path()).unwrap();
    assert_eq!(
        shipped, text,
        "examples/drivetrain-stochastic-model.toml differs from the generator: regenerate it"
    );
    let built = lmis::drivetrain_7_4_model(&TurbineParams::BENCHMARK).unwrap();
    assert_eq!(model_hash(&built), model_hash(&shipped_model()));
}

/// `A`, `B` against the thesis's printed numbers (the `A_1` block of Appendix 1 and
/// `B = [1/J_r 0; 0 −1/J_g; 0 0]`), `B_f`, `B_d`, `W`; the plant's modes.
#[test]
fn model_matches_the_thesis() {
    let m = shipped_model();
    let r = &m.rules[0];
    // (entry, printed value, half a unit of its last printed digit)
    let printed = [
        ((0, 1), 1.484e-7, 5e-11),
        ((0, 2), -49.0909, 5e-5),
        ((1, 0), 0.0203, 5e-5),
        ((1, 1), -0.1171, 5e-5),
        ((1, 2), 7.0688e4, 0.5),
        ((2, 0), 1.0, 0.0),
        ((2, 1), -0.0105, 5e-5),
    ];
    for ((i, j), v, half_unit) in printed {
        assert!(
            (r.a[(i, j)] - v).abs() <= half_unit,
            "A[{i},{j}] = {:e}, printed {v:e}",
            r.a[(i, j)]
        );
    }
    assert!((r.a[(0, 0)] + 1.4229e-5).abs() < 1e-9);
    assert!((r.b[(0, 0)] - 1.0 / 55e6).abs() < 1e-15);
    assert!((r.b[(1, 1)] + 1.0 / 390.0).abs() < 1e-15);
    assert_eq!(r.b_f.column(0), r.b.column(1));
    assert!(m.d_f.iter().all(|&v| v == 0.0));
    for (i, row) in THESIS_7_4_B_D.iter().enumerate() {
        assert_eq!(r.b_d1[(i, 0)], row[0]);
        assert_eq!(r.b_d2[(i, 0)], row[1]);
        assert_eq!(r.b_d2[(i, 1)], row[2]);
    }
    let w = r.w.as_ref().unwrap();
    assert_eq!([w[(0, 0)], w[(1, 1)], w[(2, 2)]], lmis::THESIS_7_4_W);
    let eig = r.a.clone().complex_eigenvalues();
    eprintln!("λ(A) = {eig}");
    // Rigid-body mode −0.0072 1/s, torsional mode −0.055 ± 28.2j.
    assert!(eig.iter().all(|e| e.re < 0.0));
    assert!(eig.iter().any(|e| (e.im.abs() - 28.16).abs() < 0.05));
}

/// `γ₁ = 10`, `γ₂ = 5` violate the bounded-real lemma of the plant part of (6-1-21), and the
/// solver certifies (6-1-21)/(6-1-22) infeasible there.
#[test]
fn thesis_gammas_are_infeasible() {
    let m = shipped_model();
    let r = &m.rules[0];
    let a_inv = r.a.clone().try_inverse().unwrap();
    let dc1 = (&r.c * &a_inv * &r.b_d1).norm();
    let dc2 = (&r.c * &a_inv * &r.b_d2).singular_values().max();
    eprintln!("DC gains: d_1 → y {dc1:.1}, d_2 → y {dc2:.1}");
    let (g1, g2) = THESIS_7_4_GAMMAS;
    assert!(dc1 > 100.0 * g1 && dc2 > 100.0 * g2);
    // No answer at the thesis's levels (clarabel may or may not find the certificate).
    for disk in [None, Some(DISK)] {
        let err = lmis::design_6_1_21(&m, &k_zero(), BETA, &options(Gamma::Fixed(1.0), disk))
            .unwrap_err();
        eprintln!("γ₁ = 10, γ₂ = 5, disk {disk:?}: {err}");
        assert!(
            matches!(
                err,
                DesignError::Infeasible { .. } | DesignError::NotSolved { .. }
            ),
            "{err}"
        );
    }
}

/// The printed `L_1` gives a non-Hurwitz `R` under every reading of the thesis tried.
#[test]
fn printed_l1_is_not_a_stable_observer() {
    let m = shipped_model();
    let b_d = DMatrix::from_fn(3, 3, |i, j| THESIS_7_4_B_D[i][j]);
    for decoupled in [Some(0), Some(1), Some(2), None] {
        let mut v = m.clone();
        let rule = &mut v.rules[0];
        match decoupled {
            Some(c) => {
                rule.b_d1 = b_d.columns(c, 1).into_owned();
                let others: Vec<usize> = (0..3).filter(|&j| j != c).collect();
                rule.b_d2 = b_d.select_columns(&others);
            }
            None => {
                rule.b_d1 = DMatrix::zeros(3, 0);
                rule.b_d2 = b_d.clone();
            }
        }
        let aug = Augmented::new(&v).unwrap();
        let fixed = FixedGains::new(
            &aug,
            DecouplingBasis::of(&aug, 1e-9).unwrap().h_particular(),
        )
        .unwrap();
        for swap in [false, true] {
            for sign in [1.0, -1.0] {
                let mut l1 = printed_l1() * sign;
                if swap {
                    l1.swap_rows(3, 4);
                }
                let r = &fixed.a1[0] - &l1 * &aug.c_bar;
                let max_re = r
                    .complex_eigenvalues()
                    .iter()
                    .map(|e| e.re)
                    .fold(f64::NEG_INFINITY, f64::max);
                eprintln!(
                    "B_d1 = column {decoupled:?}, rows 4/5 swapped {swap}, sign {sign}: \
                     max Re λ(R) = {max_re:.1}"
                );
                assert!(max_re > 100.0);
            }
        }
    }
    // And the shipped reading (column 1 decoupled) cannot be certified.
    let r = lmis::verify_6_1_21(
        &m,
        &k_zero(),
        BETA,
        &printed_l1(),
        &options(Gamma::Minimize, None),
    );
    assert!(r.is_err());
}

/// With the printed `W` no `β` in the thesis's range gives an answer; with `W × 0.5` the
/// design (the shipped options) is found and verified, and runs at `Ts = 0.01 s`.
#[test]
fn design_with_half_the_noise() {
    let m = shipped_model();
    for beta in [2.0, 5.0] {
        let r = lmis::design_6_1_21(&m, &k_zero(), beta, &options(Gamma::Minimize, Some(DISK)));
        eprintln!("W × 1, β = {beta}: {:?}", r.as_ref().map(|d| d.gamma));
        assert!(
            matches!(
                r,
                Err(DesignError::NotSolved { .. } | DesignError::Infeasible { .. })
            ),
            "W × 1, β = {beta}: solved after all? update examples/README.md"
        );
    }
    let half = with_noise(&m, NOISE_SCALE);
    let d = lmis::design_6_1_21(
        &half,
        &k_zero(),
        BETA,
        &options(Gamma::Minimize, Some(DISK)),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    report("W × 0.5, β = 2, disk", &d);
    assert!(d.verification.passed);
    let theta_l = 0.054_957;
    for (re, im) in &d.verification.r_eigenvalues[0] {
        assert!(*re < -BETA * theta_l * (1.0 - 1e-4), "λ(R) = {re} + {im}j");
        assert!((re - DISK.centre).hypot(*im) < DISK.radius);
    }
    // The minimised factor is at least the bounded-real bound 7388/10.
    let s = d.gamma.unwrap();
    assert!(s > 738.0 && s < 2e4, "s = {s}");
    let report = discrete::discretise(&d.gains, TS).unwrap();
    assert!(report.max_radius() < 1.0);
    report.check(&SampleCheck::default()).unwrap();
    eprintln!("L_1 = {}", d.gains.rules[0].k1);
}

/// The shipped gains (`fdid-design --method joint-6-1-21 …`, examples/README.md): the model's
/// hash, the recorded options, `R` rebuilt from `H` and `L_1`, and a new certificate of
/// (6-1-21)/(6-1-22) for `W × noise_scale` with only `P, Q, P̄, Q̄` free. The design's own
/// certificate is at the recorded factor `s`; with `L_1` fixed clarabel stops without an
/// answer (`NumericalError`) up to about `1.01·s` and certifies `1.5·s` (measured).
#[test]
fn shipped_gains_match_the_model_and_verify() {
    let path = format!(
        "{}/../examples/drivetrain-stochastic-gains.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let model = shipped_model();
    let file = GainsFile::load_for(&text, &path, &model).unwrap_or_else(|e| panic!("{e}"));
    let number = |key: &str| match file.options.get(key) {
        Some(Value::Number(v)) => *v,
        other => panic!("option {key}: {other:?}"),
    };
    assert_eq!(
        file.options.get("method"),
        Some(&Value::Text("joint-6-1-21".into()))
    );
    assert_eq!(number("beta"), BETA);
    assert_eq!(number("noise_scale"), NOISE_SCALE);
    assert_eq!(number("gamma1"), THESIS_7_4_GAMMAS.0);
    assert_eq!(number("gamma2"), THESIS_7_4_GAMMAS.1);
    assert_eq!(
        file.options.get("disk"),
        Some(&Value::Numbers(vec![DISK.centre, DISK.radius]))
    );
    let aug = model.augment().unwrap();
    let l1 = file.rules[0].k1.clone();
    let gains = FixedGains::new(&aug, file.h.clone())
        .unwrap()
        .complete(&aug, std::slice::from_ref(&l1))
        .unwrap();
    assert!((&gains.rules[0].r - &file.rules[0].r).amax() <= 1e-9 * file.rules[0].r.amax());
    let gamma = file.gamma.unwrap();
    let checked = lmis::verify_6_1_21(
        &with_noise(&model, NOISE_SCALE),
        &k_zero(),
        BETA,
        &l1,
        &options(Gamma::Fixed(gamma * 1.5), Some(DISK)),
    )
    .unwrap_or_else(|e| panic!("the shipped L_1 fails (6-1-21) at s = {gamma}·1.5: {e}"));
    assert!(checked.verification.passed);
    assert_eq!(file.discrete.as_ref().unwrap().ts, TS);
    let report = discrete::discretise(&gains, TS).unwrap();
    assert!(report.max_radius() < 1.0);
}
