//! The plant description an observer is designed for: thesis (3-1)/(3-38) for linear and
//! Lipschitz systems, (5-3-1) for quadratic inner-bounded stochastic systems and (4-1)/(5-4-1)/
//! (6-4-1) for Takagi-Sugeno (T-S) fuzzy systems, read from TOML (format: `MODELS.md` in this
//! crate).
//!
//! One [`Model`] covers all classes: a linear, Lipschitz or quadratic inner-bounded model has
//! one [`LocalModel`]; a T-S model has one per rule, on the grid of its [`Fuzzy`] premises. The
//! fault distribution `B_f`, `D_f` is stored built (from a list of [`Fault`]s or given
//! explicitly); unknown inputs are split into the decoupled `B_d1` and the un-decoupled `B_d2`
//! (section 3.1.1: `B_d = [B_d1 B_d2]`), plus the sensor disturbance `D_d` of (3-38)/(4-1).
//!
//! Indices in files are 1-based (input 1 is the first input, as in the thesis); in this API
//! they are 0-based.

mod error;
mod parse;
mod raw;

use nalgebra::DMatrix;

pub use error::{Expected, Issue, ModelError, Position, Problem};

/// A validated plant description (thesis (3-1), (3-38), (4-1), (5-3-1), (5-4-1), (6-4-1)).
///
/// Invariants after [`Model::from_toml_str`], [`Model::load`] or a successful
/// [`Model::validate`]: at least one rule; every rule's matrices have the sizes of rule 0;
/// `n ≥ 1`, `p ≥ 1`; every entry is finite.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Human-readable name (`name` in the file).
    pub name: Option<String>,
    /// Where the model comes from, e.g. "Liu 2017, section 3.3.2" (`source` in the file).
    pub source: Option<String>,
    /// The file (or label) the model was read from; used in messages.
    pub origin: String,
    /// Optional names of the `n` states (`states`); empty when not given.
    pub state_names: Vec<String>,
    /// Optional names of the `m` inputs (`inputs`); empty when not given.
    pub input_names: Vec<String>,
    /// Optional names of the `p` outputs (`outputs`); empty when not given.
    pub output_names: Vec<String>,
    /// The local models: one for linear, Lipschitz and quadratic inner-bounded models, `r` for a
    /// T-S model (rule `i` of (4-1)).
    pub rules: Vec<LocalModel>,
    /// Feedthrough `D` (`p×m`) of (3-1); zero when not given.
    pub d: DMatrix<f64>,
    /// Fault distribution in the output, `D_f` (`p×l_f`) of (3-1).
    pub d_f: DMatrix<f64>,
    /// Sensor-disturbance distribution `D_d` (`p×l_dw`) of (3-38)/(4-1); `p×0` when absent.
    pub d_d: DMatrix<f64>,
    /// The faults, in the order of `f` (columns of `B_f` and `D_f`).
    pub faults: Vec<Fault>,
    /// The nonlinearity class of the drift.
    pub nonlinearity: Nonlinearity,
    /// The Brownian terms of (5-3-1)/(5-4-1), when the model is stochastic.
    pub stochastic: Option<Stochastic>,
}

/// One local model: the whole plant for a non-fuzzy model, rule `i` of (4-1) for a T-S model.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalModel {
    /// State matrix `A` / `A_i` (`n×n`).
    pub a: DMatrix<f64>,
    /// Input matrix `B` / `B_i` (`n×m`; `n×0` when the plant has no inputs).
    pub b: DMatrix<f64>,
    /// Output matrix `C` / `C_i` (`p×n`).
    pub c: DMatrix<f64>,
    /// Fault distribution `B_f` / `B_fi` (`n×l_f`).
    pub b_f: DMatrix<f64>,
    /// Decoupled unknown-input distribution `B_d1` / `B_di1` (`n×l_d1`, full column rank by the
    /// assumption of section 3.1.1; checked by [`crate::analysis`]).
    pub b_d1: DMatrix<f64>,
    /// Un-decoupled unknown-input distribution `B_d2` / `B_di2` (`n×l_d2`).
    pub b_d2: DMatrix<f64>,
    /// State-multiplicative Brownian term `W` / `W_i` (`n×n`) of (5-3-1)/(5-4-1); `Some` exactly
    /// when the model is stochastic.
    pub w: Option<DMatrix<f64>>,
}

