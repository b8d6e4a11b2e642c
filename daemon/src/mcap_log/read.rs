//! Reading a daemon log back: one file or the rotated files of a folder, finished (`.mcap`) or
//! cut off by a crash (`.mcap.partial`, read up to its last complete chunk), decoded through
//! the schemas the files carry (so by field *name*, whatever the version that wrote them).
//!
//! The numeric topics come back as tables ([`Topic`]: one row of `f64` per message, a column
//! per field), the frames of `/can/rx` and `/can/tx` as [`FrameRecord`]s with their `time_ns`,
//! the events as [`Event`]s. Each file is read once, sequentially: its records walked here, each
//! chunk decompressed in one call, one schema parse per channel and fixed byte offsets per
//! field. The `fdid demo` benchmark's log (4400 s, 12.8 million messages, 280 MB) reads in
//! 3.3–4.6 s here (1.3–1.7 s of it reading and decompressing), against 6.6–7.2 s through the
//! `mcap` crate's message stream, which copies every message (`examples/read_log.rs`).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use logformat::{CdrReader, ChannelSchema, FieldType, Layout, MessageDef, Slot};

use super::cdr::{CAN_FRAME_SCHEMA, EVENT_SCHEMA, FRAME_DATA_LEN, NOT_AN_INTEGER};
use super::{CAN_RX_TOPIC, CAN_TX_TOPIC, EVENTS_TOPIC, FrameRecord, Severity};

/// Why a log cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// A file or folder cannot be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// A finished file is not valid MCAP.
    #[error("{}: {source}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: mcap::McapError,
    },
    /// A channel's schema is not one this reader can decode.
    #[error("{}: topic `{topic}`: {source}", path.display())]
    Schema {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The problem.
        #[source]
        source: logformat::SchemaError,
    },
    /// A message does not match its channel's schema.
    #[error("{}: topic `{topic}`, message {index}: {problem}", path.display())]
    Message {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's position in the file (0-based).
        index: u64,
        /// What is wrong.
        problem: String,
    },
    /// A folder holds no log file, or a topic's fields differ from one file to the next.
    #[error("{}: {problem}", path.display())]
    Log {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
}

/// The messages of one numeric topic: a row per message, a column per field.
#[derive(Debug, Clone, PartialEq)]
pub struct Topic {
    /// Topic name, e.g. `/inputs`.
    pub topic: String,
    /// Schema name, e.g. `fdid/msg/Inputs`.
    pub schema_name: String,
    /// The fields but `sample`: name and ros2msg type.
    pub fields: Vec<(String, FieldType)>,
    /// Log time of each message: the daemon's monotonic time since it started [ns].
    pub log_times: Vec<u64>,
    /// Sample (tick) number of each message; for a topic without `sample` (the estimates file
    /// of `fdid analyze`, whose messages carry `time_s`, one per sample from the first) the
    /// message's position in the topic.
    pub samples: Vec<u64>,
    /// One column per field, one value per message: a `float64` as written, a `bool` 0 or 1,
    /// an integer as `f64` (NaN where the writer marked it not an integer).
    columns: Vec<Vec<f64>>,
}

impl Topic {
    fn new(topic: &str, schema_name: &str, fields: Vec<(String, FieldType)>) -> Self {
        Self {
            topic: topic.to_owned(),
            schema_name: schema_name.to_owned(),
            columns: vec![Vec::new(); fields.len()],
            fields,
            log_times: Vec::new(),
            samples: Vec::new(),
        }
    }

    /// Number of messages.
    #[must_use]
    pub fn len(&self) -> usize {
        self.log_times.len()
    }

