//! Parsing scenario TOML into a validated [`Scenario`] (the format is documented in
//! `synth/SCENARIOS.md`).
//!
//! Parsing stops at the first problem and reports it as a [`ScenarioError`] with the origin (file
//! path), 1-based line and column, a message naming the field, and the offending source line with
//! a caret under the span. Checks run in this order: TOML syntax; top-level keys; `name`,
//! `description`, `duration`, `seed`, `sample_time`, `plant_step`; `[wind]`; `[noise]`; `[aero]`;
//! `[disturbances]`; `[stochastic]`; each `[[faults]]` entry in file order (duplicate names are
//! reported at the second entry); finally overlapping fault windows on one signal.

use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

use toml::Spanned;
use toml::de::{DeTable, DeValue};
use turbine::CoefficientKind;

use super::units::{Quantity, UnitError, parse_quantity};
use super::{
    ActuatorFault, ActuatorId, AeroSpec, Disturbances, FaultKind, FaultSpec, FaultWindow, GustSpec,
    MeanWind, NoiseSpec, Scenario, SensorFault, StochasticSpec, TurbulenceSpec, WindSpec,
};
use crate::sensors::{Dimension, SensorId};

/// The class of problem a [`ScenarioError`] reports.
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

/// The source line of an error with the span to underline.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Excerpt {
    /// The whole source line (without its line break).
    pub text: String,
    /// Number of characters of `text` before the span.
    pub caret_offset: usize,
    /// Number of characters to underline (at least 1).
    pub caret_width: usize,
}

/// A problem with a scenario: where it is and what is wrong.
///
/// Displayed as `{origin}:{line}:{column}: {message}` followed by the offending source line and
/// a caret under the span, in the style of rustc. Errors without a position (I/O, unknown
/// scenario) have `line == 0` and display as `{origin}: {message}`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.render())]
pub struct ScenarioError {
    /// The class of problem.
    pub kind: ScenarioErrorKind,
    /// The file path as given, or ``built-in scenario `thesis` ``.
    pub origin: String,
    /// 1-based line of the problem; 0 when there is no position.
    pub line: usize,
    /// 1-based column (in characters) of the problem; 0 when there is no position.
    pub column: usize,
    /// What is wrong, naming the key or field and what was expected and found.
    pub message: String,
    /// The source line with the span, when there is a position.
    pub excerpt: Option<Excerpt>,
}

impl ScenarioError {
    /// An error at byte range `span` of `text`, read from `origin`.
    pub fn at(
        text: &str,
        origin: &str,
        span: Range<usize>,
        kind: ScenarioErrorKind,
        message: impl Into<String>,
    ) -> Self {
        let start = floor_char_boundary(text, span.start);
        let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
        let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
        let line = text[..start].matches('\n').count() + 1;
        let caret_offset = text[line_start..start].chars().count();
        let end = floor_char_boundary(text, span.end.clamp(start, line_end));
        let caret_width = text[start..end].chars().count().max(1);
        Self {
            kind,
            origin: origin.to_owned(),
            line,
            column: caret_offset + 1,
            message: message.into(),
            excerpt: Some(Excerpt {
                text: text[line_start..line_end].trim_end_matches('\r').to_owned(),
                caret_offset,
                caret_width,
            }),
        }
    }

    /// An error reading the scenario file at `path`.
    pub fn io(path: &Path, error: &std::io::Error) -> Self {
        Self {
            kind: ScenarioErrorKind::Io,
            origin: path.display().to_string(),
            line: 0,
            column: 0,
            message: format!("cannot read scenario file `{}`: {error}", path.display()),
            excerpt: None,
        }
    }

    /// `name` is neither one of `builtin_names` nor an existing file.
    pub fn unknown_scenario(name: &str, builtin_names: &[&str]) -> Self {
        let mut message = format!("no built-in scenario or scenario file named `{name}`");
        if let Some(close) = closest(name, builtin_names.iter().copied()) {
            let _ = write!(message, "; did you mean `{close}`?");
        }
        let _ = write!(
            message,
            " (built-in scenarios: {})",
            builtin_names.join(", ")
        );
        Self {
            kind: ScenarioErrorKind::NotFound,
            origin: name.to_owned(),
            line: 0,
            column: 0,
            message,
            excerpt: None,
        }
    }

    /// The full, multi-line rendering used by `Display`.
    fn render(&self) -> String {
        if self.line == 0 {
            return format!("{}: {}", self.origin, self.message);
        }
        let mut out = format!(
            "{}:{}:{}: {}",
            self.origin, self.line, self.column, self.message
        );
        if let Some(excerpt) = &self.excerpt {
            let number = self.line.to_string();
            let pad = " ".repeat(number.len());
            let lead: String = excerpt
                .text
                .chars()
                .take(excerpt.caret_offset)
                .map(|c| if c == '\t' { '\t' } else { ' ' })
                .collect();
            let _ = write!(
                out,
                "\n{pad} |\n{number} | {}\n{pad} | {lead}{}",
                excerpt.text,
                "^".repeat(excerpt.caret_width)
            );
        }
        out
    }
}

/// The largest char boundary of `text` at or below `index`.
fn floor_char_boundary(text: &str, index: usize) -> usize {
    let mut i = index.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// Edit distance in characters (optimal string alignment: insertions, deletions, substitutions
/// and transpositions of neighbours each count 1).
fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let width = b.len() + 1;
    let mut d = vec![0usize; (a.len() + 1) * width];
    for i in 0..=a.len() {
        for j in 0..=b.len() {
            d[i * width + j] = if i == 0 || j == 0 {
                i + j
            } else {
                let cost = usize::from(a[i - 1] != b[j - 1]);
                let mut best = (d[(i - 1) * width + j] + 1)
                    .min(d[i * width + j - 1] + 1)
                    .min(d[(i - 1) * width + j - 1] + cost);
                if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                    best = best.min(d[(i - 2) * width + j - 2] + 1);
                }
                best
            };
        }
    }
    d[a.len() * width + b.len()]
}

