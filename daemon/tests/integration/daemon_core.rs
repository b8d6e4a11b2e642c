//! The daemon's logic against an in-process bus: a whole `thesis` recording sent as frames
//! reproduces `fdid analyze` exactly; stale and missing inputs give the pass-through with the
//! reason on the bus; malformed frames are counted and change nothing; a flood of unrelated
//! frames does not delay the outputs by a sample.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::time::Duration;

use fdid::analyze::recording::{RecordedSample, Recording};
use fdid::analyze::run::{AnalyzeOptions, analyze_recording};
use fdid::config::{Config, SignalRef};
use fdid::run::{Core, IoTiming, NoEvents, Setup, serve};
use fdid_can::Frame;
use fdid_can::{MemoryBus, MemoryConnector};
use fdid_dbc::Dbc;
use logformat::{CdrReader, FieldType, MessageDef};

use crate::common::{SIGMA, config, root};

const STEP_NS: u64 = 10_000_000;

fn core(dir: &Path, extra: &str) -> Core {
    Core::new(Setup::load(config(dir, extra)).unwrap()).unwrap()
}

/// The value of input `name` in a sample.
fn input_value(s: &RecordedSample, name: &str) -> f64 {
    match name {
        "generator_torque_ref" => s.commands.generator_torque_ref_nm,
        "pitch_ref" => s.commands.pitch_ref_deg,
        other => s.sensors.get(other).unwrap(),
    }
}

/// The input frames of one sample, encoded with the DBC as the turbine would send them.
fn input_frames(
    dbc: &Dbc,
    inputs: &[(String, SignalRef)],
    s: &RecordedSample,
    counter: u8,
) -> Vec<Frame> {
    let mut by_message: BTreeMap<&str, Vec<(&str, &str)>> = BTreeMap::new();
    for (name, r) in inputs {
        by_message
            .entry(r.message.as_str())
            .or_default()
            .push((name, r.signal.as_str()));
    }
    by_message
        .into_iter()
        .map(|(message, signals)| {
            let m = dbc.message(message).unwrap();
            let mut values = vec![0.0; m.signals().len()];
            for (name, signal) in signals {
                let v = input_value(s, name);
                let sig = &m.signals()[m.signal_index(signal).unwrap()];
                values[m.signal_index(signal).unwrap()] = v.clamp(sig.min, sig.max);
            }
            let mut data = [0_u8; 8];
            let dlc = m.encode(&values, counter, &mut data).unwrap();
            Frame::classic(m.id, m.extended, &data[..dlc])
        })
        .collect()
}

/// The sample as the daemon decodes it from `frames`.
fn decoded(
    dbc: &Dbc,
    inputs: &[(String, SignalRef)],
    frames: &[Frame],
    like: &RecordedSample,
) -> RecordedSample {
    let mut s = like.clone();
    for f in frames {
        let m = dbc.message_by_id(f.id, false).unwrap();
        let mut values = vec![0.0; m.signals().len()];
        m.decode(f.payload(), &mut values).unwrap();
        for (name, r) in inputs {
            if r.message == m.name {
                let v = values[m.signal_index(&r.signal).unwrap()];
                match name.as_str() {
                    "generator_torque_ref" => s.commands.generator_torque_ref_nm = v,
                    "pitch_ref" => s.commands.pitch_ref_deg = v,
                    "wind_speed" => s.sensors.wind_speed = v,
                    "rotor_speed_m1" => s.sensors.rotor_speed_m1 = v,
                    "rotor_speed_m2" => s.sensors.rotor_speed_m2 = v,
                    "generator_speed_m1" => s.sensors.generator_speed_m1 = v,
                    "generator_speed_m2" => s.sensors.generator_speed_m2 = v,
                    "generator_torque" => s.sensors.generator_torque = v,
                    "generator_power" => s.sensors.generator_power = v,
                    "pitch1_m1" => s.sensors.pitch1_m1 = v,
                    "pitch1_m2" => s.sensors.pitch1_m2 = v,
                    "pitch2_m1" => s.sensors.pitch2_m1 = v,
                    "pitch2_m2" => s.sensors.pitch2_m2 = v,
                    "pitch3_m1" => s.sensors.pitch3_m1 = v,
                    "pitch3_m2" => s.sensors.pitch3_m2 = v,
                    other => panic!("unmapped input {other}"),
                }
            }
        }
    }
    s
}

