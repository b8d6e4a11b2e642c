//! The daemon's configuration: one TOML file with defaults for everything but the files and
//! the alarm levels, validated as a whole at start (and by `fdid check`) with errors that name
//! the file, the key and the problem.
//!
//! ```toml
//! [bus]
//! interface = "can0"
//!
//! [files]
//! dbc = "/usr/share/fdid/turbine.dbc"
//! model = "/usr/share/fdid/turbine-ts-model.toml"
//! gains = "/usr/share/fdid/turbine-gains.toml"
//!
//! [alarms]
//! sigma = [21.1, 0.0122]   # fault-free σ of each fault estimate (fdid analyze --calibrate)
//!
//! [log]
//! dir = "/var/log/fdid"
//! ```
//!
//! Every key with its default: `examples/fdid.toml`. Relative paths are relative to the
//! configuration file's folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;
use textfile::Problems;

/// Why a configuration is not usable: every problem found, each with the file, line, column
/// and key, rendered with the source line (`textfile`).
pub type ConfigError = textfile::FileError;

/// `[bus]`: the CAN interface and the timing of the tick assembly.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BusConfig {
    /// Interface name (`can0`, `vcan0`).
    pub interface: String,
    /// After the first input frame of a sample, how long to wait for the others before the
    /// step runs with the missing ones stale [ms]. Shorter than the input timeout. Below the
    /// sample time (the default) a lost frame is noticed within the sample; at or above it, a
    /// sample is also cut by the first frame of the next one, so a lost frame is noticed one
    /// sample late, and frames of a sample spread by a stalled sender or relay (an emulator, a
    /// gateway forwarding in bursts) still make one complete step.
    pub tick_deadline_ms: u64,
    /// With no input frame at all for this long, a step runs with every input stale, so the
    /// bus sees the pass-through status [ms].
    pub input_timeout_ms: u64,
    /// Attempts of a send that fails with a full transmit queue (ENOBUFS) before the frame is
    /// dropped and counted.
    pub tx_attempts: u32,
    /// Pause between those attempts [µs].
    pub tx_retry_delay_us: u64,
    /// Pause before reopening the interface after it failed (went down) [ms].
    pub reconnect_ms: u64,
    /// Period of the heartbeat frame [ms].
    pub heartbeat_ms: u64,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            interface: "can0".into(),
            tick_deadline_ms: 5,
            input_timeout_ms: 50,
            tx_attempts: 4,
            tx_retry_delay_us: 250,
            reconnect_ms: 500,
            heartbeat_ms: 100,
        }
    }
}

/// `[files]`: the DBC, the model and its gains.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilesConfig {
    /// The DBC file describing every frame.
    pub dbc: PathBuf,
    /// The T-S model file.
    pub model: PathBuf,
    /// The gains file designed for it.
    pub gains: PathBuf,
    /// The plant interface (`daemon/src/plant/`): the bus quantities and what the model's
    /// names mean there. Default: the built-in benchmark turbine (`examples/turbine-plant.toml`).
    #[serde(default)]
    pub plant: Option<PathBuf>,
}

/// What the plant receives, for the observer's input `u`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantReceives {
    /// The compensated command, when the daemon's output drives the actuators.
    Compensated,
    /// The controller's own command (monitoring only).
    Raw,
}

/// `[engine]`: the estimation engine.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EngineSection {
    /// Sample time of the turbine controller [ms].
    pub sample_time_ms: u64,
    /// Time constant of the low-pass on the fault estimates used by the compensation and the
    /// alarms [s]; 0 for the raw estimates.
    pub fault_filter_s: f64,
    /// Alarms are held off for this long after start [s].
    pub alarm_startup_s: f64,
    /// What the plant receives.
    pub plant_receives: PlantReceives,
}

impl Default for EngineSection {
    fn default() -> Self {
        Self {
            sample_time_ms: 10,
            fault_filter_s: 1.0,
            alarm_startup_s: 10.0,
            plant_receives: PlantReceives::Compensated,
        }
    }
}

