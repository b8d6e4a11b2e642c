//! The engine's fail-safe on the shipped turbine observer: stale data, NaN, a diverging
//! observer (an absurd gains file) and an implausible estimate each stop the compensation —
//! the controller's command passes through bit for bit — with the reason reported, and the
//! compensation comes back only after the re-engagement hold-off.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::Model;
use estimation::gains_file::GainsFile;
use estimation::runtime::alarm::AlarmConfig;
use estimation::runtime::compensation::{ChannelLimits, CompensationConfig, HealthIssue};
use estimation::runtime::engine::{AppliedCommand, Engine, EngineConfig, EngineError, TickInputs};

const TS: f64 = 0.01;

fn files() -> (Model, GainsFile) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples");
    let model = Model::load(format!("{root}/turbine-ts-model.toml")).unwrap();
    let path = format!("{root}/turbine-gains.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let gains = GainsFile::load_for(&text, &path, &model).unwrap();
    (model, gains)
}

fn config(reengage: u32) -> EngineConfig {
    let mut compensation = CompensationConfig::uniform(2, ChannelLimits::UNLIMITED);
    compensation.reengage_samples = reengage;
    compensation.channels[1].plausible_max = 2.0;
    EngineConfig {
        compensation,
        alarms: vec![
            AlarmConfig::from_noise(50.0, 100.0).unwrap(),
            AlarmConfig::from_noise(0.05, 100.0).unwrap(),
        ],
        residual_bound: Vec::new(),
        applied: AppliedCommand::Raw,
        fault_filter_s: Some(1.0),
        alarm_startup_samples: 0,
    }
}

/// A steady full-load operating point (ω_r 1.6 rad/s, ω_g 152 rad/s, β 10°, τ_g 30 kN·m).
const U: [f64; 2] = [30e3, 10.0];
const Y: [f64; 4] = [1.6, 152.0, 10.0, 30e3];
const MU: [f64; 3] = [1.6, 10.0, 6.0];

/// Runs `n` healthy samples; returns whether the last one compensated.
fn settle(engine: &mut Engine, n: usize) -> bool {
    let mut on = false;
    for _ in 0..n {
        on = engine.step(&U, &Y, &MU, TickInputs::Fresh, TS).compensating;
    }
    on
}

#[test]
fn starts_in_hold_off_then_compensates() {
    let (model, gains) = files();
    let mut engine = Engine::new(&model, &gains, config(100)).unwrap();
    let first = engine.step(&U, &Y, &MU, TickInputs::Fresh, TS);
    assert!(!first.compensating);
    assert_eq!(first.u_c, U);
    assert!(first.pass_through.is_healthy(), "hold-off is not an issue");
    assert!(first.holdoff_remaining > 0);
    assert!(settle(&mut engine, 200));
}

#[test]
fn a_short_stale_run_holds_the_correction_a_longer_one_passes_through() {
    let (model, gains) = files();
    let mut config = config(50);
    config.compensation.stale_hold_samples = 10;
    let mut engine = Engine::new(&model, &gains, config).unwrap();
    assert!(settle(&mut engine, 300));
    let held = engine
        .step(&U, &Y, &MU, TickInputs::Fresh, TS)
        .applied
        .clone();
    assert!(
        held.iter().any(|&c| c != 0.0),
        "a correction to hold: {held:?}"
    );
    // Up to the bound: still compensating, with the last correction, and saying why.
    for k in 0..10 {
        let s = engine.step(&U, &Y, &MU, TickInputs::Stale, TS);
        assert!(s.compensating && s.riding_through, "stale sample {k}");
        assert_eq!(s.applied, held, "the correction is held, not moved");
        assert!((s.u_c[0] - (U[0] - held[0])).abs() < 1e-9);
        assert!(s.pass_through.is_healthy());
        assert!(s.observer_ok, "the observer keeps estimating");
    }
    // One more: the run is too long, pass-through bit for bit.
    let s = engine.step(&U, &Y, &MU, TickInputs::Stale, TS);
    assert!(!s.compensating && !s.riding_through);
    assert_eq!(s.u_c, U, "bit-for-bit pass-through");
    assert_eq!(s.y_c, Y);
    assert!(s.pass_through.contains(HealthIssue::InputStale));
    // Back to healthy: 50 samples of hold-off, then compensating again.
    let mut first_on = None;
    for k in 0..100 {
        if engine.step(&U, &Y, &MU, TickInputs::Fresh, TS).compensating {
            first_on = Some(k);
            break;
        }
    }
    assert_eq!(first_on, Some(50));
}

