//! The CSV writer of a run: one header row, then one row per sample.
//!
//! Columns, in order (units in brackets; a column's name is what comes before `[`):
//!
//! 1. `time_s[s]`;
//! 2. `truth.<field>[unit]` for each field of [`TruthState`](crate::record::TruthState), per-blade
//!    arrays as `truth.pitch_deg.1[deg]`, `truth.pitch_deg.2[deg]`, `truth.pitch_deg.3[deg]`;
//! 3. `signals.<field>[unit]` for each field of [`TruthSignals`](crate::record::TruthSignals)
//!    except `sensors`;
//! 4. `true.<sensor>[unit]`: the noise-free, fault-free value of each of the 13 sensors;
//! 5. `measured.<sensor>[unit]`: the 13 readings;
//! 6. `commands.<field>[unit]` for each field of [`Commands`](crate::record::Commands), in
//!    declaration order; `commands.region` (no unit) is `0` for partial load and `1` for full
//!    load; the last four fields (`input_generator_speed_rad_s`, `input_generator_power_w`,
//!    `generator_torque_setpoint_nm`, `pitch_setpoint_deg.1`…`.3`) show what the controller read
//!    and the setpoints sent, which differ from `measured.*` and the references only with a
//!    [`LoopElement`](crate::closed_loop::LoopElement) in the loop;
//! 7. for each scenario fault, in scenario order: `fault.<name>.active` (`0` or `1`),
//!    `fault.<name>.severity[1]` and `fault.<name>.magnitude[unit]` (the unit of
//!    [`FaultLabel`]).
//!
//! Numbers use Rust's shortest round-trip formatting (`{}`: `0.1`, `1500000`, `NaN`, `inf`), so
//! parsing a value gives back exactly the `f64` that was written. Sensor names and units are as in
//! [`crate::sensors`]. A header field is quoted (RFC 4180) only if a fault name requires it.

use std::io::{BufWriter, Write};

use super::{
    COMMAND_FIELDS_AFTER_REGION, COMMAND_FIELDS_BEFORE_REGION, FaultLabel, Field, OutputError,
    RunWriter, TRUTH_SIGNAL_FIELDS, TRUTH_STATE_FIELDS, check_fault_count,
};
use crate::record::{Region, Sample};
use crate::scenario::Scenario;
use crate::sensors::SensorId;

/// Capacity of the output buffer, in bytes.
const BUFFER_BYTES: usize = 1 << 20;

/// Writes the samples of a run as CSV (layout in the [module docs](self)).
///
/// Output is buffered; call [`finish`](Self::finish) to flush it and see write errors.
pub struct CsvRunWriter<W: Write> {
    w: BufWriter<W>,
    fault_count: usize,
}

impl<W: Write> CsvRunWriter<W> {
    /// Writes the header row.
    pub fn new(w: W, scenario: &Scenario) -> Result<Self, OutputError> {
        let mut w = BufWriter::with_capacity(BUFFER_BYTES, w);
        let columns = Self::columns(scenario);
        for (i, column) in columns.iter().enumerate() {
            if i > 0 {
                w.write_all(b",")?;
            }
            write_header_field(&mut w, column)?;
        }
        w.write_all(b"\n")?;
        Ok(Self {
            w,
            fault_count: scenario.faults.len(),
        })
    }

    /// The header of a run of `scenario`: one name per column, unquoted.
    pub fn columns(scenario: &Scenario) -> Vec<String> {
        let mut columns = vec!["time_s[s]".to_string()];
        push_fields(&mut columns, "truth", &TRUTH_STATE_FIELDS);
        push_fields(&mut columns, "signals", &TRUTH_SIGNAL_FIELDS);
        for prefix in ["true", "measured"] {
            columns.extend(
                SensorId::ALL
                    .iter()
                    .map(|s| format!("{prefix}.{}[{}]", s.name(), s.dimension().unit())),
            );
        }
        push_fields(&mut columns, "commands", &COMMAND_FIELDS_BEFORE_REGION);
        columns.push("commands.region".to_string());
        push_fields(&mut columns, "commands", &COMMAND_FIELDS_AFTER_REGION);
        for f in &scenario.faults {
            let unit = FaultLabel::of(&f.kind).unit;
            columns.push(format!("fault.{}.active", f.name));
            columns.push(format!("fault.{}.severity[1]", f.name));
            columns.push(format!("fault.{}.magnitude[{unit}]", f.name));
        }
        columns
    }

