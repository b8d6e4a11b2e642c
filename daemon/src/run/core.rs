//! The daemon without I/O: frames and clock readings in, frames out. The tokio loop
//! ([`super::serve`]) and the tests drive the same [`Core`].
//!
//! Per sample: the input frames are decoded (DBC) and assembled into a tick
//! ([`super::ticks`]); the engine steps on the model's vectors computed from the bus inputs by
//! the plant interface, exactly as `fdid analyze` does on a recording
//! ([`PlantInterface::vectors`]); the output frames
//! (compensated commands, corrected sensor, fault estimates, alarms, status) are encoded right
//! after the step. A malformed frame (unknown ID, wrong length, bad checksum) is counted and
//! otherwise ignored; a frame whose rolling counter skipped values is counted as a counter
//! jump and used (it decoded correctly: the jump only says that frames were lost before it); a
//! missing or late input makes the step stale, which the engine answers with the pass-through
//! of the controller's command, and the status frame says why.

use std::path::PathBuf;

use estimation::Model;
use estimation::diagnosis::{
    Components, CorrectedSensors, DiagnosisBank, DiagnosisStep, FaultClass,
};
use estimation::gains_file::GainsFile;
use estimation::runtime::alarm::{AlarmConfig, Severity};
use estimation::runtime::compensation::{ChannelLimits, Engagement, HealthIssue};
use estimation::runtime::engine::{AppliedCommand, Engine, EngineConfig, EngineStep, TickInputs};
use fdid_dbc::Dbc;

use super::ticks::{TickAssembler, TickEvent};
use crate::config::{Config, ConfigError, Engage, PlantReceives, SignalRef};
use crate::plant::{BusQuantity, PlantError, PlantInterface, PlantOutput};
use fdid_can::Frame;

/// `missing` of a step with no input frame at all for the input timeout.
const SILENT: u64 = u64::MAX;

/// Why the daemon cannot start with a configuration.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// The configuration itself.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The plant interface (its file, or the built-in one, against the model).
    #[error(transparent)]
    Plant(PlantError),
    /// A file it names.
    #[error("{path}: {detail}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

/// `State` of the status frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum DaemonState {
    /// No step yet.
    Starting = 0,
    /// Correcting: the compensated command is sent.
    Compensating = 1,
    /// Passing the controller's command through (reasons in the status frame).
    PassThrough = 2,
}

/// Counters of the daemon's life, reported in the status frame (modulo the signals' widths)
/// and the log.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Input frames decoded.
    pub frames_in: u64,
    /// Frames with an ID that is neither an input nor one of ours.
    pub unknown_ids: u64,
    /// Input frames with a wrong length or checksum.
    pub malformed: u64,
    /// Input frames whose rolling counter skipped values.
    pub counter_jumps: u64,
    /// Error frames reported by the kernel.
    pub error_frames: u64,
    /// Steps with at least one input missing or late.
    pub stale_ticks: u64,
    /// Frames that arrived after their tick was cut (counted in `frames_in` too).
    pub late_frames: u64,
    /// Steps run.
    pub steps: u64,
    /// Output values outside their DBC signal's range, sent clamped.
    pub saturated: u64,
}

/// Where a bus input is (input message index, signal index) and its index among the plant
/// interface's inputs.
#[derive(Clone, Copy)]
struct InputSlot {
    message: usize,
    signal: usize,
    input: usize,
}

struct InputMessage {
    dbc_index: usize,
    id: u32,
    extended: bool,
    values: Vec<f64>,
    scratch: Vec<f64>,
    last_counter: Option<u8>,
}

struct OutputMessage {
    dbc_index: usize,
    values: Vec<f64>,
    counter: u8,
    /// It carries corrected readings (`<sensor>_corrected`): sent only while one of them is a
    /// substitute (the sources frame says which; otherwise every reading is as measured).
    corrected_values: bool,
    /// Whether it is sent this step (see `corrected_values`).
    due: bool,
}

/// An output quantity, resolved from its name at start: the plant's (compensated commands,
/// corrected readings, fault estimates, alarms) or the daemon's own ([`crate::plant::DAEMON_OUTPUTS`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Output {
    /// One of the plant interface's.
    Plant(PlantOutput),
    /// `status_state`.
    StatusState,
    /// `status_reason_<issue>`: whether the pass-through has that reason.
    StatusReason(HealthIssue),
    /// `status_malformed_frames`.
    StatusMalformedFrames,
    /// `status_stale_ticks`.
    StatusStaleTicks,
    /// `status_tx_dropped`.
    StatusTxDropped,
    /// `status_log_dropped`.
    StatusLogDropped,
    /// `heartbeat_uptime`.
    HeartbeatUptime,
    /// `heartbeat_sequence`.
    HeartbeatSequence,
}

impl Output {
    /// The daemon's own output `name` (one of [`crate::plant::DAEMON_OUTPUTS`]).
    fn daemon(name: &str) -> Option<Self> {
        Some(match name {
            "status_state" => Self::StatusState,
            "status_reason_input_stale" => Self::StatusReason(HealthIssue::InputStale),
            "status_reason_non_finite" => Self::StatusReason(HealthIssue::NonFinite),
            "status_reason_residual_exceeded" => Self::StatusReason(HealthIssue::ResidualExceeded),
            "status_reason_estimate_implausible" => {
                Self::StatusReason(HealthIssue::EstimateImplausible)
            }
            "status_reason_observer_failed" => Self::StatusReason(HealthIssue::ObserverFailed),
            "status_reason_time_step" => Self::StatusReason(HealthIssue::TimeStep),
            "status_reason_shape" => Self::StatusReason(HealthIssue::Shape),
            "status_reason_input_silent" => Self::StatusReason(HealthIssue::InputSilent),
            "status_malformed_frames" => Self::StatusMalformedFrames,
            "status_stale_ticks" => Self::StatusStaleTicks,
            "status_tx_dropped" => Self::StatusTxDropped,
            "status_log_dropped" => Self::StatusLogDropped,
            "heartbeat_uptime" => Self::HeartbeatUptime,
            "heartbeat_sequence" => Self::HeartbeatSequence,
            _ => return None,
        })
    }