    /// No message.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.log_times.is_empty()
    }

    /// The position of field `name` among [`Topic::fields`].
    #[must_use]
    pub fn field_index(&self, name: &str) -> Option<usize> {
        self.fields.iter().position(|(n, _)| n == name)
    }

    /// The values of message `index`, in the order of [`Topic::fields`].
    #[must_use]
    pub fn row(&self, index: usize) -> Option<Vec<f64>> {
        self.columns.iter().map(|c| c.get(index).copied()).collect()
    }

    /// Field `name` of message `index`.
    #[must_use]
    pub fn value(&self, index: usize, name: &str) -> Option<f64> {
        self.columns
            .get(self.field_index(name)?)?
            .get(index)
            .copied()
    }

    /// Field `name` of every message, in order.
    #[must_use]
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.columns.get(self.field_index(name)?).map(Vec::as_slice)
    }

    /// The columns, in the order of [`Topic::fields`] (the topic taken apart without a copy).
    #[must_use]
    pub fn into_columns(self) -> Vec<Vec<f64>> {
        self.columns
    }

    /// Every message, in order.
    pub fn messages(&self) -> impl Iterator<Item = Message<'_>> {
        (0..self.len()).map(move |index| Message {
            topic: self,
            index,
            log_time: self.log_times.get(index).copied().unwrap_or_default(),
            sample: self.samples.get(index).copied().unwrap_or_default(),
        })
    }
}

/// One message of a numeric topic: its times and its fields by name.
#[derive(Debug, Clone, Copy)]
pub struct Message<'a> {
    topic: &'a Topic,
    index: usize,
    /// Log time [ns].
    pub log_time: u64,
    /// Sample number.
    pub sample: u64,
}

impl<'a> Message<'a> {
    /// The topic name.
    #[must_use]
    pub fn topic(&self) -> &'a str {
        &self.topic.topic
    }

    /// Field `name`.
    #[must_use]
    pub fn get(&self, name: &str) -> Option<f64> {
        self.topic.value(self.index, name)
    }

    /// `(name, value)` of every field, in schema order.
    pub fn fields(&self) -> impl Iterator<Item = (&'a str, f64)> {
        let index = self.index;
        self.topic
            .fields
            .iter()
            .zip(&self.topic.columns)
            .map(move |((n, _), c)| (n.as_str(), c.get(index).copied().unwrap_or(f64::NAN)))
    }
}

/// One message of `/events`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Event {
    /// Monotonic time since the daemon started: the message's log time [ns].
    pub time_ns: u64,
    /// Severity (`None` for a level this version does not know).
    pub severity: Option<Severity>,
    /// Kind of event (`alarm`, `diagnosis`, `state`, `log.dropped`, …).
    pub name: String,
    /// Human-readable text.
    pub message: String,
}

/// A daemon log read back.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Log {
    /// The files read, in order.
    pub files: Vec<PathBuf>,
    /// Files that ended before their summary (a crash, or still being written): read up to
    /// their last complete chunk.
    pub unfinished: usize,
    /// The numeric topics, in the order their channels first appear.
    pub topics: Vec<Topic>,
    /// The frames received (`/can/rx`), in file order ([`FrameRecord::rx`] true).
    pub rx: Vec<FrameRecord>,
    /// The frames sent (`/can/tx`), in file order.
    pub tx: Vec<FrameRecord>,
    /// The events.
    pub events: Vec<Event>,
    /// The metadata records by name (`fdid.log`, `fdid`, an estimates file's `analysis`), each
    /// as the first file that has it gives it.
    pub metadata: std::collections::BTreeMap<String, std::collections::BTreeMap<String, String>>,
}

impl Log {
    /// The numeric topic named `topic`.
    #[must_use]
    pub fn topic(&self, topic: &str) -> Option<&Topic> {
        self.topics.iter().find(|t| t.topic == topic)
    }

    /// Messages per topic, frames and events included.
    #[must_use]
    pub fn counts(&self) -> std::collections::BTreeMap<String, u64> {
        let mut counts: std::collections::BTreeMap<String, u64> = self
            .topics
            .iter()
            .map(|t| (t.topic.clone(), t.len() as u64))
            .collect();
        for (topic, n) in [
            (CAN_RX_TOPIC, self.rx.len()),
            (CAN_TX_TOPIC, self.tx.len()),
            (EVENTS_TOPIC, self.events.len()),
        ] {
            if n > 0 {
                counts.insert(topic.to_owned(), n as u64);
            }
        }
        counts
    }
}

