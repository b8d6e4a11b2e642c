//! Signal compensation (thesis section 4.2: (4-22), (4-24), (4-26)) with limits and the
//! fail-safe pass-through: `estimation::runtime::compensation`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::Model;
use estimation::runtime::compensation::{
    ChannelLimits, ChannelTarget, CompensationConfig, CompensationError, Compensator,
    DEFAULT_REENGAGE_SAMPLES, Engagement, HealthFlags, HealthIssue,
};
use nalgebra::DMatrix;

const DT_S: f64 = 0.01;

/// Two commands, four measurements as the turbine: f_a on command 0, f_s on measurement 0.
fn turbine_like(limits: ChannelLimits, reengage_samples: u32) -> Compensator {
    Compensator::from_targets(
        2,
        4,
        &[
            ChannelTarget::Actuator { input: 0 },
            ChannelTarget::Sensor { output: 0 },
        ],
        CompensationConfig {
            channels: vec![limits; 2],
            reengage_samples,
            stale_hold_samples: 0,
            engagement: Engagement::Always,
        },
    )
    .unwrap()
}

const U: [f64; 2] = [20_000.0, 3.0];
const Y: [f64; 4] = [1.25, 150.0, 4.0, 19_000.0];

fn healthy_step(comp: &mut Compensator, f_hat: &[f64]) -> (Vec<f64>, Vec<f64>, bool) {
    let out = comp.step(&U, &Y, f_hat, HealthFlags::HEALTHY, DT_S);
    (out.u_c.to_vec(), out.y_c.to_vec(), out.active)
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn actuator_and_sensor_corrections_match_hand_computation() {
    let mut comp = turbine_like(ChannelLimits::UNLIMITED, 0);
    let f_hat = [-1500.0, 0.05];
    let out = comp.step(&U, &Y, &f_hat, HealthFlags::HEALTHY, DT_S);
    assert!(out.active);
    assert!(out.reasons.is_healthy());
    // (4-26): u_c = u − K_f f̂ with K_f = [1 0; 0 0].
    assert_eq!(out.u_c, &[20_000.0 + 1500.0, 3.0]);
    // (4-22): y_c = y − D_f f̂ with D_f = [0 1; 0 0; 0 0; 0 0].
    assert_eq!(out.y_c, &[1.25 - 0.05, 150.0, 4.0, 19_000.0]);
    assert_eq!(out.applied, &f_hat);
    assert!(out.limiting.iter().all(|l| !l.magnitude && !l.rate));
}

#[test]
fn explicit_matrices_apply_the_full_products() {
    let k_f = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.25, 2.0]);
    let d_f = DMatrix::from_row_slice(3, 2, &[0.0, 1.0, -1.0, 0.0, 0.0, 3.0]);
    let mut comp = Compensator::new(
        k_f,
        d_f,
        CompensationConfig {
            channels: vec![ChannelLimits::UNLIMITED; 2],
            reengage_samples: 0,
            stale_hold_samples: 0,
            engagement: Engagement::Always,
        },
    )
    .unwrap();
    assert_eq!(
        comp.targets(),
        &[ChannelTarget::Matrix, ChannelTarget::Matrix]
    );
    let out = comp.step(
        &[10.0, 20.0],
        &[1.0, 2.0, 3.0],
        &[4.0, -2.0],
        HealthFlags::HEALTHY,
        DT_S,
    );
    // u_c = [10 − 0.5·4, 20 − (0.25·4 + 2·(−2))] = [8, 23]
    assert_eq!(out.u_c, &[8.0, 23.0]);
    // y_c = [1 − (−2), 2 − (−1·4), 3 − 3·(−2)] = [3, 6, 9]
    assert_eq!(out.y_c, &[3.0, 6.0, 9.0]);
}

#[test]
fn explicit_unit_columns_are_reported_as_actuator_and_sensor() {
    let k_f = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 1.0, 0.0]);
    let d_f = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
    let comp = Compensator::new(
        k_f,
        d_f,
        CompensationConfig::uniform(2, ChannelLimits::UNLIMITED),
    )
    .unwrap();
    assert_eq!(
        comp.targets(),
        &[
            ChannelTarget::Actuator { input: 1 },
            ChannelTarget::Sensor { output: 1 }
        ]
    );
}

