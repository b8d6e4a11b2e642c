//! Run writers: MCAP layout and contents, determinism, CSV layout, pending files.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::{BTreeMap, BTreeSet};
use std::io::Cursor;

use logformat::{CdrReader, FieldType, MessageDef};
use synth::output::{CsvRunWriter, McapRunWriter, OutputError, PendingFile, RunWriter};
use synth::record::{Commands, FaultValue, Region, Sample, TruthSignals, TruthState};
use synth::scenario::{
    ActuatorFault, ActuatorId, AeroSpec, Disturbances, FaultKind, FaultSpec, FaultWindow, MeanWind,
    NoiseSpec, Scenario, SensorFault, WindSpec,
};
use synth::sensors::{SENSOR_COUNT, SensorId};

const TOPICS: [&str; 5] = [
    "/truth/state",
    "/truth/signals",
    "/sensors/measured",
    "/controller/commands",
    "/faults/truth",
];

fn scenario(faults: Vec<FaultSpec>) -> Scenario {
    Scenario {
        name: "unit".to_string(),
        description: "hand-built scenario for the output tests".to_string(),
        duration_s: 1.0,
        seed: 42,
        sample_time_s: 0.01,
        plant_step_s: 0.002,
        wind: WindSpec {
            mean: MeanWind::Constant { speed_m_s: 12.0 },
            turbulence: None,
            gusts: None,
            shear_exponent: 0.1,
            tower_shadow: true,
        },
        noise: NoiseSpec {
            enabled: true,
            anemometer_bias_m_s: 1.5,
        },
        aero: AeroSpec::Analytic,
        disturbances: Disturbances::None,
        stochastic: None,
        faults,
        source_text: "name = \"unit\"\n# some TOML text\n".to_string(),
    }
}

fn two_faults() -> Vec<FaultSpec> {
    vec![
        FaultSpec {
            name: "gen_speed_stuck".to_string(),
            window: FaultWindow {
                start_s: 0.1,
                end_s: 0.3,
                ramp_s: 0.0,
            },
            kind: FaultKind::Sensor {
                sensor: SensorId::GeneratorSpeed1,
                mode: SensorFault::FixedValue(150.0),
            },
        },
        FaultSpec {
            name: "pitch2_offset".to_string(),
            window: FaultWindow {
                start_s: 0.2,
                end_s: 0.6,
                ramp_s: 0.1,
            },
            kind: FaultKind::Actuator {
                actuator: ActuatorId::Pitch(2),
                mode: ActuatorFault::Offset(1.0),
            },
        },
    ]
}

/// A value that changes with the sample and the slot, with all the digits of an f64.
fn v(k: u64, slot: usize) -> f64 {
    ((k as f64) * 0.37 + slot as f64 * 1.1).sin() * (1.0 + slot as f64 * 1000.0) / 3.0
}

fn sample(k: u64, scenario: &Scenario) -> Sample {
    let time_s = k as f64 * scenario.sample_time_s;
    Sample {
        index: k,
        time_s,
        truth: TruthState {
            rotor_speed_rad_s: v(k, 0),
            generator_speed_rad_s: v(k, 1),
            torsion_angle_rad: v(k, 2),
            pitch_deg: [v(k, 3), v(k, 4), v(k, 5)],
            pitch_rate_deg_s: [v(k, 6), v(k, 7), v(k, 8)],
            generator_torque_nm: v(k, 9),
            azimuth_rad: v(k, 10),
        },
        signals: TruthSignals {
            hub_wind_m_s: v(k, 11),
            mean_wind_m_s: v(k, 12),
            blade_wind_m_s: [v(k, 13), v(k, 14), v(k, 15)],
            tip_speed_ratio: v(k, 16),
            aero_torque_nm: v(k, 17),
            aero_power_w: v(k, 18),
            generator_power_w: v(k, 19),
            sensors: std::array::from_fn(|i| v(k, 20 + i)),
        },
        measured: std::array::from_fn(|i| v(k, 40 + i)),
        commands: Commands {
            generator_torque_ref_nm: v(k, 60),
            pitch_ref_deg: v(k, 61),
            region: if k % 3 == 0 {
                Region::FullLoad
            } else {
                Region::PartialLoad
            },
            converter_input_nm: v(k, 62),
            pitch_actuator_input_deg: [v(k, 63), v(k, 64), v(k, 65)],
            input_generator_speed_rad_s: v(k, 66),
            input_generator_power_w: v(k, 67),
            generator_torque_setpoint_nm: v(k, 68),
            pitch_setpoint_deg: [v(k, 69), v(k, 80), v(k, 81)],
        },
        faults: scenario
            .faults
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let severity = f.window.severity(time_s);
                FaultValue {
                    active: severity > 0.0,
                    severity,
                    magnitude: severity * v(k, 70 + i),
                }
            })
            .collect(),
    }
}

