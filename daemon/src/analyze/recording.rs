//! Reading a `synth` recording (MCAP, CDR messages with ros2msg schemas; topics of
//! `synth/src/output/mcap.rs`): per 100 Hz sample the measured sensors, the controller's
//! commands and, when present, the true faults. Only what the engine needs and what the score
//! needs is kept.
//!
//! Fields are found by name in the schema each channel carries, so a recording whose messages
//! have more fields, or the fields in another order, reads the same. The chunks of an indexed
//! file are decoded on every core; a file without a summary is read front to back, and damage
//! is an error naming the file.

use std::collections::HashMap;
use std::path::Path;

use logformat::{CdrReader, DecodeError, FieldType, MessageDef, SchemaError, Slot};

/// Topic of the measured sensor values in a `synth` recording.
pub const TOPIC_SENSORS: &str = "/sensors/measured";
/// Topic of the controller's commands.
pub const TOPIC_COMMANDS: &str = "/controller/commands";
/// Topic of the true faults (absent in a recording from a real turbine).
pub const TOPIC_FAULTS: &str = "/faults/truth";
/// Topic of the declared faults (names, kinds, targets; one message).
pub const TOPIC_FAULTS_DECLARED: &str = "/faults/declared";

/// Why a recording cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP structure is broken.
    #[error("{path}: not a readable MCAP file: {source}")]
    Mcap {
        /// The file.
        path: String,
        /// The reader's error.
        source: mcap::McapError,
    },
    /// A channel's schema lacks a field the analysis needs, or is not CDR/ros2msg.
    #[error("{path}: channel {topic}: {source}")]
    Schema {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
        /// What is wrong.
        source: SchemaError,
    },
    /// A message does not decode by its schema.
    #[error("{path}: message {sequence} on {topic} (log time {log_time_ns} ns): {source}")]
    Message {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
        /// The message's sequence number.
        sequence: u32,
        /// Its log time.
        log_time_ns: u64,
        /// What is wrong.
        source: DecodeError,
    },
    /// A sample lacks the sensors or the commands.
    #[error("{path}: the sample at log time {log_time_ns} ns has no {missing} message")]
    Incomplete {
        /// The file.
        path: String,
        /// Its log time.
        log_time_ns: u64,
        /// The missing topic.
        missing: &'static str,
    },
    /// Nothing to analyse.
    #[error("{path}: no {TOPIC_SENSORS} messages: is this a synth recording?")]
    Empty {
        /// The file.
        path: String,
    },
}

/// Field names of [`Sensors`], in its field order: the benchmark's sensors as the diagnosis
/// bank reads them.
pub use estimation::diagnosis::SENSOR_NAMES;

/// The 13 benchmark sensors as recorded (names of `synth::sensors::SensorId`), units as there.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[allow(missing_docs)] // one field per benchmark sensor, named as in the recording
pub struct Sensors {
    pub wind_speed: f64,
    pub rotor_speed_m1: f64,
    pub rotor_speed_m2: f64,
    pub generator_speed_m1: f64,
    pub generator_speed_m2: f64,
    pub generator_torque: f64,
    pub generator_power: f64,
    pub pitch1_m1: f64,
    pub pitch1_m2: f64,
    pub pitch2_m1: f64,
    pub pitch2_m2: f64,
    pub pitch3_m1: f64,
    pub pitch3_m2: f64,
}

impl Sensors {
    /// The sensors from their values in the order of [`SENSOR_NAMES`].
    #[must_use]
    pub fn from_array(v: [f64; 13]) -> Self {
        let [
            wind_speed,
            rotor_speed_m1,
            rotor_speed_m2,
            generator_speed_m1,
            generator_speed_m2,
            generator_torque,
            generator_power,
            pitch1_m1,
            pitch1_m2,
            pitch2_m1,
            pitch2_m2,
            pitch3_m1,
            pitch3_m2,
        ] = v;
        Self {
            wind_speed,
            rotor_speed_m1,
            rotor_speed_m2,
            generator_speed_m1,
            generator_speed_m2,
            generator_torque,
            generator_power,
            pitch1_m1,
            pitch1_m2,
            pitch2_m1,
            pitch2_m2,
            pitch3_m1,
            pitch3_m2,
        }
    }