#[test]
fn magnitude_clamp_limits_the_correction_and_is_reported() {
    let mut comp = turbine_like(ChannelLimits::new(1000.0, f64::INFINITY), 0);
    let out = comp.step(&U, &Y, &[2500.0, 0.5], HealthFlags::HEALTHY, DT_S);
    assert_eq!(out.applied, &[1000.0, 0.5]);
    assert_eq!(out.u_c[0], 20_000.0 - 1000.0);
    assert!(out.limiting[0].magnitude && !out.limiting[0].rate);
    assert!(!out.limiting[1].magnitude);
    let out = comp.step(&U, &Y, &[-2500.0, 0.5], HealthFlags::HEALTHY, DT_S);
    assert_eq!(out.applied[0], -1000.0);
    assert_eq!(out.u_c[0], 21_000.0);
    assert!(out.limiting[0].magnitude);
    let out = comp.step(&U, &Y, &[999.0, 0.5], HealthFlags::HEALTHY, DT_S);
    assert_eq!(out.applied[0], 999.0);
    assert!(!out.limiting[0].magnitude);
}

#[test]
fn rate_limit_ramp_takes_magnitude_over_rate() {
    // 10 units at 5 units/s: 2 s = 200 samples of 10 ms.
    let (max, rate) = (10.0, 5.0);
    let mut comp = turbine_like(ChannelLimits::new(max, rate), 0);
    let mut reached_at = None;
    for k in 1..=300_u32 {
        let out = comp.step(&U, &Y, &[100.0, 0.0], HealthFlags::HEALTHY, DT_S);
        let applied = out.applied[0];
        assert!(out.limiting[0].magnitude);
        if reached_at.is_none() {
            if applied == max {
                reached_at = Some(k);
                assert!(!out.limiting[0].rate, "the last step is within the rate");
            } else {
                assert!(out.limiting[0].rate, "sample {k}");
                let expected = f64::from(k) * rate * DT_S;
                assert!(
                    (applied - expected).abs() < 1e-9,
                    "{k}: {applied} vs {expected}"
                );
            }
        } else {
            assert_eq!(applied, max);
            assert!(!out.limiting[0].rate);
        }
        assert_eq!(out.u_c[0], U[0] - applied);
    }
    let k = reached_at.unwrap();
    let ramp_s = f64::from(k) * DT_S;
    assert!(
        (ramp_s - max / rate).abs() <= DT_S + 1e-12,
        "ramp {ramp_s} s"
    );
    // Reversal: +10 → −10 takes 20 / 5 = 4 s.
    let mut samples = 0;
    while comp
        .step(&U, &Y, &[-100.0, 0.0], HealthFlags::HEALTHY, DT_S)
        .applied[0]
        != -max
    {
        samples += 1;
        assert!(samples < 1000);
    }
    assert!((f64::from(samples + 1) * DT_S - 2.0 * max / rate).abs() <= DT_S + 1e-12);
}

/// A compensator engaged on a steady estimate (no limits).
fn engaged() -> Compensator {
    let mut comp = turbine_like(ChannelLimits::UNLIMITED, 3);
    for _ in 0..4 {
        healthy_step(&mut comp, &[100.0, 0.1]);
    }
    assert!(healthy_step(&mut comp, &[100.0, 0.1]).2);
    comp
}

#[test]
fn every_reported_health_issue_passes_the_signals_through() {
    for issue in HealthIssue::ALL {
        let mut comp = engaged();
        for sample in 0..5 {
            let out = comp.step(&U, &Y, &[100.0, 0.1], HealthFlags::from_issue(issue), DT_S);
            assert!(!out.active, "{issue:?}");
            assert_eq!(bits(out.u_c), bits(&U), "{issue:?}");
            assert_eq!(bits(out.y_c), bits(&Y), "{issue:?}");
            assert!(out.reasons.contains(issue), "{issue:?} sample {sample}");
            assert_eq!(out.reasons.iter().collect::<Vec<_>>(), vec![issue]);
            assert!(out.episode.contains(issue));
            assert_eq!(out.applied, &[0.0, 0.0]);
        }
    }
}