/// The log files at `path`: the file itself, or the `.mcap` and `.mcap.partial` files of the
/// folder sorted by name (their sequence numbers).
///
/// # Errors
/// [`ReadError::Io`]; [`ReadError::Log`] for a folder without log files.
pub fn log_files(path: &Path) -> Result<Vec<PathBuf>, ReadError> {
    let io = |source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    };
    if !path.is_dir() {
        std::fs::metadata(path).map_err(io)?;
        return Ok(vec![path.to_path_buf()]);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(io)?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            let name = p.to_string_lossy();
            name.ends_with(".mcap") || name.ends_with(".mcap.partial")
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(ReadError::Log {
            path: path.to_path_buf(),
            problem: "no .mcap or .mcap.partial file".to_owned(),
        });
    }
    Ok(files)
}

/// How much of a file [`names_frames`] reads: the records before the first chunk (header,
/// metadata, schemas, channels) are a few KiB.
const HEAD_BYTES: u64 = 1024 * 1024;

/// Whether the MCAP file at `path` is a daemon log: it names a `/can/rx` channel of CAN frames
/// in its records up to the end of its first chunk, where the writer puts its schemas and
/// channels as it creates the file (a `synth` recording names none). Reads at most the file's
/// first MiB; `false` when it cannot be read.
#[must_use]
pub fn names_frames(path: &Path) -> bool {
    use std::io::Read as _;
    let mut head = Vec::new();
    let read = std::fs::File::open(path).and_then(|f| f.take(HEAD_BYTES).read_to_end(&mut head));
    let Some(body) = read.ok().and_then(|_| head.strip_prefix(MAGIC)) else {
        return false;
    };
    let mut frame_schemas = Vec::new();
    let mut names = |op: u8, record: &[u8]| match mcap::read::parse_record(op, record) {
        Ok(mcap::records::Record::Schema { header, .. }) if header.name == CAN_FRAME_SCHEMA => {
            frame_schemas.push(header.id);
            false
        }
        Ok(mcap::records::Record::Channel(c)) => {
            c.topic == CAN_RX_TOPIC && frame_schemas.contains(&c.schema_id)
        }
        _ => false,
    };
    let mut chunk = Vec::new();
    for (op, record) in (Records {
        rest: body,
        cut: false,
    }) {
        match op {
            OP_SCHEMA | OP_CHANNEL if names(op, record) => return true,
            OP_CHUNK => {
                let Ok(inner) = chunk_records(record, &mut chunk) else {
                    return false;
                };
                return (Records {
                    rest: inner,
                    cut: false,
                })
                .any(|(op, record)| matches!(op, OP_SCHEMA | OP_CHANNEL) && names(op, record));
            }
            OP_DATA_END => return false,
            _ => {}
        }
    }
    false
}

/// Reads the whole log at `path` (a file, or a folder of rotated files).
///
/// # Errors
/// See [`ReadError`]; a file cut off (no summary) is not an error.
pub fn read(path: &Path) -> Result<Log, ReadError> {
    read_topics(path, |_| true)
}

/// Reads the topics of the log at `path` that `wanted` accepts (by name, `/can/rx` and
/// `/events` included); the other messages are skipped without being decoded.
///
/// # Errors
/// As [`read`].
pub fn read_topics(path: &Path, wanted: impl Fn(&str) -> bool + Sync) -> Result<Log, ReadError> {
    let files = log_files(path)?;
    // The files of a rotated log are read on as many threads as there are cores, then joined
    // in their order (a 256 MiB file takes about two seconds here).
    let threads = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let mut log = Log::default();
    for batch in files.chunks(threads.max(1)) {
        let parts: Vec<Result<Log, ReadError>> = std::thread::scope(|scope| {
            let handles: Vec<_> = batch
                .iter()
                .map(|file| scope.spawn(|| read_one(file, &wanted)))
                .collect();
            handles
                .into_iter()
                .map(|h| match h.join() {
                    Ok(part) => part,
                    Err(panic) => std::panic::resume_unwind(panic),
                })
                .collect()
        });
        for (file, part) in batch.iter().zip(parts) {
            append(&mut log, part?, file)?;
        }
    }
    Ok(log)
}

/// One file of a log, read alone.
fn read_one(file: &Path, wanted: &(impl Fn(&str) -> bool + Sync)) -> Result<Log, ReadError> {
    let bytes = std::fs::read(file).map_err(|source| ReadError::Io {
        path: file.to_path_buf(),
        source,
    })?;
    let mut log = Log::default();
    read_file(file, &bytes, wanted, &mut log)?;
    log.files.push(file.to_path_buf());
    Ok(log)
}