    /// The value of the sensor named `name` (as in the recording), if there is one.
    #[must_use]
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "wind_speed" => self.wind_speed,
            "rotor_speed_m1" => self.rotor_speed_m1,
            "rotor_speed_m2" => self.rotor_speed_m2,
            "generator_speed_m1" => self.generator_speed_m1,
            "generator_speed_m2" => self.generator_speed_m2,
            "generator_torque" => self.generator_torque,
            "generator_power" => self.generator_power,
            "pitch1_m1" => self.pitch1_m1,
            "pitch1_m2" => self.pitch1_m2,
            "pitch2_m1" => self.pitch2_m1,
            "pitch2_m2" => self.pitch2_m2,
            "pitch3_m1" => self.pitch3_m1,
            "pitch3_m2" => self.pitch3_m2,
            _ => return None,
        })
    }

    /// Mean of the six pitch sensors [deg]: the collective pitch `β` of (7-1-7).
    #[must_use]
    pub fn mean_pitch_deg(&self) -> f64 {
        (self.pitch1_m1
            + self.pitch1_m2
            + self.pitch2_m1
            + self.pitch2_m2
            + self.pitch3_m1
            + self.pitch3_m2)
            / 6.0
    }
}

/// The controller's commands as recorded.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Commands {
    /// Generator-torque reference `τ_g,r` from the controller [N·m].
    pub generator_torque_ref_nm: f64,
    /// Collective pitch reference `β_r` from the controller [deg].
    pub pitch_ref_deg: f64,
    /// Torque reference the converter received, after actuator faults [N·m].
    pub converter_input_nm: f64,
}

/// Reads one value of a recorded sample.
pub type ValueReader = fn(&RecordedSample) -> f64;

impl RecordedSample {
    /// The reader of the recording's value `name`: a sensor ([`Sensors::get`]'s names, as in
    /// `synth`'s recordings) or a command of the controller (`generator_torque_ref`,
    /// `pitch_ref`), resolved once so that a loop over the samples compares no strings.
    #[must_use]
    pub fn reader(name: &str) -> Option<ValueReader> {
        Some(match name {
            "wind_speed" => |s| s.sensors.wind_speed,
            "rotor_speed_m1" => |s| s.sensors.rotor_speed_m1,
            "rotor_speed_m2" => |s| s.sensors.rotor_speed_m2,
            "generator_speed_m1" => |s| s.sensors.generator_speed_m1,
            "generator_speed_m2" => |s| s.sensors.generator_speed_m2,
            "generator_torque" => |s| s.sensors.generator_torque,
            "generator_power" => |s| s.sensors.generator_power,
            "pitch1_m1" => |s| s.sensors.pitch1_m1,
            "pitch1_m2" => |s| s.sensors.pitch1_m2,
            "pitch2_m1" => |s| s.sensors.pitch2_m1,
            "pitch2_m2" => |s| s.sensors.pitch2_m2,
            "pitch3_m1" => |s| s.sensors.pitch3_m1,
            "pitch3_m2" => |s| s.sensors.pitch3_m2,
            "generator_torque_ref" => |s| s.commands.generator_torque_ref_nm,
            "pitch_ref" => |s| s.commands.pitch_ref_deg,
            _ => return None,
        })
    }
}

/// One declared fault of the recording (`synth.FaultsTruth`; the same list at every sample).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeclaredFault {
    /// Fault name from the scenario.
    pub name: String,
    /// Fault kind, as in scenario files (`actuator_loss`, `sensor_gain`, …).
    pub kind: String,
    /// Affected sensor or actuator (`generator_torque`, `rotor_speed_m1`, …).
    pub target: String,
}

