//! Reading the turbine's input from a `synth` MCAP run: per sample the 13 measured sensors
//! (`/sensors/measured`) and the controller's references (`/controller/commands`), found by
//! field name in each channel's ros2msg schema (as the daemon's recording reader does). The
//! frames are then encoded by [`SampleFrames`], as `synth generate --candump` does.

use std::collections::HashMap;

use fdid_can::Frame;
use logformat::{CdrReader, FieldType, MessageDef, SchemaError, Slot};

use super::{ReplayError, ReplayFrame};
use crate::output::candump::{SampleFrames, SampleInput};
use crate::output::mcap::{TOPIC_CONTROLLER_COMMANDS, TOPIC_SENSORS_MEASURED};
use crate::sensors::{SENSOR_COUNT, SensorId};

/// The sample time assumed for a run of one sample [ns].
const DEFAULT_SAMPLE_PERIOD_NS: u64 = 10_000_000;

/// The input of one recorded sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RecordedInput {
    /// Sample index (the message sequence number), which gives the counter.
    pub index: u64,
    /// Log time [ns].
    pub time_ns: u64,
    /// Measured sensors, in [`SensorId::ALL`] order.
    pub measured: [f64; SENSOR_COUNT],
    /// Generator-torque reference [N·m].
    pub torque_ref_nm: f64,
    /// Pitch reference [deg].
    pub pitch_ref_deg: f64,
}

/// The samples of an MCAP run and their encoder, kept so that a looped replay can encode the
/// counters of later passes. Frame `i` of the recording is message `i % frames_per_sample` of
/// sample `i / frames_per_sample`.
#[derive(Debug)]
pub struct McapSamples {
    pub(crate) encoder: SampleFrames,
    pub(crate) samples: Vec<RecordedInput>,
    /// Spacing of the first two samples [ns] (10 ms for a run of one sample).
    pub(crate) sample_period_ns: u64,
}

impl McapSamples {
    /// Frames per sample.
    #[must_use]
    pub fn frames_per_sample(&self) -> usize {
        self.encoder.len()
    }

    /// Spacing of the samples [ns].
    #[must_use]
    pub fn sample_period_ns(&self) -> u64 {
        self.sample_period_ns
    }

    /// Values sent clamped to their signal's range.
    #[must_use]
    pub fn clamped(&self) -> u64 {
        self.encoder.clamped()
    }

    /// Encodes sample `sample` (position in the recording) with its index advanced by
    /// `index_offset` into `out`. Allocates nothing.
    pub(crate) fn encode(
        &mut self,
        sample: usize,
        index_offset: u64,
        out: &mut [Frame],
    ) -> Result<(), fdid_dbc::EncodeError> {
        let Some(s) = self.samples.get(sample) else {
            return Ok(());
        };
        let input = SampleInput {
            index: s.index.wrapping_add(index_offset),
            measured: &s.measured,
            generator_torque_ref_nm: s.torque_ref_nm,
            pitch_ref_deg: s.pitch_ref_deg,
        };
        self.encoder.encode(&input, out)
    }
}

/// Decoder of one analysed channel.
enum Decoder {
    Sensors(Box<[Slot; SENSOR_COUNT]>),
    Commands([Slot; 2]),
}

