//! The runtime observer (`estimation::runtime::observer`): fault estimation on a simulated
//! turbine plant, the blend against a direct evaluation of (4-4), the shipped turbine files,
//! refused inputs, refused gains files and divergence.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::discrete;
use estimation::gains::FixedGains;
use estimation::gains_file::{GainsFile, GainsFileError};
use estimation::linalg::DEFAULT_RANK_TOLERANCE;
use estimation::model::MembershipError;
use estimation::runtime::observer::{
    DEFAULT_STATE_BOUND, Diverging, ObserverError, RuntimeObserver, Signal, StepError,
};
use estimation::{Augmented, Model};
use nalgebra::{DMatrix, DVector};

const TS: f64 = 0.01;

/// `(u, y, μ, the error expected)`.
type BadSample<'a> = (&'a [f64], &'a [f64], &'a [f64], StepError);

fn examples() -> String {
    format!("{}/../examples", env!("CARGO_MANIFEST_DIR"))
}

fn turbine() -> (Model, GainsFile) {
    let model = Model::load(format!("{}/turbine-ts-model.toml", examples())).unwrap();
    let text = std::fs::read_to_string(format!("{}/turbine-gains.toml", examples())).unwrap();
    let gains = GainsFile::load_for(&text, "turbine-gains.toml", &model).unwrap();
    (model, gains)
}

/// The two-rule T-S example 6.4.1 with a non-zero feedthrough `D` (to exercise `ỹ = y − Du`
/// of (3-4)) and gains from `H*` and a hand-picked `K_1` per rule (not a designed one: the
/// rules then have different `Φ_i`, `Γ_i`, which is what the blend test needs), discretised
/// at 10 ms.
fn two_rule() -> (Model, GainsFile) {
    let path = format!("{}/thesis-6.4.1-ts-fuzzy-stochastic.toml", examples());
    let mut model = Model::load(path).unwrap();
    model.d = DMatrix::from_row_slice(3, 1, &[0.3, -0.2, 0.1]);
    model.validate().unwrap();
    let aug = Augmented::new(&model).unwrap();
    let fixed = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    let k1: Vec<_> = (0..aug.rules.len())
        .map(|r| {
            DMatrix::from_fn(aug.n_bar(), aug.p, |i, j| {
                if i == j {
                    2.0 + r as f64
                } else {
                    0.05 * (i + j + r) as f64
                }
            })
        })
        .collect();
    let gains = fixed.complete(&aug, &k1).unwrap();
    let report = discrete::discretise(&gains, TS).unwrap();
    let file = GainsFile::new("test", &model, &gains, Some(&report));
    (model, file)
}

