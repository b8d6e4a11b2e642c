//! Existence analysis on small hand-made systems, one per failing rank condition: the analysis
//! must name the condition that fails (and only conditions that really fail).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::analysis::{ConditionId, Verdict};
use estimation::gains::{DecouplingBasis, FixedGains, GainError};
use estimation::linalg::DEFAULT_RANK_TOLERANCE;
use estimation::{Existence, Model, analyse};

fn model(text: &str) -> Model {
    match Model::from_toml_str(text, "hand-made.toml") {
        Ok(m) => m,
        Err(e) => panic!("{e}"),
    }
}

fn existence(text: &str) -> Existence {
    analyse(&model(text), DEFAULT_RANK_TOLERANCE).unwrap()
}

fn failed(e: &Existence) -> Vec<(ConditionId, Option<usize>)> {
    e.failures().map(|c| (c.id, c.rule)).collect()
}

#[test]
fn decoupled_inputs_without_full_column_rank() {
    // Two copies of the same disturbance direction.
    let e = existence(
        r#"
[system]
A = [[-1.0, 0.0], [0.0, -2.0]]
C = [[1.0, 0.0], [0.0, 1.0]]
[unknown_inputs]
B_d1 = [[1.0, 2.0], [1.0, 2.0]]
"#,
    );
    // Dependent columns also break (ii) (rank 3 < 4 columns) and (iii) (rank < n + l_d1 for
    // every s).
    assert_eq!(
        failed(&e),
        vec![
            (ConditionId::DecoupledFullColumnRank, None),
            (ConditionId::Theorem311II, None),
            (ConditionId::Theorem311III, None),
        ]
    );
    let c = e
        .condition(ConditionId::DecoupledFullColumnRank, None)
        .unwrap();
    assert_eq!((c.found, c.required), (Some(1), Some(2)));
    assert!(
        c.to_string()
            .starts_with("[FAIL] section 3.1.1: B_d1 is of full column rank")
    );
    // (i) holds: both ranks are 1.
    assert_eq!(
        e.condition(ConditionId::Theorem311I, None).unwrap().verdict,
        Verdict::Pass
    );
}

#[test]
fn condition_i_fails_when_the_disturbance_is_invisible() {
    // C·B_d1 = 0: the disturbance enters a state the output does not see directly.
    let text = r#"
[system]
A = [[0.0, 1.0], [-1.0, -1.0]]
C = [[1.0, 0.0]]
[unknown_inputs]
B_d1 = [[0.0], [1.0]]
"#;
    let e = existence(text);
    assert_eq!(failed(&e), vec![(ConditionId::Theorem311I, None)], "{e}");
    let c = e.condition(ConditionId::Theorem311I, None).unwrap();
    assert_eq!((c.found, c.required), (Some(0), Some(1)));
    assert!(c.reason.contains("rank(C B_d1) = 0, rank(B_d1) = 1"), "{c}");
    let iii = e.condition(ConditionId::Theorem311III, None).unwrap();
    assert_eq!(iii.verdict, Verdict::NotEvaluated);
    assert!(!e.all_passed());
    // H* of (3-12) does not exist, and the error says why.
    let aug = model(text).augment().unwrap();
    let err = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap_err();
    assert!(matches!(
        err,
        GainError::RankDeficient {
            rank: 0,
            cols: 1,
            ..
        }
    ));
    let err = estimation::h_star(&aug.c_bar, &aug.rules[0].b_d1_bar, DEFAULT_RANK_TOLERANCE)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("(3-12)") && err.contains("theorem 3.1.1 (i)"),
        "{err}"
    );
}

#[test]
fn condition_ii_fails_with_too_few_outputs() {
    // One output, one fault, one decoupled input: [A B_f B_d1; C D_f 0] is 3×4.
    let e = existence(
        r#"
[system]
A = [[-1.0, 1.0], [0.0, -2.0]]
B = [[0.0], [1.0]]
C = [[1.0, 0.0]]
[[fault]]
kind = "actuator"
input = 1
[unknown_inputs]
B_d1 = [[1.0], [0.0]]
"#,
    );
    assert_eq!(failed(&e), vec![(ConditionId::Theorem311II, None)], "{e}");
    let c = e.condition(ConditionId::Theorem311II, None).unwrap();
    assert_eq!((c.found, c.required), (Some(3), Some(4)));
    assert!(c.reason.contains("needs p ≥ l_f + l_d1, but p = 1"), "{c}");
}

