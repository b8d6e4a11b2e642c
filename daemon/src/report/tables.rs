//! The numeric topics of a log as columns, for the report: per topic the sample numbers, the
//! log times and one column of `f64` per field (booleans 0/1, integers as they are, a missing
//! number NaN), plus the log's metadata and its events.
//!
//! Two kinds of file are read: the daemon's log (`fdid run`, `fdid demo`, or a re-run by
//! `fdid analyze --input <daemon log>`), and the estimates file `fdid analyze` writes for a
//! `synth` recording ([`crate::analyze::output`]), whose topics carry `time_s` and partly other
//! names. The second is given the daemon's topic names here ([`LogTables::load`]), so that the
//! report reads one layout: `/compensation`'s fields renamed and its pass-through reasons
//! joined into `pass_through_reasons`, `/diagnosis/alarms` as `/diagnosis/state`, and
//! `/inputs` taken from the recording ([`LogTables::add_recording_inputs`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use estimation::diagnosis::{COMPONENT_NAMES, SENSOR_NAMES};

use crate::analyze::recording::{RecordedSample, Recording};

/// Why a log could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TablesError {
    /// The log's files.
    #[error(transparent)]
    Read(#[from] crate::mcap_log::read::ReadError),
}

/// One numeric topic.
#[derive(Debug, Clone, Default)]
pub struct Table {
    /// The field names, in the schema's order (`sample` and `time_s` left out).
    pub fields: Vec<String>,
    /// Sample number of each record.
    pub samples: Vec<u64>,
    /// Log time of each record [ns of the daemon's clock, or of the recording].
    pub time_ns: Vec<u64>,
    /// The time of each record's sample when the file gives it (`time_s` of an estimates
    /// file) [s]; `None`: the sample number times the sample time.
    pub times_s: Option<Vec<f64>>,
    columns: Vec<Vec<f64>>,
}

impl Table {
    /// Records.
    #[must_use]
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there is none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The values of `field`, one per record.
    #[must_use]
    pub fn column(&self, field: &str) -> Option<&[f64]> {
        let i = self.fields.iter().position(|f| f == field)?;
        self.columns.get(i).map(Vec::as_slice)
    }

    /// Takes field `field` out of the table.
    fn take(&mut self, field: &str) -> Option<Vec<f64>> {
        let i = self.fields.iter().position(|f| f == field)?;
        self.fields.remove(i);
        Some(self.columns.remove(i))
    }

    /// Adds a field (its column one value per record).
    fn put(&mut self, field: &str, column: Vec<f64>) {
        self.fields.push(field.to_owned());
        self.columns.push(column);
    }
}

/// What wrote the file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum LogKind {
    /// The daemon (`fdid run`, `fdid demo`, a re-run of a daemon log).
    #[default]
    Daemon,
    /// `fdid analyze --out` on a `synth` recording.
    Estimates,
}

/// A log read for the report.
#[derive(Debug, Clone, Default)]
pub struct LogTables {
    /// What wrote it.
    pub kind: LogKind,
    /// The files read, in order.
    pub files: Vec<PathBuf>,
    /// The `fdid` metadata of the first file (configuration, scenario of a demo, …), or an
    /// estimates file's `analysis` metadata (its recording, model, gains, σ, …).
    pub metadata: BTreeMap<String, String>,
    /// The numeric topics by name.
    pub topics: BTreeMap<String, Table>,
    /// The events: log time [ns], name, message.
    pub events: Vec<(u64, String, String)>,
}

/// `/compensation` of an estimates file → of the daemon's log.
const COMPENSATION_NAMES: [(&str, &str); 3] = [
    (
        "tau_g_ref_compensated_nm",
        "generator_torque_ref_compensated",
    ),
    ("beta_ref_compensated_deg", "pitch_ref_compensated"),
    ("omega_r_corrected_rad_s", "rotor_speed_corrected"),
];

