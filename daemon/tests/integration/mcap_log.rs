//! The daemon's MCAP log (`fdid::mcap_log`): queue, drops, rotation, flushing, finishing,
//! bad input, and the round trip of every kind of record through [`fdid::mcap_log::read`].

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use fdid::mcap_log::{
    FieldKind, FrameRecord, Log, LogConfig, LogError, LogRecord, McapLog, NumbersRecord, Severity,
    TopicSpec,
};

fn specs() -> Vec<TopicSpec> {
    vec![
        TopicSpec {
            topic: "/inputs".to_string(),
            schema_name: "fdid/msg/Inputs".to_string(),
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
            schema_name: "fdid/msg/Status".to_string(),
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

/// The log file `path` read back, and whether it was cut off (no summary).
fn read(path: &Path) -> (Log, bool) {
    let log = fdid::mcap_log::read(path).unwrap();
    let cut = log.unfinished > 0;
    (log, cut)
}

fn samples(log: &Log, topic: &str) -> Vec<u64> {
    log.topic(topic)
        .map(|t| t.samples.clone())
        .unwrap_or_default()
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
    let event = messages.events.first().unwrap();
    assert_eq!(event.name, "log.dropped");
    assert_eq!(event.severity, Some(Severity::Warning));
    assert!(
        event
            .message
            .contains(&format!("{dropped} log records dropped")),
        "{}",
        event.message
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
            // One origin for the log times of every file: a frame's wall-clock time is it
            // plus its log time, whichever file holds the frame.
            assert_eq!(facts["clock_origin_unix_ns"], prev["clock_origin_unix_ns"]);
        }
        let ns = |key: &str| facts[key].parse::<u128>().unwrap();
        assert!(ns("started_unix_ns") >= ns("clock_origin_unix_ns"));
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
        assert!(
            samples(&early, "/inputs").is_empty(),
            "chunk closed before the interval"
        );
    }
    let seen = loop {
        let (messages, cut) = read(&partial);
        assert!(cut, "a running file has no footer");
        if samples(&messages, "/inputs").len() == 10 {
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
    // NaN stays NaN; an infinite integer is marked not an integer (read as NaN); a NaN flag is
    // false.
    let input = messages.topic("/inputs").unwrap();
    assert_eq!(input.len(), 1);
    assert!(input.value(0, "rotor_speed").unwrap().is_nan());
    assert!(input.value(0, "counter").unwrap().is_nan());
    assert_eq!(input.value(0, "valid"), Some(0.0));
    let event = &messages.events[0];
    assert_eq!(event.message, "quote \" newline \n nul \0 é");
    assert_eq!(event.time_ns, 6);
    assert_eq!(event.severity, Some(Severity::Critical));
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
    assert_eq!(messages.counts().values().sum::<u64>(), 1);
    assert_eq!(messages.events[0].name, "log.unfinished_files");
    assert!(messages.events[0].message.contains("000041"));
}

/// Frames of every kind the bus has: standard, extended, remote, error, CAN FD with the full
/// 64 bytes.
fn frames() -> Vec<fdid_can::Frame> {
    let fd_payload: Vec<u8> = (0..64).map(|i| (i * 7 + 3) as u8).collect();
    let mut fd = fdid_can::Frame::fd(0x1abc_def0, true, &fd_payload);
    fd.brs = true;
    fd.esi = true;
    vec![
        fdid_can::Frame::new(0x100, &[1, 2, 3, 4, 5, 6, 7, 255]),
        fdid_can::Frame::new(0x7ff, &[]),
        fdid_can::Frame::new_extended(0x1fff_ffff, &[9, 8, 7]),
        fdid_can::Frame::remote(0x123, false, 4),
        fdid_can::Frame::error_report(0x004, &[0, 0x10, 0, 0, 0, 0, 0, 0]),
        fd,
    ]
}

#[test]
fn every_record_kind_round_trips_through_the_reader() {
    let dir = tempfile::tempdir().unwrap();
    let (log, sender) =
        McapLog::start(config(dir.path()), "vcan0", &specs(), BTreeMap::new()).unwrap();
    let inputs = log.topic_by_name("/inputs").unwrap();
    let status = log.topic_by_name("/status").unwrap();
    let values = [
        [1.5, 3.0, 1.0],
        [-0.0, -7.0, 0.0],
        [f64::INFINITY, 2.0_f64.powi(62), 2.0],
        [f64::MIN_POSITIVE, -(2.0_f64.powi(63)), -1.0],
    ];
    for (k, v) in values.iter().enumerate() {
        let k = k as u64;
        sender.send(LogRecord::Numbers(NumbersRecord::new(inputs, 10 * k, k, v)));
        sender.send(LogRecord::Numbers(NumbersRecord::new(
            status,
            10 * k + 1,
            k,
            &[k as f64],
        )));
    }
    let frames = frames();
    let sent: Vec<FrameRecord> = frames
        .iter()
        .enumerate()
        .map(|(i, f)| FrameRecord {
            time_ns: 100 + i as u64,
            rx: i % 2 == 0,
            frame: *f,
        })
        .collect();
    for f in &sent {
        sender.send(LogRecord::Frame(*f));
    }
    for (i, severity) in [
        Severity::Debug,
        Severity::Info,
        Severity::Warning,
        Severity::Error,
        Severity::Critical,
    ]
    .into_iter()
    .enumerate()
    {
        sender.send(LogRecord::Event {
            time_ns: 200 + i as u64,
            severity,
            name: "alarm",
            message: format!("event {i}: ü \"quoted\""),
        });
    }
    let summary = log.finish().unwrap();
    assert!(summary.is_complete(), "{summary:?}");

    let read = fdid::mcap_log::read(dir.path()).unwrap();
    assert_eq!(read.files, summary.files);
    assert_eq!(read.unfinished, 0);
    assert_eq!(read.counts(), summary.messages);
    let t = read.topic("/inputs").unwrap();
    assert_eq!(t.schema_name, "fdid/msg/Inputs");
    let names: Vec<&str> = t.fields.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["rotor_speed", "counter", "valid"]);
    assert_eq!(t.samples, [0, 1, 2, 3]);
    assert_eq!(t.log_times, [0, 10, 20, 30]);
    // Numbers bit for bit; integers exact within int64 (-2^63 is the not-an-integer mark);
    // any value but zero and NaN a true flag.
    let expected = [
        [1.5, 3.0, 1.0],
        [-0.0, -7.0, 0.0],
        [f64::INFINITY, 2.0_f64.powi(62), 1.0],
        [f64::MIN_POSITIVE, f64::NAN, 1.0],
    ];
    for (i, e) in expected.iter().enumerate() {
        let row = t.row(i).unwrap();
        for (got, want) in row.iter().zip(e) {
            assert_eq!(got.to_bits(), want.to_bits(), "row {i}: {row:?}");
        }
    }
    assert_eq!(t.column("counter").unwrap()[1], -7.0);
    let m = t.messages().nth(1).unwrap();
    assert_eq!((m.topic(), m.log_time, m.sample), ("/inputs", 10, 1));
    assert_eq!(m.get("counter"), Some(-7.0));
    assert_eq!(m.fields().count(), 3);
    let status = read.topic("/status").unwrap();
    assert_eq!(status.column("state").unwrap(), [0.0, 1.0, 2.0, 3.0]);
    assert_eq!(status.log_times, [1, 11, 21, 31]);

    let (rx, tx): (Vec<FrameRecord>, Vec<FrameRecord>) = sent.iter().partition(|f| f.rx);
    assert_eq!(read.rx, rx);
    assert_eq!(read.tx, tx);
    let (only_rx, only_tx) = fdid::mcap_log::read_frames(dir.path()).unwrap();
    assert_eq!((only_rx, only_tx), (rx, tx));
    assert_eq!(read.events.len(), 5);
    for (i, e) in read.events.iter().enumerate() {
        assert_eq!(e.time_ns, 200 + i as u64);
        assert_eq!(e.name, "alarm");
        assert_eq!(e.message, format!("event {i}: ü \"quoted\""));
        assert_eq!(e.severity.map(Severity::level), Some(i as u8 + 1));
    }
    let some = fdid::mcap_log::read_topics(dir.path(), |t| t == "/status").unwrap();
    assert_eq!(some.topics.len(), 1);
    assert!(some.rx.is_empty() && some.events.is_empty());
}

#[test]
fn the_reader_joins_rotated_files_and_reads_an_unfinished_one() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = LogConfig {
        max_file_bytes: 16 * 1024,
        flush_interval: Duration::from_millis(50),
        ..config(dir.path())
    };
    let (log, sender) = McapLog::start(cfg, "vcan0", &specs(), BTreeMap::new()).unwrap();
    const N: u64 = 20_000;
    for k in 0..N {
        sender.send(numbers(&log, k));
        sender.send(LogRecord::Frame(FrameRecord {
            time_ns: k * 10_000_000,
            rx: true,
            frame: fdid_can::Frame::new(0x100, &k.to_le_bytes()),
        }));
    }
    let summary = log.finish().unwrap();
    assert!(summary.files.len() >= 3);
    // A crash leaves the last file without its end: cut it inside its last chunk.
    let last = summary.files.last().unwrap();
    let bytes = std::fs::read(last).unwrap();
    let partial = PathBuf::from(format!("{}.partial", last.display()));
    std::fs::write(&partial, &bytes[..bytes.len() * 2 / 3]).unwrap();
    std::fs::remove_file(last).unwrap();
    let read = fdid::mcap_log::read(dir.path()).unwrap();
    assert_eq!(read.files.len(), summary.files.len());
    assert_eq!(read.unfinished, 1);
    let got = samples(&read, "/inputs");
    assert!(
        got.len() as u64 > N / 2 && (got.len() as u64) < N,
        "{}",
        got.len()
    );
    assert_eq!(got, (0..got.len() as u64).collect::<Vec<_>>());
    let frames: Vec<u64> = read.rx.iter().map(|f| f.time_ns / 10_000_000).collect();
    assert_eq!(frames, (0..frames.len() as u64).collect::<Vec<_>>());
}