/// Appends the log of the next file, `part`, to `log`.
fn append(log: &mut Log, part: Log, file: &Path) -> Result<(), ReadError> {
    for topic in part.topics {
        match log.topics.iter_mut().find(|t| t.topic == topic.topic) {
            Some(t) if t.fields != topic.fields => {
                return Err(ReadError::Log {
                    path: file.to_path_buf(),
                    problem: format!(
                        "topic `{}`: the fields differ from those of an earlier file",
                        topic.topic
                    ),
                });
            }
            Some(t) => {
                t.log_times.extend(topic.log_times);
                t.samples.extend(topic.samples);
                for (column, more) in t.columns.iter_mut().zip(topic.columns) {
                    column.extend(more);
                }
            }
            None => log.topics.push(topic),
        }
    }
    log.files.extend(part.files);
    log.unfinished += part.unfinished;
    log.rx.extend(part.rx);
    log.tx.extend(part.tx);
    log.events.extend(part.events);
    for (name, metadata) in part.metadata {
        log.metadata.entry(name).or_insert(metadata);
    }
    Ok(())
}

/// The frames of `/can/rx` and `/can/tx` of the log at `path`, in file order.
///
/// # Errors
/// As [`read`].
pub fn read_frames(path: &Path) -> Result<(Vec<FrameRecord>, Vec<FrameRecord>), ReadError> {
    let log = read_topics(path, |t| t == CAN_RX_TOPIC || t == CAN_TX_TOPIC)?;
    Ok((log.rx, log.tx))
}

/// How one channel is decoded.
enum Decoder {
    Skip,
    Numbers {
        topic: usize,
        /// `None`: the schema has no `sample` (the estimates file of `fdid analyze`).
        sample: Option<Slot>,
        slots: Vec<Slot>,
    },
    Frames {
        rx: bool,
        slots: FrameSlots,
    },
    Events(MessageDef),
}

struct FrameSlots {
    id: Slot,
    extended: Slot,
    rtr: Slot,
    error: Slot,
    fd: Slot,
    brs: Slot,
    esi: Slot,
    len: Slot,
    data: Slot,
}

impl FrameSlots {
    fn new(layout: &Layout) -> Result<Self, logformat::SchemaError> {
        let bool_slot = |name| layout.require(name, FieldType::Bool, Some(1));
        Ok(Self {
            id: layout.require("id", FieldType::Uint32, Some(1))?,
            extended: bool_slot("is_extended")?,
            rtr: bool_slot("is_rtr")?,
            error: bool_slot("is_error")?,
            fd: bool_slot("is_fd")?,
            brs: bool_slot("brs")?,
            esi: bool_slot("esi")?,
            len: layout.require("len", FieldType::Uint8, Some(1))?,
            data: layout.require("data", FieldType::Uint8, Some(FRAME_DATA_LEN))?,
        })
    }

    fn decode(&self, body: &[u8], time_ns: u64, rx: bool) -> Option<FrameRecord> {
        let mut data = [0_u8; FRAME_DATA_LEN];
        let bytes = body.get(self.data.offset..self.data.offset + FRAME_DATA_LEN)?;
        data.copy_from_slice(bytes);
        Some(FrameRecord {
            time_ns,
            rx,
            frame: fdid_can::Frame {
                id: self.id.u32(body, 0)?,
                extended: self.extended.bool(body, 0)?,
                rtr: self.rtr.bool(body, 0)?,
                error: self.error.bool(body, 0)?,
                fd: self.fd.bool(body, 0)?,
                brs: self.brs.bool(body, 0)?,
                esi: self.esi.bool(body, 0)?,
                len: self.len.u8(body, 0)?,
                data,
            },
        })
    }
}

/// A scalar numeric field as `f64` (see [`Topic`]).
fn number(slot: &Slot, body: &[u8]) -> Option<f64> {
    Some(match slot.ty {
        FieldType::Float64 => slot.f64(body, 0)?,
        FieldType::Bool => f64::from(u8::from(slot.bool(body, 0)?)),
        FieldType::Uint8 => f64::from(slot.u8(body, 0)?),
        FieldType::Uint32 => f64::from(slot.u32(body, 0)?),
        FieldType::Uint64 => slot.u64(body, 0)? as f64,
        FieldType::Int64 => match slot.i64(body, 0)? {
            NOT_AN_INTEGER => f64::NAN,
            i => i as f64,
        },
        FieldType::String => return None,
    })
}