/// The nonlinearity class of the drift term.
#[derive(Debug, Clone, PartialEq)]
pub enum Nonlinearity {
    /// Linear drift, (3-1).
    Linear,
    /// `Φ(t, x, u)` with Lipschitz constant `θ`, (3-23)–(3-24).
    Lipschitz {
        /// The Lipschitz constant `θ ≥ 0` of (3-24).
        theta: f64,
    },
    /// `g(x)` quadratic inner-bounded, assumption 5.3.1 (5-3-3):
    /// `‖g(x1) − g(x2)‖² ≤ ρ1‖x1 − x2‖² + ρ2⟨x1 − x2, g(x1) − g(x2)⟩`.
    QuadraticInnerBounded {
        /// `ρ1` of (5-3-3) (any sign).
        rho1: f64,
        /// `ρ2` of (5-3-3) (any sign).
        rho2: f64,
    },
    /// A Takagi-Sugeno fuzzy blend of the local models, (4-2).
    TsFuzzy(Fuzzy),
}

/// The Brownian terms of a stochastic model, (5-3-1): `dx = (…)dt + W x dw`, `y = … + G w`.
/// `W` (per rule) lives in [`LocalModel::w`].
#[derive(Debug, Clone, PartialEq)]
pub struct Stochastic {
    /// Measurement Brownian distribution `G` (`p×q`; `p×0` when the file gives none, as in
    /// (6-4-1)).
    pub g: DMatrix<f64>,
}

/// Premises and membership grid of a T-S model (the `h_i(μ)` of (4-2)).
///
/// Rule `i` sits at one grid point ([`Fuzzy::vertices`]); each premise has triangular
/// memberships on its grid, clamped at the ends, and a rule's weight is the product of its
/// premises' memberships, so that `Σ h_i = 1` and `0 ≤ h_i ≤ 1` as (4-2) requires.
#[derive(Debug, Clone, PartialEq)]
pub struct Fuzzy {
    /// The premise variables `μ_1 … μ_q` with their grids.
    pub premises: Vec<Premise>,
    /// For each rule, the index into each premise's grid of its grid point.
    pub vertices: Vec<Vec<usize>>,
    /// Rule whose `C̄_i` is the reference `C̄` of (4-19) when the rules' `C_i` differ
    /// (0-based; 0 unless the file says otherwise).
    pub output_rule: usize,
}

/// One premise variable of a T-S model and its membership grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Premise {
    /// The premise's name (a signal the runtime supplies, e.g. `omega_r`).
    pub name: String,
    /// Grid values, strictly increasing.
    pub grid: Vec<f64>,
}

/// One fault channel, a column of `f` (thesis (3-1): `B_f f` in the state, `D_f f` in the
/// output).
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// Optional name (for alarms and logs).
    pub name: Option<String>,
    /// What the channel is.
    pub kind: FaultKind,
}

/// What a fault channel acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// An actuator fault: adds `B[:, input]` (or a given column) to `B_f` and a zero column to
    /// `D_f`. `input` is 0-based; `None` when only a column was given.
    Actuator {
        /// The input the fault corrupts.
        input: Option<usize>,
    },
    /// A sensor fault on output `output` (0-based): adds `e_output` (or a given column) to `D_f`
    /// and a zero column to `B_f`.
    Sensor {
        /// The output the fault corrupts.
        output: usize,
    },
    /// A column of an explicitly given `B_f`/`D_f`.
    Given,
}

/// Failure to evaluate the memberships of a T-S model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MembershipError {
    /// The number of premise values differs from the number of premises.
    #[error("expected {expected} premise values, got {got}")]
    Count {
        /// Premises of the model.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A premise value is NaN or infinite.
    #[error("premise `{name}` is not finite ({value})")]
    NonFinite {
        /// Premise name.
        name: String,
        /// Value given.
        value: f64,
    },
    /// The output buffer of [`Fuzzy::weights_into`] does not have one entry per rule.
    #[error("the weight buffer has {got} entries for {expected} rules")]
    RuleCount {
        /// Rules (grid points) of the model.
        expected: usize,
        /// Entries of the buffer given.
        got: usize,
    },
}

