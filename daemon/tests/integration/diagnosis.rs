//! The diagnosis bank with the shipped configuration (`examples/fdid.toml`, calibrated on
//! fault-free seeds 101 and 102) on runs it was not calibrated on: the benchmark's faults
//! detected and isolated, the thesis's two faults within 10 samples, no alarm on fault-free
//! runs, and faults at other times, on other components and in the other load region than
//! the benchmark's. The full campaign (10 + 3 + 20 seeds and the grid of every fault kind on
//! every target) is `daemon/examples/diagnosis_campaign.rs`; its figures are in
//! `estimation/DIAGNOSIS.md`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::diagnosis::DiagnosisConfig;
use fdid::analyze::diagnosis::{DiagnosisScore, FaultScore, run_bank, score};
use synth::scenario::parse_scenario;
use synth::sim::Simulation;

use crate::common::recordings;

fn shipped() -> DiagnosisConfig {
    let path = crate::common::root().join("examples/fdid.toml");
    fdid::analyze::run::diagnosis_of_config(&path, 0.01)
        .unwrap()
        .expect("the shipped configuration has [diagnosis]")
}

/// The shipped plant interface.
fn plant() -> fdid::plant::PlantInterface {
    fdid::analyze::run::plant_of_config(&crate::common::root().join("examples/fdid.toml")).unwrap()
}

fn diagnose(recording: &fdid::analyze::recording::Recording) -> DiagnosisScore {
    let series = run_bank(&shipped(), &plant(), recording).unwrap();
    score(recording, &series)
}

fn fault<'a>(score: &'a DiagnosisScore, name: &str) -> &'a FaultScore {
    score
        .faults
        .iter()
        .find(|f| f.name == name)
        .unwrap_or_else(|| panic!("no fault {name}"))
}

fn show(score: &DiagnosisScore) {
    for f in &score.faults {
        eprintln!(
            "{:<30} delay {:?} first {:?} isolated {} class {:?} estimate {:?} ζ {:?} clear {:?}",
            f.name,
            f.delay_samples,
            f.first_alarm,
            f.isolated,
            f.class,
            f.estimate,
            f.damping_ratio,
            f.clearing_delay_s
        );
    }
}

#[test]
fn benchmark_faults_are_detected_isolated_and_nothing_else_is_raised() {
    let score = diagnose(&recordings::builtin("benchmark", 1));
    show(&score);
    assert!(score.false_alarms.is_empty(), "{:?}", score.false_alarms);
    // Every fault is found and named right. Delay bounds: the benchmark's requirement where it
    // holds on every campaign seed, else the campaign's worst with a margin (a gain on a pitch
    // sensor near 0° and the pitch dynamics show only as the blade moves; the drive train's
    // balance works in blocks of 10 s).
    let bounds = [
        ("f1-pitch1-m1-fixed", 10),
        ("f2-pitch2-m2-gain", 1000),
        ("f3-pitch3-m1-fixed", 10),
        ("f4-rotor-speed-m1-fixed", 10),
        ("f5-rotor-speed-m2-gain", 10),
        ("f5-generator-speed-m2-gain", 10),
        ("f6-pitch2-dynamics", 500),
        ("f7-pitch3-dynamics", 8000),
        ("f8-torque-offset", 15),
        ("f9-drivetrain-efficiency", 6000),
    ];
    for (name, bound) in bounds {
        let f = fault(&score, name);
        assert!(f.isolated, "{name}: first alarm {:?}", f.first_alarm);
        let delay = f.delay_samples.unwrap();
        assert!(delay <= bound, "{name}: {delay} samples > {bound}");
    }
    // Classes and sizes where the evidence tells them.
    let stuck = fault(&score, "f4-rotor-speed-m1-fixed");
    assert_eq!(stuck.class.as_deref(), Some("fixed_value"));
    assert!((stuck.estimate.unwrap() - 1.4).abs() < 1e-9);
    let gain = fault(&score, "f5-generator-speed-m2-gain");
    assert_eq!(gain.class.as_deref(), Some("gain"));
    assert!((gain.estimate.unwrap() - 0.9).abs() < 0.005);
    let offset = fault(&score, "f8-torque-offset");
    assert_eq!(offset.class.as_deref(), Some("offset"));
    assert!((offset.estimate.unwrap() - 100.0).abs() < 5.0);
    // Changed pitch dynamics: natural frequency and damping ratio of the faulty actuator
    // (benchmark fault 6: ω_n 5.73 rad/s, ζ 0.45, abrupt).
    let dynamics = fault(&score, "f6-pitch2-dynamics");
    assert_eq!(dynamics.class.as_deref(), Some("dynamics"));
    let (omega, zeta) = (dynamics.estimate.unwrap(), dynamics.damping_ratio.unwrap());
    assert!((omega - 5.73).abs() < 0.1 * 5.73, "ω_n {omega}");
    assert!((zeta - 0.45).abs() < 0.05, "ζ {zeta}");
    // The drive train's efficiency (benchmark fault 9: 0.97 → 0.92).
    let efficiency = fault(&score, "f9-drivetrain-efficiency");
    assert_eq!(efficiency.class.as_deref(), Some("efficiency"));
    assert!((efficiency.estimate.unwrap() - 0.92).abs() < 0.01);
}

