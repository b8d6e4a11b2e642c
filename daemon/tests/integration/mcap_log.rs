//! The daemon's MCAP log (`fdid::mcap_log`): queue, drops, rotation, flushing, finishing,
//! bad input. The files are read back with the `mcap` crate's streaming reader.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use fdid::mcap_log::{
    FieldKind, FrameRecord, LogConfig, LogError, LogRecord, McapLog, NumbersRecord, Severity,
    TopicSpec,
};
use serde_json::Value;

fn specs() -> Vec<TopicSpec> {
    vec![
        TopicSpec {
            topic: "/inputs".to_string(),
            schema_name: "fdid.Inputs".to_string(),
            description: "Decoded inputs".to_string(),
            fields: vec![
                (
                    "rotor_speed".to_string(),
                    FieldKind::Number,
                    "Rotor speed [rad/s]".to_string(),
                ),
                (
                    "counter".to_string(),
                    FieldKind::Integer,
                    "Rolling counter [-]".to_string(),
                ),
                (
                    "valid".to_string(),
                    FieldKind::Bool,
                    "All inputs fresh [-]".to_string(),
                ),
            ],
        },
        TopicSpec {
            topic: "/status".to_string(),
            schema_name: "fdid.Status".to_string(),
            description: "Daemon status".to_string(),
            fields: vec![(
                "state".to_string(),
                FieldKind::Integer,
                "State [-]".to_string(),
            )],
        },
    ]
}

fn config(dir: &Path) -> LogConfig {
    LogConfig {
        dir: dir.to_path_buf(),
        file_prefix: "test".to_string(),
        queue_capacity: 100_000,
        ..LogConfig::default()
    }
}

fn numbers(log: &McapLog, sample: u64) -> LogRecord {
    let topic = log.topic_id(0).unwrap();
    LogRecord::Numbers(NumbersRecord::new(
        topic,
        sample * 10_000_000,
        sample,
        &[sample as f64 * 0.5, (sample % 256) as f64, 1.0],
    ))
}

/// A message read back: topic, log time, JSON.
struct Read {
    topic: String,
    log_time: u64,
    json: Value,
}

/// Every message of `path` in file order, and whether the stream ended in an error (cut off).
fn read(path: &Path) -> (Vec<Read>, bool) {
    let bytes = std::fs::read(path).unwrap();
    let mut out = Vec::new();
    let Ok(stream) = mcap::MessageStream::new(&bytes) else {
        return (out, true);
    };
    for message in stream {
        match message {
            Ok(m) => out.push(Read {
                topic: m.channel.topic.clone(),
                log_time: m.log_time,
                json: serde_json::from_slice(&m.data).unwrap(),
            }),
            Err(_) => return (out, true),
        }
    }
    (out, false)
}

fn samples(messages: &[Read], topic: &str) -> Vec<u64> {
    messages
        .iter()
        .filter(|m| m.topic == topic)
        .map(|m| m.json["sample"].as_u64().unwrap())
        .collect()
}

fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