#[test]
fn isolated_stale_samples_never_stop_the_compensation() {
    let (model, gains) = files();
    let mut config = config(50);
    config.compensation.stale_hold_samples = 1;
    let mut engine = Engine::new(&model, &gains, config).unwrap();
    assert!(settle(&mut engine, 300));
    for k in 0..1000 {
        let inputs = if k % 2 == 0 {
            TickInputs::Stale
        } else {
            TickInputs::Fresh
        };
        let s = engine.step(&U, &Y, &MU, inputs, TS);
        assert!(s.compensating, "sample {k}");
        assert_eq!(s.riding_through, inputs == TickInputs::Stale);
    }
}

#[test]
fn silence_passes_the_command_through_at_once() {
    let (model, gains) = files();
    let mut engine = Engine::new(&model, &gains, config(50)).unwrap();
    assert!(settle(&mut engine, 300));
    let s = engine.step(&U, &Y, &MU, TickInputs::Silent, TS);
    assert!(!s.compensating && !s.riding_through);
    assert_eq!(s.u_c, U, "bit-for-bit pass-through");
    assert!(s.pass_through.contains(HealthIssue::InputSilent));
    assert!(!s.pass_through.contains(HealthIssue::InputStale));
}

#[test]
fn without_a_hold_one_stale_sample_passes_through() {
    let (model, gains) = files();
    let mut config = config(50);
    config.compensation.stale_hold_samples = 0;
    let mut engine = Engine::new(&model, &gains, config).unwrap();
    assert!(settle(&mut engine, 300));
    let s = engine.step(&U, &Y, &MU, TickInputs::Stale, TS);
    assert!(!s.compensating);
    assert!(s.pass_through.contains(HealthIssue::InputStale));
}

#[test]
fn nan_measurement_is_refused_and_stops_the_compensation() {
    let (model, gains) = files();
    let mut engine = Engine::new(&model, &gains, config(10)).unwrap();
    assert!(settle(&mut engine, 300));
    let before = engine
        .step(&U, &Y, &MU, TickInputs::Fresh, TS)
        .fault
        .clone();
    let mut y = Y;
    y[1] = f64::NAN;
    let s = engine.step(&U, &y, &MU, TickInputs::Fresh, TS);
    assert!(!s.observer_ok);
    assert!(s.observer_error.is_some());
    assert!(!s.compensating);
    assert!(s.pass_through.contains(HealthIssue::NonFinite));
    assert_eq!(s.u_c, U);
    assert_eq!(s.fault, before, "the last accepted estimate is kept");
    // The next, finite sample is still passed through (the observer's refusal is carried).
    let s = engine.step(&U, &Y, &MU, TickInputs::Fresh, TS);
    assert!(!s.compensating);
    assert!(s.pass_through.contains(HealthIssue::NonFinite));
}

#[test]
fn a_diverging_observer_is_reported_and_never_compensates() {
    let (model, mut gains) = files();
    // An absurd gains file: every Φ_i scaled by 1.5 (unstable error dynamics).
    for rule in &mut gains.rules {
        if let Some(phi) = rule.phi.as_mut() {
            *phi *= 1.5;
        }
    }
    let mut engine = Engine::new(&model, &gains, config(10)).unwrap();
    let mut failed_at = None;
    for k in 0..2000 {
        let s = engine.step(&U, &Y, &MU, TickInputs::Fresh, TS);
        if !s.observer_ok {
            failed_at.get_or_insert(k);
        }
        if failed_at.is_some() && k > failed_at.unwrap() {
            assert!(!s.compensating);
            assert!(
                s.pass_through.contains(HealthIssue::ObserverFailed)
                    || s.pass_through.contains(HealthIssue::EstimateImplausible),
                "{:?}",
                s.pass_through
            );
            assert_eq!(s.u_c, U);
        }
    }
    assert!(failed_at.is_some(), "the observer must report divergence");
}

#[test]
fn an_implausible_estimate_stops_the_compensation() {
    let (model, gains) = files();
    let mut engine = Engine::new(&model, &gains, config(10)).unwrap();
    assert!(settle(&mut engine, 300));
    // The rotor-speed sensor reads 3 rad/s too much: f̂_s heads for 3 rad/s, beyond the
    // plausible 2 rad/s of the configuration.
    let mut y = Y;
    y[0] += 3.0;
    let mut mu = MU;
    mu[0] += 3.0;
    let mut stopped = false;
    for _ in 0..2000 {
        let s = engine.step(&U, &y, &mu, TickInputs::Fresh, TS);
        if s.pass_through.contains(HealthIssue::EstimateImplausible) {
            assert!(!s.compensating);
            assert_eq!(s.y_c, y);
            stopped = true;
            break;
        }
    }
    assert!(stopped);
}

