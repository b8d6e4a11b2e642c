//! The writer thread: receives records, writes them to the current file, closes chunks on time
//! and size, rotates files, reports drops. Never panics on a record: what cannot be written is
//! counted.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};

use logformat::{CdrWriter, MESSAGE_ENCODING, MessageDef, SCHEMA_ENCODING};

use super::cdr::{self, NumbersLayout};
use super::{
    CAN_RX_TOPIC, CAN_TX_TOPIC, DROP_REPORT_INTERVAL, EVENTS_TOPIC, LogConfig, LogError, LogRecord,
    LogSummary, Msg, Severity, TopicSpec,
};

/// Largest uncompressed chunk.
const MAX_CHUNK_BYTES: u64 = 1024 * 1024;
/// Bytes of a message record besides its data (opcode, length, header).
const MESSAGE_OVERHEAD: u64 = 1 + 8 + 2 + 4 + 8 + 8 + 4;
/// After a failed file open, how long until the next try (records meanwhile are lost).
const REOPEN_DELAY: Duration = Duration::from_secs(1);
/// zstd level: 6 makes the log 8 % smaller than 1 at 135 MB/s of messages here (the log is
/// 0.4 MB/s at 100 Hz: 0.3 % of a core); 9 is no smaller and twice as slow, 12 is 3 % smaller
/// for three times the time, 19 7 % for a fifth of a core.
const COMPRESSION_LEVEL: u32 = 6;

type McapWriter = mcap::Writer<BufWriter<File>>;

/// A topic as the writer knows it.
struct Channel {
    topic: String,
    schema_name: String,
    schema: Vec<u8>,
    sequence: u32,
    count: u64,
}

/// The open file.
struct OpenFile {
    writer: McapWriter,
    partial: PathBuf,
    path: PathBuf,
    opened: Instant,
    last_flush: Instant,
    chunk_bytes: u64,
    /// Channel id per [`Channel`] (same order).
    channel_ids: Vec<u16>,
}

/// The writer's state, moved into its thread.
pub(super) struct Writer {
    config: LogConfig,
    interface: String,
    metadata: BTreeMap<String, String>,
    layouts: Vec<NumbersLayout>,
    channels: Vec<Channel>,
    file: Option<OpenFile>,
    next_seq: u64,
    previous_file: Option<PathBuf>,
    summary: LogSummary,
    buf: CdrWriter,
    chunk_target: u64,
    dropped: Arc<AtomicU64>,
    reported_dropped: u64,
    last_drop_report: Instant,
    last_time_ns: u64,
    next_open_try: Instant,
    pause: Arc<Mutex<()>>,
    /// The wall clock when the log started [ns since the Unix epoch]: the origin of the log
    /// times, in every file's `fdid.log` metadata.
    clock_origin_unix_ns: u128,
}

impl Writer {
    /// Prepares the schemas and opens the first file.
    pub(super) fn open(
        config: LogConfig,
        interface: &str,
        topics: &[TopicSpec],
        metadata: BTreeMap<String, String>,
        dropped: Arc<AtomicU64>,
        pause: Arc<Mutex<()>>,
    ) -> Result<Self, LogError> {
        std::fs::create_dir_all(&config.dir).map_err(|source| LogError::Io {
            path: config.dir.clone(),
            source,
        })?;
        let (last_seq, incomplete) = scan(&config.dir, &config.file_prefix)?;
        let channel = |topic: &str, def: &MessageDef| Channel {
            topic: topic.to_string(),
            schema_name: def.name.clone(),
            schema: def.schema_text().into_bytes(),
            sequence: 0,
            count: 0,
        };
        let mut channels: Vec<Channel> = topics
            .iter()
            .map(|spec| channel(&spec.topic, &cdr::numbers_def(spec)))
            .collect();
        let (frame, event) = (cdr::frame_def(), cdr::event_def());
        channels.push(channel(CAN_RX_TOPIC, &frame));
        channels.push(channel(CAN_TX_TOPIC, &frame));
        channels.push(channel(EVENTS_TOPIC, &event));
        let now = Instant::now();
        let chunk_target = (config.max_file_bytes / 8).clamp(4096, MAX_CHUNK_BYTES);
        let mut writer = Self {
            interface: interface.to_string(),
            metadata,
            layouts: topics.iter().map(NumbersLayout::new).collect(),
            channels,
            file: None,
            next_seq: last_seq + 1,
            previous_file: None,
            summary: LogSummary::default(),
            buf: CdrWriter::with_capacity(1024),
            chunk_target,
            dropped,
            reported_dropped: 0,
            last_drop_report: now,
            last_time_ns: 0,
            next_open_try: now,
            clock_origin_unix_ns: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .unwrap_or_default()
                .as_nanos(),
            pause,
            config,
        };
        writer.file = Some(writer.create_file()?);
        if !incomplete.is_empty() {
            let names: Vec<String> = incomplete.iter().map(|p| p.display().to_string()).collect();
            let message = format!(
                "{} log file(s) of an earlier run were not finished (crash?); readable up to \
                 their last chunk, `mcap recover` restores their index: {}",
                names.len(),
                names.join(", ")
            );
            tracing::warn!("{message}");
            writer.write_event(Severity::Warning, "log.unfinished_files", &message);
        }
        Ok(writer)
    }

