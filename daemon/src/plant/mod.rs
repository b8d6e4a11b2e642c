//! The plant interface: what the daemon's quantities are on the bus and what the model's names
//! mean there, read from a plant file (`examples/turbine-plant.toml`, built in as the default)
//! and checked against the model. `fdid run` ([`crate::run::core`]) and `fdid analyze`
//! ([`crate::analyze`]) both go through it, so neither has a table of the turbine's signals or
//! fault channels:
//!
//! - the bus inputs by name, each with its default DBC signal (the daemon configuration's
//!   `[inputs]` overrides them);
//! - the model's inputs, outputs and premises as expressions over those inputs
//!   ([`PlantInterface::vectors`]);
//! - per fault channel of the model (by its name there): the output quantities of its estimate
//!   and alarm, the recording's fault target it is scored against, its compensation limits;
//! - the outputs carrying the compensated commands and corrected readings;
//! - every output quantity with its default DBC signal (the configuration's `[outputs]`
//!   overrides them), the daemon's own status and heartbeat ([`DAEMON_OUTPUTS`]) among them;
//! - the diagnosis bank's sensors and setpoints ([`PlantInterface::bank_sample`]).
//!
//! A model name without a binding, a binding of a name the model does not have, an expression
//! over an unknown input and an output quantity named but not bound are errors that name the
//! file, the line and the key.

mod file;

use estimation::Model;
use estimation::diagnosis::{PlantSample, SENSOR_COUNT};
use estimation::runtime::compensation::{ChannelLimits, CompensationConfig};

pub use file::PlantError;

/// The plant interface of the benchmark turbine on `dbc/turbine.dbc` (the text of
/// `examples/turbine-plant.toml`), the default of `fdid run` and `fdid analyze`.
pub const BENCHMARK_PLANT: &str = include_str!("../../../examples/turbine-plant.toml");

/// The daemon's own output quantities, which every plant file binds to a signal: the status
/// frame (state, pass-through reasons, counters) and the heartbeat.
pub const DAEMON_OUTPUTS: [&str; 15] = [
    "status_state",
    "status_reason_input_stale",
    "status_reason_non_finite",
    "status_reason_residual_exceeded",
    "status_reason_estimate_implausible",
    "status_reason_observer_failed",
    "status_reason_time_step",
    "status_reason_shape",
    "status_reason_input_silent",
    "status_malformed_frames",
    "status_stale_ticks",
    "status_tx_dropped",
    "status_log_dropped",
    "heartbeat_uptime",
    "heartbeat_sequence",
];

/// A model quantity computed from the bus inputs (indices into [`PlantInterface::inputs`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Expression {
    /// One input.
    Input(usize),
    /// The mean of several inputs.
    Mean(Vec<usize>),
    /// `scale · a / b`; not finite when `b ≤ 0` (the observer refuses such a sample).
    Ratio {
        /// Numerator input.
        numerator: usize,
        /// Denominator input.
        denominator: usize,
        /// Factor.
        scale: f64,
    },
}

impl Expression {
    /// The value on `inputs` (the bus inputs in [`PlantInterface::inputs`] order).
    #[must_use]
    pub fn eval(&self, inputs: &[f64]) -> f64 {
        let at = |i: usize| inputs.get(i).copied().unwrap_or(f64::NAN);
        match self {
            Self::Input(i) => at(*i),
            Self::Mean(of) => of.iter().map(|&i| at(i)).sum::<f64>() / of.len().max(1) as f64,
            Self::Ratio {
                numerator,
                denominator,
                scale,
            } => {
                let b = at(*denominator);
                if b > 0.0 {
                    scale * at(*numerator) / b
                } else {
                    f64::NAN
                }
            }
        }
    }
}

/// A bus quantity with its default DBC signal (`Message.Signal`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusQuantity {
    /// The quantity's name.
    pub name: String,
    /// Its default signal, `Message.Signal`.
    pub default_signal: String,
}

impl BusQuantity {
    /// Its name and default signal.
    #[must_use]
    pub fn pair(&self) -> (&str, &str) {
        (&self.name, &self.default_signal)
    }
}

/// One fault channel of the model, bound to the bus and the recordings.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultChannel {
    /// The model's name of the channel.
    pub model_name: String,
    /// The recording's fault target it is scored against (`fdid analyze`).
    pub target: String,
    /// Output quantity of its estimate.
    pub estimate: String,
    /// Prefix of its alarm's output quantities (`_active`, `_latched`, `_severity`).
    pub alarm: String,
    /// Default compensation limits (the configuration's `[compensation]` overrides them).
    pub limits: ChannelLimits,
    /// The diagnosis bank's component whose isolation engages this channel's correction as
    /// its raised alarm does (`component` in the file, an index of
    /// `estimation::diagnosis::COMPONENT_NAMES`; `compensation.engage = "while_diagnosed"`).
    pub component: Option<usize>,
}