#[test]
fn a_ramped_pitch_dynamics_fault_is_estimated_at_full_severity() {
    // Benchmark fault 7 ramps in over 3400–3430 s to ω_n 3.42 rad/s, ζ 0.9 and out over
    // 3470–3500 s. Its alarm comes and goes with the blade's motion (seed 1: isolated from
    // 3406 s, quiet while the blade stands still from about 3449 s, raised again at 3470 s);
    // the fit goes on through the gaps and forgets with a 10 s time constant. In 3471–3477 s
    // its memory holds the full-severity fault with the blade moving: the median estimate
    // there is the fault's.
    let recording = recordings::builtin("benchmark", 1);
    let series = run_bank(&shipped(), &plant(), &recording).unwrap();
    let actuator = estimation::diagnosis::isolate::pitch_actuator(2);
    let mut omegas = Vec::new();
    let mut zetas = Vec::new();
    for k in 347_100..347_700 {
        if let Some(&(class, omega, zeta)) = series.estimates_at(k).map(|e| &e[actuator]) {
            assert_eq!(
                class,
                estimation::diagnosis::FaultClass::Dynamics,
                "sample {k}"
            );
            if omega.is_finite() && zeta.is_finite() {
                omegas.push(omega);
                zetas.push(zeta);
            }
        }
    }
    assert!(
        omegas.len() > 300,
        "{} estimates in 3471–3477 s",
        omegas.len()
    );
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (omega, zeta) = (median(&mut omegas), median(&mut zetas));
    eprintln!("fault 7 at full severity: median ω_n {omega}, ζ {zeta}");
    assert!((omega - 3.42).abs() < 0.1 * 3.42, "ω_n {omega}");
    assert!((zeta - 0.9).abs() < 0.1, "ζ {zeta}");
}

#[test]
fn thesis_faults_are_detected_within_ten_samples() {
    let score = diagnose(&recordings::builtin("thesis", 1));
    show(&score);
    assert!(score.false_alarms.is_empty(), "{:?}", score.false_alarms);
    let loss = fault(&score, "torque-actuator-loss");
    assert_eq!(loss.first_alarm, ["converter"]);
    assert!(loss.delay_samples.unwrap() <= 10);
    // A 50 % loss of effectiveness: the converter's torque is 0.5 × its model's.
    assert_eq!(loss.class.as_deref(), Some("gain"));
    assert!((loss.estimate.unwrap() - 0.5).abs() < 0.01);
    let sensor = fault(&score, "rotor-speed-sensor-gain");
    assert_eq!(sensor.first_alarm, ["rotor_speed_m1"]);
    assert!(sensor.delay_samples.unwrap() <= 10);
}

#[test]
fn fault_free_runs_raise_no_alarm() {
    for seed in 1..=3 {
        let recording = recordings::builtin("fault-free", seed);
        let series = run_bank(&shipped(), &plant(), &recording).unwrap();
        let alarmed = series.faulty.iter().filter(|&&f| f != 0).count();
        assert_eq!(alarmed, 0, "seed {seed}: {alarmed} samples with an alarm");
        assert_eq!(series.unexplained_samples, 0, "seed {seed}");
    }
}

/// A 600 s run at a constant mean wind with turbulence and `faults` (TOML `[[faults]]`).
fn run_with(wind_m_s: f64, seed: u64, faults: &str) -> DiagnosisScore {
    let text = format!(
        "name = \"elsewhere\"\nduration = \"600 s\"\nseed = {seed}\n\n[wind]\nkind = \
         \"constant\"\nspeed = \"{wind_m_s} m/s\"\n\n[wind.turbulence]\nintensity = \"12 %\"\n\
         length_scale = \"600 m\"\n\n[noise]\nenabled = true\n{faults}"
    );
    let scenario = parse_scenario(&text, "elsewhere", None).unwrap();
    let mut sim = Simulation::new(&scenario).unwrap();
    let mut run = Vec::new();
    while let Some(s) = sim.next_sample() {
        run.push(s.clone());
    }
    diagnose(&recordings::of_run(&scenario, &run))
}

