//! Writers for runs: MCAP (CDR messages with ROS 2 message schemas, see [`logformat`]) and CSV.
//!
//! A run is a stream of [`Sample`]s, one per controller tick (440 000 for the 4400 s benchmark at
//! 100 Hz). The simulation loop hands each sample to one or more [`RunWriter`]s:
//!
//! - [`McapRunWriter`]: the primary output, an MCAP file for post-analysis and viewers;
//! - [`CsvRunWriter`]: one wide CSV table for spreadsheets and quick scripts.
//!
//! They write to any [`std::io::Write`] (the MCAP writer also needs [`std::io::Seek`]);
//! [`PendingFile`] is the file to give them so that an output only appears under its final name
//! once it is complete.
//!
//! # MCAP layout
//!
//! Header profile `""`, library `synth <version>`; zstd-compressed chunks (level 1, 8 MiB
//! uncompressed, compressed on one worker thread), with the usual summary and indexes; no
//! wall-clock time anywhere, so the same scenario gives byte-identical files. Every message is
//! little-endian CDR (`message_encoding = "cdr"`) and every channel has a ROS 2 message
//! definition (`encoding = "ros2msg"`, schema names `synth/msg/…`, each field commented with
//! its description and unit), so Foxglove and the Python `mcap-ros2-support` decoder read the
//! files as they are. For sample `k`, `log_time = publish_time = k · round(Ts · 10⁹)` ns (exact
//! integer arithmetic, `Ts` the scenario's sample time) and `sequence = k`. Each sample gives
//! one message on each of these topics, in this order:
//!
//! | Topic | Schema | Content |
//! |---|---|---|
//! | `/truth/state` | `synth/msg/TruthState` | `time_s` and the fields of [`TruthState`](crate::record::TruthState); per-blade values as `float64[3]` |
//! | `/truth/signals` | `synth/msg/TruthSignals` | `time_s`, the fields of [`TruthSignals`](crate::record::TruthSignals), then `true_<sensor>` per sensor (noise-free, fault-free values) |
//! | `/sensors/measured` | `synth/msg/SensorsMeasured` | `time_s` and the 13 measured values, one field per sensor name |
//! | `/controller/commands` | `synth/msg/ControllerCommands` | `time_s` and the fields of [`Commands`](crate::record::Commands) in declaration order: the controller's references, the actuator inputs, then what the controller read and the setpoints sent (differing from the references and the measured values only with a [`LoopElement`](crate::closed_loop::LoopElement) in the loop); last `region` (`uint8`, constants `PARTIAL_LOAD = 0`, `FULL_LOAD = 1`) |
//! | `/faults/truth` | `synth/msg/FaultsTruth` | `time_s`, then `active` (`bool[N]`), `severity` and `magnitude` (`float64[N]`), element `i` for the scenario's `i`-th fault (only `time_s` when there are none) |
//!
//! Before the first sample, at log time 0, one message on `/faults/declared`
//! (`synth/msg/FaultsDeclared`): `count`, then `name`, `kind`, `target` and `unit` (`string[N]`)
//! of each fault. Fault `kind` is one of `sensor_fixed`, `sensor_gain`, `sensor_offset`,
//! `sensor_drift`, `actuator_loss`, `actuator_offset`, `pitch_dynamics`,
//! `drivetrain_efficiency`; `target` is the sensor or actuator name (`pitch1`…`pitch3` for
//! `pitch_dynamics`) or `drive_train`; `unit` is the unit of `magnitude` (see [`FaultLabel`]).
//!
//! The file also holds a metadata record `scenario` (name, description, seed, duration_s,
//! sample_time_s, plant_step_s, fault_count, synth_version) and an attachment `scenario.toml`
//! (`application/toml`) with the scenario's source text.
//!
//! # CSV layout
//!
//! See [`csv`]: one header row, then one row per sample; units in brackets in the header names
//! (`measured.rotor_speed_m1[rad/s]`).

pub mod candump;
pub mod csv;
pub mod mcap;
pub mod pending;

use std::io;
use std::path::PathBuf;

pub use candump::{CandumpRunWriter, SampleFrames, SampleInput};
pub use csv::CsvRunWriter;
pub use mcap::McapRunWriter;
pub use pending::PendingFile;

use crate::record::Sample;
use crate::scenario::{ActuatorFault, ActuatorId, FaultKind, SensorFault};
use crate::sensors::SensorId;

