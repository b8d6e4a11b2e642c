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
    assert!(d.verification.max_re_r.iter().all(|m| *m < 0.0));
    let g_min = d.gamma_min.unwrap();
    assert!((d.gamma.unwrap() / g_min - 1.01).abs() < 1e-9);
    // Fixed γ slightly above the minimum is feasible, below is not.
    assert!(design_4_13(&model, &fixed(g_min * 1.05)).is_ok());
    assert!(matches!(
        design_4_13(&model, &fixed(g_min * 0.8)),
        Err(DesignError::Infeasible { .. })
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

#[test]
fn example_5_5_2_is_not_accepted_with_an_unstable_r() {
    // γ̄ = 9 (the thesis prints τ = 82.12 for it). With ρ₁ = −7, (5-3-14) alone admits an
    // unstable R (max Re λ ≈ +0.08 was observed); with the added he(PR) ≺ 0 clarabel ends in
    // NumericalError / infeasibility. Either way no design with a non-Hurwitz R comes out.
    let model = example("thesis-5.5.2-quadratic-inner-bounded.toml");
    for opts in [fixed(9.0), DesignOptions::default()] {
        match design_5_3_14(&model, &opts) {
            Ok(d) => {
                report(&d);
                assert!(d.verification.max_re_r.iter().all(|m| *m < 0.0));
            }
            Err(e) => {
                eprintln!("5.5.2: {e}");
                assert!(matches!(
                    e,
                    DesignError::Infeasible { .. } | DesignError::Verification { .. }
                ));
            }
        }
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
            // Observed: the robot plant is infeasible for every β tried (even a = 0.1,
            // γ minimised), the 5.5.2 plant is feasible for β = 1.2 and not for β = 2.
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