#[test]
fn issues_seen_by_the_compensator_pass_through_with_their_reason() {
    let limits = ChannelLimits {
        plausible_max: 5000.0,
        ..ChannelLimits::UNLIMITED
    };
    let cases: [(&str, [f64; 2], f64, HealthIssue); 6] = [
        (
            "NaN estimate",
            [f64::NAN, 0.1],
            DT_S,
            HealthIssue::NonFinite,
        ),
        (
            "infinite estimate",
            [100.0, f64::INFINITY],
            DT_S,
            HealthIssue::NonFinite,
        ),
        (
            "implausible estimate",
            [-6000.0, 0.1],
            DT_S,
            HealthIssue::EstimateImplausible,
        ),
        ("zero dt", [100.0, 0.1], 0.0, HealthIssue::TimeStep),
        ("negative dt", [100.0, 0.1], -DT_S, HealthIssue::TimeStep),
        ("NaN dt", [100.0, 0.1], f64::NAN, HealthIssue::TimeStep),
    ];
    for (what, f_hat, dt_s, issue) in cases {
        let mut comp = turbine_like(limits, 0);
        assert!(healthy_step(&mut comp, &[100.0, 0.1]).2);
        let out = comp.step(&U, &Y, &f_hat, HealthFlags::HEALTHY, dt_s);
        assert!(!out.active, "{what}");
        assert!(out.reasons.contains(issue), "{what}: {:?}", out.reasons);
        assert_eq!(bits(out.u_c), bits(&U), "{what}");
        assert_eq!(bits(out.y_c), bits(&Y), "{what}");
    }
    // Wrong lengths: the outputs keep their sizes; a missing input is NaN, never invented.
    let mut comp = turbine_like(limits, 0);
    let out = comp.step(&U[..1], &Y, &[100.0, 0.1], HealthFlags::HEALTHY, DT_S);
    assert!(out.reasons.contains(HealthIssue::Shape));
    assert_eq!(out.u_c[0], U[0]);
    assert!(out.u_c[1].is_nan());
    let out = comp.step(&U, &Y, &[100.0], HealthFlags::HEALTHY, DT_S);
    assert!(out.reasons.contains(HealthIssue::Shape) && !out.active);
}

#[test]
fn overflowing_correction_passes_through() {
    let mut comp = turbine_like(ChannelLimits::UNLIMITED, 0);
    let u = [-1.7e308, 0.0];
    let out = comp.step(&u, &Y, &[1.7e308, 0.0], HealthFlags::HEALTHY, DT_S);
    assert!(!out.active);
    assert!(out.reasons.contains(HealthIssue::NonFinite));
    assert_eq!(out.u_c, &u);
}

#[test]
fn reengages_after_n_healthy_samples_with_a_ramp() {
    const N: u32 = 5;
    let (max, rate) = (50.0, 1000.0); // 10 units per 10 ms sample
    let mut comp = turbine_like(ChannelLimits::new(max, rate), N);
    let f_hat = [200.0, 0.0];
    // Start-up hold-off: the first N healthy samples pass through.
    for k in 0..N {
        let out = comp.step(&U, &Y, &f_hat, HealthFlags::HEALTHY, DT_S);
        assert!(!out.active, "start-up sample {k}");
        assert!(out.episode.is_healthy() && out.reasons.is_healthy());
        assert_eq!(out.holdoff_remaining, N - 1 - k);
        assert_eq!(out.u_c, &U);
    }
    // Ramp up to the clamp.
    for _ in 0..10 {
        assert!(healthy_step(&mut comp, &f_hat).2);
    }
    assert_eq!(
        comp.step(&U, &Y, &f_hat, HealthFlags::HEALTHY, DT_S)
            .applied[0],
        max
    );

    // An issue: pass-through at once, correction dropped.
    let stale = HealthFlags::from_issue(HealthIssue::InputStale);
    let out = comp.step(&U, &Y, &f_hat, stale, DT_S);
    assert!(!out.active && out.applied[0] == 0.0 && out.u_c == U);
    assert_eq!(out.holdoff_remaining, N);
    // Healthy again, but an issue during the hold-off restarts the count.
    for _ in 0..N - 1 {
        assert!(!healthy_step(&mut comp, &f_hat).2);
    }
    let residual = HealthFlags::from_issue(HealthIssue::ResidualExceeded);
    let out = comp.step(&U, &Y, &f_hat, residual, DT_S);
    assert!(out.episode.contains(HealthIssue::InputStale));
    assert!(out.episode.contains(HealthIssue::ResidualExceeded));
    for k in 0..N {
        let out = comp.step(&U, &Y, &f_hat, HealthFlags::HEALTHY, DT_S);
        assert!(!out.active, "hold-off sample {k}");
        assert!(out.reasons.is_healthy());
        assert!(
            out.episode.contains(HealthIssue::InputStale),
            "still reported"
        );
        assert_eq!(out.u_c, &U);
    }
    // Sample N+1: engaged, from zero under the rate limit (no step to the 50 clamp).
    let out = comp.step(&U, &Y, &f_hat, HealthFlags::HEALTHY, DT_S);
    assert!(out.active);
    assert!(out.episode.is_healthy(), "episode cleared on re-engagement");
    assert!((out.applied[0] - rate * DT_S).abs() < 1e-9);
    assert!(out.limiting[0].rate && out.limiting[0].magnitude);
    assert!((out.u_c[0] - (U[0] - 10.0)).abs() < 1e-9);
    let out = comp.step(&U, &Y, &f_hat, HealthFlags::HEALTHY, DT_S);
    assert!((out.applied[0] - 2.0 * rate * DT_S).abs() < 1e-9);
}

