//! Reading scenario TOML into a validated [`Scenario`] (the format is documented in
//! `synth/SCENARIOS.md`), in the two passes of the workspace's reading layer ([`textfile`]):
//!
//! 1. serde reads the text into `File`, the file as written: its tables and keys are derived
//!    (`deny_unknown_fields`), every value is kept [`Spanned`] and as written (`Val`). An
//!    unknown key is reported and left out ([`Problems::read_toml`]); a syntax error or a value
//!    where a table belongs stops reading there.
//! 2. `Check` validates every value (type, unit, range, the keys of each wind and fault kind,
//!    the relations between fields and between faults) and reports every problem it finds, each
//!    at the value's place with its field path, in file order.

use std::fmt;
use std::ops::Bound::{self, Excluded, Included, Unbounded};
use std::ops::{Range, RangeBounds as _};
use std::path::{Path, PathBuf};

use serde::Deserialize;
use textfile::{FileError, Problem, Problems, Spanned, closest, locate};
use turbine::CoefficientKind;

use super::units::{Quantity, UnitError, parse_quantity};
use super::{
    ActuatorFault, ActuatorId, AeroSpec, Disturbances, FaultKind, FaultSpec, FaultWindow, GustSpec,
    MeanWind, NoiseSpec, Scenario, SensorFault, StochasticSpec, TurbulenceSpec, WindSpec,
};
use crate::sensors::{Dimension, SensorId};
use ScenarioErrorKind::{
    DuplicateName, InvalidValue, MissingKey, OutOfRange, Overlap, Syntax, UnknownKey, WrongType,
    WrongUnit,
};

/// The class of a problem of a [`ScenarioError`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ScenarioErrorKind {
    /// The file could not be read.
    Io,
    /// Neither a built-in scenario nor an existing file (see [`super::builtin::resolve`]).
    NotFound,
    /// The text is not valid TOML.
    Syntax,
    /// A key that the format does not know at that place.
    UnknownKey,
    /// A required key or table is absent.
    MissingKey,
    /// A value of the wrong TOML type (e.g. a boolean where a number is expected).
    WrongType,
    /// A unit string of the wrong quantity, an unknown unit, or a string that is not a number.
    WrongUnit,
    /// A number outside its allowed range, or a fault window past the end of the run.
    OutOfRange,
    /// A value outside its allowed set (e.g. an unknown fault kind or target) or otherwise
    /// inconsistent (e.g. wind-profile times that do not increase).
    InvalidValue,
    /// Two faults on the same signal with overlapping windows.
    Overlap,
    /// Two faults with the same name.
    DuplicateName,
}

/// Why a scenario cannot be used: every problem found, each with its class, displayed by the
/// workspace's renderer (per problem `{origin}:{line}:{column}: {field}: {message}`, the source
/// line and a caret under the place).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{error}")]
pub struct ScenarioError {
    /// The class of each problem of `error`, in the same order.
    pub kinds: Vec<ScenarioErrorKind>,
    /// The problems, in the order found (at least one).
    pub error: FileError,
}

impl ScenarioError {
    fn single(kind: ScenarioErrorKind, problem: Problem) -> Self {
        let error = FileError::single(problem);
        Self {
            kinds: vec![kind],
            error,
        }
    }

    /// An error reading the scenario file at `path`.
    pub fn io(path: &Path, error: &std::io::Error) -> Self {
        let error = FileError::unreadable(path.display().to_string(), error);
        let kinds = vec![ScenarioErrorKind::Io];
        Self { kinds, error }
    }

    /// `name` is neither one of `builtin_names` nor an existing file.
    pub fn unknown_scenario(name: &str, builtin_names: &[&str]) -> Self {
        let message = format!(
            "no built-in scenario or scenario file named `{name}` (built-in scenarios: {})",
            builtin_names.join(", ")
        );
        let close = closest(name, builtin_names.iter().copied());
        let problem = Problem::new(name, "", message).suggesting(close);
        Self::single(ScenarioErrorKind::NotFound, problem)
    }

    /// The class of the first problem.
    pub fn kind(&self) -> ScenarioErrorKind {
        let first = self.kinds.first().copied();
        first.unwrap_or(InvalidValue)
    }

    /// The 1-based line of the first problem; 0 when it has no place.
    pub fn line(&self) -> usize {
        let first = self.error.problems.first().and_then(|p| p.location);
        first.map_or(0, |l| l.line)
    }

    /// The 1-based column (in characters) of the first problem; 0 when it has no place.
    pub fn column(&self) -> usize {
        let first = self.error.problems.first().and_then(|p| p.location);
        first.map_or(0, |l| l.column)
    }
}

/// Reads the scenario file at `path`; relative aero table paths resolve against its folder.
pub fn load_scenario(path: &Path) -> Result<Scenario, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::io(path, &e))?;
    let base = path.parent().unwrap_or_else(|| Path::new(""));
    parse_scenario(&text, &path.display().to_string(), Some(base))
}

/// Parses and validates scenario TOML `text`. `origin` names it in errors (a file path, or
/// ``built-in scenario `thesis` ``) and gives the default `name` (its file stem); relative aero
/// table paths resolve against `base_dir` (the current directory when `None`).
pub fn parse_scenario(
    text: &str,
    origin: &str,
    base_dir: Option<&Path>,
) -> Result<Scenario, ScenarioError> {
    // Unknown keys are reported and left out, so that the values are checked too.
    let mut reading = Problems::new(text, origin);
    let file: Option<File> = reading.read_toml();
    let mut check = Check {
        problems: Problems::new(text, origin),
        kinds: Vec::new(),
        within: String::new(),
        misspelt_in: Vec::new(),
    };
    for problem in reading.as_slice() {
        check.read_problem(problem.clone());
    }
    let scenario = file.and_then(|file| check.scenario(&file, origin, base_dir));
    let kinds = check.kinds;
    match (check.problems.finish(), scenario) {
        (Ok(()), Some(scenario)) => Ok(Scenario {
            source_text: text.to_owned(),
            ..scenario
        }),
        (Err(mut error), _) => {
            // In file order (stable: problems at one place keep the order of the checks).
            let mut found: Vec<_> = kinds.into_iter().zip(error.problems).collect();
            found.sort_by_key(|(_, problem)| problem.location);
            let kinds;
            (kinds, error.problems) = found.into_iter().unzip();
            Err(ScenarioError { kinds, error })
        }
        // Not reached: a check that yields nothing reports why.
        (Ok(()), None) => {
            let problem = Problem::new(origin, "", "not a valid scenario");
            Err(ScenarioError::single(InvalidValue, problem))
        }
    }
}

/// A value as written. [`Check`] reads its type, so that a value of the wrong type is one
/// problem among the others, named by its field.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum Val {
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    /// An array, a table or a date-time.
    Other(toml::Value),
}

type V = Spanned<Val>;
type Opt = Option<V>;

