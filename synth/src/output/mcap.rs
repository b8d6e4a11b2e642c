//! The MCAP writer of a run (layout in the [module docs](super)).
//!
//! Speed: a run is about 2.2 million messages. Each message is laid out once, in
//! [`McapRunWriter::new`], as literal JSON fragments (keys, punctuation, fixed strings) around
//! number slots; writing a message then only formats its numbers (with serde_json's own float
//! formatter, so the text is what `serde_json` would produce) into one reused buffer, without any
//! allocation. zstd compresses on one background thread.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::{Seek, Write};

use ::mcap::records::{MessageHeader, Metadata};
use ::mcap::{Attachment, Compression, WriteOptions, Writer};
use serde_json::ser::{CompactFormatter, Formatter};
use serde_json::{Value, json};

use super::{
    COMMAND_FIELDS_AFTER_REGION, COMMAND_FIELDS_BEFORE_REGION, FaultLabel, Field, OutputError,
    RunWriter, TRUTH_SIGNAL_FIELDS, TRUTH_STATE_FIELDS, check_fault_count, sensor_description,
};
use crate::record::{Region, Sample};
use crate::scenario::Scenario;
use crate::sensors::SensorId;

/// Topic of the plant state.
pub const TOPIC_TRUTH_STATE: &str = "/truth/state";
/// Topic of the derived true signals.
pub const TOPIC_TRUTH_SIGNALS: &str = "/truth/signals";
/// Topic of the measured sensor values.
pub const TOPIC_SENSORS_MEASURED: &str = "/sensors/measured";
/// Topic of the controller commands.
pub const TOPIC_CONTROLLER_COMMANDS: &str = "/controller/commands";
/// Topic of the fault truth.
pub const TOPIC_FAULTS_TRUTH: &str = "/faults/truth";

/// All topics, in the order their messages are written for each sample.
pub const TOPICS: [&str; 5] = [
    TOPIC_TRUTH_STATE,
    TOPIC_TRUTH_SIGNALS,
    TOPIC_SENSORS_MEASURED,
    TOPIC_CONTROLLER_COMMANDS,
    TOPIC_FAULTS_TRUTH,
];

/// zstd level of the chunks. On these messages level 1 compresses better than the default level
/// 3 (3.6:1 against 3.2:1) and about 1.5 times faster; negative levels are barely faster and
/// give files 1.6 times larger.
const COMPRESSION_LEVEL: u32 = 1;

/// zstd worker threads. Compression is most of the writing cost; one worker runs it beside the
/// simulation loop. The count is fixed rather than the machine's core count: zstd's
/// multi-threaded output is the same for any count of one or more (checked here for 1, 2 and 4),
/// but a fixed count makes that a non-question.
const COMPRESSION_THREADS: u32 = 1;

/// Target uncompressed chunk size in bytes, about 7000 samples. A zstd job is 2 MiB at level 1 and
/// the writer waits for the last job of each chunk, so chunks of several jobs keep the worker
/// busy; 16 MiB chunks were the fastest measured (1 MiB: about 1.7 times slower).
const CHUNK_BYTES: u64 = 16 << 20;

/// Writes the samples of a run to an MCAP stream.
///
/// Call [`finish`](Self::finish) at the end: without it the stream holds no summary and no
/// footer (and dropping the writer tries to finish it, ignoring errors).
pub struct McapRunWriter<W: Write + Seek> {
    writer: Writer<W>,
    /// Channel IDs, in the order of [`TOPICS`].
    channels: [u16; 5],
    /// Sample time in nanoseconds.
    step_ns: u64,
    /// Message layouts.
    layout: Layout,
    /// Reused serialization buffer.
    buf: Vec<u8>,
}

