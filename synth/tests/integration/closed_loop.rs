//! A [`LoopElement`] in the loop: a pass-through changes nothing bit for bit; an element that
//! compensates a known torque-actuator loss brings the generator power back to the fault-free
//! run; an element that corrects a faulty generator-speed sensor changes what the controller
//! does while `measured` keeps the faulty reading.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use synth::closed_loop::{ActuatorSetpoints, LoopElement, PassThrough, Tick};
use synth::controller::ControllerOutput;
use synth::record::Sample;
use synth::scenario::{Scenario, builtin, parse_scenario};
use synth::sensors::{SENSOR_COUNT, SensorId};
use synth::sim::Simulation;

/// Fault window of the hand-built scenarios [s], known a priori to the test's elements.
const START_S: f64 = 80.0;
const END_S: f64 = 180.0;

/// A 240 s scenario with a constant mean wind, turbulence, benchmark noise, the thesis-7.3
/// disturbances and the given `[[faults]]` tables.
fn scenario(wind_m_s: f64, faults: &str) -> Scenario {
    let text = format!(
        r#"
name = "closed-loop"
duration = "240 s"
seed = 7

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

{faults}
"#
    );
    parse_scenario(&text, "closed-loop test", None).unwrap_or_else(|e| panic!("{e}"))
}

fn torque_loss() -> String {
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
}

fn speed_sensor_gain() -> String {
    format!(
        r#"
[[faults]]
name = "generator-speed-sensor-gain"
kind = "sensor_gain"
target = "generator_speed_m1"
start = "{START_S} s"
end = "{END_S} s"
gain = 0.9
"#
    )
}

fn in_window(t_s: f64) -> bool {
    (START_S..END_S).contains(&t_s)
}

fn run(scenario: &Scenario) -> Vec<Sample> {
    Simulation::new(scenario).unwrap().collect()
}

fn run_with(scenario: &Scenario, element: &mut dyn LoopElement) -> Vec<Sample> {
    Simulation::new(scenario).unwrap().collect_with(element)
}

/// Bit-for-bit equality: `{:?}` prints every `f64` in its shortest round-trip form (signed
/// zeros included), and covers every field of the sample.
fn assert_same(a: &Sample, b: &Sample) {
    assert_eq!(format!("{a:?}"), format!("{b:?}"), "sample {}", a.index);
}

/// Bit-for-bit equality of everything but the fault values (for runs of scenarios that differ
/// in their faults, before the first fault).
fn assert_same_but_faults(a: &Sample, b: &Sample) {
    assert_eq!(
        format!(
            "{:?}",
            (
                a.index, a.time_s, a.truth, a.signals, a.measured, a.commands
            )
        ),
        format!(
            "{:?}",
            (
                b.index, b.time_s, b.truth, b.signals, b.measured, b.commands
            )
        ),
        "sample {}",
        a.index
    );
}

/// RMS of `f(a) − f(b)` over the samples of the fault window.
fn rms_in_window(a: &[Sample], b: &[Sample], f: impl Fn(&Sample) -> f64) -> f64 {
    assert_eq!(a.len(), b.len());
    let (sum, n) = a.iter().zip(b).filter(|(s, _)| in_window(s.time_s)).fold(
        (0.0, 0usize),
        |(sum, n), (x, y)| {
            let d = f(x) - f(y);
            (sum + d * d, n + 1)
        },
    );
    assert!(n > 0);
    (sum / n as f64).sqrt()
}

/// A pass-through written out: copies the readings and the controller's output itself instead
/// of relying on the defaults, and checks what it is given.
#[derive(Default)]
struct ExplicitCopy {
    next_index: u64,
    sensor_calls: u64,
    compensate_calls: u64,
    last_measured: [f64; SENSOR_COUNT],
}

impl LoopElement for ExplicitCopy {
    fn correct_sensors(
        &mut self,
        tick: Tick,
        measured: &[f64; SENSOR_COUNT],
        corrected: &mut [f64; SENSOR_COUNT],
    ) {
        assert_eq!(tick.index, self.next_index, "ticks in order, one each");
        assert_eq!(tick.sample_time_s, 0.01);
        assert_eq!(tick.time_s, tick.index as f64 * tick.sample_time_s);
        *corrected = *measured;
        self.last_measured = *measured;
        self.sensor_calls += 1;
    }