/// `[alarms]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlarmsConfig {
    /// Fault-free σ of each fault estimate, in the model's fault order (channel units); the
    /// thresholds derive from it (`AlarmConfig::from_noise`).
    pub sigma: Vec<f64>,
}

/// `[compensation]`: limits on the corrections, one entry per fault channel in the model's
/// order (torque actuator [N*m], rotor-speed sensor [rad/s] for the shipped model). Empty (the
/// default): the plant file's limits of each channel.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompensationSection {
    /// Largest correction applied [channel unit].
    pub max_correction: Vec<f64>,
    /// Largest change of the correction per second [channel unit/s].
    pub max_rate_per_s: Vec<f64>,
    /// A fault estimate beyond this is implausible: pass-through [channel unit].
    pub plausible_max: Vec<f64>,
    /// Longest run of stale samples (a frame late or missing, the others in) the last
    /// correction is held through instead of passing the command through [ms]; whole samples
    /// of it count (`estimation::runtime::compensation`, "Riding through stale samples"). At
    /// most [`MAX_STALE_HOLD_MS`]; 0: none.
    pub stale_hold_ms: u64,
    /// When a channel's correction is applied: `while_diagnosed` (its alarm is raised or the
    /// diagnosis bank isolated the plant file's `component` of the channel; on a healthy
    /// turbine the commands and readings pass unchanged) or `always` (the thesis's (4-22),
    /// (4-26) as written: the correction carries the estimate's noise).
    pub engage: Engage,
}

/// `compensation.engage`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Engage {
    /// While the channel's fault is diagnosed.
    WhileDiagnosed,
    /// On every sample the compensation is active.
    Always,
}

/// Largest `compensation.stale_hold_ms`: a hold as long as the re-engage hold-off would keep
/// a correction nothing confirms for longer than the daemon waits before trusting a new one.
pub const MAX_STALE_HOLD_MS: u64 = 1000;

impl Default for CompensationSection {
    fn default() -> Self {
        Self {
            max_correction: Vec::new(),
            max_rate_per_s: Vec::new(),
            plausible_max: Vec::new(),
            stale_hold_ms: 100,
            engage: Engage::WhileDiagnosed,
        }
    }
}

/// `[log]`: the MCAP log.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogSection {
    /// Folder of the log files (created if missing).
    pub dir: PathBuf,
    /// A new file after this size [MiB].
    pub max_file_mib: u64,
    /// A new file after this time [min].
    pub max_file_minutes: u64,
    /// A chunk is closed (and survives a crash) at least this often [s].
    pub flush_interval_s: f64,
    /// Records queued for the writer thread before new ones are dropped (and counted).
    pub queue_capacity: usize,
    /// Also log the residual-level diagnostics: `/estimates/residual` (the observer's output
    /// residual), `/diagnosis/residuals` and `/diagnosis/scales` (the bank's residuals and
    /// their noise scales). About 82 MB per hour at 100 Hz; every value of them is what
    /// `fdid analyze` gives again from the log's frames (`fdid analyze --input <log> --out`).
    pub residuals: bool,
}

impl Default for LogSection {
    fn default() -> Self {
        Self {
            dir: PathBuf::from("/var/log/fdid"),
            max_file_mib: 256,
            max_file_minutes: 60,
            flush_interval_s: 2.0,
            queue_capacity: 8192,
            residuals: false,
        }
    }
}