#[test]
fn nan_command_passes_through_unchanged() {
    let mut comp = engaged();
    let u = [f64::NAN, 3.5];
    let y = [1.25, f64::NEG_INFINITY, 4.0, 19_000.0];
    let out = comp.step(&u, &y, &[100.0, 0.1], HealthFlags::HEALTHY, DT_S);
    assert!(!out.active);
    assert!(out.reasons.contains(HealthIssue::NonFinite));
    assert_eq!(
        bits(out.u_c),
        bits(&u),
        "NaN and the finite command unchanged"
    );
    assert_eq!(bits(out.y_c), bits(&y));
    // A NaN in y alone does the same.
    let out = comp.step(
        &U,
        &[f64::NAN, 150.0, 4.0, 19_000.0],
        &[100.0, 0.1],
        HealthFlags::HEALTHY,
        DT_S,
    );
    assert!(!out.active && out.u_c == U && out.y_c[0].is_nan());
}

#[test]
fn from_the_turbine_model_fault_list() {
    let path = format!(
        "{}/../examples/turbine-ts-model.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let model = Model::load(path).unwrap();
    let mut comp = Compensator::from_model(
        &model,
        CompensationConfig::uniform(2, ChannelLimits::UNLIMITED),
    )
    .unwrap();
    assert_eq!((comp.m(), comp.p(), comp.l_f()), (2, 4, 2));
    assert_eq!(
        comp.targets(),
        &[
            ChannelTarget::Actuator { input: 0 },
            ChannelTarget::Sensor { output: 0 }
        ]
    );
    assert_eq!(
        comp.k_f(),
        &DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0])
    );
    let mut d_f = DMatrix::zeros(4, 2);
    d_f[(0, 1)] = 1.0;
    assert_eq!(comp.d_f(), &d_f);
    // (4-25): B_i K_f = B_fi in every rule, so the compensated command cancels f_a.
    for rule in &model.rules {
        assert!((&rule.b * comp.k_f() - &rule.b_f).abs().max() < 1e-12);
    }
    let mut out = comp.step(&U, &Y, &[0.0, 0.0], HealthFlags::HEALTHY, DT_S);
    for _ in 0..=DEFAULT_REENGAGE_SAMPLES {
        out = comp.step(&U, &Y, &[-8000.0, 0.6], HealthFlags::HEALTHY, DT_S);
    }
    assert!(out.active);
    assert_eq!(out.u_c, &[28_000.0, 3.0]);
    assert_eq!(out.y_c, &[1.25 - 0.6, 150.0, 4.0, 19_000.0]);
}

const GIVEN_MODEL: &str = r"
[system]
A = [[-1.0, 0.0], [0.0, -2.0]]
B = [[1.0, 0.0], [0.0, 2.0]]
C = [[1.0, 0.0], [0.0, 1.0]]

[faults]
B_f = [[0.5, 0.0], [1.0, 0.0]]
D_f = [[0.0, 0.0], [0.0, 1.0]]
";

#[test]
fn given_fault_columns_use_the_pseudo_inverse_of_4_24() {
    let model = Model::from_toml_str(GIVEN_MODEL, "given").unwrap();
    let comp = Compensator::from_model(
        &model,
        CompensationConfig::uniform(2, ChannelLimits::UNLIMITED),
    )
    .unwrap();
    // K_f = B⁺B_f = [1 0; 0 ½]·[½ 0; 1 0] = [½ 0; ½ 0].
    let expected = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.5, 0.0]);
    assert!(
        (comp.k_f() - expected).abs().max() < 1e-12,
        "{}",
        comp.k_f()
    );
    assert_eq!(comp.d_f(), &model.d_f);
    assert_eq!(comp.targets()[1], ChannelTarget::Sensor { output: 1 });
}

#[test]
fn unmatched_fault_column_is_rejected() {
    // B_f is not in the range of B: (4-23) fails.
    let text = GIVEN_MODEL.replace("B = [[1.0, 0.0], [0.0, 2.0]]", "B = [[1.0], [0.0]]");
    let model = Model::from_toml_str(&text, "unmatched").unwrap();
    let err = Compensator::from_model(
        &model,
        CompensationConfig::uniform(2, ChannelLimits::UNLIMITED),
    )
    .unwrap_err();
    assert!(
        matches!(err, CompensationError::NotCompensable { channel: 0, .. }),
        "{err}"
    );
}

