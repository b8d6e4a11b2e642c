//! Golden tests: the thesis's own examples (model files in the workspace's `examples/`) must
//! give the thesis's printed `H` and `T` (to 1e-4), and the printed `R` and `K = K_1 + K_2`
//! must be consistent with (3-8)/(3-10) as computed here (`K_1` recovered from the printed `R`,
//! tolerances propagated from the printed precision).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::gains::{self, FixedGains};
use estimation::linalg::{DEFAULT_RANK_TOLERANCE, max_abs_diff};
use estimation::{Model, Verdict, analyse};
use nalgebra::DMatrix;

fn example(name: &str) -> Model {
    let path = format!("{}/../examples/{name}", env!("CARGO_MANIFEST_DIR"));
    match Model::load(&path) {
        Ok(model) => model,
        Err(e) => panic!("{e}"),
    }
}

fn m(rows: usize, cols: usize, entries: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, entries)
}

/// Half a unit in the last place of each printed entry, taking `digits` significant digits
/// (exact zeros are exact).
fn half_ulp(printed: &DMatrix<f64>, digits: i32) -> DMatrix<f64> {
    printed.map(|p| {
        if p == 0.0 {
            0.0
        } else {
            0.5 * 10f64.powi(p.abs().log10().floor() as i32 - (digits - 1))
        }
    })
}

/// Checks a printed `R` and `K` against (3-8) and (3-10): `K_1` is recovered from the printed
/// `R` through the columns `derived` where `K_1C̄` is `K_1` itself, `R` and `K = K_1 + RH` are
/// recomputed, and every entry must agree with the print to within the rounding of the print
/// (propagated through `K_1` and `RH`). Returns the entries that do not agree.
fn inconsistent_entries(
    fixed: &FixedGains,
    aug: &estimation::Augmented,
    r_printed: &DMatrix<f64>,
    k_printed: &DMatrix<f64>,
    derived: usize,
    digits: i32,
) -> (Vec<Entry>, Vec<Entry>) {
    let k1 = fixed.a1[0].columns(0, derived) - r_printed.columns(0, derived);
    let gains = fixed.complete(aug, &[k1]).unwrap();
    let r = &gains.rules[0].r;
    let k = &gains.rules[0].k;
    let u_r = half_ulp(r_printed, digits);
    let u_k = half_ulp(k_printed, digits);
    let bound_k = u_r.columns(0, derived) + &u_r * fixed.h.abs() + &u_k;
    // R = Ā_1 − K_1C̄ carries the rounding of the printed columns K_1 came from.
    assert_eq!(
        derived, aug.p,
        "K_1 is read off the first p columns, where C̄ is the identity"
    );
    let bound_r = &u_r + u_r.columns(0, derived) * aug.c_bar.abs();
    let mut bad_r = Vec::new();
    for i in 0..r.nrows() {
        for j in 0..r.ncols() {
            if (r[(i, j)] - r_printed[(i, j)]).abs() > bound_r[(i, j)] * 1.0001 + 1e-12 {
                bad_r.push((i, j));
            }
        }
    }
    let mut bad_k = Vec::new();
    for i in 0..k.nrows() {
        for j in 0..k.ncols() {
            if (k[(i, j)] - k_printed[(i, j)]).abs() > bound_k[(i, j)] * 1.0001 + 1e-12 {
                bad_k.push((i, j));
            }
        }
    }
    (bad_r, bad_k)
}

/// A (row, column) of a matrix, 0-based.
type Entry = (usize, usize);

#[rustfmt::skip]
fn robot_h() -> DMatrix<f64> {
    m(6, 2, &[
        0.8000, 0.4000,
        0.4000, 0.2000,
        -0.4000, -0.2000,
        -0.8000, -0.4000,
        0.0, 0.0,
        0.0, 0.0,
    ])
}

#[rustfmt::skip]
fn robot_t() -> DMatrix<f64> {
    m(6, 6, &[
        0.2000, -0.4000, 0.0, 0.0, 0.0, 0.0,
        -0.4000, 0.8000, 0.0, 0.0, 0.0, 0.0,
        0.4000, 0.2000, 1.0, 0.0, 0.0, 0.0,
        0.8000, 0.4000, 0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    ])
}

