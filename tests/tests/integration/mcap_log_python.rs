//! The daemon's MCAP log read by the reference Python reader (`mcap` from PyPI, in the test's own
//! venv) with every CDR message decoded by `mcap-ros2-support` through its channel's ros2msg
//! schema and each field the schema declares checked for its type (and range): a finished log
//! with every topic, a file whose writer process was killed with SIGKILL, and a log the
//! daemon's loop wrote with its real topics (read back by `fdid::mcap_log::read` too).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::io::{BufRead as _, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fdid::mcap_log::{
    FieldKind, FrameRecord, LogConfig, LogRecord, LogSender, McapLog, NumbersRecord, Severity,
    TopicSpec,
};
use serde_json::Value;

const PACKAGES: &[&str] = &["mcap==1.6.0", "mcap-ros2-support==0.6.0"];

/// Reads an MCAP file with the Python reader: `seek` (make_reader, summary and indexes) or
/// `stream` (StreamReader, which tolerates a missing end); decodes every message with
/// mcap-ros2-support and checks each field of its schema; prints one JSON object.
const READER: &str = r##"
import json, sys
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Schema, Channel, Message, Footer
from mcap_ros2.decoder import DecoderFactory

path, mode = sys.argv[1], sys.argv[2]
out = {"topics": {}, "truncated": False, "error": None, "footer": False,
       "schemas": [], "statistics": None, "metadata": []}
factory = DecoderFactory()
decoders, fields = {}, {}
INTEGERS = {"uint8": (0, 255), "uint32": (0, 2**32 - 1), "int64": (-2**63, 2**63 - 1),
            "uint64": (0, 2**64 - 1)}

def parse(text):
    """(type, array length or None, name) of each field of a ros2msg text (no constants)."""
    result = []
    for line in text.splitlines():
        body = line.split("#", 1)[0].strip()
        if not body or "=" in body:
            continue
        ty, name = body.split()
        n = None
        if ty.endswith("]"):
            ty, n = ty[:-1].split("[")
            n = int(n)
        result.append((ty, n, name))
    return result

def check(ty, value):
    if ty == "float64":
        return isinstance(value, float)
    if ty == "bool":
        return isinstance(value, bool)
    if ty == "string":
        return isinstance(value, str)
    lo, hi = INTEGERS[ty]
    return isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi

def add_schema(schema):
    fields[schema.id] = parse(schema.data.decode())
    out["schemas"].append([schema.name, schema.encoding])

def on_message(schema, channel, message):
    t = out["topics"].setdefault(channel.topic, {
        "schema": schema.name, "schema_encoding": schema.encoding,
        "message_encoding": channel.message_encoding, "count": 0, "invalid": 0,
        "first_error": None, "keys": []})
    t["count"] += 1
    if channel.id not in decoders:
        decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
    msg = decoders[channel.id](message.data)
    problems = []
    for ty, n, name in fields[schema.id]:
        if not hasattr(msg, name):
            problems.append(f"no field {name}")
            continue
        value = getattr(msg, name)
        if n is not None:
            items = list(value)
            if len(items) != n or not all(check(ty, v) for v in items):
                problems.append(f"{name}: {value!r} is not {ty}[{n}]")
        elif not check(ty, value):
            problems.append(f"{name}: {value!r} is not {ty}")
    if problems:
        t["invalid"] += 1
        t["first_error"] = t["first_error"] or "; ".join(problems)
    key = next((getattr(msg, k) for k in ("sample", "id", "name") if hasattr(msg, k)), None)
    t["keys"].append(key)

with open(path, "rb") as f:
    if mode == "seek":
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema in summary.schemas.values():
            add_schema(schema)
        counts = summary.statistics.channel_message_counts
        out["statistics"] = {summary.channels[c].topic: n for c, n in counts.items()}
        out["metadata"] = [m.name for m in reader.iter_metadata()]
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            on_message(schema, channel, message)
        out["footer"] = True
    else:
        schemas, channels = {}, {}
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                    add_schema(record)
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    on_message(schemas[channel.schema_id], channel, record)
                elif isinstance(record, Footer):
                    out["footer"] = True
        except Exception as e:
            out["truncated"] = True
            out["error"] = type(e).__name__ + ": " + str(e)