fn thesis_recording(duration_s: Option<f64>) -> Recording {
    let mut scenario = synth::scenario::builtin::resolve("thesis").unwrap();
    if let Some(d) = duration_s {
        scenario.duration_s = d;
    }
    let mut w = synth::output::McapRunWriter::new(Cursor::new(Vec::new()), &scenario).unwrap();
    // The whole run is simulated once per build and shared with the other test binaries.
    let run = synth::fixture::samples(&scenario).unwrap_or_else(|e| panic!("{e}"));
    for s in run {
        w.write_sample(s).unwrap();
    }
    Recording::from_bytes(&w.finish().unwrap().into_inner(), "thesis").unwrap()
}

/// Every message of `topic` in an estimates file, as (field name → value) with bools as 0/1.
fn topic_values(bytes: &[u8], topic: &str) -> Vec<BTreeMap<String, f64>> {
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != topic {
            continue;
        }
        let schema = m.channel.schema.as_ref().unwrap();
        let def =
            MessageDef::parse(&schema.name, std::str::from_utf8(&schema.data).unwrap()).unwrap();
        let mut r = CdrReader::new(&m.data).unwrap();
        let mut values = BTreeMap::new();
        for f in &def.fields {
            let v = match f.ty {
                FieldType::Float64 => r.f64(&f.name).unwrap(),
                FieldType::Bool => f64::from(u8::from(r.bool(&f.name).unwrap())),
                FieldType::Uint8 => f64::from(r.u8(&f.name).unwrap()),
                other => panic!("{other:?}"),
            };
            values.insert(f.name.clone(), v);
        }
        out.push(values);
    }
    out
}

