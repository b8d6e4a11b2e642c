//! The size of a daemon log per hour of samples at 100 Hz, as written and as the shipped configuration would have
//! written it (`log.residuals = false`: no records on the residual-level topics), from any log
//! with the residuals (`fdid demo`'s, or the vcan demo test's on a bus). Each variant is the
//! log's records written again through the daemon's own log writer, in their log-time order;
//! the first line, everything written again, shows how close that comes to the original file.
//!
//! `cargo run --release -p fdid --example log_size -- fdid-demo/log` (a 4400 s log: about
//! three minutes).

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Context as _;
use fdid::mcap_log::{
    FieldKind, LogConfig, LogRecord, McapLog, NumbersRecord, TopicSpec, read, read::log_files,
};

/// What `log.residuals = false` leaves out (`LoggedEvents::with_residuals`).
const RESIDUAL_TOPICS: [&str; 3] = [
    "/estimates/residual",
    "/diagnosis/residuals",
    "/diagnosis/scales",
];

fn bytes_of(files: &[PathBuf]) -> anyhow::Result<u64> {
    files.iter().map(|f| Ok(std::fs::metadata(f)?.len())).sum()
}

fn main() -> anyhow::Result<()> {
    let source = PathBuf::from(
        std::env::args_os()
            .nth(1)
            .context("usage: log_size <daemon log folder or file>")?,
    );
    let log = read(&source)?;
    let original = bytes_of(&log_files(&source)?)?;
    let inputs = log.topic("/inputs").context("the log has no /inputs")?;
    // Per hour of turbine operation at 100 Hz: a lockstep demo runs faster than its clock.
    let samples = match (inputs.samples.first(), inputs.samples.last()) {
        (Some(a), Some(b)) => b - a + 1,
        _ => 0,
    };
    let hours = samples as f64 * 0.01 / 3600.0;
    let per_hour = |bytes: u64| bytes as f64 / hours / 1e6;
    println!(
        "{}: {original} bytes for {:.1} s of samples at 100 Hz: {:.1} MB per hour",
        source.display(),
        hours * 3600.0,
        per_hour(original)
    );
    let specs: Vec<TopicSpec> = log
        .topics
        .iter()
        .map(|t| TopicSpec {
            topic: t.topic.clone(),
            schema_name: t.schema_name.clone(),
            description: String::new(),
            fields: t
                .fields
                .iter()
                .map(|(name, ty)| {
                    let kind = match ty {
                        logformat::FieldType::Float64 => FieldKind::Number,
                        logformat::FieldType::Bool => FieldKind::Bool,
                        _ => FieldKind::Integer,
                    };
                    (name.clone(), kind, "[1]".to_owned())
                })
                .collect(),
        })
        .collect();
    let out = tempfile::tempdir()?;
    for (variant, shipped) in [("everything written again", false), ("as shipped", true)] {
        let dir = out.path().join(if shipped { "shipped" } else { "again" });
        let config = LogConfig {
            dir,
            queue_capacity: 1 << 16,
            ..LogConfig::default()
        };
        let (writer, sender) = McapLog::start(config, "replay", &specs, BTreeMap::new())?;
        let sender = sender.waiting();
        let ids = writer.topic_ids().to_vec();
        // Per record its log time and a rank within a time: frames received, the step's
        // topics, frames sent (the daemon's order within a turn).
        let mut records: Vec<(u64, usize, LogRecord)> = Vec::new();
        records.extend(log.rx.iter().map(|f| (f.time_ns, 0, LogRecord::Frame(*f))));
        for ((i, topic), id) in log.topics.iter().enumerate().zip(&ids) {
            if shipped && RESIDUAL_TOPICS.contains(&topic.topic.as_str()) {
                continue;
            }
            for m in topic.messages() {
                let values: Vec<f64> = m.fields().map(|(_, v)| v).collect();
                let record = NumbersRecord::new(*id, m.log_time, m.sample, &values);
                records.push((m.log_time, 1 + i, LogRecord::Numbers(record)));
            }
        }
        records.extend(
            log.tx
                .iter()
                .map(|f| (f.time_ns, usize::MAX, LogRecord::Frame(*f))),
        );
        records.sort_by_key(|r| (r.0, r.1));
        for (_, _, record) in records {
            sender.send(record);
        }
        let summary = writer.finish()?;
        let bytes = bytes_of(&summary.files)?;
        println!(
            "{variant}: {bytes} bytes, {:.1} MB per hour",
            per_hour(bytes)
        );
    }
    Ok(())
}
