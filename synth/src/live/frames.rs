//! The frames of the live turbine, through the DBC: the per-sample input frames it sends
//! ([`InputEncoder`]) and the daemon's replies it reads ([`ReplyDecoder`]).
//!
//! Both are planned once from the DBC and allocate nothing per sample. The input frames are
//! those of [`SampleFrames`] (the encoder of the candump writer and of `synth replay`): every
//! message the `Turbine` or `Controller` node transmits, signals taken by name, counter =
//! sample index mod 16, values outside a signal's range clamped and counted.

use fdid_can::Frame;
use fdid_dbc::Dbc;

use super::LiveError;
use crate::output::{SampleFrames, SampleInput};
use crate::sensors::{SENSOR_COUNT, SensorId};

/// Encodes the input frames of one sample into a buffer kept from start.
#[derive(Debug)]
pub struct InputEncoder {
    encoder: SampleFrames,
    frames: Vec<Frame>,
}

impl InputEncoder {
    /// Plans the input messages of `dbc`.
    ///
    /// # Errors
    /// [`LiveError::Dbc`] for a signal no sample provides (a sensor name,
    /// `generator_torque_ref` or `pitch_ref` expected), or a DBC without input messages.
    pub fn new(dbc: &Dbc) -> Result<Self, LiveError> {
        let encoder =
            SampleFrames::new(dbc.clone(), "the DBC").map_err(|e| LiveError::Dbc(e.to_string()))?;
        if encoder.is_empty() {
            return Err(LiveError::Dbc(
                "no message transmitted by node Turbine or Controller".to_owned(),
            ));
        }
        Ok(Self {
            frames: vec![Frame::default(); encoder.len()],
            encoder,
        })
    }

    /// Number of frames per sample.
    #[must_use]
    pub fn frames_per_sample(&self) -> usize {
        self.frames.len()
    }

    /// Values sent clamped to their signal's range so far.
    #[must_use]
    pub fn clamped(&self) -> u64 {
        self.encoder.clamped()
    }

    /// The frames of sample `index`: `measured` indexed by [`SensorId`], the controller's torque reference [N·m] and
    /// pitch reference [deg]; counter `index mod 16`.
    ///
    /// # Errors
    /// [`LiveError::Dbc`] when the codec cannot encode a message (not for a DBC that
    /// [`InputEncoder::new`] accepted: values are clamped into range first).
    pub fn encode(
        &mut self,
        index: u64,
        measured: &[f64; SENSOR_COUNT],
        torque_ref_nm: f64,
        pitch_ref_deg: f64,
    ) -> Result<&[Frame], LiveError> {
        let input = SampleInput {
            index,
            measured,
            generator_torque_ref_nm: torque_ref_nm,
            pitch_ref_deg,
        };
        self.encoder
            .encode(&input, &mut self.frames)
            .map_err(|e| LiveError::Dbc(e.to_string()))?;
        Ok(&self.frames)
    }
}

/// What a daemon frame carried, for [`ReplyDecoder::absorb`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReplyPart {
    /// The compensated commands: torque [N·m] and collective pitch [deg].
    Commands {
        /// Generator-torque setpoint [N·m].
        torque_nm: f64,
        /// Collective pitch setpoint [deg].
        pitch_deg: f64,
    },
    /// A message with corrected sensor values (now in
    /// [`ReplyDecoder::corrected`]).
    Corrected,
    /// The status (now in [`ReplyDecoder::status_values`]).
    Status,
    /// A frame not part of a reply, or one that does not decode (wrong length, bad checksum).
    Other,
}

/// One corrected value: its message, signal and the sensor it corrects.
#[derive(Debug, Clone, Copy)]
struct CorrectedSlot {
    message: usize,
    signal: usize,
    sensor: usize,
}

/// Decodes the daemon's replies: the compensated commands, the corrected sensors and the
/// status.
///
/// A corrected value is a signal `<name>_corrected` in a message the `Fdid` node transmits; it
/// corrects the sensor `<name>`, or `<name>_m1` when there is no sensor `<name>`
/// (`rotor_speed_corrected` → `rotor_speed_m1`).
#[derive(Debug)]
pub struct ReplyDecoder {
    /// DBC index, torque signal, pitch signal.
    commands: (usize, usize, usize),
    /// DBC index of the status message.
    status: usize,
    corrected_messages: Vec<usize>,
    corrected_slots: Vec<CorrectedSlot>,
    corrected: [Option<f64>; SENSOR_COUNT],
    status_values: Vec<f64>,
    status_received: bool,
    scratch: Vec<f64>,
    malformed: u64,
}