/// (a) Simultaneous estimation of a constant actuator fault and a constant sensor fault on the
/// turbine (shipped model and gains), with the decoupled modelling error `d_1` present.
///
/// Plant: the T-S blend `Σ h_i(μ)Ā_i` (4-3) at a fixed operating point between grid points
/// (8 rules active), integrated exactly (zero-order hold of `u` and `d_1` over each 10 ms
/// sample: `e^{ĀTs}`, the same exactness as the observer's own `Φ_i`), sampled `y_k = C̄x̄_k`.
/// It starts at its fault-free steady state; the observer starts from `z = 0`. At `t_on`
/// the faults step to `f_a = 0.5` (on `τ_g,ref`) and `f_s = 0.1` rad/s (on the `ω_r`
/// sensor).
///
/// Tolerances: the observer's slowest time constant is 0.88 s (`examples/README.md`), so an
/// initial error decays by `e^{-5/0.88} ≈ 3·10⁻³` in 5 s. On top of that, the observer holds
/// `y` over a sample while the plant's output moves: the torque step excites the plant's
/// lightly damped drive-train mode (28 rad/s, decay rate 0.056 1/s, see the eigenvalues
/// below), and this zero-order-hold mismatch leaves an `O(Ts)` error that decays with that
/// mode (time constant 18 s), not with the observer. Asserted: each fault within 1 % of its
/// value in under 2 s (measured 0.72 s for `f_a`, 1.17 s for `f_s`), within 0.1 % from 5 s on
/// (measured 2.4·10⁻⁸ and 1.3·10⁻⁴: the sensor fault carries the drive-train ripple), no false
/// estimate before onset (10⁻⁸; measured 1.3·10⁻¹⁰), and once the plant is at rest (300 s,
/// 17 drive-train time constants) the discretisation is exact: 10⁻⁹ relative (measured
/// 9·10⁻¹⁴, rounding).
#[test]
fn turbine_estimates_constant_actuator_and_sensor_faults() {
    let (model, gains) = turbine();
    let aug = model.augment().unwrap();
    let fuzzy = model.fuzzy().unwrap();
    let mu = [1.6, 20.0, 8.5];
    let h = fuzzy.weights(&mu).unwrap();
    assert_eq!(h.iter().filter(|&&w| w > 0.0).count(), 8);
    let (n, n_bar, m) = (aug.n, aug.n_bar(), aug.m);
    let mut a_bar = DMatrix::zeros(n_bar, n_bar);
    let mut inputs = DMatrix::zeros(n_bar, m + 1); // [B̄ B̄_d1]
    for (rule, &w) in aug.rules.iter().zip(&h) {
        a_bar += &rule.a_bar * w;
        let mut g = DMatrix::zeros(n_bar, m + 1);
        g.view_mut((0, 0), (n_bar, m)).copy_from(&rule.b_bar);
        g.view_mut((0, m), (n_bar, 1)).copy_from(&rule.b_d1_bar);
        inputs += g * w;
    }
    // The plant is stable at this operating point, with a lightly damped drive-train mode.
    let eig = a_bar
        .view((0, 0), (n, n))
        .clone_owned()
        .complex_eigenvalues();
    let slowest = eig.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
    assert!(slowest < -0.04 && slowest > -0.07, "{eig:?}");
    let plant = discrete::zoh(&a_bar, &inputs, TS).unwrap();

    let u = [1.0, 2.0];
    let d1 = 0.01; // modelling error on ω_r, decoupled (B_d1 = e_1)
    let w = DVector::from_row_slice(&[u[0], u[1], d1]);
    // Fault-free steady state: A x = −(B u + B_d1 d_1).
    let rhs = -(inputs.view((0, 0), (n, m + 1)) * &w);
    let x_ss = a_bar
        .view((0, 0), (n, n))
        .clone_owned()
        .lu()
        .solve(&rhs)
        .unwrap();
    let mut x = DVector::zeros(n_bar);
    x.rows_mut(0, n).copy_from(&x_ss);

    let mut obs = RuntimeObserver::new(&model, &gains).unwrap();
    assert_eq!(obs.distinct_rules(), 1, "the turbine's rules coincide");
    let (f_a, f_s) = (0.5, 0.1);
    let t_on = 20.0;
    let k_on = (t_on / TS).round() as usize;
    let k_end = k_on + (300.0 / TS) as usize;
    let mut pre_fault = 0.0_f64; // max |f̂| over [10 s, t_on)
    let mut after_5s = [0.0_f64; 2]; // max |f̂ − f| / |f| from t_on + 5 s
    let mut settled_at = [None::<f64>; 2]; // last time the 1 % band was left, + Ts
    let mut last = None;
    for k in 0..k_end {
        let t = k as f64 * TS;
        if k == k_on {
            x[n_bar - 2] = f_a;
            x[n_bar - 1] = f_s;
        }
        let y = &aug.c_bar * &x;
        let e = obs.step(&u, y.as_slice(), &mu).unwrap();
        assert_eq!(e.sample, k as u64);
        assert_eq!(e.active_rules, 8);
        if (10.0..t_on).contains(&t) {
            pre_fault = pre_fault.max(e.fault.amax());
        }
        if k >= k_on {
            for (j, truth) in [f_a, f_s].into_iter().enumerate() {
                let rel = (e.fault[j] - truth).abs() / truth;
                if t >= t_on + 5.0 {
                    after_5s[j] = after_5s[j].max(rel);
                }
                if rel > 0.01 {
                    settled_at[j] = Some(t + TS - t_on);
                }
            }
        }
        last = Some((e.clone(), x.clone()));
        x = &plant.phi * &x + &plant.gamma * &w;
    }
    let (e, x_last) = last.unwrap();
    let final_rel = [
        (e.fault[0] - f_a).abs() / f_a,
        (e.fault[1] - f_s).abs() / f_s,
    ];
    let state_err = (&e.x_hat - &x_last).amax();
    println!(
        "pre-fault max |f̂| = {pre_fault:.3e}; within 1 % after {:.2} s (f_a), {:.2} s (f_s); \
         max rel. error from 5 s: {:.3e} (f_a), {:.3e} (f_s); after 300 s: {:.3e}, {:.3e}; \
         max |x̂ − x̄| = {state_err:.3e}, max |r| = {:.3e}",
        settled_at[0].unwrap_or(0.0),
        settled_at[1].unwrap_or(0.0),
        after_5s[0],
        after_5s[1],
        final_rel[0],
        final_rel[1],
        e.output_residual.amax(),
    );
    assert!(pre_fault < 1e-8, "false fault estimate {pre_fault}");
    assert!(after_5s[0] < 1e-3 && after_5s[1] < 1e-3, "{after_5s:?}");
    assert!(
        settled_at.iter().all(|s| s.is_some_and(|s| s < 2.0)),
        "{settled_at:?}"
    );
    assert!(final_rel.iter().all(|&r| r < 1e-9), "{final_rel:?}");
    assert!(state_err < 1e-9 * x_last.amax(), "{state_err}");
    assert!(e.output_residual.amax() < 1e-9);
    assert!((e.state()[0] - x_last[0]).abs() < 1e-9);
    assert_eq!(e.fault_rate().len(), 2);
}