#[test]
fn daemon_reproduces_fdid_analyze_on_the_whole_thesis_recording() {
    let dir = tempfile::tempdir().unwrap();
    // As the analysis: the plant received the controller's own command.
    let cfg = config(dir.path(), "\n[engine]\nplant_receives = \"raw\"\n");
    let ins = crate::common::inputs(&cfg);
    let dbc = Dbc::load(&cfg.files.dbc).unwrap();
    let mut core = Core::new(Setup::load(cfg.clone()).unwrap()).unwrap();
    let recording = thesis_recording(None);

    // The daemon sees the inputs through the DBC (quantised); the analysis gets the same values.
    let mut quantised = recording.clone();
    let mut daemon_steps = Vec::with_capacity(recording.samples.len());
    for (k, s) in recording.samples.iter().enumerate() {
        let frames = input_frames(&dbc, &ins, s, (k % 16) as u8);
        quantised.samples[k] = decoded(&dbc, &ins, &frames, s);
        let t0 = k as u64 * STEP_NS;
        let mut stepped = 0;
        for (i, f) in frames.iter().enumerate() {
            if core.on_frame(f, t0 + i as u64 * 10_000) {
                stepped += 1;
            }
        }
        assert_eq!(
            stepped, 1,
            "sample {k}: one step when its last frame arrives"
        );
        let out: Vec<Frame> = core.take_output().collect();
        assert_eq!(
            out.len(),
            5,
            "sample {k}: five output frames right after the step"
        );
        let r = core.last_report().unwrap();
        assert!(!r.stale, "sample {k}");
        daemon_steps.push(r.step.clone());
    }
    let c = core.counters();
    assert_eq!(c.steps, recording.samples.len() as u64);
    assert_eq!(
        (c.malformed, c.counter_jumps, c.unknown_ids, c.stale_ticks),
        (0, 0, 0, 0)
    );

    let out = dir.path().join("estimates.mcap");
    let r = root();
    let options = AnalyzeOptions {
        input: PathBuf::from("in-memory"),
        model: r.join("examples/turbine-ts-model.toml"),
        gains: r.join("examples/turbine-gains.toml"),
        plant: None,
        out: Some(out.clone()),
        config: None,
        calibration: Vec::new(),
        diagnosis: None,
        alarm_sigma: Some(SIGMA.to_vec()),
        settling_s: 10.0,
        fault_filter_s: Some(1.0),
    };
    let model = estimation::Model::load(&options.model).unwrap();
    let text = std::fs::read_to_string(&options.gains).unwrap();
    let gains = estimation::gains_file::GainsFile::load_for(&text, "gains", &model).unwrap();
    let report = analyze_recording(&model, &gains, &quantised, SIGMA.to_vec(), &options).unwrap();
    assert!(report.scores.is_some());
    let bytes = std::fs::read(&out).unwrap();
    let faults = topic_values(&bytes, "/estimates/faults");
    let compensation = topic_values(&bytes, "/compensation");
    let alarms = topic_values(&bytes, "/alarms");
    assert_eq!(faults.len(), daemon_steps.len());
    let mut raised = 0;
    for (k, step) in daemon_steps.iter().enumerate() {
        let f: Vec<f64> = faults[k]
            .iter()
            .filter(|(n, _)| *n != "time_s")
            .map(|(_, v)| *v)
            .collect();
        // BTreeMap order: the field names sort as generator… < rotor…, the model order.
        assert_eq!(f, step.fault, "sample {k}: f̂ bit for bit");
        assert_eq!(
            compensation[k]["tau_g_ref_compensated_nm"].to_bits(),
            step.u_c[0].to_bits(),
            "sample {k}"
        );
        assert_eq!(compensation[k]["compensating"] == 1.0, step.compensating);
        let active: Vec<bool> = alarms[k]
            .iter()
            .filter(|(n, _)| n.ends_with("_active"))
            .map(|(_, v)| *v == 1.0)
            .collect();
        let daemon: Vec<bool> = step.alarms.iter().map(|a| a.active).collect();
        assert_eq!(active, daemon, "sample {k}: alarms");
        raised += usize::from(daemon.iter().any(|a| *a));
    }
    assert!(raised > 1000, "the faults raise alarms ({raised} samples)");
}

