//! The shipped `turbine.dbc`: it loads, every frame has a counter and a checksum, the frame
//! table is what the daemon expects, and the quantisation error of every physical signal is
//! at most 1/40 of the benchmark's sensor noise (DESIGN.md §3) over the benchmark's range (the
//! README's claim; the coarsest, the generator speeds, are at 1/44.8).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use fdid_dbc::{Dbc, Role, TURBINE_DBC};

fn turbine() -> Dbc {
    Dbc::load(Path::new(TURBINE_DBC)).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn every_frame_is_classic_standard_with_counter_and_checksum() {
    let dbc = turbine();
    assert!(
        dbc.messages().len() >= 12,
        "{} messages",
        dbc.messages().len()
    );
    for m in dbc.messages() {
        assert!(!m.extended && m.id <= 0x7FF, "{}: ID {:#x}", m.name, m.id);
        assert_eq!(m.dlc, 8, "{}", m.name);
        assert!(m.cycle_time_ms.is_some(), "{}: no GenMsgCycleTime", m.name);
        assert!(m.comment().is_some(), "{}: no comment", m.name);
        let counter = m
            .counter_index()
            .unwrap_or_else(|| panic!("{}: no counter", m.name));
        let checksum = m
            .checksum_index()
            .unwrap_or_else(|| panic!("{}: no checksum", m.name));
        assert_eq!(m.signals()[counter].size(), 4, "{}", m.name);
        assert_eq!(m.signals()[counter].role(), Role::Counter);
        assert_eq!(m.signals()[checksum].size(), 8, "{}", m.name);
        for s in m.signals() {
            assert!(s.comment().is_some(), "{}.{}: no comment", m.name, s.name);
        }
        assert_eq!(
            dbc.message_by_id(m.id, false).map(|x| &x.name),
            Some(&m.name)
        );
    }
}

#[test]
fn the_frames_the_daemon_uses_are_there() {
    let dbc = turbine();
    let expect = [
        (
            "Sensors_Speed_M1",
            &["rotor_speed_m1", "generator_speed_m1", "wind_speed"][..],
            10,
        ),
        (
            "Sensors_Speed_M2",
            &["rotor_speed_m2", "generator_speed_m2"],
            10,
        ),
        (
            "Sensors_Generator",
            &["generator_torque", "generator_power"],
            10,
        ),
        (
            "Sensors_Pitch_M1",
            &["pitch1_m1", "pitch2_m1", "pitch3_m1"],
            10,
        ),
        (
            "Sensors_Pitch_M2",
            &["pitch1_m2", "pitch2_m2", "pitch3_m2"],
            10,
        ),
        (
            "Controller_Commands",
            &["generator_torque_ref", "pitch_ref"],
            10,
        ),
        (
            "Fdid_Commands",
            &["generator_torque_ref_compensated", "pitch_ref_compensated"],
            10,
        ),
        ("Fdid_Corrected", &["rotor_speed_corrected"], 10),
        (
            "Fdid_FaultEstimates",
            &["torque_actuator_fault", "rotor_speed_sensor_fault"],
            10,
        ),
        (
            "Fdid_Alarms",
            &[
                "torque_actuator_active",
                "torque_actuator_latched",
                "torque_actuator_severity",
                "rotor_speed_sensor_active",
                "rotor_speed_sensor_latched",
                "rotor_speed_sensor_severity",
            ],
            10,
        ),
        (
            "Fdid_Status",
            &[
                "state",
                "reason_input_stale",
                "reason_non_finite",
                "reason_residual_exceeded",
                "reason_estimate_implausible",
                "reason_observer_failed",
                "reason_time_step",
                "reason_shape",
                "reason_input_silent",
                "malformed_frames",
                "stale_ticks",
                "tx_dropped",
                "log_dropped",
            ],
            10,
        ),
        ("Fdid_Heartbeat", &["uptime", "sequence"], 100),
    ];
    for (name, signals, cycle) in expect {
        let m = dbc
            .message(name)
            .unwrap_or_else(|| panic!("no message {name}"));
        assert_eq!(m.cycle_time_ms, Some(cycle), "{name}");
        for s in signals {
            assert!(m.signal_index(s).is_some(), "{name}: no signal {s}");
        }
    }
    let severity = ["normal", "warning", "critical"];
    let alarms = dbc.message("Fdid_Alarms").unwrap();
    for s in ["torque_actuator_severity", "rotor_speed_sensor_severity"] {
        let table = alarms.signals()[alarms.signal_index(s).unwrap()].value_table();
        let names: Vec<&str> = table.iter().map(|(_, n)| n.as_str()).collect();
        assert_eq!(names, severity, "{s}");
    }
    let status = dbc.message("Fdid_Status").unwrap();
    let state = &status.signals()[status.signal_index("state").unwrap()];
    let names: Vec<&str> = state
        .value_table()
        .iter()
        .map(|(_, n)| n.as_str())
        .collect();
    assert_eq!(names, ["starting", "compensating", "pass_through", "fault"]);
}

/// Sensor noise std of DESIGN.md §3 (as the original model applies it).
const SIGMA_V: f64 = 0.707;
const SIGMA_OMEGA_R: f64 = 0.159;
const SIGMA_OMEGA_G: f64 = 0.224;
const SIGMA_TAU_G: f64 = 9.49;
const SIGMA_P_G: f64 = 31.6;
const SIGMA_BETA: f64 = 0.447;

/// Per physical signal: the noise σ of the quantity it carries (commands, corrections and
/// fault estimates take the σ of the matching sensor) and the physical range it must cover
/// (the benchmark's range with margins; fault estimates signed).
fn requirements(signal: &str) -> Option<(f64, f64, f64)> {
    // The diagnosis bank's per-component flags and codes and the corrected readings' sources
    // are integers.
    let diagnosis_flag = [
        "_active",
        "_latched",
        "_severity",
        "_class",
        "_substituted",
        "_source",
    ]
    .iter()
    .any(|end| signal.ends_with(end) && !signal.starts_with("torque_actuator"));
    if diagnosis_flag {
        return None;
    }
    // A corrected reading (Fdid_Corrected_*) carries its sensor's quantity.
    if let Some(sensor) = signal.strip_suffix("_corrected")
        && sensor != "rotor_speed"
    {
        return requirements(sensor);
    }
    Some(match signal {
        "wind_speed" => (SIGMA_V, 0.0, 60.0),
        "rotor_speed_m1" | "rotor_speed_m2" | "rotor_speed_corrected" => (SIGMA_OMEGA_R, 0.0, 3.0),
        "rotor_speed_sensor_fault" => (SIGMA_OMEGA_R, -3.0, 3.0),
        "generator_speed_m1" | "generator_speed_m2" => (SIGMA_OMEGA_G, 0.0, 300.0),
        "generator_torque" | "generator_torque_ref" | "generator_torque_ref_compensated" => {
            (SIGMA_TAU_G, 0.0, 60_000.0)
        }
        "torque_actuator_fault" => (SIGMA_TAU_G, -60_000.0, 60_000.0),
        "generator_power" => (SIGMA_P_G, 0.0, 6.0e6),
        // The diagnosis bank's fault size, in the unit of the component's signal: the finest
        // resolution needed is the rotor speed's, the widest range a power offset's.
        "value" => (SIGMA_OMEGA_R, -1.0e6, 1.0e6),
        s if s.starts_with("pitch") => (SIGMA_BETA, -10.0, 100.0),
        _ => return None,
    })
}

#[test]
fn quantisation_error_is_a_fortieth_of_the_noise_or_less() {
    let dbc = turbine();
    println!(
        "{:<20} {:<33} {:>10} {:>10} {:>9} {:>9} {:>9} {:>8} {:>8}",
        "message", "signal", "min", "max", "step", "half", "sigma", "half/σ", "unit"
    );
    let mut checked = 0;
    for m in dbc.messages() {
        for (i, s) in m.signals().iter().enumerate() {
            let Some((sigma, lo, hi)) = requirements(&s.name) else {
                // Everything else is an integer quantity (bits, enums, counters) or the
                // heartbeat's uptime; none carries sensor noise.
                let integer = s.step() == 1.0 && s.offset == 0.0;
                assert!(
                    integer || (s.name == "uptime" && s.step() <= 0.1),
                    "{}.{}: a physical signal without a noise requirement",
                    m.name,
                    s.name
                );
                println!(
                    "{:<20} {:<33} {:>10} {:>10} {:>9} {:>9} {:>9} {:>8} {:>8}",
                    m.name,
                    s.name,
                    s.min,
                    s.max,
                    s.step(),
                    s.step() / 2.0,
                    "-",
                    "-",
                    s.unit
                );
                continue;
            };
            let half = s.step() / 2.0;
            let ratio = half / sigma;
            println!(
                "{:<20} {:<33} {:>10} {:>10} {:>9} {:>9} {:>9} {:>8.5} {:>8}",
                m.name,
                s.name,
                s.min,
                s.max,
                s.step(),
                half,
                sigma,
                ratio,
                s.unit
            );
            assert!(
                ratio <= 1.0 / 40.0,
                "{}.{}: half step {half} > σ/40",
                m.name,
                s.name
            );
            assert!(
                s.min <= lo && s.max >= hi,
                "{}.{}: [{}, {}] does not cover [{lo}, {hi}]",
                m.name,
                s.name,
                s.min,
                s.max
            );
            // Measured, not only computed: encode → decode over the whole range.
            let mut values = vec![0.0; m.signals().len()];
            let mut back = vec![0.0; m.signals().len()];
            let mut frame = [0u8; 8];
            let n = 10_007;
            let mut worst = 0.0f64;
            for k in 0..=n {
                let v = s.min + (s.max - s.min) * f64::from(k) / f64::from(n);
                values[i] = v;
                let dlc = m.encode(&values, 0, &mut frame).unwrap();
                m.decode(&frame[..dlc], &mut back).unwrap();
                worst = worst.max((back[i] - v).abs());
            }
            assert!(
                worst <= half * (1.0 + 1e-9),
                "{}.{}: worst error {worst} > half step {half}",
                m.name,
                s.name
            );
            checked += 1;
        }
    }
    // 13 sensors, 2 commands, 2 compensated commands, 1 corrected value (the thesis's), 2
    // fault estimates, the diagnosis bank's fault size, 13 corrected readings.
    assert_eq!(checked, 34);
}