/// `[diagnosis.plant]`: the plant constants of the residual generators; each one left out is
/// the benchmark turbine's (`estimation::diagnosis::PlantConstants::benchmark`). The keys are
/// the constants' names.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiagnosisPlant {
    /// Gear ratio `N_g` [-].
    pub gear_ratio: Option<f64>,
    /// Converter bandwidth `α_gc` [rad/s].
    pub converter_bandwidth_rad_s: Option<f64>,
    /// Generator efficiency `η_gc` [-].
    pub generator_efficiency: Option<f64>,
    /// Pitch actuator natural frequency `ω_n` [rad/s].
    pub pitch_natural_frequency_rad_s: Option<f64>,
    /// Pitch actuator damping ratio `ζ` [-].
    pub pitch_damping_ratio: Option<f64>,
    /// Rotor radius `R` [m].
    pub rotor_radius_m: Option<f64>,
    /// Air density `ρ` [kg/m³].
    pub air_density_kg_m3: Option<f64>,
    /// Rotor inertia `J_r` [kg·m²].
    pub rotor_inertia_kg_m2: Option<f64>,
    /// Generator inertia `J_g` [kg·m²].
    pub generator_inertia_kg_m2: Option<f64>,
    /// Rotor viscous friction `B_r` [N·m·s/rad].
    pub rotor_damping_nms_per_rad: Option<f64>,
    /// Generator viscous friction `B_g` [N·m·s/rad].
    pub generator_damping_nms_per_rad: Option<f64>,
    /// Nominal drive-train efficiency `η_dt` [-].
    pub drive_train_efficiency: Option<f64>,
}

impl DiagnosisPlant {
    /// The plant constants at `sample_time_s` with the anemometer's calibration.
    #[must_use]
    pub fn constants(
        &self,
        sample_time_s: f64,
        wind_offset_m_s: f64,
        wind_gain: f64,
    ) -> estimation::diagnosis::PlantConstants {
        let b = estimation::diagnosis::PlantConstants::benchmark();
        estimation::diagnosis::PlantConstants {
            sample_time_s,
            gear_ratio: self.gear_ratio.unwrap_or(b.gear_ratio),
            converter_bandwidth_rad_s: self
                .converter_bandwidth_rad_s
                .unwrap_or(b.converter_bandwidth_rad_s),
            generator_efficiency: self.generator_efficiency.unwrap_or(b.generator_efficiency),
            pitch_natural_frequency_rad_s: self
                .pitch_natural_frequency_rad_s
                .unwrap_or(b.pitch_natural_frequency_rad_s),
            pitch_damping_ratio: self.pitch_damping_ratio.unwrap_or(b.pitch_damping_ratio),
            rotor_radius_m: self.rotor_radius_m.unwrap_or(b.rotor_radius_m),
            air_density_kg_m3: self.air_density_kg_m3.unwrap_or(b.air_density_kg_m3),
            rotor_inertia_kg_m2: self.rotor_inertia_kg_m2.unwrap_or(b.rotor_inertia_kg_m2),
            generator_inertia_kg_m2: self
                .generator_inertia_kg_m2
                .unwrap_or(b.generator_inertia_kg_m2),
            rotor_damping_nms_per_rad: self
                .rotor_damping_nms_per_rad
                .unwrap_or(b.rotor_damping_nms_per_rad),
            generator_damping_nms_per_rad: self
                .generator_damping_nms_per_rad
                .unwrap_or(b.generator_damping_nms_per_rad),
            drive_train_efficiency: self
                .drive_train_efficiency
                .unwrap_or(b.drive_train_efficiency),
            wind_offset_m_s,
            wind_gain,
            aero: b.aero,
        }
    }
}

/// `[diagnosis]` as written: the bank of residual generators (`estimation::diagnosis`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct DiagnosisFile {
    #[serde(default = "default_warm_up_s")]
    warm_up_s: f64,
    #[serde(default = "default_clear_after_s")]
    clear_after_s: f64,
    wind_offset_m_s: f64,
    wind_gain: f64,
    residual_sigma: BTreeMap<String, f64>,
    sensor_sigma: BTreeMap<String, f64>,
    #[serde(default)]
    plant: DiagnosisPlant,
}

fn default_warm_up_s() -> f64 {
    1.0
}

fn default_clear_after_s() -> f64 {
    3.0
}