/// The blend and the output equations against a direct, allocating evaluation of the
/// discretised (4-4) over *all* rules, on a model whose two rules have different `Φ_i`, `Γ_i`
/// and a non-zero `D`, with the premise sweeping across and beyond the grid.
#[test]
fn blend_matches_direct_evaluation() {
    let (model, gains) = two_rule();
    let aug = model.augment().unwrap();
    let fuzzy = model.fuzzy().unwrap().clone();
    let mut obs = RuntimeObserver::new(&model, &gains).unwrap();
    assert_eq!(obs.distinct_rules(), 2);
    assert_eq!(
        (obs.n(), obs.m(), obs.p(), obs.l_f(), obs.n_bar()),
        (3, 1, 3, 2, 7)
    );
    let mut z = DVector::<f64>::zeros(aug.n_bar());
    let mut worst = 0.0_f64;
    for k in 0..400 {
        let t = k as f64 * TS;
        let u = [(3.0 * t).sin()];
        let y = [(2.0 * t).cos(), 0.5 * (t * 1.3).sin(), 0.2 - 0.1 * t];
        let mu = [4.5 * (0.7 * t).sin()]; // grid is [-3, 3]: clamped part of the time
        let e = obs.step(&u, &y, &mu).unwrap().clone();
        // Direct evaluation.
        let h = fuzzy.weights(&mu).unwrap();
        let y_t = DVector::from_row_slice(&y) - &model.d * DVector::from_row_slice(&u);
        let x_hat = &z + &gains.h * &y_t;
        let r = &y_t - &aug.c_bar * &x_hat;
        let mut w = DVector::zeros(1 + 3);
        w[0] = u[0];
        w.rows_mut(1, 3).copy_from(&y_t);
        let mut z_next = DVector::zeros(aug.n_bar());
        for (rule, &hi) in gains.rules.iter().zip(&h) {
            let phi = rule.phi.as_ref().unwrap();
            let gamma = rule.gamma.as_ref().unwrap();
            z_next += (phi * &z + gamma * &w) * hi;
        }
        let scale = 1.0 + x_hat.amax();
        worst = worst
            .max((&e.x_hat - &x_hat).amax() / scale)
            .max((&e.output_residual - &r).amax() / scale)
            .max((obs.state() - &z_next).amax() / (1.0 + z_next.amax()));
        assert_eq!(e.fault.as_slice(), &e.x_hat.as_slice()[5..7]);
        for (a, b) in e.weights.iter().zip(&h) {
            assert!((a - b).abs() < 1e-15);
        }
        assert!(e.active_rules <= 2 && e.active_rules >= 1);
        z = z_next;
    }
    println!("runtime vs direct: {worst:e}, max abs z = {}", z.amax());
    assert!(worst < 1e-13, "runtime vs direct: {worst:e}");
    assert!(
        z.amax() > 1e-3,
        "the test must exercise a non-trivial state"
    );
}