print(json.dumps(out))
"##;

fn read_with_python(path: &Path, mode: &str) -> Value {
    let python = fdid_e2e::python::venv("mcap", PACKAGES).unwrap();
    let output = Command::new(python)
        .args(["-c", READER])
        .arg(path)
        .arg(mode)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "python reader failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

const NUMERIC: &[(&str, &str)] = &[
    ("/inputs", "fdid/msg/Inputs"),
    ("/estimates/state", "fdid/msg/EstimatedState"),
    ("/estimates/faults", "fdid/msg/EstimatedFaults"),
    ("/compensation", "fdid/msg/Compensation"),
    ("/alarms", "fdid/msg/Alarms"),
    ("/status", "fdid/msg/Status"),
];

fn specs() -> Vec<TopicSpec> {
    NUMERIC
        .iter()
        .map(|(topic, schema)| TopicSpec {
            topic: topic.to_string(),
            schema_name: schema.to_string(),
            description: format!("test topic {topic}"),
            fields: vec![
                (
                    "x".to_string(),
                    FieldKind::Number,
                    "A value [rad/s]".to_string(),
                ),
                (
                    "n".to_string(),
                    FieldKind::Integer,
                    "A count [-]".to_string(),
                ),
                (
                    "flag".to_string(),
                    FieldKind::Bool,
                    "A flag [-]".to_string(),
                ),
            ],
        })
        .collect()
}

/// Sends samples `range` on every numeric topic (with non-finite values now and then), one
/// received and one sent frame each, and an event every 50 samples.
fn send_samples(log: &McapLog, sender: &LogSender, range: std::ops::Range<u64>) {
    for k in range {
        let t = k * 10_000_000;
        for topic in log.topic_ids() {
            let x = if k % 7 == 0 { f64::NAN } else { k as f64 * 0.1 };
            sender.send(LogRecord::Numbers(NumbersRecord::new(
                *topic,
                t,
                k,
                &[x, (k % 5) as f64, (k % 2) as f64],
            )));
        }
        for rx in [true, false] {
            sender.send(LogRecord::Frame(FrameRecord {
                time_ns: t,
                rx,
                frame: fdid_can::Frame::classic(
                    if rx { 0x100 } else { 0x1abc_def0 },
                    !rx,
                    &[k as u8, 1, 2, 3, 4, 5, 6, 255],
                ),
            }));
        }
        if k % 50 == 0 {
            let severity = [
                Severity::Debug,
                Severity::Info,
                Severity::Warning,
                Severity::Error,
                Severity::Critical,
            ][(k / 50 % 5) as usize];
            sender.send(LogRecord::Event {
                time_ns: t,
                severity,
                name: "alarm.test",
                message: format!("sample {k} \"quoted\""),
            });
        }
    }
}

fn config(dir: &Path, flush_interval: Duration) -> LogConfig {
    LogConfig {
        dir: dir.to_path_buf(),
        file_prefix: "fdid".to_string(),
        flush_interval,
        queue_capacity: 100_000,
        ..LogConfig::default()
    }
}

fn check_schemas(out: &Value) {
    let schemas = out["schemas"].as_array().unwrap();
    assert_eq!(schemas.len(), NUMERIC.len() + 2, "{schemas:?}");
    for v in schemas {
        assert_eq!(v[1], "ros2msg", "{v}");
    }
    let topics = out["topics"].as_object().unwrap();
    for (topic, t) in topics {
        assert_eq!(t["invalid"], 0, "{topic}: {}", t["first_error"]);
        assert_eq!(t["schema_encoding"], "ros2msg", "{topic}");
        assert_eq!(t["message_encoding"], "cdr", "{topic}");
        let expected = match topic.as_str() {
            "/can/rx" | "/can/tx" => "fdid/msg/CanFrame",
            "/events" => "fdid/msg/Event",
            other => NUMERIC.iter().find(|(n, _)| *n == other).unwrap().1,
        };
        assert_eq!(t["schema"], expected, "{topic}");
    }
}

fn keys(out: &Value, topic: &str) -> Vec<u64> {
    out["topics"][topic]["keys"]
        .as_array()
        .unwrap_or_else(|| panic!("no topic {topic}"))
        .iter()
        .map(|k| k.as_u64().unwrap())
        .collect()
}

#[test]
fn python_reader_sees_every_topic_schema_and_message() {
    let dir = tempfile::tempdir().unwrap();
    let metadata = BTreeMap::from([("config".to_string(), "test".to_string())]);
    let (log, sender) = McapLog::start(
        config(dir.path(), Duration::from_secs(2)),
        "vcan0",
        &specs(),
        metadata,
    )
    .unwrap();
    const N: u64 = 500;
    send_samples(&log, &sender, 0..N);
    let summary = log.finish().unwrap();
    assert!(summary.is_complete(), "{summary:?}");
    assert_eq!(summary.files.len(), 1);

    let out = read_with_python(&summary.files[0], "seek");
    check_schemas(&out);
    let mut expected: BTreeMap<String, u64> = NUMERIC
        .iter()
        .map(|(topic, _)| (topic.to_string(), N))
        .collect();
    expected.insert("/can/rx".to_string(), N);
    expected.insert("/can/tx".to_string(), N);
    expected.insert("/events".to_string(), N / 50);
    let counted: BTreeMap<String, u64> = out["topics"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, t)| (k.clone(), t["count"].as_u64().unwrap()))
        .collect();
    assert_eq!(counted, expected);
    let statistics: BTreeMap<String, u64> =
        serde_json::from_value(out["statistics"].clone()).unwrap();
    assert_eq!(statistics, expected);
    assert_eq!(summary.messages, expected);
    for (topic, _) in NUMERIC {
        assert_eq!(keys(&out, topic), (0..N).collect::<Vec<_>>(), "{topic}");
    }
    assert_eq!(out["metadata"], serde_json::json!(["fdid.log", "fdid"]));
}