    fn is_heartbeat(self) -> bool {
        matches!(self, Self::HeartbeatUptime | Self::HeartbeatSequence)
    }
}

/// Where an output quantity goes (output message index, signal index), and where a counter
/// sent in it wraps (its signal's maximum + 1).
/// What a diagnosis output signal carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DiagnosisField {
    /// `<component>_active`: isolated as faulty now.
    Active(usize),
    /// `<component>_latched`: isolated at least once since start.
    Latched(usize),
    /// `<component>_severity`: 0 normal, 1 suspect, 2 faulty.
    Severity(usize),
    /// `<component>_class`: the fault class code.
    Class(usize),
    /// `unexplained`.
    Unexplained,
    /// `component` of the estimate frame.
    EstimateComponent,
    /// `class` of the estimate frame.
    EstimateClass,
    /// `value` of the estimate frame.
    EstimateValue,
    /// `quantity` of the estimate frame: 0 the fault's size, 1 the damping ratio of changed
    /// dynamics.
    EstimateQuantity,
    /// `<sensor>_corrected` of the corrected readings (`estimation::diagnosis::substitute`).
    CorrectedValue(usize),
    /// `<sensor>_substituted`: the corrected reading is a substitute.
    Substituted(usize),
    /// `<sensor>_source`: the code of its source.
    Source(usize),
}

/// Where a diagnosis output goes.
#[derive(Debug, Clone, Copy)]
struct DiagnosisSlot {
    field: DiagnosisField,
    message: usize,
    signal: usize,
}

#[derive(Debug, Clone, Copy)]
struct OutputSlot {
    quantity: Output,
    message: usize,
    signal: usize,
    wrap: f64,
}

/// Everything the daemon loads at start, checked together.
pub struct Setup {
    /// The configuration.
    pub config: Config,
    /// The DBC.
    pub dbc: Dbc,
    /// The model.
    pub model: Model,
    /// Its gains.
    pub gains: GainsFile,
    /// The plant interface (`[files] plant`, or the built-in benchmark turbine).
    pub plant: PlantInterface,
    /// Every bus input of the plant interface with its signal (the configuration's `[inputs]`
    /// over the plant file's defaults), in the plant's order.
    pub inputs: Vec<(String, SignalRef)>,
    /// Every output quantity with its signal, the same way.
    pub outputs: Vec<(String, SignalRef)>,
}

impl Setup {
    /// Loads the files the configuration names and checks them against each other: the DBC
    /// has every mapped signal, no message is both an input and an output, the gains match
    /// the model, and the alarm levels the model's fault channels.
    ///
    /// # Errors
    /// [`SetupError`] naming the file or key.
    pub fn load(config: Config) -> Result<Self, SetupError> {
        let file = |path: &PathBuf, detail: String| SetupError::File {
            path: path.clone(),
            detail,
        };
        let f = &config.files;
        let dbc = Dbc::load(&f.dbc).map_err(|e| file(&f.dbc, e.to_string()))?;
        let model = Model::load(&f.model).map_err(|e| file(&f.model, e.to_string()))?;
        let text = std::fs::read_to_string(&f.gains).map_err(|e| file(&f.gains, e.to_string()))?;
        let gains = GainsFile::load_for(&text, &f.gains.display().to_string(), &model)
            .map_err(|e| file(&f.gains, e.to_string()))?;
        let plant = PlantInterface::load(f.plant.as_deref(), &model).map_err(SetupError::Plant)?;
        let inputs = config.bound("inputs", plant.inputs.iter().map(BusQuantity::pair))?;
        let outputs = config.bound("outputs", plant.outputs.iter().map(BusQuantity::pair))?;
        let n_comp = config.compensation.max_correction.len();
        if n_comp != 0 && n_comp != model.faults.len() {
            return Err(config
                .error(
                    "compensation.max_correction",
                    format!(
                        "{} entries for the model's {} fault channels",
                        config.compensation.max_correction.len(),
                        model.faults.len()
                    ),
                )
                .into());
        }
        if config.alarms.sigma.len() != model.faults.len() {
            return Err(config
                .error(
                    "alarms.sigma",
                    format!(
                        "{} values for the model's {} fault channels",
                        config.alarms.sigma.len(),
                        model.faults.len()
                    ),
                )
                .into());
        }
        let configured_ts = config.engine.sample_time_ms as f64 * 1e-3;
        if let Some(d) = &gains.discrete {
            if (d.ts - configured_ts).abs() > 1e-9 * configured_ts.max(d.ts) {
                return Err(config
                    .error(
                        "engine.sample_time_ms",
                        format!(
                            "{} ms, but the gains {} are discretised for {} ms",
                            config.engine.sample_time_ms,
                            f.gains.display(),
                            d.ts * 1e3
                        ),
                    )
                    .into());
            }
        }
        check_log_dir(&config)?;
        let setup = Self {
            config,
            dbc,
            model,
            gains,
            plant,
            inputs,
            outputs,
        };
        setup.plan()?;
        Ok(setup)
    }