#[test]
fn section_3_3_2_robot_h_and_t() {
    let model = example("thesis-3.3.2-flexible-joint-robot.toml");
    assert_eq!(model.class_name(), "lipschitz");
    let aug = model.augment().unwrap();
    assert_eq!((aug.n, aug.l_f, aug.n_bar(), aug.p), (4, 1, 6, 2));
    let h = gains::h_star(&aug.c_bar, &aug.rules[0].b_d1_bar, DEFAULT_RANK_TOLERANCE).unwrap();
    let t = gains::t_matrix(&h, &aug.c_bar).unwrap();
    assert!(max_abs_diff(&h, &robot_h()) < 1e-4, "H = {h}");
    assert!(max_abs_diff(&t, &robot_t()) < 1e-4, "T = {t}");
    // (3-7): H decouples d_1.
    let residual = gains::decoupling_residual(&h, &aug.c_bar, &aug.rules[0].b_d1_bar).unwrap();
    assert!(residual < 1e-14);
    let existence = analyse(&model, DEFAULT_RANK_TOLERANCE).unwrap();
    assert!(existence.all_passed(), "{existence}");
}

#[test]
fn section_3_3_2_robot_r_and_k_consistent() {
    let model = example("thesis-3.3.2-flexible-joint-robot.toml");
    let aug = model.augment().unwrap();
    let fixed = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    #[rustfmt::skip]
    let r_printed = m(6, 6, &[
        -1595.9, -7993.9, -19.440, 0.0, 0.0, -8.6400,
        210.82, 1232.3, 38.880, 0.0, 0.0, 17.280,
        1781.0, 8875.5, 9.7200, 10.0, 0.0, 4.3200,
        -924.22, -4496.9, 17.490, 0.0, 0.0, 8.6400,
        -3540.0, -17541.0, 0.0, 0.0, 0.0, 0.0,
        -8378.3, -41513.0, 0.0, 0.0, 1.0, 0.0,
    ]);
    #[rustfmt::skip]
    let k_printed = m(6, 2, &[
        -2851.2, 5761.3,
        396.33, -910.70,
        3172.4, -6393.8,
        -1638.4, 3224.6,
        -6308.5, 12617.0,
        -14930.0, 29859.0,
    ]);
    // C̄ = [I_2 0 0]: K_1C̄ only touches columns 1–2.
    let (bad_r, bad_k) = inconsistent_entries(&fixed, &aug, &r_printed, &k_printed, 2, 5);
    assert!(
        bad_r.is_empty() && bad_k.is_empty(),
        "R {bad_r:?} K {bad_k:?}"
    );
}

#[test]
fn example_5_5_1_stochastic_robot() {
    let model = example("thesis-5.5.1-stochastic-robot.toml");
    assert_eq!(model.class_name(), "quadratic_inner_bounded + stochastic");
    let aug = model.augment().unwrap();
    assert!(aug.rules[0].w_bar.is_some());
    let fixed = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    assert!(max_abs_diff(&fixed.h, &robot_h()) < 1e-4, "H = {}", fixed.h);
    assert!(max_abs_diff(&fixed.t, &robot_t()) < 1e-4, "T = {}", fixed.t);
    #[rustfmt::skip]
    let r_printed = m(6, 6, &[
        12.86, 90.38, -19.44, 0.0, 0.0, -8.640,
        -31.00, -176.8, 38.88, 0.0, 0.0, 17.28,
        -24.05, 283.9, 9.720, 10.0, 0.0, 4.320,
        -0.9442, -422.6, 17.49, 0.0, 0.0, 8.640,
        21.49, -609.4, 0.0, 0.0, 0.0, 0.0,
        42.05, -1190.0, 0.0, 0.0, 1.0, 0.0,
    ]);
    #[rustfmt::skip]
    let k_printed = m(6, 2, &[
        60.79, -62.57,
        -119.0, 199.9,
        96.77, -242.6,
        -193.3, 334.5,
        -248.1, 496.2,
        -484.2, 968.4,
    ]);
    // Everything agrees except K(2,2): (3-10) gives 119.86 where the thesis prints 199.9
    // (a transposed digit, by the look of it).
    let (bad_r, bad_k) = inconsistent_entries(&fixed, &aug, &r_printed, &k_printed, 2, 4);
    assert!(bad_r.is_empty(), "R {bad_r:?}");
    assert_eq!(bad_k, vec![(1, 1)]);
    let mut k_corrected = k_printed.clone();
    k_corrected[(1, 1)] = 119.9;
    let (_, bad_k) = inconsistent_entries(&fixed, &aug, &r_printed, &k_corrected, 2, 4);
    assert!(bad_k.is_empty(), "K {bad_k:?}");
}