/// `[diagnosis]`, checked: every residual and sensor has its fault-free σ, in the bank's order.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosisSection {
    /// Time after start-up before the detectors run [s].
    pub warm_up_s: f64,
    /// Quiet time after which an episode's alarms clear [s].
    pub clear_after_s: f64,
    /// Fault-free σ of each residual, by `estimation::diagnosis::RESIDUAL_NAMES`.
    pub residual_sigma: [f64; estimation::diagnosis::RESIDUAL_COUNT],
    /// Fault-free noise of each sensor, by `estimation::diagnosis::SENSOR_NAMES`.
    pub sensor_sigma: [f64; estimation::diagnosis::SENSOR_COUNT],
    /// The anemometer's calibration `v = wind_gain · (v_m − wind_offset_m_s)` of the
    /// drive-train balance [m/s].
    pub wind_offset_m_s: f64,
    /// Gain of the same calibration [-].
    pub wind_gain: f64,
    /// The plant constants.
    pub plant: DiagnosisPlant,
}

impl DiagnosisSection {
    /// The bank's configuration at `sample_time_s` with the bus resolution of each sensor.
    #[must_use]
    pub fn bank_config(
        &self,
        sample_time_s: f64,
        sensor_quantum: [f64; estimation::diagnosis::SENSOR_COUNT],
    ) -> estimation::diagnosis::DiagnosisConfig {
        estimation::diagnosis::DiagnosisConfig {
            constants: self.constants(sample_time_s),
            residual_sigma: self.residual_sigma,
            sensor_sigma: self.sensor_sigma,
            sensor_quantum,
            warm_up_s: self.warm_up_s,
            clear_after_s: self.clear_after_s,
        }
    }

    /// The plant constants at `sample_time_s`.
    #[must_use]
    pub fn constants(&self, sample_time_s: f64) -> estimation::diagnosis::PlantConstants {
        self.plant
            .constants(sample_time_s, self.wind_offset_m_s, self.wind_gain)
    }

    /// The section as TOML, for a configuration file (what `fdid analyze --calibrate` prints).
    #[must_use]
    pub fn to_toml(config: &estimation::diagnosis::DiagnosisConfig) -> String {
        use std::fmt::Write as _;
        let mut out = String::from("[diagnosis]\n");
        let _ = writeln!(out, "warm_up_s = {:?}", config.warm_up_s);
        let _ = writeln!(out, "clear_after_s = {:?}", config.clear_after_s);
        let c = &config.constants;
        let _ = writeln!(out, "wind_offset_m_s = {:.6}", c.wind_offset_m_s);
        let _ = writeln!(out, "wind_gain = {:.6}", c.wind_gain);
        out.push_str("\n[diagnosis.residual_sigma]\n");
        for (name, v) in estimation::diagnosis::RESIDUAL_NAMES
            .iter()
            .zip(config.residual_sigma)
        {
            let _ = writeln!(out, "{name} = {v:.6e}");
        }
        out.push_str("\n[diagnosis.sensor_sigma]\n");
        for (name, v) in estimation::diagnosis::SENSOR_NAMES
            .iter()
            .zip(config.sensor_sigma)
        {
            let _ = writeln!(out, "{name} = {v:.6e}");
        }
        out
    }
}

/// The values of `table` for every one of `names`, in that order: unknown and missing names
/// and values that are not finite and positive are problems.
fn named_values<const N: usize>(
    problems: &mut Problems<'_>,
    table: &str,
    given: &BTreeMap<String, f64>,
    names: &[&str; N],
    allow_zero: bool,
) -> [f64; N] {
    for unknown in given.keys().filter(|k| !names.contains(&k.as_str())) {
        let key = format!("{table}.{unknown}");
        let span = textfile::key_span_of(problems.text(), &key).unwrap_or_default();
        problems.unknown(span, key, unknown, "name", names);
    }
    let mut out = [0.0; N];
    for (slot, name) in out.iter_mut().zip(names) {
        let key = format!("{table}.{name}");
        match given.get(*name) {
            None => problems.key(
                table,
                format!("`{name}` is missing (give every one of {N})"),
            ),
            Some(&v) if v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0)) => *slot = v,
            Some(&v) => problems.key(
                &key,
                format!(
                    "{v} must be a finite number {}",
                    if allow_zero { "≥ 0" } else { "> 0" }
                ),
            ),
        }
    }
    out
}