    /// The input and output messages and slots.
    fn plan(&self) -> Result<Plan, SetupError> {
        let c = &self.config;
        let mut inputs: Vec<InputMessage> = Vec::new();
        let mut input_slots = Vec::with_capacity(self.inputs.len());
        for (name, r) in &self.inputs {
            let key = format!("inputs.{name}");
            let (dbc_index, signal) = self.find(&key, &r.message, &r.signal)?;
            let message = match inputs.iter().position(|m| m.dbc_index == dbc_index) {
                Some(i) => i,
                None => {
                    let m = self.dbc.messages().get(dbc_index).ok_or_else(|| {
                        c.error(&key, format!("message `{}` not found", r.message))
                    })?;
                    inputs.push(InputMessage {
                        dbc_index,
                        id: m.id,
                        extended: m.extended,
                        values: vec![f64::NAN; m.signals().len()],
                        scratch: vec![f64::NAN; m.signals().len()],
                        last_counter: None,
                    });
                    inputs.len() - 1
                }
            };
            let input = self
                .plant
                .input_index(name)
                .ok_or_else(|| c.error(&key, "not an input of the plant interface".to_owned()))?;
            input_slots.push(InputSlot {
                message,
                signal,
                input,
            });
        }
        if inputs.len() > 64 {
            return Err(c
                .error("inputs", "more than 64 input messages".to_owned())
                .into());
        }
        let mut outputs: Vec<OutputMessage> = Vec::new();
        let mut output_slots = Vec::with_capacity(self.outputs.len());
        for (name, r) in &self.outputs {
            let key = format!("outputs.{name}");
            let (dbc_index, signal) = self.find(&key, &r.message, &r.signal)?;
            if inputs.iter().any(|m| m.dbc_index == dbc_index) {
                return Err(c
                    .error(
                        &key,
                        format!(
                            "message `{}` carries inputs too: the daemon would read its own \
                             frames back",
                            r.message
                        ),
                    )
                    .into());
            }
            let message = self.output_message(&mut outputs, dbc_index);
            let quantity = self
                .plant
                .output(name)
                .map(Output::Plant)
                .or_else(|| Output::daemon(name))
                .ok_or_else(|| c.error(&key, "not an output the daemon sends".to_owned()))?;
            let wrap = self
                .dbc
                .messages()
                .get(dbc_index)
                .and_then(|m| m.signals().get(signal))
                .map_or(256.0, |s| s.max + 1.0);
            output_slots.push(OutputSlot {
                quantity,
                message,
                signal,
                wrap,
            });
        }
        let heartbeat_message = output_slots
            .iter()
            .find(|o| o.quantity.is_heartbeat())
            .map(|o| o.message);
        let status_message = output_slots
            .iter()
            .find(|o| o.quantity == Output::StatusState)
            .map(|o| o.message);
        let diagnosis_slots = if c.diagnosis.is_some() {
            self.diagnosis_slots(&inputs, &mut outputs)?
        } else {
            Vec::new()
        };
        Ok(Plan {
            inputs,
            input_slots,
            outputs,
            output_slots,
            diagnosis_slots,
            heartbeat_message,
            status_message,
        })
    }

    /// The index in `outputs` of DBC message `dbc_index`, added as an output message if new.
    fn output_message(&self, outputs: &mut Vec<OutputMessage>, dbc_index: usize) -> usize {
        if let Some(i) = outputs.iter().position(|m| m.dbc_index == dbc_index) {
            return i;
        }
        let n = self
            .dbc
            .messages()
            .get(dbc_index)
            .map_or(0, |m| m.signals().len());
        outputs.push(OutputMessage {
            dbc_index,
            values: vec![0.0; n],
            counter: 0,
            corrected_values: false,
            due: true,
        });
        outputs.len() - 1
    }

    /// The diagnosis bank's output signals, found in the DBC by name: per component
    /// `<component>_active`, `_latched`, `_severity`, `_class`; `unexplained`; the estimate
    /// frame's `component`, `class`, `value`, `quantity`; and per sensor its corrected reading
    /// `<sensor>_corrected`, `_substituted`, `_source`. Each must be in exactly one message,
    /// which becomes an output message.
    fn diagnosis_slots(
        &self,
        inputs: &[InputMessage],
        outputs: &mut Vec<OutputMessage>,
    ) -> Result<Vec<DiagnosisSlot>, SetupError> {
        use estimation::diagnosis::COMPONENT_NAMES;
        let c = &self.config;
        let mut wanted: Vec<(String, DiagnosisField)> = Vec::new();
        for (k, name) in COMPONENT_NAMES.iter().enumerate() {
            wanted.push((format!("{name}_active"), DiagnosisField::Active(k)));
            wanted.push((format!("{name}_latched"), DiagnosisField::Latched(k)));
            wanted.push((format!("{name}_severity"), DiagnosisField::Severity(k)));
            wanted.push((format!("{name}_class"), DiagnosisField::Class(k)));
        }
        wanted.push(("unexplained".into(), DiagnosisField::Unexplained));
        wanted.push(("component".into(), DiagnosisField::EstimateComponent));
        wanted.push(("class".into(), DiagnosisField::EstimateClass));
        wanted.push(("value".into(), DiagnosisField::EstimateValue));
        wanted.push(("quantity".into(), DiagnosisField::EstimateQuantity));
        for (i, name) in estimation::diagnosis::SENSOR_NAMES.iter().enumerate() {
            wanted.push((
                format!("{name}_corrected"),
                DiagnosisField::CorrectedValue(i),
            ));
            wanted.push((
                format!("{name}_substituted"),
                DiagnosisField::Substituted(i),
            ));
            wanted.push((format!("{name}_source"), DiagnosisField::Source(i)));
        }
        let mut slots = Vec::with_capacity(wanted.len());
        for (signal_name, field) in wanted {
            let found: Vec<(usize, usize)> = self
                .dbc
                .messages()
                .iter()
                .enumerate()
                .filter_map(|(i, m)| m.signal_index(&signal_name).map(|s| (i, s)))
                .collect();
            let &[(dbc_index, signal)] = found.as_slice() else {
                return Err(c
                    .error(
                        "diagnosis",
                        format!(
                            "the diagnosis bank needs the signal `{signal_name}` in exactly one \
                             message of {}, found it in {}",
                            c.files.dbc.display(),
                            found.len()
                        ),
                    )
                    .into());
            };
            if inputs.iter().any(|m| m.dbc_index == dbc_index) {
                return Err(c
                    .error(
                        "diagnosis",
                        format!("signal `{signal_name}` is in an input message"),
                    )
                    .into());
            }
            let message = self.output_message(outputs, dbc_index);
            if let (DiagnosisField::CorrectedValue(_), Some(m)) = (field, outputs.get_mut(message))
            {
                m.corrected_values = true;
            }
            slots.push(DiagnosisSlot {
                field,
                message,
                signal,
            });
        }
        Ok(slots)
    }