#[test]
fn faults_elsewhere_than_the_benchmarks_are_isolated() {
    // Other blades, other sensors, other kinds and both load regions, one after the other.
    let partial = run_with(
        8.0,
        7,
        r#"
[[faults]]
name = "pitch2-m2-stuck"
kind = "sensor_fixed"
target = "pitch2_m2"
start = 60
end = 120
value = "3 deg"

[[faults]]
name = "generator-speed-m1-offset"
kind = "sensor_offset"
target = "generator_speed_m1"
start = 160
end = 220
offset = "5 rad/s"

[[faults]]
name = "power-gain"
kind = "sensor_gain"
target = "generator_power"
start = 260
end = 320
gain = 1.05

[[faults]]
name = "torque-sensor-drift"
kind = "sensor_drift"
target = "generator_torque"
start = 360
end = 420
rate = "20 N*m/s"

[[faults]]
name = "pitch1-actuator-offset"
kind = "actuator_offset"
target = "pitch1"
start = 460
end = 520
offset = "1 deg"

[[faults]]
name = "wind-speed-offset"
kind = "sensor_offset"
target = "wind_speed"
start = 545
end = 600
offset = "-2 m/s"
"#,
    );
    let full = run_with(
        18.0,
        8,
        r#"
[[faults]]
name = "pitch1-m2-gain"
kind = "sensor_gain"
target = "pitch1_m2"
start = 60
end = 120
gain = 1.2

[[faults]]
name = "rotor-speed-m2-offset"
kind = "sensor_offset"
target = "rotor_speed_m2"
start = 160
end = 220
offset = "0.3 rad/s"

[[faults]]
name = "pitch3-air-in-oil"
kind = "pitch_dynamics"
target = "pitch3"
start = 260
end = 320
natural_frequency = "3.42 rad/s"
damping_ratio = 0.9

[[faults]]
name = "converter-loss"
kind = "actuator_loss"
target = "generator_torque"
start = 360
end = 420
loss = "20 %"

[[faults]]
name = "generator-speed-m2-drift"
kind = "sensor_drift"
target = "generator_speed_m2"
start = 460
end = 520
rate = "1 rad/s/s"

[[faults]]
name = "drive-train-efficiency"
kind = "drivetrain_efficiency"
start = 545
end = 600
efficiency = 0.9
"#,
    );
    for score in [&partial, &full] {
        show(score);
        assert!(score.false_alarms.is_empty(), "{:?}", score.false_alarms);
        for f in &score.faults {
            assert!(f.isolated, "{}: first alarm {:?}", f.name, f.first_alarm);
            // The drive train's balance (the efficiency, the anemometer) works in 10 s blocks.
            let bound = if f.name.starts_with("drive") || f.name.starts_with("wind") {
                4000
            } else {
                1000
            };
            assert!(
                f.delay_samples.unwrap() < bound,
                "{}: {:?}",
                f.name,
                f.delay_samples
            );
        }
    }
    // A pitch actuator's offset is an offset (in degrees, told by the output-error fit), not
    // changed dynamics, though the offset also raises the variance tests; air in the oil is
    // changed dynamics.
    let class = |score: &DiagnosisScore, name: &str| {
        let f = score.faults.iter().find(|f| f.name == name).unwrap();
        (
            f.class.clone().unwrap_or_default(),
            f.estimate.unwrap_or(f64::NAN),
        )
    };
    let (c, v) = class(&partial, "pitch1-actuator-offset");
    assert!(c == "offset" && (v - 1.0).abs() < 0.2, "{c} {v}");
    let (c, v) = class(&full, "pitch3-air-in-oil");
    assert!(c == "dynamics" && (v - 3.42).abs() < 0.5, "{c} {v}");
    let (c, v) = class(&full, "drive-train-efficiency");
    assert!(c == "efficiency" && (v - 0.9).abs() < 0.01, "{c} {v}");
}

#[test]
fn calibration_finds_the_anemometer_bias_and_the_balance_noise() {
    // The benchmark's anemometer reads 1.5 m/s high (DESIGN.md §3); the drive-train balance's
    // calibration finds that offset, a gain near 1 (the rotor-effective wind against the hub's),
    // and a block σ near the shipped one, from one fault-free run it was not shipped from.
    let recording = recordings::builtin("fault-free", 3);
    let config = fdid::analyze::diagnosis::calibrate(
        estimation::diagnosis::PlantConstants::benchmark(),
        &plant(),
        &[recording],
        shipped().sensor_quantum,
        5.0,
        3.0,
    )
    .unwrap();
    let c = config.constants;
    assert!(
        (c.wind_offset_m_s - 1.5).abs() < 0.1,
        "{}",
        c.wind_offset_m_s
    );
    assert!((c.wind_gain - 0.993).abs() < 0.01, "{}", c.wind_gain);
    let r = estimation::diagnosis::residuals::DRIVE_TRAIN_BALANCE;
    let (sigma, shipped_sigma) = (config.residual_sigma[r], shipped().residual_sigma[r]);
    assert!(
        (sigma / shipped_sigma - 1.0).abs() < 0.2,
        "{sigma} vs {shipped_sigma}"
    );
}

