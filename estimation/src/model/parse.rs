//! TOML → [`Model`], with spans for messages (`toml::de::DeTable::parse`). Every problem found
//! is collected; the model is built only when there are none. The format is documented in
//! `MODELS.md`.

use std::collections::HashMap;
use std::ops::Range;

use nalgebra::DMatrix;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::{
    Fault, FaultKind, Fuzzy, Issue, LocalModel, Model, ModelError, Nonlinearity, Position, Premise,
    Problem, Stochastic,
};

const ROOT_KEYS: &[&str] = &[
    "name",
    "source",
    "states",
    "inputs",
    "outputs",
    "system",
    "fault",
    "faults",
    "unknown_inputs",
    "nonlinearity",
    "stochastic",
    "ts_fuzzy",
];
const CLASSES: &str = "linear, lipschitz, quadratic_inner_bounded, stochastic, ts_fuzzy";

/// Parses `text` (named `origin` in messages) into a validated model.
pub(super) fn parse(text: &str, origin: &str) -> Result<Model, ModelError> {
    let root = match DeTable::parse(text) {
        Ok(root) => root,
        Err(err) => {
            let at = textfile::locate(text, err.span().map_or(0, |s| s.start));
            return Err(ModelError::Syntax {
                file: origin.to_owned(),
                line: at.line,
                column: at.column,
                message: err.message().trim().to_owned(),
            });
        }
    };
    let mut parser = Parser::new(text, origin);
    let draft = parser.model(root.get_ref());
    match draft {
        Some(draft) if parser.problems.is_empty() => {
            let model = draft.model;
            let names = draft.rule_keys;
            let key = |matrix: &str, rule: Option<usize>| match rule {
                Some(i)
                    if names
                        .get(i)
                        .is_some_and(|keys| keys.iter().any(|k| k == matrix)) =>
                {
                    format!("ts_fuzzy.rule[{}].{matrix}", i + 1)
                }
                _ => matrix.to_owned(),
            };
            for issue in model.size_issues(&key) {
                let place = parser.places.get(issue.key()).copied();
                parser.report(place, issue);
            }
            if parser.problems.is_empty() {
                Ok(model)
            } else {
                Err(parser.finish())
            }
        }
        _ => Err(parser.finish()),
    }
}

/// A model that parsed, before the size checks, with the keys each T-S rule defined itself.
struct Draft {
    model: Model,
    rule_keys: Vec<Vec<String>>,
}

/// The matrices a rule (or the whole non-fuzzy model) ends up with, before faults are built.
struct RuleParts {
    a: Option<DMatrix<f64>>,
    b: Option<DMatrix<f64>>,
    c: Option<DMatrix<f64>>,
    b_f: Option<DMatrix<f64>>,
    b_d1: Option<DMatrix<f64>>,
    b_d2: Option<DMatrix<f64>>,
    w: Option<DMatrix<f64>>,
    keys: Vec<String>,
}

/// A rule's matrices once shared defaults are applied (`b_f` stays optional until the faults
/// are built).
struct Resolved {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    b_f: Option<DMatrix<f64>>,
    b_d1: DMatrix<f64>,
    b_d2: DMatrix<f64>,
    w: Option<DMatrix<f64>>,
}

/// One `[[fault]]` entry.
struct FaultSpec {
    name: Option<String>,
    kind: SpecKind,
    column: Option<Vec<f64>>,
    place: Option<usize>,
    label: String,
}

enum SpecKind {
    Actuator(Option<usize>),
    Sensor(usize),
}

type Value<'i> = Spanned<DeValue<'i>>;

/// The walk over the document. A problem's place is the byte offset of its key or value
/// (`textfile` turns it into line, column and source line when it is reported).
struct Parser<'a> {
    text: &'a str,
    origin: &'a str,
    problems: Vec<Problem>,
    places: HashMap<String, usize>,
}

impl<'a> Parser<'a> {
    fn new(text: &'a str, origin: &'a str) -> Self {
        Self {
            text,
            origin,
            problems: Vec::new(),
            places: HashMap::new(),
        }
    }

    fn finish(self) -> ModelError {
        ModelError::Invalid {
            file: self.origin.to_owned(),
            problems: self.problems,
        }
    }

    /// The place of `span`: its start.
    #[allow(clippy::unused_self, clippy::unnecessary_wraps)]
    fn place(&self, span: &Range<usize>) -> Option<usize> {
        Some(span.start)
    }

    /// The recorded place of `key`, or `fallback`.
    fn place_of(&self, key: &str, fallback: Option<usize>) -> Option<usize> {
        self.places.get(key).copied().or(fallback)
    }

    fn report(&mut self, place: Option<usize>, issue: Issue) {
        let problem = Problem::new(self.origin, issue);
        self.problems.push(match place {
            Some(start) => {
                // Underline the word written there (a key, a number, a row's opening bracket).
                let rest = self.text.get(start..).unwrap_or_default();
                let len = rest
                    .find(|c: char| c.is_whitespace() || c == '=' || c == ',')
                    .unwrap_or(rest.len());
                problem.located(self.text, &(start..start + len.max(1)))
            }
            None => problem,
        });
    }

