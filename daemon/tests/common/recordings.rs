//! `synth` runs as `fdid analyze` reads them, without the MCAP file in between.

#![allow(dead_code, clippy::unwrap_used, clippy::panic)]

use fdid::analyze::recording::{
    Commands, DeclaredFault, FaultValue, RecordedSample, Recording, Sensors,
};
use synth::output::FaultLabel;
use synth::record::Sample;
use synth::scenario::{Scenario, builtin};
use synth::sensors::SensorId;

/// What `Recording::load` would read from the MCAP file of built-in scenario `name` at `seed`;
/// the run is simulated once per build and shared with the other test binaries
/// (`synth::fixture`).
pub fn builtin(name: &str, seed: u64) -> Recording {
    let mut scenario = builtin::resolve(name).unwrap();
    scenario.seed = seed;
    let run = synth::fixture::samples(&scenario).unwrap_or_else(|e| panic!("{e}"));
    of_run(&scenario, run)
}

/// What `Recording::load` would read from the MCAP file of `scenario`'s run `run`.
pub fn of_run(scenario: &Scenario, run: &[Sample]) -> Recording {
    let faults: Vec<DeclaredFault> = scenario
        .faults
        .iter()
        .map(|f| {
            let label = FaultLabel::of(&f.kind);
            DeclaredFault {
                name: f.name.clone(),
                kind: label.kind.to_owned(),
                target: label.target.to_owned(),
            }
        })
        .collect();
    let mut samples = Vec::with_capacity(run.len());
    let ns = (scenario.sample_time_s * 1e9).round() as u64;
    for s in run {
        samples.push(recorded(s, ns));
    }
    Recording {
        samples,
        has_truth: true,
        faults,
        sample_time_s: scenario.sample_time_s,
    }
}

/// One sample as recorded.
pub fn recorded(s: &Sample, sample_time_ns: u64) -> RecordedSample {
    let m = |id: SensorId| s.measured[id.index()];
    RecordedSample {
        log_time_ns: s.index * sample_time_ns,
        sensors: Sensors {
            wind_speed: m(SensorId::WindSpeed),
            rotor_speed_m1: m(SensorId::RotorSpeed1),
            rotor_speed_m2: m(SensorId::RotorSpeed2),
            generator_speed_m1: m(SensorId::GeneratorSpeed1),
            generator_speed_m2: m(SensorId::GeneratorSpeed2),
            generator_torque: m(SensorId::GeneratorTorque),
            generator_power: m(SensorId::GeneratorPower),
            pitch1_m1: m(SensorId::Pitch1Sensor1),
            pitch1_m2: m(SensorId::Pitch1Sensor2),
            pitch2_m1: m(SensorId::Pitch2Sensor1),
            pitch2_m2: m(SensorId::Pitch2Sensor2),
            pitch3_m1: m(SensorId::Pitch3Sensor1),
            pitch3_m2: m(SensorId::Pitch3Sensor2),
        },
        commands: Commands {
            generator_torque_ref_nm: s.commands.generator_torque_ref_nm,
            pitch_ref_deg: s.commands.pitch_ref_deg,
            converter_input_nm: s.commands.converter_input_nm,
        },
        faults: s
            .faults
            .iter()
            .map(|f| FaultValue {
                active: f.active,
                magnitude: f.magnitude,
            })
            .collect(),
    }
}