/// One declared fault at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultValue {
    /// Inside the declared window.
    pub active: bool,
    /// The fault as an additive signal (faulty minus healthy reading, or faulty minus
    /// commanded input) [unit].
    pub magnitude: f64,
}

/// One sample of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedSample {
    /// MCAP log time [ns] (the sample's time base, reused for the outputs).
    pub log_time_ns: u64,
    /// The measured sensors.
    pub sensors: Sensors,
    /// The controller's commands.
    pub commands: Commands,
    /// The true faults at this sample, in the order of [`Recording::faults`] (empty without a
    /// truth topic).
    pub faults: Vec<FaultValue>,
}

/// A whole recording, in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The samples.
    pub samples: Vec<RecordedSample>,
    /// Whether the recording carries the true faults.
    pub has_truth: bool,
    /// The declared faults (from the first truth message).
    pub faults: Vec<DeclaredFault>,
    /// The sample time [s], from the first two samples (0.01 for `synth`).
    pub sample_time_s: f64,
}

/// How the messages of one channel are decoded (built from its schema).
enum Decoder {
    Sensors(Box<[Slot; 13]>),
    Commands([Slot; 3]),
    Faults {
        active: Option<Slot>,
        magnitude: Option<Slot>,
    },
    Declared(MessageDef),
}

/// The decoded messages of some chunks, per analysed topic, each with its log time, in file
/// order.
#[derive(Default)]
struct Parts {
    sensors: Vec<(u64, Sensors)>,
    commands: Vec<(u64, Commands)>,
    faults: Vec<(u64, Vec<FaultValue>)>,
    declared: Vec<DeclaredFault>,
}

impl Parts {
    fn push(&mut self, log_time_ns: u64, part: Part) {
        match part {
            Part::Sensors(x) => self.sensors.push((log_time_ns, x)),
            Part::Commands(x) => self.commands.push((log_time_ns, x)),
            Part::Faults(x) => self.faults.push((log_time_ns, x)),
            Part::Declared(x) => {
                if self.declared.is_empty() {
                    self.declared = x;
                }
            }
        }
    }

    fn append(&mut self, mut other: Self) {
        self.sensors.append(&mut other.sensors);
        self.commands.append(&mut other.commands);
        self.faults.append(&mut other.faults);
        if self.declared.is_empty() {
            self.declared = other.declared;
        }
    }
}

/// One decoded message.
enum Part {
    Sensors(Sensors),
    Commands(Commands),
    Faults(Vec<FaultValue>),
    Declared(Vec<DeclaredFault>),
}

/// The message definition of a channel, checking its encodings.
fn message_def(channel: &mcap::Channel<'_>) -> Result<MessageDef, SchemaError> {
    let schema = channel.schema.as_ref().map(|s| logformat::ChannelSchema {
        name: &s.name,
        encoding: &s.encoding,
        data: &s.data,
    });
    MessageDef::of_channel(&channel.message_encoding, schema)
}