#[rustfmt::skip]
fn qib_h() -> DMatrix<f64> {
    m(7, 3, &[
        0.6429, -0.2143, 0.4286,
        -0.2143, 0.0714, -0.1429,
        0.4286, -0.1429, 0.2857,
        0.0, 0.0, 0.0,
        0.0, 0.0, 0.0,
        0.0, 0.0, 0.0,
        0.0, 0.0, 0.0,
    ])
}

#[rustfmt::skip]
fn qib_t() -> DMatrix<f64> {
    m(7, 7, &[
        0.3571, 0.2143, -0.4286, 0.0, 0.0, 0.0, -0.6429,
        0.2143, 0.9286, 0.1429, 0.0, 0.0, 0.0, 0.2143,
        -0.4286, 0.1429, 0.7143, 0.0, 0.0, 0.0, -0.4286,
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    ])
}

#[test]
fn example_5_5_2_quadratic_inner_bounded() {
    let model = example("thesis-5.5.2-quadratic-inner-bounded.toml");
    assert_eq!(model.class_name(), "quadratic_inner_bounded + stochastic");
    let aug = model.augment().unwrap();
    assert_eq!((aug.n, aug.l_f, aug.n_bar(), aug.p), (3, 2, 7, 3));
    let fixed = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    assert!(max_abs_diff(&fixed.h, &qib_h()) < 1e-4, "H = {}", fixed.h);
    assert!(max_abs_diff(&fixed.t, &qib_t()) < 1e-4, "T = {}", fixed.t);
    #[rustfmt::skip]
    let r_printed = m(7, 7, &[
        -0.7785, -227.1, -159.5, 0.0, -0.6429, 0.3571, -0.8500,
        6.350, 1094.0, -830.7, 0.0, 0.2143, 0.2143, 4.707,
        7.401, -813.1, -792.8, 0.0, -0.4286, -0.4286, 6.687,
        0.0428, -5.904, -2.080, 0.0, 0.0, 0.0, 0.0428,
        -0.9818, 100.2, 97.52, 0.0, 0.0, 0.0, -0.9818,
        -0.0644, -33.69, -11.08, 1.0, 0.0, 0.0, -0.0644,
        -3.555, 367.9, 365.5, 0.0, 1.0, 0.0, -3.555,
    ]);
    #[rustfmt::skip]
    let k_printed = m(7, 3, &[
        -19.35, -230.8, 147.7,
        -122.2, 1131.0, 754.2,
        -167.5, 870.0, 684.1,
        0.3586, 5.770, 2.347,
        20.67, -106.8, -84.39,
        2.493, 32.88, 12.70,
        79.06, -393.1, -315.1,
    ]);
    // C̄ = [I_3 0 0 0 e_1]: K_1 is read off columns 1–3 of R; column 7 of R (= −K_1 e_1)
    // is then an independent check, and it agrees.
    let (bad_r, bad_k) = inconsistent_entries(&fixed, &aug, &r_printed, &k_printed, 3, 4);
    assert!(bad_r.is_empty(), "R {bad_r:?}");
    // As printed, K(1,2) and all of row 2 of K disagree with (3-10).
    assert_eq!(bad_k, vec![(0, 1), (1, 0), (1, 1), (1, 2)]);
    // With R(2,2) = −1094 (sign) and K(1,2) = +230.8 (sign) every entry agrees.
    let mut r_corrected = r_printed.clone();
    r_corrected[(1, 1)] = -1094.0;
    let mut k_corrected = k_printed.clone();
    k_corrected[(0, 1)] = 230.8;
    let (bad_r, bad_k) = inconsistent_entries(&fixed, &aug, &r_corrected, &k_corrected, 3, 4);
    assert!(
        bad_r.is_empty() && bad_k.is_empty(),
        "R {bad_r:?} K {bad_k:?}"
    );
}

#[rustfmt::skip]
fn t_6_4_1_printed() -> DMatrix<f64> {
    m(7, 7, &[
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        -0.1, 0.2, 1.15, 0.0, 0.0, 0.0, -0.1,
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ])
}

