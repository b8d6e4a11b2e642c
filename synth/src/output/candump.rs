//! A run as the turbine's input frames in can-utils' candump log format, for `canplayer` and
//! `synth replay`: per sample, every message that the `Turbine` or the `Controller` node
//! transmits in the DBC, encoded by `fdid-dbc` (counter = sample mod 16, checksum computed).
//!
//! A line is `(seconds.micros) <interface> <ID>#<hex payload>`, with the sample's simulation
//! time (6 decimals, which canplayer accepts) and the identifier in hex (3 digits for standard
//! IDs, 8 for extended ones).
//!
//! Signals are taken by name: a sensor name (`rotor_speed_m1` …) is its measured value,
//! `generator_torque_ref` and `pitch_ref` are the controller's references. A value outside
//! the signal's range is sent clamped (and counted).

use std::io::Write;

use fdid_dbc::{Dbc, Role};

use super::{OutputError, RunWriter};
use crate::record::Sample;
use crate::sensors::SensorId;

/// Where a signal's value comes from.
#[derive(Debug, Clone, Copy)]
enum Source {
    Sensor(usize),
    TorqueRef,
    PitchRef,
    /// Counter and checksum: set by the codec.
    Codec,
}

struct Plan {
    message: usize,
    sources: Vec<Source>,
    values: Vec<f64>,
}

/// Writes the input frames of each sample as candump lines.
pub struct CandumpRunWriter<W: Write> {
    w: W,
    dbc: Dbc,
    interface: String,
    plans: Vec<Plan>,
    clamped: u64,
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

impl<W: Write> CandumpRunWriter<W> {
    /// A writer of the frames the `Turbine` and `Controller` nodes of `dbc` send, on
    /// `interface`.
    ///
    /// # Errors
    /// [`CandumpError`] for a signal of those messages that no sample field provides.
    pub fn new(w: W, dbc: Dbc, dbc_name: &str, interface: &str) -> Result<Self, CandumpError> {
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
            w,
            dbc,
            interface: interface.to_owned(),
            plans,
            clamped: 0,
        })
    }

    /// Values sent clamped to their signal's range so far.
    #[must_use]
    pub fn clamped(&self) -> u64 {
        self.clamped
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
        let counter = (s.index % 16) as u8;
        for plan in &mut self.plans {
            let Some(m) = self.dbc.messages().get(plan.message) else {
                continue;
            };
            for ((v, source), signal) in plan.values.iter_mut().zip(&plan.sources).zip(m.signals())
            {
                let x = match *source {
                    Source::Sensor(i) => s.measured.get(i).copied().unwrap_or(f64::NAN),
                    Source::TorqueRef => s.commands.generator_torque_ref_nm,
                    Source::PitchRef => s.commands.pitch_ref_deg,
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
            let dlc = m
                .encode(&plan.values, counter, &mut data)
                .map_err(|e| OutputError::Io(std::io::Error::other(e.to_string())))?;
            let secs = (s.time_s * 1e6).round() / 1e6;
            if m.extended {
                write!(self.w, "({secs:.6}) {} {:08X}#", self.interface, m.id)?;
            } else {
                write!(self.w, "({secs:.6}) {} {:03X}#", self.interface, m.id)?;
            }
            for b in data.iter().take(dlc) {
                write!(self.w, "{b:02X}")?;
            }
            writeln!(self.w)?;
        }
        Ok(())
    }
}