    /// The diagnosis bank of `[diagnosis]`, with each sensor's bus resolution from its input
    /// signal (`None` without the section).
    ///
    /// # Errors
    /// [`SetupError`] when a value is out of range or a sensor is not an input.
    pub fn diagnosis_bank(&self) -> Result<Option<DiagnosisBank>, SetupError> {
        let c = &self.config;
        let Some(section) = &c.diagnosis else {
            return Ok(None);
        };
        let Some(binding) = &self.plant.bank else {
            return Err(c
                .error(
                    "diagnosis",
                    format!(
                        "the plant interface {} binds no diagnosis sensors (its [diagnosis])",
                        self.plant.origin
                    ),
                )
                .into());
        };
        let mut quantum = [0.0; estimation::diagnosis::SENSOR_COUNT];
        for (slot, &input) in quantum.iter_mut().zip(&binding.sensors) {
            let Some((name, r)) = self.inputs.get(input) else {
                return Err(c
                    .error("diagnosis", format!("diagnosis sensor input {input}"))
                    .into());
            };
            let key = format!("inputs.{name}");
            let (dbc_index, signal) = self.find(&key, &r.message, &r.signal)?;
            *slot = self
                .dbc
                .messages()
                .get(dbc_index)
                .and_then(|m| m.signals().get(signal))
                .map_or(0.0, fdid_dbc::Signal::step);
        }
        let ts = c.engine.sample_time_ms as f64 * 1e-3;
        DiagnosisBank::new(section.bank_config(ts, quantum))
            .map(Some)
            .map_err(|e| c.error("diagnosis", e.to_string()).into())
    }

    fn find(&self, key: &str, message: &str, signal: &str) -> Result<(usize, usize), SetupError> {
        let c = &self.config;
        let Some(index) = self.dbc.messages().iter().position(|m| m.name == message) else {
            return Err(c
                .error(
                    key,
                    format!("message `{message}` is not in {}", c.files.dbc.display()),
                )
                .into());
        };
        let m = self
            .dbc
            .messages()
            .get(index)
            .ok_or_else(|| c.error(key, "message index".to_owned()))?;
        let Some(s) = m.signal_index(signal) else {
            return Err(c
                .error(key, format!("message `{message}` has no signal `{signal}`"))
                .into());
        };
        if m.counter_index() == Some(s) || m.checksum_index() == Some(s) {
            return Err(c
                .error(
                    key,
                    format!("`{message}.{signal}` is the message's counter or checksum"),
                )
                .into());
        }
        Ok((index, s))
    }

    /// The engine of this configuration (the same construction as `fdid analyze`).
    ///
    /// # Errors
    /// [`SetupError`] when the model, gains and alarm levels do not make an engine.
    pub fn engine(&self) -> Result<Engine, SetupError> {
        let c = &self.config;
        let ts = c.engine.sample_time_ms as f64 * 1e-3;
        let alarms: Vec<AlarmConfig> = c
            .alarms
            .sigma
            .iter()
            .map(|&s| AlarmConfig::from_noise(s, 1.0 / ts))
            .collect::<Result<_, _>>()
            .map_err(|e| c.error("alarms.sigma", e.to_string()))?;
        let mut compensation = self.plant.compensation();
        // Whole samples of the hold, never longer than configured.
        compensation.stale_hold_samples =
            u32::try_from(c.compensation.stale_hold_ms / c.engine.sample_time_ms.max(1))
                .unwrap_or(u32::MAX);
        compensation.engagement = match c.compensation.engage {
            Engage::WhileDiagnosed => Engagement::WhileDiagnosed,
            Engage::Always => Engagement::Always,
        };
        let limits = &c.compensation;
        if !limits.max_correction.is_empty() {
            compensation.channels = limits
                .max_correction
                .iter()
                .zip(&limits.max_rate_per_s)
                .zip(&limits.plausible_max)
                .map(
                    |((&max_correction, &max_rate_per_s), &plausible_max)| ChannelLimits {
                        max_correction,
                        max_rate_per_s,
                        plausible_max,
                    },
                )
                .collect();
        }
        let config = EngineConfig {
            compensation,
            alarms,
            residual_bound: Vec::new(),
            applied: match c.engine.plant_receives {
                PlantReceives::Compensated => AppliedCommand::Compensated,
                PlantReceives::Raw => AppliedCommand::Raw,
            },
            fault_filter_s: (c.engine.fault_filter_s > 0.0).then_some(c.engine.fault_filter_s),
            alarm_startup_samples: (c.engine.alarm_startup_s / ts).round() as u64,
        };
        Engine::new(&self.model, &self.gains, config).map_err(|e| SetupError::File {
            path: c.files.gains.clone(),
            detail: e.to_string(),
        })
    }
}

/// The log folder exists and is writable, or can be created (its nearest existing ancestor
/// is a writable folder). Nothing is created here.
fn check_log_dir(config: &Config) -> Result<(), SetupError> {
    let dir = &config.log.dir;
    let mut existing = dir.as_path();
    while !existing.exists() {
        match existing.parent() {
            Some(p) if !p.as_os_str().is_empty() => existing = p,
            _ => break,
        }
    }
    let problem = match std::fs::metadata(existing) {
        Ok(m) if !m.is_dir() => Some(format!("{} is not a folder", existing.display())),
        Ok(m) if m.permissions().readonly() => Some(format!("{} is read-only", existing.display())),
        Ok(_) => None,
        Err(e) => Some(format!("{}: {e}", existing.display())),
    };
    match problem {
        Some(p) => Err(config
            .error(
                "log.dir",
                format!("{} cannot hold the log: {p}", dir.display()),
            )
            .into()),
        None => Ok(()),
    }
}

struct Plan {
    inputs: Vec<InputMessage>,
    input_slots: Vec<InputSlot>,
    outputs: Vec<OutputMessage>,
    output_slots: Vec<OutputSlot>,
    /// The diagnosis bank's signals, bound by name (empty without `[diagnosis]`).
    diagnosis_slots: Vec<DiagnosisSlot>,
    /// The output message carrying the heartbeat (sent on its own period, not per step).
    heartbeat_message: Option<usize>,
    /// The output message carrying the status (sent last in a step).
    status_message: Option<usize>,
}