fn decoder(
    topic: &str,
    message_encoding: &str,
    schema: Option<ChannelSchema<'_>>,
    wanted: &impl Fn(&str) -> bool,
    log: &mut Log,
) -> Result<Decoder, logformat::SchemaError> {
    if !wanted(topic) {
        return Ok(Decoder::Skip);
    }
    let def = MessageDef::of_channel(message_encoding, schema)?;
    if def.name == EVENT_SCHEMA {
        return Ok(Decoder::Events(def));
    }
    let layout = def.layout()?;
    if def.name == CAN_FRAME_SCHEMA {
        return Ok(Decoder::Frames {
            rx: topic == CAN_RX_TOPIC,
            slots: FrameSlots::new(&layout)?,
        });
    }
    let sample = match layout.slot("sample") {
        Some(_) => Some(layout.require("sample", FieldType::Uint64, Some(1))?),
        None => None,
    };
    let mut fields = Vec::new();
    let mut slots = Vec::new();
    for f in def.fields.iter().filter(|f| f.name != "sample") {
        let slot = layout.require(&f.name, f.ty, Some(1))?;
        if f.ty == FieldType::String {
            return Err(logformat::SchemaError {
                schema: def.name.clone(),
                line: 0,
                problem: format!("field `{}` of a numeric topic is a string", f.name),
            });
        }
        fields.push((f.name.clone(), f.ty));
        slots.push(slot);
    }
    let index = match log.topics.iter().position(|t| t.topic == topic) {
        Some(i) => {
            if log.topics.get(i).is_some_and(|t| t.fields != fields) {
                return Err(logformat::SchemaError {
                    schema: def.name.clone(),
                    line: 0,
                    problem: "the fields differ from those of an earlier file".to_owned(),
                });
            }
            i
        }
        None => {
            log.topics.push(Topic::new(topic, &def.name, fields));
            log.topics.len() - 1
        }
    };
    Ok(Decoder::Numbers {
        topic: index,
        sample,
        slots,
    })
}

/// MCAP's magic, at both ends of a file.
const MAGIC: &[u8] = b"\x89MCAP0\r\n";
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;
const OP_METADATA: u8 = 0x0C;
const OP_DATA_END: u8 = 0x0F;
/// Bytes of a message record's header (channel id, sequence, log time, publish time).
const MESSAGE_HEADER: usize = 2 + 4 + 8 + 8;

/// Little-endian integers at the start of a byte slice.
fn le_u16(b: &[u8]) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(..2)?.try_into().ok()?))
}
fn le_u32(b: &[u8]) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(..4)?.try_into().ok()?))
}
fn le_u64(b: &[u8]) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(..8)?.try_into().ok()?))
}

/// The records `(opcode, body)` of `bytes`, until its end or the first record that does not
/// fit (a file cut off).
struct Records<'a> {
    rest: &'a [u8],
    /// A record did not fit.
    cut: bool,
}

impl<'a> Iterator for Records<'a> {
    type Item = (u8, &'a [u8]);

    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() {
            return None;
        }
        let record = (|| {
            let op = *self.rest.first()?;
            let len = usize::try_from(le_u64(self.rest.get(1..)?)?).ok()?;
            let body = self.rest.get(9..9_usize.checked_add(len)?)?;
            Some((op, body, 9 + len))
        })();
        let Some((op, body, size)) = record else {
            self.cut = true;
            self.rest = &[];
            return None;
        };
        self.rest = self.rest.get(size..).unwrap_or_default();
        Some((op, body))
    }
}