    /// The current file's path (`.mcap.partial`).
    pub(super) fn current_path(&self) -> PathBuf {
        self.file
            .as_ref()
            .map(|f| f.partial.clone())
            .unwrap_or_default()
    }

    /// The thread's body: until `Stop` (or every sender is gone), then the last file is finished.
    pub(super) fn run(mut self, rx: Receiver<Msg>) -> Result<LogSummary, LogError> {
        loop {
            let timeout = self
                .next_deadline()
                .saturating_duration_since(Instant::now());
            match rx.recv_timeout(timeout) {
                Ok(Msg::Record(record)) => {
                    let pause = Arc::clone(&self.pause);
                    let _running = pause.lock().unwrap_or_else(|e| e.into_inner());
                    self.write(record);
                }
                Ok(Msg::Stop) | Err(RecvTimeoutError::Disconnected) => break,
                Err(RecvTimeoutError::Timeout) => {}
            }
            self.housekeeping();
        }
        self.report_drops();
        self.summary.dropped = self.dropped.load(Ordering::Relaxed);
        if let Some(file) = self.file.take() {
            let path = self.finish_file(file)?;
            self.summary.files.push(path);
        }
        let mut summary = std::mem::take(&mut self.summary);
        summary.messages = self
            .channels
            .iter()
            .map(|c| (c.topic.clone(), c.count))
            .collect();
        Ok(summary)
    }

    /// When the loop must wake without a record: flush, rotation by age, drop report.
    fn next_deadline(&self) -> Instant {
        let drops = self.last_drop_report + DROP_REPORT_INTERVAL;
        match &self.file {
            Some(f) => {
                let age = f.opened + self.config.max_file_age;
                let flush = if f.chunk_bytes > 0 {
                    f.last_flush + self.config.flush_interval
                } else {
                    age
                };
                drops.min(age).min(flush)
            }
            None => drops.min(self.next_open_try),
        }
    }

    fn housekeeping(&mut self) {
        let now = Instant::now();
        if now >= self.last_drop_report + DROP_REPORT_INTERVAL {
            self.report_drops();
        }
        let Some(file) = &self.file else {
            if now >= self.next_open_try {
                self.try_reopen();
            }
            return;
        };
        if now >= file.opened + self.config.max_file_age {
            self.rotate();
        } else if file.chunk_bytes > 0 && now >= file.last_flush + self.config.flush_interval {
            self.close_chunk();
        }
    }

    fn report_drops(&mut self) {
        self.last_drop_report = Instant::now();
        let total = self.dropped.load(Ordering::Relaxed);
        if total <= self.reported_dropped {
            return;
        }
        let new = total - self.reported_dropped;
        self.reported_dropped = total;
        let message =
            format!("{new} log records dropped (queue full) since the last report, {total} in all");
        tracing::warn!("{message}");
        self.write_event(Severity::Warning, "log.dropped", &message);
    }

    fn write_event(&mut self, severity: Severity, name: &'static str, message: &str) {
        self.write(LogRecord::Event {
            time_ns: self.last_time_ns,
            severity,
            name,
            message: message.to_string(),
        });
    }

