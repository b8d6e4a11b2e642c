//! The daemon's MCAP log: every stage of the control loop sends [`LogRecord`]s through a
//! bounded queue ([`LogSender::send`], never blocks, allocates nothing for numbers and frames)
//! to a writer thread that owns the files.
//!
//! # Topics
//!
//! Every message is CDR (`message_encoding` `cdr`) described by a ROS 2 message definition
//! (`schema_encoding` `ros2msg`, flat: no nested types), the encoding of every MCAP file the
//! project writes ([`logformat`]); each field's comment ends in its unit in brackets (`[1]`
//! when there is none). Viewers (Foxglove) and the Python `mcap-ros2-support` decoder read
//! them without project code; [`read()`] reads them back in Rust.
//!
//! | topic | schema | content |
//! |---|---|---|
//! | the [`TopicSpec`]s given to [`McapLog::start`] (`/inputs`, `/estimates/state`, …) | the spec's `schema_name` (`fdid/msg/Inputs`) | `uint64 sample`, then one field per value: a `Number` `float64` (NaN and infinities as they are), a `Bool` `bool`, an `Integer` `int64` ([`NOT_AN_INTEGER`] when the value was not an integer) |
//! | `/can/rx`, `/can/tx` | [`CAN_FRAME_SCHEMA`] (`fdid/msg/CanFrame`) | every field of [`fdid_can::Frame`]: `id`, `is_extended`, `is_rtr`, `is_error`, `is_fd`, `brs`, `esi`, `len`, `uint8[64] data`; the interface is the file's `fdid.log` metadata |
//! | `/events` | [`EVENT_SCHEMA`] (`fdid/msg/Event`) | `level` (constants `DEBUG`=1 … `FATAL`=5), `name`, `message` |
//!
//! # Size
//!
//! At 100 Hz with the diagnosis bank the log is **138 MB per hour** as shipped (`fdid demo`'s
//! 4400 s benchmark: 168,655,667 bytes), every frame received and sent and every estimate kept
//! exactly; with `log.residuals = true` (the residual-level topics `/estimates/residual`,
//! `/diagnosis/residuals`, `/diagnosis/scales` too, as `fdid demo` and a re-run by `fdid
//! analyze` log them) **220 MB per hour** (268,812,472 bytes). As JSON with zstd level 1, every
//! topic and the whitened residuals, it was 557,945,307 bytes, 456 MB per hour. On a bus, where
//! frames come at irregular times, the log is about 1 % larger: the vcan suite's 40 s demo
//! on vcan0 logs 2,530,461 bytes against 2,505,323 in process (it prints both), and the same
//! bus log as shipped is 143.9 MB per hour (`examples/log_size.rs` writes a log again without
//! the residual-level topics and prints both sizes per hour). The residuals
//! are not lost by leaving them out: `fdid analyze --input <log> --out <dir>` re-runs the
//! daemon on the log's frames and gets every record of the daemon's log back bit for bit
//! (`daemon/tests/integration/analyze_daemon_log.rs`), residuals included. Per topic (the
//! first 600 s with residuals, each topic's cost the growth of the whole log it causes;
//! measured at 229 MB per hour, before the frames lost `wall_time_ns`):
//!
//! | topic | messages per s | MB per hour |
//! |---|---|---|
//! | `/diagnosis/residuals` (24 `float64`) | 100 | 60.5 |
//! | `/can/rx` | 600 | 50.3 |
//! | `/can/tx` | 1000 | 28.0 |
//! | `/estimates/state` | 100 | 18.4 |
//! | `/estimates/residual` | 100 | 12.9 |
//! | `/inputs` | 100 | 9.1 |
//! | `/diagnosis/scales` | 100 | 8.8 |
//! | `/diagnosis/corrected` | 100 | 7.6 |
//! | `/estimates/faults` | 100 | 7.6 |
//! | `/compensation` | 100 | 5.1 |
//! | `/status`, `/alarms`, `/diagnosis/{state,classes,estimates}`, `/events` | 100 each | 8.1 together |
//!
//! What made it smaller, in turn: CDR instead of JSON (456 → about 310 MB/h); the whitened
//! residuals no longer logged, as each is exactly `residual / (scale × σ)` (`DiagnosisBank::step`)
//! with the scales in `/diagnosis/scales` (8.8 MB/h instead of 66) and σ in the comments of the
//! residuals' schema (→ 254 MB/h); no time in the payloads, the log time is it (→ 245 MB/h); zstd
//! level 6 instead of 1 (→ 229 MB/h, at 135 MB/s here: 0.3 % of a core for the 0.4 MB/s of
//! messages). What did not: merging a sample's numeric
//! topics into one message (the message records' overhead compresses to a few bytes: no gain),
//! chunks of 4 MiB instead of 1 (−0.3 %), zstd 9 (larger than 6), 12 (−3 %, three times the
//! time), 19 (−7 %, a fifth of a core), CAN payloads of 8 bytes instead of 64 (−2 %, but a CAN
//! FD frame would lose bytes). The rest is the values
//! themselves: a `float64` of a noisy quantity keeps 7 of its 8 bytes under any compressor, and
//! the residuals, estimates and frames alone are about 150 MB per hour of such bytes; going
//! further means values not kept exactly (`float32`, quantised residuals) or not kept: the
//! residuals, which the frames give again exactly, are what the shipped configuration leaves
//! out (−82 MB/h). On a bus two things cost more than they do in process, where every frame
//! of a sample has the sample's time: each frame's own wall-clock time in its payload
//! (`wall_time_ns`, the origin in the metadata plus the log time: now only the origin is
//! written; −11 % of the vcan demo's log) and each sent frame's own send time (now the time of
//! the event it answers, as a re-run gives it again; −10 %). Together they took the vcan demo's
//! log from 21 % over the in-process one to 1 %.
//!
//! # Time
//!
//! A message's log and publish time is the record's `time_ns` (no payload repeats it): the
//! daemon's monotonic clock since it started, which never jumps (a gateway without a real-time
//! clock may step its wall clock at boot). A frame's time is when the daemon handled it in user
//! space, not the kernel's receive timestamp. The wall clock read when the log started is each
//! file's `clock_origin_unix_ns` (`fdid.log` metadata, the same in every file of a run; the
//! file's own start is `started_unix_ns`): a message's wall-clock time is the origin plus its
//! log time, to within the few milliseconds between the log's start and the loop's. The
//! writer's own events (dropped records) take the latest time it has seen.
//!
//! # Files
//!
//! `<dir>/<prefix>-<seq>-<UTC start, YYYYMMDDTHHMMSSZ>.mcap`, sequence numbers continuing from
//! the files already in `dir`. A file is written as `<name>.mcap.partial` and renamed to
//! `<name>.mcap` once `finish()` has succeeded, so a file left by a crash is recognisable by its
//! name (and reported at the next start). Chunks are zstd-compressed (level 6) and closed at least every
//! [`LogConfig::flush_interval`] (and at about 1 MiB uncompressed): a file cut off by a crash
//! is readable by a streaming reader up to its last closed chunk (`mcap recover` restores its
//! summary). Message indexes are not written (for messages of a few hundred bytes they would be
//! a large part of the file); the chunk indexes and statistics are. A file is rotated at the first
//! chunk boundary past [`LogConfig::max_file_bytes`] or after [`LogConfig::max_file_age`];
//! rotation happens between two records, so no record is lost or reordered.
//!
//! # Losses
//!
//! A record that finds the queue full is dropped and counted ([`LogSender::dropped`]); the
//! writer logs the count (a `log.dropped` event on `/events` and a tracing warning) at most
//! every [`DROP_REPORT_INTERVAL`] and at the end. A record that does not match its topic
//! (unknown topic, wrong number of values) is rejected and counted; a record that could not be
//! written because of an I/O error is counted as lost (the writer then starts a new file). All
//! three counts are in the [`LogSummary`] that [`McapLog::finish`] returns.