impl Decoder {
    /// The decoder of a channel, `None` for a topic the analysis does not read.
    fn for_channel(channel: &mcap::Channel<'_>) -> Result<Option<Self>, SchemaError> {
        let topic = channel.topic.as_str();
        if ![
            TOPIC_SENSORS,
            TOPIC_COMMANDS,
            TOPIC_FAULTS,
            TOPIC_FAULTS_DECLARED,
        ]
        .contains(&topic)
        {
            return Ok(None);
        }
        let def = message_def(channel)?;
        if topic == TOPIC_FAULTS_DECLARED {
            return Ok(Some(Self::Declared(def)));
        }
        let layout = def.layout()?;
        let f64_slot = |name| layout.require(name, FieldType::Float64, Some(1));
        Ok(Some(match topic {
            TOPIC_SENSORS => {
                let mut slots = Vec::with_capacity(13);
                for name in SENSOR_NAMES {
                    slots.push(f64_slot(name)?);
                }
                let slots: [Slot; 13] = slots.try_into().map_err(|_| SchemaError {
                    schema: def.name.clone(),
                    line: 0,
                    problem: "13 sensor slots".into(),
                })?;
                Self::Sensors(Box::new(slots))
            }
            TOPIC_COMMANDS => Self::Commands([
                f64_slot("generator_torque_ref_nm")?,
                f64_slot("pitch_ref_deg")?,
                f64_slot("converter_input_nm")?,
            ]),
            _ => {
                let active = layout.slot("active");
                let magnitude = layout.slot("magnitude");
                match (active, magnitude) {
                    (None, None) => {}
                    (Some(_), Some(_)) => {
                        layout.require("active", FieldType::Bool, None)?;
                        let m = layout.require("magnitude", FieldType::Float64, None)?;
                        layout.require("active", FieldType::Bool, Some(m.len))?;
                    }
                    _ => {
                        return Err(SchemaError {
                            schema: def.name.clone(),
                            line: 0,
                            problem: "`active` and `magnitude` must come together".into(),
                        });
                    }
                }
                Self::Faults { active, magnitude }
            }
        }))
    }

    fn decode(&self, data: &[u8]) -> Result<Part, DecodeError> {
        let reader = CdrReader::new(data)?;
        let body = reader.body();
        let short = |field: &str, slot: &Slot| DecodeError::Truncated {
            field: field.to_owned(),
            len: body.len(),
            needed: slot.offset + slot.len * 8,
        };
        let read =
            |slot: &Slot, name: &str, i: usize| slot.f64(body, i).ok_or_else(|| short(name, slot));
        Ok(match self {
            Self::Sensors(slots) => {
                let mut v = [0.0; 13];
                for ((x, slot), name) in v.iter_mut().zip(slots.iter()).zip(SENSOR_NAMES) {
                    *x = read(slot, name, 0)?;
                }
                Part::Sensors(Sensors::from_array(v))
            }
            Self::Commands([torque, pitch, converter]) => Part::Commands(Commands {
                generator_torque_ref_nm: read(torque, "generator_torque_ref_nm", 0)?,
                pitch_ref_deg: read(pitch, "pitch_ref_deg", 0)?,
                converter_input_nm: read(converter, "converter_input_nm", 0)?,
            }),
            Self::Faults {
                active: Some(active),
                magnitude: Some(magnitude),
            } => {
                let mut faults = Vec::with_capacity(magnitude.len);
                for i in 0..magnitude.len {
                    faults.push(FaultValue {
                        active: active
                            .bool(body, i)
                            .ok_or_else(|| short("active", active))?,
                        magnitude: read(magnitude, "magnitude", i)?,
                    });
                }
                Part::Faults(faults)
            }
            Self::Faults { .. } => Part::Faults(Vec::new()),
            Self::Declared(def) => {
                let mut reader = reader;
                let mut columns: HashMap<&str, Vec<String>> = HashMap::new();
                for f in &def.fields {
                    for _ in 0..f.array_len.unwrap_or(1) {
                        match f.ty {
                            FieldType::Float64 => {
                                reader.f64(&f.name)?;
                            }
                            FieldType::Bool | FieldType::Uint8 => {
                                reader.u8(&f.name)?;
                            }
                            FieldType::Uint32 => {
                                reader.u32(&f.name)?;
                            }
                            FieldType::Int64 => {
                                reader.i64(&f.name)?;
                            }
                            FieldType::Uint64 => {
                                reader.u64(&f.name)?;
                            }
                            FieldType::String => {
                                let text = reader.string(&f.name)?.to_owned();
                                columns.entry(f.name.as_str()).or_default().push(text);
                            }
                        }
                    }
                }
                let mut column = |name| columns.remove(name).unwrap_or_default();
                let (names, kinds, targets) = (column("name"), column("kind"), column("target"));
                Part::Declared(
                    names
                        .into_iter()
                        .enumerate()
                        .map(|(i, name)| DeclaredFault {
                            name,
                            kind: kinds.get(i).cloned().unwrap_or_default(),
                            target: targets.get(i).cloned().unwrap_or_default(),
                        })
                        .collect(),
                )
            }
        })
    }
}

