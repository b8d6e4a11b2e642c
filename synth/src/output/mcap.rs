//! The MCAP writer of a run (layout in the [module docs](super)).
//!
//! Speed: a run is about 2.2 million messages. Each message is CDR (the encoding of
//! [`logformat`]): the numbers in a fixed layout, written into one reused buffer without any
//! allocation. zstd compresses on one background thread.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::{Seek, Write};

use ::mcap::records::{MessageHeader, Metadata};
use ::mcap::{Attachment, Compression, WriteOptions, Writer};
use logformat::{CdrWriter, FieldType, MessageDef};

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
/// Topic of the declared faults (one message, at log time 0).
pub const TOPIC_FAULTS_DECLARED: &str = "/faults/declared";

/// The per-sample topics, in the order their messages are written for each sample.
pub const TOPICS: [&str; 5] = [
    TOPIC_TRUTH_STATE,
    TOPIC_TRUTH_SIGNALS,
    TOPIC_SENSORS_MEASURED,
    TOPIC_CONTROLLER_COMMANDS,
    TOPIC_FAULTS_TRUTH,
];

/// `region` of `/controller/commands` in partial load.
pub const REGION_PARTIAL_LOAD: u8 = 0;
/// `region` of `/controller/commands` in full load.
pub const REGION_FULL_LOAD: u8 = 1;

/// Prefix of the noise-free sensor values in `/truth/signals` (`true_rotor_speed_m1` …).
pub const TRUE_SENSOR_PREFIX: &str = "true_";

/// zstd level of the chunks: about 1.5 times faster than the default level 3 for files a few
/// per cent larger; negative levels are barely faster and give much larger files.
const COMPRESSION_LEVEL: u32 = 1;

/// zstd worker threads. Compression is most of the writing cost; one worker runs it beside the
/// simulation loop. The count is fixed rather than the machine's core count: zstd's
/// multi-threaded output is the same for any count of one or more, but a fixed count makes that
/// a non-question.
const COMPRESSION_THREADS: u32 = 1;

/// Target uncompressed chunk size in bytes (about 10 000 samples). A zstd job is 2 MiB at
/// level 1 and the writer waits for the last job of each chunk, so chunks of several jobs keep
/// the worker busy.
const CHUNK_BYTES: u64 = 8 << 20;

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
    /// Number of declared faults.
    fault_count: usize,
    /// Reused payload buffer.
    cdr: CdrWriter,
}

/// The message definitions of a run's topics, in the order of [`TOPICS`], then the one of
/// [`TOPIC_FAULTS_DECLARED`]. `fault_count` sizes the fault arrays.
#[must_use]
pub fn message_defs(fault_count: usize) -> [MessageDef; 6] {
    [
        truth_state_def(),
        truth_signals_def(),
        sensors_measured_def(),
        commands_def(),
        faults_truth_def(fault_count),
        faults_declared_def(fault_count),
    ]
}

impl<W: Write + Seek> McapRunWriter<W> {
    /// Starts the MCAP stream: header, `scenario` metadata, `scenario.toml` attachment, schemas,
    /// channels and the one `/faults/declared` message.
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

        let fault_count = scenario.faults.len();
        let [state, signals, measured, commands, truth, declared] = message_defs(fault_count);
        let mut channels = [0u16; 5];
        for ((channel, topic), def) in channels
            .iter_mut()
            .zip(TOPICS)
            .zip([&state, &signals, &measured, &commands, &truth])
        {
            *channel = add_channel(&mut writer, topic, def)?;
        }
        let declared_channel = add_channel(&mut writer, TOPIC_FAULTS_DECLARED, &declared)?;
        let mut cdr = CdrWriter::with_capacity(1024);
        cdr.start()
            .u32(u32::try_from(fault_count).unwrap_or(u32::MAX));
        let labels: Vec<FaultLabel> = scenario
            .faults
            .iter()
            .map(|f| FaultLabel::of(&f.kind))
            .collect();
        for f in &scenario.faults {
            cdr.string(&f.name);
        }
        for l in &labels {
            cdr.string(l.kind);
        }
        for l in &labels {
            cdr.string(l.target);
        }
        for l in &labels {
            cdr.string(l.unit);
        }
        writer.write_to_known_channel(&header(declared_channel, 0, 0), cdr.bytes())?;