impl Fuzzy {
    /// The rule weights `h_i(μ)` of (4-2) at the premise values `mu` (one per premise, in
    /// [`Fuzzy::premises`] order): triangular memberships on each premise's grid, clamped
    /// outside it, multiplied across premises. The weights are non-negative and sum to 1.
    ///
    /// With one premise on the grid `[-3, 3]` this is the `h_1 = (1 + x_1/3)/2` of example
    /// 6.4.1 (for the rule at `x_1 = 3`) inside the grid.
    ///
    /// Allocates the result; the runtime uses [`Fuzzy::weights_into`].
    ///
    /// # Errors
    /// [`MembershipError`] for a wrong count or a non-finite value.
    pub fn weights(&self, mu: &[f64]) -> Result<Vec<f64>, MembershipError> {
        let mut out = vec![0.0; self.vertices.len()];
        self.weights_into(mu, &mut out)?;
        Ok(out)
    }

    /// [`Fuzzy::weights`] without allocating: writes `h_i(μ)` for every rule `i` into `out`
    /// (one entry per rule, in [`Fuzzy::vertices`] order).
    ///
    /// Each rule's weight is the product over premises of the triangular membership of the
    /// premise value at the rule's grid point, evaluated directly (no per-premise table), so at
    /// most `2^q` weights are non-zero for `q` premises. Within one grid interval the two
    /// memberships are `1 − s` and `s` with `s = (μ − g_k)/(g_{k+1} − g_k)`, exactly as
    /// [`Fuzzy::weights`] always computed them.
    ///
    /// # Errors
    /// [`MembershipError::Count`] when `mu` does not have one value per premise,
    /// [`MembershipError::RuleCount`] when `out` does not have one entry per rule,
    /// [`MembershipError::NonFinite`] for a NaN or infinite premise value (the first one).
    /// `out` is left unchanged on error.
    pub fn weights_into(&self, mu: &[f64], out: &mut [f64]) -> Result<(), MembershipError> {
        if mu.len() != self.premises.len() {
            return Err(MembershipError::Count {
                expected: self.premises.len(),
                got: mu.len(),
            });
        }
        if out.len() != self.vertices.len() {
            return Err(MembershipError::RuleCount {
                expected: self.vertices.len(),
                got: out.len(),
            });
        }
        for (premise, &value) in self.premises.iter().zip(mu) {
            if !value.is_finite() {
                return Err(MembershipError::NonFinite {
                    name: premise.name.clone(),
                    value,
                });
            }
        }
        for (vertex, weight) in self.vertices.iter().zip(out.iter_mut()) {
            let mut product = 1.0;
            for (&k, (premise, &value)) in vertex.iter().zip(self.premises.iter().zip(mu)) {
                product *= membership(&premise.grid, k, value);
                if product == 0.0 {
                    break;
                }
            }
            *weight = product;
        }
        Ok(())
    }
}

/// The triangular membership of `value` in grid point `k` of a strictly increasing grid,
/// clamped at the ends (1 below the first point for `k = 0`, 1 above the last for the last
/// `k`); 0 for a `k` outside the grid.
fn membership(grid: &[f64], k: usize, value: f64) -> f64 {
    let Some(&centre) = grid.get(k) else {
        return 0.0;
    };
    if value < centre {
        match k.checked_sub(1).and_then(|j| grid.get(j)) {
            None => 1.0,
            Some(&lo) if value <= lo => 0.0,
            // The upper membership `s` of the interval [lo, centre].
            Some(&lo) => (value - lo) / (centre - lo),
        }
    } else if value > centre {
        match grid.get(k + 1) {
            None => 1.0,
            Some(&hi) if value >= hi => 0.0,
            // The lower membership `1 − s` of the interval [centre, hi].
            Some(&hi) => 1.0 - (value - centre) / (hi - centre),
        }
    } else {
        1.0
    }
}

/// Triangular memberships of `value` on a strictly increasing grid, clamped at the ends.
#[cfg(test)]
fn triangular(grid: &[f64], value: f64) -> Vec<f64> {
    (0..grid.len())
        .map(|k| membership(grid, k, value))
        .collect()
}