#[test]
fn daemon_diagnosis_on_the_bus_equals_the_analysis_on_the_benchmark_recording() {
    let dir = tempfile::tempdir().unwrap();
    let extra = format!(
        "\n[engine]\nplant_receives = \"raw\"\n{}",
        crate::common::shipped_diagnosis_section()
    );
    let cfg = config(dir.path(), &extra);
    let ins = crate::common::inputs(&cfg);
    let dbc = Dbc::load(&cfg.files.dbc).unwrap();
    let mut core = Core::new(Setup::load(cfg.clone()).unwrap()).unwrap();
    let recording = crate::common::recordings::builtin("benchmark", 1);
    let sigma = core.residual_sigma().unwrap();
    let names = estimation::diagnosis::COMPONENT_NAMES;
    let alarm_messages = [
        "Fdid_Diag_Alarms_1",
        "Fdid_Diag_Alarms_2",
        "Fdid_Diag_Alarms_3",
    ];
    let mut quantised = recording.clone();
    // Per sample, from the bus: the components alarmed (bits) and their classes.
    let mut bus = Vec::with_capacity(recording.samples.len());
    for (k, s) in recording.samples.iter().enumerate() {
        let frames = input_frames(&dbc, &ins, s, (k % 16) as u8);
        quantised.samples[k] = decoded(&dbc, &ins, &frames, s);
        for (i, f) in frames.iter().enumerate() {
            core.on_frame(f, k as u64 * STEP_NS + i as u64 * 10_000);
        }
        let out: Vec<Frame> = core.take_output().collect();
        // The log leaves the whitened residuals out: each is its residual over its scale times
        // its σ, bit for bit (what `/diagnosis/scales` and the residuals' schema give a reader).
        let d = core.last_report().unwrap().diagnosis.unwrap();
        for (r, s) in sigma.iter().enumerate() {
            let z = d.residuals[r] / (d.scales[r] * s);
            assert_eq!(
                z.to_bits(),
                d.whitened[r].to_bits(),
                "sample {k}, residual {r}"
            );
        }
        // Five frames, the bank's four, the corrected readings' sources, and each frame of
        // corrected readings while one of its readings is a substitute.
        let value_frames = [
            "Fdid_Corrected_Speed_M1",
            "Fdid_Corrected_Speed_M2",
            "Fdid_Corrected_Generator",
            "Fdid_Corrected_Pitch_M1",
            "Fdid_Corrected_Pitch_M2",
        ];
        let sent_values: Vec<&str> = value_frames
            .iter()
            .copied()
            .filter(|m| {
                let id = dbc.message(m).unwrap().id;
                out.iter().any(|f| f.id == id)
            })
            .collect();
        assert_eq!(out.len(), 10 + sent_values.len(), "sample {k}");
        let mut values = BTreeMap::new();
        for m in alarm_messages {
            values.extend(output(&dbc, &out, m));
        }
        // A sensor is substituted exactly while it is isolated; its corrected value is then
        // not its reading (a fault is there), and is its reading otherwise.
        let sources = output(&dbc, &out, "Fdid_Corrected_Sources");
        let readings = input_frames(&dbc, &ins, s, 0);
        let message_of = |signal: &str| {
            dbc.messages()
                .iter()
                .find(|m| m.signal_index(signal).is_some())
                .unwrap()
                .name
                .clone()
        };
        for (i, name) in estimation::diagnosis::SENSOR_NAMES.iter().enumerate() {
            let component = estimation::diagnosis::isolate::SENSOR_COMPONENT[i];
            let isolated = values[&format!("{}_active", names[component])] == 1.0;
            let substituted = sources[&format!("{name}_substituted")] == 1.0;
            let source = sources[&format!("{name}_source")];
            assert_eq!(
                substituted,
                isolated && source != 3.0,
                "sample {k}: {name} substituted {substituted}, isolated {isolated}, source {source}"
            );
            let signal = format!("{name}_corrected");
            let frame = message_of(&signal);
            assert_eq!(
                sent_values.contains(&frame.as_str()),
                estimation::diagnosis::SENSOR_NAMES.iter().any(|other| {
                    message_of(&format!("{other}_corrected")) == frame
                        && sources[&format!("{other}_substituted")] == 1.0
                }),
                "sample {k}: {frame} sent exactly while one of its readings is a substitute"
            );
            if !isolated {
                assert_eq!(source, 0.0, "sample {k}: {name}");
            }
            if !isolated && sent_values.contains(&frame.as_str()) {
                let corrected = output(&dbc, &out, &frame)[&signal];
                let reading = output(&dbc, &readings, &message_of(name))[*name];
                assert!(
                    (corrected - reading).abs() <= 1e-9 * reading.abs().max(1.0),
                    "sample {k}: {name} corrected {corrected} vs its reading {reading}"
                );
            }
        }
        let mut faulty: estimation::diagnosis::Components = 0;
        let mut classes = [0_u8; estimation::diagnosis::COMPONENT_COUNT];
        for (c, name) in names.iter().enumerate() {
            if values[&format!("{name}_active")] == 1.0 {
                faulty |= 1 << c;
                assert_eq!(values[&format!("{name}_severity")], 2.0, "sample {k}");
            }
            classes[c] = values[&format!("{name}_class")] as u8;
        }
        bus.push((faulty, classes));
    }
    assert_eq!(core.counters().stale_ticks, 0);
    let config = fdid::analyze::run::diagnosis_of_config(&root().join("examples/fdid.toml"), 0.01)
        .unwrap()
        .unwrap();
    let series = fdid::analyze::diagnosis::run_bank(
        &config,
        &fdid::analyze::run::plant_of_config(&root().join("examples/fdid.toml")).unwrap(),
        &quantised,
    )
    .unwrap();
    let mut alarmed: estimation::diagnosis::Components = 0;
    for (k, (faulty, classes)) in bus.iter().enumerate() {
        assert_eq!(
            *faulty, series.faulty[k],
            "sample {k}: alarms on the bus vs analysis"
        );
        if let Some(estimates) = series.estimates_at(k) {
            for (c, (class, _, _)) in estimates.iter().enumerate() {
                if faulty & (1 << c) != 0 {
                    assert_eq!(
                        classes[c],
                        class.code(),
                        "sample {k}: class of {}",
                        names[c]
                    );
                }
            }
        }
        alarmed |= faulty;
    }
    // The benchmark's faults 1–8 name eight different components.
    let count = (0..names.len()).filter(|c| alarmed & (1 << c) != 0).count();
    assert!(count >= 8, "components alarmed: {count}");
    let score = fdid::analyze::diagnosis::score(&quantised, &series);
    assert!(score.false_alarms.is_empty(), "{:?}", score.false_alarms);
}

