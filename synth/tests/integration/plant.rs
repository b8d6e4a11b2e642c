//! Behaviour of the simulated turbine and its baseline controller (issue: the plant, the
//! controller, convergence of the integration step, determinism).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use synth::record::{Region, Sample};
use synth::scenario::{Scenario, parse_scenario};
use synth::sensors::SensorId;
use synth::sim::Simulation;
use turbine::TurbineParams;

fn scenario(text: &str) -> Scenario {
    parse_scenario(text, "test scenario", None).unwrap_or_else(|e| panic!("{e}"))
}

fn run(scenario: &Scenario) -> Vec<Sample> {
    Simulation::new(scenario).unwrap().collect()
}

fn constant_wind(speed_m_s: f64, duration_s: f64) -> Scenario {
    scenario(&format!(
        r#"
name = "constant-{speed_m_s}"
duration = {duration_s}
[wind]
kind = "constant"
speed = {speed_m_s}
[noise]
enabled = false
"#
    ))
}

#[test]
fn above_rated_wind_holds_rated_power_and_speed() {
    for speed in [14.0, 18.0, 24.0] {
        let samples = run(&constant_wind(speed, 300.0));
        let settled: Vec<_> = samples.iter().filter(|s| s.time_s >= 100.0).collect();
        let (mut worst_power, mut worst_speed) = (0.0f64, 0.0f64);
        for s in &settled {
            assert_eq!(
                s.commands.region,
                Region::FullLoad,
                "{speed} m/s at {} s",
                s.time_s
            );
            worst_power = worst_power.max((s.signals.generator_power_w / 4.8e6 - 1.0).abs());
            worst_speed = worst_speed.max((s.truth.generator_speed_rad_s / 162.0 - 1.0).abs());
        }
        println!(
            "{speed} m/s: power within ±{:.3} %, generator speed within ±{:.3} % (100–300 s)",
            100.0 * worst_power,
            100.0 * worst_speed
        );
        assert!(
            worst_power < 0.02,
            "{speed} m/s: power off by {:.2} %",
            100.0 * worst_power
        );
        assert!(
            worst_speed < 0.02,
            "{speed} m/s: speed off by {:.2} %",
            100.0 * worst_speed
        );
    }
}

#[test]
fn partial_load_tracks_the_k_opt_law() {
    let k_opt = TurbineParams::BENCHMARK.k_opt();
    let text = r#"
name = "partial-turbulent"
duration = 600
[wind]
kind = "constant"
speed = 7.5
[wind.turbulence]
intensity = 0.12
length_scale = 600
[noise]
enabled = false
"#;
    let samples = run(&scenario(text));
    let mut squared = 0.0;
    let mut count = 0.0;
    for s in samples.iter().filter(|s| s.time_s >= 50.0) {
        assert_eq!(s.commands.region, Region::PartialLoad, "at {} s", s.time_s);
        let law = k_opt * s.truth.generator_speed_rad_s.powi(2);
        squared += (s.truth.generator_torque_nm / law - 1.0).powi(2);
        count += 1.0;
        assert_eq!(s.commands.pitch_ref_deg, 0.0);
    }
    let rms = (squared / count).sqrt();
    println!("partial load: generator torque vs K_opt ω_g², RMS relative deviation {rms:.5}");
    assert!(rms < 0.01, "RMS deviation from the K_opt law {rms}");
    // In steady wind the rotor settles near the optimal tip-speed ratio.
    let steady = run(&constant_wind(7.0, 300.0));
    let last = steady.last().unwrap();
    println!(
        "partial load at 7 m/s: λ = {:.2}",
        last.signals.tip_speed_ratio
    );
    assert!((6.5..=9.5).contains(&last.signals.tip_speed_ratio));
}

