//! The estimation engine in the loop of the simulated turbine (thesis section 7.3, figures
//! 7.3.9–7.3.12): the plant receives the engine's compensated torque command, the controller
//! the corrected measurements. Three runs per case, same seed: fault-free, faulty without
//! compensation, faulty with the engine compensating; the deviation from the fault-free run
//! inside the fault window must shrink by at least 80 %.
//!
//! The engine only sees what the bus would carry (measured sensors and the controller's
//! commands): [`synth::closed_loop::LoopElement`] gives it nothing else.
//!
//! The data of the figures (generator power and rotor speed of the three runs, per sample) is
//! written as CSV to `closed-loop-<wind>ms.csv` under cargo's test scratch folder
//! (`target/tmp/`); run with `--nocapture` to see the path.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::Model;
use estimation::gains_file::GainsFile;
use estimation::runtime::alarm::AlarmConfig;
use estimation::runtime::engine::{AppliedCommand, Engine, EngineConfig, TickInputs};
use fdid::plant::PlantInterface;
use synth::closed_loop::{ActuatorSetpoints, LoopElement, Tick};
use synth::controller::ControllerOutput;
use synth::record::Sample;
use synth::scenario::{Scenario, parse_scenario};
use synth::sensors::{SENSOR_COUNT, SensorId};
use synth::sim::Simulation;

const START_S: f64 = 100.0;
const END_S: f64 = 400.0;
/// Time the engine is given after the onset before the deviation is measured [s] (the
/// observer's slowest mode is 0.9 s; the compensation ramps at 10 kN·m/s).
const SETTLE_S: f64 = 10.0;

fn root() -> String {
    format!("{}/..", env!("CARGO_MANIFEST_DIR"))
}

fn engine() -> Engine {
    let model = Model::load(format!("{}/examples/turbine-ts-model.toml", root())).unwrap();
    let path = format!("{}/examples/turbine-gains.toml", root());
    let text = std::fs::read_to_string(&path).unwrap();
    let gains = GainsFile::load_for(&text, &path, &model).unwrap();
    // The shipped plant interface's limits: torque correction up to 40 kN·m (a 50 % loss at
    // rated torque, about 30 kN·m, needs a full rated torque of correction), rotor speed up to
    // 1 rad/s.
    let compensation = PlantInterface::benchmark(&model).unwrap().compensation();
    let config = EngineConfig {
        compensation,
        // Thresholds do not matter for the compensation; these are the analysis defaults'
        // order of magnitude (fault-free σ of f̂ about 50 N·m and 0.09 rad/s).
        alarms: vec![
            AlarmConfig::from_noise(50.0, 100.0).unwrap(),
            AlarmConfig::from_noise(0.09, 100.0).unwrap(),
        ],
        residual_bound: Vec::new(),
        applied: AppliedCommand::Compensated,
        fault_filter_s: Some(1.0),
        alarm_startup_samples: 500,
    };
    Engine::new(&model, &gains, config).unwrap()
}

/// The engine as the loop element: `u = [τ_g,r β_r]`, `y = [ω_r ω_g β τ_g]` (β the mean of the
/// six pitch sensors), premises `[ω_r β λ]` with the anemometer, as `fdid analyze` maps them.
struct EngineInLoop {
    engine: Engine,
    compensating_samples: usize,
    /// Every this many samples, the controller's command frame is lost: the sample is stale
    /// and the engine gets the previous sample's command, as the daemon's tick assembly holds
    /// a missing message's last values.
    drop_every: Option<u64>,
    last_command: [f64; 2],
    stale_samples: usize,
    riding_through_samples: usize,
}

impl EngineInLoop {
    fn new(drop_every: Option<u64>) -> Self {
        Self {
            engine: engine(),
            compensating_samples: 0,
            drop_every,
            last_command: [0.0; 2],
            stale_samples: 0,
            riding_through_samples: 0,
        }
    }
}