/// A scenario file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: Opt,
    description: Opt,
    duration: Opt,
    seed: Opt,
    sample_time: Opt,
    plant_step: Opt,
    wind: Option<Spanned<WindFile>>,
    noise: Option<Spanned<NoiseFile>>,
    aero: Option<Spanned<AeroFile>>,
    disturbances: Option<Spanned<DisturbancesFile>>,
    stochastic: Option<Spanned<StochasticFile>>,
    #[serde(default)]
    faults: Vec<Spanned<FaultFile>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WindFile {
    kind: Opt,
    speed: Opt,
    before: Opt,
    after: Opt,
    at: Opt,
    points: Option<Spanned<Vec<Spanned<Vec<V>>>>>,
    shear_exponent: Opt,
    tower_shadow: Opt,
    turbulence: Option<Spanned<TurbulenceFile>>,
    gusts: Option<Spanned<GustsFile>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TurbulenceFile {
    intensity: Opt,
    length_scale: Opt,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GustsFile {
    count: Opt,
    amplitude: Option<Spanned<Vec<V>>>,
    duration: Option<Spanned<Vec<V>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NoiseFile {
    enabled: Opt,
    anemometer_bias: Opt,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AeroFile {
    model: Opt,
    table: Opt,
    quantity: Opt,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DisturbancesFile {
    preset: Opt,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StochasticFile {
    diffusion: Option<Spanned<Vec<V>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FaultFile {
    name: Opt,
    kind: Opt,
    target: Opt,
    start: Opt,
    end: Opt,
    ramp: Opt,
    value: Opt,
    gain: Opt,
    offset: Opt,
    rate: Opt,
    loss: Opt,
    natural_frequency: Opt,
    damping_ratio: Opt,
    efficiency: Opt,
}

impl WindFile {
    /// The keys that one wind kind takes and the others do not, with their values.
    fn kind_keys(&self) -> [(&'static str, Option<Range<usize>>); 5] {
        let span = |value: &Opt| value.as_ref().map(Spanned::span);
        [
            ("speed", span(&self.speed)),
            ("before", span(&self.before)),
            ("after", span(&self.after)),
            ("at", span(&self.at)),
            ("points", self.points.as_ref().map(Spanned::span)),
        ]
    }
}

impl FaultFile {
    /// `target` and the parameters, which some fault kinds take and others do not.
    fn kind_keys(&self) -> [(&'static str, Option<&V>); 9] {
        [
            ("target", self.target.as_ref()),
            ("value", self.value.as_ref()),
            ("gain", self.gain.as_ref()),
            ("offset", self.offset.as_ref()),
            ("rate", self.rate.as_ref()),
            ("loss", self.loss.as_ref()),
            ("natural_frequency", self.natural_frequency.as_ref()),
            ("damping_ratio", self.damping_ratio.as_ref()),
            ("efficiency", self.efficiency.as_ref()),
        ]
    }
}

/// Keys of the tables, for a hint when one is written at the top level.
const SECTIONS: [(&str, &[&str]); 5] = [
    ("wind", &WIND_KEYS),
    ("noise", &["enabled", "anemometer_bias"]),
    ("aero", &["model", "table", "quantity"]),
    ("disturbances", &["preset"]),
    ("stochastic", &["diffusion"]),
];
const WIND_KEYS: [&str; 10] = [
    "kind",
    "shear_exponent",
    "tower_shadow",
    "turbulence",
    "gusts",
    "speed",
    "before",
    "after",
    "at",
    "points",
];
/// Each wind kind with its own keys (added to the first five of [`WIND_KEYS`]).
const WIND_KINDS: [(&str, &[&str]); 3] = [
    ("constant", &["speed"]),
    ("step", &["before", "after", "at"]),
    ("profile", &["points"]),
];
const FAULT_COMMON_KEYS: [&str; 5] = ["name", "kind", "start", "end", "ramp"];
/// Each fault kind with its own keys: its target (`drivetrain_efficiency` takes none) and its
/// parameters.
const FAULT_KINDS: [(&str, &[&str]); 8] = [
    ("sensor_fixed", &["target", "value"]),
    ("sensor_gain", &["target", "gain"]),
    ("sensor_offset", &["target", "offset"]),
    ("sensor_drift", &["target", "rate"]),
    ("actuator_loss", &["target", "loss"]),
    ("actuator_offset", &["target", "offset"]),
    (
        "pitch_dynamics",
        &["target", "natural_frequency", "damping_ratio"],
    ),
    ("drivetrain_efficiency", &["efficiency"]),
];
const ACTUATORS: [ActuatorId; 4] = [
    ActuatorId::GeneratorTorque,
    ActuatorId::Pitch(1),
    ActuatorId::Pitch(2),
    ActuatorId::Pitch(3),
];
const PRESETS: [(&str, Disturbances); 3] = [
    ("none", Disturbances::None),
    ("thesis-7.3", Disturbances::Thesis73),
    ("thesis-7.4", Disturbances::Thesis74),
];

/// Allowed values: a closed, open or half-open interval, or a half-line.
type Interval = (Bound<f64>, Bound<f64>);

const fn closed(lo: f64, hi: f64) -> Interval {
    (Included(lo), Included(hi))
}

const fn open_closed(lo: f64, hi: f64) -> Interval {
    (Excluded(lo), Included(hi))
}

const POSITIVE: Interval = (Excluded(0.0), Unbounded);
const RATIO: Interval = closed(0.0, 1.0);
const DURATION_RANGE: Interval = open_closed(0.0, 1e6);
const SAMPLE_TIME_RANGE: Interval = open_closed(0.0, 1.0);
const WIND_SPEED_RANGE: Interval = open_closed(0.0, 50.0);

/// `"in (0, 50] m/s"`, `"> 0 m"` or `"≥ 0 s"`.
fn describe(range: Interval, unit: &str) -> String {
    let (open, lo) = match range.0 {
        Included(lo) => ("[", lo),
        Excluded(lo) => ("(", lo),
        Unbounded => ("(", f64::NEG_INFINITY),
    };
    let (lo, op) = (Num(lo), if open == "(" { ">" } else { "≥" });
    match range.1 {
        Unbounded => format!("{op} {lo}{unit}"),
        Included(hi) => format!("in {open}{lo}, {}]{unit}", Num(hi)),
        Excluded(hi) => format!("in {open}{lo}, {}){unit}", Num(hi)),
    }
}

/// The plausible range of a fixed value of `dimension` (e.g. a stuck sensor), in its canonical
/// unit; an offset may be up to its width either way.
fn plausible(dimension: Dimension) -> (f64, f64) {
    match dimension {
        Dimension::Speed => (0.0, 60.0),
        Dimension::AngularSpeed => (-10.0, 500.0),
        Dimension::Angle => (-90.0, 180.0),
        Dimension::Torque => (-1e5, 1e5),
        Dimension::Power => (-1e7, 1e7),
        Dimension::Ratio | Dimension::Time | Dimension::Frequency => {
            (f64::NEG_INFINITY, f64::INFINITY)
        }
    }
}

/// A signal faults act on; two faults on one signal must not overlap in time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Signal {
    Sensor(SensorId),
    Actuator(ActuatorId),
    DriveTrain,
}

impl Signal {
    fn describe(self) -> String {
        match self {
            Self::Sensor(sensor) => format!("sensor `{}`", sensor.name()),
            Self::Actuator(ActuatorId::GeneratorTorque) => {
                "the generator-torque actuator".to_owned()
            }
            Self::Actuator(actuator) => format!("pitch actuator `{}`", actuator.name()),
            Self::DriveTrain => "the drive train".to_owned(),
        }
    }
}

/// The TOML type of a value with an article, for messages.
fn type_name(value: &Val) -> &'static str {
    match value {
        Val::Str(_) => "a string",
        Val::Int(_) => "an integer",
        Val::Float(_) => "a float",
        Val::Bool(_) => "a boolean",
        Val::Other(toml::Value::Array(_)) => "an array",
        Val::Other(toml::Value::Datetime(_)) => "a date-time",
        Val::Other(_) => "a table",
    }
}

/// Quoted, comma-separated list for messages.
fn list(items: &[&str]) -> String {
    let items: Vec<String> = items.iter().map(|s| format!("`{s}`")).collect();
    items.join(", ")
}

/// `parent.key`, or `key` at the top level.
fn path(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_owned()
    } else {
        format!("{parent}.{key}")
    }
}

fn on_sensor(sensor: SensorId, mode: SensorFault) -> FaultKind {
    FaultKind::Sensor { sensor, mode }
}

fn on_actuator(actuator: ActuatorId, mode: ActuatorFault) -> FaultKind {
    FaultKind::Actuator { actuator, mode }
}

/// A number for messages: at most 9 significant digits, no trailing zeros (`55.5555556`, `4400`).
#[derive(Debug, Clone, Copy)]
struct Num(f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        if !x.is_finite() || x == 0.0 {
            return write!(f, "{x}");
        }
        let magnitude = x.abs().log10().floor();
        if !(-6.0..15.0).contains(&magnitude) {
            return write!(f, "{x:e}");
        }
        let decimals = (8.0 - magnitude).max(0.0) as usize;
        let text = format!("{x:.decimals$}");
        let text = if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.')
        } else {
            &text
        };
        f.write_str(text)
    }
}

/// A table being checked: its place and its field path (empty at the top level).
type Table<'a> = (&'a Range<usize>, &'a str);

/// A required quantity of a table: its value, key, quantity and allowed range.
type Spec<'a> = (Option<&'a V>, &'a str, (Quantity, Interval));

/// A fault that passed its own checks, for the checks across faults.
struct Read {
    spec: FaultSpec,
    signal: Signal,
    start_span: Range<usize>,
}

/// The validation pass: each check reports what is wrong and yields `None`, and checking goes
/// on with the next value.
struct Check<'t> {
    problems: Problems<'t>,
    kinds: Vec<ScenarioErrorKind>,
    /// ``" (fault `name`)"`` while a fault is checked, added to its problems.
    within: String,
    /// The tables with an unknown key: a missing key there is not reported (it is most
    /// likely the unknown one, misspelt).
    misspelt_in: Vec<String>,
}

impl Check<'_> {
    /// A problem of `field` at `span` (while a fault is checked, naming it); yields nothing.
    fn report<T>(
        &mut self,
        span: Range<usize>,
        kind: ScenarioErrorKind,
        field: &str,
        message: impl Into<String>,
    ) -> Option<T> {
        self.problems.at(span, field, message.into() + &self.within);
        self.kinds.push(kind);
        None
    }

    /// A problem of reading the text, classed, with the scenario's own hints.
    fn read_problem(&mut self, mut problem: Problem) {
        let kind = if problem.message.starts_with("unknown key") {
            let key = problem.field.clone();
            let table = key.rsplit_once('.').map_or("", |(table, _)| table);
            self.misspelt_in.push(table.to_owned());
            let key = key.as_str();
            if key == "fault" {
                problem
                    .message
                    .push_str("; faults are written `[[faults]]`");
            } else if let Some((section, _)) = SECTIONS.iter().find(|(_, k)| k.contains(&key)) {
                let hint = format!("; `{key}` belongs in the [{section}] table");
                problem.message.push_str(&hint);
                problem.suggestion = None;
            }
            UnknownKey
        } else if problem.message.starts_with("not valid TOML") {
            // Name the key of the line, and show how to quote a value with a unit.
            if let Some(excerpt) = &problem.excerpt {
                let key = excerpt.text.split_once('=').map(|(k, _)| k.trim());
                let key = key.filter(|k| !k.is_empty() && !k.starts_with(['[', '#']));
                if let (Some(key), true) = (key, problem.message.contains("must be quoted")) {
                    let value = excerpt.text.chars().skip(excerpt.caret_offset);
                    let value: String = value.take(excerpt.caret_width).collect();
                    let value = value.trim();
                    let hint =
                        format!("; to give a value with a unit, quote it: `{key} = \"{value}\"`");
                    problem.message.push_str(&hint);
                }
                problem.field = key.unwrap_or_default().to_owned();
            }
            Syntax
        } else {
            WrongType
        };
        self.problems.push(problem);
        self.kinds.push(kind);
    }

    /// A problem at `value`.
    fn at<T>(
        &mut self,
        value: &V,
        kind: ScenarioErrorKind,
        field: &str,
        message: impl Into<String>,
    ) -> Option<T> {
        self.report(value.span(), kind, field, message)
    }

    /// `value`, or a problem at `table` that lacks `key`.
    fn required<'v, T>(&mut self, value: Option<&'v T>, table: Table, key: &str) -> Option<&'v T> {
        if value.is_none() && !self.misspelt_in.iter().any(|t| t == table.1) {
            let message = format!("missing required key `{key}`");
            self.report::<()>(table.0.clone(), MissingKey, table.1, message);
        }
        value
    }

    fn wrong_type<T>(&mut self, value: &V, field: &str, expected: &str) -> Option<T> {
        let message = format!("must be {expected}, found {}", type_name(value.get_ref()));
        self.at(value, WrongType, field, message)
    }

    fn string<'v>(&mut self, value: &'v V, field: &str) -> Option<&'v str> {
        match value.get_ref() {
            Val::Str(s) => Some(s),
            _ => self.wrong_type(value, field, "a string"),
        }
    }

    fn non_empty<'v>(&mut self, value: &'v V, field: &str) -> Option<&'v str> {
        let s = self.string(value, field)?;
        if s.trim().is_empty() {
            let message = "must not be empty";
            return self.at(value, InvalidValue, field, message);
        }
        Some(s)
    }

    /// One of `names`, else a problem with a did-you-mean; `what` describes them.
    fn one_of<'n>(
        &mut self,
        value: &V,
        field: &str,
        names: &[&'n str],
        what: Option<&str>,
    ) -> Option<&'n str> {
        let given = self.string(value, field)?;
        if let Some(name) = names.iter().find(|n| **n == given) {
            return Some(name);
        }
        let (names_list, within) = (list(names), &self.within);
        let message = match what {
            Some(what) => format!("must be {what}: one of {names_list}, found `{given}`{within}"),
            None => format!("must be one of {names_list}, found `{given}`{within}"),
        };
        let problem = Problem::new("", field, message)
            .located(self.problems.text(), &value.span())
            .suggesting(closest(given, names.iter().copied()));
        self.problems.push(problem);
        self.kinds.push(InvalidValue);
        None
    }

    fn boolean(&mut self, value: Option<&V>, field: &str, default: bool) -> Option<bool> {
        match value {
            None => Some(default),
            Some(v) => match v.get_ref() {
                Val::Bool(b) => Some(*b),
                _ => self.wrong_type(v, field, "a boolean (true or false)"),
            },
        }
    }

    /// An integer in `[0, max]`.
    fn count(&mut self, value: &V, field: &str, max: u64) -> Option<u64> {
        let Val::Int(n) = value.get_ref() else {
            return self.wrong_type(value, field, "an integer");
        };
        match u64::try_from(*n) {
            Ok(count) if count <= max => Some(count),
            _ => {
                let message = format!("must be in [0, {max}], found {n}");
                self.at(value, OutOfRange, field, message)
            }
        }
    }

    /// The `N` values of an array.
    fn items<'v, const N: usize>(
        &mut self,
        value: &'v Spanned<Vec<V>>,
        field: &str,
    ) -> Option<&'v [V; N]> {
        let items = value.get_ref().as_slice();
        if let Ok(items) = items.try_into() {
            return Some(items);
        }
        let message = format!("must hold {N} values, found {}", items.len());
        self.report(value.span(), WrongType, field, message)
    }

    /// A number in `quantity`'s canonical unit, or a `"<number> <unit>"` string; a plain number
    /// only when `quantity` is `None`.
    fn quantity(&mut self, value: &V, field: &str, quantity: Option<Quantity>) -> Option<f64> {
        let x = match (value.get_ref(), quantity) {
            (Val::Int(n), _) => *n as f64,
            (Val::Float(x), _) => *x,
            (Val::Str(text), Some(quantity)) => match parse_quantity(text, quantity) {
                Ok(x) => x,
                Err(error) => {
                    let mut message =
                        format!("must be {}, found {}", quantity.describe(), error.found());
                    if matches!(error, UnitError::NotANumber { .. }) {
                        let unit = quantity.canonical_unit();
                        let example = quantity.example();
                        let hint =
                            format!("; write a number in {unit} or a string such as \"{example}\"");
                        message.push_str(&hint);
                    }
                    return self.at(value, WrongUnit, field, message);
                }
            },
            (_, None) => return self.wrong_type(value, field, "a number"),
            (_, Some(quantity)) => {
                let example = quantity.example();
                let expected = match quantity {
                    Quantity::Ratio => {
                        format!("a ratio (a number, or a string such as \"{example}\")")
                    }
                    _ => format!(
                        "{} (a number in {}, or a string such as \"{example}\")",
                        quantity.noun(),
                        quantity.canonical_unit()
                    ),
                };
                return self.wrong_type(value, field, &expected);
            }
        };
        if x.is_finite() {
            return Some(x);
        }
        let message = "must be a finite number";
        self.at(value, OutOfRange, field, message)
    }

    /// A quantity (a plain number when `None`) in `range`.
    fn ranged(
        &mut self,
        value: &V,
        field: &str,
        quantity: Option<Quantity>,
        range: Interval,
    ) -> Option<f64> {
        let x = self.quantity(value, field, quantity)?;
        if range.contains(&x) {
            return Some(x);
        }
        let unit = quantity.map(Quantity::unit_suffix).unwrap_or_default();
        let message = format!("must be {}, found {}{unit}", describe(range, &unit), Num(x));
        self.at(value, OutOfRange, field, message)
    }

    /// An optional quantity in `range`, `default` when absent.
    fn optional(
        &mut self,
        value: Option<&V>,
        field: &str,
        quantity: Option<Quantity>,
        range: Interval,
        default: f64,
    ) -> Option<f64> {
        value.map_or(Some(default), |v| self.ranged(v, field, quantity, range))
    }

    /// The required quantities of `table`, each with its key, quantity and range.
    fn quantities(&mut self, table: Table, specs: &[Spec]) -> Option<Vec<f64>> {
        let mut values = Vec::with_capacity(specs.len());
        for &(value, key, (quantity, range)) in specs {
            let value = self.required(value, table, key);
            let field = path(table.1, key);
            values.push(value.and_then(|v| self.ranged(v, &field, Some(quantity), range)));
        }
        values.into_iter().collect()
    }

    /// [`Check::quantities`] of a fixed number.
    fn values<const N: usize>(&mut self, table: Table, specs: [Spec; N]) -> Option<[f64; N]> {
        self.quantities(table, &specs)?.try_into().ok()
    }

    /// A `[min, max]` pair of quantities, each in `range`, with `min ≤ max`.
    fn pair(
        &mut self,
        value: &Spanned<Vec<V>>,
        field: &str,
        quantity: Quantity,
        range: Interval,
    ) -> Option<(f64, f64)> {
        let [lo, hi] = self.items(value, field)?;
        let min = self.ranged(lo, &format!("{field}[1]"), Some(quantity), range);
        let max = self.ranged(hi, &format!("{field}[2]"), Some(quantity), range);
        let (min, max) = (min?, max?);
        if min > max {
            let unit = quantity.unit_suffix();
            let (min, max) = (Num(min), Num(max));
            let message =
                format!("must be [min, max] with min ≤ max, found [{min}{unit}, {max}{unit}]");
            return self.report(value.span(), InvalidValue, field, message);
        }
        Some((min, max))
    }

    /// Reports each key of `keys` present but not `allowed` in `table` for the chosen kind,
    /// explained by `owner` (which kinds take it).
    fn kind_keys(
        &mut self,
        keys: &[(&str, Option<Range<usize>>)],
        (table, context): (&str, &str),
        allowed: &[&str],
        owner: &dyn Fn(&str) -> String,
    ) {
        for (key, span) in keys {
            let Some(span) = span.clone().filter(|_| !allowed.contains(key)) else {
                continue;
            };
            let message = format!(
                "unknown key `{key}` {context} (expected one of: {}); {}",
                list(allowed),
                owner(key)
            );
            let field = path(table, key);
            self.report::<()>(span, UnknownKey, &field, message);
        }
    }

    fn scenario(&mut self, file: &File, origin: &str, base_dir: Option<&Path>) -> Option<Scenario> {
        let name = match &file.name {
            Some(v) => self.non_empty(v, "name").map(str::to_owned),
            None => Some(Path::new(origin).file_stem().map_or_else(
                || "scenario".to_owned(),
                |s| s.to_string_lossy().into_owned(),
            )),
        };
        let description = match &file.description {
            Some(v) => self.string(v, "description").map(str::to_owned),
            None => Some(String::new()),
        };
        let time = Quantity::Time;
        let root = (&(0..0), "");
        let duration = self.values(
            root,
            [(file.duration.as_ref(), "duration", (time, DURATION_RANGE))],
        );
        let duration_s = duration.map(|[d]| d);
        let seed = file
            .seed
            .as_ref()
            .map_or(Some(1), |v| self.count(v, "seed", u64::MAX));
        let sample_time = file.sample_time.as_ref();
        let sample_time_s = self.optional(
            sample_time,
            "sample_time",
            Some(time),
            SAMPLE_TIME_RANGE,
            0.01,
        );
        let step_range = open_closed(0.0, sample_time_s.unwrap_or(1.0));
        let plant_step = file.plant_step.as_ref();
        let plant_step_s = self.optional(plant_step, "plant_step", Some(time), step_range, 0.001);
        if let (Some(sample), Some(step)) = (sample_time_s, plant_step_s) {
            let ratio = sample / step;
            if (ratio - ratio.round()).abs() > 1e-9 * ratio {
                let at = plant_step.or(sample_time).map_or(0..0, Spanned::span);
                let message = format!(
                    "`sample_time` ({} s) must be an integer multiple of `plant_step` ({} s), \
                     found a ratio of {}",
                    Num(sample),
                    Num(step),
                    Num(ratio)
                );
                self.report::<()>(at, InvalidValue, "plant_step", message);
            }
        }
        let wind = match &file.wind {
            Some(wind) => self.wind(wind, duration_s),
            None if self.misspelt_in.iter().any(String::is_empty) => None,
            None => {
                let message = "missing required table `[wind]`";
                self.report(0..0, MissingKey, "wind", message)
            }
        };
        let noise = match &file.noise {
            Some(noise) => {
                let n = noise.get_ref();
                let enabled = self.boolean(n.enabled.as_ref(), "noise.enabled", true);
                let bias = n.anemometer_bias.as_ref();
                let range = closed(-20.0, 20.0);
                let field = "noise.anemometer_bias";
                let bias = self.optional(bias, field, Some(Quantity::Speed), range, 1.5);
                enabled.zip(bias)
            }
            None => Some((true, 1.5)),
        };
        let aero = match &file.aero {
            Some(aero) => self.aero(aero, base_dir),
            None => Some(AeroSpec::Analytic),
        };
        let disturbances = match &file.disturbances {
            Some(d) => {
                let names = PRESETS.map(|(name, _)| name);
                let preset = self.required(
                    d.get_ref().preset.as_ref(),
                    (&d.span(), "disturbances"),
                    "preset",
                );
                let preset =
                    preset.and_then(|v| self.one_of(v, "disturbances.preset", &names, None));
                let preset = preset.and_then(|name| PRESETS.iter().find(|(n, _)| *n == name));
                preset.map(|(_, preset)| *preset)
            }
            None => Some(Disturbances::None),
        };
        let stochastic = match &file.stochastic {
            Some(s) => self.stochastic(s).map(Some),
            None => Some(None),
        };
        let faults = self.faults(&file.faults, duration_s);
        let (enabled, anemometer_bias_m_s) = noise?;
        Some(Scenario {
            name: name?,
            description: description?,
            duration_s: duration_s?,
            seed: seed?,
            sample_time_s: sample_time_s?,
            plant_step_s: plant_step_s?,
            wind: wind?,
            noise: NoiseSpec {
                enabled,
                anemometer_bias_m_s,
            },
            aero: aero?,
            disturbances: disturbances?,
            stochastic: stochastic?,
            faults: faults?,
            source_text: String::new(),
        })
    }

    fn wind(&mut self, wind: &Spanned<WindFile>, duration_s: Option<f64>) -> Option<WindSpec> {
        let (w, span) = (wind.get_ref(), &wind.span());
        let table = (span, "wind");
        let names = WIND_KINDS.map(|(name, _)| name);
        let kind = self.required(w.kind.as_ref(), table, "kind");
        let kind = kind.and_then(|v| self.one_of(v, "wind.kind", &names, None));
        let speed = (Quantity::Speed, WIND_SPEED_RANGE);
        let mean = kind.and_then(|kind| {
            let own = WIND_KINDS
                .iter()
                .find(|(n, _)| *n == kind)
                .map_or(&[][..], |k| k.1);
            let allowed: Vec<&str> = WIND_KEYS[..5].iter().chain(own).copied().collect();
            let owner = |key: &str| {
                let other = WIND_KINDS.iter().find(|(_, keys)| keys.contains(&key));
                format!(
                    "`{key}` is used by wind kind `{}`",
                    other.map_or("", |k| k.0)
                )
            };
            let context = format!("in [wind] for wind kind `{kind}`");
            self.kind_keys(&w.kind_keys(), ("wind", &context), &allowed, &owner);
            match kind {
                "constant" => {
                    let [speed_m_s] = self.values(table, [(w.speed.as_ref(), "speed", speed)])?;
                    Some(MeanWind::Constant { speed_m_s })
                }
                "step" => {
                    let at = closed(0.0, duration_s.unwrap_or(f64::INFINITY));
                    let [before_m_s, after_m_s, at_s] = self.values(
                        table,
                        [
                            (w.before.as_ref(), "before", speed),
                            (w.after.as_ref(), "after", speed),
                            (w.at.as_ref(), "at", (Quantity::Time, at)),
                        ],
                    )?;
                    Some(MeanWind::Step {
                        before_m_s,
                        after_m_s,
                        at_s,
                    })
                }
                _ => {
                    let points = self.required(w.points.as_ref(), table, "points")?;
                    let points = self.profile(points)?;
                    Some(MeanWind::Profile { points })
                }
            }
        });
        let shear = w.shear_exponent.as_ref();
        let shear_range = (Included(0.0), Excluded(1.0));
        let shear_exponent = self.optional(shear, "wind.shear_exponent", None, shear_range, 0.1);
        let tower_shadow = self.boolean(w.tower_shadow.as_ref(), "wind.tower_shadow", true);
        let turbulence = match &w.turbulence {
            Some(t) => {
                let (span, t) = (t.span(), t.get_ref());
                let values = self.values(
                    (&span, "wind.turbulence"),
                    [
                        (t.intensity.as_ref(), "intensity", (Quantity::Ratio, RATIO)),
                        (
                            t.length_scale.as_ref(),
                            "length_scale",
                            (Quantity::Length, POSITIVE),
                        ),
                    ],
                );
                values.map(|[intensity, length_scale_m]| {
                    Some(TurbulenceSpec {
                        intensity,
                        length_scale_m,
                    })
                })
            }
            None => Some(None),
        };
        let gusts = match &w.gusts {
            Some(g) => self.gusts(g).map(Some),
            None => Some(None),
        };
        Some(WindSpec {
            mean: mean?,
            turbulence: turbulence?,
            gusts: gusts?,
            shear_exponent: shear_exponent?,
            tower_shadow: tower_shadow?,
        })
    }

    /// The `[time, speed]` points of a wind profile.
    fn profile(&mut self, value: &Spanned<Vec<Spanned<Vec<V>>>>) -> Option<Vec<(f64, f64)>> {
        let (field, items) = ("wind.points", value.get_ref());
        if items.is_empty() {
            let message = "must hold at least one [time, speed] point";
            return self.report(value.span(), InvalidValue, field, message);
        }
        let mut points = Vec::with_capacity(items.len());
        let mut previous: Option<f64> = None;
        for (i, item) in items.iter().enumerate() {
            let point = format!("{field}[{}]", i + 1);
            let Some([t, v]) = self.items(item, &point) else {
                continue;
            };
            let time = self.quantity(t, &format!("{point}[1]"), Some(Quantity::Time));
            let message = match (time, previous) {
                (Some(time), _) if i == 0 && time != 0.0 => {
                    format!("the first point must be at time 0 s, found {} s", Num(time))
                }
                (Some(time), Some(before)) if time <= before => format!(
                    "times must strictly increase: this point is at {} s, after a point at {} s",
                    Num(time),
                    Num(before)
                ),
                _ => String::new(),
            };
            previous = time.or(previous);
            let time = if message.is_empty() {
                time
            } else {
                self.at(t, InvalidValue, &point, message)
            };
            let speed = Some(Quantity::Speed);
            let speed = self.ranged(v, &format!("{point}[2]"), speed, WIND_SPEED_RANGE);
            points.extend(time.zip(speed));
        }
        (points.len() == items.len()).then_some(points)
    }

    fn gusts(&mut self, gusts: &Spanned<GustsFile>) -> Option<GustSpec> {
        let (g, span) = (gusts.get_ref(), &gusts.span());
        let table = (span, "wind.gusts");
        let count = self.required(g.count.as_ref(), table, "count");
        let count = count.and_then(|v| self.count(v, "wind.gusts.count", 1000));
        let amplitude = self.required(g.amplitude.as_ref(), table, "amplitude");
        let amplitude = amplitude.and_then(|v| {
            self.pair(
                v,
                "wind.gusts.amplitude",
                Quantity::Speed,
                closed(0.0, 30.0),
            )
        });
        let duration = self.required(g.duration.as_ref(), table, "duration");
        let duration =
            duration.and_then(|v| self.pair(v, "wind.gusts.duration", Quantity::Time, POSITIVE));
        Some(GustSpec {
            count: u32::try_from(count?).ok()?,
            amplitude_m_s: amplitude?,
            duration_s: duration?,
        })
    }

    fn aero(&mut self, aero: &Spanned<AeroFile>, base_dir: Option<&Path>) -> Option<AeroSpec> {
        let a = aero.get_ref();
        let names = ["analytic", "table"];
        let model = match &a.model {
            Some(v) => Some(self.one_of(v, "aero.model", &names, None)?),
            None => None,
        };
        let table = match (model, &a.table, &a.quantity) {
            (Some("analytic"), Some(t), _) => {
                let message = "cannot be combined with `aero.model = \"analytic\"`".to_owned();
                return self.at(t, InvalidValue, "aero.table", message);
            }
            (Some("table"), None, _) => {
                let message =
                    "`aero.model = \"table\"` needs the key `table` (path of the CSV file)";
                return self.report(aero.span(), MissingKey, "aero", message);
            }
            (_, None, Some(q)) => {
                let message = "applies only to a table; add `table = \"<file>.csv\"`".to_owned();
                return self.at(q, InvalidValue, "aero.quantity", message);
            }
            (_, None, None) => return Some(AeroSpec::Analytic),
            (_, Some(t), _) => t,
        };
        let kind = match &a.quantity {
            Some(q) => match self
                .string(q, "aero.quantity")?
                .to_ascii_lowercase()
                .as_str()
            {
                "cq" => Some(CoefficientKind::Cq),
                "cp" => Some(CoefficientKind::Cp),
                other => {
                    let message = format!("must be `cq` or `cp`, found `{other}`");
                    return self.at(q, InvalidValue, "aero.quantity", message);
                }
            },
            None => None,
        };
        let given = PathBuf::from(self.non_empty(table, "aero.table")?);
        let path = match base_dir {
            Some(dir) if given.is_relative() => dir.join(&given),
            _ => given,
        };
        if !path.is_file() {
            let message = format!("no such file `{}`", path.display());
            return self.at(table, InvalidValue, "aero.table", message);
        }
        Some(AeroSpec::Table { path, kind })
    }

    fn stochastic(&mut self, stochastic: &Spanned<StochasticFile>) -> Option<StochasticSpec> {
        let field = "stochastic.diffusion";
        let table = (&stochastic.span(), "stochastic");
        let value = self.required(stochastic.get_ref().diffusion.as_ref(), table, "diffusion")?;
        let mut diffusion = [0.0; 3];
        let mut valid = true;
        let items: &[V; 3] = self.items(value, field)?;
        for (i, (slot, item)) in diffusion.iter_mut().zip(items).enumerate() {
            match self.ranged(item, &format!("{field}[{}]", i + 1), None, RATIO) {
                Some(x) => *slot = x,
                None => valid = false,
            }
        }
        valid.then_some(StochasticSpec { diffusion })
    }

    fn faults(
        &mut self,
        faults: &[Spanned<FaultFile>],
        duration_s: Option<f64>,
    ) -> Option<Vec<FaultSpec>> {
        let mut read: Vec<Option<Read>> = Vec::with_capacity(faults.len());
        let mut names: Vec<(&str, usize)> = Vec::new();
        for (index, fault) in faults.iter().enumerate() {
            let table = format!("faults[{}]", index + 1);
            let (f, span) = (fault.get_ref(), fault.span());
            let name_field = path(&table, "name");
            let name = self.required(f.name.as_ref(), (&span, table.as_str()), "name");
            let name = name.and_then(|v| Some((self.non_empty(v, &name_field)?, v.span())));
            let label = name.as_ref().map(|(name, _)| format!(" (fault `{name}`)"));
            let name = name.and_then(|(name, at)| {
                let line = locate(self.problems.text(), at.start).line;
                let Some((_, first)) = names.iter().find(|(n, _)| *n == name) else {
                    names.push((name, line));
                    return Some(name);
                };
                let message = format!(
                    "duplicate fault `name` `{name}`: {table} uses the name of the fault on line \
                     {first}; fault names must be unique"
                );
                self.report(at, DuplicateName, &name_field, message)
            });
            self.within = label.unwrap_or_default();
            read.push(self.fault(f, (&span, table.as_str()), name, duration_s));
            self.within.clear();
        }
        for (j, second) in read.iter().enumerate() {
            let Some(b) = second else { continue };
            let mut earlier = read.iter().take(j).flatten();
            let overlapping =
                |a: &&Read| a.signal == b.signal && a.spec.window.overlaps(&b.spec.window);
            let Some(a) = earlier.find(overlapping) else {
                continue;
            };
            let line = names
                .iter()
                .find(|(n, _)| *n == a.spec.name)
                .map_or(0, |(_, l)| *l);
            let (wa, wb) = (&a.spec.window, &b.spec.window);
            let message = format!(
                "the window (`start`–`end`) of fault `{}` ({}–{} s) overlaps fault `{}` ({}–{} s, \
                 line {line}) on {}; faults on one signal must not overlap",
                b.spec.name,
                Num(wb.start_s),
                Num(wb.end_s),
                a.spec.name,
                Num(wa.start_s),
                Num(wa.end_s),
                b.signal.describe()
            );
            let field = format!("faults[{}].start", j + 1);
            self.report::<()>(b.start_span.clone(), Overlap, &field, message);
        }
        read.into_iter().map(|f| f.map(|f| f.spec)).collect()
    }

    /// The fault `name` (already checked) of `table`.
    fn fault(
        &mut self,
        f: &FaultFile,
        table: Table,
        name: Option<&str>,
        duration_s: Option<f64>,
    ) -> Option<Read> {
        let kinds = FAULT_KINDS.map(|(kind, _)| kind);
        let kind = self.required(f.kind.as_ref(), table, "kind");
        let kind = kind.and_then(|v| self.one_of(v, &path(table.1, "kind"), &kinds, None));
        let kind = kind.and_then(|kind| FAULT_KINDS.iter().find(|(name, _)| *name == kind));
        let signal = kind.and_then(|&(kind, own)| {
            let allowed: Vec<&str> = FAULT_COMMON_KEYS.iter().chain(own).copied().collect();
            let takes: Vec<&str> = own.iter().filter(|p| **p != "target").copied().collect();
            let owner = |key: &str| {
                if key == "target" {
                    return format!("kind `{kind}` acts on the drive train and takes no target");
                }
                let owners: Vec<&str> = FAULT_KINDS
                    .iter()
                    .filter(|(_, keys)| keys.contains(&key))
                    .map(|(name, _)| *name)
                    .collect();
                format!(
                    "`{key}` is a parameter of kind {}; kind `{kind}` takes {}",
                    list(&owners),
                    list(&takes)
                )
            };
            let context = format!("for kind `{kind}`");
            let keys = f
                .kind_keys()
                .map(|(key, value)| (key, value.map(Spanned::span)));
            self.kind_keys(&keys, (table.1, &context), &allowed, &owner);
            self.target(f, table, kind)
        });

        // The window.
        let time = Quantity::Time;
        let field = |key: &str| path(table.1, key);
        let start = self.required(f.start.as_ref(), table, "start");
        let start_range = (Included(0.0), Unbounded);
        let start_s = start.and_then(|v| self.ranged(v, &field("start"), Some(time), start_range));
        let end = self.required(f.end.as_ref(), table, "end");
        let end_s = end.and_then(|v| {
            let end_s = self.quantity(v, &field("end"), Some(time))?;
            let message = match (start_s, duration_s) {
                (Some(start_s), _) if end_s <= start_s => {
                    format!(
                        "must be after `start` ({} s), found {} s",
                        Num(start_s),
                        Num(end_s)
                    )
                }
                (_, Some(duration_s)) if end_s > duration_s => format!(
                    "{} s is after the end of the run (`duration` = {} s); the window must end by \
                     then",
                    Num(end_s),
                    Num(duration_s)
                ),
                _ => return Some(end_s),
            };
            self.at(v, OutOfRange, &field("end"), message)
        });
        let window = start_s.zip(end_s).and_then(|(start_s, end_s)| {
            let half = (end_s - start_s) / 2.0;
            let ramp_s = match &f.ramp {
                Some(v) => {
                    let x = self.quantity(v, &field("ramp"), Some(time))?;
                    if !(0.0..=half).contains(&x) {
                        let message = format!(
                            "must be in [0, {}] s (at most half the window), found {} s",
                            Num(half),
                            Num(x)
                        );
                        return self.at(v, OutOfRange, &field("ramp"), message);
                    }
                    x
                }
                None => 0.0,
            };
            Some(FaultWindow {
                start_s,
                end_s,
                ramp_s,
            })
        });

        // The parameters, with the unit of the signal.
        let (kind, signal) = (kind?, signal?);
        let d = match signal {
            Signal::Sensor(sensor) => sensor.dimension(),
            Signal::Actuator(ActuatorId::GeneratorTorque) => Dimension::Torque,
            Signal::Actuator(ActuatorId::Pitch(_)) => Dimension::Angle,
            Signal::DriveTrain => Dimension::Ratio,
        };
        let (lo, hi) = plausible(d);
        let (w, ratio) = (hi - lo, Quantity::Ratio);
        let given = f.kind_keys();
        let specs: Vec<Spec> = (kind.1.iter().filter(|key| **key != "target"))
            .map(|&key| {
                let value = given.iter().find(|(k, _)| *k == key).and_then(|(_, v)| *v);
                let spec = match key {
                    "value" => (d.into(), closed(lo, hi)),
                    "gain" => (ratio, open_closed(0.0, 10.0)),
                    "offset" => (d.into(), closed(-w, w)),
                    "rate" => (Quantity::Rate(d), (Unbounded, Unbounded)),
                    "loss" => (ratio, RATIO),
                    "natural_frequency" => (Quantity::Frequency, open_closed(0.0, 100.0)),
                    "damping_ratio" => (ratio, open_closed(0.0, 5.0)),
                    _ => (ratio, open_closed(0.0, 1.0)),
                };
                (value, key, spec)
            })
            .collect();
        let values = self.quantities(table, &specs)?;
        let fault_kind = match (kind.0, signal, values.as_slice()) {
            ("sensor_fixed", Signal::Sensor(s), &[x]) => on_sensor(s, SensorFault::FixedValue(x)),
            ("sensor_gain", Signal::Sensor(s), &[x]) => on_sensor(s, SensorFault::Gain(x)),
            ("sensor_offset", Signal::Sensor(s), &[x]) => on_sensor(s, SensorFault::Offset(x)),
            ("sensor_drift", Signal::Sensor(s), &[rate_per_s]) => {
                on_sensor(s, SensorFault::Drift { rate_per_s })
            }
            ("actuator_loss", Signal::Actuator(a), &[loss]) => {
                on_actuator(a, ActuatorFault::LossOfEffectiveness { loss })
            }
            ("actuator_offset", Signal::Actuator(a), &[x]) => {
                on_actuator(a, ActuatorFault::Offset(x))
            }
            (
                "pitch_dynamics",
                Signal::Actuator(ActuatorId::Pitch(blade)),
                &[frequency, damping],
            ) => FaultKind::PitchDynamics {
                blade,
                natural_frequency_rad_s: frequency,
                damping_ratio: damping,
            },
            (_, _, &[efficiency]) => FaultKind::DriveTrainEfficiency { efficiency },
            _ => return None,
        };
        let window = window?;
        if let (
            FaultKind::Sensor {
                mode: SensorFault::Drift { rate_per_s },
                ..
            },
            Some(rate),
        ) = (fault_kind, &f.rate)
        {
            let limit = w / (window.end_s - window.start_s);
            if rate_per_s.abs() > limit {
                let unit = Quantity::Rate(d).canonical_unit();
                let message = format!(
                    "must be in [-{limit}, {limit}] {unit} (the drift over the window must stay \
                     within ±{} {}), found {} {unit}",
                    Num(w),
                    Quantity::from(d).canonical_unit(),
                    Num(rate_per_s),
                    limit = Num(limit),
                );
                return self.at(rate, OutOfRange, &field("rate"), message);
            }
        }
        let (name, start_span) = (name?.to_owned(), start?.span());
        Some(Read {
            spec: FaultSpec {
                name,
                window,
                kind: fault_kind,
            },
            signal,
            start_span,
        })
    }

    /// The signal a fault of `kind` acts on, from its `target`.
    fn target(&mut self, f: &FaultFile, table: Table, kind: &str) -> Option<Signal> {
        let sensors = SensorId::ALL.map(SensorId::name);
        let actuators = ACTUATORS.map(ActuatorId::name);
        let (valid, what): (&[&str], &str) = match kind {
            "drivetrain_efficiency" => return Some(Signal::DriveTrain),
            "pitch_dynamics" => (&actuators[1..], "a pitch actuator"),
            _ if kind.starts_with("sensor") => (&sensors, "a sensor"),
            _ => (&actuators, "an actuator"),
        };
        let value = self.required(f.target.as_ref(), table, "target")?;
        let expected = format!("{what} for kind `{kind}`");
        let name = self.one_of(value, &path(table.1, "target"), valid, Some(&expected))?;
        match SensorId::from_name(name) {
            Some(sensor) if what == "a sensor" => Some(Signal::Sensor(sensor)),
            _ => ACTUATORS
                .into_iter()
                .find(|a| a.name() == name)
                .map(Signal::Actuator),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = "duration = 100\n[wind]\nkind = \"constant\"\nspeed = 12\n";

    #[test]
    fn minimal_scenario_takes_defaults() {
        let s = parse_scenario(MINIMAL, "dir/minimal.toml", None).unwrap();
        assert_eq!(s.name, "minimal");
        assert_eq!(s.description, "");
        assert_eq!(s.duration_s, 100.0);
        assert_eq!(s.seed, 1);
        assert_eq!(s.sample_time_s, 0.01);
        assert_eq!(s.plant_step_s, 0.001);
        assert_eq!(s.wind.mean, MeanWind::Constant { speed_m_s: 12.0 });
        assert_eq!(s.wind.shear_exponent, 0.1);
        assert!(s.wind.tower_shadow);
        assert_eq!(s.wind.turbulence, None);
        assert_eq!(s.wind.gusts, None);
        assert!(s.noise.enabled);
        assert_eq!(s.noise.anemometer_bias_m_s, 1.5);
        assert_eq!(s.aero, AeroSpec::Analytic);
        assert_eq!(s.disturbances, Disturbances::None);
        assert_eq!(s.stochastic, None);
        assert!(s.faults.is_empty());
        assert_eq!(s.source_text, MINIMAL);
    }

    #[test]
    fn error_display_has_position_and_caret() {
        let text = format!("seed = -3\n{MINIMAL}");
        let err = parse_scenario(&text, "a.toml", None).unwrap_err();
        assert_eq!(err.kind(), OutOfRange);
        assert_eq!((err.line(), err.column()), (1, 8));
        let shown = err.to_string();
        assert!(
            shown.starts_with("a.toml:1:8: seed: must be in [0, "),
            "{shown}"
        );
        assert!(
            shown.ends_with("\n  1 | seed = -3\n    |        ^^"),
            "{shown}"
        );
    }

    #[test]
    fn wind_step_and_integers_with_underscores() {
        let text = "duration = 1_000\n[wind]\nkind = \"step\"\nbefore = \"36 km/h\"\n\
                    after = 16\nat = \"5 min\"\n";
        let s = parse_scenario(text, "x.toml", None).unwrap();
        assert_eq!(s.duration_s, 1000.0);
        let MeanWind::Step {
            before_m_s,
            after_m_s,
            at_s,
        } = s.wind.mean
        else {
            panic!("not a step: {:?}", s.wind.mean);
        };
        assert!((before_m_s - 10.0).abs() < 1e-12);
        assert_eq!((after_m_s, at_s), (16.0, 300.0));
    }

    #[test]
    fn sample_time_must_be_a_multiple_of_the_plant_step() {
        let text = format!("sample_time = 0.01\nplant_step = 0.003\n{MINIMAL}");
        let err = parse_scenario(&text, "x.toml", None).unwrap_err();
        assert_eq!(err.line(), 2);
        assert!(err.to_string().contains("integer multiple of `plant_step`"));
        let text = format!("sample_time = 0.01\nplant_step = 0.0025\n{MINIMAL}");
        assert!(parse_scenario(&text, "x.toml", None).is_ok());
    }

    #[test]
    fn numbers_in_messages_are_short() {
        assert_eq!(Num(4400.0).to_string(), "4400");
        assert_eq!(Num(200.0 / 3.6).to_string(), "55.5555556");
        assert_eq!(Num(0.001).to_string(), "0.001");
        assert_eq!(Num(-1e5).to_string(), "-100000");
        assert_eq!(Num(0.1 + 0.2).to_string(), "0.3");
        assert_eq!(Num(1e-9).to_string(), "1e-9");
    }

    #[test]
    fn aero_table_resolves_against_base_dir() {
        let dir = std::env::temp_dir().join(format!("synth-aero-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("cq.csv"), "# cq\n").unwrap();
        let text = format!("{MINIMAL}[aero]\ntable = \"cq.csv\"\nquantity = \"cq\"\n");
        let s = parse_scenario(&text, "x.toml", Some(&dir)).unwrap();
        assert_eq!(
            s.aero,
            AeroSpec::Table {
                path: dir.join("cq.csv"),
                kind: Some(CoefficientKind::Cq)
            }
        );
        let err = parse_scenario(&text, "x.toml", Some(Path::new("/nonexistent"))).unwrap_err();
        assert!(err.to_string().contains("no such file"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
