//! Reading a plant file: TOML into the serde types below, then one validation pass against the
//! model that collects every problem (`textfile`).

use std::collections::BTreeMap;

use estimation::Model;
use estimation::diagnosis::{SENSOR_COUNT, SENSOR_NAMES};
use estimation::runtime::compensation::ChannelLimits;
use serde::Deserialize;
use textfile::Problems;

use super::{BankBinding, BusQuantity, DAEMON_OUTPUTS, Expression, FaultChannel, PlantInterface};

/// Why a plant file is not usable: every problem with its file, line, column and key.
pub type PlantError = textfile::FileError;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlant {
    name: String,
    inputs: BTreeMap<String, String>,
    outputs: BTreeMap<String, String>,
    model: RawModel,
    #[serde(default, rename = "fault")]
    faults: Vec<RawFault>,
    #[serde(default)]
    diagnosis: Option<RawDiagnosis>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    #[serde(default)]
    inputs: BTreeMap<String, RawBinding>,
    #[serde(default)]
    outputs: BTreeMap<String, RawBinding>,
    #[serde(default)]
    premises: BTreeMap<String, RawBinding>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBinding {
    from: Option<String>,
    mean: Option<Vec<String>>,
    ratio: Option<[String; 2]>,
    scale: Option<f64>,
    compensated: Option<String>,
    corrected: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFault {
    model: String,
    target: String,
    estimate: String,
    alarm: String,
    max_correction: f64,
    max_rate_per_s: f64,
    plausible_max: f64,
    #[serde(default)]
    component: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDiagnosis {
    torque_setpoint: String,
    pitch_setpoint: [String; 3],
    sensors: BTreeMap<String, String>,
}

/// See [`PlantInterface::parse`].
pub(super) fn parse(text: &str, origin: &str, model: &Model) -> Result<PlantInterface, PlantError> {
    let mut problems = Problems::new(text, origin.to_owned());
    let Some(raw) = problems.read_toml::<RawPlant>() else {
        return Err(problems.into_error());
    };
    let mut check = Check {
        problems,
        raw: &raw,
    };
    let plant = check.plant(model, origin);
    check.problems.finish()?;
    Ok(plant)
}

struct Check<'a, 't> {
    problems: Problems<'t>,
    raw: &'a RawPlant,
}

impl Check<'_, '_> {
    fn plant(&mut self, model: &Model, origin: &str) -> PlantInterface {
        let raw = self.raw;
        let quantity = |(name, signal): (&String, &String)| BusQuantity {
            name: name.clone(),
            default_signal: signal.clone(),
        };
        let inputs: Vec<BusQuantity> = raw.inputs.iter().map(quantity).collect();
        let outputs: Vec<BusQuantity> = raw.outputs.iter().map(quantity).collect();
        for (table, list) in [("inputs", &inputs), ("outputs", &outputs)] {
            for q in list.iter() {
                if crate::config::SignalRef::parse(&q.default_signal).is_none() {
                    self.problems.key(
                        &format!("{table}.{}", q.name),
                        format!("`{}` is not `Message.Signal`", q.default_signal),
                    );
                }
            }
        }
        let premise_names: Vec<String> = match &model.nonlinearity {
            estimation::model::Nonlinearity::TsFuzzy(f) => {
                f.premises.iter().map(|p| p.name.clone()).collect()
            }
            _ => Vec::new(),
        };
        let m = model.rules.first();
        let sizes = (m.map_or(0, |r| r.b.ncols()), m.map_or(0, |r| r.c.nrows()));
        let model_inputs = self.bindings(
            "model.inputs",
            "input",
            &model.input_names,
            sizes.0,
            &raw.model.inputs,
            &inputs,
        );
        let model_outputs = self.bindings(
            "model.outputs",
            "output",
            &model.output_names,
            sizes.1,
            &raw.model.outputs,
            &inputs,
        );
        let premises = self
            .bindings(
                "model.premises",
                "premise",
                &premise_names,
                premise_names.len(),
                &raw.model.premises,
                &inputs,
            )
            .into_iter()
            .map(|(e, _)| e)
            .collect();
        let faults = self.faults(model);
        let bank = raw
            .diagnosis
            .as_ref()
            .and_then(|d| self.bank(d, &inputs, &model.input_names));
        let plant = PlantInterface {
            name: raw.name.clone(),
            origin: origin.to_owned(),
            inputs,
            outputs,
            model_inputs,
            model_outputs,
            premises,
            faults,
            bank,
        };
        self.outputs_bound(&plant);
        plant
    }

    /// The bindings of the model's `names` (of which it has `count`) in `table`; every name
    /// bound, nothing else.
    fn bindings(
        &mut self,
        table: &str,
        what: &str,
        names: &[String],
        count: usize,
        given: &BTreeMap<String, RawBinding>,
        inputs: &[BusQuantity],
    ) -> Vec<(Expression, Option<String>)> {
        if names.len() != count {
            self.problems.key(
                table,
                format!(
                    "the model names {} of its {count} {what}s: the plant interface binds them \
                     by name (give the model file its `{what}s = [...]`)",
                    names.len()
                ),
            );
        }
        let allowed: Vec<&str> = names.iter().map(String::as_str).collect();
        for unknown in given.keys().filter(|k| !allowed.contains(&k.as_str())) {
            let key = format!("{table}.{unknown}");
            let span = textfile::key_span_of(self.problems.text(), &key).unwrap_or_default();
            self.problems
                .unknown(span, key, unknown, &format!("model {what}"), &allowed);
        }
        names
            .iter()
            .map(|name| {
                let key = format!("{table}.{name}");
                match given.get(name) {
                    None => {
                        self.problems.key(
                            table,
                            format!("the model's {what} `{name}` is not bound (add `{key}`)"),
                        );
                        (Expression::Input(usize::MAX), None)
                    }
                    Some(b) => {
                        let e = self.expression(&key, b, inputs);
                        let extra = if what == "input" {
                            (b.corrected.is_some(), "corrected", b.compensated.clone())
                        } else {
                            (b.compensated.is_some(), "compensated", b.corrected.clone())
                        };
                        if extra.0 || (what == "premise" && extra.2.is_some()) {
                            self.problems
                                .key(&key, format!("a model {what} has no {} value", extra.1));
                        }
                        (e, if what == "premise" { None } else { extra.2 })
                    }
                }
            })
            .collect()
    }

    fn expression(&mut self, key: &str, b: &RawBinding, inputs: &[BusQuantity]) -> Expression {
        let mut index = |name: &str| match inputs.iter().position(|q| q.name == name) {
            Some(i) => i,
            None => {
                let names: Vec<&str> = inputs.iter().map(|q| q.name.as_str()).collect();
                let near = textfile::closest(name, names.iter().copied())
                    .map(|n| format!("; did you mean `{n}`?"))
                    .unwrap_or_default();
                self.problems
                    .key(key, format!("`{name}` is not one of [inputs]{near}"));
                usize::MAX
            }
        };
        match (&b.from, &b.mean, &b.ratio) {
            (Some(from), None, None) if b.scale.is_none() => Expression::Input(index(from)),
            (None, Some(of), None) if b.scale.is_none() && !of.is_empty() => {
                Expression::Mean(of.iter().map(|n| index(n)).collect())
            }
            (None, None, Some([a, c])) if b.scale.is_none_or(f64::is_finite) => Expression::Ratio {
                numerator: index(a),
                denominator: index(c),
                scale: b.scale.unwrap_or(1.0),
            },
            _ => {
                self.problems.key(
                    key,
                    "expected one of `from = \"input\"`, `mean = [\"a\", \"b\", ...]` or \
                     `ratio = [\"a\", \"b\"]` with an optional finite `scale`",
                );
                Expression::Input(usize::MAX)
            }
        }
    }

    /// One `[[fault]]` per fault channel of the model, by its name.
    fn faults(&mut self, model: &Model) -> Vec<FaultChannel> {
        let raw = self.raw;
        let names: Vec<String> = model
            .faults
            .iter()
            .enumerate()
            .map(|(j, f)| f.name.clone().unwrap_or_else(|| format!("fault {}", j + 1)))
            .collect();
        let allowed: Vec<&str> = names.iter().map(String::as_str).collect();
        for (i, f) in raw.faults.iter().enumerate() {
            let key = format!("fault[{}].model", i + 1);
            if !allowed.contains(&f.model.as_str()) {
                let span = textfile::span_of(self.problems.text(), &key).unwrap_or_default();
                self.problems
                    .unknown(span, key, &f.model, "model fault channel", &allowed);
            } else if raw.faults.iter().take(i).any(|g| g.model == f.model) {
                self.problems
                    .key(&key, format!("`{}` is bound twice", f.model));
            }
            if let Some(c) = &f.component
                && !estimation::diagnosis::COMPONENT_NAMES.contains(&c.as_str())
            {
                let key = format!("fault[{}].component", i + 1);
                let span = textfile::span_of(self.problems.text(), &key).unwrap_or_default();
                self.problems.unknown(
                    span,
                    key,
                    c,
                    "diagnosis component",
                    &estimation::diagnosis::COMPONENT_NAMES,
                );
            }
            for (field, v) in [
                ("max_correction", f.max_correction),
                ("max_rate_per_s", f.max_rate_per_s),
                ("plausible_max", f.plausible_max),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    self.problems.key(
                        &format!("fault[{}].{field}", i + 1),
                        format!("{v} must be a positive number"),
                    );
                }
            }
        }
        names
            .iter()
            .map(|name| match raw.faults.iter().find(|f| &f.model == name) {
                Some(f) => FaultChannel {
                    model_name: name.clone(),
                    target: f.target.clone(),
                    estimate: f.estimate.clone(),
                    alarm: f.alarm.clone(),
                    limits: ChannelLimits {
                        max_correction: f.max_correction,
                        max_rate_per_s: f.max_rate_per_s,
                        plausible_max: f.plausible_max,
                    },
                    component: f.component.as_deref().and_then(|c| {
                        estimation::diagnosis::COMPONENT_NAMES
                            .iter()
                            .position(|&n| n == c)
                    }),
                },
                None => {
                    self.problems.key(
                        "fault",
                        format!(
                            "the model's fault channel `{name}` is not bound (add a [[fault]] \
                             with model = \"{name}\")"
                        ),
                    );
                    FaultChannel {
                        model_name: name.clone(),
                        target: String::new(),
                        estimate: String::new(),
                        alarm: String::new(),
                        limits: ChannelLimits::UNLIMITED,
                        component: None,
                    }
                }
            })
            .collect()
    }

    fn bank(
        &mut self,
        d: &RawDiagnosis,
        inputs: &[BusQuantity],
        model_inputs: &[String],
    ) -> Option<BankBinding> {
        let mut ok = true;
        let allowed: Vec<&str> = SENSOR_NAMES.to_vec();
        for unknown in d.sensors.keys().filter(|k| !allowed.contains(&k.as_str())) {
            let key = format!("diagnosis.sensors.{unknown}");
            let span = textfile::key_span_of(self.problems.text(), &key).unwrap_or_default();
            self.problems
                .unknown(span, key, unknown, "diagnosis sensor", &allowed);
            ok = false;
        }
        let mut sensors = [0; SENSOR_COUNT];
        for (slot, name) in sensors.iter_mut().zip(SENSOR_NAMES) {
            let key = format!("diagnosis.sensors.{name}");
            match d.sensors.get(name) {
                None => {
                    self.problems.key(
                        "diagnosis.sensors",
                        format!("the bank's sensor `{name}` is not bound (add `{key}`)"),
                    );
                    ok = false;
                }
                Some(input) => match inputs.iter().position(|q| &q.name == input) {
                    Some(i) => *slot = i,
                    None => {
                        self.problems
                            .key(&key, format!("`{input}` is not one of [inputs]"));
                        ok = false;
                    }
                },
            }
        }
        let mut model_input =
            |key: &str, name: &str| match model_inputs.iter().position(|n| n == name) {
                Some(i) => Some(i),
                None => {
                    self.problems.key(
                        key,
                        format!(
                            "`{name}` is not an input of the model (expected one of {})",
                            model_inputs.join(", ")
                        ),
                    );
                    None
                }
            };
        let torque = model_input("diagnosis.torque_setpoint", &d.torque_setpoint);
        let mut pitch = [0; 3];
        for (k, (slot, name)) in pitch.iter_mut().zip(&d.pitch_setpoint).enumerate() {
            match model_input(&format!("diagnosis.pitch_setpoint[{}]", k + 1), name) {
                Some(i) => *slot = i,
                None => ok = false,
            }
        }
        match (ok, torque) {
            (true, Some(torque_setpoint)) => Some(BankBinding {
                sensors,
                torque_setpoint,
                pitch_setpoint: pitch,
            }),
            _ => None,
        }
    }

    /// Every output quantity declared is in `[outputs]`, and `[outputs]` has nothing else.
    fn outputs_bound(&mut self, plant: &PlantInterface) {
        let declared = plant.declared_outputs();
        let known: Vec<&str> = declared
            .iter()
            .map(String::as_str)
            .chain(DAEMON_OUTPUTS)
            .collect();
        for q in &plant.outputs {
            if !known.contains(&q.name.as_str()) {
                let key = format!("outputs.{}", q.name);
                let span = textfile::key_span_of(self.problems.text(), &key).unwrap_or_default();
                self.problems
                    .unknown(span, key, &q.name, "output quantity", &known);
            }
        }
        for name in &known {
            if !plant.outputs.iter().any(|q| q.name == *name) {
                self.problems.key(
                    "outputs",
                    format!("output quantity `{name}` has no signal (add `outputs.{name}`)"),
                );
            }
        }
    }
}