    /// Writes the row of one sample.
    pub fn write_sample(&mut self, s: &Sample) -> Result<(), OutputError> {
        check_fault_count(s, self.fault_count)?;
        let w = &mut self.w;
        write!(w, "{}", s.time_s)?;

        let t = &s.truth;
        let state = [
            t.rotor_speed_rad_s,
            t.generator_speed_rad_s,
            t.torsion_angle_rad,
        ];
        let state_end = [t.generator_torque_nm, t.azimuth_rad];
        for x in state
            .iter()
            .chain(&t.pitch_deg)
            .chain(&t.pitch_rate_deg_s)
            .chain(&state_end)
        {
            write!(w, ",{x}")?;
        }

        let g = &s.signals;
        let signals = [g.hub_wind_m_s, g.mean_wind_m_s];
        let signals_end = [
            g.tip_speed_ratio,
            g.aero_torque_nm,
            g.aero_power_w,
            g.generator_power_w,
        ];
        for x in signals
            .iter()
            .chain(&g.blade_wind_m_s)
            .chain(&signals_end)
            .chain(&g.sensors)
            .chain(&s.measured)
        {
            write!(w, ",{x}")?;
        }

        let c = &s.commands;
        let region = match c.region {
            Region::PartialLoad => 0,
            Region::FullLoad => 1,
        };
        write!(
            w,
            ",{},{},{region},{}",
            c.generator_torque_ref_nm, c.pitch_ref_deg, c.converter_input_nm
        )?;
        let inputs = [
            c.input_generator_speed_rad_s,
            c.input_generator_power_w,
            c.generator_torque_setpoint_nm,
        ];
        for x in c
            .pitch_actuator_input_deg
            .iter()
            .chain(&inputs)
            .chain(&c.pitch_setpoint_deg)
        {
            write!(w, ",{x}")?;
        }

        for f in &s.faults {
            write!(w, ",{},{},{}", u8::from(f.active), f.severity, f.magnitude)?;
        }
        w.write_all(b"\n")?;
        Ok(())
    }

    /// Flushes the buffer and gives the stream back.
    pub fn finish(self) -> Result<W, OutputError> {
        self.w
            .into_inner()
            .map_err(|e| OutputError::Io(e.into_error()))
    }
}

impl<W: Write> RunWriter for CsvRunWriter<W> {
    fn write_sample(&mut self, s: &Sample) -> Result<(), OutputError> {
        CsvRunWriter::write_sample(self, s)
    }
}

/// Appends `<group>.<field>[unit]`, or `<group>.<field>.<i>[unit]` for each blade of an array.
fn push_fields(columns: &mut Vec<String>, group: &str, fields: &[Field]) {
    for f in fields {
        if f.len == 1 {
            columns.push(format!("{group}.{}[{}]", f.name, f.unit));
        } else {
            columns.extend((1..=f.len).map(|i| format!("{group}.{}.{i}[{}]", f.name, f.unit)));
        }
    }
}

/// Writes one header field, quoted if it contains a comma, a quote or a line break.
fn write_header_field(w: &mut impl Write, field: &str) -> std::io::Result<()> {
    if field.contains([',', '"', '\n', '\r']) {
        write!(w, "\"{}\"", field.replace('"', "\"\""))
    } else {
        w.write_all(field.as_bytes())
    }
}
