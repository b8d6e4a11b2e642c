//! A run as the turbine's input frames in can-utils' candump log format, for `canplayer` and
//! `synth replay`: per sample, every message that the `Turbine` or the `Controller` node
//! transmits in the DBC, encoded by `fdid-dbc` (counter = sample mod 16, checksum computed).
//!
//! The frames themselves come from [`SampleFrames`], which `synth replay` shares.
//!
//! A line is `(seconds.micros) <interface> <ID>#<hex payload>` (written by
//! `fdid_can::candump::write`), with the sample's simulation time (6 decimals, which canplayer
//! accepts) and the identifier in hex (3 digits for standard IDs, 8 for extended ones, as the
//! DBC declares each message).
//!
//! Signals are taken by name: a sensor name (`rotor_speed_m1` …) is its measured value,
//! `generator_torque_ref` and `pitch_ref` are the controller's references. A value outside
//! the signal's range is sent clamped (and counted).

use std::io::Write;

use fdid_can::{Frame, candump};
use fdid_dbc::{Dbc, EncodeError, Role};

use super::{OutputError, RunWriter};
use crate::record::Sample;
use crate::sensors::{SENSOR_COUNT, SensorId};

/// Where a signal's value comes from.
#[derive(Debug, Clone, Copy)]
enum Source {
    Sensor(usize),
    TorqueRef,
    PitchRef,
    /// Counter and checksum: set by the codec.
    Codec,
}

/// How one message is filled from a sample.
#[derive(Debug)]
struct Plan {
    message: usize,
    sources: Vec<Source>,
    /// Reused buffer of the signal values.
    values: Vec<f64>,
}

/// Why a DBC cannot be used for the candump output.
#[derive(Debug, thiserror::Error)]
#[error(
    "{dbc}: message {message}, signal {signal}: no value in a simulated sample (expected a sensor name, generator_torque_ref or pitch_ref)"
)]
pub struct CandumpError {
    /// The DBC's name.
    pub dbc: String,
    /// The message.
    pub message: String,
    /// The signal.
    pub signal: String,
}

/// What the frames of one sample are made of: its index (the counter is `index mod 16`), the
/// measured sensors and the controller's references.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleInput<'a> {
    /// Index of the sample in its run.
    pub index: u64,
    /// The measured values, indexed by [`SensorId::index`].
    pub measured: &'a [f64; SENSOR_COUNT],
    /// Generator-torque reference `τ_g,r` [N·m].
    pub generator_torque_ref_nm: f64,
    /// Collective pitch reference `β_r` [deg].
    pub pitch_ref_deg: f64,
}

impl<'a> SampleInput<'a> {
    /// The input frames' part of a simulated sample.
    #[must_use]
    pub fn of(s: &'a Sample) -> Self {
        Self {
            index: s.index,
            measured: &s.measured,
            generator_torque_ref_nm: s.commands.generator_torque_ref_nm,
            pitch_ref_deg: s.commands.pitch_ref_deg,
        }
    }
}

/// The encoder of a sample's input frames: every message that the `Turbine` or the
/// `Controller` node transmits in the DBC, in DBC order, counter = sample index mod 16,
/// checksum by the codec. Used by [`CandumpRunWriter`] and by `synth replay` for MCAP input,
/// so both send the same bytes.
///
/// Encoding allocates nothing.
#[derive(Debug)]
pub struct SampleFrames {
    dbc: Dbc,
    plans: Vec<Plan>,
    clamped: u64,
}

impl SampleFrames {
    /// The encoder of the frames the `Turbine` and `Controller` nodes of `dbc` send.
    ///
    /// # Errors
    /// [`CandumpError`] for a signal of those messages that no sample field provides.
    pub fn new(dbc: Dbc, dbc_name: &str) -> Result<Self, CandumpError> {
        let mut plans = Vec::new();
        for (i, m) in dbc.messages().iter().enumerate() {
            if !matches!(m.transmitter(), Some("Turbine" | "Controller")) {
                continue;
            }
            let mut sources = Vec::with_capacity(m.signals().len());
            for s in m.signals() {
                let source = match s.name.as_str() {
                    _ if s.role() != Role::Data => Source::Codec,
                    "generator_torque_ref" => Source::TorqueRef,
                    "pitch_ref" => Source::PitchRef,
                    name => match SensorId::ALL.iter().find(|id| id.name() == name) {
                        Some(id) => Source::Sensor(id.index()),
                        None => {
                            return Err(CandumpError {
                                dbc: dbc_name.to_owned(),
                                message: m.name.clone(),
                                signal: s.name.clone(),
                            });
                        }
                    },
                };
                sources.push(source);
            }
            plans.push(Plan {
                message: i,
                values: vec![0.0; sources.len()],
                sources,
            });
        }
        Ok(Self {
            dbc,
            plans,
            clamped: 0,
        })
    }