/// Checks `[diagnosis]`.
fn diagnosis_section(problems: &mut Problems<'_>, raw: &DiagnosisFile) -> DiagnosisSection {
    let residual_sigma = named_values(
        problems,
        "diagnosis.residual_sigma",
        &raw.residual_sigma,
        &estimation::diagnosis::RESIDUAL_NAMES,
        false,
    );
    let sensor_sigma = named_values(
        problems,
        "diagnosis.sensor_sigma",
        &raw.sensor_sigma,
        &estimation::diagnosis::SENSOR_NAMES,
        true,
    );
    for (name, value) in [
        ("diagnosis.warm_up_s", raw.warm_up_s),
        ("diagnosis.clear_after_s", raw.clear_after_s),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            problems.key(name, format!("{value} must be a finite number ≥ 0"));
        }
    }
    // The sample time is checked with the engine's; any valid one checks the rest here.
    let constants = raw
        .plant
        .constants(0.01, raw.wind_offset_m_s, raw.wind_gain);
    if let Some(name) = constants.problem() {
        let key = if name.starts_with("wind_") {
            format!("diagnosis.{name}")
        } else {
            format!("diagnosis.plant.{name}")
        };
        problems.key(
            &key,
            estimation::diagnosis::PlantConstants::expectation(name),
        );
    }
    DiagnosisSection {
        warm_up_s: raw.warm_up_s,
        clear_after_s: raw.clear_after_s,
        residual_sigma,
        sensor_sigma,
        wind_offset_m_s: raw.wind_offset_m_s,
        wind_gain: raw.wind_gain,
        plant: raw.plant.clone(),
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileConfig {
    #[serde(default)]
    bus: BusConfig,
    files: FilesConfig,
    #[serde(default)]
    engine: EngineSection,
    alarms: AlarmsConfig,
    #[serde(default)]
    compensation: CompensationSection,
    #[serde(default)]
    diagnosis: Option<DiagnosisFile>,
    #[serde(default)]
    log: LogSection,
    /// Bus input → `Message.Signal` of the DBC, over the plant file's defaults.
    #[serde(default)]
    inputs: BTreeMap<String, String>,
    /// Output quantity → `Message.Signal`, over the plant file's defaults.
    #[serde(default)]
    outputs: BTreeMap<String, String>,
}

/// A signal of the DBC: message and signal name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SignalRef {
    /// Message name.
    pub message: String,
    /// Signal name.
    pub signal: String,
}

impl SignalRef {
    /// `text` as `Message.Signal` (both parts non-empty, one dot).
    #[must_use]
    pub fn parse(text: &str) -> Option<Self> {
        match text.split_once('.') {
            Some((m, s)) if !m.is_empty() && !s.is_empty() && !s.contains('.') => Some(Self {
                message: m.to_owned(),
                signal: s.to_owned(),
            }),
            _ => None,
        }
    }
}

/// The validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// The file it was read from.
    pub path: PathBuf,
    /// Its text, to locate the keys of later errors ([`Config::error`]).
    text: String,
    /// `[bus]`.
    pub bus: BusConfig,
    /// `[files]`, paths resolved against the file's folder.
    pub files: FilesConfig,
    /// `[engine]`.
    pub engine: EngineSection,
    /// `[alarms]`.
    pub alarms: AlarmsConfig,
    /// `[compensation]`.
    pub compensation: CompensationSection,
    /// `[diagnosis]`, if given: the bank of residual generators runs beside the observer.
    pub diagnosis: Option<DiagnosisSection>,
    /// `[log]`, the folder resolved against the file's folder.
    pub log: LogSection,
    /// `[inputs]`: bus inputs of the plant interface bound to another DBC signal than its
    /// default (checked against the plant file by [`crate::run::Setup::load`]).
    pub inputs: BTreeMap<String, SignalRef>,
    /// `[outputs]`: the same for output quantities.
    pub outputs: BTreeMap<String, SignalRef>,
}

/// `text` as `Message.Signal`, or a problem of `key`.
fn parse_signal_ref(problems: &mut Problems<'_>, key: &str, text: &str) -> Option<SignalRef> {
    let r = SignalRef::parse(text);
    if r.is_none() {
        problems.key(key, format!("`{text}` is not `Message.Signal`"));
    }
    r
}

