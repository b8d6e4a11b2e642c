//! TOML → [`Model`]: the file is read into the serde types of [`super::raw`], then one
//! validation pass checks it and collects every problem (each located by the span of its key or
//! entry); the model is built only when there are none. The format is documented in
//! `MODELS.md`.

use nalgebra::{DMatrix, DVector};

use super::raw::{
    Node, RawFault, RawFuzzy, RawModel, RawNonlinearity, RawPremise, RawRule, Value, describe,
};
use super::{
    Fault, FaultKind, Fuzzy, Issue, LocalModel, Model, ModelError, Nonlinearity, Position, Premise,
    Problem, Stochastic,
};

const CLASSES: &str = "linear, lipschitz, quadratic_inner_bounded, stochastic, ts_fuzzy";

/// Parses `text` (named `origin` in messages) into a validated model.
pub(super) fn parse(text: &str, origin: &str) -> Result<Model, ModelError> {
    if let Err(err) = toml::de::DeTable::parse(text) {
        let at = textfile::locate(text, err.span().map_or(0, |s| s.start));
        return Err(ModelError::Syntax {
            file: origin.to_owned(),
            line: at.line,
            column: at.column,
            message: err.message().trim().to_owned(),
        });
    }
    let mut reading = textfile::Problems::new(text, origin);
    let raw: Option<RawModel> = reading.read_toml();
    let mut checker = Checker::new(text, origin);
    for problem in reading.as_slice() {
        checker.problems.push(split_hint(problem));
    }
    let Some(raw) = raw else {
        return Err(checker.finish());
    };
    match checker.model(&raw) {
        Some(draft) if checker.problems.is_empty() => {
            let Draft { model, rule_keys } = draft;
            let key = |matrix: &str, rule: Option<usize>| match rule {
                Some(i)
                    if rule_keys
                        .get(i)
                        .is_some_and(|keys| keys.iter().any(|k| k == matrix)) =>
                {
                    format!("ts_fuzzy.rule[{}].{matrix}", i + 1)
                }
                _ => matrix.to_owned(),
            };
            for issue in model.size_issues(&key) {
                let place = checker.key_place(&path_of(issue.key()));
                checker.report(place, issue);
            }
            if checker.problems.is_empty() {
                Ok(model)
            } else {
                Err(checker.finish())
            }
        }
        _ => Err(checker.finish()),
    }
}

/// A problem of the reading, as the model's: an unknown `B_d` or `Bd` (a single unknown-input
/// matrix, as some papers write) is told how the format splits it instead of a did-you-mean.
fn split_hint(problem: &textfile::Problem) -> Problem {
    let mut shown = Problem::from_reading(problem);
    let (table, key) = problem
        .field
        .rsplit_once('.')
        .unwrap_or(("", &problem.field));
    if matches!(key, "B_d" | "Bd") && problem.message.starts_with("unknown key") {
        let context = if table.is_empty() {
            "the top level".to_owned()
        } else {
            format!("[{table}]")
        };
        shown.issue = Issue::UnknownKey {
            key: key.to_owned(),
            context,
            hint: ": split the unknown inputs into `B_d1` (decoupled) and `B_d2` (un-decoupled)"
                .to_owned(),
        };
    }
    shown
}

/// Where a matrix key of the messages (`A`, `ts_fuzzy.rule[2].B`) is written in the file.
fn path_of(key: &str) -> String {
    let table = match key {
        "A" | "B" | "C" | "D" => "system",
        "B_d1" | "B_d2" | "D_d" => "unknown_inputs",
        "W" | "G" => "stochastic",
        "B_f" | "D_f" => "faults",
        _ => return key.to_owned(),
    };
    format!("{table}.{key}")
}

/// A model that parsed, before the size checks, with the keys each T-S rule defined itself.
struct Draft {
    model: Model,
    rule_keys: Vec<Vec<String>>,
}

/// The matrices a rule (or the whole non-fuzzy model) ends up with, before faults are built.
#[derive(Default)]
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

/// One `[[fault]]` entry, checked.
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