/// (b) The shipped turbine files load; the sizes, names and sample time are those of the
/// files; 24-rule premises step, the weights are a convex sum equal to `Fuzzy::weights`.
#[test]
fn turbine_files_load_and_step() {
    let (model, gains) = turbine();
    let mut obs = RuntimeObserver::new(&model, &gains).unwrap();
    assert_eq!(
        (
            obs.n(),
            obs.m(),
            obs.p(),
            obs.l_f(),
            obs.n_bar(),
            obs.rules()
        ),
        (6, 2, 4, 2, 10, 24)
    );
    assert_eq!(obs.ts_s(), 0.01);
    assert_eq!(obs.state_bound(), DEFAULT_STATE_BOUND);
    assert_eq!(
        obs.premise_names().collect::<Vec<_>>(),
        ["omega_r", "beta_deg", "lambda"]
    );
    assert_eq!(obs.state_names()[0], "omega_r");
    assert_eq!(obs.state_names().len(), 6);
    assert_eq!(
        obs.fault_names(),
        [
            "generator torque actuator (tau_g_ref)",
            "rotor speed sensor (omega_r)"
        ]
    );
    let fuzzy = model.fuzzy().unwrap();
    let mut seen_active = [false; 9];
    let mut buffer = vec![0.0; 24];
    for (i, omega_r) in [0.2, 0.5, 1.0, 1.75, 3.0].into_iter().enumerate() {
        for beta in [-5.0, -2.0, 0.0, 5.0, 12.5, 25.0, 40.0] {
            for lambda in [1.0, 4.0, 5.0, 6.5, 8.0, 9.0, 14.0] {
                let mu = [omega_r, beta, lambda];
                let y = [1.2, 120.0, beta, 20.0 + i as f64];
                let e = obs.step(&[20.0, beta], &y, &mu).unwrap();
                let sum: f64 = e.weights.iter().sum();
                assert!((sum - 1.0).abs() < 1e-12, "{mu:?}: Σh = {sum}");
                assert!(e.weights.iter().all(|&w| (0.0..=1.0).contains(&w)));
                assert_eq!(
                    e.active_rules,
                    e.weights.iter().filter(|&&w| w > 0.0).count()
                );
                assert!(e.active_rules <= 8);
                seen_active[e.active_rules] = true;
                let direct = fuzzy.weights(&mu).unwrap();
                fuzzy.weights_into(&mu, &mut buffer).unwrap();
                assert_eq!(buffer, direct);
                for (a, b) in e.weights.iter().zip(&direct) {
                    assert!((a - b).abs() < 1e-15);
                }
                assert!(e.x_hat.iter().all(|v| v.is_finite()));
            }
        }
    }
    // Vertices (1 rule), edges (2), faces (4) and interiors (8) all occur.
    assert!(seen_active[1] && seen_active[2] && seen_active[4] && seen_active[8]);
    // weights_into refuses wrong buffer and premise counts, leaving the buffer alone.
    let before = buffer.clone();
    assert_eq!(
        fuzzy.weights_into(&[1.0, 2.0, 3.0], &mut buffer[..23]),
        Err(MembershipError::RuleCount {
            expected: 24,
            got: 23
        })
    );
    assert!(matches!(
        fuzzy.weights_into(&[1.0, 2.0], &mut buffer),
        Err(MembershipError::Count { .. })
    ));
    assert!(matches!(
        fuzzy.weights_into(&[1.0, f64::NAN, 2.0], &mut buffer),
        Err(MembershipError::NonFinite { ref name, .. }) if name == "beta_deg"
    ));
    assert_eq!(buffer, before);
    // reset() goes back to the start.
    obs.reset();
    assert_eq!(obs.next_sample(), 0);
    assert_eq!(obs.state().amax(), 0.0);
    assert_eq!(obs.estimate().x_hat.amax(), 0.0);
    let e = obs.step(&[0.0, 0.0], &[1.0, 100.0, 0.0, 10.0], &[1.0, 0.0, 7.0]);
    assert_eq!(e.unwrap().sample, 0);
}