        Ok(Self {
            writer,
            channels,
            step_ns,
            fault_count,
            cdr,
        })
    }

    /// Writes the five messages of one sample.
    pub fn write_sample(&mut self, s: &Sample) -> Result<(), OutputError> {
        check_fault_count(s, self.fault_count)?;
        let log_time = s
            .index
            .checked_mul(self.step_ns)
            .ok_or(OutputError::TimeOverflow { index: s.index })?;
        let Self {
            writer,
            channels,
            cdr,
            ..
        } = self;
        let [state, signals, measured, commands, faults] = *channels;
        let mut put = |channel: u16, payload: &[u8]| {
            writer.write_to_known_channel(&header(channel, s.index, log_time), payload)
        };
        let t = s.time_s;

        let x = &s.truth;
        cdr.start()
            .f64s([
                t,
                x.rotor_speed_rad_s,
                x.generator_speed_rad_s,
                x.torsion_angle_rad,
            ])
            .f64s(x.pitch_deg)
            .f64s(x.pitch_rate_deg_s)
            .f64s([x.generator_torque_nm, x.azimuth_rad]);
        put(state, cdr.bytes())?;

        let g = &s.signals;
        cdr.start()
            .f64s([t, g.hub_wind_m_s, g.mean_wind_m_s])
            .f64s(g.blade_wind_m_s)
            .f64s([
                g.tip_speed_ratio,
                g.aero_torque_nm,
                g.aero_power_w,
                g.generator_power_w,
            ])
            .f64s(g.sensors);
        put(signals, cdr.bytes())?;

        cdr.start().f64(t).f64s(s.measured);
        put(measured, cdr.bytes())?;

        let c = &s.commands;
        cdr.start()
            .f64s([
                t,
                c.generator_torque_ref_nm,
                c.pitch_ref_deg,
                c.converter_input_nm,
            ])
            .f64s(c.pitch_actuator_input_deg)
            .f64s([
                c.input_generator_speed_rad_s,
                c.input_generator_power_w,
                c.generator_torque_setpoint_nm,
            ])
            .f64s(c.pitch_setpoint_deg)
            .u8(match c.region {
                Region::PartialLoad => REGION_PARTIAL_LOAD,
                Region::FullLoad => REGION_FULL_LOAD,
            });
        put(commands, cdr.bytes())?;

        cdr.start().f64(t);
        for f in &s.faults {
            cdr.bool(f.active);
        }
        cdr.f64s(s.faults.iter().map(|f| f.severity))
            .f64s(s.faults.iter().map(|f| f.magnitude));
        put(faults, cdr.bytes())?;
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

/// Adds the schema of `def` and a CDR channel for `topic`.
fn add_channel<W: Write + Seek>(
    writer: &mut Writer<W>,
    topic: &str,
    def: &MessageDef,
) -> Result<u16, OutputError> {
    let schema_id = writer.add_schema(
        &def.name,
        logformat::SCHEMA_ENCODING,
        def.schema_text().as_bytes(),
    )?;
    Ok(writer.add_channel(
        schema_id,
        topic,
        logformat::MESSAGE_ENCODING,
        &BTreeMap::new(),
    )?)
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

// ---- Message definitions --------------------------------------------------------------------

/// `time_s`, the first field of every per-sample message.
fn with_time(def: MessageDef) -> MessageDef {
    def.field(
        "time_s",
        FieldType::Float64,
        "Simulation time t_k = k·Ts [s]",
    )
}

/// A `float64` (or a per-blade `float64[3]`) with its description and unit.
fn with_fields(mut def: MessageDef, fields: &[Field]) -> MessageDef {
    for f in fields {
        let comment = format!("{} [{}]", f.description, f.unit);
        def = if f.len == 1 {
            def.field(f.name, FieldType::Float64, &comment)
        } else {
            def.array(f.name, FieldType::Float64, f.len, &comment)
        };
    }
    def
}

/// One `float64` per sensor, named `prefix` + sensor name.
fn with_sensors(mut def: MessageDef, prefix: &str, what: &str) -> MessageDef {
    for s in SensorId::ALL {
        let comment = format!(
            "{} ({what}) [{}]",
            sensor_description(s),
            s.dimension().unit()
        );
        def = def.field(
            &format!("{prefix}{}", s.name()),
            FieldType::Float64,
            &comment,
        );
    }
    def
}

fn truth_state_def() -> MessageDef {
    with_fields(
        with_time(MessageDef::new(
            "synth/msg/TruthState",
            "Continuous plant state at t_k as simulated: no noise, faults included",
        )),
        &TRUTH_STATE_FIELDS,
    )
}

fn truth_signals_def() -> MessageDef {
    with_sensors(
        with_fields(
            with_time(MessageDef::new(
                "synth/msg/TruthSignals",
                "Quantities derived from the truth at t_k (noise-free); true_<sensor> is what \
                 each sensor would read without noise and without faults",
            )),
            &TRUTH_SIGNAL_FIELDS,
        ),
        TRUE_SENSOR_PREFIX,
        "true value",
    )
}

fn sensors_measured_def() -> MessageDef {
    with_sensors(
        with_time(MessageDef::new(
            "synth/msg/SensorsMeasured",
            "Sensor readings at t_k with noise, bias, disturbances and faults",
        )),
        "",
        "measured",
    )
}

fn commands_def() -> MessageDef {
    with_fields(
        with_fields(
            with_time(
                MessageDef::new(
                    "synth/msg/ControllerCommands",
                    "What the baseline controller read and commanded at t_k, the setpoints sent to \
                 the actuators and what reached them",
                )
                .constant("PARTIAL_LOAD", REGION_PARTIAL_LOAD, "region: partial load")
                .constant("FULL_LOAD", REGION_FULL_LOAD, "region: full load"),
            ),
            &COMMAND_FIELDS_BEFORE_REGION,
        ),
        &COMMAND_FIELDS_AFTER_REGION,
    )
    .field(
        "region",
        FieldType::Uint8,
        "Operating region of the baseline controller (PARTIAL_LOAD or FULL_LOAD)",
    )
}

fn faults_truth_def(n: usize) -> MessageDef {
    let def = with_time(MessageDef::new(
        "synth/msg/FaultsTruth",
        "The declared faults at t_k; element i is the i-th fault of /faults/declared (scenario \
         order)",
    ));
    if n == 0 {
        return def;
    }
    def.array(
        "active",
        FieldType::Bool,
        n,
        "Inside the declared window (including ramps)",
    )
    .array(
        "severity",
        FieldType::Float64,
        n,
        "Ramp factor: 0 outside the window, 1 when fully developed [1]",
    )
    .array(
        "magnitude",
        FieldType::Float64,
        n,
        "The fault as an additive signal: faulty minus healthy reading (sensor), faulty minus \
         commanded input (actuator), or the parameter's deviation from nominal (natural \
         frequency for pitch_dynamics, efficiency for drivetrain_efficiency) [unit of \
         /faults/declared]",
    )
}

fn faults_declared_def(n: usize) -> MessageDef {
    let def = MessageDef::new(
        "synth/msg/FaultsDeclared",
        "The scenario's faults, in scenario order (one message, at log time 0)",
    )
    .field("count", FieldType::Uint32, "Number of declared faults");
    if n == 0 {
        return def;
    }
    def.array("name", FieldType::String, n, "Fault name from the scenario")
        .array(
            "kind",
            FieldType::String,
            n,
            "sensor_fixed, sensor_gain, sensor_offset, sensor_drift, actuator_loss, \
             actuator_offset, pitch_dynamics or drivetrain_efficiency",
        )
        .array(
            "target",
            FieldType::String,
            n,
            "Affected sensor or actuator name, or drive_train",
        )
        .array("unit", FieldType::String, n, "Unit of magnitude")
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
    fn output_message_defs_are_valid_and_fixed_size() {
        for n in [0, 1, 10] {
            let defs = message_defs(n);
            for d in &defs {
                d.validate().unwrap();
                assert_eq!(MessageDef::parse(&d.name, &d.schema_text()).unwrap(), *d);
            }
            // Every per-sample message has a fixed layout.
            for d in &defs[..5] {
                d.layout().unwrap();
            }
        }
    }
}