impl<W: Write + Seek> McapRunWriter<W> {
    /// Starts the MCAP stream: header, `scenario` metadata, `scenario.toml` attachment, schemas
    /// and channels.
    pub fn new(w: W, scenario: &Scenario) -> Result<Self, OutputError> {
        let step_ns = sample_time_ns(scenario.sample_time_s)?;
        let version = env!("CARGO_PKG_VERSION");
        let mut writer = WriteOptions::new()
            .profile("")
            .library(format!("synth {version}"))
            .compression(Some(Compression::Zstd))
            .compression_level(COMPRESSION_LEVEL)
            .compression_threads(COMPRESSION_THREADS)
            .chunk_size(Some(CHUNK_BYTES))
            .create(w)?;

        let metadata: BTreeMap<String, String> = [
            ("name", scenario.name.clone()),
            ("description", scenario.description.clone()),
            ("seed", scenario.seed.to_string()),
            ("duration_s", scenario.duration_s.to_string()),
            ("sample_time_s", scenario.sample_time_s.to_string()),
            ("plant_step_s", scenario.plant_step_s.to_string()),
            ("fault_count", scenario.faults.len().to_string()),
            ("synth_version", version.to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        writer.write_metadata(&Metadata {
            name: "scenario".to_string(),
            metadata,
        })?;
        writer.attach(&Attachment {
            log_time: 0,
            create_time: 0,
            name: "scenario.toml".to_string(),
            media_type: "application/toml".to_string(),
            data: Cow::Borrowed(scenario.source_text.as_bytes()),
        })?;

        let schemas = [
            ("synth.TruthState", truth_state_schema()),
            ("synth.TruthSignals", truth_signals_schema()),
            ("synth.SensorsMeasured", sensors_measured_schema()),
            ("synth.ControllerCommands", commands_schema()),
            ("synth.FaultsTruth", faults_schema()),
        ];
        let mut channels = [0u16; 5];
        for ((channel, topic), (name, schema)) in channels.iter_mut().zip(TOPICS).zip(schemas) {
            let data = serde_json::to_vec(&schema)?;
            let schema_id = writer.add_schema(name, "jsonschema", &data)?;
            *channel = writer.add_channel(schema_id, topic, "json", &BTreeMap::new())?;
        }

        Ok(Self {
            writer,
            channels,
            step_ns,
            layout: Layout::new(scenario),
            buf: Vec::with_capacity(4096),
        })
    }

    /// Writes the five messages of one sample.
    pub fn write_sample(&mut self, s: &Sample) -> Result<(), OutputError> {
        check_fault_count(s, self.layout.fault_entries.len())?;
        let log_time = s
            .index
            .checked_mul(self.step_ns)
            .ok_or(OutputError::TimeOverflow { index: s.index })?;
        let Self {
            writer,
            channels,
            layout,
            buf,
            ..
        } = self;
        let [state, signals, measured, commands, faults] = *channels;
        let mut put = |channel: u16, buf: &[u8]| {
            writer.write_to_known_channel(&header(channel, s.index, log_time), buf)
        };
        let t = s.time_s;

        let x = &s.truth;
        buf.clear();
        layout.state.write(
            buf,
            [
                t,
                x.rotor_speed_rad_s,
                x.generator_speed_rad_s,
                x.torsion_angle_rad,
            ]
            .into_iter()
            .chain(x.pitch_deg)
            .chain(x.pitch_rate_deg_s)
            .chain([x.generator_torque_nm, x.azimuth_rad]),
        )?;
        put(state, buf)?;

        let g = &s.signals;
        buf.clear();
        layout.signals.write(
            buf,
            [t, g.hub_wind_m_s, g.mean_wind_m_s]
                .into_iter()
                .chain(g.blade_wind_m_s)
                .chain([
                    g.tip_speed_ratio,
                    g.aero_torque_nm,
                    g.aero_power_w,
                    g.generator_power_w,
                ])
                .chain(g.sensors),
        )?;
        put(signals, buf)?;

        buf.clear();
        layout
            .measured
            .write(buf, std::iter::once(t).chain(s.measured))?;
        put(measured, buf)?;

        let c = &s.commands;
        buf.clear();
        layout
            .commands_head
            .write(buf, [t, c.generator_torque_ref_nm, c.pitch_ref_deg])?;
        buf.extend_from_slice(match c.region {
            Region::PartialLoad => b"\"partial_load\"",
            Region::FullLoad => b"\"full_load\"",
        });
        layout.commands_tail.write(
            buf,
            std::iter::once(c.converter_input_nm)
                .chain(c.pitch_actuator_input_deg)
                .chain([
                    c.input_generator_speed_rad_s,
                    c.input_generator_power_w,
                    c.generator_torque_setpoint_nm,
                ])
                .chain(c.pitch_setpoint_deg),
        )?;
        put(commands, buf)?;

        buf.clear();
        layout.faults_head.write(buf, [t])?;
        for (i, ((prefix, tail), f)) in layout.fault_entries.iter().zip(&s.faults).enumerate() {
            if i > 0 {
                buf.push(b',');
            }
            buf.extend_from_slice(prefix);
            buf.extend_from_slice(if f.active { b"true" } else { b"false" });
            tail.write(buf, [f.severity, f.magnitude])?;
        }
        buf.extend_from_slice(b"]}");
        put(faults, buf)?;
        Ok(())
    }

    /// Closes the last chunk, writes the summary and the footer, flushes the stream and gives it
    /// back (syncing a file is the caller's business, see
    /// [`PendingFile::commit`](super::PendingFile::commit)).
    pub fn finish(mut self) -> Result<W, OutputError> {
        self.writer.finish()?;
        let mut w = self.writer.into_inner();
        w.flush()?;
        Ok(w)
    }
}

impl<W: Write + Seek> RunWriter for McapRunWriter<W> {
    fn write_sample(&mut self, s: &Sample) -> Result<(), OutputError> {
        McapRunWriter::write_sample(self, s)
    }
}

/// The sample time as a whole number of nanoseconds.
fn sample_time_ns(sample_time_s: f64) -> Result<u64, OutputError> {
    let ns = (sample_time_s * 1e9).round();
    // `u64::MAX as f64` is 2⁶⁴, so every value below it converts exactly.
    if ns.is_finite() && ns >= 1.0 && ns < u64::MAX as f64 {
        Ok(ns as u64)
    } else {
        Err(OutputError::SampleTime(sample_time_s))
    }
}

/// Header of a message of sample `index`.
fn header(channel_id: u16, index: u64, log_time: u64) -> MessageHeader {
    MessageHeader {
        channel_id,
        // The sequence field is 32 bits; a run longer than 2³² samples wraps.
        sequence: index as u32,
        log_time,
        publish_time: log_time,
    }
}

// ---- Message layouts -----------------------------------------------------------------------

/// The layouts of the five messages for one scenario.
struct Layout {
    state: Template,
    signals: Template,
    measured: Template,
    /// `/controller/commands` up to `"region":`.
    commands_head: Template,
    /// `/controller/commands` after the region string.
    commands_tail: Template,
    /// `/faults/truth` up to the opening `[` of the list.
    faults_head: Template,
    /// Per fault: the entry up to `"active":`, and the rest after the boolean.
    fault_entries: Vec<(Box<[u8]>, Template)>,
}

impl Layout {
    fn new(scenario: &Scenario) -> Self {
        let state = TemplateBuilder::object()
            .key("time_s")
            .number()
            .fields(&TRUTH_STATE_FIELDS)
            .text("}")
            .build();
        let signals = TemplateBuilder::object()
            .key("time_s")
            .number()
            .fields(&TRUTH_SIGNAL_FIELDS)
            .key("sensors")
            .text("{")
            .sensors()
            .text("}}")
            .build();
        let measured = TemplateBuilder::object()
            .key("time_s")
            .number()
            .sensors()
            .text("}")
            .build();
        let commands_head = TemplateBuilder::object()
            .key("time_s")
            .number()
            .fields(&COMMAND_FIELDS_BEFORE_REGION)
            .key("region")
            .build();
        let commands_tail = TemplateBuilder::default()
            .text(",")
            .fields(&COMMAND_FIELDS_AFTER_REGION)
            .text("}")
            .build();
        let faults_head = TemplateBuilder::object()
            .key("time_s")
            .number()
            .key("faults")
            .text("[")
            .build();
        let fault_entries = scenario
            .faults
            .iter()
            .map(|f| {
                let label = FaultLabel::of(&f.kind);
                let prefix = TemplateBuilder::object()
                    .key("name")
                    .text(&json_string(&f.name))
                    .key("kind")
                    .text(&json_string(label.kind))
                    .key("target")
                    .text(&json_string(label.target))
                    .key("active")
                    .build()
                    .literal();
                let tail = TemplateBuilder::default()
                    .text(",")
                    .key("severity")
                    .number()
                    .key("magnitude")
                    .number()
                    .key("unit")
                    .text(&json_string(label.unit))
                    .text("}")
                    .build();
                (prefix, tail)
            })
            .collect();
        Self {
            state,
            signals,
            measured,
            commands_head,
            commands_tail,
            faults_head,
            fault_entries,
        }
    }
}

/// A message layout: literal JSON fragments around number slots,
/// `parts[0] x₀ parts[1] x₁ … x₍ₙ₋₁₎ parts[n]`.
struct Template {
    parts: Vec<Box<[u8]>>,
}

impl Template {
    /// Appends the message with `values` in the slots (as many values as slots).
    fn write(
        &self,
        buf: &mut Vec<u8>,
        values: impl IntoIterator<Item = f64>,
    ) -> std::io::Result<()> {
        let Some((last, parts)) = self.parts.split_last() else {
            return Ok(());
        };
        for (part, x) in parts.iter().zip(values) {
            buf.extend_from_slice(part);
            if x.is_finite() {
                CompactFormatter.write_f64(buf, x)?;
            } else {
                // What serde_json writes for non-finite numbers.
                buf.extend_from_slice(b"null");
            }
        }
        buf.extend_from_slice(last);
        Ok(())
    }

    /// The text of a template without slots.
    fn literal(self) -> Box<[u8]> {
        self.parts.concat().into_boxed_slice()
    }
}

/// Builds a [`Template`] token by token, adding the commas between members.
#[derive(Default)]
struct TemplateBuilder {
    parts: Vec<Box<[u8]>>,
    current: Vec<u8>,
}

impl TemplateBuilder {
    /// Starts an object: `{`.
    fn object() -> Self {
        Self::default().text("{")
    }

    /// Appends literal JSON text.
    fn text(mut self, text: &str) -> Self {
        self.current.extend_from_slice(text.as_bytes());
        self
    }

    /// Appends `"name":`, preceded by a comma unless it opens the object or follows one.
    fn key(mut self, name: &str) -> Self {
        let follows_value = match self.current.last() {
            Some(b'{' | b'[' | b',') => false,
            Some(_) => true,
            None => !self.parts.is_empty(),
        };
        if follows_value {
            self.current.push(b',');
        }
        self.current.extend_from_slice(json_string(name).as_bytes());
        self.current.push(b':');
        self
    }

    /// Appends a number slot.
    fn number(mut self) -> Self {
        self.parts
            .push(std::mem::take(&mut self.current).into_boxed_slice());
        self
    }

    /// Appends the members of `fields`: a number, or an array of numbers per blade.
    fn fields(mut self, fields: &[Field]) -> Self {
        for f in fields {
            self = self.key(f.name);
            if f.len == 1 {
                self = self.number();
            } else {
                self = self.text("[");
                for i in 0..f.len {
                    if i > 0 {
                        self = self.text(",");
                    }
                    self = self.number();
                }
                self = self.text("]");
            }
        }
        self
    }

    /// Appends one number member per sensor, keyed by sensor name.
    fn sensors(mut self) -> Self {
        for sensor in SensorId::ALL {
            self = self.key(sensor.name()).number();
        }
        self
    }

    fn build(mut self) -> Template {
        self.parts.push(self.current.into_boxed_slice());
        Template { parts: self.parts }
    }
}

/// `s` as a JSON string literal.
fn json_string(s: &str) -> String {
    Value::String(s.to_string()).to_string()
}

// ---- Schemas --------------------------------------------------------------------------------

/// `time_s`, the first property of every message.
fn time_property() -> (String, Value) {
    (
        "time_s".to_string(),
        json!({"type": "number", "description": "Simulation time t_k = k·Ts [s]"}),
    )
}

/// A number (or a 3-element per-blade array of numbers) with its description and unit.
fn field_property(f: &Field) -> (String, Value) {
    let description = format!("{} [{}]", f.description, f.unit);
    let schema = if f.len == 1 {
        json!({"type": "number", "description": description})
    } else {
        json!({
            "type": "array",
            "items": {"type": "number"},
            "minItems": f.len,
            "maxItems": f.len,
            "description": description,
        })
    };
    (f.name.to_string(), schema)
}

/// One property per sensor, keyed by sensor name.
fn sensor_properties(what: &str) -> Vec<(String, Value)> {
    SensorId::ALL
        .iter()
        .map(|&s| {
            let description = format!(
                "{} ({what}) [{}]",
                sensor_description(s),
                s.dimension().unit()
            );
            (
                s.name().to_string(),
                json!({"type": "number", "description": description}),
            )
        })
        .collect()
}

/// A closed object schema whose properties are all required.
fn object(description: &str, properties: Vec<(String, Value)>) -> Value {
    let required: Vec<Value> = properties
        .iter()
        .map(|(name, _)| Value::String(name.clone()))
        .collect();
    let properties: serde_json::Map<String, Value> = properties.into_iter().collect();
    json!({
        "type": "object",
        "description": description,
        "properties": properties,
        "required": required,
        "additionalProperties": false,
    })
}

/// Adds the top-level `$schema` and `title` to an object schema.
fn root(title: &str, mut schema: Value) -> Value {
    if let Value::Object(map) = &mut schema {
        map.insert(
            "$schema".to_string(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
        map.insert("title".to_string(), json!(title));
    }
    schema
}

fn truth_state_schema() -> Value {
    let mut properties = vec![time_property()];
    properties.extend(TRUTH_STATE_FIELDS.iter().map(field_property));
    root(
        "synth.TruthState",
        object(
            "Continuous plant state at t_k as simulated: no noise, faults included",
            properties,
        ),
    )
}

fn truth_signals_schema() -> Value {
    let mut properties = vec![time_property()];
    properties.extend(TRUTH_SIGNAL_FIELDS.iter().map(field_property));
    properties.push((
        "sensors".to_string(),
        object(
            "What each sensor would read without noise and without faults, keyed by sensor name",
            sensor_properties("true value"),
        ),
    ));
    root(
        "synth.TruthSignals",
        object(
            "Quantities derived from the truth at t_k (noise-free)",
            properties,
        ),
    )
}

fn sensors_measured_schema() -> Value {
    let mut properties = vec![time_property()];
    properties.extend(sensor_properties("measured"));
    root(
        "synth.SensorsMeasured",
        object(
            "Sensor readings at t_k with noise, bias, disturbances and faults, keyed by sensor \
             name",
            properties,
        ),
    )
}

fn commands_schema() -> Value {
    let mut properties = vec![time_property()];
    properties.extend(COMMAND_FIELDS_BEFORE_REGION.iter().map(field_property));
    properties.push((
        "region".to_string(),
        json!({
            "type": "string",
            "enum": ["partial_load", "full_load"],
            "description": "Operating region of the baseline controller",
        }),
    ));
    properties.extend(COMMAND_FIELDS_AFTER_REGION.iter().map(field_property));
    root(
        "synth.ControllerCommands",
        object(
            "What the baseline controller read and commanded at t_k, the setpoints sent to the \
             actuators and what reached them",
            properties,
        ),
    )
}

fn faults_schema() -> Value {
    let entry = object(
        "State of one declared fault",
        vec![
            (
                "name".to_string(),
                json!({"type": "string", "description": "Fault name from the scenario"}),
            ),
            (
                "kind".to_string(),
                json!({
                    "type": "string",
                    "enum": [
                        "sensor_fixed", "sensor_gain", "sensor_offset", "sensor_drift",
                        "actuator_loss", "actuator_offset", "pitch_dynamics",
                        "drivetrain_efficiency",
                    ],
                    "description": "Fault kind, as in scenario files",
                }),
            ),
            (
                "target".to_string(),
                json!({
                    "type": "string",
                    "description": "Affected sensor or actuator name, or drive_train",
                }),
            ),
            (
                "active".to_string(),
                json!({
                    "type": "boolean",
                    "description": "Inside the declared window (including ramps)",
                }),
            ),
            (
                "severity".to_string(),
                json!({
                    "type": "number",
                    "minimum": 0,
                    "maximum": 1,
                    "description": "Ramp factor: 0 outside the window, 1 when fully developed [1]",
                }),
            ),
            (
                "magnitude".to_string(),
                json!({
                    "type": "number",
                    "description": "The fault as an additive signal: faulty minus healthy \
                        reading (sensor), faulty minus commanded input (actuator), or the \
                        parameter's deviation from nominal (natural frequency for \
                        pitch_dynamics, efficiency for drivetrain_efficiency) [unit]",
                }),
            ),
            (
                "unit".to_string(),
                json!({"type": "string", "description": "Unit of magnitude"}),
            ),
        ],
    );
    let list = json!({
        "type": "array",
        "items": entry,
        "description": "One entry per scenario fault, in scenario order",
    });
    root(
        "synth.FaultsTruth",
        object(
            "The declared faults at t_k",
            vec![time_property(), ("faults".to_string(), list)],
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_sample_time_in_whole_nanoseconds() {
        assert_eq!(sample_time_ns(0.01).unwrap(), 10_000_000);
        assert_eq!(sample_time_ns(0.001).unwrap(), 1_000_000);
        assert!(sample_time_ns(0.0).is_err());
        assert!(sample_time_ns(f64::NAN).is_err());
        assert!(sample_time_ns(1e12).is_err());
    }

    #[test]
    fn output_template_layout() {
        let t = TemplateBuilder::object()
            .key("time_s")
            .number()
            .fields(&TRUTH_STATE_FIELDS[2..4])
            .key("sensors")
            .text("{")
            .sensors()
            .text("}}")
            .build();
        let mut buf = Vec::new();
        let values = (0..1 + 1 + 3 + 13).map(|i| i as f64 * 0.5);
        t.write(&mut buf, values).unwrap();
        let text = String::from_utf8(buf).unwrap();
        assert!(
            text.starts_with(
                r#"{"time_s":0.0,"torsion_angle_rad":0.5,"pitch_deg":[1.0,1.5,2.0],"sensors":{"wind_speed":2.5,"#
            ),
            "{text}"
        );
        assert!(text.ends_with(r#""pitch3_m2":8.5}}"#), "{text}");
        let parsed: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(parsed["sensors"].as_object().unwrap().len(), 13);

        let mut buf = Vec::new();
        let t = TemplateBuilder::object()
            .key("a")
            .number()
            .text("}")
            .build();
        t.write(&mut buf, [f64::NAN]).unwrap();
        assert_eq!(buf, br#"{"a":null}"#);
        assert_eq!(json_string("a\"b"), r#""a\"b""#);
    }
}
