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
    /// A message with corrected sensor values or their substitution flags (now in
    /// [`ReplyDecoder::corrected`]).
    Corrected,
    /// The status (now in [`ReplyDecoder::status_values`]): the daemon sends it last, so it
    /// ends the reply to a sample.
    Status,
    /// A frame not part of a reply, or one that does not decode (wrong length, bad checksum).
    Other,
}

/// A signal of a corrected reading: its message, signal and sensor.
#[derive(Debug, Clone, Copy)]
struct CorrectedSlot {
    message: usize,
    signal: usize,
    sensor: usize,
}

/// Decodes the daemon's replies: the compensated commands, the corrected readings and the
/// status.
///
/// A corrected reading is a signal `<sensor>_corrected` in a message the `Fdid` node transmits
/// (`Fdid_Corrected_*` of the shipped DBC), with its flag `<sensor>_substituted`
/// (`Fdid_Corrected_Sources`). A turbine wired to the gateway uses a corrected reading only
/// while its flag says it is a substitute for a faulty sensor, and its own reading otherwise
/// (a sensor without a flag in the DBC: whenever its value came).
#[derive(Debug)]
pub struct ReplyDecoder {
    /// DBC index, torque signal, pitch signal.
    commands: (usize, usize, usize),
    /// DBC index of the status message.
    status: usize,
    corrected_messages: Vec<usize>,
    value_slots: Vec<CorrectedSlot>,
    flag_slots: Vec<CorrectedSlot>,
    has_flag: [bool; SENSOR_COUNT],
    values: [Option<f64>; SENSOR_COUNT],
    flags: [bool; SENSOR_COUNT],
    status_values: Vec<f64>,
    status_received: bool,
    scratch: Vec<f64>,
    malformed: u64,
}