    /// Reports every key of `table` outside `allowed`.
    fn keys(&mut self, table: &DeTable<'_>, allowed: &[&str], context: &str) {
        for (key, _) in table.iter() {
            let name: &str = key.get_ref();
            if allowed.contains(&name) {
                continue;
            }
            let hint = if name == "B_d" || name == "Bd" {
                ": split the unknown inputs into `B_d1` (decoupled) and `B_d2` (un-decoupled)"
                    .to_owned()
            } else if let Some(close) = textfile::closest(name, allowed.iter().copied()) {
                format!(": did you mean `{close}`?")
            } else {
                format!(" (allowed: {})", allowed.join(", "))
            };
            let place = self.place(&key.span());
            self.report(
                place,
                Issue::UnknownKey {
                    key: name.to_owned(),
                    context: context.to_owned(),
                    hint,
                },
            );
        }
    }

    /// The sub-table `key` of `table`, with the place of its key.
    fn table<'t, 'i>(
        &mut self,
        table: &'t DeTable<'i>,
        key: &str,
        full: &str,
    ) -> Option<(&'t DeTable<'i>, Option<usize>)> {
        let (k, v) = table.get_key_value(key)?;
        let place = self.place(&k.span());
        match v.get_ref() {
            DeValue::Table(t) => Some((t, place)),
            other => {
                self.report(
                    place,
                    Issue::WrongType {
                        key: full.to_owned(),
                        expected: "a table".to_owned(),
                        found: describe(other),
                    },
                );
                None
            }
        }
    }

    /// The array of tables `key` of `table` (e.g. `[[fault]]`), each with its place.
    fn tables<'t, 'i>(
        &mut self,
        table: &'t DeTable<'i>,
        key: &str,
        full: &str,
    ) -> Vec<(&'t DeTable<'i>, Option<usize>)> {
        let Some((k, v)) = table.get_key_value(key) else {
            return Vec::new();
        };
        let key_place = self.place(&k.span());
        let DeValue::Array(items) = v.get_ref() else {
            self.report(
                key_place,
                Issue::WrongType {
                    key: full.to_owned(),
                    expected: format!("an array of tables ([[{full}]])"),
                    found: describe(v.get_ref()),
                },
            );
            return Vec::new();
        };
        let mut out = Vec::new();
        for item in items.iter() {
            let place = self.place(&item.span()).or(key_place);
            match item.get_ref() {
                DeValue::Table(t) => out.push((t, place)),
                other => self.report(
                    place,
                    Issue::WrongType {
                        key: full.to_owned(),
                        expected: "a table".to_owned(),
                        found: describe(other),
                    },
                ),
            }
        }
        out
    }

    fn scalar(&mut self, value: &Value<'_>, key: &str, at: Position) -> Option<f64> {
        let place = self.place(&value.span());
        match value.get_ref() {
            DeValue::Integer(i) => {
                let digits = i.as_str().replace('_', "");
                match i64::from_str_radix(&digits, i.radix()) {
                    // Integers in models are small; i64 → f64 is exact below 2^53.
                    #[allow(clippy::cast_precision_loss)]
                    Ok(v) => Some(v as f64),
                    Err(_) => {
                        self.report(
                            place,
                            Issue::NotNumeric {
                                key: key.to_owned(),
                                at,
                                found: format!("the integer {i} (out of range)"),
                            },
                        );
                        None
                    }
                }
            }
            DeValue::Float(f) => {
                let text = f.as_str().replace('_', "");
                match text.parse::<f64>() {
                    Ok(v) if v.is_finite() => Some(v),
                    Ok(_) => {
                        self.report(
                            place,
                            Issue::NotFinite {
                                key: key.to_owned(),
                                at,
                                text: f.as_str().to_owned(),
                            },
                        );
                        None
                    }
                    Err(_) => {
                        let lower = text.to_ascii_lowercase();
                        let issue = if lower.contains("nan") || lower.contains("inf") {
                            Issue::NotFinite {
                                key: key.to_owned(),
                                at,
                                text: f.as_str().to_owned(),
                            }
                        } else {
                            Issue::NotNumeric {
                                key: key.to_owned(),
                                at,
                                found: format!("`{}`", f.as_str()),
                            }
                        };
                        self.report(place, issue);
                        None
                    }
                }
            }
            other => {
                self.report(
                    place,
                    Issue::NotNumeric {
                        key: key.to_owned(),
                        at,
                        found: describe(other),
                    },
                );
                None
            }
        }
    }

    /// A number (integer or float, finite) at `key`.
    fn number(&mut self, table: &DeTable<'_>, key: &str, full: &str) -> Option<f64> {
        let (k, v) = table.get_key_value(key)?;
        let place = self.place(&k.span());
        if let Some(place) = place {
            self.places.insert(full.to_owned(), place);
        }
        self.scalar(v, full, Position::Whole)
    }

    fn string(&mut self, table: &DeTable<'_>, key: &str, full: &str) -> Option<String> {
        let (k, v) = table.get_key_value(key)?;
        match v.get_ref() {
            DeValue::String(s) => Some(s.to_string()),
            other => {
                let place = self.place(&k.span());
                self.report(
                    place,
                    Issue::WrongType {
                        key: full.to_owned(),
                        expected: "a string".to_owned(),
                        found: describe(other),
                    },
                );
                None
            }
        }
    }

    fn strings(&mut self, table: &DeTable<'_>, key: &str) -> Vec<String> {
        let Some((k, v)) = table.get_key_value(key) else {
            return Vec::new();
        };
        let place = self.place(&k.span());
        let strings = match v.get_ref() {
            DeValue::Array(items) => items
                .iter()
                .map(|item| match item.get_ref() {
                    DeValue::String(s) => Some(s.to_string()),
                    _ => None,
                })
                .collect::<Option<Vec<String>>>(),
            _ => None,
        };
        strings.unwrap_or_else(|| {
            self.report(
                place,
                Issue::WrongType {
                    key: key.to_owned(),
                    expected: "an array of strings".to_owned(),
                    found: describe(v.get_ref()),
                },
            );
            Vec::new()
        })
    }

