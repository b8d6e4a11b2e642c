//! The estimates file of `fdid analyze`: MCAP with one JSON topic (and JSON schema) per kind
//! of output, on the input's time base.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions, Writer};
use serde_json::Value;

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
}

/// One output topic: its name, its schema's name and the JSON schema.
#[derive(Debug, Clone)]
pub struct Topic {
    /// Topic, e.g. `/estimates/faults`.
    pub topic: &'static str,
    /// Schema name, e.g. `fdid.FaultEstimates`.
    pub schema_name: &'static str,
    /// The JSON schema of its messages.
    pub schema: Value,
}

/// A writer of JSON messages on fixed topics.
pub struct EstimatesWriter {
    path: PathBuf,
    writer: Writer<BufWriter<File>>,
    channels: Vec<u16>,
    sequence: u32,
}

impl EstimatesWriter {
    /// Creates `path` with the given topics (schemas and channels written up front) and the
    /// metadata `analysis` (input, model, gains …).
    ///
    /// # Errors
    /// [`OutputError`] naming the file.
    pub fn create(
        path: &Path,
        topics: &[Topic],
        metadata: BTreeMap<String, String>,
    ) -> Result<Self, OutputError> {
        let io = |source| OutputError::Io {
            path: path.to_owned(),
            source,
        };
        let mcap_err = |source| OutputError::Mcap {
            path: path.to_owned(),
            source,
        };
        let file = File::create(path).map_err(io)?;
        let mut writer = WriteOptions::new()
            .profile("")
            .library(format!("fdid {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(Compression::Zstd))
            // Level 1: the estimates compress well at any level, and the higher default
            // levels cost seconds over a 4400 s run.
            .compression_level(1)
            .chunk_size(Some(1 << 20))
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "analysis".to_owned(),
                metadata,
            })
            .map_err(mcap_err)?;
        let mut channels = Vec::with_capacity(topics.len());
        for t in topics {
            let data = serde_json::to_vec(&t.schema).map_err(|e| io(std::io::Error::other(e)))?;
            let schema = writer
                .add_schema(t.schema_name, "jsonschema", &data)
                .map_err(mcap_err)?;
            channels.push(
                writer
                    .add_channel(schema, t.topic, "json", &BTreeMap::new())
                    .map_err(mcap_err)?,
            );
        }
        Ok(Self {
            path: path.to_owned(),
            writer,
            channels,
            sequence: 0,
        })
    }

    /// Writes one message (already serialised JSON) on topic number `topic` (the order given
    /// to [`EstimatesWriter::create`]) at `log_time_ns`.
    ///
    /// # Errors
    /// [`OutputError`].
    pub fn write(
        &mut self,
        topic: usize,
        log_time_ns: u64,
        json: &[u8],
    ) -> Result<(), OutputError> {
        let Some(&channel_id) = self.channels.get(topic) else {
            return Err(OutputError::Io {
                path: self.path.clone(),
                source: std::io::Error::other(format!("no topic number {topic}")),
            });
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time: log_time_ns,
                    publish_time: log_time_ns,
                },
                json,
            )
            .map_err(|source| OutputError::Mcap {
                path: self.path.clone(),
                source,
            })
    }

    /// Finishes the file (summary, index, footer).
    ///
    /// # Errors
    /// [`OutputError`].
    pub fn finish(mut self) -> Result<(), OutputError> {
        self.writer
            .finish()
            .map(|_summary| ())
            .map_err(|source| OutputError::Mcap {
                path: self.path.clone(),
                source,
            })
    }
}

/// A closed JSON-schema object whose properties are all numbers, with descriptions.
#[must_use]
pub fn number_object_schema(title: &str, description: &str, fields: &[(String, String)]) -> Value {
    let mut properties = serde_json::Map::new();
    properties.insert(
        "time_s".to_owned(),
        serde_json::json!({"type": "number", "description": "Sample time of the input [s]"}),
    );
    for (name, desc) in fields {
        properties.insert(
            name.clone(),
            serde_json::json!({"type": "number", "description": desc}),
        );
    }
    let required: Vec<Value> = properties
        .keys()
        .map(|k| Value::String(k.clone()))
        .collect();
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}
