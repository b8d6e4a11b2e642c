//! Reading recordings: fields are found by name in each channel's schema; foreign, old or
//! damaged files give errors that name the file, the topic and what is wrong.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::io::Cursor;

use fdid::analyze::recording::{Recording, SENSOR_NAMES};
use logformat::{CdrWriter, FieldType, MessageDef};
use mcap::records::MessageHeader;

/// A channel of a hand-built file: topic, message encoding, schema encoding, schema text.
struct Channel {
    topic: &'static str,
    message_encoding: &'static str,
    schema_encoding: &'static str,
    def: MessageDef,
}

fn cdr(topic: &'static str, def: MessageDef) -> Channel {
    Channel {
        topic,
        message_encoding: "cdr",
        schema_encoding: "ros2msg",
        def,
    }
}

/// Writes `samples` samples; `payload(channel index, k)` gives each message's bytes.
fn file(channels: &[Channel], samples: u64, payload: impl Fn(usize, u64) -> Vec<u8>) -> Vec<u8> {
    let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let ids: Vec<u16> = channels
        .iter()
        .map(|c| {
            let schema = w
                .add_schema(
                    &c.def.name,
                    c.schema_encoding,
                    c.def.schema_text().as_bytes(),
                )
                .unwrap();
            w.add_channel(schema, c.topic, c.message_encoding, &BTreeMap::new())
                .unwrap()
        })
        .collect();
    for k in 0..samples {
        for (i, &id) in ids.iter().enumerate() {
            let header = MessageHeader {
                channel_id: id,
                sequence: k as u32,
                log_time: k * 10_000_000,
                publish_time: k * 10_000_000,
            };
            w.write_to_known_channel(&header, &payload(i, k)).unwrap();
        }
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

/// Sensors with an extra leading field and the sensors in reverse order; commands with the
/// three analysed fields among others.
fn shuffled_channels() -> Vec<Channel> {
    let mut sensors = MessageDef::new("other/msg/Sensors", "reordered").field(
        "status",
        FieldType::Uint8,
        "an extra field",
    );
    for name in SENSOR_NAMES.iter().rev() {
        sensors = sensors.field(name, FieldType::Float64, "[unit]");
    }
    let commands = MessageDef::new("other/msg/Commands", "reordered")
        .field("converter_input_nm", FieldType::Float64, "[N*m]")
        .array("spare", FieldType::Float64, 2, "[1]")
        .field("pitch_ref_deg", FieldType::Float64, "[deg]")
        .field("generator_torque_ref_nm", FieldType::Float64, "[N*m]");
    vec![
        cdr("/sensors/measured", sensors),
        cdr("/controller/commands", commands),
    ]
}

fn shuffled_payload(channel: usize, k: u64) -> Vec<u8> {
    let mut w = CdrWriter::default();
    let k = k as f64;
    match channel {
        0 => {
            w.start().u8(7);
            // Sensor i (in SENSOR_NAMES order) reads 100·k + i; written in reverse.
            for i in (0..13).rev() {
                w.f64(100.0 * k + i as f64);
            }
        }
        _ => {
            w.start()
                .f64(-k)
                .f64s([0.0, 0.0])
                .f64(0.5 * k)
                .f64(1000.0 * k);
        }
    }
    w.bytes().to_vec()
}

#[test]
fn recording_fields_are_found_by_name() {
    let bytes = file(&shuffled_channels(), 5, shuffled_payload);
    let r = Recording::from_bytes(&bytes, "shuffled.mcap").unwrap();
    assert_eq!(r.samples.len(), 5);
    assert!(!r.has_truth);
    assert!((r.sample_time_s - 0.01).abs() < 1e-12);
    for (k, s) in r.samples.iter().enumerate() {
        let k = k as f64;
        for (i, name) in SENSOR_NAMES.iter().enumerate() {
            assert_eq!(s.sensors.get(name), Some(100.0 * k + i as f64), "{name}");
        }
        assert_eq!(s.commands.generator_torque_ref_nm, 1000.0 * k);
        assert_eq!(s.commands.pitch_ref_deg, 0.5 * k);
        assert_eq!(s.commands.converter_input_nm, -k);
    }
}

fn error_of(bytes: &[u8]) -> String {
    Recording::from_bytes(bytes, "bad.mcap")
        .unwrap_err()
        .to_string()
}

#[test]
fn recording_schema_without_a_needed_field_names_it() {
    let mut channels = shuffled_channels();
    channels[0]
        .def
        .fields
        .retain(|f| f.name != "rotor_speed_m1");
    let bytes = file(&channels, 2, |c, k| {
        let mut p = shuffled_payload(c, k);
        if c == 0 {
            p.truncate(p.len() - 8);
        }
        p
    });
    let err = error_of(&bytes);
    assert!(
        err.starts_with("bad.mcap: channel /sensors/measured"),
        "{err}"
    );
    assert!(err.contains("no field `rotor_speed_m1`"), "{err}");

    let mut channels = shuffled_channels();
    channels[1].def.fields[3].ty = FieldType::Uint32;
    let err = error_of(&file(&channels, 1, shuffled_payload));
    assert!(err.contains("channel /controller/commands"), "{err}");
    assert!(
        err.contains("`generator_torque_ref_nm` is uint32, expected float64"),
        "{err}"
    );
}

#[test]
fn recording_of_another_encoding_says_so() {
    let mut channels = shuffled_channels();
    channels[0].message_encoding = "json";
    let err = error_of(&file(&channels, 1, shuffled_payload));
    assert!(err.contains("channel /sensors/measured"), "{err}");
    assert!(
        err.contains("message encoding `json`, expected `cdr`"),
        "{err}"
    );

    let mut channels = shuffled_channels();
    channels[1].schema_encoding = "jsonschema";
    let err = error_of(&file(&channels, 1, shuffled_payload));
    assert!(err.contains("schema encoding `jsonschema`"), "{err}");

    let err = error_of(b"not an mcap file at all");
    assert!(
        err.starts_with("bad.mcap: not a readable MCAP file"),
        "{err}"
    );
}

#[test]
fn recording_with_a_short_or_foreign_payload_names_the_message() {
    let bytes = file(&shuffled_channels(), 4, |c, k| {
        let mut p = shuffled_payload(c, k);
        if c == 1 && k == 2 {
            p.truncate(20);
        }
        p
    });
    let err = error_of(&bytes);
    assert!(
        err.contains("message 2 on /controller/commands (log time 20000000 ns)"),
        "{err}"
    );
    assert!(err.contains("ends inside field"), "{err}");

    let bytes = file(&shuffled_channels(), 1, |c, k| {
        let mut p = shuffled_payload(c, k);
        if c == 0 {
            p[1] = 0; // big-endian CDR header
        }
        p
    });
    let err = error_of(&bytes);
    assert!(err.contains("on /sensors/measured"), "{err}");
    assert!(err.contains("not a little-endian CDR payload"), "{err}");
}

#[test]
fn recording_sample_without_commands_is_incomplete() {
    let bytes = file(&shuffled_channels()[..1], 3, shuffled_payload);
    let err = error_of(&bytes);
    assert!(
        err.contains("the sample at log time 0 ns has no /controller/commands message"),
        "{err}"
    );
    let empty = file(&[], 0, shuffled_payload);
    assert!(error_of(&empty).contains("no /sensors/measured messages"));
}

#[test]
fn recording_from_synth_reads_back_what_was_simulated() {
    // The reader against the writer: a short synth run with a fault, through MCAP bytes.
    let mut scenario = synth::scenario::builtin::resolve("thesis").unwrap();
    scenario.duration_s = 3.0;
    for f in &mut scenario.faults {
        f.window.start_s = 1.0;
        f.window.end_s = 2.0;
    }
    let mut w = synth::output::McapRunWriter::new(Cursor::new(Vec::new()), &scenario).unwrap();
    let mut sim = synth::sim::Simulation::new(&scenario).unwrap();
    let mut simulated = Vec::new();
    while let Some(s) = sim.next_sample() {
        w.write_sample(s).unwrap();
        simulated.push(s.clone());
    }
    let bytes = w.finish().unwrap().into_inner();
    let r = Recording::from_bytes(&bytes, "synth.mcap").unwrap();
    assert_eq!(r.samples.len(), simulated.len());
    assert!(r.has_truth);
    assert_eq!(r.faults.len(), scenario.faults.len());
    for (d, spec) in r.faults.iter().zip(&scenario.faults) {
        assert_eq!(d.name, spec.name);
        assert!(!d.kind.is_empty() && !d.target.is_empty());
    }
    let mut active = 0;
    for (got, s) in r.samples.iter().zip(&simulated) {
        for (i, name) in SENSOR_NAMES.iter().enumerate() {
            assert_eq!(got.sensors.get(name), Some(s.measured[i]), "{name}");
        }
        assert_eq!(
            got.commands.generator_torque_ref_nm,
            s.commands.generator_torque_ref_nm
        );
        assert_eq!(got.commands.pitch_ref_deg, s.commands.pitch_ref_deg);
        assert_eq!(
            got.commands.converter_input_nm,
            s.commands.converter_input_nm
        );
        for (g, f) in got.faults.iter().zip(&s.faults) {
            assert_eq!(g.active, f.active);
            assert_eq!(g.magnitude, f.magnitude);
            active += usize::from(f.active);
        }
    }
    assert!(
        active > 50,
        "the faults were active in the run ({active} samples)"
    );
}