/// Example 6.4.1's printed `T` cannot be reproduced: it is not `I − HC̄` for any `H`, and even
/// with its (7,7) entry read as 1 (which its printed `R_1`, `R_2` imply) it does not decouple
/// `B_d` as (6-4-9) requires. The `T` of (6-4-14) is computed and checked instead.
#[test]
fn example_6_4_1_t_from_6_4_14_and_the_printed_t() {
    let model = example("thesis-6.4.1-ts-fuzzy-stochastic.toml");
    assert_eq!(model.class_name(), "ts_fuzzy + stochastic");
    assert_eq!(model.rules.len(), 2);
    let fuzzy = model.fuzzy().unwrap();
    // h_1 = (1 + x_1/3)/2 for the rule at x_1 = 3 (rule 1 in the file).
    let w = fuzzy.weights(&[1.2]).unwrap();
    assert!((w[0] - (1.0 + 1.2 / 3.0) / 2.0).abs() < 1e-15);
    let aug = model.augment().unwrap();
    assert_eq!((aug.n, aug.l_f, aug.n_bar(), aug.p), (3, 2, 7, 3));
    // B_f per rule from the actuator fault on input 1: B_f1 = [B_1 0], B_f2 = [B_2 0].
    assert_eq!(model.rules[0].b_f.column(0), model.rules[0].b.column(0));
    assert_eq!(model.rules[1].b_f.column(0), model.rules[1].b.column(0));

    let fixed = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    // H* = B̄_U (C̄B̄_U)⁺ (6-4-14) with B̄_U = [0.1 0.2 −0.1 0 0 0 0]ᵀ: top block v vᵀ/‖v‖².
    #[rustfmt::skip]
    let h_top = m(3, 3, &[
        1.0 / 6.0, 1.0 / 3.0, -1.0 / 6.0,
        1.0 / 3.0, 2.0 / 3.0, -1.0 / 3.0,
        -1.0 / 6.0, -1.0 / 3.0, 1.0 / 6.0,
    ]);
    assert!(max_abs_diff(&fixed.h.rows(0, 3).into_owned(), &h_top) < 1e-14);
    assert!(fixed.h.rows(3, 4).amax() < 1e-15);
    for residual in &fixed.decoupling_residual {
        assert!(*residual < 1e-14);
    }

    let printed = t_6_4_1_printed();
    assert!(max_abs_diff(&fixed.t, &printed) > 0.5);
    // T = I − HC̄ with C̄ = [I_3 0 0 0 e_1]: column 1 of T is e_1 − H[:, 1] and column 7 is
    // e_7 − H[:, 1], so T(7,1) = −H(7,1) and T(7,7) = 1 − H(7,1). The printed T has both 0.
    assert_eq!(printed[(6, 0)], 0.0);
    assert_eq!(printed[(6, 6)], 0.0);
    let mut repaired = printed.clone();
    repaired[(6, 6)] = 1.0;
    let h_repaired = DMatrix::identity(7, 3) - repaired.columns(0, 3);
    let t_of_h = gains::t_matrix(&h_repaired, &aug.c_bar).unwrap();
    assert!(max_abs_diff(&t_of_h, &repaired) < 1e-15);
    // …but it does not decouple d: (I − HC̄)B̄_d ≠ 0 (its first entry is 0.1).
    let residual = gains::decoupling_residual(&h_repaired, &aug.c_bar, &aug.rules[0].b_d1_bar);
    assert!(residual.unwrap() > 0.05);
    // The printed R_1, R_2 were computed with that T: their columns 4–6 (untouched by L_i1C̄)
    // are T·Ā_i there: R_1 = 10⁴·[…, 10⁻⁴ e_6, (−10⁻⁵ e_3 + 10⁻⁴ e_7), (10⁻⁴, 5·10⁻⁵, 0, …)].
    let r1_cols = m(
        7,
        3,
        &[
            0.0, 0.0, 1.0, 0.0, 0.0, 0.5, 0.0, -0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 1.0, 0.0,
        ],
    );
    let r2_cols = m(
        7,
        3,
        &[
            0.0, 0.0, 0.4, 0.0, 0.0, 1.0, 0.0, -0.1, 0.16, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 1.0, 0.0,
        ],
    );
    for (rule, printed_cols) in [(0, r1_cols), (1, r2_cols)] {
        let with_printed_t = (&repaired * &aug.rules[rule].a_bar)
            .columns(3, 3)
            .into_owned();
        assert!(
            max_abs_diff(&with_printed_t, &printed_cols) < 1e-12,
            "rule {rule}"
        );
        let with_h_star = fixed.a1[rule].columns(3, 3).into_owned();
        assert!(max_abs_diff(&with_h_star, &printed_cols) > 0.1);
    }

    let existence = analyse(&model, DEFAULT_RANK_TOLERANCE).unwrap();
    assert!(existence.all_passed(), "{existence}");
    assert_eq!(
        existence
            .conditions
            .iter()
            .filter(|c| c.verdict == Verdict::Pass)
            .count(),
        7
    );
}