impl Model {
    /// Parses a model description (TOML, format in `MODELS.md`). `origin` names the text in
    /// messages (normally its file name).
    ///
    /// # Errors
    /// [`ModelError::Syntax`] for malformed TOML, [`ModelError::Invalid`] with every problem
    /// found (wrong sizes, non-numeric or non-finite entries, missing matrices, unknown keys).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ModelError> {
        parse::parse(text, origin)
    }

    /// Reads and parses a model file; convenience around [`Model::from_toml_str`] (the only file
    /// access in this crate).
    ///
    /// # Errors
    /// [`ModelError::Io`] when the file cannot be read, otherwise as
    /// [`Model::from_toml_str`].
    pub fn load(path: impl AsRef<std::path::Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: shown.clone(),
            source,
        })?;
        parse::parse(&text, &shown)
    }

    /// Checks the sizes of a model built in code (the parser runs the same checks and adds line
    /// numbers).
    ///
    /// # Errors
    /// [`ModelError::Invalid`] listing every size problem.
    pub fn validate(&self) -> Result<(), ModelError> {
        let issues = self.size_issues(&|matrix, rule| default_key(self.rules.len(), matrix, rule));
        if issues.is_empty() {
            Ok(())
        } else {
            Err(ModelError::Invalid {
                file: self.origin.clone(),
                problems: issues
                    .into_iter()
                    .map(|issue| Problem::new(&self.origin, issue))
                    .collect(),
            })
        }
    }

    /// Number of states `n`.
    pub fn n(&self) -> usize {
        self.rules.first().map_or(0, |r| r.a.nrows())
    }

    /// Number of inputs `m`.
    pub fn m(&self) -> usize {
        self.rules.first().map_or(0, |r| r.b.ncols())
    }

    /// Number of outputs `p`.
    pub fn p(&self) -> usize {
        self.reference_rule().map_or(0, |r| r.c.nrows())
    }

    /// Number of faults `l_f`.
    pub fn l_f(&self) -> usize {
        self.d_f.ncols()
    }

    /// Number of decoupled unknown inputs `l_d1`.
    pub fn l_d1(&self) -> usize {
        self.rules.first().map_or(0, |r| r.b_d1.ncols())
    }

    /// Number of un-decoupled unknown inputs `l_d2`.
    pub fn l_d2(&self) -> usize {
        self.rules.first().map_or(0, |r| r.b_d2.ncols())
    }

    /// Number of sensor disturbances `l_dw` (columns of `D_d`).
    pub fn l_dw(&self) -> usize {
        self.d_d.ncols()
    }

    /// The T-S premises and grid, for a T-S model.
    pub fn fuzzy(&self) -> Option<&Fuzzy> {
        match &self.nonlinearity {
            Nonlinearity::TsFuzzy(fuzzy) => Some(fuzzy),
            _ => None,
        }
    }

    /// Index of the rule whose `C` is the reference output matrix (`C̄` of (4-19)); 0 for a
    /// non-fuzzy model.
    pub fn reference_rule_index(&self) -> usize {
        self.fuzzy().map_or(0, |f| f.output_rule)
    }

    /// The rule whose `C` is the reference output matrix.
    pub fn reference_rule(&self) -> Option<&LocalModel> {
        self.rules
            .get(self.reference_rule_index())
            .or(self.rules.first())
    }

    /// Whether the rules' output matrices differ (then (4-19) applies: the observer uses the
    /// reference `C̄` and the differences act as sensor disturbances with `D_d` replaced by
    /// `I_p`).
    pub fn has_rule_outputs(&self) -> bool {
        self.rules
            .windows(2)
            .any(|w| matches!(w, [a, b] if a.c != b.c))
    }

    /// The class as the file names it: `linear`, `lipschitz`, `quadratic_inner_bounded`,
    /// `ts_fuzzy`, with ` + stochastic` when Brownian terms are present (`stochastic` alone for
    /// a linear stochastic model).
    pub fn class_name(&self) -> String {
        let drift = match self.nonlinearity {
            Nonlinearity::Linear => "linear",
            Nonlinearity::Lipschitz { .. } => "lipschitz",
            Nonlinearity::QuadraticInnerBounded { .. } => "quadratic_inner_bounded",
            Nonlinearity::TsFuzzy(_) => "ts_fuzzy",
        };
        match (&self.nonlinearity, self.stochastic.is_some()) {
            (Nonlinearity::Linear, true) => "stochastic".to_owned(),
            (_, true) => format!("{drift} + stochastic"),
            (_, false) => drift.to_owned(),
        }
    }

    /// Every size inconsistency, keyed by `key(matrix, rule)`.
    pub(crate) fn size_issues(&self, key: &dyn Fn(&str, Option<usize>) -> String) -> Vec<Issue> {
        let mut issues = Issues::default();
        let Some(first) = self.rules.first() else {
            issues.push(Issue::MissingMatrix {
                key: "A".to_owned(),
                what: "the model has no local model".to_owned(),
            });
            return issues.0;
        };
        let a_key = key("A", Some(0));
        let (n, a_cols) = first.a.shape();
        if n != a_cols || n == 0 {
            issues.push(Issue::Size {
                key: a_key,
                rows: n,
                cols: a_cols,
                reference: None,
                expected: Expected::Square,
            });
            return issues.0;
        }
        let reference_index = self.reference_rule_index();
        let reference = self.rules.get(reference_index).unwrap_or(first);
        let c_key = key("C", Some(reference_index));
        let p = reference.c.nrows();
        let m = first.b.ncols();
        let b_key = key("B", Some(0));
        let l_f = self.d_f.ncols();
        let l_d1 = first.b_d1.ncols();
        let l_d2 = first.b_d2.ncols();
        let a_ref = Reference::new(&a_key, &first.a);
        let b_ref = Reference::new(&b_key, &first.b);
        let c_ref = Reference::new(&c_key, &reference.c);
        let df_ref = Reference::new(&key("D_f", None), &self.d_f);
        for (i, rule) in self.rules.iter().enumerate() {
            let ai = key("A", Some(i));
            if rule.a.shape() != (n, n) {
                // The rule's other matrices were sized after its own A: one message suffices.
                issues.check(&ai, &rule.a, &a_ref, Expected::Shape(n, n));
                continue;
            }
            let bi = key("B", Some(i));
            issues.check(&bi, &rule.b, &a_ref, Expected::Rows(n));
            if bi != b_key {
                issues.check(&bi, &rule.b, &b_ref, Expected::Columns(m));
            }
            let ci = key("C", Some(i));
            issues.check(&ci, &rule.c, &a_ref, Expected::Columns(n));
            if ci != c_key {
                issues.check(&ci, &rule.c, &c_ref, Expected::Rows(p));
            }
            let bfi = key("B_f", Some(i));
            issues.check(&bfi, &rule.b_f, &a_ref, Expected::Rows(n));
            issues.check(&bfi, &rule.b_f, &df_ref, Expected::Columns(l_f));
            let d1i = key("B_d1", Some(i));
            let d2i = key("B_d2", Some(i));
            issues.check(&d1i, &rule.b_d1, &a_ref, Expected::Rows(n));
            issues.check(&d2i, &rule.b_d2, &a_ref, Expected::Rows(n));
            if i > 0 {
                let d1_ref = Reference::new(&key("B_d1", Some(0)), &first.b_d1);
                let d2_ref = Reference::new(&key("B_d2", Some(0)), &first.b_d2);
                issues.check(&d1i, &rule.b_d1, &d1_ref, Expected::Columns(l_d1));
                issues.check(&d2i, &rule.b_d2, &d2_ref, Expected::Columns(l_d2));
            }
            match (&rule.w, self.stochastic.is_some()) {
                (Some(w), _) => issues.check(&key("W", Some(i)), w, &a_ref, Expected::Shape(n, n)),
                (None, true) => issues.push(Issue::MissingMatrix {
                    key: key("W", Some(i)),
                    what: "a stochastic model needs the Brownian term W of (5-3-1)".to_owned(),
                }),
                (None, false) => {}
            }
        }
        if p == 0 {
            issues.push(Issue::Size {
                key: c_key.clone(),
                rows: 0,
                cols: reference.c.ncols(),
                reference: None,
                expected: Expected::Rows(1),
            });
        }
        let d_key = key("D", None);
        issues.check(&d_key, &self.d, &c_ref, Expected::Rows(p));
        issues.check(&d_key, &self.d, &b_ref, Expected::Columns(m));
        issues.check(&key("D_f", None), &self.d_f, &c_ref, Expected::Rows(p));
        issues.check(&key("D_d", None), &self.d_d, &c_ref, Expected::Rows(p));
        if let Some(stochastic) = &self.stochastic {
            issues.check(&key("G", None), &stochastic.g, &c_ref, Expected::Rows(p));
        }
        if self.faults.len() != l_f {
            issues.push(Issue::Invalid {
                key: key("D_f", None),
                message: format!(
                    "{} fault channels are described but `D_f` has {l_f} columns",
                    self.faults.len()
                ),
            });
        }
        if let Nonlinearity::TsFuzzy(fuzzy) = &self.nonlinearity {
            if fuzzy.vertices.len() != self.rules.len() {
                issues.push(Issue::Invalid {
                    key: "ts_fuzzy.rule".to_owned(),
                    message: format!(
                        "{} grid points but {} rules",
                        fuzzy.vertices.len(),
                        self.rules.len()
                    ),
                });
            }
            if fuzzy.output_rule >= self.rules.len() {
                issues.push(Issue::Invalid {
                    key: "ts_fuzzy.output_rule".to_owned(),
                    message: format!(
                        "rule {} does not exist ({} rules)",
                        fuzzy.output_rule + 1,
                        self.rules.len()
                    ),
                });
            }
        }
        for (names, count, what) in [
            (&self.state_names, n, "states"),
            (&self.input_names, m, "inputs"),
            (&self.output_names, p, "outputs"),
        ] {
            if !names.is_empty() && names.len() != count {
                issues.push(Issue::Invalid {
                    key: what.to_owned(),
                    message: format!("{} names given for {count} {what}", names.len()),
                });
            }
        }
        let finite = |m: &DMatrix<f64>| m.iter().all(|v| v.is_finite());
        let all_finite = self.rules.iter().all(|r| {
            finite(&r.a)
                && finite(&r.b)
                && finite(&r.c)
                && finite(&r.b_f)
                && finite(&r.b_d1)
                && finite(&r.b_d2)
                && r.w.as_ref().is_none_or(finite)
        }) && finite(&self.d)
            && finite(&self.d_f)
            && finite(&self.d_d)
            && self.stochastic.as_ref().is_none_or(|s| finite(&s.g));
        if !all_finite {
            issues.push(Issue::Invalid {
                key: "model".to_owned(),
                message: "a matrix has a NaN or infinite entry".to_owned(),
            });
        }
        issues.0
    }
}