#[test]
fn invalid_configurations_are_rejected() {
    let targets = [ChannelTarget::Actuator { input: 0 }];
    let config = |limits| CompensationConfig {
        channels: vec![limits],
        reengage_samples: 0,
        stale_hold_samples: 0,
        engagement: Engagement::Always,
    };
    assert!(matches!(
        Compensator::from_targets(
            1,
            1,
            &targets,
            CompensationConfig::uniform(2, ChannelLimits::UNLIMITED)
        ),
        Err(CompensationError::ChannelCount {
            expected: 1,
            got: 2
        })
    ));
    for (limits, what) in [
        (ChannelLimits::new(-1.0, 1.0), "max_correction"),
        (ChannelLimits::new(f64::NAN, 1.0), "max_correction"),
        (ChannelLimits::new(1.0, 0.0), "max_rate_per_s"),
    ] {
        let err = Compensator::from_targets(1, 1, &targets, config(limits)).unwrap_err();
        assert!(
            matches!(err, CompensationError::Limit { what: w, .. } if w == what),
            "{err}"
        );
    }
    let err = Compensator::from_targets(
        2,
        4,
        &[ChannelTarget::Sensor { output: 4 }],
        config(ChannelLimits::UNLIMITED),
    )
    .unwrap_err();
    assert!(matches!(
        err,
        CompensationError::Index {
            what: "output",
            index: 4,
            count: 4,
            ..
        }
    ));
    let err = Compensator::new(
        DMatrix::from_element(1, 1, f64::NAN),
        DMatrix::zeros(1, 1),
        config(ChannelLimits::UNLIMITED),
    )
    .unwrap_err();
    assert_eq!(err, CompensationError::NonFinite { what: "K_f" });
}

#[test]
fn a_stale_run_within_the_bound_holds_the_correction_and_resumes_without_a_bump() {
    let rate = 1000.0;
    let mut comp = Compensator::from_targets(
        2,
        4,
        &[
            ChannelTarget::Actuator { input: 0 },
            ChannelTarget::Sensor { output: 0 },
        ],
        CompensationConfig {
            channels: vec![ChannelLimits::new(f64::INFINITY, rate); 2],
            reengage_samples: 0,
            stale_hold_samples: 3,
            engagement: Engagement::Always,
        },
    )
    .unwrap();
    let stale = HealthFlags::from_issue(HealthIssue::InputStale);
    // Engaged and following a ramp of the estimate.
    let mut f = 0.0;
    let mut last = 0.0;
    for _ in 0..50 {
        f += 5.0;
        last = comp
            .step(&U, &Y, &[f, 0.0], HealthFlags::HEALTHY, DT_S)
            .applied[0];
    }
    // Three stale samples: held where it was, even though the estimate jumps.
    for _ in 0..3 {
        let out = comp.step(&U, &Y, &[f + 500.0, 0.0], stale, DT_S);
        assert!(out.active && out.riding_through);
        assert_eq!(out.reasons, stale);
        assert_eq!(out.applied[0], last);
        assert_eq!(out.u_c[0], U[0] - last);
    }
    // Fresh again: it moves on from the held value under the rate limit.
    let out = comp.step(&U, &Y, &[f + 500.0, 0.0], HealthFlags::HEALTHY, DT_S);
    assert!(out.active && !out.riding_through);
    assert!((out.applied[0] - (last + rate * DT_S)).abs() < 1e-9);
    // The count restarts after a fresh sample: three more are held, the fourth is not.
    for _ in 0..3 {
        assert!(comp.step(&U, &Y, &[f, 0.0], stale, DT_S).riding_through);
    }
    let out = comp.step(&U, &Y, &[f, 0.0], stale, DT_S);
    assert!(!out.active && !out.riding_through && out.u_c == U);
    // Any other issue is never ridden through, stale or not.
    let mut comp = engaged();
    let both = stale.with(HealthIssue::ResidualExceeded);
    assert!(!comp.step(&U, &Y, &[100.0, 0.1], both, DT_S).active);
    let mut comp = engaged();
    let silent = HealthFlags::from_issue(HealthIssue::InputSilent);
    assert!(!comp.step(&U, &Y, &[100.0, 0.1], silent, DT_S).active);
}