impl LoopElement for EngineInLoop {
    fn compensate(
        &mut self,
        tick: Tick,
        controller: &ControllerOutput,
        measured: &[f64; SENSOR_COUNT],
        setpoints: &mut ActuatorSetpoints,
    ) {
        let m = |s: SensorId| measured[s.index()];
        let beta = [
            SensorId::Pitch1Sensor1,
            SensorId::Pitch1Sensor2,
            SensorId::Pitch2Sensor1,
            SensorId::Pitch2Sensor2,
            SensorId::Pitch3Sensor1,
            SensorId::Pitch3Sensor2,
        ]
        .iter()
        .map(|&s| m(s))
        .sum::<f64>()
            / 6.0;
        let omega_r = m(SensorId::RotorSpeed1);
        let lambda = 57.5 * omega_r / m(SensorId::WindSpeed);
        let fresh = [controller.generator_torque_ref_nm, controller.pitch_ref_deg];
        let dropped = self
            .drop_every
            .is_some_and(|n| tick.index > 0 && tick.index % n == 0);
        let (u, inputs) = if dropped {
            self.stale_samples += 1;
            (self.last_command, TickInputs::Stale)
        } else {
            (fresh, TickInputs::Fresh)
        };
        self.last_command = u;
        let y = [
            omega_r,
            m(SensorId::GeneratorSpeed1),
            beta,
            m(SensorId::GeneratorTorque),
        ];
        let step = self
            .engine
            .step(&u, &y, &[omega_r, beta, lambda], inputs, tick.sample_time_s);
        if step.compensating {
            self.compensating_samples += 1;
        }
        if step.riding_through {
            self.riding_through_samples += 1;
        }
        setpoints.generator_torque_nm = step.u_c[0];
    }
}

fn scenario(wind_m_s: f64, faults: bool) -> Scenario {
    let fault = if faults {
        format!(
            r#"
[[faults]]
name = "torque-actuator-loss"
kind = "actuator_loss"
target = "generator_torque"
start = "{START_S} s"
end = "{END_S} s"
loss = "50 %"
"#
        )
    } else {
        String::new()
    };
    let text = format!(
        r#"
name = "closed-loop-engine"
duration = "500 s"
seed = 11

[wind]
kind = "constant"
speed = "{wind_m_s} m/s"

[wind.turbulence]
intensity = "12 %"
length_scale = "600 m"

[noise]
enabled = true

[disturbances]
preset = "thesis-7.3"
{fault}
"#
    );
    parse_scenario(&text, "closed-loop engine test", None).unwrap_or_else(|e| panic!("{e}"))
}

fn rms_deviation(a: &[Sample], b: &[Sample], f: impl Fn(&Sample) -> f64) -> f64 {
    let (sum, n) = a
        .iter()
        .zip(b)
        .filter(|(s, _)| (START_S + SETTLE_S..END_S).contains(&s.time_s))
        .fold((0.0, 0_usize), |(sum, n), (x, y)| {
            let d = f(x) - f(y);
            (sum + d * d, n + 1)
        });
    (sum / n as f64).sqrt()
}