/// What an output quantity of the plant carries (the daemon's own are [`DAEMON_OUTPUTS`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantOutput {
    /// Model input `i` as compensated (4-22).
    Compensated(usize),
    /// Model output `i` as corrected (4-26).
    Corrected(usize),
    /// The estimate of fault channel `j`.
    FaultEstimate(usize),
    /// Whether fault channel `j`'s alarm is raised.
    AlarmActive(usize),
    /// Whether it was raised since start.
    AlarmLatched(usize),
    /// Its severity: 0 normal, 1 warning, 2 critical.
    AlarmSeverity(usize),
}

/// The diagnosis bank's inputs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BankBinding {
    /// Per sensor of `estimation::diagnosis::SENSOR_NAMES`, its input.
    pub sensors: [usize; SENSOR_COUNT],
    /// The model input that is the converter's torque setpoint.
    pub torque_setpoint: usize,
    /// Per blade, the model input that is its pitch setpoint.
    pub pitch_setpoint: [usize; 3],
}

/// The plant interface, checked against a model (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantInterface {
    /// Its name (`name` in the file).
    pub name: String,
    /// The file it was read from (or `built-in`), for messages.
    pub origin: String,
    /// The bus inputs, in the file's order.
    pub inputs: Vec<BusQuantity>,
    /// The output quantities, in the file's order.
    pub outputs: Vec<BusQuantity>,
    /// Per model input, its value and the output of its compensated value.
    pub model_inputs: Vec<(Expression, Option<String>)>,
    /// Per model output, its value and the output of its corrected value.
    pub model_outputs: Vec<(Expression, Option<String>)>,
    /// Per premise of a T-S model, its value.
    pub premises: Vec<Expression>,
    /// Per fault channel of the model.
    pub faults: Vec<FaultChannel>,
    /// The diagnosis bank's inputs, when the file has `[diagnosis]`.
    pub bank: Option<BankBinding>,
}

impl PlantInterface {
    /// The built-in [`BENCHMARK_PLANT`] for `model`.
    ///
    /// # Errors
    /// [`PlantError`] when `model` does not have the benchmark turbine's names.
    pub fn benchmark(model: &Model) -> Result<Self, PlantError> {
        Self::parse(BENCHMARK_PLANT, "built-in turbine-plant.toml", model)
    }