/// Decodes the output frame of `message` among `frames`.
fn output(dbc: &Dbc, frames: &[Frame], message: &str) -> BTreeMap<String, f64> {
    let m = dbc.message(message).unwrap();
    let f = frames
        .iter()
        .find(|f| f.id == m.id)
        .unwrap_or_else(|| panic!("no {message} frame in {frames:?}"));
    let mut values = vec![0.0; m.signals().len()];
    m.decode(f.payload(), &mut values).unwrap();
    m.signals()
        .iter()
        .map(|s| s.name.clone())
        .zip(values)
        .collect()
}

/// A core that ran the first 30 s of the thesis recording (so that the engine compensates),
/// with what feeding it more needs: the bus inputs, the DBC and the recording.
fn settled_core(dir: &Path) -> (Vec<(String, SignalRef)>, Dbc, Core, Recording) {
    let cfg = config(dir, "");
    let ins = crate::common::inputs(&cfg);
    let dbc = Dbc::load(&cfg.files.dbc).unwrap();
    let mut core = core(dir, "");
    let recording = thesis_recording(Some(60.0));
    for (k, s) in recording.samples[..SETTLED].iter().enumerate() {
        for (i, f) in input_frames(&dbc, &ins, s, (k % 16) as u8)
            .iter()
            .enumerate()
        {
            core.on_frame(f, k as u64 * STEP_NS + i as u64 * 10_000);
        }
        core.take_output().for_each(drop);
    }
    (ins, dbc, core, recording)
}

/// Samples [`settled_core`] runs.
const SETTLED: usize = 3000;

#[test]
fn daemon_rides_through_a_stale_tick_passes_through_on_silence_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let (ins, dbc, mut core, recording) = settled_core(dir.path());
    let k = SETTLED;
    assert_eq!(core.state(), fdid::run::DaemonState::Compensating);
    let held = core.last_report().unwrap().step.applied[0];

    // Sample k loses its pitch frame: the deadline cuts the tick, the step is stale, and the
    // last correction is held through it (compensation.stale_hold_ms, 100 ms by default).
    let s = &recording.samples[k];
    let frames = input_frames(&dbc, &ins, s, (k % 16) as u8);
    let pitch_id = dbc.message("Sensors_Pitch_M2").unwrap().id;
    let t0 = k as u64 * STEP_NS;
    for f in frames.iter().filter(|f| f.id != pitch_id) {
        assert!(!core.on_frame(f, t0));
    }
    assert!(!core.on_clock(t0 + 4_000_000), "before the 5 ms deadline");
    assert!(core.on_clock(t0 + 5_000_000), "at the deadline");
    let out: Vec<Frame> = core.take_output().collect();
    let status = output(&dbc, &out, "Fdid_Status");
    assert_eq!(status["reason_input_stale"], 1.0, "{status:?}");
    assert_eq!(status["state"], 1.0, "still compensating: {status:?}");
    let report = core.last_report().unwrap();
    assert!(report.step.riding_through);
    assert_eq!(report.step.applied[0], held, "the correction is held");
    let commands = output(&dbc, &out, "Fdid_Commands");
    let raw = input_frames(&dbc, &ins, s, 0);
    let sent = decoded(&dbc, &ins, &raw, s).commands;
    assert!(
        (commands["generator_torque_ref_compensated"] - (sent.generator_torque_ref_nm - held))
            .abs()
            <= 0.005 + 1e-9,
        "the held correction is applied: {commands:?} vs {sent:?} − {held}"
    );
    assert_eq!(core.counters().stale_ticks, 1);

    // Then the bus goes silent: after the input timeout, pass-through at once, and the
    // status says why.
    let silent_from = t0 + 5_000_000;
    assert!(!core.on_clock(silent_from + 49_000_000));
    assert!(core.on_clock(silent_from + 50_000_000));
    let out: Vec<Frame> = core.take_output().collect();
    let status = output(&dbc, &out, "Fdid_Status");
    assert_eq!(
        (
            status["reason_input_silent"],
            status["reason_input_stale"],
            status["state"]
        ),
        (1.0, 0.0, 2.0),
        "{status:?}"
    );
    assert_eq!(core.counters().stale_ticks, 2);
    // The deadline the loop sleeps to is the next timeout.
    assert_eq!(core.next_deadline(), Some(silent_from + 100_000_000));
}