/// (c) A non-finite or wrongly sized input is refused with the vector and index, and leaves
/// the observer exactly as it was: the next valid step agrees bit for bit with an observer
/// that never saw the bad sample.
#[test]
fn non_finite_input_is_refused_and_state_kept() {
    let (model, gains) = turbine();
    let mut obs = RuntimeObserver::new(&model, &gains).unwrap();
    let u = [20.0, 3.0];
    let y = [1.2, 120.0, 3.0, 20.0];
    let mu = [1.2, 3.0, 7.0];
    for _ in 0..50 {
        obs.step(&u, &y, &mu).unwrap();
    }
    let twin = obs.clone();
    let state = obs.state().clone();
    let estimate = obs.estimate().clone();
    let cases: [BadSample<'_>; 7] = [
        (
            &[20.0, f64::NAN],
            &y,
            &mu,
            StepError::NonFinite {
                signal: Signal::Input,
                index: 1,
                value: f64::NAN,
                sample: 50,
            },
        ),
        (
            &u,
            &[1.2, 120.0, 3.0, f64::INFINITY],
            &mu,
            StepError::NonFinite {
                signal: Signal::Output,
                index: 3,
                value: f64::INFINITY,
                sample: 50,
            },
        ),
        (
            &u,
            &y,
            &[1.2, 3.0, f64::NEG_INFINITY],
            StepError::NonFinite {
                signal: Signal::Premise,
                index: 2,
                value: f64::NEG_INFINITY,
                sample: 50,
            },
        ),
        (
            &u,
            &y,
            &[f64::NAN, 3.0, 7.0],
            StepError::NonFinite {
                signal: Signal::Premise,
                index: 0,
                value: f64::NAN,
                sample: 50,
            },
        ),
        (
            &[20.0],
            &y,
            &mu,
            StepError::Length {
                signal: Signal::Input,
                expected: 2,
                got: 1,
            },
        ),
        (
            &u,
            &[1.0; 5],
            &mu,
            StepError::Length {
                signal: Signal::Output,
                expected: 4,
                got: 5,
            },
        ),
        (
            &u,
            &y,
            &[],
            StepError::Length {
                signal: Signal::Premise,
                expected: 3,
                got: 0,
            },
        ),
    ];
    for (u_bad, y_bad, mu_bad, expected) in cases {
        let err = obs.step(u_bad, y_bad, mu_bad).unwrap_err();
        // NaN != NaN: compare the message and the variant's fields.
        assert_eq!(err.to_string(), expected.to_string());
        if let (
            StepError::NonFinite { signal, index, .. },
            StepError::NonFinite {
                signal: s2,
                index: i2,
                ..
            },
        ) = (&err, &expected)
        {
            assert_eq!((signal, index), (s2, i2));
        } else {
            assert_eq!(err, expected);
        }
        assert_eq!(obs.state(), &state);
        assert_eq!(obs.estimate(), &estimate);
        assert_eq!(obs.next_sample(), 50);
    }
    let msg = obs
        .step(&[20.0, f64::NAN], &y, &mu)
        .unwrap_err()
        .to_string();
    println!("{msg}");
    assert!(msg.contains("input u[1]") && msg.contains("NaN") && msg.contains("state kept"));
    let mut twin = twin;
    let a = obs.step(&u, &y, &mu).unwrap().clone();
    let b = twin.step(&u, &y, &mu).unwrap().clone();
    assert_eq!(a, b);
    assert_eq!(a.sample, 50);
}

