//! Scenario files: the built-in scenarios, unit strings, and one test per class of error (each
//! error must name the file, the line and the field).

// Helpers outside `#[test]` functions may unwrap and panic too.
#![cfg(test)]

use std::f64::consts::PI;
use std::path::PathBuf;

use synth::scenario::builtin::{BUILTIN_NAMES, builtin, builtin_text, resolve};
use synth::scenario::{
    ActuatorFault, ActuatorId, AeroSpec, Disturbances, FaultKind, FaultSpec, FaultWindow, MeanWind,
    Scenario, ScenarioError, ScenarioErrorKind, SensorFault, load_scenario, parse_scenario,
};
use synth::sensors::SensorId;
use tempfile::TempDir;

/// Writes `text` as `name` into a fresh temporary folder.
fn write(name: &str, text: &str) -> (TempDir, PathBuf) {
    let dir = TempDir::new().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

/// Loads `text` from a file called `name` and returns the error.
fn load_error(name: &str, text: &str) -> ScenarioError {
    let (_dir, path) = write(name, text);
    match load_scenario(&path) {
        Ok(s) => panic!("{name} should not parse, got {s:?}"),
        Err(e) => e,
    }
}

/// Asserts that `err` names the file `name`, the line `line`, and contains every fragment.
fn assert_points_at(err: &ScenarioError, name: &str, line: usize, fragments: &[&str]) {
    let shown = err.to_string();
    assert!(
        shown.contains(name),
        "file name `{name}` missing from:\n{shown}"
    );
    assert_eq!(err.line(), line, "wrong line in:\n{shown}");
    assert!(
        shown.contains(&format!(":{line}:")),
        "line {line} missing from:\n{shown}"
    );
    assert!(err.column() >= 1, "{shown}");
    for fragment in fragments {
        assert!(
            shown.contains(fragment),
            "`{fragment}` missing from:\n{shown}"
        );
    }
}

fn builtin_scenario(name: &str) -> Scenario {
    match builtin(name) {
        Some(Ok(s)) => s,
        Some(Err(e)) => panic!("built-in `{name}` does not parse:\n{e}"),
        None => panic!("no built-in `{name}`"),
    }
}

fn window(start_s: f64, end_s: f64, ramp_s: f64) -> FaultWindow {
    FaultWindow {
        start_s,
        end_s,
        ramp_s,
    }
}

fn fault(name: &str, window: FaultWindow, kind: FaultKind) -> FaultSpec {
    FaultSpec {
        name: name.to_owned(),
        window,
        kind,
    }
}

fn sensor(sensor: SensorId, mode: SensorFault) -> FaultKind {
    FaultKind::Sensor { sensor, mode }
}

fn assert_common(s: &Scenario) {
    assert_eq!(s.duration_s, 4400.0);
    assert_eq!(s.seed, 1);
    assert_eq!(s.sample_time_s, 0.01);
    assert_eq!(s.plant_step_s, 0.001);
    let expected: Vec<(f64, f64)> = [
        (0, 5),
        (400, 7),
        (1300, 9),
        (1600, 16),
        (2400, 18),
        (2700, 20),
        (3000, 17),
        (3500, 15),
        (3700, 11),
        (4100, 7),
        (4400, 5),
    ]
    .iter()
    .map(|&(t, v)| (f64::from(t), f64::from(v)))
    .collect();
    assert_eq!(s.wind.mean, MeanWind::Profile { points: expected });
    let turbulence = s.wind.turbulence.unwrap();
    assert_eq!(turbulence.intensity, 0.12);
    assert_eq!(turbulence.length_scale_m, 600.0);
    let gusts = s.wind.gusts.unwrap();
    assert_eq!(gusts.count, 8);
    assert_eq!(gusts.amplitude_m_s, (2.0, 5.0));
    assert_eq!(gusts.duration_s, (6.0, 14.0));
    assert_eq!(s.wind.shear_exponent, 0.1);
    assert!(s.wind.tower_shadow);
    assert!(s.noise.enabled);
    assert_eq!(s.noise.anemometer_bias_m_s, 1.5);
    assert_eq!(s.aero, AeroSpec::Analytic);
}

#[test]
fn every_builtin_parses_with_the_common_wind() {
    for name in BUILTIN_NAMES {
        let s = builtin_scenario(name);
        assert_eq!(s.name, name);
        assert!(!s.description.is_empty(), "{name}");
        assert_eq!(Some(s.source_text.as_str()), builtin_text(name));
        assert_common(&s);
    }
}

#[test]
fn thesis_builtin() {
    let s = builtin_scenario("thesis");
    assert_eq!(s.disturbances, Disturbances::Thesis73);
    assert_eq!(s.stochastic, None);
    assert_eq!(
        s.faults,
        [
            fault(
                "torque-actuator-loss",
                window(1000.0, 2000.0, 0.0),
                FaultKind::Actuator {
                    actuator: ActuatorId::GeneratorTorque,
                    mode: ActuatorFault::LossOfEffectiveness { loss: 0.5 },
                },
            ),
            fault(
                "rotor-speed-sensor-gain",
                window(2500.0, 3500.0, 0.0),
                sensor(SensorId::RotorSpeed1, SensorFault::Gain(0.5)),
            ),
        ]
    );
}

#[test]
fn benchmark_builtin() {
    let s = builtin_scenario("benchmark");
    assert_eq!(s.disturbances, Disturbances::None);
    assert_eq!(s.stochastic, None);
    let pitch =
        |blade: usize, natural_frequency_rad_s: f64, damping_ratio: f64| FaultKind::PitchDynamics {
            blade,
            natural_frequency_rad_s,
            damping_ratio,
        };
    let expected = [
        fault(
            "f1-pitch1-m1-fixed",
            window(2000.0, 2100.0, 0.0),
            sensor(SensorId::Pitch1Sensor1, SensorFault::FixedValue(5.0)),
        ),
        fault(
            "f2-pitch2-m2-gain",
            window(2300.0, 2400.0, 0.0),
            sensor(SensorId::Pitch2Sensor2, SensorFault::Gain(1.2)),
        ),
        fault(
            "f3-pitch3-m1-fixed",
            window(2600.0, 2700.0, 0.0),
            sensor(SensorId::Pitch3Sensor1, SensorFault::FixedValue(10.0)),
        ),
        fault(
            "f4-rotor-speed-m1-fixed",
            window(1500.0, 1600.0, 0.0),
            sensor(SensorId::RotorSpeed1, SensorFault::FixedValue(1.4)),
        ),
        fault(
            "f5-rotor-speed-m2-gain",
            window(1000.0, 1100.0, 0.0),
            sensor(SensorId::RotorSpeed2, SensorFault::Gain(1.1)),
        ),
        fault(
            "f5-generator-speed-m2-gain",
            window(1000.0, 1100.0, 0.0),
            sensor(SensorId::GeneratorSpeed2, SensorFault::Gain(0.9)),
        ),
        fault(
            "f6-pitch2-dynamics",
            window(2900.0, 3000.0, 0.0),
            pitch(2, 5.73, 0.45),
        ),
        fault(
            "f7-pitch3-dynamics",
            window(3400.0, 3500.0, 30.0),
            pitch(3, 3.42, 0.9),
        ),
        fault(
            "f8-torque-offset",
            window(3800.0, 3900.0, 0.0),
            FaultKind::Actuator {
                actuator: ActuatorId::GeneratorTorque,
                mode: ActuatorFault::Offset(100.0),
            },
        ),
        fault(
            "f9-drivetrain-efficiency",
            window(4000.0, 4200.0, 0.0),
            FaultKind::DriveTrainEfficiency { efficiency: 0.92 },
        ),
    ];
    assert_eq!(s.faults.len(), 10, "nine faults, fault 5 as two entries");
    for (got, want) in s.faults.iter().zip(&expected) {
        assert_eq!(got, want);
    }
}

#[test]
fn fault_free_builtin() {
    let s = builtin_scenario("fault-free");
    assert!(s.faults.is_empty());
    assert_eq!(s.disturbances, Disturbances::None);
    assert_eq!(s.stochastic, None);
}

#[test]
fn drivetrain_stochastic_builtin() {
    let s = builtin_scenario("drivetrain-stochastic");
    assert_eq!(s.disturbances, Disturbances::Thesis74);
    assert_eq!(s.stochastic.unwrap().diffusion, [0.02, 0.05, 0.01]);
    assert_eq!(
        s.faults,
        [fault(
            "torque-actuator-loss",
            window(2000.0, 3500.0, 0.0),
            FaultKind::Actuator {
                actuator: ActuatorId::GeneratorTorque,
                mode: ActuatorFault::LossOfEffectiveness { loss: 0.5 },
            },
        )]
    );
}

#[test]
fn resolve_finds_builtins_then_files_and_lists_names() {
    assert_eq!(resolve("benchmark").unwrap().name, "benchmark");
    let (_dir, path) = write(
        "mine.toml",
        "duration = 60\n[wind]\nkind = \"constant\"\nspeed = 10\n",
    );
    let s = resolve(path.to_str().unwrap()).unwrap();
    assert_eq!(s.name, "mine", "the name defaults to the file stem");
    let err = resolve("no-such-scenario").unwrap_err();
    assert_eq!(err.kind(), ScenarioErrorKind::NotFound);
    let shown = err.to_string();
    for name in BUILTIN_NAMES {
        assert!(shown.contains(name), "{shown}");
    }
}

#[test]
fn missing_file_is_an_io_error_naming_the_path() {
    let dir = TempDir::new().unwrap();
    let path = dir.path().join("absent.toml");
    let err = load_scenario(&path).unwrap_err();
    assert_eq!(err.kind(), ScenarioErrorKind::Io);
    assert!(err.to_string().contains("absent.toml"), "{err}");
}

#[test]
fn unit_strings_parse_to_canonical_units() {
    let text = r#"
name = "units"
duration = "1.5 h"
sample_time = "20 ms"
plant_step = "2 ms"

[wind]
kind = "step"
before = "36 km/h"
after = "15 m/s"
at = "10 min"

[wind.turbulence]
intensity = "10 %"
length_scale = "0.6 km"

[wind.gusts]
count = 2
amplitude = ["7.2 km/h", 4]
duration = ["500 ms", "0.25 min"]

[noise]
anemometer_bias = "-3.6 km/h"

[[faults]]
name = "pitch-stuck"
kind = "sensor_fixed"
target = "pitch1_m2"
start = "10 min"
end = "11 min"
ramp = "5 s"
value = "0.1 rad"

[[faults]]
name = "speed-stuck"
kind = "sensor_fixed"
target = "generator_speed_m1"
start = 100
end = 200
value = "1500 rpm"

[[faults]]
name = "power-offset"
kind = "sensor_offset"
target = "generator_power"
start = 100
end = 200
offset = "-0.2 MW"

[[faults]]
name = "torque-sensor-offset"
kind = "sensor_offset"
target = "generator_torque"
start = 100
end = 200
offset = "2 kN*m"

[[faults]]
name = "pitch2-drift"
kind = "sensor_drift"
target = "pitch2_m1"
start = 300
end = 400
rate = "0.01 rad/s"

[[faults]]
name = "rotor-drift"
kind = "sensor_drift"
target = "rotor_speed_m1"
start = 300
end = 400
rate = "6 rpm/min"

[[faults]]
name = "pitch3-slow"
kind = "pitch_dynamics"
target = "pitch3"
start = 300
end = 400
natural_frequency = "0.5 Hz"
damping_ratio = "80 %"

[[faults]]
name = "pitch1-offset"
kind = "actuator_offset"
target = "pitch1"
start = 300
end = 400
offset = "-0.05 rad"

[[faults]]
name = "efficiency"
kind = "drivetrain_efficiency"
start = 500
end = 600
efficiency = "92 %"
"#;
    let (_dir, path) = write("units.toml", text);
    let s = load_scenario(&path).unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
    assert_eq!(s.duration_s, 5400.0);
    assert_eq!(s.sample_time_s, 0.02);
    assert_eq!(s.plant_step_s, 0.002);
    let MeanWind::Step {
        before_m_s,
        after_m_s,
        at_s,
    } = s.wind.mean
    else {
        panic!("expected a step, got {:?}", s.wind.mean);
    };
    assert!(close(before_m_s, 10.0));
    assert_eq!((after_m_s, at_s), (15.0, 600.0));
    let turbulence = s.wind.turbulence.unwrap();
    assert_eq!(turbulence.intensity, 0.1);
    assert_eq!(turbulence.length_scale_m, 600.0);
    let gusts = s.wind.gusts.unwrap();
    assert!(close(gusts.amplitude_m_s.0, 2.0));
    assert_eq!(gusts.amplitude_m_s.1, 4.0);
    assert_eq!(gusts.duration_s, (0.5, 15.0));
    assert!(close(s.noise.anemometer_bias_m_s, -1.0));

    let f = &s.faults;
    assert_eq!(f.len(), 9);
    assert_eq!(f[0].window, window(600.0, 660.0, 5.0));
    let FaultKind::Sensor {
        sensor: SensorId::Pitch1Sensor2,
        mode: SensorFault::FixedValue(deg),
    } = f[0].kind
    else {
        panic!("{:?}", f[0].kind);
    };
    assert!(close(deg, 0.1 * 180.0 / PI));
    let FaultKind::Sensor {
        mode: SensorFault::FixedValue(rad_s),
        ..
    } = f[1].kind
    else {
        panic!("{:?}", f[1].kind);
    };
    assert!(close(rad_s, 1500.0 * 2.0 * PI / 60.0));
    assert_eq!(
        f[2].kind,
        sensor(SensorId::GeneratorPower, SensorFault::Offset(-2e5))
    );
    assert_eq!(
        f[3].kind,
        sensor(SensorId::GeneratorTorque, SensorFault::Offset(2000.0))
    );
    let FaultKind::Sensor {
        mode: SensorFault::Drift { rate_per_s },
        ..
    } = f[4].kind
    else {
        panic!("{:?}", f[4].kind);
    };
    assert!(close(rate_per_s, 0.01 * 180.0 / PI), "deg/s");
    let FaultKind::Sensor {
        mode: SensorFault::Drift { rate_per_s },
        ..
    } = f[5].kind
    else {
        panic!("{:?}", f[5].kind);
    };
    assert!(
        close(rate_per_s, 6.0 * 2.0 * PI / 60.0 / 60.0),
        "rad/s per s"
    );
    let FaultKind::PitchDynamics {
        blade: 3,
        natural_frequency_rad_s,
        damping_ratio,
    } = f[6].kind
    else {
        panic!("{:?}", f[6].kind);
    };
    assert!(close(natural_frequency_rad_s, PI));
    assert_eq!(damping_ratio, 0.8);
    let FaultKind::Actuator {
        actuator: ActuatorId::Pitch(1),
        mode: ActuatorFault::Offset(offset_deg),
    } = f[7].kind
    else {
        panic!("{:?}", f[7].kind);
    };
    assert!(close(offset_deg, -0.05 * 180.0 / PI));
    assert_eq!(
        f[8].kind,
        FaultKind::DriveTrainEfficiency { efficiency: 0.92 }
    );
}

/// A valid scenario of 4400 s with one fault whose header is on line 9; error tests append to
/// it or edit it.
const BASE: &str = "\
name = \"base\"
duration = 4400

[wind]
kind = \"constant\"
speed = 12

# line 8
[[faults]]
name = \"stuck\"
kind = \"sensor_fixed\"
target = \"pitch1_m1\"
start = 2000
end = 2100
value = \"5 deg\"
";

#[test]
fn base_file_is_valid() {
    let s = parse_scenario(BASE, "base.toml", None).unwrap();
    assert_eq!(s.faults.len(), 1);
}

#[test]
fn error_syntax() {
    let text = BASE.replace("duration = 4400", "duration = 4400 s");
    let err = load_error("syntax.toml", &text);
    assert_eq!(err.kind(), ScenarioErrorKind::Syntax);
    assert_points_at(&err, "syntax.toml", 2, &["duration", "quote"]);
    // rustc-style excerpt with a caret under the offending text.
    assert!(
        err.to_string()
            .ends_with("2 | duration = 4400 s\n    |            ^^^^^^"),
        "{err}"
    );
}

#[test]
fn error_unknown_key_top_level() {
    let text = BASE.replace("duration = 4400", "duraton = 4400");
    let err = load_error("unknown-top.toml", &text);
    assert_eq!(err.kind(), ScenarioErrorKind::UnknownKey);
    assert_points_at(
        &err,
        "unknown-top.toml",
        2,
        &["unknown key `duraton`", "did you mean `duration`?"],
    );
}

#[test]
fn error_unknown_key_in_wind() {
    let text = BASE.replace("speed = 12", "speed = 12\nshear = 0.2");
    let err = load_error("unknown-wind.toml", &text);
    assert_eq!(err.kind(), ScenarioErrorKind::UnknownKey);
    assert_points_at(
        &err,
        "unknown-wind.toml",
        7,
        &[
            "wind.shear: unknown key `shear`",
            "did you mean `shear_exponent`?",
        ],
    );
    // A key of another wind kind is explained.
    let text = BASE.replace("speed = 12", "speed = 12\npoints = [[0, 5]]");
    let err = load_error("other-kind.toml", &text);
    assert_points_at(
        &err,
        "other-kind.toml",
        7,
        &["`points`", "wind kind `profile`"],
    );
}

#[test]
fn error_unknown_key_in_fault() {
    let text = format!("{BASE}gain = 1.2\n");
    let err = load_error("unknown-fault.toml", &text);
    assert_eq!(err.kind(), ScenarioErrorKind::UnknownKey);
    assert_points_at(
        &err,
        "unknown-fault.toml",
        16,
        &[
            "unknown key `gain` for kind `sensor_fixed`",
            "fault `stuck`",
            "`sensor_gain`",
        ],
    );
    let text = BASE.replace("value = ", "valeu = ");
    let err = load_error("typo-fault.toml", &text);
    assert_points_at(
        &err,
        "typo-fault.toml",
        15,
        &["unknown key `valeu`", "did you mean `value`?"],
    );
}

#[test]
fn error_missing_required_key() {
    let text = BASE.replace("end = 2100\n", "");
    let err = load_error("missing.toml", &text);
    assert_eq!(err.kind(), ScenarioErrorKind::MissingKey);
    // Points at the fault's [[faults]] header.
    assert_points_at(
        &err,
        "missing.toml",
        9,
        &["faults[1]: missing required key `end` (fault `stuck`)"],
    );
    let text = BASE.replace("duration = 4400\n", "");
    let err = load_error("missing-top.toml", &text);
    assert_points_at(&err, "missing-top.toml", 1, &["`duration`"]);
}

#[test]
fn error_wrong_type() {
    let text = BASE.replace("speed = 12", "speed = 12\ntower_shadow = \"yes\"");
    let err = load_error("type.toml", &text);
    assert_eq!(err.kind(), ScenarioErrorKind::WrongType);
    assert_points_at(
        &err,
        "type.toml",
        7,
        &["wind.tower_shadow: must be a boolean", "found a string"],
    );
    let text = BASE.replace("start = 2000", "start = true");
    let err = load_error("type-fault.toml", &text);
    assert_points_at(
        &err,
        "type-fault.toml",
        13,
        &[
            "faults[1].start: must be a time",
            "found a boolean (fault `stuck`)",
        ],
    );
}

#[test]
fn error_wrong_unit() {
    let text = BASE.replace("value = \"5 deg\"", "value = \"5 m/s\"");
    let err = load_error("unit.toml", &text);
    assert_eq!(err.kind(), ScenarioErrorKind::WrongUnit);
    assert_points_at(
        &err,
        "unit.toml",
        15,
        &["faults[1].value: must be an angle (deg, rad), found `m/s` (fault `stuck`)"],
    );
    let text = BASE.replace("duration = 4400", "duration = \"4400 parsecs\"");
    let err = load_error("unknown-unit.toml", &text);
    assert_points_at(
        &err,
        "unknown-unit.toml",
        2,
        &["duration: must be a time", "unknown unit `parsecs`"],
    );
}

#[test]
fn error_out_of_range() {
    let text = BASE.replace("value = \"5 deg\"", "value = \"200 deg\"");
    let err = load_error("range.toml", &text);
    assert_eq!(err.kind(), ScenarioErrorKind::OutOfRange);
    assert_points_at(
        &err,
        "range.toml",
        15,
        &[
            "faults[1].value: must be in [-90, 180] deg",
            "found 200 deg (fault `stuck`)",
        ],
    );
    let text = BASE.replace("speed = 12", "speed = \"200 km/h\"");
    let err = load_error("range-wind.toml", &text);
    assert_points_at(
        &err,
        "range-wind.toml",
        6,
        &["wind.speed: must be in (0, 50] m/s"],
    );
    let text = BASE.replace("duration = 4400", "duration = 4400\nsample_time = 2");
    let err = load_error("range-ts.toml", &text);
    assert_points_at(
        &err,
        "range-ts.toml",
        3,
        &["sample_time: must be in (0, 1] s"],
    );
}

#[test]
fn error_overlapping_windows_on_one_signal() {
    // Pitch actuator 1: an offset, then changed dynamics on blade 1 that overlap it.
    let text = format!(
        "{BASE}
[[faults]]
name = \"pitch1-offset\"
kind = \"actuator_offset\"
target = \"pitch1\"
start = 1000
end = 1500
offset = \"2 deg\"

[[faults]]
name = \"pitch1-slow\"
kind = \"pitch_dynamics\"
target = \"pitch1\"
start = 1400
end = 1600
natural_frequency = 5.73
damping_ratio = 0.45
"
    );
    let err = load_error("overlap.toml", &text);
    assert_eq!(err.kind(), ScenarioErrorKind::Overlap);
    assert_points_at(
        &err,
        "overlap.toml",
        29,
        &[
            "`pitch1-slow`",
            "`pitch1-offset`",
            "`start`",
            "pitch actuator `pitch1`",
        ],
    );
}

#[test]
fn error_duplicate_fault_names() {
    let text = format!(
        "{BASE}
[[faults]]
name = \"stuck\"
kind = \"sensor_gain\"
target = \"pitch2_m1\"
start = 2000
end = 2100
gain = 1.1
"
    );
    let err = load_error("duplicate.toml", &text);
    assert_eq!(err.kind(), ScenarioErrorKind::DuplicateName);
    assert_points_at(
        &err,
        "duplicate.toml",
        18,
        &["duplicate fault `name` `stuck`", "line 10"],
    );
}

#[test]
fn error_window_ends_after_duration() {
    let text = BASE.replace("end = 2100", "end = 5000");
    let err = load_error("late.toml", &text);
    assert_eq!(err.kind(), ScenarioErrorKind::OutOfRange);
    assert_points_at(
        &err,
        "late.toml",
        14,
        &["faults[1].end: ", "(fault `stuck`)", "`duration`", "4400"],
    );
}

#[test]
fn every_problem_is_reported_in_file_order() {
    use ScenarioErrorKind::{OutOfRange, UnknownKey, WrongType, WrongUnit};
    // Edits of BASE, the classes of the problems, fragments of the rendering.
    type Case<'a> = (
        &'a [(&'a str, &'a str)],
        &'a [ScenarioErrorKind],
        &'a [&'a str],
    );
    let cases: [Case; 2] = [
        (
            &[
                ("speed = 12", "speed = \"200 km/h\"\ntower_shadow = \"yes\""),
                ("end = 2100", "end = 5000"),
                ("value = \"5 deg\"", "value = \"5 m/s\""),
            ],
            &[OutOfRange, WrongType, OutOfRange, WrongUnit],
            &[
                "many.toml:6:9: wind.speed: ",
                "many.toml:7:16: wind.tower_shadow: ",
                "many.toml:15:7: faults[1].end: ",
                "many.toml:16:9: faults[1].value: ",
            ],
        ),
        // Unknown keys do not stop the reading.
        (
            &[
                ("duration = 4400", "duration = 4400\nspeed = 3"),
                ("kind = \"constant\"", "kind = \"constant\"\nshear = 0.2"),
                ("value = \"5 deg\"", "value = \"500 deg\""),
            ],
            &[UnknownKey, UnknownKey, OutOfRange],
            &[
                "many.toml:3:1: speed: unknown key `speed`",
                "`speed` belongs in the [wind] table",
                "many.toml:7:1: wind.shear: unknown key `shear`",
                "did you mean `shear_exponent`?",
                "many.toml:17:9: faults[1].value: must be in [-90, 180] deg",
            ],
        ),
    ];
    for (edits, kinds, fragments) in cases {
        let text = edits
            .iter()
            .fold(BASE.to_owned(), |text, (from, to)| text.replace(from, to));
        let err = load_error("many.toml", &text);
        let shown = err.to_string();
        assert_eq!(err.kinds, kinds, "{shown}");
        for fragment in fragments {
            assert!(
                shown.contains(fragment),
                "`{fragment}` missing from:\n{shown}"
            );
        }
    }
}
