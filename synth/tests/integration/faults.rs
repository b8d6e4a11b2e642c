//! Each built-in scenario's faults appear in the output at the declared windows with the
//! declared magnitudes; one test per fault kind.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use synth::fixture;
use synth::record::Sample;
use synth::scenario::{Scenario, builtin, parse_scenario};
use synth::sensors::SensorId;
use synth::sim::Simulation;

fn run(scenario: &Scenario) -> Vec<Sample> {
    Simulation::new(scenario).unwrap().collect()
}

/// The whole run of built-in scenario `name`, simulated once per build and shared with the
/// other test binaries (`synth::fixture`).
fn builtin_run(name: &str) -> &'static [Sample] {
    fixture::samples(&builtin::resolve(name).unwrap()).unwrap_or_else(|e| panic!("{e}"))
}

fn benchmark() -> &'static [Sample] {
    builtin_run("benchmark")
}

fn thesis() -> &'static [Sample] {
    builtin_run("thesis")
}

fn fault_free() -> &'static [Sample] {
    builtin_run("fault-free")
}

/// Index of fault `name` in built-in scenario `scenario`, and its window.
fn fault(scenario: &str, name: &str) -> (usize, f64, f64) {
    let s = builtin::resolve(scenario).unwrap();
    let i = s.faults.iter().position(|f| f.name == name).unwrap();
    (i, s.faults[i].window.start_s, s.faults[i].window.end_s)
}

/// The fault is flagged active exactly inside its window, and nowhere else.
fn assert_window(run: &[Sample], index: usize, start: f64, end: f64) {
    for s in run {
        let inside = s.time_s >= start - 1e-9 && s.time_s < end - 1e-9;
        assert_eq!(
            s.faults[index].active, inside,
            "fault {index} at {} s",
            s.time_s
        );
        if !inside {
            assert_eq!(
                s.faults[index].magnitude, 0.0,
                "fault {index} at {} s",
                s.time_s
            );
        }
    }
}

fn inside(run: &[Sample], start: f64, end: f64) -> impl Iterator<Item = &Sample> {
    run.iter()
        .filter(move |s| s.time_s >= start && s.time_s < end - 1e-9)
}