/// A matrix another must match, for size messages.
struct Reference {
    key: String,
    rows: usize,
    cols: usize,
}

impl Reference {
    fn new(key: &str, m: &DMatrix<f64>) -> Self {
        Self {
            key: key.to_owned(),
            rows: m.nrows(),
            cols: m.ncols(),
        }
    }
}

/// Size issues without duplicates (a shared matrix is checked once per rule).
#[derive(Default)]
struct Issues(Vec<Issue>);

impl Issues {
    fn push(&mut self, issue: Issue) {
        if !self.0.contains(&issue) {
            self.0.push(issue);
        }
    }

    fn check(&mut self, key: &str, m: &DMatrix<f64>, reference: &Reference, expected: Expected) {
        let (rows, cols) = m.shape();
        let wrong = match expected {
            Expected::Rows(r) => rows != r,
            Expected::Columns(c) => cols != c,
            Expected::Shape(r, c) => rows != r || cols != c,
            Expected::Square => rows != cols,
        };
        if wrong {
            self.push(Issue::Size {
                key: key.to_owned(),
                rows,
                cols,
                reference: Some((reference.key.clone(), reference.rows, reference.cols)),
                expected,
            });
        }
    }
}

/// Message key of a matrix for a model built in code: `A` for a one-rule model, `rule[2].A`
/// (1-based) for rule-level matrices of a T-S model.
fn default_key(rules: usize, matrix: &str, rule: Option<usize>) -> String {
    match rule {
        Some(i) if rules > 1 => format!("rule[{}].{matrix}", i + 1),
        _ => matrix.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangular_memberships() {
        let grid = [-3.0, 0.0, 3.0];
        assert_eq!(triangular(&grid, -5.0), vec![1.0, 0.0, 0.0]);
        assert_eq!(triangular(&grid, 1.5), vec![0.0, 0.5, 0.5]);
        assert_eq!(triangular(&grid, 3.0), vec![0.0, 0.0, 1.0]);
        assert_eq!(triangular(&[2.0], 7.0), vec![1.0]);
    }

    #[test]
    fn weights_sum_to_one() {
        let fuzzy = Fuzzy {
            premises: vec![
                Premise {
                    name: "a".into(),
                    grid: vec![0.0, 1.0],
                },
                Premise {
                    name: "b".into(),
                    grid: vec![0.0, 1.0, 2.0],
                },
            ],
            vertices: (0..2)
                .flat_map(|i| (0..3).map(move |j| vec![i, j]))
                .collect(),
            output_rule: 0,
        };
        let w = fuzzy.weights(&[0.25, 1.5]).unwrap();
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert!((w[1] - 0.75 * 0.5).abs() < 1e-15);
        assert!(fuzzy.weights(&[f64::NAN, 0.0]).is_err());
        assert!(fuzzy.weights(&[0.0]).is_err());
    }
}