/// The signals of `table` (`Message.Signal` each; which names exist is the plant file's).
fn mapping(
    problems: &mut Problems<'_>,
    table: &str,
    given: &BTreeMap<String, String>,
) -> BTreeMap<String, SignalRef> {
    given
        .iter()
        .filter_map(|(name, text)| {
            let key = format!("{table}.{name}");
            Some((name.clone(), parse_signal_ref(problems, &key, text)?))
        })
        .collect()
}

/// Checks the values of `raw` that serde cannot: every problem is pushed, none stops the pass.
fn validate(raw: &FileConfig, problems: &mut Problems<'_>) {
    let b = &raw.bus;
    if b.interface.is_empty() || b.interface.len() > 15 || b.interface.contains('/') {
        problems.key(
            "bus.interface",
            format!(
                "`{}` is not an interface name (1 to 15 characters, no `/`)",
                b.interface
            ),
        );
    }
    for (name, value) in [
        ("bus.tick_deadline_ms", b.tick_deadline_ms),
        ("bus.input_timeout_ms", b.input_timeout_ms),
        ("bus.heartbeat_ms", b.heartbeat_ms),
        ("bus.reconnect_ms", b.reconnect_ms),
        ("bus.tx_attempts", u64::from(b.tx_attempts)),
        ("engine.sample_time_ms", raw.engine.sample_time_ms),
        ("log.max_file_mib", raw.log.max_file_mib),
        ("log.max_file_minutes", raw.log.max_file_minutes),
        ("log.queue_capacity", raw.log.queue_capacity as u64),
    ] {
        if value == 0 {
            problems.key(name, "must be at least 1");
        }
    }
    if b.tick_deadline_ms != 0 && b.tick_deadline_ms >= b.input_timeout_ms {
        problems.key(
            "bus.tick_deadline_ms",
            format!(
                "{} ms must be shorter than the input timeout bus.input_timeout_ms = {} ms",
                b.tick_deadline_ms, b.input_timeout_ms
            ),
        );
    }
    let e = &raw.engine;
    for (name, value) in [
        ("engine.fault_filter_s", e.fault_filter_s),
        ("engine.alarm_startup_s", e.alarm_startup_s),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            problems.key(name, format!("{value} must be a finite number ≥ 0"));
        }
    }
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(raw.log.flush_interval_s) {
        problems.key(
            "log.flush_interval_s",
            format!(
                "{} must be a positive number of seconds",
                raw.log.flush_interval_s
            ),
        );
    }
    if raw.alarms.sigma.is_empty() {
        problems.key(
            "alarms.sigma",
            "give the fault-free σ of each fault channel",
        );
    }
    let comp = &raw.compensation;
    if comp.stale_hold_ms > MAX_STALE_HOLD_MS {
        problems.key(
            "compensation.stale_hold_ms",
            format!(
                "{} ms is longer than {MAX_STALE_HOLD_MS} ms, the re-engage hold-off: a \
                 correction would be held longer than a new one is checked",
                comp.stale_hold_ms
            ),
        );
    }
    for (name, values) in [
        ("alarms.sigma", &raw.alarms.sigma),
        ("compensation.max_correction", &comp.max_correction),
        ("compensation.max_rate_per_s", &comp.max_rate_per_s),
        ("compensation.plausible_max", &comp.plausible_max),
    ] {
        if name.starts_with("compensation") && values.len() != comp.max_correction.len() {
            problems.key(
                name,
                format!(
                    "{} entries, but compensation.max_correction has {}",
                    values.len(),
                    comp.max_correction.len()
                ),
            );
        }
        for (i, v) in values.iter().enumerate().filter(|(_, v)| !positive(**v)) {
            problems.key(
                &format!("{name}[{}]", i + 1),
                format!("entry {} = {v} must be a positive number", i + 1),
            );
        }
    }
}