/// Errors of the run writers.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// An I/O error on a named file.
    #[error("{}: {source}", .path.display())]
    File {
        /// The file (or folder) concerned.
        path: PathBuf,
        /// What went wrong.
        #[source]
        source: io::Error,
    },
    /// An I/O error on an output stream whose path is not known here.
    #[error("writing output: {0}")]
    Io(#[from] io::Error),
    /// The MCAP library failed (usually an I/O error of the underlying stream).
    #[error("MCAP: {0}")]
    Mcap(#[from] ::mcap::McapError),
    /// The scenario's sample time cannot be expressed as a positive whole number of nanoseconds.
    #[error("sample time {0} s is not a positive number of nanoseconds")]
    SampleTime(f64),
    /// The log time of a sample does not fit in 64 bits of nanoseconds.
    #[error("log time of sample {index} overflows 64-bit nanoseconds")]
    TimeOverflow {
        /// Index of the sample.
        index: u64,
    },
    /// A sample does not carry one fault value per scenario fault.
    #[error("sample {index} has {found} fault values, the scenario declares {expected} faults")]
    FaultCount {
        /// Index of the sample.
        index: u64,
        /// Number of faults in the scenario.
        expected: usize,
        /// Number of fault values in the sample.
        found: usize,
    },
}

/// Something that consumes the samples of a run, so that the simulation loop can feed several
/// outputs. Finishing is writer-specific (each writer's `finish`).
pub trait RunWriter {
    /// Writes one sample; samples come in index order.
    fn write_sample(&mut self, s: &Sample) -> Result<(), OutputError>;
}

/// How a fault is labelled in outputs: its kind, what it affects, and the unit of its
/// [`magnitude`](crate::record::FaultValue::magnitude).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultLabel {
    /// Kind as written in scenario files: `sensor_fixed`, `sensor_gain`, `sensor_offset`,
    /// `sensor_drift`, `actuator_loss`, `actuator_offset`, `pitch_dynamics`,
    /// `drivetrain_efficiency`.
    pub kind: &'static str,
    /// Sensor name, actuator name (`generator_torque`, `pitch1`…`pitch3`), or `drive_train`.
    pub target: &'static str,
    /// Unit of the magnitude: the sensor's unit for sensor faults, `N*m` or `deg` for actuator
    /// faults, `rad/s` for `pitch_dynamics` (the natural-frequency deviation), `1` for the
    /// drive-train efficiency.
    pub unit: &'static str,
}

impl FaultLabel {
    /// The label of a fault kind.
    pub fn of(kind: &FaultKind) -> Self {
        match *kind {
            FaultKind::Sensor { sensor, mode } => Self {
                kind: match mode {
                    SensorFault::FixedValue(_) => "sensor_fixed",
                    SensorFault::Gain(_) => "sensor_gain",
                    SensorFault::Offset(_) => "sensor_offset",
                    SensorFault::Drift { .. } => "sensor_drift",
                },
                target: sensor.name(),
                unit: sensor.dimension().unit(),
            },
            FaultKind::Actuator { actuator, mode } => Self {
                kind: match mode {
                    ActuatorFault::LossOfEffectiveness { .. } => "actuator_loss",
                    ActuatorFault::Offset(_) => "actuator_offset",
                },
                target: actuator.name(),
                unit: actuator_unit(actuator),
            },
            FaultKind::PitchDynamics { blade, .. } => Self {
                kind: "pitch_dynamics",
                target: ActuatorId::Pitch(blade).name(),
                unit: "rad/s",
            },
            FaultKind::DriveTrainEfficiency { .. } => Self {
                kind: "drivetrain_efficiency",
                target: "drive_train",
                unit: "1",
            },
        }
    }
}

/// Unit of an actuator's input.
fn actuator_unit(actuator: ActuatorId) -> &'static str {
    match actuator {
        ActuatorId::GeneratorTorque => "N*m",
        ActuatorId::Pitch(_) => "deg",
    }
}

/// One numeric field of a record group, shared by the MCAP schemas and the CSV header.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Field {
    /// Name, as in [`crate::record`] and the MCAP messages.
    pub name: &'static str,
    /// 1 for a scalar, 3 for a per-blade array.
    pub len: usize,
    /// Unit (`1` for dimensionless).
    pub unit: &'static str,
    /// What it is.
    pub description: &'static str,
}

const fn field(
    name: &'static str,
    len: usize,
    unit: &'static str,
    description: &'static str,
) -> Field {
    Field {
        name,
        len,
        unit,
        description,
    }
}

/// Fields of [`TruthState`](crate::record::TruthState), in declaration order.
pub(crate) const TRUTH_STATE_FIELDS: [Field; 7] = [
    field("rotor_speed_rad_s", 1, "rad/s", "Rotor speed ω_r"),
    field("generator_speed_rad_s", 1, "rad/s", "Generator speed ω_g"),
    field(
        "torsion_angle_rad",
        1,
        "rad",
        "Drive-train torsion angle θ_Δ",
    ),
    field("pitch_deg", 3, "deg", "Pitch angle of blades 1, 2, 3"),
    field(
        "pitch_rate_deg_s",
        3,
        "deg/s",
        "Pitch rate of blades 1, 2, 3",
    ),
    field(
        "generator_torque_nm",
        1,
        "N*m",
        "Generator torque τ_g (converter output)",
    ),
    field(
        "azimuth_rad",
        1,
        "rad",
        "Rotor azimuth of blade 1, 0 pointing up, in [0, 2π)",
    ),
];