impl ReplyDecoder {
    /// Plans the reply messages of `dbc`: the `Fdid` message with
    /// `generator_torque_ref_compensated` and `pitch_ref_compensated`, the `Fdid` message with
    /// `state` (the status) and every `Fdid` message with `*_corrected` signals.
    ///
    /// # Errors
    /// [`LiveError::Dbc`] when the commands or the status message is missing.
    pub fn new(dbc: &Dbc) -> Result<Self, LiveError> {
        let mut commands = None;
        let mut status = None;
        let mut corrected_messages = Vec::new();
        let mut corrected_slots = Vec::new();
        let mut widest = 0;
        for (i, m) in dbc.messages().iter().enumerate() {
            if m.transmitter() != Some("Fdid") {
                continue;
            }
            widest = widest.max(m.signals().len());
            if let (Some(t), Some(p)) = (
                m.signal_index("generator_torque_ref_compensated"),
                m.signal_index("pitch_ref_compensated"),
            ) {
                commands = Some((i, t, p));
            }
            if m.signal_index("state").is_some() {
                status = Some(i);
            }
            for (j, s) in m.signals().iter().enumerate() {
                let Some(base) = s.name.strip_suffix("_corrected") else {
                    continue;
                };
                let sensor = SensorId::ALL.iter().find(|id| {
                    id.name() == base
                        || id
                            .name()
                            .strip_prefix(base)
                            .is_some_and(|rest| rest == "_m1")
                });
                if let Some(id) = sensor {
                    corrected_slots.push(CorrectedSlot {
                        message: i,
                        signal: j,
                        sensor: id.index(),
                    });
                    if !corrected_messages.contains(&i) {
                        corrected_messages.push(i);
                    }
                }
            }
        }
        let commands = commands.ok_or_else(|| {
            LiveError::Dbc(
                "no Fdid message with generator_torque_ref_compensated and pitch_ref_compensated"
                    .to_owned(),
            )
        })?;
        let status = status
            .ok_or_else(|| LiveError::Dbc("no Fdid message with a state signal".to_owned()))?;
        let status_len = dbc.messages().get(status).map_or(0, |m| m.signals().len());
        Ok(Self {
            commands,
            status,
            corrected_messages,
            corrected_slots,
            corrected: [None; SENSOR_COUNT],
            status_values: vec![0.0; status_len],
            status_received: false,
            scratch: vec![0.0; widest],
            malformed: 0,
        })
    }

    /// The standard identifiers of the reply messages (for the receive filter): commands,
    /// corrected, status.
    #[must_use]
    pub fn ids(&self, dbc: &Dbc) -> Vec<u32> {
        let mut ids = Vec::new();
        let messages = dbc.messages();
        for &i in [self.commands.0, self.status]
            .iter()
            .chain(&self.corrected_messages)
        {
            if let Some(m) = messages.get(i) {
                ids.push(m.id);
            }
        }
        ids
    }

    /// Number of distinct messages a complete reply has (commands, status, corrected).
    #[must_use]
    pub fn reply_messages(&self) -> usize {
        2 + self.corrected_messages.len()
    }

    /// Bit of a reply message in a "received" mask (see [`reply_messages`](Self::reply_messages)),
    /// `None` for other messages.
    fn reply_bit(&self, message: usize) -> Option<u32> {
        if message == self.commands.0 {
            return Some(1);
        }
        if message == self.status {
            return Some(2);
        }
        let k = self.corrected_messages.iter().position(|&m| m == message)?;
        u32::try_from(k + 2)
            .ok()
            .filter(|&s| s < 32)
            .map(|s| 1 << s)
    }

    /// The mask of a complete reply.
    #[must_use]
    pub fn complete_mask(&self) -> u32 {
        let n = self.reply_messages().min(32);
        if n == 32 { u32::MAX } else { (1 << n) - 1 }
    }

    /// Decodes `frame`; returns what it was and its bit in the reply mask (0 for other frames).
    /// Corrected values and the status are kept (see [`corrected`](Self::corrected) and
    /// [`status_values`](Self::status_values)).
    pub fn absorb(&mut self, dbc: &Dbc, frame: &Frame) -> (ReplyPart, u32) {
        let Some(m) = dbc.message_by_id(frame.id, frame.extended) else {
            return (ReplyPart::Other, 0);
        };
        let Some(index) = dbc.messages().iter().position(|x| std::ptr::eq(x, m)) else {
            return (ReplyPart::Other, 0);
        };
        let Some(bit) = self.reply_bit(index) else {
            return (ReplyPart::Other, 0);
        };
        let Some(values) = self.scratch.get_mut(..m.signals().len()) else {
            return (ReplyPart::Other, 0);
        };
        if m.decode(frame.payload(), values).is_err() {
            self.malformed += 1;
            return (ReplyPart::Other, 0);
        }
        if index == self.commands.0 {
            let (_, t, p) = self.commands;
            let get = |i: usize| values.get(i).copied().unwrap_or(f64::NAN);
            return (
                ReplyPart::Commands {
                    torque_nm: get(t),
                    pitch_deg: get(p),
                },
                bit,
            );
        }
        if index == self.status {
            self.status_values.copy_from_slice(values);
            self.status_received = true;
            return (ReplyPart::Status, bit);
        }
        for slot in self.corrected_slots.iter().filter(|s| s.message == index) {
            if let (Some(v), Some(c)) =
                (values.get(slot.signal), self.corrected.get_mut(slot.sensor))
            {
                *c = Some(*v);
            }
        }
        (ReplyPart::Corrected, bit)
    }