    /// A flat array of numbers at `key`.
    fn vector(&mut self, table: &DeTable<'_>, key: &str, full: &str) -> Option<Vec<f64>> {
        let (k, v) = table.get_key_value(key)?;
        let place = self.place(&k.span());
        if let Some(place) = place {
            self.places.insert(full.to_owned(), place);
        }
        let DeValue::Array(items) = v.get_ref() else {
            self.report(
                place,
                Issue::WrongType {
                    key: full.to_owned(),
                    expected: "an array of numbers".to_owned(),
                    found: describe(v.get_ref()),
                },
            );
            return None;
        };
        let mut out = Vec::with_capacity(items.len());
        let mut ok = true;
        for (i, item) in items.iter().enumerate() {
            match self.scalar(item, full, Position::Entry(i + 1)) {
                Some(x) => out.push(x),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    /// A 1-based index at `key`, returned 0-based.
    fn index(&mut self, table: &DeTable<'_>, key: &str, full: &str) -> Option<usize> {
        let (k, v) = table.get_key_value(key)?;
        let place = self.place(&k.span());
        if let Some(place) = place {
            self.places.insert(full.to_owned(), place);
        }
        let parsed = match v.get_ref() {
            DeValue::Integer(i) => {
                i64::from_str_radix(&i.as_str().replace('_', ""), i.radix()).ok()
            }
            _ => None,
        };
        match parsed.and_then(|i| usize::try_from(i).ok()) {
            Some(i) if i >= 1 => Some(i - 1),
            _ => {
                self.report(
                    place,
                    Issue::Invalid {
                        key: full.to_owned(),
                        message: format!(
                            "expected a positive integer (numbering starts at 1), found {}",
                            describe(v.get_ref())
                        ),
                    },
                );
                None
            }
        }
    }

    /// A matrix written as an array of rows at `key`; records the place of the key under `full`.
    fn matrix(&mut self, table: &DeTable<'_>, key: &str, full: &str) -> Option<DMatrix<f64>> {
        let (k, v) = table.get_key_value(key)?;
        let place = self.place(&k.span());
        if let Some(place) = place {
            self.places.insert(full.to_owned(), place);
        }
        let DeValue::Array(rows) = v.get_ref() else {
            let hint = match v.get_ref() {
                DeValue::Integer(_) | DeValue::Float(_) => {
                    "; a 1×1 matrix is written [[x]]".to_owned()
                }
                _ => format!(", found {}", describe(v.get_ref())),
            };
            self.report(
                place,
                Issue::NotMatrix {
                    key: full.to_owned(),
                    hint,
                },
            );
            return None;
        };
        if rows.is_empty() {
            self.report(
                place,
                Issue::Empty {
                    key: full.to_owned(),
                    hint: "omit it for a matrix without columns, or give at least one row"
                        .to_owned(),
                },
            );
            return None;
        }
        let mut entries: Vec<f64> = Vec::new();
        let mut width: Option<usize> = None;
        let mut ok = true;
        for (r, row) in rows.iter().enumerate() {
            let row_place = self.place(&row.span()).or(place);
            let DeValue::Array(cells) = row.get_ref() else {
                let hint = match row.get_ref() {
                    DeValue::Integer(_) | DeValue::Float(_) => {
                        "; write a column vector as [[1.0], [2.0]] and a row vector as \
                         [[1.0, 2.0]]"
                            .to_owned()
                    }
                    other => format!("; row {} is {}", r + 1, describe(other)),
                };
                self.report(
                    row_place,
                    Issue::NotMatrix {
                        key: full.to_owned(),
                        hint,
                    },
                );
                return None;
            };
            match width {
                None => width = Some(cells.len()),
                Some(w) if w != cells.len() => {
                    self.report(
                        row_place,
                        Issue::Ragged {
                            key: full.to_owned(),
                            row: r + 1,
                            len: cells.len(),
                            expected: w,
                        },
                    );
                    ok = false;
                    continue;
                }
                Some(_) => {}
            }
            for (c, cell) in cells.iter().enumerate() {
                match self.scalar(cell, full, Position::Cell(r + 1, c + 1)) {
                    Some(x) => entries.push(x),
                    None => ok = false,
                }
            }
        }
        let cols = width.unwrap_or(0);
        if ok && cols == 0 {
            self.report(
                place,
                Issue::Empty {
                    key: full.to_owned(),
                    hint: "its rows have no entries; omit it for a matrix without columns"
                        .to_owned(),
                },
            );
            return None;
        }
        ok.then(|| DMatrix::from_row_slice(rows.len(), cols, &entries))
    }

    fn model(&mut self, root: &DeTable<'_>) -> Option<Draft> {
        self.keys(root, ROOT_KEYS, "the top level");
        let name = self.string(root, "name", "name");
        let source = self.string(root, "source", "source");
        let state_names = self.strings(root, "states");
        let input_names = self.strings(root, "inputs");
        let output_names = self.strings(root, "outputs");

        let nonlinearity_table = self.table(root, "nonlinearity", "nonlinearity");
        let class = self.class(nonlinearity_table);
        let fuzzy_class = matches!(class, Some(Class::TsFuzzy));

        let system = self.table(root, "system", "system");
        let system_place = system.and_then(|(_, l)| l);
        let (a, b, c, d) = match system {
            Some((t, _)) => {
                let allowed: &[&str] = if fuzzy_class {
                    &["B", "C", "D", "A"]
                } else {
                    &["A", "B", "C", "D"]
                };
                self.keys(t, allowed, "[system]");
                if fuzzy_class && t.contains_key("A") {
                    let place = t
                        .get_key_value("A")
                        .and_then(|(k, _)| self.place(&k.span()));
                    self.report(
                        place,
                        Issue::Invalid {
                            key: "A".to_owned(),
                            message: "a ts_fuzzy model gives `A` in each [[ts_fuzzy.rule]], not \
                                      in [system]"
                                .to_owned(),
                        },
                    );
                }
                let a = if fuzzy_class {
                    None
                } else {
                    self.matrix(t, "A", "A")
                };
                (
                    a,
                    self.matrix(t, "B", "B"),
                    self.matrix(t, "C", "C"),
                    self.matrix(t, "D", "D"),
                )
            }
            None => (None, None, None, None),
        };

        let unknown = self.table(root, "unknown_inputs", "unknown_inputs");
        let (b_d1, b_d2, d_d) = match unknown {
            Some((t, _)) => {
                self.keys(t, &["B_d1", "B_d2", "D_d"], "[unknown_inputs]");
                (
                    self.matrix(t, "B_d1", "B_d1"),
                    self.matrix(t, "B_d2", "B_d2"),
                    self.matrix(t, "D_d", "D_d"),
                )
            }
            None => (None, None, None),
        };

        let stochastic_table = self.table(root, "stochastic", "stochastic");
        let (w, g) = match stochastic_table {
            Some((t, _)) => {
                self.keys(t, &["W", "G"], "[stochastic]");
                (self.matrix(t, "W", "W"), self.matrix(t, "G", "G"))
            }
            None => (None, None),
        };
        let stochastic = stochastic_table.is_some();
        if matches!(class, Some(Class::Stochastic)) && !stochastic {
            let place = nonlinearity_table.and_then(|(_, l)| l);
            self.report(
                place,
                Issue::MissingMatrix {
                    key: "W".to_owned(),
                    what: "class = \"stochastic\" needs a [stochastic] table with `W` (and \
                           optionally `G`), the Brownian terms of (5-3-1)"
                        .to_owned(),
                },
            );
        }

        // Rules: one from [system] for a non-fuzzy model, one per [[ts_fuzzy.rule]] otherwise.
        let ts_table = self.table(root, "ts_fuzzy", "ts_fuzzy");
        let (rule_parts, fuzzy) = if fuzzy_class {
            let Some((ts, ts_place)) = ts_table else {
                let place = nonlinearity_table.and_then(|(_, l)| l);
                self.report(
                    place,
                    Issue::MissingValue {
                        key: "ts_fuzzy".to_owned(),
                        what: "class = \"ts_fuzzy\" needs a [ts_fuzzy] table with premises and \
                               [[ts_fuzzy.rule]] entries"
                            .to_owned(),
                    },
                );
                return None;
            };
            self.fuzzy(ts, ts_place)?
        } else {
            if let Some((_, place)) = ts_table {
                self.report(
                    place,
                    Issue::Invalid {
                        key: "ts_fuzzy".to_owned(),
                        message: "a [ts_fuzzy] table needs class = \"ts_fuzzy\" in \
                                  [nonlinearity]"
                            .to_owned(),
                    },
                );
            }
            let parts = RuleParts {
                a: None,
                b: None,
                c: None,
                b_f: None,
                b_d1: None,
                b_d2: None,
                w: None,
                keys: Vec::new(),
            };
            (vec![parts], None)
        };

        // Faults: a [[fault]] list or an explicit [faults] table.
        let fault_list = self.tables(root, "fault", "fault");
        let explicit = self.table(root, "faults", "faults");
        let rule_b_f = rule_parts.iter().any(|r| r.b_f.is_some());
        if !fault_list.is_empty() && (explicit.is_some() || rule_b_f) {
            let place = fault_list.first().and_then(|(_, l)| *l);
            self.report(
                place,
                Issue::Invalid {
                    key: "fault".to_owned(),
                    message:
                        "give the faults either as a [[fault]] list or as explicit `B_f`/`D_f` \
                              ([faults] table or per rule), not both"
                            .to_owned(),
                },
            );
        }
        let specs = self.fault_specs(&fault_list);
        let (shared_b_f, shared_d_f, fault_names) = match explicit {
            Some((t, _)) => {
                self.keys(t, &["B_f", "D_f", "names"], "[faults]");
                let names = self.strings(t, "names");
                (
                    self.matrix(t, "B_f", "B_f"),
                    self.matrix(t, "D_f", "D_f"),
                    names,
                )
            }
            None => (None, None, Vec::new()),
        };

        // Resolve every rule's matrices.
        let system_has = |key: &str| system.is_some_and(|(t, _)| t.contains_key(key));
        if !fuzzy_class && !system_has("A") {
            self.report(
                system_place,
                Issue::MissingMatrix {
                    key: "A".to_owned(),
                    what: "the state matrix of (3-1), in [system]".to_owned(),
                },
            );
        }
        if !system_has("C") && rule_parts.iter().any(|r| !r.keys.iter().any(|k| k == "C")) {
            self.report(
                system_place,
                Issue::MissingMatrix {
                    key: "C".to_owned(),
                    what: "the output matrix of (3-1), in [system] (or in every \
                           [[ts_fuzzy.rule]])"
                        .to_owned(),
                },
            );
        }
        let mut rules: Vec<Resolved> = Vec::new();
        let mut rule_keys = Vec::new();
        for parts in rule_parts {
            let (Some(a_i), Some(c_i)) =
                (parts.a.or_else(|| a.clone()), parts.c.or_else(|| c.clone()))
            else {
                continue;
            };
            let n = a_i.nrows();
            let zeros = || DMatrix::zeros(n, 0);
            rules.push(Resolved {
                b: parts.b.or_else(|| b.clone()).unwrap_or_else(zeros),
                b_d1: parts.b_d1.or_else(|| b_d1.clone()).unwrap_or_else(zeros),
                b_d2: parts.b_d2.or_else(|| b_d2.clone()).unwrap_or_else(zeros),
                w: parts.w.or_else(|| w.clone()),
                b_f: parts.b_f.or_else(|| shared_b_f.clone()),
                a: a_i,
                c: c_i,
            });
            rule_keys.push(parts.keys);
        }
        if !self.problems.is_empty() {
            return None;
        }
        let Resolved {
            a: a0,
            b: b0,
            c: c0,
            ..
        } = rules.first()?;
        let n = a0.nrows();
        let m = b0.ncols();
        let p = c0.nrows();

        // Build the fault distribution.
        let explicit_mode = explicit.is_some() || rules.iter().any(|r| r.b_f.is_some());
        let (faults, d_f, b_fs): (Vec<Fault>, DMatrix<f64>, Vec<DMatrix<f64>>) = if explicit_mode {
            let l_f = shared_d_f
                .as_ref()
                .map(DMatrix::ncols)
                .or_else(|| {
                    rules
                        .iter()
                        .find_map(|r| r.b_f.as_ref().map(DMatrix::ncols))
                })
                .unwrap_or(0);
            if explicit.is_some()
                && shared_d_f.is_none()
                && shared_b_f.is_none()
                && !rules.iter().any(|r| r.b_f.is_some())
            {
                let place = explicit.and_then(|(_, l)| l);
                self.report(
                    place,
                    Issue::MissingMatrix {
                        key: "B_f".to_owned(),
                        what: "a [faults] table needs `B_f`, `D_f` or both (or use a [[fault]] \
                               list)"
                            .to_owned(),
                    },
                );
                return None;
            }
            if !fault_names.is_empty() && fault_names.len() != l_f {
                let place = explicit.and_then(|(_, l)| l);
                self.report(
                    place,
                    Issue::Invalid {
                        key: "faults.names".to_owned(),
                        message: format!("{} names for {l_f} fault columns", fault_names.len()),
                    },
                );
            }
            let faults = (0..l_f)
                .map(|j| Fault {
                    name: fault_names.get(j).cloned(),
                    kind: FaultKind::Given,
                })
                .collect();
            let d_f = shared_d_f.unwrap_or_else(|| DMatrix::zeros(p, l_f));
            let b_fs = rules
                .iter()
                .map(|r| {
                    r.b_f
                        .clone()
                        .unwrap_or_else(|| DMatrix::zeros(r.a.nrows(), l_f))
                })
                .collect();
            (faults, d_f, b_fs)
        } else {
            let l_f = specs.len();
            let mut d_f = DMatrix::zeros(p, l_f);
            let mut b_fs: Vec<DMatrix<f64>> = rules
                .iter()
                .map(|r| DMatrix::zeros(r.a.nrows(), l_f))
                .collect();
            let mut faults = Vec::with_capacity(l_f);
            for (j, spec) in specs.iter().enumerate() {
                match (&spec.kind, &spec.column) {
                    (SpecKind::Actuator(_), Some(column)) => {
                        if column.len() == n {
                            let column = nalgebra::DVector::from_column_slice(column);
                            // A rule with another n is reported by the size checks.
                            for b_f in b_fs.iter_mut().filter(|b_f| b_f.nrows() == n) {
                                b_f.set_column(j, &column);
                            }
                        } else {
                            self.report(
                                self.place_of(&format!("{}.column", spec.label), spec.place),
                                Issue::Invalid {
                                    key: format!("{}.column", spec.label),
                                    message: format!(
                                        "has {} entries but `A` is {n}×{n}: expected {n}",
                                        column.len()
                                    ),
                                },
                            );
                        }
                    }
                    (SpecKind::Actuator(Some(input)), None) => {
                        if *input < m {
                            for (b_f, rule) in b_fs.iter_mut().zip(&rules) {
                                if *input < rule.b.ncols() && rule.b.nrows() == b_f.nrows() {
                                    b_f.set_column(j, &rule.b.column(*input));
                                }
                            }
                        } else {
                            self.report(
                                self.place_of(&format!("{}.input", spec.label), spec.place),
                                Issue::Invalid {
                                    key: format!("{}.input", spec.label),
                                    message: format!(
                                        "input {} does not exist: `B` is {n}×{m}",
                                        input + 1
                                    ),
                                },
                            );
                        }
                    }
                    (SpecKind::Actuator(None), None) => {}
                    (SpecKind::Sensor(output), column) => {
                        if *output >= p {
                            self.report(
                                self.place_of(&format!("{}.output", spec.label), spec.place),
                                Issue::Invalid {
                                    key: format!("{}.output", spec.label),
                                    message: format!(
                                        "output {} does not exist: `C` is {p}×{}",
                                        output + 1,
                                        c0.ncols()
                                    ),
                                },
                            );
                        } else if let Some(column) = column {
                            if column.len() == p {
                                let column = nalgebra::DVector::from_column_slice(column);
                                d_f.set_column(j, &column);
                            } else {
                                self.report(
                                    self.place_of(&format!("{}.column", spec.label), spec.place),
                                    Issue::Invalid {
                                        key: format!("{}.column", spec.label),
                                        message: format!(
                                            "has {} entries but `C` has {p} rows: expected {p}",
                                            column.len()
                                        ),
                                    },
                                );
                            }
                        } else if let Some(cell) = d_f.get_mut((*output, j)) {
                            *cell = 1.0;
                        }
                    }
                }
                let kind = match spec.kind {
                    SpecKind::Actuator(input) => FaultKind::Actuator { input },
                    SpecKind::Sensor(output) => FaultKind::Sensor { output },
                };
                faults.push(Fault {
                    name: spec.name.clone(),
                    kind,
                });
            }
            (faults, d_f, b_fs)
        };
        if !self.problems.is_empty() {
            return None;
        }

        let nonlinearity = match class? {
            Class::Linear | Class::Stochastic => Nonlinearity::Linear,
            Class::Lipschitz(theta) => Nonlinearity::Lipschitz { theta },
            Class::QuadraticInnerBounded(rho1, rho2) => {
                Nonlinearity::QuadraticInnerBounded { rho1, rho2 }
            }
            Class::TsFuzzy => Nonlinearity::TsFuzzy(fuzzy?),
        };
        let rules = rules
            .into_iter()
            .zip(b_fs)
            .map(|(r, b_f)| LocalModel {
                a: r.a,
                b: r.b,
                c: r.c,
                b_f,
                b_d1: r.b_d1,
                b_d2: r.b_d2,
                w: r.w,
            })
            .collect();
        let model = Model {
            name,
            source,
            origin: self.origin.to_owned(),
            state_names,
            input_names,
            output_names,
            rules,
            d: d.unwrap_or_else(|| DMatrix::zeros(p, m)),
            d_f,
            d_d: d_d.unwrap_or_else(|| DMatrix::zeros(p, 0)),
            faults,
            nonlinearity,
            stochastic: stochastic.then(|| Stochastic {
                g: g.unwrap_or_else(|| DMatrix::zeros(p, 0)),
            }),
        };
        Some(Draft { model, rule_keys })
    }

    fn class(&mut self, table: Option<(&DeTable<'_>, Option<usize>)>) -> Option<Class> {
        let Some((t, place)) = table else {
            return Some(Class::Linear);
        };
        let Some(name) = self.string(t, "class", "nonlinearity.class") else {
            if !t.contains_key("class") {
                self.report(
                    place,
                    Issue::MissingValue {
                        key: "nonlinearity.class".to_owned(),
                        what: format!("one of {CLASSES}"),
                    },
                );
            }
            return None;
        };
        let class_place = t
            .get_key_value("class")
            .and_then(|(k, _)| self.place(&k.span()));
        match name.as_str() {
            "linear" => {
                self.keys(t, &["class"], "[nonlinearity] (class linear)");
                Some(Class::Linear)
            }
            "stochastic" => {
                self.keys(t, &["class"], "[nonlinearity] (class stochastic)");
                Some(Class::Stochastic)
            }
            "ts_fuzzy" => {
                self.keys(t, &["class"], "[nonlinearity] (class ts_fuzzy)");
                Some(Class::TsFuzzy)
            }
            "lipschitz" => {
                self.keys(t, &["class", "theta"], "[nonlinearity] (class lipschitz)");
                let Some(theta) = self.number(t, "theta", "nonlinearity.theta") else {
                    if !t.contains_key("theta") {
                        self.report(
                            class_place,
                            Issue::MissingValue {
                                key: "nonlinearity.theta".to_owned(),
                                what: "the Lipschitz constant θ of (3-24)".to_owned(),
                            },
                        );
                    }
                    return None;
                };
                if theta < 0.0 {
                    let place = self.places.get("nonlinearity.theta").copied();
                    self.report(
                        place,
                        Issue::Invalid {
                            key: "nonlinearity.theta".to_owned(),
                            message: format!("a Lipschitz constant is ≥ 0, found {theta}"),
                        },
                    );
                    return None;
                }
                Some(Class::Lipschitz(theta))
            }
            "quadratic_inner_bounded" => {
                self.keys(
                    t,
                    &["class", "rho1", "rho2"],
                    "[nonlinearity] (class quadratic_inner_bounded)",
                );
                let rho1 = self.number(t, "rho1", "nonlinearity.rho1");
                let rho2 = self.number(t, "rho2", "nonlinearity.rho2");
                for (key, present) in [
                    ("rho1", t.contains_key("rho1")),
                    ("rho2", t.contains_key("rho2")),
                ] {
                    if !present {
                        self.report(
                            class_place,
                            Issue::MissingValue {
                                key: format!("nonlinearity.{key}"),
                                what: "ρ1 and ρ2 of the quadratic inner-bounded condition \
                                       (5-3-3)"
                                    .to_owned(),
                            },
                        );
                    }
                }
                Some(Class::QuadraticInnerBounded(rho1?, rho2?))
            }
            other => {
                self.report(
                    class_place,
                    Issue::Invalid {
                        key: "nonlinearity.class".to_owned(),
                        message: format!("unknown class \"{other}\" (expected one of {CLASSES})"),
                    },
                );
                None
            }
        }
    }

    fn fault_specs(&mut self, list: &[(&DeTable<'_>, Option<usize>)]) -> Vec<FaultSpec> {
        let mut specs = Vec::new();
        for (j, (t, place)) in list.iter().enumerate() {
            let label = format!("fault[{}]", j + 1);
            self.keys(
                t,
                &["name", "kind", "input", "output", "column"],
                &format!("[[fault]] {}", j + 1),
            );
            let name = self.string(t, "name", &format!("{label}.name"));
            let kind = self.string(t, "kind", &format!("{label}.kind"));
            let column = self.vector(t, "column", &format!("{label}.column"));
            let kind = match kind.as_deref() {
                Some("actuator") => {
                    if t.contains_key("output") {
                        self.report(
                            *place,
                            Issue::Invalid {
                                key: format!("{label}.output"),
                                message: "an actuator fault names an `input`, not an `output`"
                                    .to_owned(),
                            },
                        );
                    }
                    let input = self.index(t, "input", &format!("{label}.input"));
                    if input.is_none() && column.is_none() && !t.contains_key("input") {
                        self.report(
                            *place,
                            Issue::MissingValue {
                                key: format!("{label}.input"),
                                what: "an actuator fault needs `input` (its column of B) or a \
                                       `column`"
                                    .to_owned(),
                            },
                        );
                        continue;
                    }
                    SpecKind::Actuator(input)
                }
                Some("sensor") => {
                    if t.contains_key("input") {
                        self.report(
                            *place,
                            Issue::Invalid {
                                key: format!("{label}.input"),
                                message: "a sensor fault names an `output`, not an `input`"
                                    .to_owned(),
                            },
                        );
                    }
                    let Some(output) = self.index(t, "output", &format!("{label}.output")) else {
                        if !t.contains_key("output") {
                            self.report(
                                *place,
                                Issue::MissingValue {
                                    key: format!("{label}.output"),
                                    what: "a sensor fault needs the `output` it corrupts"
                                        .to_owned(),
                                },
                            );
                        }
                        continue;
                    };
                    SpecKind::Sensor(output)
                }
                Some(other) => {
                    self.report(
                        *place,
                        Issue::Invalid {
                            key: format!("{label}.kind"),
                            message: format!(
                                "unknown kind \"{other}\" (expected \"actuator\" or \"sensor\")"
                            ),
                        },
                    );
                    continue;
                }
                None => {
                    if !t.contains_key("kind") {
                        self.report(
                            *place,
                            Issue::MissingValue {
                                key: format!("{label}.kind"),
                                what: "\"actuator\" or \"sensor\"".to_owned(),
                            },
                        );
                    }
                    continue;
                }
            };
            specs.push(FaultSpec {
                name,
                kind,
                column,
                place: *place,
                label,
            });
        }
        specs
    }

    fn fuzzy(
        &mut self,
        ts: &DeTable<'_>,
        ts_place: Option<usize>,
    ) -> Option<(Vec<RuleParts>, Option<Fuzzy>)> {
        self.keys(
            ts,
            &["premise", "rule", "output_rule", "membership"],
            "[ts_fuzzy]",
        );
        let membership = self.string(ts, "membership", "ts_fuzzy.membership");
        if let Some(kind) = membership.filter(|k| k != "triangular") {
            let place = ts
                .get_key_value("membership")
                .and_then(|(k, _)| self.place(&k.span()));
            self.report(
                place,
                Issue::Invalid {
                    key: "ts_fuzzy.membership".to_owned(),
                    message: format!("unknown membership \"{kind}\" (only \"triangular\")"),
                },
            );
        }
        let output_rule = self
            .index(ts, "output_rule", "ts_fuzzy.output_rule")
            .unwrap_or(0);
        let mut premises = Vec::new();
        for (j, (t, place)) in self
            .tables(ts, "premise", "ts_fuzzy.premise")
            .into_iter()
            .enumerate()
        {
            let label = format!("ts_fuzzy.premise[{}]", j + 1);
            self.keys(
                t,
                &["name", "grid"],
                &format!("[[ts_fuzzy.premise]] {}", j + 1),
            );
            let name = self.string(t, "name", &format!("{label}.name"));
            let grid = self.vector(t, "grid", &format!("{label}.grid"));
            if !t.contains_key("name") || !t.contains_key("grid") {
                self.report(
                    place,
                    Issue::MissingValue {
                        key: label.clone(),
                        what: "a premise needs a `name` and a `grid` of values".to_owned(),
                    },
                );
                continue;
            }
            let (Some(name), Some(grid)) = (name, grid) else {
                continue;
            };
            if grid.is_empty() || grid.windows(2).any(|w| matches!(w, [a, b] if b <= a)) {
                self.report(
                    place,
                    Issue::Invalid {
                        key: format!("{label}.grid"),
                        message: "a grid needs at least one value, strictly increasing".to_owned(),
                    },
                );
                continue;
            }
            premises.push(Premise { name, grid });
        }
        if premises.is_empty()
            && !self
                .problems
                .iter()
                .any(|p| p.issue.key().starts_with("ts_fuzzy.premise"))
        {
            self.report(
                ts_place,
                Issue::MissingValue {
                    key: "ts_fuzzy.premise".to_owned(),
                    what: "at least one [[ts_fuzzy.premise]] with `name` and `grid`".to_owned(),
                },
            );
        }
        let rule_tables = self.tables(ts, "rule", "ts_fuzzy.rule");
        if rule_tables.is_empty() {
            self.report(
                ts_place,
                Issue::MissingValue {
                    key: "ts_fuzzy.rule".to_owned(),
                    what: "one [[ts_fuzzy.rule]] per grid point, each with its `A`".to_owned(),
                },
            );
            return None;
        }
        let mut parts = Vec::new();
        let mut ats: Vec<(Option<Vec<f64>>, Option<usize>)> = Vec::new();
        for (i, (t, place)) in rule_tables.into_iter().enumerate() {
            let label = |m: &str| format!("ts_fuzzy.rule[{}].{m}", i + 1);
            let keys = ["name", "at", "A", "B", "C", "B_f", "B_d1", "B_d2", "W"];
            self.keys(t, &keys, &format!("[[ts_fuzzy.rule]] {}", i + 1));
            self.string(t, "name", &label("name"));
            let at = self.vector(t, "at", &label("at"));
            ats.push((at, place));
            let a = self.matrix(t, "A", &label("A"));
            if !t.contains_key("A") {
                self.report(
                    place,
                    Issue::MissingMatrix {
                        key: label("A"),
                        what: "every [[ts_fuzzy.rule]] needs its state matrix A_i of (4-1)"
                            .to_owned(),
                    },
                );
            }
            let defined: Vec<String> = keys
                .iter()
                .filter(|k| k.chars().next().is_some_and(char::is_uppercase) && t.contains_key(**k))
                .map(|k| (*k).to_owned())
                .collect();
            parts.push(RuleParts {
                a,
                b: self.matrix(t, "B", &label("B")),
                c: self.matrix(t, "C", &label("C")),
                b_f: self.matrix(t, "B_f", &label("B_f")),
                b_d1: self.matrix(t, "B_d1", &label("B_d1")),
                b_d2: self.matrix(t, "B_d2", &label("B_d2")),
                w: self.matrix(t, "W", &label("W")),
                keys: defined,
            });
        }
        if premises.is_empty() {
            return None;
        }
        // Grid points of the rules.
        let total: usize = premises.iter().map(|p| p.grid.len()).product();
        if parts.len() != total {
            let sizes: Vec<String> = premises.iter().map(|p| p.grid.len().to_string()).collect();
            self.report(
                ts_place,
                Issue::Invalid {
                    key: "ts_fuzzy.rule".to_owned(),
                    message: format!(
                        "{} rules but the grid has {} = {} points (one rule per grid point)",
                        parts.len(),
                        sizes.join(" × "),
                        total
                    ),
                },
            );
            return None;
        }
        let given = ats.iter().filter(|(at, _)| at.is_some()).count();
        let vertices: Vec<Vec<usize>> = if given == 0 {
            // Grid order: the first premise varies slowest.
            (0..total)
                .map(|mut k| {
                    let mut v = vec![0; premises.len()];
                    for (slot, premise) in v.iter_mut().zip(&premises).rev() {
                        *slot = k % premise.grid.len();
                        k /= premise.grid.len();
                    }
                    v
                })
                .collect()
        } else if given == ats.len() {
            let mut vertices = Vec::new();
            for (i, (at, place)) in ats.iter().enumerate() {
                let Some(at) = at else { continue };
                let key = format!("ts_fuzzy.rule[{}].at", i + 1);
                if at.len() != premises.len() {
                    self.report(
                        *place,
                        Issue::Invalid {
                            key,
                            message: format!(
                                "has {} values for {} premises",
                                at.len(),
                                premises.len()
                            ),
                        },
                    );
                    continue;
                }
                let mut vertex = Vec::new();
                for (value, premise) in at.iter().zip(&premises) {
                    let found = premise
                        .grid
                        .iter()
                        .position(|g| (g - value).abs() <= 1e-9 * (1.0 + g.abs()));
                    match found {
                        Some(k) => vertex.push(k),
                        None => self.report(
                            *place,
                            Issue::Invalid {
                                key: key.clone(),
                                message: format!(
                                    "{value} is not on the grid of premise `{}`",
                                    premise.name
                                ),
                            },
                        ),
                    }
                }
                if vertex.len() == premises.len() {
                    if vertices.contains(&vertex) {
                        self.report(
                            *place,
                            Issue::Invalid {
                                key,
                                message: "another rule sits at the same grid point".to_owned(),
                            },
                        );
                    }
                    vertices.push(vertex);
                }
            }
            vertices
        } else {
            self.report(
                ts_place,
                Issue::Invalid {
                    key: "ts_fuzzy.rule".to_owned(),
                    message: "give `at` in every rule or in none (then rules follow grid order, \
                              first premise slowest)"
                        .to_owned(),
                },
            );
            Vec::new()
        };
        if output_rule >= parts.len() {
            let place = ts
                .get_key_value("output_rule")
                .and_then(|(k, _)| self.place(&k.span()));
            self.report(
                place,
                Issue::Invalid {
                    key: "ts_fuzzy.output_rule".to_owned(),
                    message: format!(
                        "rule {} does not exist ({} rules)",
                        output_rule + 1,
                        parts.len()
                    ),
                },
            );
        }
        Some((
            parts,
            Some(Fuzzy {
                premises,
                vertices,
                output_rule,
            }),
        ))
    }
}

enum Class {
    Linear,
    Stochastic,
    Lipschitz(f64),
    QuadraticInnerBounded(f64, f64),
    TsFuzzy,
}

fn describe(value: &DeValue<'_>) -> String {
    match value {
        DeValue::String(s) if s.chars().count() <= 24 => format!("a string (\"{s}\")"),
        DeValue::String(_) => "a string".to_owned(),
        DeValue::Integer(i) => format!("an integer ({i})"),
        DeValue::Float(f) => format!("a float ({f})"),
        DeValue::Boolean(b) => format!("a boolean ({b})"),
        DeValue::Datetime(d) => format!("a date-time ({d})"),
        DeValue::Array(_) => "an array".to_owned(),
        DeValue::Table(_) => "a table".to_owned(),
    }
}
