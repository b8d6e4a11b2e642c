//! Reading a `synth` recording (MCAP, JSON messages; topics of `synth/src/output/mcap.rs`):
//! per 100 Hz sample the measured sensors, the controller's commands and, when present, the
//! true faults. Only what the engine needs and what the score needs is kept.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

/// Topic of the measured sensor values in a `synth` recording.
pub const TOPIC_SENSORS: &str = "/sensors/measured";
/// Topic of the controller's commands.
pub const TOPIC_COMMANDS: &str = "/controller/commands";
/// Topic of the true faults (absent in a recording from a real turbine).
pub const TOPIC_FAULTS: &str = "/faults/truth";

/// Why a recording cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP structure is broken.
    #[error("{path}: not a readable MCAP file: {source}")]
    Mcap {
        /// The file.
        path: String,
        /// The reader's error.
        source: mcap::McapError,
    },
    /// A message does not have the fields of its topic.
    #[error("{path}: message {sequence} on {topic} (log time {log_time_ns} ns): {source}")]
    Message {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
        /// The message's sequence number.
        sequence: u32,
        /// Its log time.
        log_time_ns: u64,
        /// What is wrong.
        source: serde_json::Error,
    },
    /// A sample lacks the sensors or the commands.
    #[error("{path}: the sample at log time {log_time_ns} ns has no {missing} message")]
    Incomplete {
        /// The file.
        path: String,
        /// Its log time.
        log_time_ns: u64,
        /// The missing topic.
        missing: &'static str,
    },
    /// Nothing to analyse.
    #[error("{path}: no {TOPIC_SENSORS} messages: is this a synth recording?")]
    Empty {
        /// The file.
        path: String,
    },
}

/// The 13 benchmark sensors as recorded (names of `synth::sensors::SensorId`), units as there.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[allow(missing_docs)] // one field per benchmark sensor, named as in the recording
pub struct Sensors {
    pub wind_speed: f64,
    pub rotor_speed_m1: f64,
    pub rotor_speed_m2: f64,
    pub generator_speed_m1: f64,
    pub generator_speed_m2: f64,
    pub generator_torque: f64,
    pub generator_power: f64,
    pub pitch1_m1: f64,
    pub pitch1_m2: f64,
    pub pitch2_m1: f64,
    pub pitch2_m2: f64,
    pub pitch3_m1: f64,
    pub pitch3_m2: f64,
}

impl Sensors {
    /// The value of the sensor named `name` (as in the recording), if there is one.
    #[must_use]
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "wind_speed" => self.wind_speed,
            "rotor_speed_m1" => self.rotor_speed_m1,
            "rotor_speed_m2" => self.rotor_speed_m2,
            "generator_speed_m1" => self.generator_speed_m1,
            "generator_speed_m2" => self.generator_speed_m2,
            "generator_torque" => self.generator_torque,
            "generator_power" => self.generator_power,
            "pitch1_m1" => self.pitch1_m1,
            "pitch1_m2" => self.pitch1_m2,
            "pitch2_m1" => self.pitch2_m1,
            "pitch2_m2" => self.pitch2_m2,
            "pitch3_m1" => self.pitch3_m1,
            "pitch3_m2" => self.pitch3_m2,
            _ => return None,
        })
    }

    /// Mean of the six pitch sensors [deg]: the collective pitch `β` of (7-1-7).
    #[must_use]
    pub fn mean_pitch_deg(&self) -> f64 {
        (self.pitch1_m1
            + self.pitch1_m2
            + self.pitch2_m1
            + self.pitch2_m2
            + self.pitch3_m1
            + self.pitch3_m2)
            / 6.0
    }
}

/// The controller's commands as recorded.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
pub struct Commands {
    /// Generator-torque reference `τ_g,r` from the controller [N·m].
    pub generator_torque_ref_nm: f64,
    /// Collective pitch reference `β_r` from the controller [deg].
    pub pitch_ref_deg: f64,
    /// Torque reference the converter received, after actuator faults [N·m].
    pub converter_input_nm: f64,
}

/// One declared fault of the recording (`synth.FaultsTruth`; the same list at every sample).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeclaredFault {
    /// Fault name from the scenario.
    pub name: String,
    /// Fault kind, as in scenario files (`actuator_loss`, `sensor_gain`, …).
    pub kind: String,
    /// Affected sensor or actuator (`generator_torque`, `rotor_speed_m1`, …).
    pub target: String,
}

/// One declared fault at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultValue {
    /// Inside the declared window.
    pub active: bool,
    /// The fault as an additive signal (faulty minus healthy reading, or faulty minus
    /// commanded input) [unit].
    pub magnitude: f64,
}