/// The records of a chunk record's body, decompressed into `buf`; an error when the chunk is
/// not complete (the open chunk of an unfinished file) or not readable.
fn chunk_records<'b>(body: &[u8], buf: &'b mut Vec<u8>) -> Result<&'b [u8], String> {
    let short = || "chunk record too short".to_owned();
    let uncompressed = le_u64(body.get(16..).ok_or_else(short)?).ok_or_else(short)?;
    let name_len = le_u32(body.get(28..).ok_or_else(short)?).ok_or_else(short)? as usize;
    let compression = body.get(32..32 + name_len).ok_or_else(short)?;
    let rest = body.get(32 + name_len..).ok_or_else(short)?;
    let len = usize::try_from(le_u64(rest).ok_or_else(short)?).map_err(|e| e.to_string())?;
    let data = rest.get(8..8 + len).ok_or_else(short)?;
    let size = usize::try_from(uncompressed).map_err(|e| e.to_string())?;
    match compression {
        b"" => {
            buf.clear();
            buf.extend_from_slice(data);
        }
        b"zstd" => {
            buf.clear();
            buf.reserve(size);
            let n = zstd::bulk::Decompressor::new()
                .and_then(|mut d| d.decompress_to_buffer(data, buf))
                .map_err(|e| format!("zstd: {e}"))?;
            if n != size {
                return Err(format!("chunk of {n} bytes, its header says {size}"));
            }
        }
        other => {
            return Err(format!(
                "chunk compression `{}` (this reader knows zstd and none)",
                String::from_utf8_lossy(other)
            ));
        }
    }
    Ok(buf)
}

/// What one file's channels are, as its records define them.
#[derive(Default)]
struct FileState {
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    /// By channel id: topic and decoder.
    channels: Vec<Option<(String, Decoder)>>,
    messages: u64,
}

fn read_file(
    path: &Path,
    bytes: &[u8],
    wanted: &(impl Fn(&str) -> bool + Sync),
    log: &mut Log,
) -> Result<(), ReadError> {
    let finished = matches!(mcap::Summary::read(bytes), Ok(Some(_)));
    if !finished {
        log.unfinished += 1;
    }
    let corrupt = |problem: String| ReadError::Log {
        path: path.to_path_buf(),
        problem,
    };
    let Some(body) = bytes.strip_prefix(MAGIC) else {
        // A file cut off before its header is complete holds nothing yet.
        if !finished
            && MAGIC.starts_with(
                bytes
                    .get(..MAGIC.len().min(bytes.len()))
                    .unwrap_or_default(),
            )
        {
            return Ok(());
        }
        return Err(corrupt("not an MCAP file (no magic)".to_owned()));
    };
    let mut state = FileState::default();
    let mut chunk = Vec::new();
    let mut records = Records {
        rest: body,
        cut: false,
    };
    for (op, record) in records.by_ref() {
        match op {
            OP_CHUNK => match chunk_records(record, &mut chunk) {
                Ok(inner) => {
                    let mut inner_records = Records {
                        rest: inner,
                        cut: false,
                    };
                    for (op, record) in inner_records.by_ref() {
                        state.record(path, op, record, wanted, log)?;
                    }
                    if inner_records.cut {
                        return Err(corrupt("a record overruns its chunk".to_owned()));
                    }
                }
                // The open chunk of an unfinished file: its length is still a placeholder.
                Err(_) if !finished => return Ok(()),
                Err(e) => return Err(corrupt(e)),
            },
            OP_DATA_END => return Ok(()),
            OP_METADATA => {
                let parsed =
                    mcap::read::parse_record(op, record).map_err(|source| ReadError::Mcap {
                        path: path.to_path_buf(),
                        source,
                    })?;
                if let mcap::records::Record::Metadata(m) = parsed {
                    log.metadata.entry(m.name).or_insert(m.metadata);
                }
            }
            _ => state.record(path, op, record, wanted, log)?,
        }
    }
    if records.cut && finished {
        return Err(corrupt("a record overruns the file".to_owned()));
    }
    Ok(())
}