mod cdr;
pub mod read;
mod writer;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

pub use cdr::{CAN_FRAME_SCHEMA, EVENT_SCHEMA, FRAME_DATA_LEN, NOT_AN_INTEGER};
pub use read::{Event, Log, Message, ReadError, Topic, read, read_frames, read_topics};

/// Topic of the frames the daemon received.
pub const CAN_RX_TOPIC: &str = "/can/rx";
/// Topic of the frames the daemon sent.
pub const CAN_TX_TOPIC: &str = "/can/tx";
/// Topic of the events (alarms, state changes, the writer's own reports).
pub const EVENTS_TOPIC: &str = "/events";
/// The most fields a numeric topic may have (the size of [`NumbersRecord::values`]).
pub const MAX_FIELDS: usize = 32;
/// How often at most the writer reports dropped records.
pub const DROP_REPORT_INTERVAL: Duration = Duration::from_secs(10);

/// Where and how the log is written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogConfig {
    /// Folder of the files (created if missing).
    pub dir: PathBuf,
    /// Start of every file name (no `/`).
    pub file_prefix: String,
    /// A file is closed at the first chunk boundary past this size.
    pub max_file_bytes: u64,
    /// A file is closed once it is this old.
    pub max_file_age: Duration,
    /// Longest time a written record stays in an open (not yet readable) chunk.
    pub flush_interval: Duration,
    /// Records the queue holds before [`LogSender::send`] drops them.
    pub queue_capacity: usize,
}