/// (d) Gains that do not fit, or lack the discretisation, are refused with a message naming
/// what is wrong.
#[test]
fn unusable_gains_are_refused() {
    let (model, gains) = turbine();
    let message = |g: &GainsFile| RuntimeObserver::new(&model, g).unwrap_err();

    // Φ missing for one rule.
    let mut g = gains.clone();
    g.rules[2].phi = None;
    let err = message(&g);
    assert_eq!(
        err,
        ObserverError::MissingDiscreteMatrix {
            rule: 3,
            matrix: "Phi"
        }
    );
    println!("{err}");
    assert!(err.to_string().contains("rule 3") && err.to_string().contains("`Phi`"));

    // Γ missing.
    let mut g = gains.clone();
    g.rules[23].gamma = None;
    assert_eq!(
        message(&g),
        ObserverError::MissingDiscreteMatrix {
            rule: 24,
            matrix: "Gamma"
        }
    );

    // No discretisation at all.
    let mut g = gains.clone();
    g.discrete = None;
    let err = message(&g);
    assert_eq!(err, ObserverError::NotDiscretised);
    assert!(err.to_string().contains("--ts"));

    // Non-positive sample time.
    let mut g = gains.clone();
    g.discrete.as_mut().unwrap().ts = 0.0;
    assert_eq!(message(&g), ObserverError::SampleTime { ts: 0.0 });

    // Wrong size: Γ of rule 1 lacks its last column.
    let mut g = gains.clone();
    let gamma = g.rules[0].gamma.take().unwrap();
    g.rules[0].gamma = Some(gamma.columns(0, 5).clone_owned());
    let err = message(&g);
    println!("{err}");
    assert!(matches!(
        &err,
        ObserverError::Gains(GainsFileError::Size { matrix, rows: 10, cols: 5, expected_cols: 6, .. })
            if matrix == "rule[1].Gamma"
    ));
    assert!(
        err.to_string()
            .contains("`rule[1].Gamma` is 10×5, expected 10×6")
    );

    // A non-finite Φ entry.
    let mut g = gains.clone();
    g.rules[4].phi.as_mut().unwrap()[(2, 7)] = f64::NAN;
    assert!(matches!(
        message(&g),
        ObserverError::Gains(GainsFileError::NonFinite { matrix, row: 3, column: 8, .. })
            if matrix == "rule[5].Phi"
    ));

    // Gains for another model (the two-rule example's), and the turbine's gains for it.
    let (other, other_gains) = two_rule();
    assert!(matches!(
        message(&other_gains),
        ObserverError::Gains(GainsFileError::ModelCount { .. })
    ));
    let err = RuntimeObserver::new(&other, &gains).unwrap_err();
    assert!(matches!(err, ObserverError::Gains(_)), "{err}");

    // The same model with one value changed: the hash differs.
    let mut changed = model.clone();
    changed.rules[0].a[(0, 0)] += 1e-9;
    assert!(matches!(
        RuntimeObserver::new(&changed, &gains).unwrap_err(),
        ObserverError::Gains(GainsFileError::HashMismatch { .. })
    ));

    // A text file with a cut row is refused on loading, before the observer.
    let text = std::fs::read_to_string(format!("{}/turbine-gains.toml", examples())).unwrap();
    let header = "Phi = [   # 10×10\n";
    let start = text.find(header).unwrap() + header.len();
    let end = start + text[start..].find('\n').unwrap() + 1;
    let cut = format!("{}{}", &text[..start], &text[end..]);
    let err = GainsFile::load_for(&cut, "cut.toml", &model).unwrap_err();
    assert!(err.to_string().contains("rule[1].Phi"), "{err}");

    // The state bound must be positive.
    let mut obs = RuntimeObserver::new(&model, &gains).unwrap();
    assert_eq!(
        obs.set_state_bound(0.0),
        Err(ObserverError::StateBound { bound: 0.0 })
    );
    assert!(obs.set_state_bound(f64::NAN).is_err());
    assert!(obs.set_state_bound(f64::INFINITY).is_ok());
}