/// An entry of a faults message, borrowing its strings from the message (no allocation).
#[derive(Deserialize)]
struct FaultEntry<'a> {
    #[serde(borrow)]
    name: std::borrow::Cow<'a, str>,
    #[serde(borrow)]
    kind: std::borrow::Cow<'a, str>,
    #[serde(borrow)]
    target: std::borrow::Cow<'a, str>,
    active: bool,
    magnitude: f64,
}

#[derive(Deserialize)]
struct FaultsMessage<'a> {
    #[serde(borrow)]
    faults: Vec<FaultEntry<'a>>,
}

/// One sample of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedSample {
    /// MCAP log time [ns] (the sample's time base, reused for the outputs).
    pub log_time_ns: u64,
    /// The measured sensors.
    pub sensors: Sensors,
    /// The controller's commands.
    pub commands: Commands,
    /// The true faults at this sample, in the order of [`Recording::faults`] (empty without a
    /// truth topic).
    pub faults: Vec<FaultValue>,
}

/// A whole recording, in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The samples.
    pub samples: Vec<RecordedSample>,
    /// Whether the recording carries the true faults.
    pub has_truth: bool,
    /// The declared faults (from the first truth message).
    pub faults: Vec<DeclaredFault>,
    /// The sample time [s], from the first two samples (0.01 for `synth`).
    pub sample_time_s: f64,
}

#[derive(Default)]
struct Partial {
    sensors: Option<Sensors>,
    commands: Option<Commands>,
    faults: Option<Vec<FaultValue>>,
}

impl Recording {
    /// Reads a `synth` recording.
    ///
    /// # Errors
    /// [`RecordingError`] naming the file and, for a bad message, its topic, sequence and log
    /// time.
    pub fn load(path: &Path) -> Result<Self, RecordingError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| RecordingError::Io {
            path: name.clone(),
            source,
        })?;
        Self::from_bytes(&bytes, &name)
    }

    /// Reads a recording held in memory; `name` is used in messages.
    ///
    /// # Errors
    /// As [`Recording::load`].
    pub fn from_bytes(bytes: &[u8], name: &str) -> Result<Self, RecordingError> {
        let mcap_error = |source| RecordingError::Mcap {
            path: name.to_owned(),
            source,
        };
        let mut by_time: BTreeMap<u64, Partial> = BTreeMap::new();
        let mut has_truth = false;
        let mut declared: Vec<DeclaredFault> = Vec::new();
        for message in mcap::MessageStream::new(bytes).map_err(mcap_error)? {
            let message = message.map_err(mcap_error)?;
            let topic = message.channel.topic.as_str();
            let bad = |source| RecordingError::Message {
                path: name.to_owned(),
                topic: topic.to_owned(),
                sequence: message.sequence,
                log_time_ns: message.log_time,
                source,
            };
            let entry = by_time.entry(message.log_time).or_default();
            match topic {
                TOPIC_SENSORS => {
                    entry.sensors = Some(serde_json::from_slice(&message.data).map_err(bad)?);
                }
                TOPIC_COMMANDS => {
                    entry.commands = Some(serde_json::from_slice(&message.data).map_err(bad)?);
                }
                TOPIC_FAULTS => {
                    let m: FaultsMessage<'_> =
                        serde_json::from_slice(&message.data).map_err(bad)?;
                    if declared.is_empty() {
                        declared = m
                            .faults
                            .iter()
                            .map(|f| DeclaredFault {
                                name: f.name.clone().into_owned(),
                                kind: f.kind.clone().into_owned(),
                                target: f.target.clone().into_owned(),
                            })
                            .collect();
                    }
                    entry.faults = Some(
                        m.faults
                            .iter()
                            .map(|f| FaultValue {
                                active: f.active,
                                magnitude: f.magnitude,
                            })
                            .collect(),
                    );
                    has_truth = true;
                }
                _ => {}
            }
        }
        let mut samples = Vec::with_capacity(by_time.len());
        for (log_time_ns, p) in by_time {
            if p.sensors.is_none() && p.commands.is_none() && p.faults.is_none() {
                continue;
            }
            let incomplete = |missing| RecordingError::Incomplete {
                path: name.to_owned(),
                log_time_ns,
                missing,
            };
            samples.push(RecordedSample {
                log_time_ns,
                sensors: p.sensors.ok_or_else(|| incomplete(TOPIC_SENSORS))?,
                commands: p.commands.ok_or_else(|| incomplete(TOPIC_COMMANDS))?,
                faults: p.faults.unwrap_or_default(),
            });
        }
        let sample_time_s = match samples.as_slice() {
            [] => {
                return Err(RecordingError::Empty {
                    path: name.to_owned(),
                });
            }
            [_] => 0.01,
            [a, b, ..] => (b.log_time_ns - a.log_time_ns) as f64 * 1e-9,
        };
        Ok(Self {
            samples,
            has_truth,
            faults: declared,
            sample_time_s,
        })
    }
}