/// The samples and frames of an MCAP run (its bytes in `bytes`).
pub(crate) fn read(
    bytes: &[u8],
    path: &str,
    encoder: SampleFrames,
) -> Result<(Vec<ReplayFrame>, McapSamples), ReplayError> {
    let mcap_error = |error| ReplayError::Mcap {
        path: path.to_owned(),
        error,
    };
    let mut decoders: HashMap<u16, Option<Decoder>> = HashMap::new();
    let mut sensors: Vec<(u64, u32, [f64; SENSOR_COUNT])> = Vec::new();
    let mut commands: HashMap<u64, [f64; 2]> = HashMap::new();
    for message in mcap::MessageStream::new(bytes).map_err(mcap_error)? {
        let message = message.map_err(mcap_error)?;
        let channel = &message.channel;
        let decoder = match decoders.get(&channel.id) {
            Some(d) => d,
            None => {
                let d = decoder(channel).map_err(|error| ReplayError::Schema {
                    path: path.to_owned(),
                    topic: channel.topic.clone(),
                    error,
                })?;
                decoders.entry(channel.id).or_insert(d)
            }
        };
        let Some(decoder) = decoder else {
            continue;
        };
        let bad = |error| ReplayError::Message {
            path: path.to_owned(),
            topic: channel.topic.clone(),
            sequence: message.sequence,
            error,
        };
        let body = CdrReader::new(&message.data).map_err(bad)?.body();
        let read = |slot: &Slot, name: &str| {
            slot.f64(body, 0).ok_or_else(|| {
                bad(logformat::DecodeError::Truncated {
                    field: name.to_owned(),
                    len: body.len(),
                    needed: slot.offset + slot.len * 8,
                })
            })
        };
        match decoder {
            Decoder::Sensors(slots) => {
                let mut v = [0.0; SENSOR_COUNT];
                for ((x, slot), id) in v.iter_mut().zip(slots.iter()).zip(SensorId::ALL) {
                    *x = read(slot, id.name())?;
                }
                sensors.push((message.log_time, message.sequence, v));
            }
            Decoder::Commands([torque, pitch]) => {
                let c = [
                    read(torque, "generator_torque_ref_nm")?,
                    read(pitch, "pitch_ref_deg")?,
                ];
                commands.insert(message.log_time, c);
            }
        }
    }
    if sensors.is_empty() {
        return Err(ReplayError::Empty {
            path: path.to_owned(),
        });
    }
    sensors.sort_by_key(|s| s.0);
    let mut samples = Vec::with_capacity(sensors.len());
    for (time_ns, sequence, measured) in sensors {
        let Some(&[torque_ref_nm, pitch_ref_deg]) = commands.get(&time_ns) else {
            return Err(ReplayError::Incomplete {
                path: path.to_owned(),
                log_time_ns: time_ns,
            });
        };
        samples.push(RecordedInput {
            index: u64::from(sequence),
            time_ns,
            measured,
            torque_ref_nm,
            pitch_ref_deg,
        });
    }
    let sample_period_ns = match samples.as_slice() {
        [a, b, ..] if b.time_ns > a.time_ns => b.time_ns - a.time_ns,
        _ => DEFAULT_SAMPLE_PERIOD_NS,
    };
    let mut m = McapSamples {
        encoder,
        samples,
        sample_period_ns,
    };
    let k = m.frames_per_sample();
    let mut frames = vec![
        ReplayFrame {
            time_ns: 0,
            interface: 0,
            frame: Frame::default(),
        };
        m.samples.len() * k
    ];
    let mut buf = vec![Frame::default(); k];
    for (i, chunk) in frames.chunks_mut(k.max(1)).enumerate() {
        m.encode(i, 0, &mut buf)
            .map_err(|error| ReplayError::Encode {
                path: path.to_owned(),
                error,
            })?;
        let time_ns = m.samples.get(i).map_or(0, |s| s.time_ns);
        for (f, frame) in chunk.iter_mut().zip(&buf) {
            *f = ReplayFrame {
                time_ns,
                interface: 0,
                frame: *frame,
            };
        }
    }
    Ok((frames, m))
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

/// The decoder of a channel, `None` for a topic replay does not read.
fn decoder(channel: &mcap::Channel<'_>) -> Result<Option<Decoder>, SchemaError> {
    let topic = channel.topic.as_str();
    if topic != TOPIC_SENSORS_MEASURED && topic != TOPIC_CONTROLLER_COMMANDS {
        return Ok(None);
    }
    let def = message_def(channel)?;
    let layout = def.layout()?;
    let f64_slot = |name| layout.require(name, FieldType::Float64, Some(1));
    if topic == TOPIC_CONTROLLER_COMMANDS {
        return Ok(Some(Decoder::Commands([
            f64_slot("generator_torque_ref_nm")?,
            f64_slot("pitch_ref_deg")?,
        ])));
    }
    let mut slots = Vec::with_capacity(SENSOR_COUNT);
    for id in SensorId::ALL {
        slots.push(f64_slot(id.name())?);
    }
    let slots: [Slot; SENSOR_COUNT] = slots.try_into().map_err(|_| SchemaError {
        schema: def.name.clone(),
        line: 0,
        problem: "13 sensor slots".into(),
    })?;
    Ok(Some(Decoder::Sensors(Box::new(slots))))
}