fn write_mcap(scenario: &Scenario, n: u64) -> Vec<u8> {
    let mut w = McapRunWriter::new(Cursor::new(Vec::new()), scenario).unwrap();
    for k in 0..n {
        w.write_sample(&sample(k, scenario)).unwrap();
    }
    w.finish().unwrap().into_inner()
}

/// A decoded field value.
#[derive(Debug, Clone, PartialEq)]
enum V {
    F(f64),
    B(bool),
    U8(u8),
    U32(u32),
    S(String),
}

type Decoded = BTreeMap<String, Vec<V>>;

/// Decodes `data` by the ros2msg schema the file carries for its channel (so the test checks
/// that the bytes follow the published schema, not the writer's own idea of it), checking that
/// the payload ends where the schema does.
fn decode(schema: &mcap::Schema, data: &[u8]) -> Decoded {
    assert_eq!(schema.encoding, "ros2msg");
    let def = MessageDef::parse(&schema.name, std::str::from_utf8(&schema.data).unwrap()).unwrap();
    let mut r = CdrReader::new(data).unwrap();
    let mut out = Decoded::new();
    for f in &def.fields {
        let values = (0..f.array_len.unwrap_or(1))
            .map(|_| match f.ty {
                FieldType::Float64 => V::F(r.f64(&f.name).unwrap()),
                FieldType::Bool => V::B(r.bool(&f.name).unwrap()),
                FieldType::Uint8 => V::U8(r.u8(&f.name).unwrap()),
                FieldType::Uint32 => V::U32(r.u32(&f.name).unwrap()),
                FieldType::String => V::S(r.string(&f.name).unwrap().to_string()),
                other => panic!("{}: a recording has no {other:?} field", f.name),
            })
            .collect();
        assert!(out.insert(f.name.clone(), values).is_none());
    }
    assert_eq!(
        r.position(),
        r.body().len(),
        "{}: trailing bytes",
        schema.name
    );
    out
}

fn f(x: f64) -> Vec<V> {
    vec![V::F(x)]
}

fn fs(xs: &[f64]) -> Vec<V> {
    xs.iter().map(|&x| V::F(x)).collect()
}

fn put_sensors(m: &mut Decoded, prefix: &str, values: &[f64; SENSOR_COUNT]) {
    for s in SensorId::ALL {
        m.insert(format!("{prefix}{}", s.name()), f(values[s.index()]));
    }
}