#[test]
fn queue_full_drops_are_counted_and_send_never_blocks() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = LogConfig {
        queue_capacity: 4,
        ..config(dir.path())
    };
    let (log, sender) = McapLog::start(cfg, "vcan0", &specs(), BTreeMap::new()).unwrap();
    const N: u64 = 10_000;
    let records: Vec<LogRecord> = (0..N).map(|k| numbers(&log, k)).collect();
    let guard = log.pause_writer();
    // Sends on another thread: a blocking send would hang there, not here.
    let (done_tx, done_rx) = mpsc::channel();
    let s = sender.clone();
    std::thread::spawn(move || {
        let mut slowest = Duration::ZERO;
        for record in records {
            let t = Instant::now();
            s.send(record);
            slowest = slowest.max(t.elapsed());
        }
        done_tx.send(slowest).ok();
    });
    let slowest = done_rx
        .recv_timeout(Duration::from_secs(20))
        .expect("send blocked while the writer was stalled");
    assert!(
        slowest < Duration::from_millis(20),
        "slowest send {slowest:?}"
    );
    let dropped = sender.dropped();
    // The queue holds 4; the stalled writer may hold one more in its hands.
    assert!((N - 5..=N - 4).contains(&dropped), "dropped {dropped}");
    drop(guard);
    let summary = log.finish().unwrap();
    assert_eq!(summary.dropped, dropped);
    assert_eq!(summary.messages["/inputs"], N - dropped);
    assert_eq!(summary.messages["/events"], 1, "one drop report");
    assert!(!summary.is_complete());
    let (messages, cut) = read(&summary.files[0]);
    assert!(!cut);
    let event = messages.iter().find(|m| m.topic == "/events").unwrap();
    assert_eq!(event.json["name"], "log.dropped");
    assert_eq!(event.json["level"], 3);
    assert!(
        event.json["message"]
            .as_str()
            .unwrap()
            .contains(&format!("{dropped} log records dropped")),
        "{}",
        event.json["message"]
    );
    // The records that got through are the first four (the queue) and, when the writer took one
    // before it stalled, one sent when that slot freed; in order.
    let got = samples(&messages, "/inputs");
    assert_eq!(got.len() as u64, N - dropped);
    assert_eq!(got.get(..4), Some(&[0, 1, 2, 3][..]));
    assert!(got.windows(2).all(|w| w[0] < w[1]), "{got:?}");
}

#[test]
fn rotation_by_size_keeps_every_record_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let max = 16 * 1024;
    let cfg = LogConfig {
        max_file_bytes: max,
        ..config(dir.path())
    };
    let (log, sender) = McapLog::start(cfg, "vcan0", &specs(), BTreeMap::new()).unwrap();
    const N: u64 = 20_000;
    for k in 0..N {
        sender.send(numbers(&log, k));
    }
    let summary = log.finish().unwrap();
    assert!(summary.is_complete(), "{summary:?}");
    assert!(summary.files.len() >= 3, "{} files", summary.files.len());
    assert_eq!(files_in(dir.path()), summary.files, "no .partial left");
    let mut all = Vec::new();
    for (i, file) in summary.files.iter().enumerate() {
        let name = file.file_name().unwrap().to_str().unwrap();
        assert!(
            name.starts_with(&format!("test-{:06}-", i + 1)) && name.ends_with("Z.mcap"),
            "{name}"
        );
        let size = std::fs::metadata(file).unwrap().len();
        if i + 1 < summary.files.len() {
            assert!(size >= max && size < 2 * max, "file {i}: {size} bytes");
        }
        let (messages, cut) = read(file);
        assert!(!cut);
        let got = samples(&messages, "/inputs");
        assert!(!got.is_empty());
        all.extend(got);
    }
    assert_eq!(all, (0..N).collect::<Vec<_>>());
}

#[test]
fn rotation_by_time_keeps_every_record_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = LogConfig {
        max_file_age: Duration::from_millis(300),
        flush_interval: Duration::from_millis(100),
        ..config(dir.path())
    };
    let (log, sender) = McapLog::start(cfg, "vcan0", &specs(), BTreeMap::new()).unwrap();
    let started = Instant::now();
    let mut k = 0;
    while started.elapsed() < Duration::from_millis(1300) {
        sender.send(numbers(&log, k));
        k += 1;
        std::thread::sleep(Duration::from_millis(5));
    }
    let summary = log.finish().unwrap();
    assert!(summary.is_complete());
    // 1.3 s at 0.3 s per file: 5 files (4 rotations), a scheduling hiccup may merge one.
    assert!(
        (4..=6).contains(&summary.files.len()),
        "{} files",
        summary.files.len()
    );
    let mut all = Vec::new();
    let mut previous: Option<BTreeMap<String, String>> = None;
    for file in &summary.files {
        let (messages, cut) = read(file);
        assert!(!cut);
        all.extend(samples(&messages, "/inputs"));
        let bytes = std::fs::read(file).unwrap();
        let facts = file_metadata(&bytes, "fdid.log");
        if let Some(prev) = previous {
            let expected = prev["file_sequence"].parse::<u64>().unwrap() + 1;
            assert_eq!(facts["file_sequence"], expected.to_string());
            assert!(facts.contains_key("previous_file"));
        }
        assert_eq!(facts["interface"], "vcan0");
        previous = Some(facts);
    }
    assert_eq!(all, (0..k).collect::<Vec<_>>());
}