impl LogConfig {
    /// The log a daemon configuration's `[log]` section asks for, its files named
    /// `<prefix>-….mcap`.
    #[must_use]
    pub fn of(section: &crate::config::LogSection, file_prefix: &str) -> Self {
        Self {
            dir: section.dir.clone(),
            file_prefix: file_prefix.to_owned(),
            max_file_bytes: section.max_file_mib * 1024 * 1024,
            max_file_age: Duration::from_secs(section.max_file_minutes * 60),
            flush_interval: Duration::from_secs_f64(section.flush_interval_s),
            queue_capacity: section.queue_capacity,
        }
    }
}

impl Default for LogConfig {
    /// `/var/log/fdid`, prefix `fdid`, 256 MiB, 1 h, 2 s, 4096 records.
    fn default() -> Self {
        Self {
            dir: PathBuf::from("/var/log/fdid"),
            file_prefix: "fdid".to_string(),
            max_file_bytes: 256 * 1024 * 1024,
            max_file_age: Duration::from_secs(3600),
            flush_interval: Duration::from_secs(2),
            queue_capacity: 4096,
        }
    }
}

/// How a numeric field is written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldKind {
    /// A `float64`, as it is (NaN and infinities included).
    Number,
    /// An `int64`; [`NOT_AN_INTEGER`] when the value is not an integer within `int64`.
    Integer,
    /// A `bool`: `true` when the value is neither zero nor NaN.
    Bool,
}

/// A numeric topic, by its index in the specs given to [`McapLog::start`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TopicId(u16);

impl TopicId {
    /// The index of the topic's spec.
    pub fn index(self) -> usize {
        usize::from(self.0)
    }
}

/// A numeric topic: its name, schema and fields.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicSpec {
    /// Topic name, e.g. `/inputs`.
    pub topic: String,
    /// Schema name in ROS 2 form `package/msg/Type`, e.g. `fdid/msg/Inputs`.
    pub schema_name: String,
    /// What a message of the topic is (the schema's description).
    pub description: String,
    /// Per field: name (a ros2msg field name: lower case, digits, single underscores), kind,
    /// description ending in the unit in brackets (`"Rotor speed [rad/s]"`).
    pub fields: Vec<(String, FieldKind, String)>,
}

/// One message of a numeric topic. `Copy` and without heap: sending it allocates nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NumbersRecord {
    /// The topic.
    pub topic: TopicId,
    /// Monotonic time since the daemon started [ns].
    pub time_ns: u64,
    /// Sample (tick) number.
    pub sample: u64,
    /// The values, in the order of the topic's fields; only the first `len` are used.
    pub values: [f64; MAX_FIELDS],
    /// How many values are used; must equal the topic's field count.
    pub len: usize,
}

impl NumbersRecord {
    /// A record of `values` (more than [`MAX_FIELDS`] values make a record the writer rejects).
    pub fn new(topic: TopicId, time_ns: u64, sample: u64, values: &[f64]) -> Self {
        let mut array = [0.0; MAX_FIELDS];
        for (slot, value) in array.iter_mut().zip(values) {
            *slot = *value;
        }
        Self {
            topic,
            time_ns,
            sample,
            values: array,
            len: values.len(),
        }
    }
}

/// A CAN frame received or sent (the interface is fixed per log).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRecord {
    /// Monotonic time since the daemon started when it handled the frame [ns] (user space,
    /// not the kernel's receive time); the wall-clock time is the file's
    /// `clock_origin_unix_ns` plus this.
    pub time_ns: u64,
    /// Received (`true`, `/can/rx`) or sent (`false`, `/can/tx`).
    pub rx: bool,
    /// The frame (payload bytes past `dlc` logged as given).
    pub frame: fdid_can::Frame,
}

/// Severity of an event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    /// Diagnostic detail.
    Debug,
    /// Normal event (an alarm cleared, a state change).
    Info,
    /// Recoverable problem (an alarm raised, records dropped).
    Warning,
    /// A failure the daemon works around (pass-through).
    Error,
    /// A failure that needs a person.
    Critical,
}