/// The message each topic should carry for `s`, built independently of the writer.
fn expected(topic: &str, s: &Sample) -> Decoded {
    let t = &s.truth;
    let g = &s.signals;
    let c = &s.commands;
    let mut m = Decoded::new();
    m.insert("time_s".into(), f(s.time_s));
    match topic {
        "/truth/state" => {
            m.insert("rotor_speed_rad_s".into(), f(t.rotor_speed_rad_s));
            m.insert("generator_speed_rad_s".into(), f(t.generator_speed_rad_s));
            m.insert("torsion_angle_rad".into(), f(t.torsion_angle_rad));
            m.insert("pitch_deg".into(), fs(&t.pitch_deg));
            m.insert("pitch_rate_deg_s".into(), fs(&t.pitch_rate_deg_s));
            m.insert("generator_torque_nm".into(), f(t.generator_torque_nm));
            m.insert("azimuth_rad".into(), f(t.azimuth_rad));
        }
        "/truth/signals" => {
            m.insert("hub_wind_m_s".into(), f(g.hub_wind_m_s));
            m.insert("mean_wind_m_s".into(), f(g.mean_wind_m_s));
            m.insert("blade_wind_m_s".into(), fs(&g.blade_wind_m_s));
            m.insert("tip_speed_ratio".into(), f(g.tip_speed_ratio));
            m.insert("aero_torque_nm".into(), f(g.aero_torque_nm));
            m.insert("aero_power_w".into(), f(g.aero_power_w));
            m.insert("generator_power_w".into(), f(g.generator_power_w));
            put_sensors(&mut m, "true_", &g.sensors);
        }
        "/sensors/measured" => put_sensors(&mut m, "", &s.measured),
        "/controller/commands" => {
            m.insert(
                "generator_torque_ref_nm".into(),
                f(c.generator_torque_ref_nm),
            );
            m.insert("pitch_ref_deg".into(), f(c.pitch_ref_deg));
            m.insert(
                "region".into(),
                vec![V::U8(match c.region {
                    Region::PartialLoad => 0,
                    Region::FullLoad => 1,
                })],
            );
            m.insert("converter_input_nm".into(), f(c.converter_input_nm));
            m.insert(
                "pitch_actuator_input_deg".into(),
                fs(&c.pitch_actuator_input_deg),
            );
            m.insert(
                "input_generator_speed_rad_s".into(),
                f(c.input_generator_speed_rad_s),
            );
            m.insert(
                "input_generator_power_w".into(),
                f(c.input_generator_power_w),
            );
            m.insert(
                "generator_torque_setpoint_nm".into(),
                f(c.generator_torque_setpoint_nm),
            );
            m.insert("pitch_setpoint_deg".into(), fs(&c.pitch_setpoint_deg));
        }
        "/faults/truth" => {
            if !s.faults.is_empty() {
                m.insert(
                    "active".into(),
                    s.faults.iter().map(|x| V::B(x.active)).collect(),
                );
                m.insert(
                    "severity".into(),
                    s.faults.iter().map(|x| V::F(x.severity)).collect(),
                );
                m.insert(
                    "magnitude".into(),
                    s.faults.iter().map(|x| V::F(x.magnitude)).collect(),
                );
            }
        }
        other => panic!("unexpected topic {other}"),
    }
    m
}

/// The `/faults/declared` message of a file.
fn declared(bytes: &[u8]) -> Decoded {
    let mut found = Vec::new();
    for message in mcap::MessageStream::new(bytes).unwrap() {
        let message = message.unwrap();
        if message.channel.topic == "/faults/declared" {
            assert_eq!(message.log_time, 0);
            found.push(decode(
                message.channel.schema.as_ref().unwrap(),
                &message.data,
            ));
        }
    }
    assert_eq!(found.len(), 1, "one /faults/declared message");
    found.remove(0)
}

fn strings(values: &[V]) -> Vec<&str> {
    values
        .iter()
        .map(|v| match v {
            V::S(s) => s.as_str(),
            other => panic!("not a string: {other:?}"),
        })
        .collect()
}