    /// Encodes and writes one record; every failure is counted.
    fn write(&mut self, record: LogRecord) {
        let numeric = self.layouts.len();
        let (index, time_ns) = match &record {
            LogRecord::Numbers(r) => {
                let index = r.topic.index();
                let encoded = self
                    .layouts
                    .get(index)
                    .is_some_and(|layout| layout.encode(r, &mut self.buf));
                if !encoded {
                    self.reject(index, r.len);
                    return;
                }
                (index, r.time_ns)
            }
            LogRecord::Frame(f) => {
                cdr::encode_frame(f, &mut self.buf);
                (if f.rx { numeric } else { numeric + 1 }, f.time_ns)
            }
            LogRecord::Event {
                time_ns,
                severity,
                name,
                message,
            } => {
                cdr::encode_event(*severity, name, message, &mut self.buf);
                (numeric + 2, *time_ns)
            }
        };
        self.last_time_ns = self.last_time_ns.max(time_ns);
        if self.file.is_none() {
            self.try_reopen();
        }
        let (Some(file), Some(channel)) = (&mut self.file, self.channels.get_mut(index)) else {
            self.summary.lost += 1;
            return;
        };
        let Some(&channel_id) = file.channel_ids.get(index) else {
            self.summary.lost += 1;
            return;
        };
        let header = MessageHeader {
            channel_id,
            sequence: channel.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        let data = self.buf.bytes();
        match file.writer.write_to_known_channel(&header, data) {
            Ok(()) => {
                channel.sequence = channel.sequence.wrapping_add(1);
                channel.count += 1;
                self.summary.written += 1;
                file.chunk_bytes += data.len() as u64 + MESSAGE_OVERHEAD;
                if file.chunk_bytes >= self.chunk_target {
                    self.close_chunk();
                }
            }
            Err(source) => {
                self.summary.lost += 1;
                let path = file.partial.clone();
                self.fail_file(LogError::Mcap { path, source });
            }
        }
    }

    fn reject(&mut self, index: usize, len: usize) {
        self.summary.rejected += 1;
        // The first rejection is worth a warning (a bug in the caller); the count says the rest.
        if self.summary.rejected == 1 {
            let expected = self.layouts.get(index).map(NumbersLayout::len);
            tracing::warn!(
                "MCAP log: record for topic #{index} with {len} values rejected (topic has \
                 {expected:?} fields); further rejections are only counted"
            );
        }
    }

    /// Closes the current chunk (the data becomes readable) and rotates when the file is large.
    fn close_chunk(&mut self) {
        let Some(file) = &mut self.file else {
            return;
        };
        if let Err(source) = file.writer.flush() {
            let path = file.partial.clone();
            self.fail_file(LogError::Mcap { path, source });
            return;
        }
        file.chunk_bytes = 0;
        file.last_flush = Instant::now();
        let size = std::fs::metadata(&file.partial).map_or(0, |m| m.len());
        if size >= self.config.max_file_bytes {
            self.rotate();
        }
    }

    /// Finishes the current file and opens the next.
    fn rotate(&mut self) {
        if let Some(file) = self.file.take() {
            match self.finish_file(file) {
                Ok(path) => {
                    tracing::debug!("MCAP log rotated: {}", path.display());
                    self.previous_file = Some(path.clone());
                    self.summary.files.push(path);
                }
                Err(e) => {
                    self.summary.errors += 1;
                    tracing::error!("{e}");
                }
            }
        }
        self.try_reopen();
    }

    fn try_reopen(&mut self) {
        let now = Instant::now();
        if now < self.next_open_try {
            return;
        }
        match self.create_file() {
            Ok(file) => self.file = Some(file),
            Err(e) => {
                self.summary.errors += 1;
                self.next_open_try = now + REOPEN_DELAY;
                tracing::error!("{e}; records are lost until a new file can be opened");
            }
        }
    }

    /// After a write error: the file is given up (kept as `.partial`), a new one opened.
    fn fail_file(&mut self, error: LogError) {
        self.summary.errors += 1;
        tracing::error!("{error}; starting a new file");
        if let Some(file) = self.file.take() {
            self.summary.files.push(file.partial.clone());
            // `into_inner` writes nothing more: the file stays readable up to its last chunk.
            drop(file.writer.into_inner());
        }
        self.next_open_try = Instant::now();
        self.try_reopen();
    }

    /// Finishes `file`: summary section, `finish()` checked, buffer flushed, synced, renamed.
    /// On an error the file keeps its `.partial` name.
    fn finish_file(&mut self, mut file: OpenFile) -> Result<PathBuf, LogError> {
        let partial = file.partial.clone();
        let io = |source| LogError::Io {
            path: partial.clone(),
            source,
        };
        file.writer.finish().map_err(|source| LogError::Mcap {
            path: partial.clone(),
            source,
        })?;
        let stream = file.writer.into_inner();
        let handle = stream.into_inner().map_err(|e| io(e.into_error()))?;
        handle.sync_all().map_err(io)?;
        std::fs::rename(&file.partial, &file.path).map_err(io)?;
        if let Ok(dir) = File::open(&self.config.dir) {
            dir.sync_all().ok();
        }
        Ok(file.path)
    }

    /// Creates the next file: header, metadata, schemas, channels, flushed at once so that even
    /// a file cut off before its first chunk names its topics.
    fn create_file(&mut self) -> Result<OpenFile, LogError> {
        let seq = self.next_seq;
        self.next_seq += 1;
        let wall = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        let stamp = utc_stamp(wall.as_secs());
        let name = format!("{}-{seq:06}-{stamp}.mcap", self.config.file_prefix);
        let path = self.config.dir.join(&name);
        let partial = self.config.dir.join(format!("{name}.partial"));
        let mcap_err = |source| LogError::Mcap {
            path: partial.clone(),
            source,
        };
        let handle = File::create_new(&partial).map_err(|source| LogError::Io {
            path: partial.clone(),
            source,
        })?;
        let mut writer = WriteOptions::new()
            .profile("")
            .library(format!("fdid {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(Compression::Zstd))
            .compression_level(COMPRESSION_LEVEL)
            .compression_threads(0)
            .chunk_size(None)
            .emit_message_indexes(false)
            .create(BufWriter::with_capacity(256 * 1024, handle))
            .map_err(mcap_err)?;
        let mut log_facts: BTreeMap<String, String> = [
            ("interface", self.interface.clone()),
            ("file_sequence", seq.to_string()),
            ("started_utc", stamp),
            ("started_unix_ns", wall.as_nanos().to_string()),
            (
                "clock_origin_unix_ns",
                self.clock_origin_unix_ns.to_string(),
            ),
            (
                "log_time",
                "monotonic nanoseconds since the daemon started".to_string(),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        if let Some(previous) = self.previous_file.as_ref().and_then(|p| p.file_name()) {
            log_facts.insert(
                "previous_file".to_string(),
                previous.to_string_lossy().into_owned(),
            );
        }
        for (name, metadata) in [("fdid.log", log_facts), ("fdid", self.metadata.clone())] {
            writer
                .write_metadata(&Metadata {
                    name: name.to_string(),
                    metadata,
                })
                .map_err(mcap_err)?;
        }
        let mut channel_ids = Vec::with_capacity(self.channels.len());
        let mut schema_ids: BTreeMap<&str, u16> = BTreeMap::new();
        for channel in &self.channels {
            let schema_id = match schema_ids.get(channel.schema_name.as_str()) {
                Some(&id) => id,
                None => {
                    let id = writer
                        .add_schema(&channel.schema_name, SCHEMA_ENCODING, &channel.schema)
                        .map_err(mcap_err)?;
                    schema_ids.insert(&channel.schema_name, id);
                    id
                }
            };
            let id = writer
                .add_channel(
                    schema_id,
                    &channel.topic,
                    MESSAGE_ENCODING,
                    &BTreeMap::new(),
                )
                .map_err(mcap_err)?;
            channel_ids.push(id);
        }
        writer.flush().map_err(mcap_err)?;
        tracing::info!("MCAP log file {}", partial.display());
        let now = Instant::now();
        Ok(OpenFile {
            writer,
            partial,
            path,
            opened: now,
            last_flush: now,
            chunk_bytes: 0,
            channel_ids,
        })
    }
}

/// The highest sequence number of `<prefix>-<seq>-….mcap[.partial]` in `dir`, and the
/// `.partial` files (not finished).
fn scan(dir: &Path, prefix: &str) -> Result<(u64, Vec<PathBuf>), LogError> {
    let entries = std::fs::read_dir(dir).map_err(|source| LogError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut last = 0;
    let mut incomplete = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(name) = name.to_str() else {
            continue;
        };
        let Some(rest) = name.strip_prefix(prefix).and_then(|r| r.strip_prefix('-')) else {
            continue;
        };
        let Some((seq, tail)) = rest.split_once('-') else {
            continue;
        };
        let Ok(seq) = seq.parse::<u64>() else {
            continue;
        };
        if tail.ends_with(".mcap.partial") {
            incomplete.push(entry.path());
        } else if !tail.ends_with(".mcap") {
            continue;
        }
        last = last.max(seq);
    }
    incomplete.sort();
    Ok((last, incomplete))
}

/// `YYYYMMDDTHHMMSSZ` of `secs` since the Unix epoch (proleptic Gregorian, UTC).
pub(super) fn utc_stamp(secs: u64) -> String {
    let days = secs / 86_400;
    let rem = secs % 86_400;
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Howard Hinnant's `civil_from_days` for days since 1970-01-01 (non-negative).
fn civil_from_days(days: u64) -> (u64, u64, u64) {
    let z = days + 719_468;
    let era = z / 146_097;
    let doe = z % 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + u64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps() {
        assert_eq!(utc_stamp(0), "19700101T000000Z");
        assert_eq!(utc_stamp(951_782_400), "20000229T000000Z");
        assert_eq!(utc_stamp(1_798_761_599), "20261231T235959Z");
        assert_eq!(utc_stamp(4_107_542_400), "21000301T000000Z");
    }

    #[test]
    fn scan_finds_sequence_and_partials() {
        let dir = tempfile::tempdir().unwrap();
        for name in [
            "fdid-000003-20260101T000000Z.mcap",
            "fdid-000007-20260101T000000Z.mcap.partial",
            "fdid-000099-x.txt",
            "other-000100-20260101T000000Z.mcap",
        ] {
            std::fs::write(dir.path().join(name), b"").unwrap();
        }
        let (last, partial) = scan(dir.path(), "fdid").unwrap();
        assert_eq!(last, 7);
        assert_eq!(partial.len(), 1);
    }
}