/// Decodes messages into [`Parts`], with one decoder per channel built on first sight.
#[derive(Default)]
struct MessageDecoder {
    /// Per channel ID: not seen yet (`None`), not analysed (`Some(None)`), or its decoder.
    decoders: Vec<Option<Option<Decoder>>>,
    parts: Parts,
}

impl MessageDecoder {
    /// Decodes one message of `channel` (kept if its topic is analysed).
    fn message(
        &mut self,
        channel: &mcap::Channel<'_>,
        header: &mcap::records::MessageHeader,
        data: &[u8],
        name: &str,
    ) -> Result<(), RecordingError> {
        let id = usize::from(channel.id);
        if self.decoders.len() <= id {
            self.decoders.resize_with(id + 1, || None);
        }
        let Some(slot) = self.decoders.get_mut(id) else {
            return Ok(());
        };
        if slot.is_none() {
            let d = Decoder::for_channel(channel).map_err(|source| RecordingError::Schema {
                path: name.to_owned(),
                topic: channel.topic.clone(),
                source,
            })?;
            *slot = Some(d);
        }
        let Some(Some(decoder)) = slot.as_ref() else {
            return Ok(());
        };
        let part = decoder
            .decode(data)
            .map_err(|source| RecordingError::Message {
                path: name.to_owned(),
                topic: channel.topic.clone(),
                sequence: header.sequence,
                log_time_ns: header.log_time,
                source,
            })?;
        self.parts.push(header.log_time, part);
        Ok(())
    }
}

/// Where the bytes of a recording are: in memory, or in a file read chunk by chunk (so the
/// workers read and decode in parallel, and the file is never held whole).
#[derive(Clone, Copy)]
enum Source<'a> {
    Memory(&'a [u8]),
    File(&'a std::fs::File),
}

impl Source<'_> {
    /// The bytes `[start, start + len)`, read into `buf` for a file.
    fn range<'b>(
        &'b self,
        start: u64,
        len: u64,
        buf: &'b mut Vec<u8>,
    ) -> std::io::Result<&'b [u8]> {
        let bad = || {
            std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "chunk index past the end of the file",
            )
        };
        match self {
            Self::Memory(bytes) => {
                let start = usize::try_from(start).map_err(|_| bad())?;
                let end = start.saturating_add(usize::try_from(len).map_err(|_| bad())?);
                bytes.get(start..end).ok_or_else(bad)
            }
            Self::File(file) => {
                use std::os::unix::fs::FileExt as _;
                buf.resize(usize::try_from(len).map_err(|_| bad())?, 0);
                file.read_exact_at(buf, start)?;
                Ok(buf)
            }
        }
    }
}

/// The summary section of a file, read with the library's seeking summary reader.
fn file_summary(mut file: &std::fs::File) -> std::io::Result<Option<mcap::Summary>> {
    use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    use std::io::{Read as _, Seek as _};
    let size = file.metadata()?.len();
    let mut reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(size));
    while let Some(event) = reader.next_event() {
        match event {
            Ok(SummaryReadEvent::ReadRequest(n)) => {
                let read = file.read(reader.insert(n))?;
                reader.notify_read(read);
            }
            Ok(SummaryReadEvent::SeekRequest(to)) => {
                let pos = file.seek(to)?;
                reader.notify_seeked(pos);
            }
            // No readable summary: the caller reads the file front to back.
            Err(_) => return Ok(None),
        }
    }
    Ok(reader.finish())
}

