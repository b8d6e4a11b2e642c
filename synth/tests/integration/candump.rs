//! The candump output: the turbine's and the controller's frames of every sample, encoded
//! with `turbine.dbc`, decode back to the simulated values within half a step.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

use fdid_dbc::Dbc;
use synth::output::{CandumpRunWriter, RunWriter};
use synth::scenario::builtin;
use synth::sensors::SensorId;
use synth::sim::Simulation;

fn dbc() -> Dbc {
    Dbc::load(std::path::Path::new(fdid_dbc::TURBINE_DBC)).unwrap()
}

#[test]
fn candump_lines_decode_to_the_simulated_values() {
    let mut scenario = builtin::resolve("thesis").unwrap();
    scenario.duration_s = 3.0;
    let mut w = CandumpRunWriter::new(Vec::new(), dbc(), "turbine.dbc", "vcan0").unwrap();
    let mut samples = Vec::new();
    let mut sim = Simulation::new(&scenario).unwrap();
    while let Some(s) = sim.next_sample() {
        w.write_sample(s).unwrap();
        samples.push(s.clone());
    }
    assert_eq!(w.clamped(), 0);
    let text = String::from_utf8(w.finish().unwrap()).unwrap();
    let dbc = dbc();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines.len(),
        6 * samples.len(),
        "six input frames per sample"
    );
    let mut checked = 0;
    for (i, line) in lines.iter().enumerate() {
        let k = i / 6;
        let s = &samples[k];
        // `(secs.micros) vcan0 ID#HEX`
        let (stamp, rest) = line.split_once(") ").unwrap();
        let secs: f64 = stamp.trim_start_matches('(').parse().unwrap();
        assert_eq!(stamp.split('.').nth(1).unwrap().len(), 6, "{line}");
        assert!((secs - s.time_s).abs() < 1e-6, "{line}");
        let (iface, frame) = rest.split_once(' ').unwrap();
        assert_eq!(iface, "vcan0");
        let (id, hex) = frame.split_once('#').unwrap();
        assert_eq!(id.len(), 3, "standard IDs in three hex digits: {line}");
        let id = u32::from_str_radix(id, 16).unwrap();
        let data: Vec<u8> = (0..hex.len() / 2)
            .map(|j| u8::from_str_radix(&hex[2 * j..2 * j + 2], 16).unwrap())
            .collect();
        let m = dbc.message_by_id(id, false).unwrap();
        let mut values = vec![0.0; m.signals().len()];
        let decoded = m.decode(&data, &mut values).unwrap();
        assert_eq!(decoded.counter, Some((k % 16) as u8), "{line}");
        for (sig, v) in m.signals().iter().zip(&values) {
            let expected = match sig.name.as_str() {
                "generator_torque_ref" => s.commands.generator_torque_ref_nm,
                "pitch_ref" => s.commands.pitch_ref_deg,
                "counter" | "checksum" => continue,
                name => {
                    let id = SensorId::ALL.iter().find(|i| i.name() == name).unwrap();
                    s.measured[id.index()]
                }
            };
            assert!(
                (v - expected).abs() <= sig.step() / 2.0 + 1e-9 * expected.abs(),
                "{} sample {k}: {v} vs {expected}",
                sig.name
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 15 * samples.len(), "15 input signals per sample");
}

#[test]
fn candump_from_the_command_line_and_a_dbc_it_cannot_fill() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_synth"))
        .current_dir(dir.path())
        .args([
            "generate",
            "--scenario",
            "fault-free",
            "--duration",
            "2",
            "-q",
        ])
        .args([
            "--out",
            "run.mcap",
            "--candump",
            "run.log",
            "--candump-interface",
            "can1",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log = std::fs::read_to_string(dir.path().join("run.log")).unwrap();
    assert_eq!(log.lines().count(), 6 * 200);
    assert!(log.lines().all(|l| l.contains(") can1 ")));

    let text = std::fs::read_to_string(fdid_dbc::TURBINE_DBC)
        .unwrap()
        .replace("SG_ wind_speed ", "SG_ anemometer ")
        .replace("\"wind_speed\"", "\"anemometer\"")
        .replace(" wind_speed ", " anemometer ");
    std::fs::write(dir.path().join("other.dbc"), text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_synth"))
        .current_dir(dir.path())
        .args(["generate", "--duration", "1", "-q", "--out", "x.mcap"])
        .args(["--candump", "x.log", "--dbc", "other.dbc"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("other.dbc: message Sensors_Speed_M1, signal anemometer"),
        "{stderr}"
    );
    assert!(
        !dir.path().join("x.log").exists(),
        "no partial output under the name"
    );
}