    /// Frames per sample.
    #[must_use]
    pub fn len(&self) -> usize {
        self.plans.len()
    }

    /// No message to send: the DBC has no message of the `Turbine` or `Controller` node.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.plans.is_empty()
    }

    /// Values sent clamped to their signal's range so far.
    #[must_use]
    pub fn clamped(&self) -> u64 {
        self.clamped
    }

    /// Encodes the frames of `input` into `out`, one per message (`out` holds
    /// [`len`](Self::len) frames; extra frames are left alone, missing ones not encoded).
    /// A non-finite value is sent as the signal's value nearest 0, a value out of range
    /// clamped (both counted in [`clamped`](Self::clamped)).
    ///
    /// # Errors
    /// The codec's error (only for a DBC whose signals the codec cannot fill).
    pub fn encode(
        &mut self,
        input: &SampleInput<'_>,
        out: &mut [Frame],
    ) -> Result<(), EncodeError> {
        let counter = (input.index % 16) as u8;
        for (plan, frame) in self.plans.iter_mut().zip(out.iter_mut()) {
            let Some(m) = self.dbc.messages().get(plan.message) else {
                continue;
            };
            for ((v, source), signal) in plan.values.iter_mut().zip(&plan.sources).zip(m.signals())
            {
                let x = match *source {
                    Source::Sensor(i) => input.measured.get(i).copied().unwrap_or(f64::NAN),
                    Source::TorqueRef => input.generator_torque_ref_nm,
                    Source::PitchRef => input.pitch_ref_deg,
                    Source::Codec => 0.0,
                };
                let c = if x.is_finite() {
                    signal.clamp(x)
                } else {
                    signal.clamp(0.0)
                };
                if c != x && !matches!(source, Source::Codec) {
                    self.clamped += 1;
                }
                *v = c;
            }
            let mut data = [0_u8; 8];
            let len = m.encode(&plan.values, counter, &mut data)?;
            *frame = Frame::classic(m.id, m.extended, data.get(..len).unwrap_or(&data[..]));
        }
        Ok(())
    }
}

/// Writes the input frames of each sample as candump lines.
pub struct CandumpRunWriter<W: Write> {
    w: W,
    frames: SampleFrames,
    interface: String,
    /// Reused buffer of one sample's frames.
    buf: Vec<Frame>,
}

impl<W: Write> CandumpRunWriter<W> {
    /// A writer of the frames the `Turbine` and `Controller` nodes of `dbc` send, on
    /// `interface`.
    ///
    /// # Errors
    /// [`CandumpError`] for a signal of those messages that no sample field provides.
    pub fn new(w: W, dbc: Dbc, dbc_name: &str, interface: &str) -> Result<Self, CandumpError> {
        let frames = SampleFrames::new(dbc, dbc_name)?;
        Ok(Self {
            w,
            buf: vec![Frame::default(); frames.len()],
            frames,
            interface: interface.to_owned(),
        })
    }

    /// Values sent clamped to their signal's range so far.
    #[must_use]
    pub fn clamped(&self) -> u64 {
        self.frames.clamped()
    }

    /// Flushes and gives the stream back.
    ///
    /// # Errors
    /// The stream's error.
    pub fn finish(mut self) -> Result<W, OutputError> {
        self.w.flush()?;
        Ok(self.w)
    }
}

impl<W: Write> RunWriter for CandumpRunWriter<W> {
    fn write_sample(&mut self, s: &Sample) -> Result<(), OutputError> {
        self.frames
            .encode(&SampleInput::of(s), &mut self.buf)
            .map_err(|e| OutputError::Io(std::io::Error::other(e.to_string())))?;
        // Whole microseconds first, as the log shows them (the writer rounds nanoseconds).
        let time_ns = (s.time_s.max(0.0) * 1e6).round() as u64 * 1000;
        for frame in &self.buf {
            candump::write(&mut self.w, time_ns, &self.interface, frame)?;
        }
        Ok(())
    }
}