/// Decodes one chunk (located by its index entry).
fn decode_chunk(
    source: Source<'_>,
    summary: &mcap::Summary,
    index: &mcap::records::ChunkIndex,
    buf: &mut Vec<u8>,
    name: &str,
    decoder: &mut MessageDecoder,
) -> Result<(), RecordingError> {
    let mcap_error = |source| RecordingError::Mcap {
        path: name.to_owned(),
        source,
    };
    let record = source
        .range(index.chunk_start_offset, index.chunk_length, buf)
        .map_err(|source| RecordingError::Io {
            path: name.to_owned(),
            source,
        })?;
    // A record is its opcode (1 byte), its length (8 bytes) and its body.
    let body = record
        .get(9..)
        .ok_or(mcap::McapError::BadIndex)
        .map_err(mcap_error)?;
    let (header, data) = match mcap::parse_record(mcap::records::op::CHUNK, body) {
        Ok(mcap::records::Record::Chunk { header, data }) => (header, data),
        Ok(_) => return Err(mcap_error(mcap::McapError::BadIndex)),
        Err(e) => return Err(mcap_error(e)),
    };
    for record in mcap::read::ChunkReader::new(header, &data).map_err(mcap_error)? {
        if let mcap::records::Record::Message { header, data } = record.map_err(mcap_error)? {
            // The channel is borrowed, not cloned: the workers would otherwise contend on
            // its reference count for every message.
            let Some(channel) = summary.channels.get(&header.channel_id) else {
                return Err(mcap_error(mcap::McapError::UnknownChannel(
                    header.sequence,
                    header.channel_id,
                )));
            };
            decoder.message(channel, &header, &data, name)?;
        }
    }
    Ok(())
}

/// All messages of the analysed topics, in file order: the chunks of an indexed file decoded
/// in parallel (each worker a contiguous run of chunks), otherwise a front-to-back stream.
fn read_parts(
    source: Source<'_>,
    summary: Option<mcap::Summary>,
    name: &str,
) -> Result<Parts, RecordingError> {
    let mcap_error = |source| RecordingError::Mcap {
        path: name.to_owned(),
        source,
    };
    let Some(summary) = summary.filter(|s| !s.chunk_indexes.is_empty()) else {
        let owned;
        let bytes = match source {
            Source::Memory(bytes) => bytes,
            Source::File(mut file) => {
                use std::io::{Read as _, Seek as _};
                let io = |source| RecordingError::Io {
                    path: name.to_owned(),
                    source,
                };
                let mut all = Vec::new();
                file.seek(std::io::SeekFrom::Start(0)).map_err(io)?;
                file.read_to_end(&mut all).map_err(io)?;
                owned = all;
                &owned
            }
        };
        let mut decoder = MessageDecoder::default();
        for message in mcap::MessageStream::new(bytes).map_err(mcap_error)? {
            let message = message.map_err(mcap_error)?;
            let header = mcap::records::MessageHeader {
                channel_id: message.channel.id,
                sequence: message.sequence,
                log_time: message.log_time,
                publish_time: message.publish_time,
            };
            decoder.message(&message.channel, &header, &message.data, name)?;
        }
        return Ok(decoder.parts);
    };
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    let workers = std::thread::available_parallelism()
        .map_or(1, std::num::NonZero::get)
        .clamp(1, 8);
    let per_worker = chunks.len().div_ceil(workers).max(1);
    let summary = &summary;
    let results: Vec<Result<Parts, RecordingError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = chunks
            .chunks(per_worker)
            .map(|group| {
                scope.spawn(move || {
                    let mut decoder = MessageDecoder::default();
                    let mut buf = Vec::new();
                    for index in group {
                        decode_chunk(source, summary, index, &mut buf, name, &mut decoder)?;
                    }
                    Ok(decoder.parts)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join().unwrap_or_else(|_| {
                    Err(RecordingError::Mcap {
                        path: name.to_owned(),
                        source: mcap::McapError::BadIndex,
                    })
                })
            })
            .collect()
    });
    // Messages outside chunks (none in a synth file) are not in the chunk indexes.
    let mut parts = Parts::default();
    for r in results {
        parts.append(r?);
    }
    Ok(parts)
}