/// The corrected readings over the benchmark's sensor faults 1–5 (seed 3): each isolated sensor
/// reads a healthy substitute close to the truth, every other sensor its own reading, and
/// releasing a substitute steps by the noise only.
#[test]
fn benchmark_sensor_faults_are_substituted_by_healthy_references() {
    use estimation::diagnosis::{DiagnosisBank, PlantSample, SENSOR_NAMES, SensorSource};
    let mut scenario = synth::scenario::builtin::resolve("benchmark").unwrap();
    scenario.seed = 3;
    scenario.duration_s = 2800.0;
    scenario.faults.retain(|f| f.window.start_s < 2800.0);
    let mut sim = Simulation::new(&scenario).unwrap();
    let mut bank = DiagnosisBank::new(shipped()).unwrap();
    // Benchmark sensor noise σ (DESIGN.md §3), in SENSOR_NAMES order.
    let sigma = [
        0.707, 0.159, 0.159, 0.224, 0.224, 9.49, 31.6, 0.447, 0.447, 0.447, 0.447, 0.447, 0.447,
    ];
    let mut substituted = [0_usize; 13];
    let mut error_sq = [0.0_f64; 13];
    let mut previous: Option<estimation::diagnosis::CorrectedSensors> = None;
    let mut releases = 0;
    while let Some(s) = sim.next_sample() {
        let c = &s.commands;
        let sample = PlantSample::from_sensors(
            &s.measured,
            c.generator_torque_setpoint_nm,
            c.pitch_setpoint_deg,
        );
        bank.step(&sample);
        let corrected = bank.corrected(&sample);
        let in_window = s.faults.iter().any(|f| f.active);
        for i in 0..13 {
            let source = corrected.sources[i];
            if source == SensorSource::Reading {
                assert_eq!(corrected.values[i].to_bits(), s.measured[i].to_bits());
            } else {
                assert!(
                    source.is_substitute(),
                    "t = {} s: {} {source:?}",
                    s.time_s,
                    SENSOR_NAMES[i]
                );
                substituted[i] += 1;
                let e = corrected.values[i] - s.signals.sensors[i];
                error_sq[i] += e * e;
            }
            if let Some(p) = &previous
                && p.sources[i].is_substitute()
                && source == SensorSource::Reading
            {
                releases += 1;
                let step = (corrected.values[i] - p.values[i]).abs();
                assert!(
                    step < 6.0 * std::f64::consts::SQRT_2 * sigma[i],
                    "t = {} s: {} released with a step of {step}",
                    s.time_s,
                    SENSOR_NAMES[i]
                );
            }
        }
        if !in_window && s.time_s > 10.0 {
            // Outside the windows (and their clearing), nothing but the clearing of an alarm.
            let recent = scenario
                .faults
                .iter()
                .any(|f| (f.window.end_s..f.window.end_s + 45.0).contains(&s.time_s));
            assert!(
                recent || !corrected.any_substitute(),
                "t = {} s: substituted outside a fault: {:?}",
                s.time_s,
                corrected.sources
            );
        }
        previous = Some(corrected);
    }
    let expected = [
        "pitch1_m1",
        "pitch2_m2",
        "pitch3_m1",
        "rotor_speed_m1",
        "rotor_speed_m2",
        "generator_speed_m2",
    ];
    for (i, name) in SENSOR_NAMES.iter().enumerate() {
        let rms = (error_sq[i] / substituted[i].max(1) as f64).sqrt();
        eprintln!(
            "{name:<20} substituted {:>6} samples, RMS error against the truth {rms:.4} (σ {})",
            substituted[i], sigma[i]
        );
        if expected.contains(name) {
            // Most of its 100 s window (10 000 samples).
            assert!(substituted[i] > 8000, "{name}: {}", substituted[i]);
            assert!(rms < 2.0 * sigma[i], "{name}: RMS {rms}");
            if name.starts_with("pitch") {
                // The twin's observer, not its reading: its noise low-passed over the 1 s
                // absorption, about 0.07 σ (`ResidualBank::pitch_sensor_estimate_deg`).
                assert!(rms < 0.2 * sigma[i], "{name}: RMS {rms}");
            }
        } else {
            assert_eq!(substituted[i], 0, "{name}");
        }
    }
    assert!(releases >= expected.len(), "{releases} releases");
}