#[test]
fn output_mcap_round_trip() {
    let scenario = scenario(two_faults());
    let n = 60;
    let bytes = write_mcap(&scenario, n);

    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut active_seen = BTreeSet::new();
    let samples = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic != "/faults/declared");
    for (i, message) in samples.enumerate() {
        let k = i as u64 / 5;
        let topic = message.channel.topic.clone();
        assert_eq!(topic, TOPICS[i % 5], "messages of a sample in topic order");
        assert_eq!(message.channel.message_encoding, "cdr");
        let schema = message.channel.schema.as_ref().unwrap();
        assert_eq!(message.log_time, k * 10_000_000);
        assert_eq!(message.publish_time, message.log_time);
        assert_eq!(message.sequence, k as u32);

        let s = sample(k, &scenario);
        let got = decode(schema, &message.data);
        // Exact: CDR carries the f64 bits.
        assert_eq!(got, expected(&topic, &s), "{topic} #{k}");
        if topic == "/faults/truth" {
            for (j, a) in got["active"].iter().enumerate() {
                if *a == V::B(true) {
                    active_seen.insert(j);
                }
            }
        }
        *counts.entry(topic).or_default() += 1;
    }
    assert_eq!(counts.len(), 5);
    assert!(counts.values().all(|&c| c == n), "{counts:?}");
    assert_eq!(active_seen.len(), 2, "both faults become active");

    let d = declared(&bytes);
    assert_eq!(d["count"], vec![V::U32(2)]);
    let names: Vec<&str> = scenario.faults.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(strings(&d["name"]), names);
    assert_eq!(strings(&d["kind"]), ["sensor_fixed", "actuator_offset"]);
    assert_eq!(strings(&d["target"]), ["generator_speed_m1", "pitch2"]);
    assert_eq!(strings(&d["unit"]), ["rad/s", "deg"]);

    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 5 * n + 1);
    assert_eq!(stats.channel_count, 6);
    assert_eq!(stats.schema_count, 6);
    assert_eq!(stats.message_start_time, 0);
    assert_eq!(stats.message_end_time, (n - 1) * 10_000_000);
    let topics: BTreeSet<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    let mut all_topics: BTreeSet<&str> = TOPICS.into_iter().collect();
    all_topics.insert("/faults/declared");
    assert_eq!(topics, all_topics);
    for channel in summary.channels.values() {
        let expected = if channel.topic == "/faults/declared" {
            1
        } else {
            n
        };
        assert_eq!(stats.channel_message_counts[&channel.id], expected);
    }

    assert_eq!(summary.metadata_indexes.len(), 1);
    let metadata = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
    assert_eq!(metadata.name, "scenario");
    let m = &metadata.metadata;
    assert_eq!(m["name"], "unit");
    assert_eq!(m["description"], scenario.description);
    assert_eq!(m["seed"], "42");
    assert_eq!(m["duration_s"], "1");
    assert_eq!(m["sample_time_s"], "0.01");
    assert_eq!(m["plant_step_s"], "0.002");
    assert_eq!(m["fault_count"], "2");
    assert_eq!(m["synth_version"], env!("CARGO_PKG_VERSION"));

    assert_eq!(summary.attachment_indexes.len(), 1);
    let attachment = mcap::read::attachment(&bytes, &summary.attachment_indexes[0]).unwrap();
    assert_eq!(attachment.name, "scenario.toml");
    assert_eq!(attachment.media_type, "application/toml");
    assert_eq!(&attachment.data[..], scenario.source_text.as_bytes());

    // Header: profile "" and library "synth <version>".
    let header = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    match header {
        mcap::records::Record::Header(h) => {
            assert_eq!(h.profile, "");
            assert_eq!(h.library, format!("synth {}", env!("CARGO_PKG_VERSION")));
        }
        other => panic!("first record is {other:?}"),
    }
    // zstd chunks.
    assert!(!summary.chunk_indexes.is_empty());
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );
}