/// The candidate closest to `word`, if it is close enough to be an obvious typo, or the shortest
/// candidate that `word` (of at least 3 characters) abbreviates.
pub(crate) fn closest<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    let candidates: Vec<&str> = candidates.into_iter().collect();
    let limit = (word.chars().count() / 3).max(1);
    let near = candidates
        .iter()
        .map(|c| (edit_distance(word, c), *c))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c);
    near.or_else(|| {
        (word.chars().count() >= 3)
            .then(|| {
                candidates
                    .iter()
                    .filter(|c| c.starts_with(word))
                    .min_by_key(|c| c.len())
                    .copied()
            })
            .flatten()
    })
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
    let doc = Doc { text, origin };
    let root = DeTable::parse(text).map_err(|e| doc.syntax_error(&e))?;
    let tab = Tab {
        map: root.get_ref(),
        span: 0..0,
        scope: Scope::Root,
    };
    doc.check_keys(&tab, ROOT_KEYS, "at the top level", &root_hint)?;

    let name = match tab.get("name") {
        Some(v) => doc.non_empty_string(v, &tab.field("name"))?.to_owned(),
        None => Path::new(origin).file_stem().map_or_else(
            || "scenario".to_owned(),
            |s| s.to_string_lossy().into_owned(),
        ),
    };
    let description = match tab.get("description") {
        Some(v) => doc.string(v, &tab.field("description"))?.to_owned(),
        None => String::new(),
    };
    let duration_s = doc.required_quantity(&tab, "duration", Quantity::Time, DURATION_RANGE)?;
    let seed = match tab.get("seed") {
        Some(v) => {
            let field = tab.field("seed");
            let n = doc.integer(v, &field)?;
            u64::try_from(n).map_err(|_| {
                doc.err(
                    v.span(),
                    ScenarioErrorKind::OutOfRange,
                    format!("{field} must be in [0, {}], found {n}", u64::MAX),
                )
            })?
        }
        None => 1,
    };
    let sample_time_s =
        doc.optional_quantity(&tab, "sample_time", Quantity::Time, SAMPLE_TIME_RANGE)?;
    let sample_time_s = sample_time_s.map_or(0.01, |(x, _)| x);
    let plant_step = doc.optional_quantity(
        &tab,
        "plant_step",
        Quantity::Time,
        Interval::open_closed(0.0, sample_time_s),
    )?;
    let plant_step_s = plant_step.map_or(0.001, |(x, _)| x);
    doc.check_step_ratio(&tab, sample_time_s, plant_step_s)?;

    let wind = doc.wind(&tab, duration_s)?;
    let noise = doc.noise(&tab)?;
    let aero = doc.aero(&tab, base_dir)?;
    let disturbances = doc.disturbances(&tab)?;
    let stochastic = doc.stochastic(&tab)?;
    let faults = doc.faults(&tab, duration_s)?;

    Ok(Scenario {
        name,
        description,
        duration_s,
        seed,
        sample_time_s,
        plant_step_s,
        wind,
        noise,
        aero,
        disturbances,
        stochastic,
        faults,
        source_text: text.to_owned(),
    })
}

type Res<T> = Result<T, ScenarioError>;
type Value<'i> = Spanned<DeValue<'i>>;

const ROOT_KEYS: &[&str] = &[
    "name",
    "description",
    "duration",
    "seed",
    "sample_time",
    "plant_step",
    "wind",
    "noise",
    "aero",
    "disturbances",
    "stochastic",
    "faults",
];
const WIND_COMMON_KEYS: &[&str] = &[
    "kind",
    "shear_exponent",
    "tower_shadow",
    "turbulence",
    "gusts",
];
const WIND_KINDS: [(&str, &[&str]); 3] = [
    ("constant", &["speed"]),
    ("step", &["before", "after", "at"]),
    ("profile", &["points"]),
];
const TURBULENCE_KEYS: &[&str] = &["intensity", "length_scale"];
const GUST_KEYS: &[&str] = &["count", "amplitude", "duration"];
const NOISE_KEYS: &[&str] = &["enabled", "anemometer_bias"];
const AERO_KEYS: &[&str] = &["model", "table", "quantity"];
const DISTURBANCE_KEYS: &[&str] = &["preset"];
const STOCHASTIC_KEYS: &[&str] = &["diffusion"];
const FAULT_COMMON_KEYS: &[&str] = &["name", "kind", "target", "start", "end", "ramp"];
const ACTUATOR_NAMES: [&str; 4] = ["generator_torque", "pitch1", "pitch2", "pitch3"];

const DURATION_RANGE: Interval = Interval::open_closed(0.0, 1e6);
const SAMPLE_TIME_RANGE: Interval = Interval::open_closed(0.0, 1.0);
const WIND_SPEED_RANGE: Interval = Interval::open_closed(0.0, 50.0);

/// Fault kinds as written in files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum KindName {
    SensorFixed,
    SensorGain,
    SensorOffset,
    SensorDrift,
    ActuatorLoss,
    ActuatorOffset,
    PitchDynamics,
    DrivetrainEfficiency,
}

const FAULT_KINDS: [(&str, KindName, &[&str]); 8] = [
    ("sensor_fixed", KindName::SensorFixed, &["value"]),
    ("sensor_gain", KindName::SensorGain, &["gain"]),
    ("sensor_offset", KindName::SensorOffset, &["offset"]),
    ("sensor_drift", KindName::SensorDrift, &["rate"]),
    ("actuator_loss", KindName::ActuatorLoss, &["loss"]),
    ("actuator_offset", KindName::ActuatorOffset, &["offset"]),
    (
        "pitch_dynamics",
        KindName::PitchDynamics,
        &["natural_frequency", "damping_ratio"],
    ),
    (
        "drivetrain_efficiency",
        KindName::DrivetrainEfficiency,
        &["efficiency"],
    ),
];

/// Hint for an unknown top-level key that belongs to a section.
fn root_hint(key: &str) -> Option<String> {
    let sections: [(&str, Vec<&str>); 5] = [
        (
            "wind",
            WIND_COMMON_KEYS
                .iter()
                .chain(WIND_KINDS.iter().flat_map(|(_, keys)| keys.iter()))
                .copied()
                .collect(),
        ),
        ("noise", NOISE_KEYS.to_vec()),
        ("aero", AERO_KEYS.to_vec()),
        ("disturbances", DISTURBANCE_KEYS.to_vec()),
        ("stochastic", STOCHASTIC_KEYS.to_vec()),
    ];
    if key == "fault" {
        return Some("did you mean `faults` (written `[[faults]]`)?".to_owned());
    }
    sections
        .iter()
        .find(|(_, keys)| keys.contains(&key))
        .map(|(section, _)| format!("`{key}` belongs in the [{section}] table"))
}

/// A closed, open or half-open interval of allowed values (the upper end may be infinite).
#[derive(Debug, Clone, Copy)]
struct Interval {
    lo: f64,
    lo_open: bool,
    hi: f64,
    hi_open: bool,
}

impl Interval {
    const fn closed(lo: f64, hi: f64) -> Self {
        Self {
            lo,
            lo_open: false,
            hi,
            hi_open: false,
        }
    }

    const fn open_closed(lo: f64, hi: f64) -> Self {
        Self {
            lo,
            lo_open: true,
            hi,
            hi_open: false,
        }
    }

    const fn closed_open(lo: f64, hi: f64) -> Self {
        Self {
            lo,
            lo_open: false,
            hi,
            hi_open: true,
        }
    }

    const fn at_least(lo: f64) -> Self {
        Self::closed(lo, f64::INFINITY)
    }

    const fn positive() -> Self {
        Self::open_closed(0.0, f64::INFINITY)
    }

    const fn any() -> Self {
        Self::closed(f64::NEG_INFINITY, f64::INFINITY)
    }