    fn compensate(
        &mut self,
        tick: Tick,
        controller: &ControllerOutput,
        measured: &[f64; SENSOR_COUNT],
        setpoints: &mut ActuatorSetpoints,
    ) {
        assert_eq!(
            tick.index, self.next_index,
            "compensate after correct_sensors"
        );
        assert_eq!(
            measured, &self.last_measured,
            "the same readings in both calls"
        );
        *setpoints = ActuatorSetpoints {
            generator_torque_nm: controller.generator_torque_ref_nm,
            pitch_deg: [controller.pitch_ref_deg; 3],
        };
        self.compensate_calls += 1;
        self.next_index += 1;
    }
}

#[test]
fn closed_loop_pass_through_is_bit_for_bit_the_plain_run() {
    let thesis = builtin::builtin("thesis").unwrap().unwrap();
    assert!(thesis.noise.enabled);
    // The first 300 s as they are (no fault yet), and with both faults moved into them so that
    // the faulty paths run too.
    let mut short = thesis.clone();
    short.duration_s = 300.0;
    let mut faulty = short.clone();
    faulty.faults[0].window.start_s = 100.0;
    faulty.faults[0].window.end_s = 200.0;
    faulty.faults[1].window.start_s = 150.0;
    faulty.faults[1].window.end_s = 250.0;

    for scenario in [short, faulty] {
        let mut plain = Simulation::new(&scenario).unwrap();
        let mut pass = Simulation::new(&scenario).unwrap();
        let mut copy = Simulation::new(&scenario).unwrap();
        let mut element = ExplicitCopy::default();
        let mut count = 0u64;
        let mut faults_seen = [false; 2];
        while let Some(a) = plain.next_sample() {
            let b = pass.next_sample_with(&mut PassThrough).unwrap();
            assert_same(a, b);
            let c = copy.next_sample_with(&mut element).unwrap();
            assert_same(a, c);
            // Without an element the controller reads the measured values and its references
            // are the setpoints.
            let m = &a.commands;
            assert_eq!(
                m.input_generator_speed_rad_s.to_bits(),
                a.measured[SensorId::GeneratorSpeed1.index()].to_bits()
            );
            assert_eq!(
                m.input_generator_power_w.to_bits(),
                a.measured[SensorId::GeneratorPower.index()].to_bits()
            );
            assert_eq!(
                m.generator_torque_setpoint_nm.to_bits(),
                m.generator_torque_ref_nm.to_bits()
            );
            for x in m.pitch_setpoint_deg {
                assert_eq!(x.to_bits(), m.pitch_ref_deg.to_bits());
            }
            for (seen, f) in faults_seen.iter_mut().zip(&a.faults) {
                *seen |= f.active;
            }
            count += 1;
        }
        assert!(pass.next_sample_with(&mut PassThrough).is_none());
        assert!(copy.next_sample_with(&mut element).is_none());
        assert_eq!(count, 30_000);
        assert_eq!(element.sensor_calls, count);
        assert_eq!(element.compensate_calls, count);
        let moved = scenario.faults[0].window.start_s < scenario.duration_s;
        assert_eq!(faults_seen, [moved; 2]);
    }
}

/// Doubles the torque setpoint inside the window: with a converter known to lose half its
/// effectiveness there, a stand-in for a perfect estimator and compensator.
struct TorqueCompensation {
    factor: f64,
}

impl LoopElement for TorqueCompensation {
    fn compensate(
        &mut self,
        tick: Tick,
        _controller: &ControllerOutput,
        _measured: &[f64; SENSOR_COUNT],
        setpoints: &mut ActuatorSetpoints,
    ) {
        if in_window(tick.time_s) {
            setpoints.generator_torque_nm *= self.factor;
        }
    }
}

fn power(s: &Sample) -> f64 {
    s.signals.generator_power_w
}

