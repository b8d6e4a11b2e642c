//! Diagnosis of every benchmark fault: a bank of residual generators, change detectors on the
//! whitened residuals, and isolation to one component (`estimation/DIAGNOSIS.md` holds the
//! design, the signature table and the false-alarm arguments).
//!
//! Data flow per sample: [`PlantSample`] (13 sensors, the setpoints sent) →
//! [`residuals::ResidualBank`] (pitch loops, speed sensors, converter and power, the drive
//! train's torque balance of [`drive_train`]) → whitening by
//! the calibrated fault-free σ → [`detect`] (CUSUM of a mean shift and of a variance increase,
//! frozen readings) → [`isolate`] (minimum-cardinality explanation of the conflicts) →
//! [`DiagnosisStep`] → [`substitute`] (the corrected readings: a healthy twin or analytical
//! redundancy for each sensor isolated as faulty). [`DiagnosisBank::step`] allocates nothing.
//!
//! The thesis's T-S fuzzy UIO ([`crate::runtime`]) stays the estimator of the states and of the
//! torque-actuator effectiveness and rotor-speed sensor fault; the bank is beside it.

pub mod actuator;
pub mod bank;
pub mod calibrate;
pub mod detect;
pub mod drive_train;
pub mod estimate;
pub mod isolate;
pub mod plant;
pub mod residuals;
pub mod substitute;
pub mod synthetic;

pub use bank::{
    DETECTOR_COUNT, DiagnosisBank, DiagnosisConfig, DiagnosisConfigError, DiagnosisStep,
};
pub use calibrate::{Calibration, CalibrationError};
pub use estimate::{FaultClass, FaultEstimate};
pub use isolate::{COMPONENT_COUNT, COMPONENT_NAMES, Components};
pub use plant::{PlantConstants, PlantSample};
pub use residuals::{RESIDUAL_COUNT, RESIDUAL_NAMES};
pub use substitute::{CorrectedSensors, SensorSource};

/// Number of benchmark sensors.
pub const SENSOR_COUNT: usize = 13;

/// The benchmark sensors in the order the bank reads them ([`PlantSample::sensors`]); the
/// names of `synth`'s recordings and of the DBC signals.
pub const SENSOR_NAMES: [&str; SENSOR_COUNT] = [
    "wind_speed",
    "rotor_speed_m1",
    "rotor_speed_m2",
    "generator_speed_m1",
    "generator_speed_m2",
    "generator_torque",
    "generator_power",
    "pitch1_m1",
    "pitch1_m2",
    "pitch2_m1",
    "pitch2_m2",
    "pitch3_m1",
    "pitch3_m2",
];