#[test]
fn halving_the_plant_step_changes_outputs_by_less_than_the_sensor_noise() {
    let base = r#"
duration = 400
plant_step = STEP
[wind]
kind = "profile"
points = [[0, 9], [200, 16], [400, 11]]
[wind.turbulence]
intensity = 0.12
length_scale = 600
[wind.gusts]
count = 3
amplitude = [2, 5]
duration = [6, 14]
[noise]
enabled = false
"#;
    let coarse = run(&scenario(&base.replace("STEP", "0.001")));
    let fine = run(&scenario(&base.replace("STEP", "0.0005")));
    assert_eq!(coarse.len(), fine.len());
    let signals = [
        (SensorId::RotorSpeed1, "rotor speed"),
        (SensorId::GeneratorSpeed1, "generator speed"),
        (SensorId::GeneratorTorque, "generator torque"),
        (SensorId::GeneratorPower, "generator power"),
        (SensorId::Pitch1Sensor1, "pitch"),
    ];
    for (sensor, label) in signals {
        let worst = coarse
            .iter()
            .zip(&fine)
            .map(|(a, b)| (a.measured[sensor.index()] - b.measured[sensor.index()]).abs())
            .fold(0.0, f64::max);
        println!(
            "{label}: max |Δ| {worst:.3e} between 1 ms and 0.5 ms steps; sensor noise σ {:.3e}",
            sensor.noise_std()
        );
        assert!(
            worst < sensor.noise_std(),
            "{label}: {worst} ≥ σ {}",
            sensor.noise_std()
        );
    }
    assert!(coarse.iter().any(|s| s.commands.region == Region::FullLoad));
    assert!(
        coarse
            .iter()
            .any(|s| s.commands.region == Region::PartialLoad)
    );
}

#[test]
fn the_same_seed_gives_identical_runs_and_other_seeds_differ() {
    let text = |seed: u64| {
        format!(
            r#"
duration = 60
seed = {seed}
[wind]
kind = "constant"
speed = 11
[wind.turbulence]
intensity = 0.12
length_scale = 600
[wind.gusts]
count = 2
amplitude = [2, 5]
duration = [6, 14]
[disturbances]
preset = "thesis-7.3"
[stochastic]
diffusion = [0.001, 0.001, 0.001]
"#
        )
    };
    let a = run(&scenario(&text(5)));
    let b = run(&scenario(&text(5)));
    let c = run(&scenario(&text(6)));
    assert_eq!(a, b, "same seed, different samples");
    let differing = a
        .iter()
        .zip(&c)
        .filter(|(x, y)| x.measured != y.measured)
        .count();
    assert!(
        differing > a.len() * 9 / 10,
        "only {differing} of {} samples differ",
        a.len()
    );
    assert!(
        a.iter()
            .zip(&c)
            .any(|(x, y)| x.signals.hub_wind_m_s != y.signals.hub_wind_m_s),
        "the wind does not depend on the seed"
    );
}

#[test]
fn sensor_noise_has_the_benchmark_levels_and_can_be_switched_off() {
    let text = |noise: bool| {
        format!(
            "duration = 200\n[wind]\nkind = \"constant\"\nspeed = 8\n[noise]\nenabled = {noise}\n"
        )
    };
    let noisy = run(&scenario(&text(true)));
    for sensor in SensorId::ALL {
        let i = sensor.index();
        let bias = if sensor == SensorId::WindSpeed {
            1.5
        } else {
            0.0
        };
        let errors: Vec<f64> = noisy
            .iter()
            .map(|s| s.measured[i] - s.signals.sensors[i] - bias)
            .collect();
        let n = errors.len() as f64;
        let mean = errors.iter().sum::<f64>() / n;
        let std = (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n).sqrt();
        let sigma = sensor.noise_std();
        assert!(
            (std / sigma - 1.0).abs() < 0.03,
            "{}: σ {std} vs {sigma}",
            sensor.name()
        );
        assert!(
            mean.abs() < 0.05 * sigma,
            "{}: mean error {mean}",
            sensor.name()
        );
    }
    let quiet = run(&scenario(&text(false)));
    for s in &quiet {
        for sensor in SensorId::ALL {
            let i = sensor.index();
            let bias = if sensor == SensorId::WindSpeed {
                1.5
            } else {
                0.0
            };
            assert_eq!(
                s.measured[i],
                s.signals.sensors[i] + bias,
                "{}",
                sensor.name()
            );
        }
    }
}

#[test]
fn the_drive_train_torsion_mode_is_near_28_rad_per_s() {
    // Linearised drive train of (7-1-4): ω² ≈ K_dt (1/J_r + η_dt/(N_g² J_g)).
    let p = TurbineParams::BENCHMARK;
    let omega = (p.drive_train_stiffness_nm_per_rad
        * (1.0 / p.rotor_inertia_kg_m2
            + p.drive_train_efficiency / (p.gear_ratio.powi(2) * p.generator_inertia_kg_m2)))
        .sqrt();
    assert!((omega - 28.0).abs() < 1.0, "torsion mode {omega} rad/s");
    // RK4 is stable for |λ h| < 2.78 on the imaginary axis: a 1 ms step is 100× inside.
    assert!(omega * 0.001 < 0.03);
}