impl ReplyDecoder {
    /// Plans the reply messages of `dbc`: the `Fdid` message with
    /// `generator_torque_ref_compensated` and `pitch_ref_compensated`, the `Fdid` message with
    /// `state` (the status) and every `Fdid` message with `<sensor>_corrected` or
    /// `<sensor>_substituted` signals.
    ///
    /// # Errors
    /// [`LiveError::Dbc`] when the commands or the status message is missing.
    pub fn new(dbc: &Dbc) -> Result<Self, LiveError> {
        let mut commands = None;
        let mut status = None;
        let mut corrected_messages = Vec::new();
        let mut value_slots = Vec::new();
        let mut flag_slots = Vec::new();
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
                let (slots, base) = match (
                    s.name.strip_suffix("_corrected"),
                    s.name.strip_suffix("_substituted"),
                ) {
                    (Some(base), _) => (&mut value_slots, base),
                    (_, Some(base)) => (&mut flag_slots, base),
                    _ => continue,
                };
                let Some(id) = SensorId::ALL.iter().find(|id| id.name() == base) else {
                    continue;
                };
                slots.push(CorrectedSlot {
                    message: i,
                    signal: j,
                    sensor: id.index(),
                });
                if !corrected_messages.contains(&i) {
                    corrected_messages.push(i);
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
        let mut has_flag = [false; SENSOR_COUNT];
        for slot in &flag_slots {
            if let Some(h) = has_flag.get_mut(slot.sensor) {
                *h = true;
            }
        }
        Ok(Self {
            commands,
            status,
            corrected_messages,
            value_slots,
            flag_slots,
            has_flag,
            values: [None; SENSOR_COUNT],
            flags: [false; SENSOR_COUNT],
            status_values: vec![0.0; status_len],
            status_received: false,
            scratch: vec![0.0; widest],
            malformed: 0,
        })
    }

    /// The standard identifiers of the reply messages (for the receive filter): commands,
    /// status, corrected readings.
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

    /// Forgets the corrected readings and flags of the last reply (before waiting for the next).
    pub fn start_reply(&mut self) {
        self.values = [None; SENSOR_COUNT];
        self.flags = [false; SENSOR_COUNT];
    }

    /// Decodes `frame`; returns what it was. Corrected readings, their flags and the status
    /// are kept (see [`corrected`](Self::corrected) and
    /// [`status_values`](Self::status_values)).
    pub fn absorb(&mut self, dbc: &Dbc, frame: &Frame) -> ReplyPart {
        let Some(m) = dbc.message_by_id(frame.id, frame.extended) else {
            return ReplyPart::Other;
        };
        let Some(index) = dbc.messages().iter().position(|x| std::ptr::eq(x, m)) else {
            return ReplyPart::Other;
        };
        let reply = index == self.commands.0
            || index == self.status
            || self.corrected_messages.contains(&index);
        if !reply {
            return ReplyPart::Other;
        }
        let Some(values) = self.scratch.get_mut(..m.signals().len()) else {
            return ReplyPart::Other;
        };
        if m.decode(frame.payload(), values).is_err() {
            self.malformed += 1;
            return ReplyPart::Other;
        }
        if index == self.commands.0 {
            let (_, t, p) = self.commands;
            let get = |i: usize| values.get(i).copied().unwrap_or(f64::NAN);
            return ReplyPart::Commands {
                torque_nm: get(t),
                pitch_deg: get(p),
            };
        }
        if index == self.status {
            self.status_values.copy_from_slice(values);
            self.status_received = true;
            return ReplyPart::Status;
        }
        for slot in self.value_slots.iter().filter(|s| s.message == index) {
            if let (Some(v), Some(c)) = (values.get(slot.signal), self.values.get_mut(slot.sensor))
            {
                *c = Some(*v);
            }
        }
        for slot in self.flag_slots.iter().filter(|s| s.message == index) {
            if let (Some(v), Some(f)) = (values.get(slot.signal), self.flags.get_mut(slot.sensor)) {
                *f = *v != 0.0;
            }
        }
        ReplyPart::Corrected
    }

    /// The corrected reading to use for each sensor, indexed by [`SensorId`]: the value of the
    /// reply so far while its flag says it is a substitute (or whenever it came, for a sensor
    /// without a flag); `None`: use the sensor's own reading.
    #[must_use]
    pub fn corrected(&self) -> [Option<f64>; SENSOR_COUNT] {
        core::array::from_fn(|i| {
            let flagged = !self.has_flag[i] || self.flags[i];
            self.values[i].filter(|_| flagged)
        })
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
    fn the_shipped_dbc_gives_six_input_frames_and_a_reply_with_every_corrected_reading() {
        let dbc = dbc();
        let encoder = InputEncoder::new(&dbc).unwrap();
        assert_eq!(encoder.frames_per_sample(), 6);
        let decoder = ReplyDecoder::new(&dbc).unwrap();
        assert_eq!(
            decoder.ids(&dbc),
            [0x200, 0x210, 0x208, 0x209, 0x20a, 0x20b, 0x20c, 0x20d]
        );
        assert_eq!(decoder.has_flag, [true; SENSOR_COUNT]);
    }

    /// The frame of `message` with `values` by signal name (others 0).
    fn frame(dbc: &Dbc, message: &str, values: &[(&str, f64)]) -> Frame {
        let m = dbc.message(message).unwrap();
        let mut v = vec![0.0; m.signals().len()];
        for (name, x) in values {
            v[m.signal_index(name).unwrap()] = *x;
        }
        let mut data = [0_u8; 8];
        let dlc = m.encode(&v, 7, &mut data).unwrap();
        Frame::classic(m.id, m.extended, &data[..dlc])
    }

    #[test]
    fn a_corrected_reading_is_used_only_while_flagged_as_a_substitute() {
        let dbc = dbc();
        let mut decoder = ReplyDecoder::new(&dbc).unwrap();
        let values = frame(
            &dbc,
            "Fdid_Corrected_Speed_M1",
            &[
                ("rotor_speed_m1_corrected", 1.2345),
                ("generator_speed_m1_corrected", 150.0),
            ],
        );
        assert_eq!(decoder.absorb(&dbc, &values), ReplyPart::Corrected);
        assert_eq!(decoder.corrected(), [None; SENSOR_COUNT], "no flag yet");
        let flags = frame(
            &dbc,
            "Fdid_Corrected_Sources",
            &[
                ("rotor_speed_m1_substituted", 1.0),
                ("rotor_speed_m1_source", 2.0),
            ],
        );
        assert_eq!(decoder.absorb(&dbc, &flags), ReplyPart::Corrected);
        for sensor in SensorId::ALL {
            let c = decoder.corrected()[sensor.index()];
            if sensor == SensorId::RotorSpeed1 {
                assert!((c.unwrap() - 1.2345).abs() < 1e-9);
            } else {
                assert_eq!(c, None, "{}", sensor.name());
            }
        }
        // The thesis's corrected rotor speed (Fdid_Corrected) is for supervision, not a
        // substitute: it is not part of the reply.
        let thesis = frame(&dbc, "Fdid_Corrected", &[("rotor_speed_corrected", 1.0)]);
        assert_eq!(decoder.absorb(&dbc, &thesis), ReplyPart::Other);
        decoder.start_reply();
        assert_eq!(decoder.corrected(), [None; SENSOR_COUNT]);
        // A bad checksum is counted and ignored.
        let mut bad = values;
        let mut data = [0_u8; 8];
        data[..8].copy_from_slice(bad.payload());
        data[7] ^= 0xff;
        bad = Frame::classic(bad.id, bad.extended, &data);
        assert_eq!(decoder.absorb(&dbc, &bad), ReplyPart::Other);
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