/// Generator power of the compensated, the fault-free and the uncompensated run at one mean wind;
/// returns the RMS deviations from the fault-free run over the window, compensated and not.
fn torque_compensation_at(wind_m_s: f64) -> (f64, f64) {
    let healthy = run(&scenario(wind_m_s, ""));
    let faulty_scenario = scenario(wind_m_s, &torque_loss());
    let uncompensated = run(&faulty_scenario);
    let compensated = run_with(&faulty_scenario, &mut TorqueCompensation { factor: 2.0 });

    let with = rms_in_window(&compensated, &healthy, power);
    let without = rms_in_window(&uncompensated, &healthy, power);
    let window: Vec<f64> = healthy
        .iter()
        .filter(|s| in_window(s.time_s))
        .map(power)
        .collect();
    let mean_power = window.iter().sum::<f64>() / window.len() as f64;
    println!(
        "torque loss at {wind_m_s} m/s: mean fault-free power {:.3} MW; RMS power deviation \
         without compensation {:.1} kW, with {:.3} kW",
        mean_power / 1e6,
        without / 1e3,
        with / 1e3
    );

    // The fault hurts: at least 10 % of the mean power.
    assert!(
        without > 0.1 * mean_power,
        "{without} W against {mean_power} W"
    );
    // The compensation removes more than 90 % of the deviation.
    assert!(with < 0.1 * without, "{with} W against {without} W");

    for ((c, u), h) in compensated.iter().zip(&uncompensated).zip(&healthy) {
        let cmd = &c.commands;
        if in_window(c.time_s) {
            // The element's setpoint is recorded beside the controller's reference, and the
            // fault acts on the setpoint.
            assert_eq!(
                cmd.generator_torque_setpoint_nm,
                2.0 * cmd.generator_torque_ref_nm
            );
            assert!(
                (cmd.converter_input_nm - 0.5 * cmd.generator_torque_setpoint_nm).abs()
                    <= 1e-9 * cmd.generator_torque_setpoint_nm.abs()
            );
            assert!(c.faults[0].active);
        } else {
            assert_eq!(
                cmd.generator_torque_setpoint_nm,
                cmd.generator_torque_ref_nm
            );
        }
        if c.time_s < START_S {
            assert_same(c, u);
            assert_same_but_faults(c, h);
        }
    }
    (with, without)
}

#[test]
fn closed_loop_torque_compensation_restores_power_in_full_load() {
    torque_compensation_at(16.0);
}

#[test]
fn closed_loop_torque_compensation_restores_power_in_partial_load() {
    torque_compensation_at(9.0);
}

/// Inside the window, reads the twin `twin` instead of the faulty sensor `faulty` (a stand-in
/// for an estimator that isolated the fault): bus data only.
struct TwinInWindow {
    faulty: SensorId,
    twin: SensorId,
}

impl LoopElement for TwinInWindow {
    fn correct_sensors(
        &mut self,
        tick: Tick,
        measured: &[f64; SENSOR_COUNT],
        corrected: &mut [f64; SENSOR_COUNT],
    ) {
        if in_window(tick.time_s) {
            corrected[self.faulty.index()] = measured[self.twin.index()];
        }
    }
}

