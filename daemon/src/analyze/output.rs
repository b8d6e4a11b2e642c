//! The estimates file of `fdid analyze`: MCAP with one CDR topic (and ros2msg schema, see
//! [`logformat`]) per kind of output, on the input's time base.
//!
//! | Topic | Schema | Fields after `time_s` |
//! |---|---|---|
//! | `/estimates/state` | `fdid/msg/StateEstimate` | one `float64` per model state (`x̂`) |
//! | `/estimates/faults` | `fdid/msg/FaultEstimate` | one `float64` per fault channel (`f̂`, (4-21)) |
//! | `/estimates/residual` | `fdid/msg/OutputResidual` | `omega_r`, `omega_g`, `beta`, `tau_g` (`y − C̄x̂`) |
//! | `/compensation` | `fdid/msg/Compensation` | `u_c` (4-26), `y_c` (4-22), `compensating`, one `bool` per pass-through reason |
//! | `/alarms` | `fdid/msg/Alarms` | per fault channel `<name>_active`, `<name>_latched`, `<name>_severity` (`uint8`: `NORMAL`, `WARNING`, `CRITICAL`) |
//! | `/diagnosis/residuals` | `fdid/msg/DiagnosisResiduals` | one `float64` per residual of the diagnosis bank, by name (`estimation::diagnosis::RESIDUAL_NAMES`), then `z_<name>`, the same whitened |
//! | `/diagnosis/alarms` | `fdid/msg/DiagnosisAlarms` | per component (`estimation::diagnosis::COMPONENT_NAMES`) `<name>_active`, `<name>_suspect`, `<name>_class` (`uint8`, `FaultClass::code`), `<name>_estimate`, `<name>_damping_ratio`; then `unexplained` |
//!
//! The two diagnosis topics are written when the bank runs (a configuration with
//! `[diagnosis]`, or `--calibrate`).
//!
//! Field names are the model's names made valid for ros2msg ([`logformat::field_name`]).

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use estimation::diagnosis::{COMPONENT_NAMES, DiagnosisBank, FaultClass, RESIDUAL_NAMES};
use estimation::runtime::alarm::Severity;
use estimation::runtime::compensation::HealthIssue;
use estimation::runtime::engine::EngineStep;
use logformat::{CdrWriter, FieldType, MessageDef, field_name};
use mcap::records::MessageHeader;
use mcap::{WriteOptions, Writer};

/// Why the estimates file cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The file cannot be created or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("{path}: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The writer's error.
        source: mcap::McapError,
    },
    /// The model's names do not give valid, distinct field names.
    #[error("{path}: {source}")]
    Schema {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: logformat::SchemaError,
    },
}

/// Topic of the state estimates.
pub const TOPIC_STATE: &str = "/estimates/state";
/// Topic of the fault estimates.
pub const TOPIC_FAULTS: &str = "/estimates/faults";
/// Topic of the output residuals.
pub const TOPIC_RESIDUAL: &str = "/estimates/residual";
/// Topic of the compensated command and corrected measurement.
pub const TOPIC_COMPENSATION: &str = "/compensation";
/// Topic of the alarm states.
pub const TOPIC_ALARMS: &str = "/alarms";

/// `<name>_severity` of `/alarms`: no alarm.
pub const SEVERITY_NORMAL: u8 = 0;
/// `<name>_severity` of `/alarms`: raised.
pub const SEVERITY_WARNING: u8 = 1;
/// `<name>_severity` of `/alarms`: above the critical threshold.
pub const SEVERITY_CRITICAL: u8 = 2;

/// Residual fields of `/estimates/residual`, with their descriptions.
const RESIDUALS: [(&str, &str); 4] = [
    ("omega_r", "Rotor speed residual [rad/s]"),
    ("omega_g", "Generator speed residual [rad/s]"),
    ("beta", "Pitch residual [deg]"),
    ("tau_g", "Generator torque residual [N*m]"),
];

/// ros2msg field names for `names`, distinct.
fn field_names(names: &[String], what: &str) -> Result<Vec<String>, logformat::SchemaError> {
    let out: Vec<String> = names.iter().map(|n| field_name(n)).collect();
    let distinct: BTreeSet<&String> = out.iter().collect();
    if distinct.len() != out.len() || out.iter().any(|n| n == "time_s") {
        return Err(logformat::SchemaError {
            schema: "fdid/msg".into(),
            line: 0,
            problem: format!(
                "the model's {what} names {names:?} give clashing field names {out:?}"
            ),
        });
    }
    Ok(out)
}