/// Fields of [`TruthSignals`](crate::record::TruthSignals) except `sensors`, in declaration
/// order.
pub(crate) const TRUTH_SIGNAL_FIELDS: [Field; 7] = [
    field(
        "hub_wind_m_s",
        1,
        "m/s",
        "Hub-height wind speed (mean + turbulence + gusts)",
    ),
    field(
        "mean_wind_m_s",
        1,
        "m/s",
        "Mean (slow) part of the hub wind",
    ),
    field(
        "blade_wind_m_s",
        3,
        "m/s",
        "Effective wind on blades 1, 2, 3 (shear and tower shadow)",
    ),
    field(
        "tip_speed_ratio",
        1,
        "1",
        "Tip-speed ratio λ = R ω_r / v_hub",
    ),
    field(
        "aero_torque_nm",
        1,
        "N*m",
        "Aerodynamic torque on the rotor τ_r",
    ),
    field("aero_power_w", 1, "W", "Aerodynamic power τ_r ω_r"),
    field(
        "generator_power_w",
        1,
        "W",
        "Electrical power P_g = η_gc ω_g τ_g",
    ),
];

/// Numeric fields of [`Commands`](crate::record::Commands) before `region`.
pub(crate) const COMMAND_FIELDS_BEFORE_REGION: [Field; 2] = [
    field(
        "generator_torque_ref_nm",
        1,
        "N*m",
        "Generator-torque reference τ_g,r from the controller",
    ),
    field(
        "pitch_ref_deg",
        1,
        "deg",
        "Collective pitch reference β_r from the controller",
    ),
];

/// Numeric fields of [`Commands`](crate::record::Commands) after `region`, in declaration order.
pub(crate) const COMMAND_FIELDS_AFTER_REGION: [Field; 6] = [
    field(
        "converter_input_nm",
        1,
        "N*m",
        "Torque reference the converter receives, after actuator faults",
    ),
    field(
        "pitch_actuator_input_deg",
        3,
        "deg",
        "Reference each pitch actuator (blades 1, 2, 3) receives, after actuator faults",
    ),
    field(
        "input_generator_speed_rad_s",
        1,
        "rad/s",
        "Generator speed the controller read: ω_g,m1 after the loop element's correction",
    ),
    field(
        "input_generator_power_w",
        1,
        "W",
        "Generator power the controller read: P_g,m after the loop element's correction",
    ),
    field(
        "generator_torque_setpoint_nm",
        1,
        "N*m",
        "Generator-torque setpoint sent to the converter before actuator faults: τ_g,r or the \
         loop element's compensated value",
    ),
    field(
        "pitch_setpoint_deg",
        3,
        "deg",
        "Pitch setpoint of blades 1, 2, 3 before actuator faults: β_r or the loop element's \
         compensated value",
    ),
];

/// What a sensor measures, for schema descriptions.
pub(crate) fn sensor_description(sensor: SensorId) -> &'static str {
    match sensor {
        SensorId::WindSpeed => "Anemometer at hub height v_hub,m",
        SensorId::RotorSpeed1 => "Rotor speed, sensor 1 ω_r,m1",
        SensorId::RotorSpeed2 => "Rotor speed, sensor 2 ω_r,m2",
        SensorId::GeneratorSpeed1 => "Generator speed, sensor 1 ω_g,m1",
        SensorId::GeneratorSpeed2 => "Generator speed, sensor 2 ω_g,m2",
        SensorId::GeneratorTorque => "Generator torque τ_g,m",
        SensorId::GeneratorPower => "Generator power P_g,m",
        SensorId::Pitch1Sensor1 => "Blade 1 pitch, sensor 1 β_1,m1",
        SensorId::Pitch1Sensor2 => "Blade 1 pitch, sensor 2 β_1,m2",
        SensorId::Pitch2Sensor1 => "Blade 2 pitch, sensor 1 β_2,m1",
        SensorId::Pitch2Sensor2 => "Blade 2 pitch, sensor 2 β_2,m2",
        SensorId::Pitch3Sensor1 => "Blade 3 pitch, sensor 1 β_3,m1",
        SensorId::Pitch3Sensor2 => "Blade 3 pitch, sensor 2 β_3,m2",
    }
}

/// Checks that a sample carries one fault value per scenario fault.
pub(crate) fn check_fault_count(s: &Sample, expected: usize) -> Result<(), OutputError> {
    if s.faults.len() == expected {
        Ok(())
    } else {
        Err(OutputError::FaultCount {
            index: s.index,
            expected,
            found: s.faults.len(),
        })
    }
}