    fn contains(self, x: f64) -> bool {
        let above = if self.lo_open {
            x > self.lo
        } else {
            x >= self.lo
        };
        let below = if self.hi_open {
            x < self.hi
        } else {
            x <= self.hi
        };
        above && below
    }

    /// `"in (0, 50] m/s"`, `"> 0 m"` or `"≥ 0 s"`.
    fn describe(self, suffix: &str) -> String {
        if self.hi.is_infinite() {
            let op = if self.lo_open { ">" } else { "≥" };
            format!("{op} {}{suffix}", Num(self.lo))
        } else {
            let open = if self.lo_open { '(' } else { '[' };
            let close = if self.hi_open { ')' } else { ']' };
            format!("in {open}{}, {}{close}{suffix}", Num(self.lo), Num(self.hi))
        }
    }
}

/// Where a table sits, to name its fields in messages.
#[derive(Debug, Clone)]
enum Scope {
    /// The top level.
    Root,
    /// A section such as `wind` or `wind.gusts`.
    Section(&'static str),
    /// A fault: ``fault `name` `` or `fault #2`.
    Fault(String),
}

/// A TOML table being read.
struct Tab<'t, 'i> {
    map: &'t DeTable<'i>,
    span: Range<usize>,
    scope: Scope,
}

impl<'t, 'i> Tab<'t, 'i> {
    fn get(&self, key: &str) -> Option<&'t Value<'i>> {
        self.map
            .iter()
            .find(|(k, _)| k.get_ref().as_ref() == key)
            .map(|(_, v)| v)
    }

    /// Keys with their spans, in file order.
    fn keys_in_order(&self) -> Vec<(&'t str, Range<usize>)> {
        let mut keys: Vec<_> = self
            .map
            .iter()
            .map(|(k, _)| (k.get_ref().as_ref(), k.span()))
            .collect();
        keys.sort_by_key(|(_, span)| span.start);
        keys
    }

    /// The field `key` of this table, quoted for messages.
    fn field(&self, key: &str) -> String {
        match &self.scope {
            Scope::Root => format!("`{key}`"),
            Scope::Section(path) => format!("`{path}.{key}`"),
            Scope::Fault(label) => format!("`{key}` of {label}"),
        }
    }