/// `InputStale` → `input_stale`.
fn snake_case(camel: &str) -> String {
    let mut out = String::with_capacity(camel.len() + 4);
    for (i, c) in camel.chars().enumerate() {
        if c.is_ascii_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

fn with_time(def: MessageDef) -> MessageDef {
    def.field("time_s", FieldType::Float64, "Sample time of the input [s]")
}

/// The five message definitions, in the order of [`EstimatesWriter::write_step`]'s topics.
///
/// # Errors
/// [`logformat::SchemaError`] when the model's names clash once made valid field names.
pub fn message_defs(
    state_names: &[String],
    fault_names: &[String],
) -> Result<[(&'static str, MessageDef); 5], logformat::SchemaError> {
    let states = field_names(state_names, "state")?;
    let faults = field_names(fault_names, "fault")?;
    let mut state = with_time(MessageDef::new(
        "fdid/msg/StateEstimate",
        "Estimated plant state x̂ (units of the model's states)",
    ));
    for (f, n) in states.iter().zip(state_names) {
        state = state.field(
            f,
            FieldType::Float64,
            &format!("Estimate of {n} [model unit]"),
        );
    }
    let mut fault = with_time(MessageDef::new(
        "fdid/msg/FaultEstimate",
        "Fault estimates f̂ (4-21), one per fault channel",
    ));
    for (f, n) in faults.iter().zip(fault_names) {
        fault = fault.field(
            f,
            FieldType::Float64,
            &format!("Estimate of {n} [channel unit]"),
        );
    }
    let mut residual = with_time(MessageDef::new(
        "fdid/msg/OutputResidual",
        "Output residual y − C̄x̂",
    ));
    for (f, d) in RESIDUALS {
        residual = residual.field(f, FieldType::Float64, d);
    }
    let mut compensation = with_time(MessageDef::new(
        "fdid/msg/Compensation",
        "Compensated command u_c (4-26) and corrected measurement y_c (4-22), or the \
         pass-through and its reasons",
    ))
    .field(
        "tau_g_ref_compensated_nm",
        FieldType::Float64,
        "Compensated generator-torque reference [N*m]",
    )
    .field(
        "beta_ref_compensated_deg",
        FieldType::Float64,
        "Compensated pitch reference [deg]",
    )
    .field(
        "omega_r_corrected_rad_s",
        FieldType::Float64,
        "Corrected rotor speed [rad/s]",
    )
    .field(
        "compensating",
        FieldType::Bool,
        "Whether the correction is applied",
    );
    for issue in HealthIssue::ALL {
        compensation = compensation.field(
            &format!("pass_through_{}", snake_case(&format!("{issue:?}"))),
            FieldType::Bool,
            &format!("Passing the command through because of {issue:?} at this sample"),
        );
    }
    let mut alarms = with_time(
        MessageDef::new("fdid/msg/Alarms", "Alarm state per fault channel")
            .constant("NORMAL", SEVERITY_NORMAL, "no alarm")
            .constant("WARNING", SEVERITY_WARNING, "raised")
            .constant(
                "CRITICAL",
                SEVERITY_CRITICAL,
                "above the critical threshold",
            ),
    );
    for (f, n) in faults.iter().zip(fault_names) {
        alarms = alarms
            .field(
                &format!("{f}_active"),
                FieldType::Bool,
                &format!("Alarm of {n} raised now"),
            )
            .field(
                &format!("{f}_latched"),
                FieldType::Bool,
                &format!("Alarm of {n} raised and not acknowledged"),
            )
            .field(
                &format!("{f}_severity"),
                FieldType::Uint8,
                &format!("Severity of {n} (NORMAL, WARNING, CRITICAL)"),
            );
    }
    let defs = [
        (TOPIC_STATE, state),
        (TOPIC_FAULTS, fault),
        (TOPIC_RESIDUAL, residual),
        (TOPIC_COMPENSATION, compensation),
        (TOPIC_ALARMS, alarms),
    ];
    for (_, d) in &defs {
        d.validate()?;
    }
    Ok(defs)
}

/// Topic of the diagnosis bank's residuals.
pub const TOPIC_DIAGNOSIS_RESIDUALS: &str = "/diagnosis/residuals";
/// Topic of the diagnosis bank's alarms.
pub const TOPIC_DIAGNOSIS_ALARMS: &str = "/diagnosis/alarms";

/// The two message definitions of the diagnosis bank's topics.
///
/// # Errors
/// [`logformat::SchemaError`] (not for the shipped names; checked by a test).
pub fn diagnosis_message_defs() -> Result<[(&'static str, MessageDef); 2], logformat::SchemaError> {
    let mut residuals = with_time(MessageDef::new(
        "fdid/msg/DiagnosisResiduals",
        "Residuals of the diagnosis bank (estimation/DIAGNOSIS.md), raw and whitened",
    ));
    for name in RESIDUAL_NAMES {
        residuals = residuals.field(
            name,
            FieldType::Float64,
            &format!("Residual {name} [unit of its signal]"),
        );
    }
    for name in RESIDUAL_NAMES {
        residuals = residuals.field(
            &format!("z_{name}"),
            FieldType::Float64,
            &format!("Residual {name} over its fault-free σ [-]"),
        );
    }
    let mut alarms = with_time(MessageDef::new(
        "fdid/msg/DiagnosisAlarms",
        "Components isolated as faulty by the diagnosis bank, with the fault's class and size",
    ));
    for (code, class) in FaultClass::ALL.iter().map(|c| (c.code(), c.name())) {
        alarms = alarms.constant(&class.to_uppercase(), code, &format!("class {class}"));
    }
    for name in COMPONENT_NAMES {
        alarms = alarms
            .field(
                &format!("{name}_active"),
                FieldType::Bool,
                &format!("{name} isolated as faulty"),
            )
            .field(
                &format!("{name}_suspect"),
                FieldType::Bool,
                &format!("{name} among the candidates, not yet isolated"),
            )
            .field(
                &format!("{name}_class"),
                FieldType::Uint8,
                &format!("Class of {name}'s fault"),
            )
            .field(
                &format!("{name}_estimate"),
                FieldType::Float64,
                &format!(
                    "Size of {name}'s fault (value, offset, gain or rate per s; natural \
                     frequency [rad/s] of changed dynamics)"
                ),
            )
            .field(
                &format!("{name}_damping_ratio"),
                FieldType::Float64,
                &format!("Damping ratio of {name} with changed dynamics [-] (0 otherwise)"),
            );
    }
    alarms = alarms.field(
        "unexplained",
        FieldType::Bool,
        "The evidence needs more than three faulty components",
    );
    let defs = [
        (TOPIC_DIAGNOSIS_RESIDUALS, residuals),
        (TOPIC_DIAGNOSIS_ALARMS, alarms),
    ];
    for (_, d) in &defs {
        d.validate()?;
    }
    Ok(defs)
}

/// Samples per batch handed from the engine's thread to the writer's.
const BATCH_SAMPLES: usize = 1024;
/// Batches in flight between the two threads.
const BATCHES_IN_FLIGHT: usize = 4;

/// Messages encoded on the engine's thread, to be written on the writer's: the payloads back to
/// back, and per message its topic number, log time and end offset.
#[derive(Default)]
struct Batch {
    bytes: CdrWriter,
    messages: Vec<(usize, u64, usize)>,
}

/// The writer of the estimates file. The engine's thread encodes the messages
/// ([`EstimatesWriter::write_step`]); a thread of its own writes them into the MCAP file, so the
/// two overlap.
pub struct EstimatesWriter {
    path: PathBuf,
    n_states: usize,
    batch: Batch,
    to_writer: Option<std::sync::mpsc::SyncSender<Batch>>,
    /// Written batches come back here to be reused.
    recycled: std::sync::mpsc::Receiver<Batch>,
    thread: Option<std::thread::JoinHandle<Result<(), OutputError>>>,
}

/// The writer thread: writes every batch it receives, then finishes the file.
fn write_batches(
    path: &Path,
    mut writer: Writer<BufWriter<File>>,
    channels: Vec<u16>,
    batches: &std::sync::mpsc::Receiver<Batch>,
    recycle: &std::sync::mpsc::Sender<Batch>,
) -> Result<(), OutputError> {
    let mcap_err = |source| OutputError::Mcap {
        path: path.to_owned(),
        source,
    };
    let mut sequence = 0_u32;
    while let Ok(mut batch) = batches.recv() {
        let mut start = 0;
        for &(topic, log_time, end) in &batch.messages {
            sequence = sequence.wrapping_add(1);
            let header = MessageHeader {
                channel_id: channels.get(topic).copied().unwrap_or_default(),
                sequence,
                log_time,
                publish_time: log_time,
            };
            let payload = batch.bytes.all_bytes().get(start..end).unwrap_or_default();
            writer
                .write_to_known_channel(&header, payload)
                .map_err(mcap_err)?;
            start = end;
        }
        batch.bytes.clear();
        batch.messages.clear();
        // The engine's side may have finished already; then the batch is simply dropped.
        recycle.send(batch).ok();
    }
    writer.finish().map(|_summary| ()).map_err(mcap_err)
}

impl EstimatesWriter {
    /// Creates `path` with the five topics, and the two of the diagnosis bank when
    /// `with_diagnosis` (schemas and channels written up front), and the metadata `analysis`
    /// (input, model, gains …), and starts the writer thread.
    ///
    /// # Errors
    /// [`OutputError`] naming the file.
    pub fn create(
        path: &Path,
        state_names: &[String],
        fault_names: &[String],
        with_diagnosis: bool,
        metadata: BTreeMap<String, String>,
    ) -> Result<Self, OutputError> {
        let mcap_err = |source| OutputError::Mcap {
            path: path.to_owned(),
            source,
        };
        let schema_err = |source| OutputError::Schema {
            path: path.to_owned(),
            source,
        };
        let mut defs = message_defs(state_names, fault_names)
            .map_err(schema_err)?
            .to_vec();
        if with_diagnosis {
            defs.extend(diagnosis_message_defs().map_err(schema_err)?);
        }
        let file = File::create(path).map_err(|source| OutputError::Io {
            path: path.to_owned(),
            source,
        })?;
        let mut writer = WriteOptions::new()
            .profile("")
            .library(format!("fdid {}", env!("CARGO_PKG_VERSION")))
            // Uncompressed, without per-message indexes (chunk indexes remain, which is what
            // viewers seek with) and without CRCs: the 4400 s benchmark gives 2.2 million
            // messages, 154 MB. zstd level 1 made it 63 MB but cost 0.4 s more, the message
            // indexes 35 MB and 0.3 s, the CRCs 0.2 s (they are updated on every small write);
            // the run is meant to take about a second.
            .compression(None)
            .emit_message_indexes(false)
            .calculate_chunk_crcs(false)
            .calculate_data_section_crc(false)
            .chunk_size(Some(8 << 20))
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "analysis".to_owned(),
                metadata,
            })
            .map_err(mcap_err)?;
        let mut channels = vec![0_u16; defs.len()];
        for (channel, (topic, def)) in channels.iter_mut().zip(&defs) {
            let schema = writer
                .add_schema(
                    &def.name,
                    logformat::SCHEMA_ENCODING,
                    def.schema_text().as_bytes(),
                )
                .map_err(mcap_err)?;
            *channel = writer
                .add_channel(schema, topic, logformat::MESSAGE_ENCODING, &BTreeMap::new())
                .map_err(mcap_err)?;
        }
        let (to_writer, batches) = std::sync::mpsc::sync_channel(BATCHES_IN_FLIGHT);
        let (recycle, recycled) = std::sync::mpsc::channel();
        let thread_path = path.to_owned();
        let thread = std::thread::Builder::new()
            .name("estimates-writer".into())
            .spawn(move || write_batches(&thread_path, writer, channels, &batches, &recycle))
            .map_err(|source| OutputError::Io {
                path: path.to_owned(),
                source,
            })?;
        Ok(Self {
            path: path.to_owned(),
            n_states: state_names.len(),
            batch: Batch::default(),
            to_writer: Some(to_writer),
            recycled,
            thread: Some(thread),
        })
    }

    /// Ends the message just encoded into the batch.
    fn put(&mut self, topic: usize, log_time_ns: u64) {
        let end = self.batch.bytes.all_bytes().len();
        self.batch.messages.push((topic, log_time_ns, end));
    }

    /// Hands the batch to the writer thread.
    fn send(&mut self) -> Result<(), OutputError> {
        let next = self.recycled.try_recv().unwrap_or_default();
        let batch = std::mem::replace(&mut self.batch, next);
        let sent = self.to_writer.as_ref().map(|t| t.send(batch));
        match sent {
            Some(Ok(())) => Ok(()),
            // The writer thread has stopped: its result says why.
            _ => self.join(),
        }
    }

    /// Stops the writer thread and returns its result.
    fn join(&mut self) -> Result<(), OutputError> {
        self.to_writer = None;
        let Some(thread) = self.thread.take() else {
            return Ok(());
        };
        thread.join().unwrap_or_else(|_| {
            Err(OutputError::Io {
                path: self.path.clone(),
                source: std::io::Error::other("the estimates writer thread panicked"),
            })
        })
    }

    /// Writes the five messages of one engine step at `log_time_ns`.
    ///
    /// # Errors
    /// [`OutputError`].
    pub fn write_step(&mut self, log_time_ns: u64, step: &EngineStep) -> Result<(), OutputError> {
        let t = log_time_ns as f64 * 1e-9;
        let states = step
            .x_hat
            .iter()
            .copied()
            .chain(std::iter::repeat(f64::NAN));
        self.batch
            .bytes
            .append()
            .f64(t)
            .f64s(states.take(self.n_states));
        self.put(0, log_time_ns);
        self.batch
            .bytes
            .append()
            .f64(t)
            .f64s(step.fault.iter().copied());
        self.put(1, log_time_ns);
        let residuals = step
            .output_residual
            .iter()
            .copied()
            .chain(std::iter::repeat(f64::NAN));
        self.batch
            .bytes
            .append()
            .f64(t)
            .f64s(residuals.take(RESIDUALS.len()));
        self.put(2, log_time_ns);
        let value = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        self.batch
            .bytes
            .append()
            .f64(t)
            .f64(value(&step.u_c, 0))
            .f64(value(&step.u_c, 1))
            .f64(value(&step.y_c, 0))
            .bool(step.compensating);
        for issue in HealthIssue::ALL {
            self.batch.bytes.bool(step.pass_through.contains(issue));
        }
        self.put(3, log_time_ns);
        self.batch.bytes.append().f64(t);
        for a in &step.alarms {
            self.batch
                .bytes
                .bool(a.active)
                .bool(a.latched)
                .u8(match a.severity {
                    Severity::Normal => SEVERITY_NORMAL,
                    Severity::Warning => SEVERITY_WARNING,
                    Severity::Critical => SEVERITY_CRITICAL,
                });
        }
        self.put(4, log_time_ns);
        if self.batch.messages.len() >= 5 * BATCH_SAMPLES {
            self.send()?;
        }
        Ok(())
    }

    /// Writes the two diagnosis messages of the bank's last step at `log_time_ns` (after
    /// [`EstimatesWriter::write_step`] of the same sample; the file must have been created
    /// with the diagnosis topics).
    ///
    /// # Errors
    /// [`OutputError`].
    pub fn write_diagnosis(
        &mut self,
        log_time_ns: u64,
        bank: &DiagnosisBank,
    ) -> Result<(), OutputError> {
        let t = log_time_ns as f64 * 1e-9;
        self.batch
            .bytes
            .append()
            .f64(t)
            .f64s(bank.residuals().iter().copied())
            .f64s(bank.whitened().iter().copied());
        self.put(5, log_time_ns);
        let step = bank.last();
        self.batch.bytes.append().f64(t);
        for (c, estimate) in step.estimates.iter().enumerate() {
            let bit = 1 << c;
            self.batch
                .bytes
                .bool(step.faulty & bit != 0)
                .bool(step.ambiguous & bit != 0)
                .u8(estimate.class.code())
                .f64(estimate.value)
                .f64(estimate.damping_ratio);
        }
        self.batch.bytes.bool(step.unexplained);
        self.put(6, log_time_ns);
        Ok(())
    }

    /// Writes what is left, finishes the file (summary, index, footer) and waits for the writer
    /// thread.
    ///
    /// # Errors
    /// [`OutputError`].
    pub fn finish(mut self) -> Result<(), OutputError> {
        if !self.batch.messages.is_empty() {
            self.send()?;
        }
        self.join()
    }
}