#[test]
fn daemon_passes_through_when_a_frame_stays_missing_longer_than_the_hold() {
    let dir = tempfile::tempdir().unwrap();
    let (ins, dbc, mut core, recording) = settled_core(dir.path());
    let pitch_id = dbc.message("Sensors_Pitch_M2").unwrap().id;
    let mut states = Vec::new();
    // From here on, the second pitch frame is gone for good.
    for k in SETTLED..SETTLED + 20 {
        let s = &recording.samples[k];
        let t0 = k as u64 * STEP_NS;
        for f in input_frames(&dbc, &ins, s, (k % 16) as u8)
            .iter()
            .filter(|f| f.id != pitch_id)
        {
            core.on_frame(f, t0);
        }
        core.on_clock(t0 + 5_000_000);
        core.take_output().for_each(drop);
        states.push(core.state());
    }
    use fdid::run::DaemonState::{Compensating, PassThrough};
    // The default hold is 100 ms: ten stale samples ride through, the eleventh passes through.
    assert_eq!(&states[..10], &[Compensating; 10]);
    assert!(states[10..].iter().all(|&s| s == PassThrough), "{states:?}");
    assert!(
        core.last_report()
            .unwrap()
            .step
            .pass_through
            .contains(estimation::runtime::compensation::HealthIssue::InputStale)
    );
}

#[test]
fn daemon_counts_malformed_frames_and_keeps_going() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), "");
    let ins = crate::common::inputs(&cfg);
    let dbc = Dbc::load(&cfg.files.dbc).unwrap();
    let mut core = core(dir.path(), "");
    let recording = thesis_recording(Some(2.0));
    let s = &recording.samples[100];
    let frames = input_frames(&dbc, &ins, s, 3);
    let good = frames[0];

    let mut short = good;
    short.len = 5;
    let mut bad_checksum = good;
    bad_checksum.data[7] ^= 0x55;
    let unknown = Frame::new(0x7ff, &[1, 2, 3]);
    let error = Frame {
        error: true,
        id: 0x40,
        ..Frame::default()
    };
    for f in [short, bad_checksum, unknown, error] {
        assert!(!core.on_frame(&f, 0));
    }
    let c = core.counters();
    assert_eq!(
        (c.malformed, c.unknown_ids, c.error_frames, c.frames_in),
        (2, 1, 1, 0)
    );
    // A counter jump is counted but the frame is used.
    for f in &frames {
        core.on_frame(f, 1_000);
    }
    let later = input_frames(&dbc, &ins, s, 9);
    for f in &later {
        core.on_frame(f, STEP_NS);
    }
    let c = core.counters();
    assert_eq!(c.counter_jumps, frames.len() as u64, "{c:?}");
    assert_eq!(c.steps, 2);
    // Random junk on an input ID: counted, never a panic.
    let mut seed = 0x1234_5678_u64;
    for _ in 0..10_000 {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        let bytes = seed.to_le_bytes();
        let mut f = Frame::new(good.id, &bytes[..(seed >> 60) as usize % 9]);
        f.len = (seed >> 56) as u8 % 9;
        core.on_frame(&f, 2 * STEP_NS);
    }
    assert!(core.counters().malformed > 9_000);
}