#[test]
fn output_mcap_is_deterministic() {
    // Enough samples for several chunks (compressed on zstd's worker thread).
    let scenario = scenario(two_faults());
    let n = 30_000;
    let a = write_mcap(&scenario, n);
    let b = write_mcap(&scenario, n);
    assert_eq!(a.len(), b.len());
    assert!(a == b, "two writes of the same run differ");
    let summary = mcap::Summary::read(&a).unwrap().unwrap();
    assert!(
        summary.chunk_indexes.len() >= 2,
        "{}",
        summary.chunk_indexes.len()
    );
    let mut count = 0u64;
    for (i, message) in mcap::MessageStream::new(&a).unwrap().skip(1).enumerate() {
        assert_eq!(message.unwrap().log_time, (i as u64 / 5) * 10_000_000);
        count += 1;
    }
    assert_eq!(count, 5 * n);
}

#[test]
fn output_mcap_schemas_describe_the_messages() {
    let scenario = scenario(two_faults());
    let bytes = write_mcap(&scenario, 30);
    let mut checked = BTreeSet::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let schema = message.channel.schema.as_ref().unwrap();
        assert!(schema.name.starts_with("synth/msg/"), "{}", schema.name);
        let text = std::str::from_utf8(&schema.data).unwrap();
        let def = MessageDef::parse(&schema.name, text).unwrap();
        assert!(
            !def.description.is_empty(),
            "{} has a description",
            schema.name
        );
        for field in &def.fields {
            assert!(
                !field.comment.is_empty(),
                "{}.{} has a description",
                schema.name,
                field.name
            );
            if field.ty == FieldType::Float64 {
                // Units in brackets at the end of numeric descriptions.
                assert!(
                    field.comment.ends_with(']'),
                    "{}.{}",
                    schema.name,
                    field.name
                );
            }
        }
        if message.channel.topic != "/faults/declared" {
            // Per-sample messages have a fixed layout, which their payload fills exactly.
            let layout = def.layout().unwrap();
            assert_eq!(message.data.len(), 4 + layout.size(), "{}", schema.name);
        }
        // Every schema field decodes (the decoder checks the payload ends with the schema).
        let got = decode(schema, &message.data);
        assert_eq!(got.len(), def.fields.len());
        checked.insert(message.channel.topic.clone());
    }
    assert_eq!(checked.len(), 6);
}

#[test]
fn output_mcap_without_faults_has_every_topic() {
    let scenario = scenario(Vec::new());
    let bytes = write_mcap(&scenario, 10);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.channels.len(), 6);
    let stats = summary.stats.unwrap();
    assert_eq!(stats.message_count, 51);
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        if message.channel.topic == "/faults/truth" {
            let got = decode(message.channel.schema.as_ref().unwrap(), &message.data);
            assert_eq!(got.keys().collect::<Vec<_>>(), ["time_s"]);
        }
    }
    assert_eq!(declared(&bytes)["count"], vec![V::U32(0)]);
}

#[test]
fn output_mcap_fault_labels_for_every_kind() {
    let window = FaultWindow {
        start_s: 0.0,
        end_s: 1.0,
        ramp_s: 0.0,
    };
    let kinds = [
        (
            FaultKind::Sensor {
                sensor: SensorId::WindSpeed,
                mode: SensorFault::Gain(1.2),
            },
            ("sensor_gain", "wind_speed", "m/s"),
        ),
        (
            FaultKind::Sensor {
                sensor: SensorId::GeneratorTorque,
                mode: SensorFault::Offset(100.0),
            },
            ("sensor_offset", "generator_torque", "N*m"),
        ),
        (
            FaultKind::Sensor {
                sensor: SensorId::Pitch3Sensor2,
                mode: SensorFault::Drift { rate_per_s: 0.1 },
            },
            ("sensor_drift", "pitch3_m2", "deg"),
        ),
        (
            FaultKind::Actuator {
                actuator: ActuatorId::GeneratorTorque,
                mode: ActuatorFault::LossOfEffectiveness { loss: 0.5 },
            },
            ("actuator_loss", "generator_torque", "N*m"),
        ),
        (
            FaultKind::PitchDynamics {
                blade: 3,
                natural_frequency_rad_s: 5.73,
                damping_ratio: 0.45,
            },
            ("pitch_dynamics", "pitch3", "rad/s"),
        ),
        (
            FaultKind::DriveTrainEfficiency { efficiency: 0.95 },
            ("drivetrain_efficiency", "drive_train", "1"),
        ),
    ];
    let faults = kinds
        .iter()
        .enumerate()
        .map(|(i, (kind, _))| FaultSpec {
            name: format!("f{i}"),
            window,
            kind: *kind,
        })
        .collect();
    let scenario = scenario(faults);
    let bytes = write_mcap(&scenario, 1);
    let d = declared(&bytes);
    assert_eq!(d["count"], vec![V::U32(kinds.len() as u32)]);
    for (i, (_, (kind, target, unit))) in kinds.iter().enumerate() {
        assert_eq!(strings(&d["name"])[i], format!("f{i}"));
        assert_eq!(strings(&d["kind"])[i], *kind);
        assert_eq!(strings(&d["target"])[i], *target);
        assert_eq!(strings(&d["unit"])[i], *unit);
    }
}