#[test]
fn a_bad_configuration_is_refused() {
    let (model, gains) = files();
    let mut c = config(10);
    c.alarms.pop();
    assert!(matches!(
        Engine::new(&model, &gains, c),
        Err(EngineError::Size { .. })
    ));
    let mut c = config(10);
    c.fault_filter_s = Some(-1.0);
    assert!(matches!(
        Engine::new(&model, &gains, c),
        Err(EngineError::FaultFilter(_))
    ));
}

#[test]
fn a_step_copied_with_clone_from_is_equal_and_keeps_its_buffers() {
    let (model, gains) = files();
    let mut engine = Engine::new(&model, &gains, config(10)).unwrap();
    let first = engine.step(&U, &Y, &MU, TickInputs::Fresh, TS);
    let mut kept = first.clone();
    assert_eq!(kept, *first);
    let buffers = |s: &estimation::runtime::engine::EngineStep| {
        [
            s.x_hat.as_ptr() as usize,
            s.fault.as_ptr() as usize,
            s.fault_raw.as_ptr() as usize,
            s.output_residual.as_ptr() as usize,
            s.u_c.as_ptr() as usize,
            s.y_c.as_ptr() as usize,
            s.applied.as_ptr() as usize,
            s.limiting.as_ptr() as usize,
            s.alarms.as_ptr() as usize,
        ]
    };
    let before = buffers(&kept);
    // Healthy, stale, healthy again: every field changes at some point.
    for inputs in [
        TickInputs::Fresh,
        TickInputs::Stale,
        TickInputs::Fresh,
        TickInputs::Fresh,
    ] {
        for _ in 0..20 {
            let step = engine.step(&U, &Y, &MU, inputs, TS);
            kept.clone_from(step);
            assert_eq!(kept, *step);
        }
    }
    assert_eq!(buffers(&kept), before, "clone_from reallocated a buffer");
}

#[test]
fn while_diagnosed_the_healthy_plant_gets_the_commands_unchanged_and_a_diagnosis_ramps_in() {
    use estimation::runtime::compensation::Engagement;
    let (model, gains) = files();
    let mut config = config(10);
    config.compensation.engagement = Engagement::WhileDiagnosed;
    config.compensation.channels[0].max_rate_per_s = 1000.0;
    // Alarms far above this operating point's estimates: only set_diagnosed engages.
    config.alarms = vec![
        AlarmConfig::from_noise(1e9, 100.0).unwrap(),
        AlarmConfig::from_noise(1e9, 100.0).unwrap(),
    ];
    let mut engine = Engine::new(&model, &gains, config).unwrap();
    for k in 0..300 {
        let s = engine.step(&U, &Y, &MU, TickInputs::Fresh, TS);
        // The fault estimate is not zero at this operating point, but nothing is diagnosed.
        if s.compensating {
            assert_eq!(s.u_c, U, "sample {k}: bit for bit");
            assert_eq!(s.y_c, Y, "sample {k}");
        }
    }
    let f = engine.step(&U, &Y, &MU, TickInputs::Fresh, TS).fault[0];
    assert!(f.abs() > 1.0, "an estimate to apply: {f}");
    // Diagnosed: the correction ramps towards f̂ under the rate limit (10 N·m per sample).
    engine.set_diagnosed(0, true);
    let mut last = 0.0_f64;
    for _ in 0..20 {
        let s = engine.step(&U, &Y, &MU, TickInputs::Fresh, TS);
        let c = s.applied[0];
        assert!((c - last).abs() <= 10.0 + 1e-9, "{last} → {c}");
        assert!(c != 0.0);
        assert!((s.u_c[0] - (U[0] - c)).abs() < 1e-9);
        last = c;
    }
    // Cleared: back to zero under the rate limit, then bit for bit again.
    engine.set_diagnosed(0, false);
    let mut steps = 0;
    loop {
        let c = engine.step(&U, &Y, &MU, TickInputs::Fresh, TS).applied[0];
        assert!((c - last).abs() <= 10.0 + 1e-9 && c.abs() <= last.abs());
        last = c;
        if c == 0.0 {
            break;
        }
        steps += 1;
        assert!(steps < 10_000);
    }
    let s = engine.step(&U, &Y, &MU, TickInputs::Fresh, TS);
    assert_eq!(s.u_c, U, "bit for bit once the correction is back at zero");
}