/// Writes the three runs' generator power and rotor speed (true values) side by side.
fn write_figure_data(wind_m_s: f64, runs: [&[Sample]; 3]) -> std::path::PathBuf {
    use std::fmt::Write as _;
    let mut text = String::from(
        "time_s,power_fault_free_w,power_faulty_w,power_compensated_w,\
         rotor_speed_fault_free_rad_s,rotor_speed_faulty_rad_s,rotor_speed_compensated_rad_s\n",
    );
    let [healthy, faulty, compensated] = runs;
    for ((h, f), c) in healthy.iter().zip(faulty).zip(compensated) {
        let _ = writeln!(
            text,
            "{},{},{},{},{},{},{}",
            h.time_s,
            h.signals.generator_power_w,
            f.signals.generator_power_w,
            c.signals.generator_power_w,
            h.truth.rotor_speed_rad_s,
            f.truth.rotor_speed_rad_s,
            c.truth.rotor_speed_rad_s
        );
    }
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("closed-loop-{wind_m_s}ms.csv"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Runs the three cases at `wind_m_s`; returns (without, with) compensation deviations of
/// `f` and the samples the engine compensated, and writes the figure data.
fn three_runs(wind_m_s: f64, f: impl Fn(&Sample) -> f64 + Copy) -> (f64, f64, usize) {
    let healthy = Simulation::new(&scenario(wind_m_s, false))
        .unwrap()
        .collect();
    let faulty = Simulation::new(&scenario(wind_m_s, true))
        .unwrap()
        .collect();
    let mut element = EngineInLoop::new(None);
    let compensated = Simulation::new(&scenario(wind_m_s, true))
        .unwrap()
        .collect_with(&mut element);
    let path = write_figure_data(wind_m_s, [&healthy, &faulty, &compensated]);
    eprintln!("figure data: {}", path.display());
    (
        rms_deviation(&faulty, &healthy, f),
        rms_deviation(&compensated, &healthy, f),
        element.compensating_samples,
    )
}

#[test]
fn full_load_torque_loss_power_follows_the_fault_free_run() {
    let power = |s: &Sample| s.signals.generator_power_w;
    let (without, with, compensating) = three_runs(16.0, power);
    let reduction = 1.0 - with / without;
    eprintln!(
        "16 m/s, 50 % torque loss: generator power RMS deviation {:.1} kW without, {:.1} kW \
         with compensation ({:.1} % smaller); compensating {compensating} of 50000 samples",
        without / 1e3,
        with / 1e3,
        100.0 * reduction
    );
    assert!(without > 100e3, "the fault must matter: {without} W");
    assert!(reduction >= 0.8, "reduction {reduction}");
    // The engine compensated all along, except its start-up hold-off.
    assert!(compensating > 49_000, "{compensating}");
}

#[test]
fn partial_load_torque_loss_rotor_speed_follows_the_fault_free_run() {
    let speed = |s: &Sample| s.truth.rotor_speed_rad_s;
    let (without, with, _) = three_runs(9.0, speed);
    let reduction = 1.0 - with / without;
    eprintln!(
        "9 m/s, 50 % torque loss: rotor speed RMS deviation {without:.4} rad/s without, \
         {with:.4} rad/s with compensation ({:.1} % smaller)",
        100.0 * reduction
    );
    assert!(without > 0.05, "the fault must matter: {without} rad/s");
    assert!(reduction >= 0.8, "reduction {reduction}");
}

#[test]
fn one_lost_command_frame_in_fifty_keeps_the_reduction() {
    let power = |s: &Sample| s.signals.generator_power_w;
    let healthy = Simulation::new(&scenario(16.0, false)).unwrap().collect();
    let faulty = Simulation::new(&scenario(16.0, true)).unwrap().collect();
    let run = |drop_every| {
        let mut element = EngineInLoop::new(drop_every);
        let samples = Simulation::new(&scenario(16.0, true))
            .unwrap()
            .collect_with(&mut element);
        (rms_deviation(&samples, &healthy, power), element)
    };
    let without = rms_deviation(&faulty, &healthy, power);
    let (clean, _) = run(None);
    let (dropping, element) = run(Some(50));
    let reduction = |with: f64| 1.0 - with / without;
    let kept = reduction(dropping) / reduction(clean);
    eprintln!(
        "16 m/s, 50 % torque loss, one command frame in 50 lost: reduction {:.2} % against \
         {:.2} % without losses ({:.1} % of it kept); {} stale samples, {} ridden through",
        100.0 * reduction(dropping),
        100.0 * reduction(clean),
        100.0 * kept,
        element.stale_samples,
        element.riding_through_samples
    );
    assert!(element.stale_samples >= 990, "{}", element.stale_samples);
    // Every stale sample after the start-up hold-off is ridden through.
    assert!(
        element.riding_through_samples + 25 >= element.stale_samples,
        "{} of {}",
        element.riding_through_samples,
        element.stale_samples
    );
    assert!(kept >= 0.95, "kept {kept}");
}