#[test]
fn output_writers_reject_a_wrong_fault_count() {
    let scenario = scenario(two_faults());
    let mut s = sample(0, &scenario);
    s.faults.pop();
    let mut mcap = McapRunWriter::new(Cursor::new(Vec::new()), &scenario).unwrap();
    let mut csv = CsvRunWriter::new(Vec::new(), &scenario).unwrap();
    let writers: [&mut dyn RunWriter; 2] = [&mut mcap, &mut csv];
    for w in writers {
        assert!(matches!(
            w.write_sample(&s),
            Err(OutputError::FaultCount {
                index: 0,
                expected: 2,
                found: 1
            })
        ));
    }
}

fn write_csv(scenario: &Scenario, samples: &[Sample]) -> String {
    let mut w = CsvRunWriter::new(Vec::new(), scenario).unwrap();
    for s in samples {
        w.write_sample(s).unwrap();
    }
    String::from_utf8(w.finish().unwrap()).unwrap()
}

#[test]
fn output_csv_layout_and_round_trip() {
    let scenario = scenario(two_faults());
    let mut samples: Vec<Sample> = (0..40).map(|k| sample(k, &scenario)).collect();
    // Awkward values must come back exactly.
    let awkward = [0.1 + 0.2, 1e-20, -1.2345678901234567e10, 5e-324, f64::MAX];
    for (s, x) in samples.iter_mut().zip(awkward) {
        s.measured[SensorId::RotorSpeed1.index()] = x;
    }
    let text = write_csv(&scenario, &samples);
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), samples.len());
    assert!(rows.iter().all(|r| r.len() == header.len()));
    assert_eq!(
        header,
        CsvRunWriter::<Vec<u8>>::columns(&scenario)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>()
    );
    // 1 + 11 truth + 9 signals + 13 true + 13 measured + 13 commands + 3 per fault.
    assert_eq!(header.len(), 1 + 11 + 9 + 13 + 13 + 13 + 3 * 2);
    let unique: BTreeSet<&&str> = header.iter().collect();
    assert_eq!(unique.len(), header.len(), "column names are unique");

    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    assert_eq!(col("time_s[s]"), 0);
    let rotor = col("measured.rotor_speed_m1[rad/s]");
    let pitch2 = col("truth.pitch_deg.2[deg]");
    let true_power = col("true.generator_power[W]");
    let region = col("commands.region");
    let actuator3 = col("commands.pitch_actuator_input_deg.3[deg]");
    let speed_input = col("commands.input_generator_speed_rad_s[rad/s]");
    let power_input = col("commands.input_generator_power_w[W]");
    let torque_setpoint = col("commands.generator_torque_setpoint_nm[N*m]");
    let pitch_setpoint = [
        col("commands.pitch_setpoint_deg.1[deg]"),
        col("commands.pitch_setpoint_deg.2[deg]"),
        col("commands.pitch_setpoint_deg.3[deg]"),
    ];
    let active = col("fault.pitch2_offset.active");
    let magnitude = col("fault.gen_speed_stuck.magnitude[rad/s]");
    col("fault.pitch2_offset.magnitude[deg]");
    col("fault.pitch2_offset.severity[1]");
    col("signals.tip_speed_ratio[1]");
    col("signals.blade_wind_m_s.3[m/s]");
    for (s, row) in samples.iter().zip(&rows) {
        let num = |i: usize| row[i].parse::<f64>().unwrap();
        assert_eq!(num(0).to_bits(), s.time_s.to_bits());
        assert_eq!(num(rotor).to_bits(), s.measured[1].to_bits());
        assert_eq!(num(pitch2).to_bits(), s.truth.pitch_deg[1].to_bits());
        assert_eq!(
            num(true_power).to_bits(),
            s.signals.sensors[SensorId::GeneratorPower.index()].to_bits()
        );
        assert_eq!(
            num(actuator3).to_bits(),
            s.commands.pitch_actuator_input_deg[2].to_bits()
        );
        let c = &s.commands;
        assert_eq!(
            num(speed_input).to_bits(),
            c.input_generator_speed_rad_s.to_bits()
        );
        assert_eq!(
            num(power_input).to_bits(),
            c.input_generator_power_w.to_bits()
        );
        assert_eq!(
            num(torque_setpoint).to_bits(),
            c.generator_torque_setpoint_nm.to_bits()
        );
        for (i, x) in pitch_setpoint.into_iter().zip(c.pitch_setpoint_deg) {
            assert_eq!(num(i).to_bits(), x.to_bits());
        }
        let expected_region = match s.commands.region {
            Region::PartialLoad => "0",
            Region::FullLoad => "1",
        };
        assert_eq!(row[region], expected_region);
        assert_eq!(row[active], if s.faults[1].active { "1" } else { "0" });
        assert_eq!(num(magnitude).to_bits(), s.faults[0].magnitude.to_bits());
    }
    // Every value of the first row parses as a number.
    assert!(rows[0].iter().all(|x| x.parse::<f64>().is_ok()));
}