/// Set in the child process of the kill test: the folder to log into.
const CHILD_ENV: &str = "FDID_MCAP_LOG_KILL_CHILD";
const PHASE: u64 = 300;

/// The child: logs `PHASE` samples, waits until its own file shows them (a chunk was closed),
/// says so, logs `PHASE` more (the writer holds them in an open chunk for 5 s) and waits to be
/// killed.
fn child(dir: &Path) -> ! {
    let (log, sender) = McapLog::start(
        config(dir, Duration::from_secs(5)),
        "vcan0",
        &specs(),
        BTreeMap::new(),
    )
    .unwrap();
    send_samples(&log, &sender, 0..PHASE);
    let path = log.first_file().to_path_buf();
    let started = Instant::now();
    loop {
        let bytes = std::fs::read(&path).unwrap();
        let count = mcap::MessageStream::new(&bytes)
            .map(|s| s.take_while(Result::is_ok).count())
            .unwrap_or(0);
        if count as u64 == PHASE * (NUMERIC.len() as u64 + 2) + PHASE / 50 {
            break;
        }
        assert!(started.elapsed() < Duration::from_secs(30), "never flushed");
        std::thread::sleep(Duration::from_millis(20));
    }
    println!("FLUSHED");
    send_samples(&log, &sender, PHASE..2 * PHASE);
    std::thread::sleep(Duration::from_millis(100));
    println!("SENT");
    loop {
        std::thread::sleep(Duration::from_secs(1));
    }
}