#[test]
fn daemon_output_is_not_delayed_by_a_flood_of_unrelated_frames() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), "");
    let ins = crate::common::inputs(&cfg);
    let dbc = Dbc::load(&cfg.files.dbc).unwrap();
    let mut core = core(dir.path(), "");
    let recording = thesis_recording(Some(4.0));
    let bus = MemoryBus::new("memory");
    let mut connector = MemoryConnector(Some(bus.endpoint()));
    let mut turbine = bus.endpoint();
    let flooder = bus.endpoint();
    let commands_id = dbc.message("Fdid_Commands").unwrap().id;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let samples = 300;
    let (late, flooded) = runtime.block_on(async {
        let daemon = async {
            serve(
                &mut core,
                &mut connector,
                IoTiming {
                    tx_attempts: 2,
                    tx_retry_delay: Duration::from_micros(100),
                    reconnect: Duration::from_millis(10),
                    heartbeat: Duration::from_millis(100),
                },
                &mut NoEvents,
                async {
                    stop_rx.await.ok();
                },
            )
            .await
            .unwrap()
        };
        let drive = async {
            let mut late = 0;
            let mut flooded = 0_u64;
            for k in 0..samples {
                // 80 unrelated frames per 10 ms sample: 8 k frames/s, the bus limit.
                for j in 0..80_u32 {
                    flooder.send_now(&Frame::new(0x600 + (j % 64), &[j as u8; 8]));
                    flooded += 1;
                }
                for f in input_frames(&dbc, &ins, &recording.samples[k], (k % 16) as u8) {
                    turbine.send_now(&f);
                }
                // The compensated command of this sample must come before the next sample's
                // inputs are sent. The bound only stops a daemon that never answers: how soon
                // it answers depends on the machine and is the bench's to show
                // (tests/src/bin/vcan_bench.rs), not a test's (a 10 ms bound here failed under
                // load).
                let got = tokio::time::timeout(Duration::from_secs(2), async {
                    loop {
                        let f = fdid_can::Transport::recv(&mut turbine).await.unwrap();
                        if f.id == commands_id {
                            break;
                        }
                    }
                })
                .await;
                if got.is_err() {
                    late += 1;
                }
            }
            stop_tx.send(()).ok();
            (late, flooded)
        };
        let (_, result) = tokio::join!(daemon, drive);
        result
    });
    assert_eq!(
        late, 0,
        "samples without their command before the next sample's inputs (2 s)"
    );
    assert_eq!(core.counters().unknown_ids, flooded);
    assert_eq!(core.counters().steps, samples as u64);
}