#[test]
fn output_csv_quotes_awkward_fault_names() {
    let mut faults = two_faults();
    faults[0].name = "a,\"b\"".to_string();
    let scenario = scenario(faults);
    let text = write_csv(&scenario, &[]);
    assert!(text.contains(r#","fault.a,""b"".active","#), "{text}");
}

#[test]
fn output_pending_file_commit_makes_the_file_appear() {
    use std::io::Write;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    std::fs::write(&path, b"old").unwrap();

    let scenario = scenario(two_faults());
    let mut pending = PendingFile::create(&path).unwrap();
    assert!(
        pending
            .temp_path()
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with(".run.mcap.partial-")
    );
    pending.file().write_all(b"").unwrap();
    let mut w = McapRunWriter::new(pending, &scenario).unwrap();
    for k in 0..20 {
        w.write_sample(&sample(k, &scenario)).unwrap();
    }
    let pending = w.finish().unwrap();
    // Still the old file under the final name until the commit.
    assert_eq!(std::fs::read(&path).unwrap(), b"old");
    pending.commit().unwrap();

    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(bytes, write_mcap(&scenario, 20));
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["run.mcap"], "no temporary file left");
}

#[test]
fn output_pending_file_dropped_leaves_nothing() {
    use std::io::Write;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.csv");
    {
        let mut pending = PendingFile::create(&path).unwrap();
        pending.write_all(b"time_s[s]\n0\n").unwrap();
        assert!(pending.temp_path().exists());
        assert_eq!(pending.final_path(), path);
    }
    assert!(!path.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn output_pending_file_rejects_a_path_without_file_name() {
    let e = PendingFile::create(std::path::Path::new("/")).unwrap_err();
    assert!(e.to_string().starts_with('/'), "{e}");
}