impl FileState {
    /// Handles one record outside or inside a chunk.
    fn record(
        &mut self,
        path: &Path,
        op: u8,
        body: &[u8],
        wanted: &impl Fn(&str) -> bool,
        log: &mut Log,
    ) -> Result<(), ReadError> {
        match op {
            OP_SCHEMA | OP_CHANNEL => {
                let parsed =
                    mcap::read::parse_record(op, body).map_err(|source| ReadError::Mcap {
                        path: path.to_path_buf(),
                        source,
                    })?;
                match parsed {
                    mcap::records::Record::Schema { header, data } => {
                        self.schemas
                            .insert(header.id, (header.name, header.encoding, data.into_owned()));
                    }
                    mcap::records::Record::Channel(c) => {
                        let slot = usize::from(c.id);
                        if self.channels.get(slot).is_some_and(Option::is_some) {
                            return Ok(());
                        }
                        let schema =
                            self.schemas
                                .get(&c.schema_id)
                                .map(|(name, encoding, data)| ChannelSchema {
                                    name,
                                    encoding,
                                    data,
                                });
                        let d = decoder(&c.topic, &c.message_encoding, schema, wanted, log)
                            .map_err(|source| ReadError::Schema {
                                path: path.to_path_buf(),
                                topic: c.topic.clone(),
                                source,
                            })?;
                        if self.channels.len() <= slot {
                            self.channels.resize_with(slot + 1, || None);
                        }
                        if let Some(entry) = self.channels.get_mut(slot) {
                            *entry = Some((c.topic, d));
                        }
                    }
                    _ => {}
                }
                Ok(())
            }
            OP_MESSAGE => {
                let index = self.messages;
                self.messages += 1;
                let (Some(channel), Some(log_time), Some(data)) = (
                    le_u16(body),
                    body.get(6..).and_then(le_u64),
                    body.get(MESSAGE_HEADER..),
                ) else {
                    return Err(ReadError::Log {
                        path: path.to_path_buf(),
                        problem: format!("message {index}: record too short"),
                    });
                };
                let Some(Some((topic, decoder))) = self.channels.get(usize::from(channel)) else {
                    return Err(ReadError::Log {
                        path: path.to_path_buf(),
                        problem: format!("message {index}: unknown channel {channel}"),
                    });
                };
                decode(decoder, data, log_time, log).map_err(|problem| ReadError::Message {
                    path: path.to_path_buf(),
                    topic: topic.clone(),
                    index,
                    problem,
                })
            }
            _ => Ok(()),
        }
    }
}

/// Decodes one message's payload into `log`.
fn decode(decoder: &Decoder, data: &[u8], log_time: u64, log: &mut Log) -> Result<(), String> {
    let short = || "payload shorter than its schema".to_owned();
    match decoder {
        Decoder::Skip => {}
        Decoder::Numbers {
            topic,
            sample,
            slots,
        } => {
            let body = CdrReader::new(data).map_err(|e| e.to_string())?.body();
            let Some(t) = log.topics.get_mut(*topic) else {
                return Ok(());
            };
            let k = match sample {
                Some(slot) => slot.u64(body, 0).ok_or_else(short)?,
                None => t.samples.len() as u64,
            };
            let start = t.len();
            for (column, slot) in t.columns.iter_mut().zip(slots) {
                match number(slot, body) {
                    Some(v) => column.push(v),
                    None => {
                        // A message too short leaves no value in any column.
                        for c in &mut t.columns {
                            c.truncate(start);
                        }
                        return Err(short());
                    }
                }
            }
            t.log_times.push(log_time);
            t.samples.push(k);
        }
        Decoder::Frames { rx, slots } => {
            let body = CdrReader::new(data).map_err(|e| e.to_string())?.body();
            let frame = slots.decode(body, log_time, *rx).ok_or_else(short)?;
            if *rx {
                log.rx.push(frame);
            } else {
                log.tx.push(frame);
            }
        }
        Decoder::Events(def) => {
            let mut r = CdrReader::new(data).map_err(|e| e.to_string())?;
            let mut event = Event {
                time_ns: log_time,
                severity: None,
                name: String::new(),
                message: String::new(),
            };
            for f in &def.fields {
                let e = |e: logformat::DecodeError| e.to_string();
                match (f.name.as_str(), f.ty) {
                    ("level", FieldType::Uint8) => {
                        event.severity = Severity::of_level(r.u8(&f.name).map_err(e)?);
                    }
                    ("name", FieldType::String) => {
                        r.string(&f.name).map_err(e)?.clone_into(&mut event.name);
                    }
                    ("message", FieldType::String) => {
                        r.string(&f.name).map_err(e)?.clone_into(&mut event.message);
                    }
                    _ => return Err(format!("unexpected event field `{}`", f.name)),
                }
            }
            log.events.push(event);
        }
    }
    Ok(())
}