    /// The latest corrected value of each sensor, indexed by [`SensorId`] (`None`: not
    /// corrected, or none received yet).
    #[must_use]
    pub fn corrected(&self) -> &[Option<f64>; SENSOR_COUNT] {
        &self.corrected
    }

    /// The last status frame's values, in the status message's signal order; `None` before
    /// the first.
    #[must_use]
    pub fn status_values(&self) -> Option<&[f64]> {
        self.status_received
            .then_some(self.status_values.as_slice())
    }

    /// DBC index of the status message.
    #[must_use]
    pub fn status_message(&self) -> usize {
        self.status
    }

    /// Reply frames that did not decode (wrong length, bad checksum).
    #[must_use]
    pub fn malformed(&self) -> u64 {
        self.malformed
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    fn dbc() -> Dbc {
        Dbc::parse(include_str!("../../../dbc/turbine.dbc"), "turbine.dbc").unwrap()
    }

    #[test]
    fn the_shipped_dbc_gives_six_input_frames_and_a_three_message_reply() {
        let dbc = dbc();
        let encoder = InputEncoder::new(&dbc).unwrap();
        assert_eq!(encoder.frames_per_sample(), 6);
        let decoder = ReplyDecoder::new(&dbc).unwrap();
        assert_eq!(decoder.ids(&dbc), [0x200, 0x210, 0x201]);
        assert_eq!(decoder.reply_messages(), 3);
        assert_eq!(decoder.complete_mask(), 0b111);
    }

    #[test]
    fn rotor_speed_corrected_corrects_rotor_speed_m1() {
        let dbc = dbc();
        let mut decoder = ReplyDecoder::new(&dbc).unwrap();
        let m = dbc.message("Fdid_Corrected").unwrap();
        let mut values = vec![0.0; m.signals().len()];
        values[m.signal_index("rotor_speed_corrected").unwrap()] = 1.2345;
        let mut data = [0_u8; 8];
        let dlc = m.encode(&values, 7, &mut data).unwrap();
        let (part, bit) = decoder.absorb(&dbc, &Frame::classic(m.id, m.extended, &data[..dlc]));
        assert_eq!((part, bit), (ReplyPart::Corrected, 0b100));
        for sensor in SensorId::ALL {
            let c = decoder.corrected()[sensor.index()];
            if sensor == SensorId::RotorSpeed1 {
                assert!((c.unwrap() - 1.2345).abs() < 1e-9);
            } else {
                assert_eq!(c, None, "{}", sensor.name());
            }
        }
        // A bad checksum is counted and ignored.
        data[7] ^= 0xff;
        let (part, _) = decoder.absorb(&dbc, &Frame::classic(m.id, m.extended, &data[..dlc]));
        assert_eq!(part, ReplyPart::Other);
        assert_eq!(decoder.malformed(), 1);
        assert_eq!(decoder.status_values(), None);
    }

    #[test]
    fn out_of_range_and_non_finite_inputs_are_sent_clamped_and_counted() {
        let dbc = dbc();
        let mut encoder = InputEncoder::new(&dbc).unwrap();
        let mut measured = [0.0; SENSOR_COUNT];
        measured[SensorId::RotorSpeed1.index()] = 10.0;
        measured[SensorId::WindSpeed.index()] = f64::NAN;
        let frames = encoder.encode(17, &measured, 1e6, 5.0).unwrap();
        assert_eq!(frames.len(), 6);
        let m = dbc.message_by_id(0x100, false).unwrap();
        let mut out = vec![0.0; m.signals().len()];
        let decoded = m.decode(frames[0].payload(), &mut out).unwrap();
        assert_eq!(decoded.counter, Some(1));
        assert!((out[m.signal_index("rotor_speed_m1").unwrap()] - 3.2).abs() < 1e-9);
        assert_eq!(out[m.signal_index("wind_speed").unwrap()], 0.0);
        assert_eq!(encoder.clamped(), 3);
    }
}