/// What one step did, for the log and the tests.
#[derive(Debug, Clone)]
pub struct StepReport {
    /// Sample number.
    pub sample: u64,
    /// Monotonic time of the step [ns].
    pub time_ns: u64,
    /// The bus inputs as decoded, in the plant interface's order ([`Core::input_names`];
    /// stale inputs hold their last value).
    pub inputs: Vec<f64>,
    /// Whether an input was missing or late.
    pub stale: bool,
    /// The engine's result.
    pub step: EngineStep,
    /// The diagnosis bank's conclusion and residuals (`None` without `[diagnosis]`; held on a
    /// stale step, which the bank does not see).
    pub diagnosis: Option<DiagnosisSnapshot>,
}

/// The diagnosis bank after one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiagnosisSnapshot {
    /// Its conclusion.
    pub step: DiagnosisStep,
    /// The corrected readings of the step's inputs (`estimation::diagnosis::substitute`).
    pub corrected: CorrectedSensors,
    /// The residuals (`estimation::diagnosis::RESIDUAL_NAMES`) in their units.
    pub residuals: [f64; estimation::diagnosis::RESIDUAL_COUNT],
    /// The same over their fault-free σ.
    pub whitened: [f64; estimation::diagnosis::RESIDUAL_COUNT],
    /// The operating-point scale of each residual's noise (`DiagnosisBank::residual_scales`):
    /// `whitened = residuals / (scales × σ)`.
    pub scales: [f64; estimation::diagnosis::RESIDUAL_COUNT],
}

impl DiagnosisSnapshot {
    fn of(bank: &DiagnosisBank, corrected: CorrectedSensors) -> Self {
        Self {
            step: *bank.last(),
            corrected,
            residuals: *bank.residuals(),
            whitened: *bank.whitened(),
            scales: *bank.residual_scales(),
        }
    }
}

/// The daemon's logic.
pub struct Core {
    dbc: Dbc,
    plan: Plan,
    engine: Engine,
    plant: PlantInterface,
    /// The bus inputs of the sample under way, and the model's vectors from them (preallocated).
    inputs: Vec<f64>,
    u: Vec<f64>,
    y: Vec<f64>,
    premises: Vec<f64>,
    ticks: TickAssembler,
    counters: Counters,
    sample: u64,
    last_step_ns: Option<u64>,
    last_frame_ns: Option<u64>,
    sample_time_ns: u64,
    input_timeout_ns: u64,
    heartbeat: u64,
    out: Vec<Frame>,
    state: DaemonState,
    /// Frames dropped on transmit and log records dropped, counted by the loop.
    external: (u64, u64),
    last_report: Option<StepReport>,
    /// The diagnosis bank (`[diagnosis]`), with what the plant receives for its setpoints.
    bank: Option<DiagnosisBank>,
    plant_receives: PlantReceives,
    /// Components isolated at least once since start.
    diagnosis_latched: Components,
    /// The corrected readings of the last step (with `[diagnosis]`).
    corrected: Option<CorrectedSensors>,
    /// The component whose estimate the next estimate frame carries.
    estimate_cursor: usize,
}

impl Core {
    /// The core of a loaded setup.
    ///
    /// # Errors
    /// [`SetupError`] (see [`Setup::engine`]).
    pub fn new(setup: Setup) -> Result<Self, SetupError> {
        let plan = setup.plan()?;
        let engine = setup.engine()?;
        let bank = setup.diagnosis_bank()?;
        let c = &setup.config;
        let ms = 1_000_000_u64;
        let m = setup.model.rules.first();
        let (n_u, n_y) = (m.map_or(0, |r| r.b.ncols()), m.map_or(0, |r| r.c.nrows()));
        Ok(Self {
            ticks: TickAssembler::new(plan.inputs.len(), c.bus.tick_deadline_ms * ms),
            inputs: vec![f64::NAN; setup.plant.inputs.len()],
            u: vec![0.0; n_u],
            y: vec![0.0; n_y],
            premises: vec![0.0; setup.plant.premises.len()],
            sample_time_ns: c.engine.sample_time_ms * ms,
            input_timeout_ns: c.bus.input_timeout_ms * ms,
            plant: setup.plant,
            dbc: setup.dbc,
            plan,
            engine,
            counters: Counters::default(),
            sample: 0,
            last_step_ns: None,
            last_frame_ns: None,
            heartbeat: 0,
            out: Vec::with_capacity(8),
            state: DaemonState::Starting,
            external: (0, 0),
            last_report: None,
            bank,
            plant_receives: c.engine.plant_receives,
            diagnosis_latched: 0,
            corrected: None,
            estimate_cursor: 0,
        })
    }

    /// The standard or extended IDs the daemon reads (for the kernel filters).
    #[must_use]
    pub fn input_ids(&self) -> Vec<u32> {
        self.plan.inputs.iter().map(|m| m.id).collect()
    }

    /// The names of the bus inputs ([`StepReport::inputs`] order).
    #[must_use]
    pub fn input_names(&self) -> Vec<String> {
        self.plant.input_names().map(str::to_owned).collect()
    }

    /// The model's state names.
    #[must_use]
    pub fn state_names(&self) -> Vec<String> {
        self.engine.observer().state_names().to_vec()
    }

    /// Whether the diagnosis bank runs.
    #[must_use]
    pub fn has_diagnosis(&self) -> bool {
        self.bank.is_some()
    }

    /// The diagnosis bank's fault-free σ of each residual (`RESIDUAL_NAMES`, in its unit;
    /// `None` without the bank).
    #[must_use]
    pub fn residual_sigma(&self) -> Option<[f64; estimation::diagnosis::RESIDUAL_COUNT]> {
        self.bank.as_ref().map(|b| b.config().residual_sigma)
    }

    /// The model's fault channel names.
    #[must_use]
    pub fn fault_names(&self) -> Vec<String> {
        self.engine.observer().fault_names().to_vec()
    }

    /// The counters.
    #[must_use]
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The state reported in the status frame.
    #[must_use]
    pub fn state(&self) -> DaemonState {
        self.state
    }

    /// The last step, if any.
    #[must_use]
    pub fn last_report(&self) -> Option<&StepReport> {
        self.last_report.as_ref()
    }