    /// The plant file at `path` for `model`, or the built-in one when `path` is `None`.
    ///
    /// # Errors
    /// [`PlantError`] naming the file, line and key.
    pub fn load(path: Option<&std::path::Path>, model: &Model) -> Result<Self, PlantError> {
        match path {
            None => Self::benchmark(model),
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .map_err(|e| PlantError::unreadable(path.display().to_string(), &e))?;
                Self::parse(&text, &path.display().to_string(), model)
            }
        }
    }

    /// A plant file's text, named `origin`, checked against `model`.
    ///
    /// # Errors
    /// [`PlantError`] listing every problem with its line, column and key.
    pub fn parse(text: &str, origin: &str, model: &Model) -> Result<Self, PlantError> {
        file::parse(text, origin, model)
    }

    /// The index of bus input `name`.
    #[must_use]
    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|q| q.name == name)
    }

    /// The names of the bus inputs, in order.
    pub fn input_names(&self) -> impl Iterator<Item = &str> {
        self.inputs.iter().map(|q| q.name.as_str())
    }

    /// The model's `u`, `y` and premises from the bus inputs `inputs` ([`Self::inputs`]
    /// order), written into slices of the model's sizes (no allocation).
    pub fn vectors(&self, inputs: &[f64], u: &mut [f64], y: &mut [f64], premises: &mut [f64]) {
        for (slot, (e, _)) in u.iter_mut().zip(&self.model_inputs) {
            *slot = e.eval(inputs);
        }
        for (slot, (e, _)) in y.iter_mut().zip(&self.model_outputs) {
            *slot = e.eval(inputs);
        }
        for (slot, e) in premises.iter_mut().zip(&self.premises) {
            *slot = e.eval(inputs);
        }
    }

    /// The diagnosis bank's sample from the bus inputs and the model inputs `applied` that the
    /// plant receives; `None` without `[diagnosis]` in the file.
    #[must_use]
    pub fn bank_sample(&self, inputs: &[f64], applied: &[f64]) -> Option<PlantSample> {
        let b = self.bank.as_ref()?;
        let sensor = |k: usize| {
            b.sensors
                .get(k)
                .and_then(|&i| inputs.get(i))
                .copied()
                .unwrap_or(f64::NAN)
        };
        let u = |i: usize| applied.get(i).copied().unwrap_or(f64::NAN);
        let mut values = [0.0; SENSOR_COUNT];
        for (k, v) in values.iter_mut().enumerate() {
            *v = sensor(k);
        }
        Some(PlantSample::from_sensors(
            &values,
            u(b.torque_setpoint),
            b.pitch_setpoint.map(u),
        ))
    }

    /// The compensation limits of the fault channels (the file's defaults).
    #[must_use]
    pub fn compensation(&self) -> CompensationConfig {
        let mut c = CompensationConfig::uniform(self.faults.len(), ChannelLimits::UNLIMITED);
        c.channels = self.faults.iter().map(|f| f.limits).collect();
        c
    }

    /// What output quantity `name` carries, when it is one of the plant's (not the daemon's
    /// own).
    #[must_use]
    pub fn output(&self, name: &str) -> Option<PlantOutput> {
        let named = |o: &Option<String>| o.as_deref() == Some(name);
        if let Some(i) = self.model_inputs.iter().position(|(_, o)| named(o)) {
            return Some(PlantOutput::Compensated(i));
        }
        if let Some(i) = self.model_outputs.iter().position(|(_, o)| named(o)) {
            return Some(PlantOutput::Corrected(i));
        }
        for (j, f) in self.faults.iter().enumerate() {
            if f.estimate == name {
                return Some(PlantOutput::FaultEstimate(j));
            }
            match name.strip_prefix(f.alarm.as_str()) {
                Some("_active") => return Some(PlantOutput::AlarmActive(j)),
                Some("_latched") => return Some(PlantOutput::AlarmLatched(j)),
                Some("_severity") => return Some(PlantOutput::AlarmSeverity(j)),
                _ => {}
            }
        }
        None
    }

    /// Every output quantity the plant declares (compensated commands, corrected readings,
    /// fault estimates, alarms), each of which must be bound to a signal.
    #[must_use]
    pub fn declared_outputs(&self) -> Vec<String> {
        let mut names: Vec<String> = self
            .model_inputs
            .iter()
            .chain(&self.model_outputs)
            .filter_map(|(_, o)| o.clone())
            .collect();
        for f in &self.faults {
            names.push(f.estimate.clone());
            for suffix in ["_active", "_latched", "_severity"] {
                names.push(format!("{}{suffix}", f.alarm));
            }
        }
        names
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::float_cmp)]

    use super::*;

    fn model() -> Model {
        Model::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../examples/turbine-ts-model.toml"
        ))
        .unwrap()
    }

    /// The built-in text with `from` replaced by `to` (which must occur).
    fn edited(from: &str, to: &str) -> String {
        assert!(BENCHMARK_PLANT.contains(from), "{from}");
        BENCHMARK_PLANT.replacen(from, to, 1)
    }

    fn error_of(text: &str) -> String {
        PlantInterface::parse(text, "p.toml", &model())
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn the_benchmark_plant_computes_the_model_vectors_from_the_named_inputs() {
        let plant = PlantInterface::benchmark(&model()).unwrap();
        let mut inputs = vec![0.0; plant.inputs.len()];
        let at = |name: &str| plant.input_index(name).unwrap();
        let set = |inputs: &mut Vec<f64>, name: &str, v: f64| inputs[at(name)] = v;
        set(&mut inputs, "rotor_speed_m1", 1.6);
        set(&mut inputs, "generator_speed_m1", 152.0);
        set(&mut inputs, "generator_torque", 31e3);
        set(&mut inputs, "wind_speed", 12.0);
        set(&mut inputs, "generator_torque_ref", 30e3);
        set(&mut inputs, "pitch_ref", 4.0);
        // The six pitch sensors, the last of the bank's sensor names.
        let pitch = estimation::diagnosis::SENSOR_NAMES.get(7..).unwrap();
        for (k, name) in pitch.iter().enumerate() {
            set(&mut inputs, name, k as f64);
        }
        let (mut u, mut y, mut p) = ([0.0; 2], [0.0; 4], [0.0; 3]);
        plant.vectors(&inputs, &mut u, &mut y, &mut p);
        assert_eq!(u, [30e3, 4.0]);
        assert_eq!(y, [1.6, 152.0, 2.5, 31e3]);
        assert_eq!(p[..2], [1.6, 2.5]);
        assert!((p[2] - 57.5 * 1.6 / 12.0).abs() < 1e-12);
        // A non-positive wind reading gives a non-finite tip-speed ratio.
        set(&mut inputs, "wind_speed", 0.0);
        plant.vectors(&inputs, &mut u, &mut y, &mut p);
        assert!(p[2].is_nan());
        // The bank's sample: its sensors by name, its setpoints from the applied inputs.
        let s = plant.bank_sample(&inputs, &[29e3, 3.0]).unwrap();
        assert_eq!(s.rotor_speed_rad_s[0], 1.6);
        assert_eq!(s.pitch_deg, [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]]);
        assert_eq!(s.torque_setpoint_nm, 29e3);
        assert_eq!(s.pitch_setpoint_deg, [3.0; 3]);
        assert_eq!(s.sensors()[0], 0.0, "wind");
    }

    #[test]
    fn the_benchmark_plant_resolves_every_output_it_binds() {
        let plant = PlantInterface::benchmark(&model()).unwrap();
        assert_eq!(
            plant.output("generator_torque_ref_compensated"),
            Some(PlantOutput::Compensated(0))
        );
        assert_eq!(
            plant.output("rotor_speed_corrected"),
            Some(PlantOutput::Corrected(0))
        );
        assert_eq!(
            plant.output("alarm_rotor_speed_sensor_severity"),
            Some(PlantOutput::AlarmSeverity(1))
        );
        assert_eq!(plant.output("status_state"), None);
        for q in &plant.outputs {
            assert!(
                plant.output(&q.name).is_some() || DAEMON_OUTPUTS.contains(&q.name.as_str()),
                "{}",
                q.name
            );
        }
        assert_eq!(plant.faults[0].target, "generator_torque");
        assert_eq!(plant.compensation().channels[0].max_correction, 40e3);
    }

    #[test]
    fn a_model_name_without_binding_is_named_with_its_key() {
        let text = edited("tau_g = { from = \"generator_torque\" }\n", "");
        let e = error_of(&text);
        assert!(
            e.contains("p.toml") && e.contains("`tau_g` is not bound"),
            "{e}"
        );
        assert!(e.contains("model.outputs.tau_g"), "{e}");
    }

    #[test]
    fn an_unknown_binding_gets_a_did_you_mean_and_its_line() {
        let text = edited("lambda = { ratio", "lamda = { ratio");
        let e = error_of(&text);
        assert!(e.contains("unknown model premise `lamda`"), "{e}");
        assert!(e.contains("did you mean `lambda`"), "{e}");
        let line = text.lines().position(|l| l.starts_with("lamda")).unwrap() + 1;
        assert!(e.contains(&format!("p.toml:{line}:")), "{e}");
    }

    #[test]
    fn an_expression_over_an_unknown_input_is_refused() {
        let e = error_of(&edited(
            "omega_g = { from = \"generator_speed_m1\" }",
            "omega_g = { from = \"generator_sped_m1\" }",
        ));
        assert!(e.contains("model.outputs.omega_g"), "{e}");
        assert!(e.contains("did you mean `generator_speed_m1`"), "{e}");
        let e = error_of(&edited(
            "omega_g = { from = \"generator_speed_m1\" }",
            "omega_g = { from = \"generator_speed_m1\", mean = [\"a\"] }",
        ));
        assert!(e.contains("expected one of `from"), "{e}");
    }

    #[test]
    fn every_fault_channel_and_declared_output_must_be_bound() {
        let e = error_of(&edited(
            "model = \"rotor speed sensor (omega_r)\"",
            "model = \"rotor speed sensor\"",
        ));
        assert!(
            e.contains("unknown model fault channel `rotor speed sensor`"),
            "{e}"
        );
        assert!(
            e.contains("fault channel `rotor speed sensor (omega_r)` is not bound"),
            "{e}"
        );
        let e = error_of(&edited(
            "rotor_speed_corrected = \"Fdid_Corrected.rotor_speed_corrected\"\n",
            "",
        ));
        assert!(
            e.contains("output quantity `rotor_speed_corrected` has no signal"),
            "{e}"
        );
        let e = error_of(&edited(
            "status_state = \"Fdid_Status.state\"",
            "status_state = \"Fdid_Status\"",
        ));
        assert!(
            e.contains("outputs.status_state") && e.contains("Message.Signal"),
            "{e}"
        );
    }

    #[test]
    fn a_model_without_names_cannot_be_bound() {
        let mut m = model();
        m.input_names.clear();
        let e = PlantInterface::benchmark(&m).unwrap_err().to_string();
        assert!(e.contains("the model names 0 of its 2 inputs"), "{e}");
    }
}