impl Severity {
    /// Lower-case name (`"warning"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Debug => "debug",
            Self::Info => "info",
            Self::Warning => "warning",
            Self::Error => "error",
            Self::Critical => "critical",
        }
    }

    /// The `level` of an event message: DEBUG 1, INFO 2, WARNING 3, ERROR 4, FATAL 5 (the
    /// levels of ROS 2 and Foxglove logs).
    pub fn level(self) -> u8 {
        match self {
            Self::Debug => 1,
            Self::Info => 2,
            Self::Warning => 3,
            Self::Error => 4,
            Self::Critical => 5,
        }
    }

    /// The severity of a `level` (`None` outside 1–5).
    pub fn of_level(level: u8) -> Option<Self> {
        Some(match level {
            1 => Self::Debug,
            2 => Self::Info,
            3 => Self::Warning,
            4 => Self::Error,
            5 => Self::Critical,
            _ => return None,
        })
    }
}

/// What the control loop sends to the log.
#[derive(Clone, Debug, PartialEq)]
// Boxing the numbers would allocate per record in the control loop; the queue's slots are
// allocated once.
#[allow(clippy::large_enum_variant)]
pub enum LogRecord {
    /// A message of a numeric topic.
    Numbers(NumbersRecord),
    /// A raw CAN frame.
    Frame(FrameRecord),
    /// An event on `/events`.
    Event {
        /// Monotonic time since the daemon started [ns].
        time_ns: u64,
        /// Severity.
        severity: Severity,
        /// What kind of event (`"alarm"`, `"log.dropped"`).
        name: &'static str,
        /// Human-readable text.
        message: String,
    },
}

/// Errors of the log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// A configuration value is unusable.
    #[error("log configuration: `{key}` {problem}")]
    Config {
        /// The [`LogConfig`] field.
        key: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// A topic spec is unusable.
    #[error("log topic `{topic}`: {problem}")]
    Topic {
        /// The topic name.
        topic: String,
        /// What is wrong.
        problem: String,
    },
    /// A file operation failed.
    #[error("log file {}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("log file {}: {source}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: mcap::McapError,
    },
    /// The writer thread could not be started or panicked.
    #[error("log writer thread: {0}")]
    Thread(String),
}

/// What the log wrote, returned by [`McapLog::finish`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LogSummary {
    /// Every file written and finished, in order (`.mcap`); a file that could not be finished
    /// keeps its `.mcap.partial` name and is listed under it.
    pub files: Vec<PathBuf>,
    /// Messages written, the writer's own events included.
    pub written: u64,
    /// Records dropped because the queue was full.
    pub dropped: u64,
    /// Records rejected as not matching their topic.
    pub rejected: u64,
    /// Records not written because of an I/O error.
    pub lost: u64,
    /// File errors during the run (each logged when it happened).
    pub errors: u64,
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
}

impl LogSummary {
    /// No record was dropped, rejected or lost, and no file error happened.
    pub fn is_complete(&self) -> bool {
        self.dropped == 0 && self.rejected == 0 && self.lost == 0 && self.errors == 0
    }
}

/// What travels through the queue.
#[allow(clippy::large_enum_variant)] // as `LogRecord`
enum Msg {
    Record(LogRecord),
    Stop,
}

/// The sending side of the log; clone it into every task that logs.
#[derive(Clone)]
pub struct LogSender {
    tx: SyncSender<Msg>,
    dropped: Arc<AtomicU64>,
    /// Wait for room in the queue instead of dropping ([`LogSender::waiting`]).
    wait: bool,
}