fn file_metadata(bytes: &[u8], name: &str) -> BTreeMap<String, String> {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == name)
        .unwrap();
    mcap::read::metadata(bytes, index).unwrap().metadata
}

#[test]
fn flush_interval_makes_records_readable_while_running() {
    let dir = tempfile::tempdir().unwrap();
    let interval = Duration::from_millis(1500);
    let cfg = LogConfig {
        flush_interval: interval,
        ..config(dir.path())
    };
    let (log, sender) = McapLog::start(cfg, "vcan0", &specs(), BTreeMap::new()).unwrap();
    let started = Instant::now();
    for k in 0..10 {
        sender.send(numbers(&log, k));
    }
    let partial = log.first_file().to_path_buf();
    assert!(partial.to_str().unwrap().ends_with(".mcap.partial"));
    std::thread::sleep(Duration::from_millis(200));
    let (early, _) = read(&partial);
    if started.elapsed() < interval {
        assert!(early.is_empty(), "chunk closed before the interval");
    }
    let seen = loop {
        let (messages, cut) = read(&partial);
        assert!(cut, "a running file has no footer");
        if messages.len() == 10 {
            break started.elapsed();
        }
        assert!(
            started.elapsed() < interval * 3,
            "not flushed after {:?}",
            started.elapsed()
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(
        seen >= interval - Duration::from_millis(300),
        "flushed after {seen:?}"
    );
    let summary = log.finish().unwrap();
    assert!(!partial.exists());
    assert_eq!(summary.written, 10);
}

#[test]
fn finish_checks_and_reports_the_last_file() {
    let dir = tempfile::tempdir().unwrap();
    let (log, sender) = McapLog::start(
        config(dir.path()),
        "can0",
        &specs(),
        BTreeMap::from([("config".to_string(), "fdid.toml".to_string())]),
    )
    .unwrap();
    for k in 0..100 {
        sender.send(numbers(&log, k));
    }
    sender.send(LogRecord::Frame(FrameRecord {
        time_ns: 1,
        wall_time_ns: 2,
        rx: true,
        frame: fdid_can::Frame::new(0x100, &[0; 8]),
    }));
    let summary = log.finish().unwrap();
    assert_eq!(summary.files.len(), 1);
    let bytes = std::fs::read(&summary.files[0]).unwrap();
    // A finished file has its summary: statistics count what was written.
    let stats = mcap::Summary::read(&bytes).unwrap().unwrap().stats.unwrap();
    assert_eq!(stats.message_count, 101);
    assert_eq!(summary.written, 101);
    assert_eq!(summary.messages["/can/rx"], 1);
    assert_eq!(file_metadata(&bytes, "fdid")["config"], "fdid.toml");

    // The folder vanishes under a running log: finish() cannot rename the file and says so.
    let sub = dir.path().join("gone");
    let (log, sender) = McapLog::start(config(&sub), "can0", &specs(), BTreeMap::new()).unwrap();
    sender.send(numbers(&log, 0));
    std::fs::remove_dir_all(&sub).unwrap();
    match log.finish() {
        Err(LogError::Io { path, .. }) => assert!(path.starts_with(&sub)),
        other => panic!("expected an I/O error, got {other:?}"),
    }
}

#[test]
fn bad_records_are_counted_not_fatal() {
    let dir = tempfile::tempdir().unwrap();
    let other_dir = tempfile::tempdir().unwrap();
    let (log, sender) =
        McapLog::start(config(dir.path()), "can0", &specs(), BTreeMap::new()).unwrap();
    let mut many = specs();
    for i in 0..5 {
        many.push(TopicSpec {
            topic: format!("/extra{i}"),
            ..many[1].clone()
        });
    }
    let (other, _) =
        McapLog::start(config(other_dir.path()), "can0", &many, BTreeMap::new()).unwrap();
    let foreign = other.topic_id(6).unwrap();
    other.finish().unwrap();
    let inputs = log.topic_by_name("/inputs").unwrap();
    let status = log.topic_by_name("/status").unwrap();
    sender.send(LogRecord::Numbers(NumbersRecord::new(
        foreign,
        0,
        0,
        &[1.0],
    )));
    sender.send(LogRecord::Numbers(NumbersRecord::new(inputs, 0, 0, &[1.0])));
    sender.send(LogRecord::Numbers(NumbersRecord::new(
        inputs, 0, 0, &[1.0; 40],
    )));
    let mut overlong = NumbersRecord::new(status, 0, 0, &[1.0]);
    overlong.len = usize::MAX;
    sender.send(LogRecord::Numbers(overlong));
    sender.send(LogRecord::Numbers(NumbersRecord::new(
        inputs,
        5,
        1,
        &[f64::NAN, f64::INFINITY, f64::NAN],
    )));
    sender.send(LogRecord::Event {
        time_ns: 6,
        severity: Severity::Critical,
        name: "alarm.test",
        message: "quote \" newline \n nul \0 é".to_string(),
    });
    let summary = log.finish().unwrap();
    assert_eq!(summary.rejected, 4);
    assert_eq!(summary.written, 2);
    let (messages, cut) = read(&summary.files[0]);
    assert!(!cut);
    let input = &messages[0].json;
    assert!(input["rotor_speed"].is_null() && input["counter"].is_null());
    assert!(input["valid"].is_null());
    assert_eq!(messages[1].json["message"], "quote \" newline \n nul \0 é");
    assert_eq!(messages[1].log_time, 6);
}

#[test]
fn configuration_errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let mut no_unit = specs();
    no_unit[0].fields[0].2 = "Rotor speed".to_string();
    let err = McapLog::start(config(dir.path()), "can0", &no_unit, BTreeMap::new())
        .err()
        .unwrap();
    assert!(err.to_string().contains("rotor_speed"), "{err}");
    let mut clash = specs();
    clash[1].topic = "/can/rx".to_string();
    assert!(matches!(
        McapLog::start(config(dir.path()), "can0", &clash, BTreeMap::new()),
        Err(LogError::Topic { .. })
    ));
    let zero = LogConfig {
        queue_capacity: 0,
        ..config(dir.path())
    };
    match McapLog::start(zero, "can0", &specs(), BTreeMap::new()) {
        Err(LogError::Config { key, .. }) => assert_eq!(key, "queue_capacity"),
        _ => panic!("queue_capacity 0 accepted"),
    }
    assert!(
        files_in(dir.path()).is_empty(),
        "no file for a refused start"
    );
}

#[test]
fn a_restart_continues_the_sequence_and_reports_unfinished_files() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("test-000041-20260101T000000Z.mcap.partial"),
        b"",
    )
    .unwrap();
    let (log, _sender) =
        McapLog::start(config(dir.path()), "can0", &specs(), BTreeMap::new()).unwrap();
    let summary = log.finish().unwrap();
    let name = summary.files[0].file_name().unwrap().to_str().unwrap();
    assert!(name.starts_with("test-000042-"), "{name}");
    let (messages, _) = read(&summary.files[0]);
    assert_eq!(messages.len(), 1);
    assert_eq!(messages[0].json["name"], "log.unfinished_files");
    assert!(
        messages[0].json["message"]
            .as_str()
            .unwrap()
            .contains("000041")
    );
}
