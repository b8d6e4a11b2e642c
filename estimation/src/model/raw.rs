//! The model file as written: serde types for the tables of `MODELS.md`, read by
//! [`textfile::Problems::read_toml`] (unknown keys are collected with a did-you-mean, a value of
//! the wrong type stops the reading). Matrices, vectors and numbers are kept as [`Node`]s with
//! the span of every entry, so that the validation pass (`parse.rs`) can name the row and the
//! column of a bad entry and underline it.

use serde::Deserialize;
use serde::de::{self, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use toml::Spanned;

/// Any TOML value, with the span of every array entry inside it.
#[derive(Debug)]
pub(super) enum Node {
    Integer(i64),
    Float(f64),
    Str(String),
    Bool(bool),
    Datetime,
    Array(Vec<Spanned<Node>>),
    Table,
}

/// A value kept with its span (a matrix, a vector or a number, checked by the validation pass).
pub(super) type Value = Spanned<Node>;

impl<'de> Deserialize<'de> for Node {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(NodeVisitor)
    }
}

struct NodeVisitor;

/// The key under which toml hands a date-time to serde.
const TOML_DATETIME_KEY: &str = "$__toml_private_datetime";

impl<'de> Visitor<'de> for NodeVisitor {
    type Value = Node;

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a TOML value")
    }

    fn visit_bool<E>(self, v: bool) -> Result<Node, E> {
        Ok(Node::Bool(v))
    }

    fn visit_i64<E>(self, v: i64) -> Result<Node, E> {
        Ok(Node::Integer(v))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Node, E> {
        i64::try_from(v)
            .map(Node::Integer)
            .map_err(|_| E::custom("integer out of range"))
    }

    fn visit_f64<E>(self, v: f64) -> Result<Node, E> {
        Ok(Node::Float(v))
    }

    fn visit_str<E>(self, v: &str) -> Result<Node, E> {
        Ok(Node::Str(v.to_owned()))
    }

    fn visit_string<E>(self, v: String) -> Result<Node, E> {
        Ok(Node::Str(v))
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Node, A::Error> {
        let mut items = Vec::new();
        while let Some(item) = seq.next_element::<Spanned<Node>>()? {
            items.push(item);
        }
        Ok(Node::Array(items))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Node, A::Error> {
        let mut datetime = false;
        while let Some(key) = map.next_key::<String>()? {
            datetime |= key == TOML_DATETIME_KEY;
            map.next_value::<IgnoredAny>()?;
        }
        Ok(if datetime {
            Node::Datetime
        } else {
            Node::Table
        })
    }
}

/// What a value is, for messages: its TOML type, with the text as written when short.
pub(super) fn describe(value: &Value, text: &str) -> String {
    let written = text.get(value.span()).unwrap_or_default();
    match value.get_ref() {
        Node::Str(s) if s.chars().count() <= 24 => format!("a string (\"{s}\")"),
        Node::Str(_) => "a string".to_owned(),
        Node::Integer(_) => format!("an integer ({written})"),
        Node::Float(_) => format!("a float ({written})"),
        Node::Bool(b) => format!("a boolean ({b})"),
        Node::Datetime => format!("a date-time ({written})"),
        Node::Array(_) => "an array".to_owned(),
        Node::Table => "a table".to_owned(),
    }
}

/// The whole file (`MODELS.md`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawModel {
    pub name: Option<String>,
    pub source: Option<String>,
    #[serde(default)]
    pub states: Vec<String>,
    #[serde(default)]
    pub inputs: Vec<String>,
    #[serde(default)]
    pub outputs: Vec<String>,
    pub system: Option<RawSystem>,
    #[serde(default)]
    pub fault: Vec<RawFault>,
    pub faults: Option<RawFaults>,
    pub unknown_inputs: Option<RawUnknownInputs>,
    pub nonlinearity: Option<RawNonlinearity>,
    pub stochastic: Option<RawStochastic>,
    pub ts_fuzzy: Option<RawFuzzy>,
}

/// `[system]`: the matrices of (3-1).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSystem {
    #[serde(rename = "A")]
    pub a: Option<Value>,
    #[serde(rename = "B")]
    pub b: Option<Value>,
    #[serde(rename = "C")]
    pub c: Option<Value>,
    #[serde(rename = "D")]
    pub d: Option<Value>,
}

/// `[unknown_inputs]`: the decoupled and un-decoupled unknown inputs of (4-1).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawUnknownInputs {
    #[serde(rename = "B_d1")]
    pub b_d1: Option<Value>,
    #[serde(rename = "B_d2")]
    pub b_d2: Option<Value>,
    #[serde(rename = "D_d")]
    pub d_d: Option<Value>,
}

/// `[stochastic]`: the Brownian terms of (5-3-1).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawStochastic {
    #[serde(rename = "W")]
    pub w: Option<Value>,
    #[serde(rename = "G")]
    pub g: Option<Value>,
}

/// `[faults]`: explicit fault distribution matrices.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFaults {
    #[serde(rename = "B_f")]
    pub b_f: Option<Value>,
    #[serde(rename = "D_f")]
    pub d_f: Option<Value>,
    #[serde(default)]
    pub names: Vec<String>,
}

/// One `[[fault]]` entry.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFault {
    pub name: Option<String>,
    pub kind: Option<Spanned<String>>,
    pub input: Option<Value>,
    pub output: Option<Value>,
    pub column: Option<Value>,
}

/// `[nonlinearity]`. The keys a class takes are checked by the validation pass.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawNonlinearity {
    pub class: Option<Spanned<String>>,
    pub theta: Option<Value>,
    pub rho1: Option<Value>,
    pub rho2: Option<Value>,
}

/// `[ts_fuzzy]`: premises on grids and one rule per grid point (4-1).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFuzzy {
    #[serde(default)]
    pub premise: Vec<RawPremise>,
    #[serde(default)]
    pub rule: Vec<RawRule>,
    pub output_rule: Option<Value>,
    pub membership: Option<Spanned<String>>,
}

/// One `[[ts_fuzzy.premise]]`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPremise {
    pub name: Option<String>,
    pub grid: Option<Value>,
}

/// One `[[ts_fuzzy.rule]]`: its grid point and the matrices it gives itself.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRule {
    /// A label for people (checked to be a string, not used).
    #[allow(dead_code)]
    pub name: Option<String>,
    pub at: Option<Value>,
    #[serde(rename = "A")]
    pub a: Option<Value>,
    #[serde(rename = "B")]
    pub b: Option<Value>,
    #[serde(rename = "C")]
    pub c: Option<Value>,
    #[serde(rename = "B_f")]
    pub b_f: Option<Value>,
    #[serde(rename = "B_d1")]
    pub b_d1: Option<Value>,
    #[serde(rename = "B_d2")]
    pub b_d2: Option<Value>,
    #[serde(rename = "W")]
    pub w: Option<Value>,
}

impl RawRule {
    /// The matrix keys this rule gives itself.
    pub fn defined(&self) -> Vec<String> {
        [
            ("A", &self.a),
            ("B", &self.b),
            ("C", &self.c),
            ("B_f", &self.b_f),
            ("B_d1", &self.b_d1),
            ("B_d2", &self.b_d2),
            ("W", &self.w),
        ]
        .into_iter()
        .filter(|(_, m)| m.is_some())
        .map(|(k, _)| k.to_owned())
        .collect()
    }
}