#[test]
fn condition_ii_fails_on_an_unobservable_integrator() {
    // x_1 is an integrator nobody sees: [A; C] has a zero column (an invariant zero at s = 0).
    let e = existence(
        r#"
[system]
A = [[0.0, 0.0], [0.0, -1.0]]
C = [[0.0, 1.0]]
"#,
    );
    assert_eq!(failed(&e), vec![(ConditionId::Theorem311II, None)], "{e}");
    assert_eq!(
        e.condition(ConditionId::Theorem311II, None).unwrap().found,
        Some(1)
    );
}

#[test]
fn condition_iii_is_deferred_with_a_pencil_holding_the_zero() {
    // (s − 2)/((s + 1)(s + 3)) from d_1 to y: an unstable invariant zero at s = 2.
    let text = r#"
[system]
A = [[0.0, 1.0], [-3.0, -4.0]]
C = [[-2.0, 1.0]]
[unknown_inputs]
B_d1 = [[0.0], [1.0]]
"#;
    let e = existence(text);
    assert!(!e.any_failed(), "{e}");
    let iii = e.condition(ConditionId::Theorem311III, None).unwrap();
    assert_eq!(iii.verdict, Verdict::Deferred);
    assert!(
        iii.to_string().contains("1 finite invariant zero(s)"),
        "{iii}"
    );
    let pencil = &e.pencils[0];
    assert_eq!(pencil.zero_count(), 1);
    // What the design crate will do with LAPACK: eigenvalues of (N, M), here M = I.
    let zeros = pencil.n.clone().complex_eigenvalues();
    assert!((zeros[0].re - 2.0).abs() < 1e-12 && zeros[0].im.abs() < 1e-12);
}

#[test]
fn pencil_with_several_zeros_and_extra_outputs() {
    // n = 4, p = 2, l_d1 = 1. States 3 and 4 form a block the outputs and d_1 never reach:
    // its eigenvalues −5 ± 2j are unobservable modes, hence invariant zeros of (A, B_d1, C).
    let text = r#"
[system]
A = [
    [-1.0, 1.0, 0.0, 0.0],
    [0.0, -2.0, 0.0, 0.0],
    [1.0, 0.0, -5.0, 2.0],
    [0.0, 1.0, -2.0, -5.0],
]
C = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]
[unknown_inputs]
B_d1 = [[0.0], [1.0], [0.0], [0.0]]
"#;
    let e = existence(text);
    let pencil = &e.pencils[0];
    assert_eq!(pencil.zero_count(), 2, "{e}");
    assert!(pencil.invariance_residual < 1e-12);
    let mut zeros: Vec<(f64, f64)> = pencil
        .n
        .clone()
        .complex_eigenvalues()
        .iter()
        .map(|z| (z.re, z.im))
        .collect();
    zeros.sort_by(|a, b| a.1.total_cmp(&b.1));
    assert!(
        (zeros[0].0 + 5.0).abs() < 1e-10 && (zeros[0].1 + 2.0).abs() < 1e-10,
        "{zeros:?}"
    );
    assert!(
        (zeros[1].0 + 5.0).abs() < 1e-10 && (zeros[1].1 - 2.0).abs() < 1e-10,
        "{zeros:?}"
    );
    // The rectangular pencil loses rank there.
    let (m, n) = (&pencil.rectangular_m, &pencil.rectangular_n);
    assert_eq!(m.shape(), (6, 5));
    let s = nalgebra::Complex::new(-5.0, 2.0);
    let p =
        m.map(|x| nalgebra::Complex::new(x, 0.0)) * s - n.map(|x| nalgebra::Complex::new(x, 0.0));
    let sv = p.svd(false, false).singular_values;
    assert!(sv.min() < 1e-10, "{sv}");
}

const TS_HEADER: &str = r#"
[system]
C = [[1.0, 0.0]]
[nonlinearity]
class = "ts_fuzzy"
[ts_fuzzy]
[[ts_fuzzy.premise]]
name = "v"
grid = [0.0, 1.0]
"#;

