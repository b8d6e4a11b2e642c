//! The numeric topics of a daemon log as columns, for the report: per topic the sample
//! numbers, the log times and one column of `f64` per field (booleans 0/1, integers as they
//! are, a missing number NaN), plus the log's metadata and its events.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why a log could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TablesError {
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: std::io::Error,
    },
    /// The log's files.
    #[error(transparent)]
    Read(#[from] crate::mcap_log::read::ReadError),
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

/// Reads the topics `wanted` accepts of the log at `path` (a folder of its files, or one
/// file).
///
/// # Errors
/// [`TablesError`] naming the file.
pub fn load(path: &Path, wanted: impl Fn(&str) -> bool + Sync) -> Result<LogTables, TablesError> {
    let log = crate::mcap_log::read::read_topics(path, wanted)?;
    let mut tables = LogTables {
        files: log.files.clone(),
        ..LogTables::default()
    };
    if let Some(first) = log.files.first() {
        let bytes = std::fs::read(first).map_err(|source| TablesError::Io {
            path: first.clone(),
            source,
        })?;
        if let Ok(Some(summary)) = mcap::Summary::read(&bytes) {
            for index in summary.metadata_indexes.iter().filter(|i| i.name == "fdid") {
                if let Ok(m) = mcap::read::metadata(&bytes, index) {
                    tables.metadata.extend(m.metadata);
                }
            }
        }
    }
    for topic in &log.topics {
        let fields: Vec<String> = topic.fields.iter().map(|(n, _)| n.clone()).collect();
        let columns = fields
            .iter()
            .map(|f| topic.column(f).unwrap_or_default())
            .collect();
        tables.topics.insert(
            topic.topic.clone(),
            Table {
                fields,
                samples: topic.samples.clone(),
                time_ns: topic.log_times.clone(),
                columns,
            },
        );
    }
    tables.events = log
        .events
        .iter()
        .map(|e| (e.time_ns, e.name.clone(), e.message.clone()))
        .collect();
    Ok(tables)
}