/// The built-in plant interface with every bus quantity renamed (inputs `bus_*`, outputs
/// `out_*`, the daemon's own status and heartbeat kept), as TOML.
fn renamed_plant() -> String {
    use toml::Value;
    let mut doc: toml::Table = fdid::plant::BENCHMARK_PLANT.parse().unwrap();
    let input = |v: &mut Value| *v = Value::String(format!("bus_{}", v.as_str().unwrap()));
    let output = |v: &mut Value| *v = Value::String(format!("out_{}", v.as_str().unwrap()));
    let rekey = |t: &mut Value, prefix: &str, keep: &dyn Fn(&str) -> bool| {
        let old = std::mem::take(t.as_table_mut().unwrap());
        for (k, v) in old {
            let k = if keep(&k) { k } else { format!("{prefix}{k}") };
            t.as_table_mut().unwrap().insert(k, v);
        }
    };
    rekey(doc.get_mut("inputs").unwrap(), "bus_", &|_| false);
    rekey(doc.get_mut("outputs").unwrap(), "out_", &|k| {
        fdid::plant::DAEMON_OUTPUTS.contains(&k)
    });
    let model = doc.get_mut("model").unwrap().as_table_mut().unwrap();
    for (_, bindings) in model.iter_mut() {
        for (_, b) in bindings.as_table_mut().unwrap().iter_mut() {
            for (key, v) in b.as_table_mut().unwrap().iter_mut() {
                match key.as_str() {
                    "from" => input(v),
                    "mean" | "ratio" => v.as_array_mut().unwrap().iter_mut().for_each(input),
                    "compensated" | "corrected" => output(v),
                    _ => {}
                }
            }
        }
    }
    for f in doc.get_mut("fault").unwrap().as_array_mut().unwrap() {
        let f = f.as_table_mut().unwrap();
        output(f.get_mut("estimate").unwrap());
        output(f.get_mut("alarm").unwrap());
    }
    let d = doc.get_mut("diagnosis").unwrap().as_table_mut().unwrap();
    for (_, v) in d
        .get_mut("sensors")
        .unwrap()
        .as_table_mut()
        .unwrap()
        .iter_mut()
    {
        input(v);
    }
    toml::to_string(&doc).unwrap()
}

#[test]
fn the_core_takes_every_name_from_the_plant_file() {
    // Two daemons on the same bus signals, one with the built-in plant interface and one with
    // a plant file whose quantities all have other names: the core has no table of the
    // turbine's names, so they send the same frames (diagnosis bank included).
    let dir = tempfile::tempdir().unwrap();
    let renamed = renamed_plant();
    assert!(renamed.contains("\nbus_rotor_speed_m1 = \"Sensors_Speed_M1.rotor_speed_m1\""));
    let path = dir.path().join("renamed-plant.toml");
    std::fs::write(&path, &renamed).unwrap();
    let diagnosis = crate::common::shipped_diagnosis_section();
    let shipped = config(dir.path(), &diagnosis);
    let text = format!(
        "{}{diagnosis}",
        crate::common::config_text(dir.path()).replacen(
            "[files]\n",
            &format!("[files]\nplant = \"{}\"\n", path.display()),
            1
        )
    );
    let other_path = dir.path().join("other.toml");
    std::fs::write(&other_path, text).unwrap();
    let other = Config::load(&other_path).unwrap();
    // The configuration's overrides use the plant's names.
    let e = Setup::load(
        Config::parse(
            &format!(
                "{}\n[inputs]\nrotor_speed_m1 = \"Sensors_Speed_M1.rotor_speed_m1\"\n",
                std::fs::read_to_string(&other_path).unwrap()
            ),
            &other_path,
        )
        .unwrap(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("inputs.rotor_speed_m1") && e.contains("bus_rotor_speed_m1"),
        "{e}"
    );
    let dbc = Dbc::load(&shipped.files.dbc).unwrap();
    let messages = crate::common::input_messages(&shipped);
    assert_eq!(messages, crate::common::input_messages(&other));
    let mut a = Core::new(Setup::load(shipped).unwrap()).unwrap();
    let mut b = Core::new(Setup::load(other).unwrap()).unwrap();
    assert!(b.input_names().iter().all(|n| n.starts_with("bus_")));
    let mut sent = 0;
    for k in 0..600_u64 {
        let now = k * 10_000_000;
        for f in crate::common::steady_inputs(&dbc, &messages, k) {
            assert_eq!(a.on_frame(&f, now), b.on_frame(&f, now), "sample {k}");
        }
        let (fa, fb): (Vec<Frame>, Vec<Frame>) =
            (a.take_output().collect(), b.take_output().collect());
        assert_eq!(fa, fb, "sample {k}");
        sent += fa.len();
    }
    assert!(sent > 600 * 5, "{sent} frames");
    assert_eq!(a.counters().steps, 600);
    assert_eq!(
        a.last_report().unwrap().step.fault,
        b.last_report().unwrap().step.fault
    );
}