#[test]
fn closed_loop_sensor_correction_changes_what_the_controller_does() {
    let healthy = run(&scenario(16.0, ""));
    let faulty_scenario = scenario(16.0, &speed_sensor_gain());
    let uncorrected = run(&faulty_scenario);
    let corrected = run_with(
        &faulty_scenario,
        &mut TwinInWindow {
            faulty: SensorId::GeneratorSpeed1,
            twin: SensorId::GeneratorSpeed2,
        },
    );

    let m1 = SensorId::GeneratorSpeed1.index();
    let m2 = SensorId::GeneratorSpeed2.index();
    let pitch_ref = |s: &Sample| s.commands.pitch_ref_deg;
    let speed = |s: &Sample| s.truth.generator_speed_rad_s;

    // The controller acts on the corrected value: its pitch reference changes by a lot...
    let pitch_change = rms_in_window(&corrected, &uncorrected, pitch_ref);
    // ...and the turbine runs at its rated speed again instead of about 1/0.9 of it.
    let overspeed_without = rms_in_window(&uncorrected, &healthy, speed);
    let overspeed_with = rms_in_window(&corrected, &healthy, speed);
    let pitch_error_without = rms_in_window(&uncorrected, &healthy, pitch_ref);
    let pitch_error_with = rms_in_window(&corrected, &healthy, pitch_ref);
    println!(
        "speed-sensor gain 0.9 at 16 m/s: RMS pitch-reference change {pitch_change:.3} deg; \
         RMS generator-speed deviation from fault-free without correction \
         {overspeed_without:.3} rad/s, with {overspeed_with:.3} rad/s; RMS pitch-reference \
         deviation without {pitch_error_without:.3} deg, with {pitch_error_with:.3} deg"
    );
    assert!(pitch_change > 0.5, "{pitch_change} deg");
    assert!(overspeed_without > 5.0, "{overspeed_without} rad/s");
    assert!(
        overspeed_with < 0.2 * overspeed_without,
        "{overspeed_with} against {overspeed_without} rad/s"
    );

    let mut ratio_sum = 0.0;
    let mut n = 0u32;
    for ((c, u), h) in corrected.iter().zip(&uncorrected).zip(&healthy) {
        // Without the element the controller reads the faulty sensor itself.
        assert_eq!(
            u.commands.input_generator_speed_rad_s.to_bits(),
            u.measured[m1].to_bits()
        );
        if in_window(c.time_s) {
            // `measured` keeps the faulty reading; the controller's input is the correction.
            assert_eq!(
                c.commands.input_generator_speed_rad_s.to_bits(),
                c.measured[m2].to_bits()
            );
            assert_ne!(c.commands.input_generator_speed_rad_s, c.measured[m1]);
            ratio_sum += c.measured[m1] / c.truth.generator_speed_rad_s;
            n += 1;
        } else {
            assert_eq!(
                c.commands.input_generator_speed_rad_s.to_bits(),
                c.measured[m1].to_bits()
            );
        }
        if c.time_s < START_S {
            assert_same(c, u);
            assert_same_but_faults(c, h);
        }
    }
    let mean_ratio = ratio_sum / f64::from(n);
    assert!(
        (mean_ratio - 0.9).abs() < 0.005,
        "sensor 1 reads {mean_ratio} × the true speed in the corrected run"
    );
}

/// A stuck pitch sensor (blade 1, sensor 1 at 5° in the window).
fn stuck_pitch_sensor() -> String {
    format!(
        r#"
[[faults]]
name = "pitch-sensor-stuck"
kind = "sensor_fixed"
target = "pitch1_m1"
start = "{START_S} s"
end = "{END_S} s"
value = "5 deg"
"#
    )
}

#[test]
fn closed_loop_the_pitch_loops_close_on_the_corrected_readings() {
    let healthy = run(&scenario(16.0, ""));
    let faulty_scenario = scenario(16.0, &stuck_pitch_sensor());
    let uncorrected = run(&faulty_scenario);
    let corrected = run_with(
        &faulty_scenario,
        &mut TwinInWindow {
            faulty: SensorId::Pitch1Sensor1,
            twin: SensorId::Pitch1Sensor2,
        },
    );
    let blade1 = |s: &Sample| s.truth.pitch_deg[0];
    let without = rms_in_window(&uncorrected, &healthy, blade1);
    let with = rms_in_window(&corrected, &healthy, blade1);
    println!(
        "blade-1 pitch sensor 1 stuck at 5° at 16 m/s: RMS deviation of the real blade-1 pitch \
         from the fault-free run {without:.3}° without, {with:.3}° with the twin in the loop"
    );
    // The stuck sensor drags the real blade by half its error; with the twin the blade follows
    // its setpoint up to one sensor's noise through the actuator.
    assert!(without > 1.0, "{without}°");
    assert!(with < 0.1 * without, "{with}° against {without}°");
}