#[test]
fn python_reader_reads_a_killed_writers_file_up_to_its_last_flush() {
    if let Some(dir) = std::env::var_os(CHILD_ENV) {
        child(Path::new(&dir));
    }
    let dir = tempfile::tempdir().unwrap();
    let mut process = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            &libtest_name("python_reader_reads_a_killed_writers_file_up_to_its_last_flush"),
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = process.stdout.take().unwrap();
    let mut lines = BufReader::new(stdout).lines();
    let mut flushed = false;
    for line in lines.by_ref() {
        let line = line.unwrap();
        // libtest prints `test … ... ` before the child's first line.
        flushed |= line.ends_with("FLUSHED");
        if line.ends_with("SENT") {
            break;
        }
    }
    process.kill().unwrap(); // SIGKILL
    let status = process.wait().unwrap();
    assert!(flushed && !status.success(), "child: {status}");

    let files: Vec<PathBuf> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let file = &files[0];
    assert!(
        file.to_str().unwrap().ends_with(".mcap.partial"),
        "{file:?}"
    );

    let out = read_with_python(file, "stream");
    assert!(
        !out["footer"].as_bool().unwrap(),
        "a killed writer leaves no footer"
    );
    check_schemas(&out);
    // The stream reader stops at the open chunk (its header still has the placeholder length).
    assert!(out["truncated"].as_bool().unwrap(), "{}", out["error"]);
    // Everything before the flush is there, in order; what followed was in the open chunk (the
    // next flush was 5 s away): none of it.
    for topic in NUMERIC.iter().map(|(t, _)| *t) {
        assert_eq!(keys(&out, topic), (0..PHASE).collect::<Vec<_>>(), "{topic}");
    }
    for topic in ["/can/rx", "/can/tx"] {
        assert_eq!(out["topics"][topic]["count"], PHASE, "{topic}");
    }
    assert_eq!(out["topics"]["/events"]["count"], PHASE / 50);
}