/// (e) A deliberately unstable observer (every `Φ_i` scaled by 1.5, spectral radius ≈ 1.48)
/// is caught as `Diverged` before any entry becomes infinite or NaN, and the state that was
/// kept stays finite and within the bound; a lower, configured bound trips earlier.
#[test]
fn unstable_phi_diverges_cleanly() {
    let (model, mut gains) = turbine();
    for rule in &mut gains.rules {
        if let Some(phi) = rule.phi.as_mut() {
            *phi *= 1.5;
        }
    }
    let run = |bound: Option<f64>| {
        let mut obs = RuntimeObserver::new(&model, &gains).unwrap();
        if let Some(b) = bound {
            obs.set_state_bound(b).unwrap();
        }
        let (u, y, mu) = ([20.0, 3.0], [1.2, 120.0, 3.0, 20.0], [1.2, 3.0, 7.0]);
        for k in 0..10_000_u64 {
            match obs.step(&u, &y, &mu) {
                Ok(e) => {
                    assert!(e.x_hat.iter().all(|v| v.is_finite()));
                    assert!(e.fault.iter().all(|v| v.is_finite()));
                }
                Err(err) => {
                    let StepError::Diverged {
                        sample,
                        what,
                        max_abs,
                        bound,
                    } = err
                    else {
                        panic!("expected Diverged, got {err}");
                    };
                    println!("{err}");
                    assert_eq!(sample, k);
                    assert_eq!(what, Diverging::NextState);
                    assert!(max_abs > bound);
                    let kept = obs.state().clone();
                    assert!(kept.iter().all(|v| v.is_finite()));
                    assert!(kept.amax() <= bound);
                    // Still refused, still unchanged.
                    assert!(matches!(
                        obs.step(&u, &y, &mu),
                        Err(StepError::Diverged { .. })
                    ));
                    assert_eq!(obs.state(), &kept);
                    assert_eq!(obs.next_sample(), k);
                    return k;
                }
            }
        }
        panic!("no divergence in 10 000 steps");
    };
    let default_bound = run(None);
    let low_bound = run(Some(1e6));
    println!("diverged at sample {default_bound} (bound 1e12), {low_bound} (bound 1e6)");
    assert!(low_bound < default_bound);
    assert!(
        default_bound < 200,
        "ρ ≈ 1.48 reaches 1e12 in < 100 samples"
    );
}

/// A one-rule (non-fuzzy) model steps with no premises and refuses premises given.
#[test]
fn one_rule_model_needs_no_premises() {
    let model = Model::load(format!(
        "{}/thesis-3.3.2-flexible-joint-robot.toml",
        examples()
    ))
    .unwrap();
    let aug = Augmented::new(&model).unwrap();
    let fixed = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    let k1 = DMatrix::from_fn(aug.n_bar(), aug.p, |i, j| 0.1 * (i + j) as f64);
    let gains = fixed.complete(&aug, &[k1]).unwrap();
    let report = discrete::discretise(&gains, TS).unwrap();
    let file = GainsFile::new("test", &model, &gains, Some(&report));
    let mut obs = RuntimeObserver::new(&model, &file).unwrap();
    assert_eq!(obs.rules(), 1);
    assert_eq!(obs.premise_names().count(), 0);
    assert_eq!(obs.fault_names(), ["motor voltage"]);
    let e = obs.step(&[1.0], &[0.1, 0.2], &[]).unwrap();
    assert_eq!(e.weights, [1.0]);
    assert_eq!(e.active_rules, 1);
    assert!(matches!(
        obs.step(&[1.0], &[0.1, 0.2], &[0.5]),
        Err(StepError::Length {
            signal: Signal::Premise,
            expected: 0,
            got: 1
        })
    ));
}