fn mean_and_std(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = values.collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    (
        mean,
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

#[test]
fn sensor_fixed_value_faults_hold_the_declared_value() {
    let run = benchmark();
    for (name, sensor, value) in [
        ("f1-pitch1-m1-fixed", SensorId::Pitch1Sensor1, 5.0),
        ("f3-pitch3-m1-fixed", SensorId::Pitch3Sensor1, 10.0),
        ("f4-rotor-speed-m1-fixed", SensorId::RotorSpeed1, 1.4),
    ] {
        let (i, start, end) = fault("benchmark", name);
        assert_window(run, i, start, end);
        for s in inside(run, start, end) {
            assert_eq!(
                s.measured[sensor.index()],
                value,
                "{name} at {} s",
                s.time_s
            );
            let expected = value - s.signals.sensors[sensor.index()];
            assert!((s.faults[i].magnitude - expected).abs() < 1e-9, "{name}");
        }
        // Outside the window the sensor reads the truth plus noise.
        let before = inside(run, start - 100.0, start);
        let (_, std) = mean_and_std(
            before.map(|s| s.measured[sensor.index()] - s.signals.sensors[sensor.index()]),
        );
        assert!(
            (std / sensor.noise_std() - 1.0).abs() < 0.1,
            "{name}: noise σ {std}"
        );
    }
}

#[test]
fn sensor_gain_faults_scale_the_reading() {
    let cases = [
        (
            "benchmark",
            "f2-pitch2-m2-gain",
            SensorId::Pitch2Sensor2,
            1.2,
        ),
        (
            "benchmark",
            "f5-rotor-speed-m2-gain",
            SensorId::RotorSpeed2,
            1.1,
        ),
        (
            "benchmark",
            "f5-generator-speed-m2-gain",
            SensorId::GeneratorSpeed2,
            0.9,
        ),
        (
            "thesis",
            "rotor-speed-sensor-gain",
            SensorId::RotorSpeed1,
            0.5,
        ),
    ];
    for (scenario, name, sensor, gain) in cases {
        let run = if scenario == "thesis" {
            thesis()
        } else {
            benchmark()
        };
        let (i, start, end) = fault(scenario, name);
        assert_window(run, i, start, end);
        let j = sensor.index();
        for s in inside(run, start, end) {
            let expected = (gain - 1.0) * s.signals.sensors[j];
            assert!(
                (s.faults[i].magnitude - expected).abs() < 1e-9,
                "{name} at {}",
                s.time_s
            );
        }
        // The reading minus `gain × truth` is the sensor's noise (plus the thesis
        // disturbances, a fraction of it), centred on zero.
        let (mean, std) = mean_and_std(
            inside(run, start, end).map(|s| s.measured[j] - gain * s.signals.sensors[j]),
        );
        assert!(
            mean.abs() < 0.05 * sensor.noise_std(),
            "{name}: mean {mean}"
        );
        assert!(
            (std / sensor.noise_std() - 1.0).abs() < 0.1,
            "{name}: σ {std}"
        );
    }
}

#[test]
fn sensor_offset_and_drift_faults_add_their_signal() {
    let text = r#"
name = "offset-and-drift"
duration = 100
[wind]
kind = "constant"
speed = 9
[[faults]]
name = "torque-offset"
kind = "sensor_offset"
target = "generator_torque"
start = 20
end = 40
offset = "1.5 kN*m"
[[faults]]
name = "speed-drift"
kind = "sensor_drift"
target = "generator_speed_m1"
start = 50
end = 90
rate = "0.5 rad/s/s"
"#;
    let scenario = parse_scenario(text, "offset-and-drift.toml", None).unwrap();
    let run = run(&scenario);
    assert_window(&run, 0, 20.0, 40.0);
    assert_window(&run, 1, 50.0, 90.0);
    let torque = SensorId::GeneratorTorque.index();
    for s in inside(&run, 20.0, 40.0) {
        assert!(
            (s.faults[0].magnitude - 1500.0).abs() < 1e-9,
            "{}",
            s.faults[0].magnitude
        );
    }
    let (mean, _) = mean_and_std(
        inside(&run, 20.0, 40.0).map(|s| s.measured[torque] - s.signals.sensors[torque]),
    );
    assert!((mean - 1500.0).abs() < 2.0, "offset seen as {mean}");
    for s in inside(&run, 50.0, 90.0) {
        let expected = 0.5 * (s.time_s - 50.0);
        assert!(
            (s.faults[1].magnitude - expected).abs() < 1e-9,
            "drift at {}",
            s.time_s
        );
    }
}

#[test]
fn actuator_loss_of_effectiveness_halves_the_converter_input() {
    let run = thesis();
    let (i, start, end) = fault("thesis", "torque-actuator-loss");
    assert_window(run, i, start, end);
    for s in run {
        let c = &s.commands;
        let expected = if s.faults[i].active { 0.5 } else { 1.0 } * c.generator_torque_ref_nm;
        assert!(
            (c.converter_input_nm - expected).abs() < 1e-6,
            "at {} s",
            s.time_s
        );
        assert!(
            (s.faults[i].magnitude - (c.converter_input_nm - c.generator_torque_ref_nm)).abs()
                < 1e-6
        );
    }
    // The plant feels it: the generator torque is half the controller's reference.
    let (ratio, _) = mean_and_std(
        inside(run, start + 10.0, end)
            .map(|s| s.truth.generator_torque_nm / s.commands.generator_torque_ref_nm),
    );
    assert!((ratio - 0.5).abs() < 0.01, "τ_g / τ_g,r = {ratio}");
}

#[test]
fn actuator_offset_adds_to_the_converter_input() {
    let run = benchmark();
    let (i, start, end) = fault("benchmark", "f8-torque-offset");
    assert_window(run, i, start, end);
    for s in inside(run, start, end) {
        let c = &s.commands;
        assert!((c.converter_input_nm - c.generator_torque_ref_nm - 100.0).abs() < 1e-6);
        assert!((s.faults[i].magnitude - 100.0).abs() < 1e-9);
    }
}

#[test]
fn pitch_dynamics_faults_change_the_blade_response() {
    let run = benchmark();
    let cases = [
        ("f6-pitch2-dynamics", 1usize, 5.73, 0.0),
        ("f7-pitch3-dynamics", 2, 3.42, 30.0),
    ];
    for (name, blade, natural_frequency, ramp) in cases {
        let (i, start, end) = fault("benchmark", name);
        assert_window(run, i, start, end);
        let full = inside(run, start + ramp, end - ramp);
        for s in full {
            assert!((s.faults[i].severity - 1.0).abs() < 1e-9);
            assert!((s.faults[i].magnitude - (natural_frequency - 11.11)).abs() < 1e-9);
        }
        if ramp > 0.0 {
            let middle_of_ramp = inside(run, start + ramp / 2.0, end).next().unwrap();
            assert!((middle_of_ramp.faults[i].severity - 0.5).abs() < 1e-3);
        }
        // The slower actuator lags blade 1's: the pitch difference grows well beyond what the
        // blades' independent sensor noise causes outside the window.
        let difference = |from: f64, to: f64| {
            let (_, std) = mean_and_std(
                inside(run, from, to).map(|s| s.truth.pitch_deg[blade] - s.truth.pitch_deg[0]),
            );
            std
        };
        let during = difference(start + ramp, end - ramp);
        let before = difference(start - 100.0, start);
        println!(
            "{name}: σ(β_{} − β_1) {during:.4}° in the window, {before:.4}° before",
            blade + 1
        );
        assert!(during > 2.0 * before, "{name}: {during} vs {before}");
    }
}

#[test]
fn drive_train_efficiency_fault_lowers_the_power_and_nothing_differs_before_it() {
    let faulty = benchmark();
    let healthy = fault_free();
    let (i, start, end) = fault("benchmark", "f9-drivetrain-efficiency");
    assert_window(faulty, i, start, end);
    for s in inside(faulty, start, end) {
        assert!((s.faults[i].magnitude + 0.05).abs() < 1e-12);
    }
    // Same seed: the runs are identical up to the first fault.
    let first_fault = builtin::resolve("benchmark")
        .unwrap()
        .faults
        .iter()
        .map(|f| f.window.start_s)
        .fold(f64::INFINITY, f64::min);
    for (a, b) in faulty
        .iter()
        .zip(healthy)
        .take_while(|(a, _)| a.time_s < first_fault)
    {
        assert_eq!(a.measured, b.measured, "at {} s", a.time_s);
    }
    // Less of the rotor's torque reaches the generator: in partial load the speed, and with it
    // the power, settle lower than in the fault-free run.
    let mean_power = |run: &[Sample]| {
        mean_and_std(inside(run, start + 50.0, end).map(|s| s.signals.generator_power_w)).0
    };
    let ratio = mean_power(faulty) / mean_power(healthy);
    println!("efficiency fault: mean power {ratio:.4} × fault-free");
    assert!(ratio < 0.99, "power ratio {ratio}");
}

#[test]
fn the_stochastic_drive_train_scenario_has_its_fault_and_a_seeded_brownian_perturbation() {
    let scenario = builtin::resolve("drivetrain-stochastic").unwrap();
    let stochastic = builtin_run("drivetrain-stochastic");
    let (i, start, end) = fault("drivetrain-stochastic", "torque-actuator-loss");
    assert_window(stochastic, i, start, end);
    for s in inside(stochastic, start, end) {
        let c = &s.commands;
        assert!((c.converter_input_nm - 0.5 * c.generator_torque_ref_nm).abs() < 1e-6);
    }
    // The Brownian term `W x dw` (7-4-1) agitates the drive train well beyond what shear, tower
    // shadow and the thesis 7.4 disturbances do on their own, and its path is seeded.
    let mut short = scenario.clone();
    short.duration_s = 200.0;
    short.faults.clear();
    let mut deterministic = short.clone();
    deterministic.stochastic = None;
    let twist = |run: &[Sample]| {
        mean_and_std(
            run.iter()
                .map(|s| s.truth.rotor_speed_rad_s - s.truth.generator_speed_rad_s / 95.0),
        )
        .1
    };
    let with_noise = run(&short);
    let without = run(&deterministic);
    println!(
        "σ(ω_r − ω_g/N_g): {:.3e} rad/s with W x dw, {:.3e} without",
        twist(&with_noise),
        twist(&without)
    );
    assert!(twist(&with_noise) > 2.0 * twist(&without));
    assert_eq!(run(&short), with_noise, "the Brownian path is not seeded");
    let mut other_seed = short.clone();
    other_seed.seed += 1;
    assert_ne!(run(&other_seed), with_noise);
}