/// The daemon's loop (tokio, in-process bus, the real topics of `fdid::run::logged`, the
/// diagnosis bank's included) writes a log; the Python reader finds every topic with the
/// daemon's counts, and every message valid against its schema; `fdid::mcap_log::read` finds
/// the same messages with the fields of the topics' specs.
#[test]
fn python_reader_checks_a_log_the_daemon_wrote() {
    use fdid::run::logged::{LoggedEvents, topics};
    use fdid::run::{Core, IoTiming, Setup, serve};
    use fdid_can::Frame;
    use fdid_can::{MemoryBus, MemoryConnector};

    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fdid.toml");
    std::fs::write(
        &path,
        format!(
            "[files]\ndbc = \"{}\"\nmodel = \"{}\"\ngains = \"{}\"\n[alarms]\nsigma = [21.0, 0.012]\n[log]\ndir = \"{}\"\n{}",
            root.join("dbc/turbine.dbc").display(),
            root.join("examples/turbine-ts-model.toml").display(),
            root.join("examples/turbine-gains.toml").display(),
            dir.path().join("log").display(),
            fdid_e2e::daemon_config::shipped_diagnosis_section(),
        ),
    )
    .unwrap();
    let daemon_config = fdid::config::Config::load(&path).unwrap();
    let dbc = fdid_dbc::Dbc::load(&daemon_config.files.dbc).unwrap();
    let mut core = Core::new(Setup::load(daemon_config.clone()).unwrap()).unwrap();
    let specs = topics(
        &core.input_names(),
        &core.state_names(),
        &core.fault_names(),
        core.residual_sigma().as_ref(),
    );
    assert!(core.has_diagnosis());
    let (log, sender) = McapLog::start(
        config(dir.path().join("log").as_path(), Duration::from_secs(1)),
        "memory",
        &specs,
        BTreeMap::new(),
    )
    .unwrap();
    // Every topic written (the residual-level ones too), for every schema to be checked.
    let mut events = LoggedEvents::new(
        sender,
        log.topic_ids().to_vec(),
        fdid::service::Service::from_env(),
        core.state_names().len(),
    )
    .with_residuals(true);
    let bus = MemoryBus::new("memory");
    let mut connector = MemoryConnector(Some(bus.endpoint()));
    let turbine = bus.endpoint();
    let bound = Setup::load(daemon_config.clone()).unwrap().inputs;
    let mut messages: Vec<&str> = bound.iter().map(|(_, r)| r.message.as_str()).collect();
    messages.sort_unstable();
    messages.dedup();
    const SAMPLES: u64 = 200;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let counters = runtime.block_on(async {
        let daemon = serve(
            &mut core,
            &mut connector,
            IoTiming {
                tx_attempts: 2,
                tx_retry_delay: Duration::from_micros(100),
                reconnect: Duration::from_millis(10),
                heartbeat: Duration::from_millis(100),
            },
            &mut events,
            async {
                stop_rx.await.ok();
            },
        );
        let drive = async {
            for k in 0..SAMPLES {
                for name in &messages {
                    let m = dbc.message(name).unwrap();
                    let values: Vec<f64> = m
                        .signals()
                        .iter()
                        .map(|s| match s.name.as_str() {
                            "wind_speed" => 12.0,
                            n if n.starts_with("rotor_speed") => 1.6,
                            n if n.starts_with("generator_speed") => 153.0,
                            "generator_torque" | "generator_torque_ref" => 30_000.0,
                            "generator_power" => 4.6e6,
                            _ => 2.0,
                        })
                        .collect();
                    let mut data = [0_u8; 8];
                    let dlc = m.encode(&values, (k % 16) as u8, &mut data).unwrap();
                    turbine.send_now(&Frame::classic(m.id, m.extended, &data[..dlc]));
                }
                tokio::time::sleep(Duration::from_millis(1)).await;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
            stop_tx.send(()).ok();
        };
        let (counters, ()) = tokio::join!(daemon, drive);
        counters.unwrap()
    });
    drop(events);
    let summary = log.finish().unwrap();
    assert!(summary.is_complete(), "{summary:?}");
    assert_eq!(
        summary.rejected, 0,
        "records that do not fit their topic: {summary:?}"
    );
    let steps = core.counters().steps;
    assert_eq!(steps, SAMPLES);

    let out = read_with_python(&summary.files[0], "seek");
    let topic = |t: &str| &out["topics"][t];
    assert_eq!(specs.len(), 13);
    for t in specs.iter().map(|s| s.topic.as_str()) {
        assert_eq!(topic(t)["count"].as_u64(), Some(steps), "{t}: {out}");
        assert_eq!(topic(t)["invalid"].as_u64(), Some(0), "{t}: {out}");
        assert_eq!(topic(t)["schema_encoding"], "ros2msg", "{t}");
        assert_eq!(topic(t)["message_encoding"], "cdr", "{t}");
    }
    assert_eq!(
        topic("/can/rx")["count"].as_u64(),
        Some(SAMPLES * messages.len() as u64)
    );
    assert_eq!(topic("/can/tx")["count"].as_u64(), Some(counters.sent));
    assert_eq!(topic("/can/rx")["schema"], "fdid/msg/CanFrame");
    // The start (Starting → pass-through during the hold-off) is an event.
    assert!(
        topic("/events")["count"].as_u64().unwrap_or(0) >= 1,
        "{out}"
    );
    assert_eq!(topic("/events")["invalid"].as_u64(), Some(0));

    let log = fdid::mcap_log::read(&dir.path().join("log")).unwrap();
    assert_eq!(log.counts(), summary.messages);
    for spec in &specs {
        let t = log.topic(&spec.topic).unwrap();
        assert_eq!(t.schema_name, spec.schema_name);
        let names: Vec<&str> = t.fields.iter().map(|(n, _)| n.as_str()).collect();
        let expected: Vec<&str> = spec.fields.iter().map(|(n, _, _)| n.as_str()).collect();
        assert_eq!(names, expected, "{}", spec.topic);
        assert_eq!(t.samples, (0..steps).collect::<Vec<_>>(), "{}", spec.topic);
    }
    assert_eq!(log.rx.len() as u64, SAMPLES * messages.len() as u64);
    assert!(log.rx.iter().all(|f| f.rx) && log.tx.iter().all(|f| !f.rx));
    assert_eq!(log.tx.len() as u64, counters.sent);
}

/// The name libtest knows this module's test `name` by (its path without the crate's name: the
/// tests are modules of one binary).
fn libtest_name(name: &str) -> String {
    match module_path!().split_once("::") {
        Some((_, module)) => format!("{module}::{name}"),
        None => name.to_owned(),
    }
}