#[test]
fn assumption_4_1_1_fails_when_rules_decouple_different_directions() {
    // Rule 1 decouples e_1, rule 2 decouples e_2; one output cannot see both.
    let text = format!(
        "{TS_HEADER}{}",
        r#"
[[ts_fuzzy.rule]]
A = [[-1.0, 1.0], [0.0, -2.0]]
B_d1 = [[1.0], [0.0]]
[[ts_fuzzy.rule]]
A = [[-1.0, 1.0], [0.0, -3.0]]
B_d1 = [[0.0], [1.0]]
"#
    );
    let e = existence(&text);
    let failures = failed(&e);
    assert_eq!(
        failures.first(),
        Some(&(ConditionId::Assumption411, None)),
        "{e}"
    );
    let c = e.condition(ConditionId::Assumption411, None).unwrap();
    assert_eq!((c.found, c.required), (Some(1), Some(2)));
    let err = DecouplingBasis::of(&model(&text).augment().unwrap(), DEFAULT_RANK_TOLERANCE)
        .unwrap_err()
        .to_string();
    assert!(err.contains("assumption 4.1.1"), "{err}");
}

#[test]
fn assumption_4_1_2_fails_in_one_rule_only() {
    // Rule 2 has an unobservable integrator in x_2 (column 2 of [A_2; C] is zero).
    let e = existence(&format!(
        "{TS_HEADER}{}",
        r#"
[[ts_fuzzy.rule]]
A = [[-1.0, 1.0], [0.0, -2.0]]
[[ts_fuzzy.rule]]
A = [[-1.0, 0.0], [0.0, 0.0]]
"#
    ));
    assert_eq!(
        failed(&e),
        vec![(ConditionId::Assumption412, Some(1))],
        "{e}"
    );
    assert!(
        e.to_string().contains("[FAIL] assumption 4.1.2 (rule 2)"),
        "{e}"
    );
    // Rule 2's zero at s = 0 is left to (ii); (iii) sees one zero there, deferred.
    assert_eq!(
        e.condition(ConditionId::Assumption413, Some(1))
            .unwrap()
            .verdict,
        Verdict::Deferred
    );
}

#[test]
fn general_h_for_a_given_n() {
    // (4-12): any N keeps the decoupling (I − HC̄)B̄_d1 = 0.
    let m = model(
        r#"
[system]
A = [[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]]
C = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
[[fault]]
kind = "sensor"
output = 3
[unknown_inputs]
B_d1 = [[1.0], [2.0], [0.0]]
"#,
    );
    let aug = m.augment().unwrap();
    let basis = DecouplingBasis::of(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    let n = nalgebra::DMatrix::from_fn(aug.n_bar(), aug.p, |i, j| (i as f64) - 0.5 * (j as f64));
    let h = basis.h(&n).unwrap();
    let fixed = FixedGains::new(&aug, h.clone()).unwrap();
    assert!(fixed.decoupling_residual[0] < 1e-13);
    // F and G of theorem 4.1: T = F − N G C̄.
    let t = estimation::gains::t_matrix(&h, &aug.c_bar).unwrap();
    let t_theorem = &basis.f - &n * &basis.g * &aug.c_bar;
    assert!((t - t_theorem).amax() < 1e-13);
    // With N = 0, (4-12) is (3-12).
    let h_star = estimation::h_star(&aug.c_bar, &aug.rules[0].b_d1_bar, DEFAULT_RANK_TOLERANCE);
    assert!((basis.h_particular() - h_star.unwrap()).amax() < 1e-14);
    assert!(basis.h(&nalgebra::DMatrix::zeros(2, 2)).is_err());
}

#[test]
fn analyse_refuses_an_inconsistent_code_built_model() {
    let mut m = model("[system]\nA = [[-1.0]]\nC = [[1.0]]\n");
    m.rules[0].b_d1 = nalgebra::DMatrix::zeros(3, 1);
    let err = analyse(&m, DEFAULT_RANK_TOLERANCE).unwrap_err();
    assert!(
        err.to_string().contains("`B_d1` is 3×1 but `A` is 1×1"),
        "{err}"
    );
    assert!(m.augment().is_err());
}
