//! The numeric topics of a daemon log as columns, for the report: per topic the sample
//! numbers, the log times and one column of `f64` per field (booleans 0/1, integers as they
//! are, a missing number NaN), plus the log's metadata and its events.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::mcap_log::{CAN_RX_TOPIC, CAN_TX_TOPIC, EVENTS_TOPIC};

/// Why a log could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TablesError {
    /// The files of the log.
    #[error(transparent)]
    Files(#[from] crate::analyze::daemon_log::DaemonLogError),
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: std::io::Error,
    },
    /// A file or message is not what a daemon log holds.
    #[error("{}: {detail}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

/// One numeric topic.
#[derive(Debug, Clone, Default)]
pub struct Table {
    /// The field names, in the schema's order (`time_ns` and `sample` left out).
    pub fields: Vec<String>,
    /// Sample number of each record.
    pub samples: Vec<u64>,
    /// Log time of each record [ns of the daemon's clock].
    pub time_ns: Vec<u64>,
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
}

/// A daemon log read for the report.
#[derive(Debug, Clone, Default)]
pub struct LogTables {
    /// The files read, in order.
    pub files: Vec<PathBuf>,
    /// The `fdid` metadata of the first file (configuration, scenario of a demo, …).
    pub metadata: BTreeMap<String, String>,
    /// The numeric topics by name.
    pub topics: BTreeMap<String, Table>,
    /// The events: log time [ns], name, message.
    pub events: Vec<(u64, String, String)>,
}

impl LogTables {
    /// The topic named `topic`.
    #[must_use]
    pub fn table(&self, topic: &str) -> Option<&Table> {
        self.topics.get(topic).filter(|t| !t.is_empty())
    }
}

/// Topics the report does not plot (the raw frames; the whitened residuals, which are the
/// residuals over their σ).
fn skipped(topic: &str) -> bool {
    topic == CAN_RX_TOPIC || topic == CAN_TX_TOPIC || topic == "/diagnosis/whitened"
}

/// Reads the log at `path` (a folder of its files, or one file).
///
/// # Errors
/// [`TablesError`] naming the file.
pub fn load(path: &Path) -> Result<LogTables, TablesError> {
    let files = crate::analyze::daemon_log::log_files(path)?;
    let mut tables = LogTables {
        files: files.clone(),
        ..LogTables::default()
    };
    for (n, file) in files.iter().enumerate() {
        let bytes = std::fs::read(file).map_err(|source| TablesError::Io {
            path: file.clone(),
            source,
        })?;
        let format = |detail: String| TablesError::Format {
            path: file.clone(),
            detail,
        };
        if n == 0
            && let Ok(Some(summary)) = mcap::Summary::read(&bytes)
        {
            for index in summary.metadata_indexes.iter().filter(|i| i.name == "fdid") {
                if let Ok(m) = mcap::read::metadata(&bytes, index) {
                    tables.metadata.extend(m.metadata);
                }
            }
        }
        let stream = mcap::MessageStream::new(&bytes)
            .map_err(|e| format(format!("not an MCAP file: {e}")))?;
        for message in stream {
            // A file cut off by a crash ends in an unreadable chunk.
            let Ok(message) = message else { break };
            let topic = message.channel.topic.as_str();
            if skipped(topic) {
                continue;
            }
            let value: serde_json::Value = serde_json::from_slice(&message.data)
                .map_err(|e| format(format!("a message on {topic} is not JSON: {e}")))?;
            let Some(object) = value.as_object() else {
                continue;
            };
            if topic == EVENTS_TOPIC {
                let text = |k: &str| {
                    object
                        .get(k)
                        .and_then(serde_json::Value::as_str)
                        .unwrap_or_default()
                        .to_owned()
                };
                tables
                    .events
                    .push((message.log_time, text("name"), text("message")));
                continue;
            }
            let table = tables.topics.entry(topic.to_owned()).or_default();
            if table.fields.is_empty() {
                table.fields = object
                    .keys()
                    .filter(|k| *k != "time_ns" && *k != "sample")
                    .cloned()
                    .collect();
                table.columns = vec![Vec::new(); table.fields.len()];
            }
            table.samples.push(
                object
                    .get("sample")
                    .and_then(serde_json::Value::as_u64)
                    .unwrap_or_default(),
            );
            table.time_ns.push(message.log_time);
            for (field, column) in table.fields.iter().zip(table.columns.iter_mut()) {
                let v = match object.get(field) {
                    Some(serde_json::Value::Bool(b)) => f64::from(u8::from(*b)),
                    Some(v) => v.as_f64().unwrap_or(f64::NAN),
                    None => f64::NAN,
                };
                column.push(v);
            }
        }
    }
    Ok(tables)
}