impl LogSender {
    /// Queues `record`; never blocks (unless made [`LogSender::waiting`]): when the queue is
    /// full (or the writer has ended) the record is dropped and counted.
    pub fn send(&self, record: LogRecord) {
        if self.wait {
            if self.tx.send(Msg::Record(record)).is_err() {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
            return;
        }
        match self.tx.try_send(Msg::Record(record)) {
            Ok(()) => {}
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// This sender, made to wait for room in a full queue instead of dropping the record: for
    /// a daemon on a virtual clock (`fdid demo`), where waiting slows the simulation, not a
    /// turbine. Only a writer that has ended still drops (counted).
    #[must_use]
    pub fn waiting(mut self) -> Self {
        self.wait = true;
        self
    }

    /// Records dropped so far (by every clone).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// The running log: owns the writer thread.
pub struct McapLog {
    thread: Option<JoinHandle<Result<LogSummary, LogError>>>,
    control: SyncSender<Msg>,
    topics: Vec<TopicId>,
    names: Vec<String>,
    pause: Arc<Mutex<()>>,
    first_file: PathBuf,
}

impl McapLog {
    /// Validates the configuration and topics, opens the first file (so that an unusable folder
    /// is an error here) and starts the writer thread. `interface` is the CAN interface of the
    /// frames; `metadata` goes into every file as the `fdid` metadata record (configuration
    /// file, gains version, …).
    ///
    /// # Errors
    /// [`LogError::Config`] / [`LogError::Topic`] naming the problem; [`LogError::Io`] or
    /// [`LogError::Mcap`] when the first file cannot be created; [`LogError::Thread`].
    pub fn start(
        config: LogConfig,
        interface: &str,
        topics: &[TopicSpec],
        metadata: BTreeMap<String, String>,
    ) -> Result<(Self, LogSender), LogError> {
        validate(&config, topics)?;
        let (tx, rx) = mpsc::sync_channel(config.queue_capacity);
        let dropped = Arc::new(AtomicU64::new(0));
        let pause = Arc::new(Mutex::new(()));
        let state = writer::Writer::open(
            config,
            interface,
            topics,
            metadata,
            Arc::clone(&dropped),
            Arc::clone(&pause),
        )?;
        let first_file = state.current_path();
        let thread = std::thread::Builder::new()
            .name("fdid-mcap-log".to_string())
            .spawn(move || state.run(rx))
            .map_err(|e| LogError::Thread(e.to_string()))?;
        let ids = (0..topics.len())
            .filter_map(|i| u16::try_from(i).ok().map(TopicId))
            .collect();
        let log = Self {
            thread: Some(thread),
            control: tx.clone(),
            topics: ids,
            names: topics.iter().map(|t| t.topic.clone()).collect(),
            pause,
            first_file,
        };
        Ok((
            log,
            LogSender {
                tx,
                dropped,
                wait: false,
            },
        ))
    }

    /// The id of the `index`-th topic given to [`start`](Self::start).
    pub fn topic_id(&self, index: usize) -> Option<TopicId> {
        self.topics.get(index).copied()
    }

    /// The ids of all numeric topics, in the order of their specs.
    pub fn topic_ids(&self) -> &[TopicId] {
        &self.topics
    }

    /// The id of the numeric topic named `topic`.
    pub fn topic_by_name(&self, topic: &str) -> Option<TopicId> {
        let index = self.names.iter().position(|n| n == topic)?;
        self.topic_id(index)
    }

    /// The path (`.mcap.partial`) of the first file, open since [`start`](Self::start).
    pub fn first_file(&self) -> &std::path::Path {
        &self.first_file
    }

    /// Stops the writer thread (before its next record) until the guard is dropped: what a
    /// stalled disk does. For tests of the queue; records sent meanwhile queue up, then drop.
    pub fn pause_writer(&self) -> MutexGuard<'_, ()> {
        self.pause.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Writes what is queued, finishes the current file (checking the MCAP writer's `finish()`,
    /// syncing and renaming it to `.mcap`) and joins the thread. Records sent after this are
    /// dropped (counted by [`LogSender::dropped`] only).
    ///
    /// # Errors
    /// When the last file cannot be finished, or the thread panicked. Errors during the run
    /// were logged when they happened and are counted in the summary.
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        self.stop()
    }

    fn stop(&mut self) -> Result<LogSummary, LogError> {
        let Some(thread) = self.thread.take() else {
            return Err(LogError::Thread("already finished".to_string()));
        };
        // Blocking is fine here: the writer drains the queue. If the thread has ended, `send`
        // fails at once and `join` returns its result.
        self.control.send(Msg::Stop).ok();
        match thread.join() {
            Ok(result) => result,
            Err(_) => Err(LogError::Thread("panicked".to_string())),
        }
    }
}

impl Drop for McapLog {
    /// Finishes the log if [`finish`](McapLog::finish) was not called (errors are logged).
    fn drop(&mut self) {
        if self.thread.is_some() {
            if let Err(e) = self.stop() {
                tracing::error!("MCAP log not finished cleanly: {e}");
            }
        }
    }
}

fn validate(config: &LogConfig, topics: &[TopicSpec]) -> Result<(), LogError> {
    let bad = |key, problem: &str| {
        Err(LogError::Config {
            key,
            problem: problem.to_string(),
        })
    };
    if config.file_prefix.is_empty() || config.file_prefix.contains(['/', '\0']) {
        return bad("file_prefix", "must be non-empty and contain no `/`");
    }
    if config.max_file_bytes < 4096 {
        return bad("max_file_bytes", "must be at least 4096");
    }
    if config.max_file_age.is_zero() {
        return bad("max_file_age", "must be positive");
    }
    if config.flush_interval.is_zero() {
        return bad("flush_interval", "must be positive");
    }
    if config.queue_capacity == 0 {
        return bad("queue_capacity", "must be at least 1");
    }
    if topics.len() > usize::from(u16::MAX) - 3 {
        return Err(LogError::Topic {
            topic: String::new(),
            problem: "too many topics".to_string(),
        });
    }
    let mut names: Vec<&str> = vec![CAN_RX_TOPIC, CAN_TX_TOPIC, EVENTS_TOPIC];
    for spec in topics {
        let problem = |p: String| {
            Err(LogError::Topic {
                topic: spec.topic.clone(),
                problem: p,
            })
        };
        if spec.topic.is_empty() {
            return problem("the topic name is empty".to_string());
        }
        if names.contains(&spec.topic.as_str()) {
            return problem("is given twice or is one of the log's own topics".to_string());
        }
        names.push(&spec.topic);
        if !valid_schema_name(&spec.schema_name) {
            return problem(format!(
                "schema name `{}` is not of the form `package/msg/Type`",
                spec.schema_name
            ));
        }
        if spec.fields.len() > MAX_FIELDS {
            return problem(format!(
                "{} fields, at most {MAX_FIELDS}",
                spec.fields.len()
            ));
        }
        let mut seen: Vec<&str> = vec!["time_ns", "sample"];
        for (name, _, description) in &spec.fields {
            if seen.contains(&name.as_str()) {
                return problem(format!(
                    "field `{name}` is given twice, or `time_ns`/`sample`"
                ));
            }
            if logformat::field_name(name) != *name {
                return problem(format!(
                    "field `{name}` is not a ros2msg field name (lower case, digits, single \
                     underscores; `{}` would be)",
                    logformat::field_name(name)
                ));
            }
            seen.push(name);
            if !ends_in_unit(description) {
                return problem(format!(
                    "the description of field `{name}` must end in its unit in brackets \
                     (`… [rad/s]`, `[-]` for none): `{description}`"
                ));
            }
        }
    }
    Ok(())
}

/// `package/msg/Type`: two lower-case ros2msg names around `/msg/`, then a type name starting
/// with a capital letter and made of letters and digits.
fn valid_schema_name(name: &str) -> bool {
    let Some((package, ty)) = name.split_once("/msg/") else {
        return false;
    };
    logformat::field_name(package) == package
        && ty.starts_with(|c: char| c.is_ascii_uppercase())
        && ty.chars().all(|c| c.is_ascii_alphanumeric())
}

/// `"Rotor speed [rad/s]"`: ends in `[…]` with something inside.
fn ends_in_unit(description: &str) -> bool {
    let Some(rest) = description.strip_suffix(']') else {
        return false;
    };
    rest.rfind('[')
        .is_some_and(|open| open + 1 < rest.len() && !rest[open + 1..].contains(['[', ']']))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_at_the_end() {
        assert!(ends_in_unit("Rotor speed [rad/s]"));
        assert!(ends_in_unit("Flag [-]"));
        assert!(!ends_in_unit("Rotor speed"));
        assert!(!ends_in_unit("Rotor speed []"));
        assert!(!ends_in_unit("[rad/s] rotor speed"));
    }

    #[test]
    fn schema_names_have_the_ros2_form() {
        assert!(valid_schema_name("fdid/msg/Inputs"));
        assert!(valid_schema_name("fdid/msg/CanFrame2"));
        assert!(!valid_schema_name("fdid.Inputs"));
        assert!(!valid_schema_name("fdid/msg/inputs"));
        assert!(!valid_schema_name("Fdid/msg/Inputs"));
        assert!(!valid_schema_name("fdid/msg/In-puts"));
    }

    #[test]
    fn numbers_record_copies_values() {
        let r = NumbersRecord::new(TopicId(2), 5, 6, &[1.0, 2.0]);
        assert_eq!(r.len, 2);
        assert_eq!(r.values.get(..3), Some(&[1.0, 2.0, 0.0][..]));
        assert_eq!(r.topic.index(), 2);
    }
}