enum Class {
    Linear,
    Stochastic,
    Lipschitz(f64),
    QuadraticInnerBounded(f64, f64),
    TsFuzzy,
}

/// The validation pass. A problem's place is the byte offset of its key or entry (`textfile`
/// turns it into line, column and source line when it is reported).
struct Checker<'a> {
    text: &'a str,
    origin: &'a str,
    problems: Vec<Problem>,
}

impl<'a> Checker<'a> {
    fn new(text: &'a str, origin: &'a str) -> Self {
        Self {
            text,
            origin,
            problems: Vec::new(),
        }
    }

    fn finish(self) -> ModelError {
        ModelError::Invalid {
            file: self.origin.to_owned(),
            problems: self.problems,
        }
    }

    /// The place of the key at `path` (`system.A`, `fault[2].input`).
    fn key_place(&self, path: &str) -> Option<usize> {
        textfile::key_span_of(self.text, path).map(|s| s.start)
    }

    /// The place of the value at `path` (a `[[fault]]` entry: its table).
    fn value_place(&self, path: &str) -> Option<usize> {
        textfile::span_of(self.text, path).map(|s| s.start)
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

    /// An [`Issue::Invalid`] of `key` at `place`.
    fn invalid(
        &mut self,
        place: Option<usize>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) {
        let (key, message) = (key.into(), message.into());
        self.report(place, Issue::Invalid { key, message });
    }

    /// An [`Issue::MissingValue`]: `key`, which is `what`, is not given.
    fn missing_value(
        &mut self,
        place: Option<usize>,
        key: impl Into<String>,
        what: impl Into<String>,
    ) {
        let (key, what) = (key.into(), what.into());
        self.report(place, Issue::MissingValue { key, what });
    }

    /// An [`Issue::MissingMatrix`]: the matrix `key`, which is `what`, is not given.
    fn missing_matrix(
        &mut self,
        place: Option<usize>,
        key: impl Into<String>,
        what: impl Into<String>,
    ) {
        let (key, what) = (key.into(), what.into());
        self.report(place, Issue::MissingMatrix { key, what });
    }

    /// Reports a key written in `table` (at `path`) that the context does not take.
    fn unknown_key(&mut self, path: &str, key: &str, context: &str, hint: String) {
        let place = self.key_place(path);
        self.report(
            place,
            Issue::UnknownKey {
                key: key.to_owned(),
                context: context.to_owned(),
                hint,
            },
        );
    }

    fn scalar(&mut self, value: &Value, key: &str, at: Position) -> Option<f64> {
        let place = Some(value.span().start);
        match value.get_ref() {
            // Integers in models are small; i64 → f64 is exact below 2^53.
            #[allow(clippy::cast_precision_loss)]
            Node::Integer(i) => Some(*i as f64),
            Node::Float(f) if f.is_finite() => Some(*f),
            Node::Float(_) => {
                let text = self.text.get(value.span()).unwrap_or_default().to_owned();
                self.report(
                    place,
                    Issue::NotFinite {
                        key: key.to_owned(),
                        at,
                        text,
                    },
                );
                None
            }
            _ => {
                let found = describe(value, self.text);
                self.report(
                    place,
                    Issue::NotNumeric {
                        key: key.to_owned(),
                        at,
                        found,
                    },
                );
                None
            }
        }
    }

    /// A number (integer or float, finite) at `path`.
    fn number(&mut self, value: Option<&Value>, path: &str) -> Option<f64> {
        self.scalar(value?, path, Position::Whole)
    }

    /// A flat array of numbers at `path`.
    fn vector(&mut self, value: Option<&Value>, path: &str) -> Option<Vec<f64>> {
        let value = value?;
        let Node::Array(items) = value.get_ref() else {
            let found = describe(value, self.text);
            let place = self.key_place(path);
            self.report(
                place,
                Issue::WrongType {
                    key: path.to_owned(),
                    expected: "an array of numbers".to_owned(),
                    found,
                },
            );
            return None;
        };
        let mut out = Vec::with_capacity(items.len());
        let mut ok = true;
        for (i, item) in items.iter().enumerate() {
            match self.scalar(item, path, Position::Entry(i + 1)) {
                Some(x) => out.push(x),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    /// A 1-based index at `path`, returned 0-based.
    fn index(&mut self, value: Option<&Value>, path: &str) -> Option<usize> {
        let value = value?;
        match value.get_ref() {
            Node::Integer(i) if *i >= 1 => usize::try_from(*i - 1).ok(),
            _ => {
                let found = describe(value, self.text);
                self.invalid(
                    Some(value.span().start),
                    path.to_owned(),
                    format!("expected a positive integer (numbering starts at 1), found {found}"),
                );
                None
            }
        }
    }

    /// A matrix written as an array of rows; `key` names it in messages, `path_of(key)` is
    /// where it is written.
    fn matrix(&mut self, value: Option<&Value>, key: &str) -> Option<DMatrix<f64>> {
        let value = value?;
        let place = self.key_place(&path_of(key));
        let Node::Array(rows) = value.get_ref() else {
            let hint = match value.get_ref() {
                Node::Integer(_) | Node::Float(_) => "; a 1×1 matrix is written [[x]]".to_owned(),
                _ => format!(", found {}", describe(value, self.text)),
            };
            self.report(
                place,
                Issue::NotMatrix {
                    key: key.to_owned(),
                    hint,
                },
            );
            return None;
        };
        if rows.is_empty() {
            self.report(
                place,
                Issue::Empty {
                    key: key.to_owned(),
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
            let row_place = Some(row.span().start);
            let Node::Array(cells) = row.get_ref() else {
                let hint = match row.get_ref() {
                    Node::Integer(_) | Node::Float(_) => {
                        "; write a column vector as [[1.0], [2.0]] and a row vector as \
                         [[1.0, 2.0]]"
                            .to_owned()
                    }
                    _ => format!("; row {} is {}", r + 1, describe(row, self.text)),
                };
                self.report(
                    row_place,
                    Issue::NotMatrix {
                        key: key.to_owned(),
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
                            key: key.to_owned(),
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
                match self.scalar(cell, key, Position::Cell(r + 1, c + 1)) {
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
                    key: key.to_owned(),
                    hint: "its rows have no entries; omit it for a matrix without columns"
                        .to_owned(),
                },
            );
            return None;
        }
        ok.then(|| DMatrix::from_row_slice(rows.len(), cols, &entries))
    }

    #[allow(clippy::too_many_lines)]
    fn model(&mut self, raw: &RawModel) -> Option<Draft> {
        let class = self.class(raw.nonlinearity.as_ref());
        let fuzzy_class = matches!(class, Some(Class::TsFuzzy));

        let system_place = self.key_place("system");
        let (a, b, c, d) = match &raw.system {
            Some(system) => {
                if fuzzy_class && system.a.is_some() {
                    let place = self.key_place("system.A");
                    self.invalid(
                        place,
                        "A".to_owned(),
                        "a ts_fuzzy model gives `A` in each [[ts_fuzzy.rule]], not \
                                      in [system]"
                            .to_owned(),
                    );
                }
                let a = if fuzzy_class {
                    None
                } else {
                    self.matrix(system.a.as_ref(), "A")
                };
                (
                    a,
                    self.matrix(system.b.as_ref(), "B"),
                    self.matrix(system.c.as_ref(), "C"),
                    self.matrix(system.d.as_ref(), "D"),
                )
            }
            None => (None, None, None, None),
        };

        let (b_d1, b_d2, d_d) = match &raw.unknown_inputs {
            Some(t) => (
                self.matrix(t.b_d1.as_ref(), "B_d1"),
                self.matrix(t.b_d2.as_ref(), "B_d2"),
                self.matrix(t.d_d.as_ref(), "D_d"),
            ),
            None => (None, None, None),
        };

        let (w, g) = match &raw.stochastic {
            Some(t) => (
                self.matrix(t.w.as_ref(), "W"),
                self.matrix(t.g.as_ref(), "G"),
            ),
            None => (None, None),
        };
        let stochastic = raw.stochastic.is_some();
        if matches!(class, Some(Class::Stochastic)) && !stochastic {
            let place = self.key_place("nonlinearity");
            self.missing_matrix(
                place,
                "W".to_owned(),
                "class = \"stochastic\" needs a [stochastic] table with `W` (and \
                           optionally `G`), the Brownian terms of (5-3-1)"
                    .to_owned(),
            );
        }

        // Rules: one from [system] for a non-fuzzy model, one per [[ts_fuzzy.rule]] otherwise.
        let (rule_parts, fuzzy) = if fuzzy_class {
            let Some(ts) = &raw.ts_fuzzy else {
                let place = self.key_place("nonlinearity");
                self.missing_value(
                    place,
                    "ts_fuzzy".to_owned(),
                    "class = \"ts_fuzzy\" needs a [ts_fuzzy] table with premises and \
                               [[ts_fuzzy.rule]] entries"
                        .to_owned(),
                );
                return None;
            };
            self.fuzzy(ts)?
        } else {
            if raw.ts_fuzzy.is_some() {
                let place = self.key_place("ts_fuzzy");
                self.invalid(
                    place,
                    "ts_fuzzy".to_owned(),
                    "a [ts_fuzzy] table needs class = \"ts_fuzzy\" in \
                                  [nonlinearity]"
                        .to_owned(),
                );
            }
            (vec![RuleParts::default()], None)
        };

        // Faults: a [[fault]] list or an explicit [faults] table.
        let explicit = raw.faults.as_ref();
        let rule_b_f = rule_parts.iter().any(|r| r.b_f.is_some());
        if !raw.fault.is_empty() && (explicit.is_some() || rule_b_f) {
            let place = self.value_place("fault[1]");
            self.invalid(
                place,
                "fault".to_owned(),
                "give the faults either as a [[fault]] list or as explicit `B_f`/`D_f` \
                              ([faults] table or per rule), not both"
                    .to_owned(),
            );
        }
        let specs = self.fault_specs(&raw.fault);
        let (shared_b_f, shared_d_f, fault_names) = match explicit {
            Some(t) => (
                self.matrix(t.b_f.as_ref(), "B_f"),
                self.matrix(t.d_f.as_ref(), "D_f"),
                t.names.clone(),
            ),
            None => (None, None, Vec::new()),
        };

        // Resolve every rule's matrices.
        let system = raw.system.as_ref();
        if !fuzzy_class && system.is_none_or(|s| s.a.is_none()) {
            self.missing_matrix(
                system_place,
                "A".to_owned(),
                "the state matrix of (3-1), in [system]".to_owned(),
            );
        }
        if system.is_none_or(|s| s.c.is_none())
            && rule_parts.iter().any(|r| !r.keys.iter().any(|k| k == "C"))
        {
            self.missing_matrix(
                system_place,
                "C".to_owned(),
                "the output matrix of (3-1), in [system] (or in every \
                           [[ts_fuzzy.rule]])"
                    .to_owned(),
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
        let first = rules.first()?;
        let (n, m, p) = (first.a.nrows(), first.b.ncols(), first.c.nrows());
        let c_cols = first.c.ncols();

        // Build the fault distribution.
        let explicit_mode = explicit.is_some() || rules.iter().any(|r| r.b_f.is_some());
        let (faults, d_f, b_fs) = if explicit_mode {
            let l_f = shared_d_f
                .as_ref()
                .map(DMatrix::ncols)
                .or_else(|| {
                    rules
                        .iter()
                        .find_map(|r| r.b_f.as_ref().map(DMatrix::ncols))
                })
                .unwrap_or(0);
            let faults_place = self.key_place("faults");
            if explicit.is_some()
                && shared_d_f.is_none()
                && shared_b_f.is_none()
                && !rules.iter().any(|r| r.b_f.is_some())
            {
                self.missing_matrix(
                    faults_place,
                    "B_f".to_owned(),
                    "a [faults] table needs `B_f`, `D_f` or both (or use a [[fault]] \
                               list)"
                        .to_owned(),
                );
                return None;
            }
            if !fault_names.is_empty() && fault_names.len() != l_f {
                self.invalid(
                    faults_place,
                    "faults.names".to_owned(),
                    format!("{} names for {l_f} fault columns", fault_names.len()),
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
            self.fault_columns(&specs, &rules, (n, m, p, c_cols))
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
            name: raw.name.clone(),
            source: raw.source.clone(),
            origin: self.origin.to_owned(),
            state_names: raw.states.clone(),
            input_names: raw.inputs.clone(),
            output_names: raw.outputs.clone(),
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

    /// `B_f` of every rule and `D_f` from a `[[fault]]` list: an actuator fault takes its
    /// input's column of `B` (or its own `column`), a sensor fault a unit column on its output
    /// (or its own `column`). `(n, m, p, c_cols)`: the sizes of the first rule.
    fn fault_columns(
        &mut self,
        specs: &[FaultSpec],
        rules: &[Resolved],
        (n, m, p, c_cols): (usize, usize, usize, usize),
    ) -> (Vec<Fault>, DMatrix<f64>, Vec<DMatrix<f64>>) {
        let l_f = specs.len();
        let mut d_f = DMatrix::zeros(p, l_f);
        let mut b_fs: Vec<DMatrix<f64>> = rules
            .iter()
            .map(|r| DMatrix::zeros(r.a.nrows(), l_f))
            .collect();
        let mut faults = Vec::with_capacity(l_f);
        for (j, spec) in specs.iter().enumerate() {
            let key = |field: &str| format!("{}.{field}", spec.label);
            let place = |checker: &Self, field: &str| checker.key_place(&key(field)).or(spec.place);
            match (&spec.kind, &spec.column) {
                (SpecKind::Actuator(_), Some(column)) => {
                    if column.len() == n {
                        let column = DVector::from_column_slice(column);
                        // A rule with another n is reported by the size checks.
                        for b_f in b_fs.iter_mut().filter(|b_f| b_f.nrows() == n) {
                            b_f.set_column(j, &column);
                        }
                    } else {
                        self.invalid(
                            place(self, "column"),
                            key("column"),
                            format!(
                                "has {} entries but `A` is {n}×{n}: expected {n}",
                                column.len()
                            ),
                        );
                    }
                }
                (SpecKind::Actuator(Some(input)), None) => {
                    if *input < m {
                        for (b_f, rule) in b_fs.iter_mut().zip(rules) {
                            if *input < rule.b.ncols() && rule.b.nrows() == b_f.nrows() {
                                b_f.set_column(j, &rule.b.column(*input));
                            }
                        }
                    } else {
                        self.invalid(
                            place(self, "input"),
                            key("input"),
                            format!("input {} does not exist: `B` is {n}×{m}", input + 1),
                        );
                    }
                }
                (SpecKind::Actuator(None), None) => {}
                (SpecKind::Sensor(output), column) => {
                    if *output >= p {
                        self.invalid(
                            place(self, "output"),
                            key("output"),
                            format!("output {} does not exist: `C` is {p}×{c_cols}", output + 1),
                        );
                    } else if let Some(column) = column {
                        if column.len() == p {
                            d_f.set_column(j, &DVector::from_column_slice(column));
                        } else {
                            self.invalid(
                                place(self, "column"),
                                key("column"),
                                format!(
                                    "has {} entries but `C` has {p} rows: expected {p}",
                                    column.len()
                                ),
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
    }

    fn class(&mut self, table: Option<&RawNonlinearity>) -> Option<Class> {
        let Some(t) = table else {
            return Some(Class::Linear);
        };
        let Some(name) = &t.class else {
            let place = self.key_place("nonlinearity");
            self.missing_value(
                place,
                "nonlinearity.class".to_owned(),
                format!("one of {CLASSES}"),
            );
            return None;
        };
        let class_place = self.key_place("nonlinearity.class");
        let given = [
            ("theta", t.theta.is_some()),
            ("rho1", t.rho1.is_some()),
            ("rho2", t.rho2.is_some()),
        ];
        let allow_only = |checker: &mut Self, allowed: &[&str], class: &str| {
            for (key, present) in given {
                if present && !allowed.contains(&key) {
                    let mut all = vec!["class"];
                    all.extend_from_slice(allowed);
                    checker.unknown_key(
                        &format!("nonlinearity.{key}"),
                        key,
                        &format!("[nonlinearity] (class {class})"),
                        format!(" (allowed: {})", all.join(", ")),
                    );
                }
            }
        };
        match name.get_ref().as_str() {
            simple @ ("linear" | "stochastic" | "ts_fuzzy") => {
                allow_only(self, &[], simple);
                Some(match simple {
                    "linear" => Class::Linear,
                    "stochastic" => Class::Stochastic,
                    _ => Class::TsFuzzy,
                })
            }
            "lipschitz" => {
                allow_only(self, &["theta"], "lipschitz");
                let Some(value) = &t.theta else {
                    self.missing_value(
                        class_place,
                        "nonlinearity.theta".to_owned(),
                        "the Lipschitz constant θ of (3-24)".to_owned(),
                    );
                    return None;
                };
                let theta = self.number(Some(value), "nonlinearity.theta")?;
                if theta < 0.0 {
                    let place = self.key_place("nonlinearity.theta");
                    self.invalid(
                        place,
                        "nonlinearity.theta".to_owned(),
                        format!("a Lipschitz constant is ≥ 0, found {theta}"),
                    );
                    return None;
                }
                Some(Class::Lipschitz(theta))
            }
            "quadratic_inner_bounded" => {
                allow_only(self, &["rho1", "rho2"], "quadratic_inner_bounded");
                let rho1 = self.number(t.rho1.as_ref(), "nonlinearity.rho1");
                let rho2 = self.number(t.rho2.as_ref(), "nonlinearity.rho2");
                for (key, present) in [("rho1", t.rho1.is_some()), ("rho2", t.rho2.is_some())] {
                    if !present {
                        self.missing_value(
                            class_place,
                            format!("nonlinearity.{key}"),
                            "ρ1 and ρ2 of the quadratic inner-bounded condition \
                                       (5-3-3)"
                                .to_owned(),
                        );
                    }
                }
                Some(Class::QuadraticInnerBounded(rho1?, rho2?))
            }
            other => {
                let message = format!("unknown class \"{other}\" (expected one of {CLASSES})");
                let suggestion = textfile::closest(other, CLASSES.split(", "))
                    .map(|c| format!("; did you mean \"{c}\"?"))
                    .unwrap_or_default();
                self.invalid(
                    class_place,
                    "nonlinearity.class".to_owned(),
                    format!("{message}{suggestion}"),
                );
                None
            }
        }
    }

    fn fault_specs(&mut self, list: &[RawFault]) -> Vec<FaultSpec> {
        let mut specs = Vec::new();
        for (j, t) in list.iter().enumerate() {
            let label = format!("fault[{}]", j + 1);
            let place = self.value_place(&label);
            let field = |name: &str| format!("{label}.{name}");
            let column = self.vector(t.column.as_ref(), &field("column"));
            let kind = match t.kind.as_ref().map(|k| k.get_ref().as_str()) {
                Some("actuator") => {
                    if t.output.is_some() {
                        self.invalid(
                            place,
                            field("output"),
                            "an actuator fault names an `input`, not an `output`".to_owned(),
                        );
                    }
                    let input = self.index(t.input.as_ref(), &field("input"));
                    if t.input.is_none() && column.is_none() {
                        self.missing_value(
                            place,
                            field("input"),
                            "an actuator fault needs `input` (its column of B) or a \
                                       `column`"
                                .to_owned(),
                        );
                        continue;
                    }
                    SpecKind::Actuator(input)
                }
                Some("sensor") => {
                    if t.input.is_some() {
                        self.invalid(
                            place,
                            field("input"),
                            "a sensor fault names an `output`, not an `input`".to_owned(),
                        );
                    }
                    let Some(output) = self.index(t.output.as_ref(), &field("output")) else {
                        if t.output.is_none() {
                            self.missing_value(
                                place,
                                field("output"),
                                "a sensor fault needs the `output` it corrupts".to_owned(),
                            );
                        }
                        continue;
                    };
                    SpecKind::Sensor(output)
                }
                Some(other) => {
                    let place = self.key_place(&field("kind"));
                    self.invalid(
                        place,
                        field("kind"),
                        format!("unknown kind \"{other}\" (expected \"actuator\" or \"sensor\")"),
                    );
                    continue;
                }
                None => {
                    self.missing_value(
                        place,
                        field("kind"),
                        "\"actuator\" or \"sensor\"".to_owned(),
                    );
                    continue;
                }
            };
            specs.push(FaultSpec {
                name: t.name.clone(),
                kind,
                column,
                place,
                label,
            });
        }
        specs
    }

    fn premises(&mut self, list: &[RawPremise]) -> Vec<Premise> {
        let mut premises = Vec::new();
        for (j, t) in list.iter().enumerate() {
            let label = format!("ts_fuzzy.premise[{}]", j + 1);
            let place = self.value_place(&label);
            let grid = self.vector(t.grid.as_ref(), &format!("{label}.grid"));
            let (Some(name), Some(grid_value)) = (&t.name, &t.grid) else {
                self.missing_value(
                    place,
                    label.clone(),
                    "a premise needs a `name` and a `grid` of values".to_owned(),
                );
                continue;
            };
            let Some(grid) = grid else {
                continue;
            };
            if grid.is_empty() || grid.windows(2).any(|w| matches!(w, [a, b] if b <= a)) {
                let place = Some(grid_value.span().start).or(place);
                self.invalid(
                    place,
                    format!("{label}.grid"),
                    "a grid needs at least one value, strictly increasing".to_owned(),
                );
                continue;
            }
            premises.push(Premise {
                name: name.clone(),
                grid,
            });
        }
        premises
    }

    fn rule(&mut self, i: usize, t: &RawRule) -> RuleParts {
        let label = |m: &str| format!("ts_fuzzy.rule[{}].{m}", i + 1);
        if t.a.is_none() {
            let place = self.value_place(&format!("ts_fuzzy.rule[{}]", i + 1));
            self.missing_matrix(
                place,
                label("A"),
                "every [[ts_fuzzy.rule]] needs its state matrix A_i of (4-1)".to_owned(),
            );
        }
        RuleParts {
            a: self.matrix(t.a.as_ref(), &label("A")),
            b: self.matrix(t.b.as_ref(), &label("B")),
            c: self.matrix(t.c.as_ref(), &label("C")),
            b_f: self.matrix(t.b_f.as_ref(), &label("B_f")),
            b_d1: self.matrix(t.b_d1.as_ref(), &label("B_d1")),
            b_d2: self.matrix(t.b_d2.as_ref(), &label("B_d2")),
            w: self.matrix(t.w.as_ref(), &label("W")),
            keys: t.defined(),
        }
    }

    fn fuzzy(&mut self, ts: &RawFuzzy) -> Option<(Vec<RuleParts>, Option<Fuzzy>)> {
        let ts_place = self.key_place("ts_fuzzy");
        if let Some(kind) = ts
            .membership
            .as_ref()
            .filter(|k| k.get_ref() != "triangular")
        {
            let place = self.key_place("ts_fuzzy.membership");
            self.invalid(
                place,
                "ts_fuzzy.membership".to_owned(),
                format!(
                    "unknown membership \"{}\" (only \"triangular\")",
                    kind.get_ref()
                ),
            );
        }
        let output_rule = self
            .index(ts.output_rule.as_ref(), "ts_fuzzy.output_rule")
            .unwrap_or(0);
        let premises = self.premises(&ts.premise);
        if ts.premise.is_empty() {
            self.missing_value(
                ts_place,
                "ts_fuzzy.premise".to_owned(),
                "at least one [[ts_fuzzy.premise]] with `name` and `grid`".to_owned(),
            );
        }
        if ts.rule.is_empty() {
            self.missing_value(
                ts_place,
                "ts_fuzzy.rule".to_owned(),
                "one [[ts_fuzzy.rule]] per grid point, each with its `A`".to_owned(),
            );
            return None;
        }
        let parts: Vec<RuleParts> = ts
            .rule
            .iter()
            .enumerate()
            .map(|(i, t)| self.rule(i, t))
            .collect();
        let ats: Vec<Option<Vec<f64>>> = ts
            .rule
            .iter()
            .enumerate()
            .map(|(i, t)| self.vector(t.at.as_ref(), &format!("ts_fuzzy.rule[{}].at", i + 1)))
            .collect();
        if premises.is_empty() {
            return None;
        }
        // Grid points of the rules.
        let total: usize = premises.iter().map(|p| p.grid.len()).product();
        if parts.len() != total {
            let sizes: Vec<String> = premises.iter().map(|p| p.grid.len().to_string()).collect();
            self.invalid(
                ts_place,
                "ts_fuzzy.rule".to_owned(),
                format!(
                    "{} rules but the grid has {} = {} points (one rule per grid point)",
                    parts.len(),
                    sizes.join(" × "),
                    total
                ),
            );
            return None;
        }
        let vertices = self.vertices(&ats, &ts.rule, &premises, ts_place);
        if output_rule >= parts.len() {
            let place = self.key_place("ts_fuzzy.output_rule");
            self.invalid(
                place,
                "ts_fuzzy.output_rule".to_owned(),
                format!(
                    "rule {} does not exist ({} rules)",
                    output_rule + 1,
                    parts.len()
                ),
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

    /// The grid point of every rule: from their `at` (all or none), else in grid order (the
    /// first premise varies slowest).
    fn vertices(
        &mut self,
        ats: &[Option<Vec<f64>>],
        rules: &[RawRule],
        premises: &[Premise],
        ts_place: Option<usize>,
    ) -> Vec<Vec<usize>> {
        let given = rules.iter().filter(|r| r.at.is_some()).count();
        if given == 0 {
            let total = ats.len();
            return (0..total)
                .map(|mut k| {
                    let mut v = vec![0; premises.len()];
                    for (slot, premise) in v.iter_mut().zip(premises).rev() {
                        *slot = k % premise.grid.len();
                        k /= premise.grid.len();
                    }
                    v
                })
                .collect();
        }
        if given != rules.len() {
            self.invalid(
                ts_place,
                "ts_fuzzy.rule".to_owned(),
                "give `at` in every rule or in none (then rules follow grid order, \
                              first premise slowest)"
                    .to_owned(),
            );
            return Vec::new();
        }
        let mut vertices = Vec::new();
        for (i, at) in ats.iter().enumerate() {
            let Some(at) = at else { continue };
            let key = format!("ts_fuzzy.rule[{}].at", i + 1);
            let place = self.key_place(&key);
            if at.len() != premises.len() {
                self.invalid(
                    place,
                    key,
                    format!("has {} values for {} premises", at.len(), premises.len()),
                );
                continue;
            }
            let mut vertex = Vec::new();
            for (value, premise) in at.iter().zip(premises) {
                let found = premise
                    .grid
                    .iter()
                    .position(|g| (g - value).abs() <= 1e-9 * (1.0 + g.abs()));
                match found {
                    Some(k) => vertex.push(k),
                    None => self.invalid(
                        place,
                        key.clone(),
                        format!("{value} is not on the grid of premise `{}`", premise.name),
                    ),
                }
            }
            if vertex.len() == premises.len() {
                if vertices.contains(&vertex) {
                    self.invalid(
                        place,
                        key,
                        "another rule sits at the same grid point".to_owned(),
                    );
                }
                vertices.push(vertex);
            }
        }
        vertices
    }
}