impl LogTables {
    /// Reads the topics `wanted` accepts of the log at `path` (a folder of its files, or one
    /// file), an estimates file given the daemon's names (see the module documentation).
    ///
    /// # Errors
    /// [`TablesError`] naming the file.
    pub fn load(path: &Path, wanted: impl Fn(&str) -> bool + Sync) -> Result<Self, TablesError> {
        let log = crate::mcap_log::read::read_topics(path, wanted)?;
        let mut tables = Self {
            files: log.files,
            ..Self::default()
        };
        for name in ["fdid", "analysis"] {
            if let Some(m) = log.metadata.get(name) {
                tables.metadata.extend(m.clone());
            }
        }
        for mut topic in log.topics {
            let name = std::mem::take(&mut topic.topic);
            let fields: Vec<String> = topic.fields.iter().map(|(n, _)| n.clone()).collect();
            let mut table = Table {
                fields,
                samples: std::mem::take(&mut topic.samples),
                time_ns: std::mem::take(&mut topic.log_times),
                times_s: None,
                columns: topic.into_columns(),
            };
            table.times_s = table.take("time_s");
            if table.times_s.is_some() {
                tables.kind = LogKind::Estimates;
            }
            tables.topics.insert(name, table);
        }
        tables.events = log
            .events
            .into_iter()
            .map(|e| (e.time_ns, e.name, e.message))
            .collect();
        if tables.kind == LogKind::Estimates {
            tables.rename_estimates();
        }
        Ok(tables)
    }

    /// The topic named `topic`.
    #[must_use]
    pub fn table(&self, topic: &str) -> Option<&Table> {
        self.topics.get(topic).filter(|t| !t.is_empty())
    }

    /// An estimates file's topics under the daemon's names and fields.
    fn rename_estimates(&mut self) {
        if let Some(c) = self.topics.get_mut("/compensation") {
            for (from, to) in COMPENSATION_NAMES {
                if let Some(column) = c.take(from) {
                    c.put(to, column);
                }
            }
            // One bool per reason, in the order of `HealthIssue::ALL`: its bits.
            let reasons: Vec<String> = c
                .fields
                .iter()
                .filter(|f| f.starts_with("pass_through_"))
                .cloned()
                .collect();
            let mut bits = vec![0.0; c.len()];
            for (k, field) in reasons.iter().enumerate() {
                if let Some(column) = c.take(field) {
                    let bit = f64::from(1_u32 << k.min(31));
                    for (b, v) in bits.iter_mut().zip(column) {
                        if v > 0.0 {
                            *b += bit;
                        }
                    }
                }
            }
            c.put("pass_through_reasons", bits);
        }
        if let Some(mut alarms) = self.topics.remove("/diagnosis/alarms") {
            let n = alarms.len();
            let mut state = Table {
                samples: std::mem::take(&mut alarms.samples),
                time_ns: std::mem::take(&mut alarms.time_ns),
                times_s: alarms.times_s.take(),
                ..Table::default()
            };
            for name in COMPONENT_NAMES {
                let active = alarms.column(&format!("{name}_active"));
                let suspect = alarms.column(&format!("{name}_suspect"));
                let code = (0..n)
                    .map(|k| {
                        let on =
                            |c: Option<&[f64]>| c.and_then(|c| c.get(k)).is_some_and(|v| *v > 0.0);
                        if on(active) {
                            2.0
                        } else if on(suspect) {
                            1.0
                        } else {
                            0.0
                        }
                    })
                    .collect();
                state.put(name, code);
            }
            if let Some(u) = alarms.take("unexplained") {
                state.put("unexplained", u);
            }
            self.topics.insert("/diagnosis/state".to_owned(), state);
        }
    }

    /// `/inputs` from the `synth` recording an estimates file was made of: the controller's
    /// commands and the sensors' readings at each sample, as the daemon decodes them.
    pub fn add_recording_inputs(&mut self, recording: &Recording) {
        let n = recording.samples.len();
        let mut inputs = Table {
            samples: (0..n as u64).collect(),
            time_ns: recording.samples.iter().map(|s| s.log_time_ns).collect(),
            times_s: Some(
                recording
                    .samples
                    .iter()
                    .map(|s| s.log_time_ns as f64 * 1e-9)
                    .collect(),
            ),
            ..Table::default()
        };
        for name in ["generator_torque_ref", "pitch_ref"]
            .into_iter()
            .chain(SENSOR_NAMES)
        {
            if let Some(read) = RecordedSample::reader(name) {
                inputs.put(name, recording.samples.iter().map(read).collect());
            }
        }
        self.topics.insert("/inputs".to_owned(), inputs);
    }
}