    /// Message for a missing required key.
    fn missing(&self, key: &str) -> String {
        match &self.scope {
            Scope::Root => format!("missing required key `{key}`"),
            Scope::Section(path) => format!("missing required key `{key}` in [{path}]"),
            Scope::Fault(label) => format!("{label} is missing required key `{key}`"),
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

/// A parsed fault with the spans needed by the cross-fault checks.
struct ParsedFault {
    spec: FaultSpec,
    signal: Signal,
    name_span: Range<usize>,
    start_span: Range<usize>,
}

/// Plausible range of a fixed sensor value, by dimension, in the canonical unit.
fn plausible(dimension: Dimension) -> Interval {
    match dimension {
        Dimension::Speed => Interval::closed(0.0, 60.0),
        Dimension::AngularSpeed => Interval::closed(-10.0, 500.0),
        Dimension::Angle => Interval::closed(-90.0, 180.0),
        Dimension::Torque => Interval::closed(-1e5, 1e5),
        Dimension::Power => Interval::closed(-1e7, 1e7),
        Dimension::Ratio | Dimension::Time | Dimension::Frequency => Interval::any(),
    }
}

/// Plausible range of an offset: ± the span of [`plausible`].
fn plausible_offset(dimension: Dimension) -> Interval {
    let range = plausible(dimension);
    let span = range.hi - range.lo;
    Interval::closed(-span, span)
}

/// Dimension of an actuator's input.
fn actuator_dimension(actuator: ActuatorId) -> Dimension {
    match actuator {
        ActuatorId::GeneratorTorque => Dimension::Torque,
        ActuatorId::Pitch(_) => Dimension::Angle,
    }
}

fn actuator_from_name(name: &str) -> Option<ActuatorId> {
    match name {
        "generator_torque" => Some(ActuatorId::GeneratorTorque),
        "pitch1" => Some(ActuatorId::Pitch(1)),
        "pitch2" => Some(ActuatorId::Pitch(2)),
        "pitch3" => Some(ActuatorId::Pitch(3)),
        _ => None,
    }
}

/// The TOML type of a value with an article, for messages.
fn type_name(value: &DeValue<'_>) -> &'static str {
    match value {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a date-time",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

/// The numeric value of an integer or float.
fn de_number(value: &DeValue<'_>) -> Option<f64> {
    match value {
        DeValue::Integer(i) if i.radix() == 10 => i.as_str().parse().ok(),
        DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
            .ok()
            .map(|n| n as f64),
        DeValue::Float(f) => f.as_str().parse().ok(),
        _ => None,
    }
}

/// Quoted, comma-separated list for messages.
fn list(items: &[&str]) -> String {
    items
        .iter()
        .map(|s| format!("`{s}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A number for messages: at most 9 significant digits, no trailing zeros (`55.5555556`, `4400`).
#[derive(Debug, Clone, Copy)]
struct Num(f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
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

/// The text being parsed and its origin.
struct Doc<'a> {
    text: &'a str,
    origin: &'a str,
}

impl Doc<'_> {
    fn err(&self, span: Range<usize>, kind: ScenarioErrorKind, message: String) -> ScenarioError {
        ScenarioError::at(self.text, self.origin, span, kind, message)
    }

    fn line_of(&self, span: &Range<usize>) -> usize {
        let start = floor_char_boundary(self.text, span.start);
        self.text[..start].matches('\n').count() + 1
    }

    fn syntax_error(&self, error: &toml::de::Error) -> ScenarioError {
        let span = error.span().unwrap_or(0..0);
        let start = floor_char_boundary(self.text, span.start);
        let line_start = self.text[..start].rfind('\n').map_or(0, |i| i + 1);
        let line_end = self.text[start..]
            .find('\n')
            .map_or(self.text.len(), |i| start + i);
        let line = &self.text[line_start..line_end];
        let key = line
            .split_once('=')
            .map(|(k, _)| k.trim())
            .filter(|k| !k.is_empty() && !k.starts_with(['[', '#']));
        let mut message = match key {
            Some(key) => format!("TOML syntax error in `{key}`: {}", error.message()),
            None => format!("TOML syntax error: {}", error.message()),
        };
        if error.message().contains("must be quoted") {
            let end = floor_char_boundary(self.text, span.end.clamp(start, line_end));
            let value = self.text[start..end].trim();
            let _ = write!(
                message,
                "; to give a value with a unit, quote it: `{} = \"{value}\"`",
                key.unwrap_or("key")
            );
        }
        self.err(span, ScenarioErrorKind::Syntax, message)
    }

    /// Rejects keys of `tab` not in `allowed`, in file order.
    fn check_keys(
        &self,
        tab: &Tab<'_, '_>,
        allowed: &[&str],
        context: &str,
        hint: &dyn Fn(&str) -> Option<String>,
    ) -> Res<()> {
        for (key, span) in tab.keys_in_order() {
            if allowed.contains(&key) {
                continue;
            }
            let mut message = format!("unknown key `{key}` {context}");
            if let Some(hint) = hint(key) {
                let _ = write!(message, "; {hint}");
            } else if let Some(close) = closest(key, allowed.iter().copied()) {
                let _ = write!(message, "; did you mean `{close}`?");
            }
            let _ = write!(message, " (expected one of: {})", list(allowed));
            return Err(self.err(span, ScenarioErrorKind::UnknownKey, message));
        }
        Ok(())
    }

    fn required<'t, 'i>(&self, tab: &Tab<'t, 'i>, key: &str) -> Res<&'t Value<'i>> {
        tab.get(key).ok_or_else(|| {
            self.err(
                tab.span.clone(),
                ScenarioErrorKind::MissingKey,
                tab.missing(key),
            )
        })
    }

    fn wrong_type(&self, value: &Value<'_>, field: &str, expected: &str) -> ScenarioError {
        self.err(
            value.span(),
            ScenarioErrorKind::WrongType,
            format!(
                "{field} must be {expected}, found {}",
                type_name(value.get_ref())
            ),
        )
    }

    fn string<'v>(&self, value: &'v Value<'_>, field: &str) -> Res<&'v str> {
        match value.get_ref() {
            DeValue::String(s) => Ok(s.as_ref()),
            _ => Err(self.wrong_type(value, field, "a string")),
        }
    }

    fn non_empty_string<'v>(&self, value: &'v Value<'_>, field: &str) -> Res<&'v str> {
        let s = self.string(value, field)?;
        if s.trim().is_empty() {
            return Err(self.err(
                value.span(),
                ScenarioErrorKind::InvalidValue,
                format!("{field} must not be empty"),
            ));
        }
        Ok(s)
    }

    fn boolean(&self, value: &Value<'_>, field: &str) -> Res<bool> {
        match value.get_ref() {
            DeValue::Boolean(b) => Ok(*b),
            _ => Err(self.wrong_type(value, field, "a boolean (true or false)")),
        }
    }

    fn integer(&self, value: &Value<'_>, field: &str) -> Res<i128> {
        match value.get_ref() {
            DeValue::Integer(i) => i128::from_str_radix(i.as_str(), i.radix()).map_err(|_| {
                self.err(
                    value.span(),
                    ScenarioErrorKind::OutOfRange,
                    format!("{field} is too large, found {i}"),
                )
            }),
            _ => Err(self.wrong_type(value, field, "an integer")),
        }
    }

    fn sub_table<'t, 'i>(
        &self,
        value: &'t Value<'i>,
        field: &str,
        scope: Scope,
    ) -> Res<Tab<'t, 'i>> {
        match value.get_ref() {
            DeValue::Table(map) => Ok(Tab {
                map,
                span: value.span(),
                scope,
            }),
            _ => Err(self.wrong_type(value, field, "a table")),
        }
    }

    fn array<'t, 'i>(&self, value: &'t Value<'i>, field: &str) -> Res<&'t [Value<'i>]> {
        match value.get_ref() {
            DeValue::Array(items) => Ok(items),
            _ => Err(self.wrong_type(value, field, "an array")),
        }
    }

    fn finite(&self, value: &Value<'_>, field: &str) -> Res<f64> {
        match de_number(value.get_ref()) {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(self.err(
                value.span(),
                ScenarioErrorKind::OutOfRange,
                format!("{field} must be a finite number"),
            )),
        }
    }

    /// A number without units (strings are type errors); `what` describes it.
    fn plain(&self, value: &Value<'_>, field: &str, what: &str) -> Res<f64> {
        match value.get_ref() {
            DeValue::Integer(_) | DeValue::Float(_) => self.finite(value, field),
            _ => Err(self.wrong_type(value, field, what)),
        }
    }

    /// A number in `quantity`'s canonical unit, or a `"<number> <unit>"` string.
    fn quantity(&self, value: &Value<'_>, field: &str, quantity: Quantity) -> Res<f64> {
        match value.get_ref() {
            DeValue::Integer(_) | DeValue::Float(_) => self.finite(value, field),
            DeValue::String(text) => parse_quantity(text, quantity)
                .map_err(|e| self.unit_error(value, field, quantity, &e)),
            _ => {
                let expected = match quantity {
                    Quantity::Ratio => format!(
                        "a ratio (a number, or a string such as \"{}\")",
                        quantity.example()
                    ),
                    _ => format!(
                        "{} (a number in {}, or a string such as \"{}\")",
                        quantity.noun(),
                        quantity.canonical_unit(),
                        quantity.example()
                    ),
                };
                Err(self.wrong_type(value, field, &expected))
            }
        }
    }

    fn unit_error(
        &self,
        value: &Value<'_>,
        field: &str,
        quantity: Quantity,
        error: &UnitError,
    ) -> ScenarioError {
        let mut message = format!(
            "{field} must be {}, found {}",
            quantity.describe(),
            error.found()
        );
        if matches!(error, UnitError::NotANumber { .. }) {
            let _ = write!(
                message,
                "; write a number in {} or a string such as \"{}\"",
                quantity.canonical_unit(),
                quantity.example()
            );
        }
        self.err(value.span(), ScenarioErrorKind::WrongUnit, message)
    }

    fn check_range(
        &self,
        span: Range<usize>,
        field: &str,
        x: f64,
        range: Interval,
        suffix: &str,
    ) -> Res<f64> {
        if range.contains(x) {
            Ok(x)
        } else {
            Err(self.err(
                span,
                ScenarioErrorKind::OutOfRange,
                format!(
                    "{field} must be {}, found {}{suffix}",
                    range.describe(suffix),
                    Num(x)
                ),
            ))
        }
    }

    /// A quantity checked against `range`.
    fn ranged(
        &self,
        value: &Value<'_>,
        field: &str,
        quantity: Quantity,
        range: Interval,
    ) -> Res<f64> {
        let x = self.quantity(value, field, quantity)?;
        self.check_range(value.span(), field, x, range, &quantity.unit_suffix())
    }

    fn required_quantity(
        &self,
        tab: &Tab<'_, '_>,
        key: &str,
        quantity: Quantity,
        range: Interval,
    ) -> Res<f64> {
        let value = self.required(tab, key)?;
        self.ranged(value, &tab.field(key), quantity, range)
    }

    fn optional_quantity(
        &self,
        tab: &Tab<'_, '_>,
        key: &str,
        quantity: Quantity,
        range: Interval,
    ) -> Res<Option<(f64, Range<usize>)>> {
        tab.get(key)
            .map(|value| {
                self.ranged(value, &tab.field(key), quantity, range)
                    .map(|x| (x, value.span()))
            })
            .transpose()
    }

    /// A `[min, max]` pair of quantities, each in `range`, with `min ≤ max`.
    fn pair(
        &self,
        value: &Value<'_>,
        field: &str,
        quantity: Quantity,
        range: Interval,
    ) -> Res<(f64, f64)> {
        let items = self.array(value, field)?;
        let [lo, hi] = items else {
            return Err(self.err(
                value.span(),
                ScenarioErrorKind::WrongType,
                format!(
                    "{field} must be a [min, max] pair, found an array of {} values",
                    items.len()
                ),
            ));
        };
        let suffix = quantity.unit_suffix();
        let min = self.ranged(lo, &format!("the minimum of {field}"), quantity, range)?;
        let max = self.ranged(hi, &format!("the maximum of {field}"), quantity, range)?;
        if min > max {
            let (min, max) = (Num(min), Num(max));
            return Err(self.err(
                value.span(),
                ScenarioErrorKind::InvalidValue,
                format!("{field} must be [min, max] with min ≤ max, found [{min}{suffix}, {max}{suffix}]"),
            ));
        }
        Ok((min, max))
    }

    fn check_step_ratio(
        &self,
        tab: &Tab<'_, '_>,
        sample_time_s: f64,
        plant_step_s: f64,
    ) -> Res<()> {
        let (sample, step) = (Num(sample_time_s), Num(plant_step_s));
        let at = tab
            .get("plant_step")
            .or_else(|| tab.get("sample_time"))
            .map_or(0..0, Spanned::span);
        if plant_step_s > sample_time_s {
            return Err(self.err(
                at,
                ScenarioErrorKind::OutOfRange,
                format!("`sample_time` ({sample} s) must be at least `plant_step` ({step} s)"),
            ));
        }
        let ratio = sample_time_s / plant_step_s;
        if (ratio - ratio.round()).abs() > 1e-9 * ratio {
            return Err(self.err(
                at,
                ScenarioErrorKind::InvalidValue,
                format!(
                    "`sample_time` ({sample} s) must be an integer multiple of `plant_step` \
                     ({step} s), found a ratio of {}",
                    Num(ratio)
                ),
            ));
        }
        Ok(())
    }

    fn wind(&self, root: &Tab<'_, '_>, duration_s: f64) -> Res<WindSpec> {
        let value = root.get("wind").ok_or_else(|| {
            self.err(
                0..0,
                ScenarioErrorKind::MissingKey,
                "missing required table `[wind]`".to_owned(),
            )
        })?;
        let tab = self.sub_table(value, "`wind`", Scope::Section("wind"))?;
        let kind_value = self.required(&tab, "kind")?;
        let kind_field = tab.field("kind");
        let kind = self.string(kind_value, &kind_field)?;
        let Some((kind, kind_keys)) = WIND_KINDS.iter().find(|(name, _)| *name == kind) else {
            let names: Vec<&str> = WIND_KINDS.iter().map(|(name, _)| *name).collect();
            let mut message = format!(
                "{kind_field} must be one of {}, found `{kind}`",
                list(&names)
            );
            if let Some(close) = closest(kind, names.iter().copied()) {
                let _ = write!(message, "; did you mean `{close}`?");
            }
            return Err(self.err(kind_value.span(), ScenarioErrorKind::InvalidValue, message));
        };
        let allowed: Vec<&str> = WIND_COMMON_KEYS
            .iter()
            .chain(kind_keys.iter())
            .copied()
            .collect();
        let hint = |key: &str| {
            WIND_KINDS
                .iter()
                .find(|(_, keys)| keys.contains(&key))
                .map(|(other, _)| format!("`{key}` is used by wind kind `{other}`"))
        };
        self.check_keys(
            &tab,
            &allowed,
            &format!("in [wind] for wind kind `{kind}`"),
            &hint,
        )?;

        let speed = Quantity::Speed;
        let mean = match *kind {
            "constant" => MeanWind::Constant {
                speed_m_s: self.required_quantity(&tab, "speed", speed, WIND_SPEED_RANGE)?,
            },
            "step" => MeanWind::Step {
                before_m_s: self.required_quantity(&tab, "before", speed, WIND_SPEED_RANGE)?,
                after_m_s: self.required_quantity(&tab, "after", speed, WIND_SPEED_RANGE)?,
                at_s: self.required_quantity(
                    &tab,
                    "at",
                    Quantity::Time,
                    Interval::closed(0.0, duration_s),
                )?,
            },
            _ => MeanWind::Profile {
                points: self.profile(&tab)?,
            },
        };
        let shear_exponent = match tab.get("shear_exponent") {
            Some(v) => {
                let field = tab.field("shear_exponent");
                let x = self.plain(v, &field, "a number")?;
                self.check_range(v.span(), &field, x, Interval::closed_open(0.0, 1.0), "")?
            }
            None => 0.1,
        };
        let tower_shadow = match tab.get("tower_shadow") {
            Some(v) => self.boolean(v, &tab.field("tower_shadow"))?,
            None => true,
        };
        let turbulence = tab
            .get("turbulence")
            .map(|v| self.turbulence(v, &tab.field("turbulence")))
            .transpose()?;
        let gusts = tab
            .get("gusts")
            .map(|v| self.gusts(v, &tab.field("gusts")))
            .transpose()?;
        Ok(WindSpec {
            mean,
            turbulence,
            gusts,
            shear_exponent,
            tower_shadow,
        })
    }

    fn profile(&self, tab: &Tab<'_, '_>) -> Res<Vec<(f64, f64)>> {
        let value = self.required(tab, "points")?;
        let field = tab.field("points");
        let items = self.array(value, &field)?;
        if items.is_empty() {
            return Err(self.err(
                value.span(),
                ScenarioErrorKind::InvalidValue,
                format!("{field} must hold at least one [time, speed] point"),
            ));
        }
        let mut points: Vec<(f64, f64)> = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let point_field = format!("point {} of {field}", i + 1);
            let pair = self.array(item, &point_field)?;
            let [t, v] = pair else {
                return Err(self.err(
                    item.span(),
                    ScenarioErrorKind::WrongType,
                    format!(
                        "{point_field} must be a [time, speed] pair, found an array of {} values",
                        pair.len()
                    ),
                ));
            };
            let time_field = format!("the time of {point_field}");
            let time = self.quantity(t, &time_field, Quantity::Time)?;
            match points.last() {
                None if time != 0.0 => {
                    let time = Num(time);
                    return Err(self.err(
                        t.span(),
                        ScenarioErrorKind::InvalidValue,
                        format!("the first point of {field} must be at time 0 s, found {time} s"),
                    ));
                }
                Some(&(previous, _)) if time <= previous => {
                    let (time, previous) = (Num(time), Num(previous));
                    return Err(self.err(
                        t.span(),
                        ScenarioErrorKind::InvalidValue,
                        format!(
                            "times in {field} must strictly increase: {point_field} is at \
                             {time} s, after a point at {previous} s"
                        ),
                    ));
                }
                _ => {}
            }
            let speed = self.ranged(
                v,
                &format!("the speed of {point_field}"),
                Quantity::Speed,
                WIND_SPEED_RANGE,
            )?;
            points.push((time, speed));
        }
        Ok(points)
    }

    fn turbulence(&self, value: &Value<'_>, field: &str) -> Res<TurbulenceSpec> {
        let tab = self.sub_table(value, field, Scope::Section("wind.turbulence"))?;
        self.check_keys(&tab, TURBULENCE_KEYS, "in [wind.turbulence]", &|_| None)?;
        Ok(TurbulenceSpec {
            intensity: self.required_quantity(
                &tab,
                "intensity",
                Quantity::Ratio,
                Interval::closed(0.0, 1.0),
            )?,
            length_scale_m: self.required_quantity(
                &tab,
                "length_scale",
                Quantity::Length,
                Interval::positive(),
            )?,
        })
    }

    fn gusts(&self, value: &Value<'_>, field: &str) -> Res<GustSpec> {
        let tab = self.sub_table(value, field, Scope::Section("wind.gusts"))?;
        self.check_keys(&tab, GUST_KEYS, "in [wind.gusts]", &|_| None)?;
        let count_value = self.required(&tab, "count")?;
        let count_field = tab.field("count");
        let count = self.integer(count_value, &count_field)?;
        let count = u32::try_from(count)
            .ok()
            .filter(|c| *c <= 1000)
            .ok_or_else(|| {
                self.err(
                    count_value.span(),
                    ScenarioErrorKind::OutOfRange,
                    format!("{count_field} must be in [0, 1000], found {count}"),
                )
            })?;
        let amplitude_m_s = self.pair(
            self.required(&tab, "amplitude")?,
            &tab.field("amplitude"),
            Quantity::Speed,
            Interval::closed(0.0, 30.0),
        )?;
        let duration_s = self.pair(
            self.required(&tab, "duration")?,
            &tab.field("duration"),
            Quantity::Time,
            Interval::positive(),
        )?;
        Ok(GustSpec {
            count,
            amplitude_m_s,
            duration_s,
        })
    }

    fn noise(&self, root: &Tab<'_, '_>) -> Res<NoiseSpec> {
        let Some(value) = root.get("noise") else {
            return Ok(NoiseSpec {
                enabled: true,
                anemometer_bias_m_s: 1.5,
            });
        };
        let tab = self.sub_table(value, "`noise`", Scope::Section("noise"))?;
        self.check_keys(&tab, NOISE_KEYS, "in [noise]", &|_| None)?;
        let enabled = match tab.get("enabled") {
            Some(v) => self.boolean(v, &tab.field("enabled"))?,
            None => true,
        };
        let bias = self.optional_quantity(
            &tab,
            "anemometer_bias",
            Quantity::Speed,
            Interval::closed(-20.0, 20.0),
        )?;
        Ok(NoiseSpec {
            enabled,
            anemometer_bias_m_s: bias.map_or(1.5, |(x, _)| x),
        })
    }

    fn aero(&self, root: &Tab<'_, '_>, base_dir: Option<&Path>) -> Res<AeroSpec> {
        let Some(value) = root.get("aero") else {
            return Ok(AeroSpec::Analytic);
        };
        let tab = self.sub_table(value, "`aero`", Scope::Section("aero"))?;
        self.check_keys(&tab, AERO_KEYS, "in [aero]", &|_| None)?;
        let model = match tab.get("model") {
            Some(v) => {
                let field = tab.field("model");
                match self.string(v, &field)? {
                    "analytic" => Some(false),
                    "table" => Some(true),
                    other => {
                        return Err(self.err(
                            v.span(),
                            ScenarioErrorKind::InvalidValue,
                            format!("{field} must be `analytic` or `table`, found `{other}`"),
                        ));
                    }
                }
            }
            None => None,
        };
        let table = tab.get("table");
        let quantity = tab.get("quantity");
        match (model, table) {
            (Some(false), Some(t)) => Err(self.err(
                t.span(),
                ScenarioErrorKind::InvalidValue,
                "`aero.table` cannot be combined with `aero.model = \"analytic\"`".to_owned(),
            )),
            (Some(true), None) => Err(self.err(
                tab.span.clone(),
                ScenarioErrorKind::MissingKey,
                "`aero.model = \"table\"` needs the key `table` (path of the CSV file) in [aero]"
                    .to_owned(),
            )),
            (_, None) => match quantity {
                Some(q) => Err(self.err(
                    q.span(),
                    ScenarioErrorKind::InvalidValue,
                    "`aero.quantity` applies only to a table; add `table = \"<file>.csv\"`"
                        .to_owned(),
                )),
                None => Ok(AeroSpec::Analytic),
            },
            (_, Some(t)) => {
                let field = tab.field("table");
                let given = PathBuf::from(self.non_empty_string(t, &field)?);
                let path = match base_dir {
                    Some(dir) if given.is_relative() => dir.join(&given),
                    _ => given,
                };
                if !path.is_file() {
                    return Err(self.err(
                        t.span(),
                        ScenarioErrorKind::InvalidValue,
                        format!("{field}: no such file `{}`", path.display()),
                    ));
                }
                let kind = match quantity {
                    Some(q) => {
                        let field = tab.field("quantity");
                        match self.string(q, &field)?.to_ascii_lowercase().as_str() {
                            "cq" => Some(CoefficientKind::Cq),
                            "cp" => Some(CoefficientKind::Cp),
                            other => {
                                return Err(self.err(
                                    q.span(),
                                    ScenarioErrorKind::InvalidValue,
                                    format!("{field} must be `cq` or `cp`, found `{other}`"),
                                ));
                            }
                        }
                    }
                    None => None,
                };
                Ok(AeroSpec::Table { path, kind })
            }
        }
    }

    fn disturbances(&self, root: &Tab<'_, '_>) -> Res<Disturbances> {
        let Some(value) = root.get("disturbances") else {
            return Ok(Disturbances::None);
        };
        let tab = self.sub_table(value, "`disturbances`", Scope::Section("disturbances"))?;
        self.check_keys(&tab, DISTURBANCE_KEYS, "in [disturbances]", &|_| None)?;
        let preset = self.required(&tab, "preset")?;
        let field = tab.field("preset");
        const PRESETS: [&str; 3] = ["none", "thesis-7.3", "thesis-7.4"];
        match self.string(preset, &field)? {
            "none" => Ok(Disturbances::None),
            "thesis-7.3" => Ok(Disturbances::Thesis73),
            "thesis-7.4" => Ok(Disturbances::Thesis74),
            other => {
                let mut message =
                    format!("{field} must be one of {}, found `{other}`", list(&PRESETS));
                if let Some(close) = closest(other, PRESETS) {
                    let _ = write!(message, "; did you mean `{close}`?");
                }
                Err(self.err(preset.span(), ScenarioErrorKind::InvalidValue, message))
            }
        }
    }

    fn stochastic(&self, root: &Tab<'_, '_>) -> Res<Option<StochasticSpec>> {
        let Some(value) = root.get("stochastic") else {
            return Ok(None);
        };
        let tab = self.sub_table(value, "`stochastic`", Scope::Section("stochastic"))?;
        self.check_keys(&tab, STOCHASTIC_KEYS, "in [stochastic]", &|_| None)?;
        let diffusion = self.required(&tab, "diffusion")?;
        let field = tab.field("diffusion");
        let items = self.array(diffusion, &field)?;
        let [a, b, c] = items else {
            return Err(self.err(
                diffusion.span(),
                ScenarioErrorKind::WrongType,
                format!(
                    "{field} must hold 3 numbers (for ω_r, ω_g, θ_Δ), found {}",
                    items.len()
                ),
            ));
        };
        let mut out = [0.0; 3];
        for (slot, (item, state)) in out.iter_mut().zip([(a, "ω_r"), (b, "ω_g"), (c, "θ_Δ")]) {
            let item_field = format!("the {state} entry of {field}");
            let x = self.plain(item, &item_field, "a number (1/√s)")?;
            *slot = self.check_range(
                item.span(),
                &item_field,
                x,
                Interval::closed(0.0, 1.0),
                " 1/√s",
            )?;
        }
        Ok(Some(StochasticSpec { diffusion: out }))
    }

    fn faults(&self, root: &Tab<'_, '_>, duration_s: f64) -> Res<Vec<FaultSpec>> {
        let Some(value) = root.get("faults") else {
            return Ok(Vec::new());
        };
        let items = self.array(value, "`faults` (written as [[faults]] tables)")?;
        let mut parsed: Vec<ParsedFault> = Vec::with_capacity(items.len());
        for (index, item) in items.iter().enumerate() {
            let fault = self.fault(item, index, duration_s, &parsed)?;
            parsed.push(fault);
        }
        for (j, second) in parsed.iter().enumerate() {
            let conflict = parsed[..j].iter().find(|first| {
                first.signal == second.signal && first.spec.window.overlaps(&second.spec.window)
            });
            if let Some(first) = conflict {
                let (a, b) = (&first.spec.window, &second.spec.window);
                return Err(self.err(
                    second.start_span.clone(),
                    ScenarioErrorKind::Overlap,
                    format!(
                        "the window (`start`–`end`) of fault `{}` ({}–{} s) overlaps fault `{}` \
                         ({}–{} s, line {}) on {}; faults on one signal must not overlap",
                        second.spec.name,
                        Num(b.start_s),
                        Num(b.end_s),
                        first.spec.name,
                        Num(a.start_s),
                        Num(a.end_s),
                        self.line_of(&first.name_span),
                        second.signal.describe()
                    ),
                ));
            }
        }
        Ok(parsed.into_iter().map(|f| f.spec).collect())
    }

    fn fault(
        &self,
        value: &Value<'_>,
        index: usize,
        duration_s: f64,
        earlier: &[ParsedFault],
    ) -> Res<ParsedFault> {
        let numbered = format!("fault #{}", index + 1);
        let mut tab = self.sub_table(
            value,
            &format!("{numbered} in `faults`"),
            Scope::Fault(numbered.clone()),
        )?;

        // Name first, so later messages can use it.
        let name_value = self.required(&tab, "name")?;
        let name = self
            .non_empty_string(name_value, &tab.field("name"))?
            .to_owned();
        if let Some(first) = earlier.iter().find(|f| f.spec.name == name) {
            return Err(self.err(
                name_value.span(),
                ScenarioErrorKind::DuplicateName,
                format!(
                    "duplicate fault `name` `{name}`: {numbered} uses the name of the fault on \
                     line {}; fault names must be unique",
                    self.line_of(&first.name_span)
                ),
            ));
        }
        let label = format!("fault `{name}`");
        tab.scope = Scope::Fault(label.clone());

        let kind_value = self.required(&tab, "kind")?;
        let kind_field = tab.field("kind");
        let kind_text = self.string(kind_value, &kind_field)?;
        let Some(&(kind_text, kind, params)) = FAULT_KINDS.iter().find(|(n, _, _)| *n == kind_text)
        else {
            let names: Vec<&str> = FAULT_KINDS.iter().map(|(n, _, _)| *n).collect();
            let mut message = format!(
                "{kind_field} must be one of {}, found `{kind_text}`",
                list(&names)
            );
            if let Some(close) = closest(kind_text, names.iter().copied()) {
                let _ = write!(message, "; did you mean `{close}`?");
            }
            return Err(self.err(kind_value.span(), ScenarioErrorKind::InvalidValue, message));
        };

        let allowed: Vec<&str> = FAULT_COMMON_KEYS
            .iter()
            .filter(|k| kind != KindName::DrivetrainEfficiency || **k != "target")
            .chain(params.iter())
            .copied()
            .collect();
        let hint = |key: &str| {
            if key == "target" {
                return Some(format!(
                    "kind `{kind_text}` acts on the drive train and takes no target"
                ));
            }
            let owners: Vec<&str> = FAULT_KINDS
                .iter()
                .filter(|(_, _, p)| p.contains(&key))
                .map(|(n, _, _)| *n)
                .collect();
            (!owners.is_empty()).then(|| {
                format!(
                    "`{key}` is a parameter of kind {}; kind `{kind_text}` takes {}",
                    list(&owners),
                    list(params)
                )
            })
        };
        self.check_keys(
            &tab,
            &allowed,
            &format!("for kind `{kind_text}` of {label}"),
            &hint,
        )?;

        // Target.
        let signal = match kind {
            KindName::DrivetrainEfficiency => Signal::DriveTrain,
            _ => {
                let target_value = self.required(&tab, "target")?;
                let field = tab.field("target");
                let target = self.string(target_value, &field)?;
                let (valid, what): (Vec<&str>, &str) = match kind {
                    KindName::SensorFixed
                    | KindName::SensorGain
                    | KindName::SensorOffset
                    | KindName::SensorDrift => {
                        (SensorId::ALL.iter().map(|s| s.name()).collect(), "a sensor")
                    }
                    KindName::PitchDynamics => (ACTUATOR_NAMES[1..].to_vec(), "a pitch actuator"),
                    _ => (ACTUATOR_NAMES.to_vec(), "an actuator"),
                };
                let signal = match kind {
                    KindName::SensorFixed
                    | KindName::SensorGain
                    | KindName::SensorOffset
                    | KindName::SensorDrift => SensorId::from_name(target).map(Signal::Sensor),
                    _ => actuator_from_name(target)
                        .filter(|_| valid.contains(&target))
                        .map(Signal::Actuator),
                };
                match signal {
                    Some(signal) => signal,
                    None => {
                        let mut message = format!(
                            "{field} must be {what} for kind `{kind_text}`, found `{target}`"
                        );
                        if let Some(close) = closest(target, valid.iter().copied()) {
                            let _ = write!(message, "; did you mean `{close}`?");
                        }
                        let _ = write!(message, " (valid targets: {})", list(&valid));
                        return Err(self.err(
                            target_value.span(),
                            ScenarioErrorKind::InvalidValue,
                            message,
                        ));
                    }
                }
            }
        };

        // Window.
        let start_value = self.required(&tab, "start")?;
        let start_s = self.ranged(
            start_value,
            &tab.field("start"),
            Quantity::Time,
            Interval::at_least(0.0),
        )?;
        let end_value = self.required(&tab, "end")?;
        let end_field = tab.field("end");
        let end_s = self.quantity(end_value, &end_field, Quantity::Time)?;
        if end_s <= start_s {
            let (start_s, end_s) = (Num(start_s), Num(end_s));
            return Err(self.err(
                end_value.span(),
                ScenarioErrorKind::OutOfRange,
                format!("{end_field} must be after `start` ({start_s} s), found {end_s} s"),
            ));
        }
        if end_s > duration_s {
            let (end_s, duration_s) = (Num(end_s), Num(duration_s));
            return Err(self.err(
                end_value.span(),
                ScenarioErrorKind::OutOfRange,
                format!(
                    "{end_field} is {end_s} s, after the end of the run (`duration` = \
                     {duration_s} s); the window must end by then"
                ),
            ));
        }
        let half = (end_s - start_s) / 2.0;
        let ramp_s = match tab.get("ramp") {
            Some(v) => {
                let field = tab.field("ramp");
                let x = self.quantity(v, &field, Quantity::Time)?;
                if (0.0..=half).contains(&x) {
                    x
                } else {
                    let (half, x) = (Num(half), Num(x));
                    return Err(self.err(
                        v.span(),
                        ScenarioErrorKind::OutOfRange,
                        format!(
                            "{field} must be in [0, {half}] s (at most half the window), \
                             found {x} s"
                        ),
                    ));
                }
            }
            None => 0.0,
        };
        let window = FaultWindow {
            start_s,
            end_s,
            ramp_s,
        };

        // Parameters.
        let param = |key: &str, quantity: Quantity, range: Interval| {
            self.required_quantity(&tab, key, quantity, range)
        };
        let fault_kind = match (kind, signal) {
            (KindName::SensorFixed, Signal::Sensor(sensor)) => {
                let d = sensor.dimension();
                FaultKind::Sensor {
                    sensor,
                    mode: SensorFault::FixedValue(param("value", d.into(), plausible(d))?),
                }
            }
            (KindName::SensorGain, Signal::Sensor(sensor)) => FaultKind::Sensor {
                sensor,
                mode: SensorFault::Gain(param(
                    "gain",
                    Quantity::Ratio,
                    Interval::open_closed(0.0, 10.0),
                )?),
            },
            (KindName::SensorOffset, Signal::Sensor(sensor)) => {
                let d = sensor.dimension();
                FaultKind::Sensor {
                    sensor,
                    mode: SensorFault::Offset(param("offset", d.into(), plausible_offset(d))?),
                }
            }
            (KindName::SensorDrift, Signal::Sensor(sensor)) => {
                let d = sensor.dimension();
                let span = plausible_offset(d).hi;
                let limit = span / (end_s - start_s);
                let quantity = Quantity::Rate(d);
                let rate_value = self.required(&tab, "rate")?;
                let field = tab.field("rate");
                let rate = self.quantity(rate_value, &field, quantity)?;
                if rate.abs() > limit {
                    let (limit, span, rate) = (Num(limit), Num(span), Num(rate));
                    return Err(self.err(
                        rate_value.span(),
                        ScenarioErrorKind::OutOfRange,
                        format!(
                            "{field} must be in [-{limit}, {limit}] {} (the drift over the window \
                             must stay within ±{span} {}), found {rate} {}",
                            quantity.canonical_unit(),
                            Quantity::from(d).canonical_unit(),
                            quantity.canonical_unit()
                        ),
                    ));
                }
                FaultKind::Sensor {
                    sensor,
                    mode: SensorFault::Drift { rate_per_s: rate },
                }
            }
            (KindName::ActuatorLoss, Signal::Actuator(actuator)) => FaultKind::Actuator {
                actuator,
                mode: ActuatorFault::LossOfEffectiveness {
                    loss: param("loss", Quantity::Ratio, Interval::closed(0.0, 1.0))?,
                },
            },
            (KindName::ActuatorOffset, Signal::Actuator(actuator)) => {
                let d = actuator_dimension(actuator);
                FaultKind::Actuator {
                    actuator,
                    mode: ActuatorFault::Offset(param("offset", d.into(), plausible_offset(d))?),
                }
            }
            (KindName::PitchDynamics, Signal::Actuator(ActuatorId::Pitch(blade))) => {
                FaultKind::PitchDynamics {
                    blade,
                    natural_frequency_rad_s: param(
                        "natural_frequency",
                        Quantity::Frequency,
                        Interval::open_closed(0.0, 100.0),
                    )?,
                    damping_ratio: param(
                        "damping_ratio",
                        Quantity::Ratio,
                        Interval::open_closed(0.0, 5.0),
                    )?,
                }
            }
            _ => FaultKind::DriveTrainEfficiency {
                efficiency: param(
                    "efficiency",
                    Quantity::Ratio,
                    Interval::open_closed(0.0, 1.0),
                )?,
            },
        };

        Ok(ParsedFault {
            spec: FaultSpec {
                name,
                window,
                kind: fault_kind,
            },
            signal,
            name_span: name_value.span(),
            start_span: start_value.span(),
        })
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
        assert_eq!(err.kind, ScenarioErrorKind::OutOfRange);
        assert_eq!((err.line, err.column), (1, 8));
        let shown = err.to_string();
        assert!(
            shown.starts_with("a.toml:1:8: `seed` must be in [0, "),
            "{shown}"
        );
        assert!(
            shown.ends_with("\n  |\n1 | seed = -3\n  |        ^^"),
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
        assert_eq!(err.line, 2);
        assert!(err.message.contains("integer multiple of `plant_step`"));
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
    fn closest_suggests_only_obvious_typos() {
        assert_eq!(
            closest("duraton", ROOT_KEYS.iter().copied()),
            Some("duration")
        );
        assert_eq!(closest("xyz", ROOT_KEYS.iter().copied()), None);
        assert_eq!(closest("valeu", ["value", "gain"]), Some("value"));
        assert_eq!(
            closest("shear", WIND_COMMON_KEYS.iter().copied()),
            Some("shear_exponent")
        );
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("ab", "ba"), 1);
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
        assert!(err.message.contains("no such file"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