impl Recording {
    /// Reads a `synth` recording.
    ///
    /// # Errors
    /// [`RecordingError`] naming the file and, for a bad message, its topic, sequence and log
    /// time.
    pub fn load(path: &Path) -> Result<Self, RecordingError> {
        let name = path.display().to_string();
        let io = |source| RecordingError::Io {
            path: name.clone(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let summary = file_summary(&file).map_err(io)?;
        Self::from_parts(read_parts(Source::File(&file), summary, &name)?, &name)
    }

    /// Reads a recording held in memory; `name` is used in messages.
    ///
    /// # Errors
    /// As [`Recording::load`].
    pub fn from_bytes(bytes: &[u8], name: &str) -> Result<Self, RecordingError> {
        let summary = mcap::Summary::read(bytes).ok().flatten();
        Self::from_parts(read_parts(Source::Memory(bytes), summary, name)?, name)
    }

    /// The samples from the decoded messages.
    fn from_parts(mut parts: Parts, name: &str) -> Result<Self, RecordingError> {
        // Stable sorts (a no-op on a synth file, whose messages are in time order).
        for sorted in [
            parts.sensors.is_sorted_by_key(|p| p.0),
            parts.commands.is_sorted_by_key(|p| p.0),
            parts.faults.is_sorted_by_key(|p| p.0),
        ] {
            if !sorted {
                parts.sensors.sort_by_key(|p| p.0);
                parts.commands.sort_by_key(|p| p.0);
                parts.faults.sort_by_key(|p| p.0);
                break;
            }
        }
        let has_truth = !parts.faults.is_empty();
        let mut declared = parts.declared;
        // Join the three topics on log time: every sample needs sensors and commands.
        let incomplete = |log_time_ns, missing| RecordingError::Incomplete {
            path: name.to_owned(),
            log_time_ns,
            missing,
        };
        let mut samples = Vec::with_capacity(parts.sensors.len());
        let mut commands = parts.commands.into_iter().peekable();
        let mut faults = parts.faults.into_iter().peekable();
        for (log_time_ns, sensors) in parts.sensors {
            let command = match commands.next() {
                Some((t, c)) if t == log_time_ns => c,
                Some((t, _)) => {
                    return Err(incomplete(
                        log_time_ns.min(t),
                        if t < log_time_ns {
                            TOPIC_SENSORS
                        } else {
                            TOPIC_COMMANDS
                        },
                    ));
                }
                None => return Err(incomplete(log_time_ns, TOPIC_COMMANDS)),
            };
            let mut fault_values = Vec::new();
            while let Some((t, _)) = faults.peek() {
                if *t > log_time_ns {
                    break;
                }
                if let Some((t, f)) = faults.next()
                    && t == log_time_ns
                {
                    fault_values = f;
                }
            }
            samples.push(RecordedSample {
                log_time_ns,
                sensors,
                commands: command,
                faults: fault_values,
            });
        }
        if let Some((t, _)) = commands.next() {
            return Err(incomplete(t, TOPIC_SENSORS));
        }
        // A truth topic without declarations (another producer): name the faults by position.
        let n_faults = samples.first().map_or(0, |s| s.faults.len());
        if declared.len() != n_faults {
            declared = (0..n_faults)
                .map(|i| DeclaredFault {
                    name: declared
                        .get(i)
                        .map_or_else(|| format!("fault {i}"), |d| d.name.clone()),
                    kind: declared.get(i).map(|d| d.kind.clone()).unwrap_or_default(),
                    target: declared
                        .get(i)
                        .map(|d| d.target.clone())
                        .unwrap_or_default(),
                })
                .collect();
        }
        let sample_time_s = match samples.as_slice() {
            [] => {
                return Err(RecordingError::Empty {
                    path: name.to_owned(),
                });
            }
            [_] => 0.01,
            [a, b, ..] => (b.log_time_ns - a.log_time_ns) as f64 * 1e-9,
        };
        Ok(Self {
            samples,
            has_truth,
            faults: declared,
            sample_time_s,
        })
    }
}