    /// The frames to send now (after a step or a heartbeat), in order.
    pub fn take_output(&mut self) -> std::vec::Drain<'_, Frame> {
        self.out.drain(..)
    }

    /// The next time [`Core::on_clock`] has something to do [ns]: a tick's deadline, or the
    /// input timeout.
    #[must_use]
    pub fn next_deadline(&self) -> Option<u64> {
        let timeout = self
            .last_step_ns
            .or(self.last_frame_ns)
            .map(|t| t.saturating_add(self.input_timeout_ns));
        match (self.ticks.deadline(), timeout) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// A received frame at monotonic time `now_ns`. Returns whether a step ran (its output is
    /// in [`Core::take_output`]).
    pub fn on_frame(&mut self, frame: &Frame, now_ns: u64) -> bool {
        if frame.error {
            self.counters.error_frames += 1;
            return false;
        }
        let Some(index) = self
            .plan
            .inputs
            .iter()
            .position(|m| m.id == frame.id && m.extended == frame.extended)
        else {
            self.counters.unknown_ids += 1;
            return false;
        };
        let (Some(message), dbc) = (self.plan.inputs.get_mut(index), &self.dbc) else {
            return false;
        };
        let Some(dbc_message) = dbc.messages().get(message.dbc_index) else {
            return false;
        };
        // Decoded into the scratch buffer: a malformed frame leaves the last good values, and
        // a frame that starts the next sample does not change the one being cut.
        let Ok(decoded) = dbc_message.decode(frame.payload(), &mut message.scratch) else {
            self.counters.malformed += 1;
            return false;
        };
        if let (Some(last), Some(now)) = (message.last_counter, decoded.counter)
            && now != (last + 1) % 16
            && now != last
        {
            self.counters.counter_jumps += 1;
        }
        message.last_counter = decoded.counter.or(message.last_counter);
        self.counters.frames_in += 1;
        self.last_frame_ns = Some(now_ns);
        let counter = decoded.counter;
        let mut stepped = false;
        let event = self.ticks.arrive(index, counter, now_ns);
        if event == TickEvent::Late {
            // Its sample has been stepped without it: its values are the newest there are.
            self.counters.late_frames += 1;
            self.accept(index);
        } else if let TickEvent::Cut { missing } = event {
            // This frame starts the next sample: the previous one runs without the missing
            // messages, on the values it had.
            self.step(now_ns, missing);
            stepped = true;
            let event = self.ticks.arrive(index, counter, now_ns);
            self.accept(index);
            if event == TickEvent::Complete {
                self.step(now_ns, 0);
            }
        } else if self.ticks_complete_after(index) {
            self.step(now_ns, 0);
            stepped = true;
        }
        stepped
    }

    /// Moves the decoded values of input message `index` into place.
    fn accept(&mut self, index: usize) {
        if let Some(m) = self.plan.inputs.get_mut(index) {
            std::mem::swap(&mut m.values, &mut m.scratch);
        }
    }

    /// Accepts the values of input message `index` (whose arrival the assembler has just
    /// registered) and says whether that completed the tick.
    fn ticks_complete_after(&mut self, index: usize) -> bool {
        self.accept(index);
        self.ticks.last_event() == TickEvent::Complete
    }

    /// The clock at `now_ns`: cuts a tick past its deadline, or steps with every input stale
    /// after the input timeout. Returns whether a step ran.
    pub fn on_clock(&mut self, now_ns: u64) -> bool {
        if let TickEvent::Cut { missing } = self.ticks.check_deadline(now_ns) {
            self.step(now_ns, missing);
            return true;
        }
        let since = self.last_step_ns.or(self.last_frame_ns);
        if let Some(t) = since
            && now_ns >= t.saturating_add(self.input_timeout_ns)
        {
            self.step(now_ns, SILENT);
            return true;
        }
        false
    }

    /// Runs the engine on the current input values; `missing` has a bit per input message not
    /// received for this sample ([`SILENT`]: none at all for the input timeout).
    fn step(&mut self, now_ns: u64, missing: u64) {
        for slot in &self.plan.input_slots {
            let v = self
                .plan
                .inputs
                .get(slot.message)
                .and_then(|m| m.values.get(slot.signal))
                .copied()
                .unwrap_or(f64::NAN);
            if let Some(x) = self.inputs.get_mut(slot.input) {
                *x = v;
            }
        }
        let stale = missing != 0;
        if stale {
            self.counters.stale_ticks += 1;
        }
        let tick_inputs = match missing {
            0 => TickInputs::Fresh,
            SILENT => TickInputs::Silent,
            _ => TickInputs::Stale,
        };
        // The plant's time between two samples is the sample time, whatever the wall clock
        // says: shorter in an accelerated replay or a lockstep loop, longer after a stall. The
        // compensation's rate limit is per second of plant time.
        let dt_s = self.sample_time_ns as f64 * 1e-9;
        self.plant
            .vectors(&self.inputs, &mut self.u, &mut self.y, &mut self.premises);
        let step = self
            .engine
            .step(&self.u, &self.y, &self.premises, tick_inputs, dt_s);
        // The bank sees the setpoints the plant receives; a stale step (inputs held from the
        // last sample) is not a sample of the plant: the bank's models move on through it,
        // its detectors do not see it.
        let compensating_plant = self.plant_receives == PlantReceives::Compensated;
        let diagnosis = match self.bank.as_mut() {
            Some(bank) => {
                let applied = if compensating_plant && step.u_c.len() == self.u.len() {
                    &step.u_c
                } else {
                    &self.u
                };
                let sample = self.plant.bank_sample(&self.inputs, applied).map(|mut s| {
                    if compensating_plant && let Some(previous) = &self.corrected {
                        // A pitch loop wired to the gateway closes on the substitutes it got
                        // with the last reply, and on its own readings otherwise.
                        s.pitch_feedback_deg = loop_feedback(&s, previous);
                    }
                    s
                });
                match sample {
                    Some(sample) => {
                        if stale {
                            bank.skip(&sample);
                        } else {
                            bank.step(&sample);
                        }
                        // Inputs too old for the compensation are too old to substitute
                        // from: the plant's own readings are then better than held ones.
                        let too_old = step.pass_through.contains(HealthIssue::InputStale)
                            || step.pass_through.contains(HealthIssue::InputSilent);
                        let corrected = if too_old {
                            CorrectedSensors::readings(&sample)
                        } else {
                            bank.corrected(&sample)
                        };
                        self.corrected = Some(corrected);
                        Some(DiagnosisSnapshot::of(bank, corrected))
                    }
                    None => Some(DiagnosisSnapshot::of(bank, CorrectedSensors::default())),
                }
            }
            None => None,
        };
        self.state = if step.compensating {
            DaemonState::Compensating
        } else {
            DaemonState::PassThrough
        };
        self.counters.steps += 1;
        self.last_step_ns = Some(now_ns);
        // The report is kept in place: after the first step its vectors are reused.
        match self.last_report.as_mut() {
            Some(r) => {
                r.step.clone_from(step);
                r.diagnosis = diagnosis;
                r.sample = self.sample;
                r.time_ns = now_ns;
                r.stale = stale;
                r.inputs.clone_from(&self.inputs);
            }
            None => {
                self.last_report = Some(StepReport {
                    sample: self.sample,
                    time_ns: now_ns,
                    inputs: self.inputs.clone(),
                    stale,
                    step: step.clone(),
                    diagnosis,
                });
            }
        }
        if let Some(r) = self.last_report.take() {
            if let Some(d) = &r.diagnosis {
                self.encode_diagnosis(&d.step, &d.corrected);
                // The bank's isolation engages the channels bound to its components, from the
                // next sample on.
                for (j, channel) in self.plant.faults.iter().enumerate() {
                    if let Some(c) = channel.component {
                        let faulty = d.step.is_faulty(c);
                        self.engine.set_diagnosed(j, faulty);
                        // An offset the bank fitted over the episode is a better correction
                        // than the observer's filtered estimate (the converter's, fault 8).
                        let offset = d
                            .step
                            .estimates
                            .get(c)
                            .filter(|e| faulty && e.class == FaultClass::Offset)
                            .map(|e| e.value);
                        self.engine.set_known_fault(j, offset);
                    }
                }
            }
            self.encode_outputs(&r.step);
            self.last_report = Some(r);
        }
        self.sample += 1;
    }

    /// The value of output `quantity` after `step`; counters wrap at `wrap`.
    fn output_value(&self, quantity: Output, step: &EngineStep, wrap: f64) -> f64 {
        let alarm = |j: usize| step.alarms.get(j);
        let severity = |j: usize| {
            alarm(j).map_or(0.0, |a| match a.severity {
                Severity::Normal => 0.0,
                Severity::Warning => 1.0,
                Severity::Critical => 2.0,
            })
        };
        let flag = |b: Option<bool>| if b.unwrap_or(false) { 1.0 } else { 0.0 };
        let get = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        let count = |n: u64| (n as f64) % wrap.max(1.0);
        // A stale sample is reported while the correction rides through it as well.
        let reason = |issue: HealthIssue| {
            flag(Some(
                step.pass_through.contains(issue)
                    || (issue == HealthIssue::InputStale && step.riding_through),
            ))
        };
        match quantity {
            Output::Plant(PlantOutput::Compensated(i)) => get(&step.u_c, i),
            Output::Plant(PlantOutput::Corrected(i)) => get(&step.y_c, i),
            Output::Plant(PlantOutput::FaultEstimate(j)) => get(&step.fault, j),
            Output::Plant(PlantOutput::AlarmActive(j)) => flag(alarm(j).map(|a| a.active)),
            Output::Plant(PlantOutput::AlarmLatched(j)) => flag(alarm(j).map(|a| a.latched)),
            Output::Plant(PlantOutput::AlarmSeverity(j)) => severity(j),
            Output::StatusState => f64::from(self.state as u8),
            Output::StatusReason(issue) => reason(issue),
            Output::StatusMalformedFrames => count(self.counters.malformed),
            Output::StatusStaleTicks => count(self.counters.stale_ticks),
            Output::StatusTxDropped => count(self.external.0),
            Output::StatusLogDropped => count(self.external.1),
            Output::HeartbeatUptime | Output::HeartbeatSequence => 0.0,
        }
    }

    /// Sets the diagnosis signals of the output messages (sent by [`Core::encode_outputs`]).
    fn encode_diagnosis(&mut self, d: &DiagnosisStep, corrected: &CorrectedSensors) {
        use estimation::diagnosis::COMPONENT_COUNT;
        self.diagnosis_latched |= d.faulty;
        // The estimate frame carries the isolated components' quantities in turn (255: none):
        // entry 2c is component c's size, 2c + 1 its damping ratio when it has changed
        // dynamics.
        let entries = 2 * COMPONENT_COUNT;
        let carries = |entry: usize| {
            let c = entry / 2;
            let e = d.estimates.get(c).copied().unwrap_or_default();
            d.faulty & (1 << c) != 0
                && (entry % 2 == 0
                    || (e.class == FaultClass::Dynamics && e.damping_ratio.is_finite()))
        };
        let next_entry = (0..entries)
            .map(|i| (self.estimate_cursor + i) % entries)
            .find(|&entry| carries(entry));
        if let Some(entry) = next_entry {
            self.estimate_cursor = (entry + 1) % entries;
        }
        let next = next_entry.map(|entry| entry / 2);
        let damping = next_entry.is_some_and(|entry| entry % 2 == 1);
        let bit = |set: Components, c: usize| if set & (1 << c) != 0 { 1.0 } else { 0.0 };
        for m in &mut self.plan.outputs {
            m.due = !m.corrected_values;
        }
        for k in 0..self.plan.diagnosis_slots.len() {
            let Some(&slot) = self.plan.diagnosis_slots.get(k) else {
                continue;
            };
            let estimate = |c: usize| d.estimates.get(c).copied().unwrap_or_default();
            let v = match slot.field {
                DiagnosisField::Active(c) => bit(d.faulty, c),
                DiagnosisField::Latched(c) => bit(self.diagnosis_latched, c),
                DiagnosisField::Severity(c) => {
                    2.0 * bit(d.faulty, c) + bit(d.ambiguous & !d.faulty, c)
                }
                DiagnosisField::Class(c) => bit(d.faulty, c) * f64::from(estimate(c).class.code()),
                DiagnosisField::Unexplained => f64::from(u8::from(d.unexplained)),
                DiagnosisField::EstimateComponent => next.map_or(255.0, |c| c as f64),
                DiagnosisField::EstimateClass => {
                    next.map_or(0.0, |c| f64::from(estimate(c).class.code()))
                }
                DiagnosisField::EstimateValue => next
                    .map(|c| {
                        let e = estimate(c);
                        if damping { e.damping_ratio } else { e.value }
                    })
                    .filter(|v| v.is_finite())
                    .unwrap_or(0.0),
                DiagnosisField::EstimateQuantity => f64::from(u8::from(damping)),
                DiagnosisField::CorrectedValue(i) => {
                    if corrected.sources.get(i).is_some_and(|s| s.is_substitute())
                        && let Some(m) = self.plan.outputs.get_mut(slot.message)
                    {
                        m.due = true;
                    }
                    corrected.values.get(i).copied().unwrap_or(f64::NAN)
                }
                DiagnosisField::Substituted(i) => f64::from(u8::from(
                    corrected.sources.get(i).is_some_and(|s| s.is_substitute()),
                )),
                DiagnosisField::Source(i) => {
                    f64::from(corrected.sources.get(i).map_or(0, |s| s.code()))
                }
            };
            if let Some(x) = self
                .plan
                .outputs
                .get_mut(slot.message)
                .and_then(|o| o.values.get_mut(slot.signal))
            {
                *x = v;
            }
        }
    }

    fn encode_outputs(&mut self, step: &EngineStep) {
        for k in 0..self.plan.output_slots.len() {
            let Some(&slot) = self.plan.output_slots.get(k) else {
                continue;
            };
            if slot.quantity.is_heartbeat() {
                continue;
            }
            let v = self.output_value(slot.quantity, step, slot.wrap);
            if let Some(x) = self
                .plan
                .outputs
                .get_mut(slot.message)
                .and_then(|o| o.values.get_mut(slot.signal))
            {
                *x = v;
            }
        }
        // The status goes last: it ends the reply to the sample (a turbine in lockstep waits
        // for it).
        for i in 0..self.plan.outputs.len() {
            let due = self.plan.outputs.get(i).is_some_and(|m| m.due);
            if due && Some(i) != self.plan.heartbeat_message && Some(i) != self.plan.status_message
            {
                self.send_output(i);
            }
        }
        if let Some(i) = self.plan.status_message {
            self.send_output(i);
        }
    }

    /// Counters kept outside the core (frames dropped by the transmit path, log records
    /// dropped), for the status frame.
    pub fn set_external_counters(&mut self, tx_dropped: u64, log_dropped: u64) {
        self.external = (tx_dropped, log_dropped);
    }

    /// Encodes output message `i` (values clamped into their signals' ranges) and queues it.
    fn send_output(&mut self, i: usize) {
        let Some(o) = self.plan.outputs.get_mut(i) else {
            return;
        };
        let Some(m) = self.dbc.messages().get(o.dbc_index) else {
            return;
        };
        for (v, s) in o.values.iter_mut().zip(m.signals()) {
            let clamped = if v.is_finite() {
                v.clamp(s.min.min(s.max), s.max.max(s.min))
            } else {
                // Not sendable: the signal's offset (its raw zero) stands for "no value".
                s.offset.clamp(s.min.min(s.max), s.max.max(s.min))
            };
            if clamped != *v {
                self.counters.saturated += 1;
                *v = clamped;
            }
        }
        let mut data = [0_u8; 8];
        if let Ok(dlc) = m.encode(&o.values, o.counter, &mut data) {
            o.counter = (o.counter + 1) % 16;
            let payload = data.get(..dlc).unwrap_or(&data[..]);
            self.out.push(Frame::classic(m.id, m.extended, payload));
        }
    }

    /// The heartbeat frame at monotonic `now_ns` (queued in [`Core::take_output`]).
    pub fn on_heartbeat(&mut self, now_ns: u64) {
        self.heartbeat = self.heartbeat.wrapping_add(1);
        for &slot in &self.plan.output_slots {
            let value = match slot.quantity {
                Output::HeartbeatUptime => now_ns as f64 * 1e-9,
                Output::HeartbeatSequence => (self.heartbeat as f64) % slot.wrap,
                _ => continue,
            };
            if let Some(x) = self
                .plan
                .outputs
                .get_mut(slot.message)
                .and_then(|o| o.values.get_mut(slot.signal))
            {
                *x = value;
            }
        }
        if let Some(m) = self.plan.heartbeat_message {
            self.send_output(m);
        }
    }
}

/// Per blade, what a pitch loop wired to the gateway closes on: the mean of its two readings,
/// each replaced by the gateway's last corrected value while that was a substitute (the reply
/// to the previous sample: the loop has this sample's readings but not yet the reply to them).
fn loop_feedback(
    sample: &estimation::diagnosis::PlantSample,
    previous: &CorrectedSensors,
) -> [f64; 3] {
    let readings = sample.sensors();
    let used = |i: usize| match previous.sources.get(i) {
        Some(s) if s.is_substitute() => previous.values.get(i).copied().unwrap_or(f64::NAN),
        _ => readings.get(i).copied().unwrap_or(f64::NAN),
    };
    // Indices of pitchk_m1 in estimation::diagnosis::SENSOR_NAMES (pitchk_m2 follows).
    core::array::from_fn(|blade| {
        let i = 7 + 2 * blade;
        0.5 * (used(i) + used(i + 1))
    })
}

#[cfg(test)]
mod tests {
    use super::Output;

    #[test]
    fn every_daemon_output_is_one_the_core_sends() {
        for name in crate::plant::DAEMON_OUTPUTS {
            assert!(Output::daemon(name).is_some(), "{name}");
        }
        assert_eq!(Output::daemon("fault_torque_actuator"), None);
    }
}