impl Config {
    /// Reads and checks the file's own content (syntax, keys, values, mappings); the files it
    /// names are checked by [`crate::run::Setup::load`].
    ///
    /// # Errors
    /// [`ConfigError`] listing every problem with its line, column and key.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::unreadable(path.display().to_string(), &e))?;
        Self::parse(&text, path)
    }

    /// [`Config::load`] on text already read; `path` names it and anchors relative paths.
    ///
    /// # Errors
    /// As [`Config::load`].
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let mut problems = Problems::new(text, path.display().to_string());
        let Some(raw) = problems.read_toml::<FileConfig>() else {
            return Err(problems.into_error());
        };
        validate(&raw, &mut problems);
        let inputs = mapping(&mut problems, "inputs", &raw.inputs);
        let outputs = mapping(&mut problems, "outputs", &raw.outputs);
        let diagnosis = raw
            .diagnosis
            .as_ref()
            .map(|d| diagnosis_section(&mut problems, d));
        problems.finish()?;
        let base = path.parent().unwrap_or(Path::new("."));
        let resolve = |p: &Path| {
            if p.is_absolute() {
                p.to_owned()
            } else {
                base.join(p)
            }
        };
        let files = FilesConfig {
            dbc: resolve(&raw.files.dbc),
            model: resolve(&raw.files.model),
            gains: resolve(&raw.files.gains),
            plant: raw.files.plant.as_deref().map(resolve),
        };
        let mut log = raw.log;
        log.dir = resolve(&log.dir);
        Ok(Self {
            path: path.to_owned(),
            text: text.to_owned(),
            bus: raw.bus,
            files,
            engine: raw.engine,
            alarms: raw.alarms,
            compensation: raw.compensation,
            diagnosis,
            log,
            inputs,
            outputs,
        })
    }

    /// The sample time.
    #[must_use]
    pub fn sample_time(&self) -> Duration {
        Duration::from_millis(self.engine.sample_time_ms)
    }

    /// Every quantity of `quantities` (name and default `Message.Signal`: the plant
    /// interface's inputs or outputs) with its signal: this file's `table` (`inputs` or
    /// `outputs`) where it gives one, else the default. An entry of `table` for a quantity not
    /// among them is an error with a did-you-mean.
    ///
    /// # Errors
    /// [`ConfigError`] naming the key.
    pub fn bound<'q>(
        &self,
        table: &str,
        quantities: impl IntoIterator<Item = (&'q str, &'q str)>,
    ) -> Result<Vec<(String, SignalRef)>, ConfigError> {
        let quantities: Vec<(&str, &str)> = quantities.into_iter().collect();
        let overrides = if table == "outputs" {
            &self.outputs
        } else {
            &self.inputs
        };
        let names: Vec<&str> = quantities.iter().map(|&(name, _)| name).collect();
        if let Some(unknown) = overrides.keys().find(|k| !names.contains(&k.as_str())) {
            return Err(self.unknown_key(table, unknown, &format!("{table} signal"), &names));
        }
        quantities
            .iter()
            .map(|&(name, default)| {
                let r = match overrides.get(name) {
                    Some(r) => r.clone(),
                    // The plant file checked its defaults when it was read.
                    None => SignalRef::parse(default).ok_or_else(|| {
                        self.error(table, format!("`{name}` is not `Message.Signal`"))
                    })?,
                };
                Ok((name.to_owned(), r))
            })
            .collect()
    }

    /// An error about key `table.name` that is not one of `allowed`, with a did-you-mean.
    #[must_use]
    pub fn unknown_key(
        &self,
        table: &str,
        name: &str,
        what: &str,
        allowed: &[&str],
    ) -> ConfigError {
        let mut problems = Problems::new(&self.text, self.path.display().to_string());
        let key = format!("{table}.{name}");
        let span = textfile::key_span_of(&self.text, &key).unwrap_or_default();
        problems.unknown(span, key, name, what, allowed);
        problems.into_error()
    }

    /// An error about `key` of this file, located at the key when the file gives it (else at
    /// its table).
    #[must_use]
    pub fn error(&self, key: &str, problem: impl Into<String>) -> ConfigError {
        let mut problems = Problems::new(&self.text, self.path.display().to_string());
        problems.key(key, problem);
        problems.into_error()
    }
}
