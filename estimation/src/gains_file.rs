//! The observer-gains file: what the offline design tool (`fdid-design`) writes and the daemon
//! loads. Versioned, self-describing TOML; this module only turns a [`GainsFile`] into text and
//! back (no file access).
//!
//! It holds every matrix of the observer (3-4)/(4-4) by name — `H` (3-12)/(4-12), `T = I − HC̄`
//! (3-9), and per rule `R_i` (3-8)/(4-7), `K_i1` (from the LMI), `K_i2 = R_iH` (3-10)/(4-9),
//! `K_i = K_i1 + K_i2`, `TB̄_i`, and when discretised (see [`crate::discrete`]) `Φ_i = e^{R_iTs}`
//! and `Γ_i` — with the sample time, units, achieved `γ`, verification margins, design options,
//! the creating tool and a hash of the model.
//!
//! # Model hash
//!
//! [`model_hash`] is FNV-1a-64 (implemented here, 20 lines; Fowler–Noll–Vo, offset basis
//! `0xcbf29ce484222325`, prime `0x100000001b3`) of a canonical rendering of the *parsed*
//! [`Model`]: every name, class parameter, fault, premise, grid and matrix entry (entries as
//! IEEE-754 bit patterns, `−0` as `+0`), in a fixed order. Comments, whitespace, key order,
//! number spelling (`1e3` vs `1000.0`) and the file's path do not change the hash; any value
//! does. It guards against loading gains for another model, not against tampering.
//!
//! # Format (version 1)
//!
//! ```toml
//! format = "fdid-observer-gains"
//! version = 1
//! tool = "fdid-design 0.1.0"
//!
//! [model]
//! hash = "fnv1a64:9956ed8446ab4359"
//! name = "single-link flexible-joint robot"
//! file = "examples/thesis-3.3.2-flexible-joint-robot.toml"
//! class = "lipschitz"
//! n = 4
//! m = 1
//! p = 2
//! l_f = 1
//! n_bar = 6
//! rules = 1
//!
//! [units]          # informative: Ts in s, R in 1/s, the rest in the model's units
//! time = "s"
//!
//! [design]
//! method = "(3-42) Lipschitz with sensor noise"
//! gamma = 0.5725727328559603
//! time_constants_s = [1.808959047382805, 0.01374977566758956]   # slowest, fastest
//!
//! [design.options] # as given to the tool
//! disk = [-100.0, 200.0]
//! gamma = "minimize"
//! ts = 0.01
//!
//! [verification]   # the independent f64 checks of the design and of the discretisation
//! passed = true
//! p_min_eigenvalue = 0.024009410944629793
//! worst_lmi_eigenvalue = -0.00039326289473218257
//! discrete_lyapunov_margin = -4.2145859517817336e-5
//!
//! [discrete]
//! ts = 0.01
//! spectral_radius = [0.9944872103818022]   # ρ(Phi_i) per rule
//!
//! [gains]
//! H = [[0.8, 0.3999999999999999], …]     # n̄×p
//! T = [[0.19999999999999996, …], …]      # n̄×n̄
//!
//! [[rule]]          # one per rule, in the model's rule order
//! R = […]  K_1 = […]  K_2 = […]  K = […]  TB = […]  Phi = […]  Gamma = […]
//! ```
//!
//! Matrices are arrays of rows (the writer puts each on one line; a reader takes any layout).
//! The text is read with serde (unknown keys refused) and written with the `toml` crate.
//! [`GainsFile::from_toml_str`] checks the format name and version, every type, that every
//! entry is finite and that the sizes agree with the header;
//! [`GainsFile::check_model`] checks the sizes and the hash against a [`Model`].

use std::collections::BTreeMap;
use std::fmt::{self, Write as _};

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use textfile::{FileError, Problem, Problems};

use crate::discrete::DiscreteReport;
use crate::gains::ObserverGains;
use crate::model::{FaultKind, Model, Nonlinearity};

/// The `format` key every gains file starts with.
pub const FORMAT_NAME: &str = "fdid-observer-gains";

/// The version this module writes and reads.
pub const FORMAT_VERSION: i64 = 1;

/// Why a gains file cannot be written, read or used with a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GainsFileError {
    /// The text is not TOML (located, with the source line).
    #[error("{0}")]
    Syntax(FileError),
    /// The `format` key is missing or names another format.
    #[error("{origin}: not an observer-gains file (format = {found:?}, expected {FORMAT_NAME:?})")]
    Format {
        /// File name (or label).
        origin: String,
        /// What the file says, if anything.
        found: Option<String>,
    },
    /// The version is not one this reader understands.
    #[error(
        "{origin}: gains file version {found} is not supported (this reader understands version \
         {FORMAT_VERSION}); re-run fdid-design"
    )]
    Version {
        /// File name (or label).
        origin: String,
        /// The version in the file.
        found: i64,
    },
    /// Keys missing, unknown or of the wrong type, or values that cannot be used: every
    /// problem found, each with its key (and its line and column when read from a text).
    #[error("{0}")]
    Invalid(FileError),

    /// A matrix entry is NaN or infinite.
    #[error("{origin}: `{matrix}` has a non-finite entry ({value}) at row {row}, column {column}")]
    NonFinite {
        /// File name (or label).
        origin: String,
        /// The matrix (e.g. `rule[2].K_1`).
        matrix: String,
        /// 1-based row.
        row: usize,
        /// 1-based column.
        column: usize,
        /// The entry.
        value: f64,
    },
    /// A matrix has the wrong size.
    #[error(
        "{origin}: `{matrix}` is {rows}×{cols}, expected {expected_rows}×{expected_cols} ({why})"
    )]
    Size {
        /// File name (or label).
        origin: String,
        /// The matrix.
        matrix: String,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// Expected rows.
        expected_rows: usize,
        /// Expected columns.
        expected_cols: usize,
        /// Where the expectation comes from.
        why: String,
    },
    /// The file's model hash differs from the model's.
    #[error(
        "{origin}: the gains were designed for another model: file has model hash {file_hash}, \
         the model {model} has {model_hash}; re-run fdid-design on this model"
    )]
    HashMismatch {
        /// File name (or label).
        origin: String,
        /// The hash in the gains file.
        file_hash: String,
        /// The hash of the model given.
        model_hash: String,
        /// The model's origin.
        model: String,
    },
    /// A count (rules, or a header dimension) differs from the model's.
    #[error("{origin}: `{key}` is {found}, but the model {model} has {expected}")]
    ModelCount {
        /// File name (or label).
        origin: String,
        /// The key or what is counted.
        key: String,
        /// In the file.
        found: usize,
        /// In the model.
        expected: usize,
        /// The model's origin.
        model: String,
    },
}

/// The FNV-1a-64 hash of a model's canonical content (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ModelHash(pub u64);

impl fmt::Display for ModelHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "fnv1a64:{:016x}", self.0)
    }
}

impl std::str::FromStr for ModelHash {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let hex = s
            .strip_prefix("fnv1a64:")
            .ok_or_else(|| format!("{s:?} is not of the form \"fnv1a64:<16 hex digits>\""))?;
        if hex.len() != 16 {
            return Err(format!("{s:?} does not have 16 hex digits"));
        }
        u64::from_str_radix(hex, 16)
            .map(ModelHash)
            .map_err(|e| format!("{s:?}: {e}"))
    }
}

/// FNV-1a, 64 bits, of `bytes`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    bytes
        .iter()
        .fold(OFFSET, |h, &b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}

/// The canonical rendering of a model that [`model_hash`] hashes: one `key=value` line per
/// item, strings length-prefixed, numbers as IEEE-754 bit patterns in hex. `origin` (the path)
/// is left out.
pub fn canonical_model(model: &Model) -> String {
    let mut c = Canon::default();
    c.line("fdid-model-canonical", "1");
    c.text("name", model.name.as_deref());
    c.text("source", model.source.as_deref());
    c.list("states", &model.state_names);
    c.list("inputs", &model.input_names);
    c.list("outputs", &model.output_names);
    c.line("class", &model.class_name());
    match &model.nonlinearity {
        Nonlinearity::Linear => {}
        Nonlinearity::Lipschitz { theta } => c.number("theta", *theta),
        Nonlinearity::QuadraticInnerBounded { rho1, rho2 } => {
            c.number("rho1", *rho1);
            c.number("rho2", *rho2);
        }
        Nonlinearity::TsFuzzy(fuzzy) => {
            c.line("output_rule", &fuzzy.output_rule.to_string());
            for premise in &fuzzy.premises {
                c.text("premise", Some(&premise.name));
                for &g in &premise.grid {
                    c.number("grid", g);
                }
            }
            for vertex in &fuzzy.vertices {
                let v: Vec<String> = vertex.iter().map(ToString::to_string).collect();
                c.line("vertex", &v.join(","));
            }
        }
    }
    for fault in &model.faults {
        c.text("fault", fault.name.as_deref());
        let kind = match fault.kind {
            FaultKind::Actuator { input } => {
                format!(
                    "actuator:{}",
                    input.map_or("-".to_owned(), |i| i.to_string())
                )
            }
            FaultKind::Sensor { output } => format!("sensor:{output}"),
            FaultKind::Given => "given".to_owned(),
        };
        c.line("kind", &kind);
    }
    for (i, rule) in model.rules.iter().enumerate() {
        c.line("rule", &i.to_string());
        c.matrix("A", &rule.a);
        c.matrix("B", &rule.b);
        c.matrix("C", &rule.c);
        c.matrix("B_f", &rule.b_f);
        c.matrix("B_d1", &rule.b_d1);
        c.matrix("B_d2", &rule.b_d2);
        if let Some(w) = &rule.w {
            c.matrix("W", w);
        }
    }
    c.matrix("D", &model.d);
    c.matrix("D_f", &model.d_f);
    c.matrix("D_d", &model.d_d);
    if let Some(stochastic) = &model.stochastic {
        c.matrix("G", &stochastic.g);
    }
    c.0
}

/// The model hash of the gains file: FNV-1a-64 of [`canonical_model`].
pub fn model_hash(model: &Model) -> ModelHash {
    ModelHash(fnv1a64(canonical_model(model).as_bytes()))
}

#[derive(Default)]
struct Canon(String);

impl Canon {
    fn line(&mut self, key: &str, value: &str) {
        let _ = writeln!(self.0, "{key}={value}");
    }

    fn text(&mut self, key: &str, value: Option<&str>) {
        match value {
            Some(v) => self.line(key, &format!("{}:{v}", v.len())),
            None => self.line(key, "-"),
        }
    }

    fn list(&mut self, key: &str, values: &[String]) {
        self.line(key, &values.len().to_string());
        for v in values {
            self.text(key, Some(v));
        }
    }

    fn number(&mut self, key: &str, value: f64) {
        // −0 and +0 are the same model.
        let value = if value == 0.0 { 0.0 } else { value };
        self.line(key, &format!("{:016x}", value.to_bits()));
    }

    fn matrix(&mut self, key: &str, m: &DMatrix<f64>) {
        let mut s = format!("{}x{}", m.nrows(), m.ncols());
        for row in m.row_iter() {
            for &v in row.iter() {
                let v = if v == 0.0 { 0.0 } else { v };
                let _ = write!(s, ",{:016x}", v.to_bits());
            }
        }
        self.line(key, &s);
    }
}

/// What the header says about the model the gains were designed for.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    /// [`model_hash`] of the model.
    pub hash: ModelHash,
    /// The model's name, when it has one.
    pub name: Option<String>,
    /// The model file as given to the design tool (informative).
    pub file: String,
    /// [`Model::class_name`].
    pub class: String,
    /// States `n`.
    pub n: usize,
    /// Inputs `m`.
    pub m: usize,
    /// Outputs `p`.
    pub p: usize,
    /// Faults `l_f`.
    pub l_f: usize,
    /// Rules.
    pub rules: usize,
}

impl ModelInfo {
    /// The header of `model` (`file` as the tool was given it; [`Model::origin`] normally).
    pub fn of(model: &Model) -> Self {
        Self {
            hash: model_hash(model),
            name: model.name.clone(),
            file: model.origin.clone(),
            class: model.class_name(),
            n: model.n(),
            m: model.m(),
            p: model.p(),
            l_f: model.l_f(),
            rules: model.rules.len(),
        }
    }

    /// `n̄ = n + 2 l_f` (3-2).
    pub fn n_bar(&self) -> usize {
        self.n + 2 * self.l_f
    }
}

/// A design option or verification value as recorded in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Value {
    /// A flag.
    Bool(bool),
    /// A number.
    Number(f64),
    /// A word or sentence.
    Text(String),
    /// A list of numbers (e.g. a disk's centre and radius).
    Numbers(Vec<f64>),
}

impl Value {
    /// The numbers it holds (none for a flag or a text).
    fn numbers(&self) -> Vec<f64> {
        match self {
            Self::Number(x) => vec![*x],
            Self::Numbers(xs) => xs.clone(),
            Self::Bool(_) | Self::Text(_) => Vec::new(),
        }
    }
}

/// Per-rule matrices of the observer.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleMatrices {
    /// `R_i` (`n̄×n̄`), (3-8)/(4-7).
    pub r: DMatrix<f64>,
    /// `K_i1` (`n̄×p`), from the LMI.
    pub k1: DMatrix<f64>,
    /// `K_i2 = R_iH` (`n̄×p`), (3-10)/(4-9).
    pub k2: DMatrix<f64>,
    /// `K_i = K_i1 + K_i2` (`n̄×p`), the output gain of (3-4)/(4-4).
    pub k: DMatrix<f64>,
    /// `TB̄_i` (`n̄×m`), the input gain of (3-4)/(4-4).
    pub t_b: DMatrix<f64>,
    /// `Φ_i = e^{R_iTs}` (`n̄×n̄`), when discretised.
    pub phi: Option<DMatrix<f64>>,
    /// `Γ_i = ∫₀^Ts e^{R_iτ}dτ·[TB̄_i K_i]` (`n̄×(m+p)`), when discretised.
    pub gamma: Option<DMatrix<f64>>,
}

/// The discretisation recorded in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteInfo {
    /// Sample time, seconds.
    pub ts: f64,
    /// `ρ(Φ_i)` per rule.
    pub spectral_radius: Vec<f64>,
}

/// The contents of an observer-gains file (see the module documentation for the layout).
#[derive(Debug, Clone, PartialEq)]
pub struct GainsFile {
    /// The tool that wrote the file and its version, e.g. `fdid-design 0.1.0`.
    pub tool: String,
    /// The model the gains are for.
    pub model: ModelInfo,
    /// Design method (which LMI, e.g. "lipschitz (3-42)").
    pub method: String,
    /// The achieved `γ` (H∞ attenuation level), when the design has one.
    pub gamma: Option<f64>,
    /// `(slowest, fastest)` continuous time constants of the error dynamics, seconds.
    pub time_constants_s: Option<(f64, f64)>,
    /// The design options, by name.
    pub options: BTreeMap<String, Value>,
    /// The independent verification margins of the design, by name.
    pub verification: BTreeMap<String, Value>,
    /// The discretisation, when computed.
    pub discrete: Option<DiscreteInfo>,
    /// `H` (`n̄×p`), (3-12)/(4-12).
    pub h: DMatrix<f64>,
    /// `T = I − HC̄` (`n̄×n̄`), (3-9).
    pub t: DMatrix<f64>,
    /// One entry per rule.
    pub rules: Vec<RuleMatrices>,
}

impl GainsFile {
    /// Assembles a file from a model, its gains and (optionally) their discretisation; the
    /// design metadata (`method`, `gamma`, options, verification) is filled in by the caller.
    pub fn new(
        tool: &str,
        model: &Model,
        gains: &ObserverGains,
        discrete: Option<&DiscreteReport>,
    ) -> Self {
        let rules = gains
            .rules
            .iter()
            .enumerate()
            .map(|(i, rule)| {
                let d = discrete.and_then(|d| d.rules.get(i));
                RuleMatrices {
                    r: rule.r.clone(),
                    k1: rule.k1.clone(),
                    k2: rule.k2.clone(),
                    k: rule.k.clone(),
                    t_b: gains
                        .fixed
                        .t_b
                        .get(i)
                        .cloned()
                        .unwrap_or_else(|| DMatrix::zeros(rule.r.nrows(), model.m())),
                    phi: d.map(|d| d.phi.clone()),
                    gamma: d.map(|d| d.gamma.clone()),
                }
            })
            .collect();
        Self {
            tool: tool.to_owned(),
            model: ModelInfo::of(model),
            method: String::new(),
            gamma: None,
            time_constants_s: discrete.map(DiscreteReport::time_constants_s),
            options: BTreeMap::new(),
            verification: BTreeMap::new(),
            discrete: discrete.map(|d| DiscreteInfo {
                ts: d.ts,
                spectral_radius: d.rules.iter().map(|r| r.radius).collect(),
            }),
            h: gains.fixed.h.clone(),
            t: gains.fixed.t.clone(),
            rules,
        }
    }

    /// Every matrix with its file name and expected size, in file order.
    fn matrices(&self) -> Vec<MatrixSlot<'_>> {
        let (n_bar, m, p) = (self.model.n_bar(), self.model.m, self.model.p);
        let mut out = vec![
            ("gains.H".to_owned(), &self.h, (n_bar, p), "n̄×p, (3-12)"),
            ("gains.T".to_owned(), &self.t, (n_bar, n_bar), "n̄×n̄, (3-9)"),
        ];
        for (i, rule) in self.rules.iter().enumerate() {
            let key = |name: &str| format!("rule[{}].{name}", i + 1);
            out.push((key("R"), &rule.r, (n_bar, n_bar), "n̄×n̄, (3-8)"));
            out.push((key("K_1"), &rule.k1, (n_bar, p), "n̄×p"));
            out.push((key("K_2"), &rule.k2, (n_bar, p), "n̄×p, (3-10)"));
            out.push((key("K"), &rule.k, (n_bar, p), "n̄×p"));
            out.push((key("TB"), &rule.t_b, (n_bar, m), "n̄×m"));
            if let Some(phi) = &rule.phi {
                out.push((key("Phi"), phi, (n_bar, n_bar), "n̄×n̄"));
            }
            if let Some(gamma) = &rule.gamma {
                out.push((key("Gamma"), gamma, (n_bar, m + p), "n̄×(m+p)"));
            }
        }
        out
    }

    /// Checks that every matrix is finite and of the size the header implies.
    fn check_self(&self, origin: &str) -> Result<(), GainsFileError> {
        if self.rules.len() != self.model.rules {
            return Err(invalid(
                origin,
                "rule",
                format!(
                    "{} [[rule]] tables, but model.rules = {}",
                    self.rules.len(),
                    self.model.rules
                ),
            ));
        }
        if let Some(d) = &self.discrete {
            if d.spectral_radius.len() != self.rules.len() {
                return Err(invalid(
                    origin,
                    "discrete.spectral_radius",
                    format!(
                        "{} values for {} rules",
                        d.spectral_radius.len(),
                        self.rules.len()
                    ),
                ));
            }
        }
        let (n, m, p, l_f) = (self.model.n, self.model.m, self.model.p, self.model.l_f);
        for (name, matrix, (rows, cols), what) in self.matrices() {
            if let Some((k, &value)) = matrix.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                // nalgebra stores column-major.
                let (row, column) = (k % matrix.nrows().max(1), k / matrix.nrows().max(1));
                return Err(GainsFileError::NonFinite {
                    origin: origin.to_owned(),
                    matrix: name,
                    row: row + 1,
                    column: column + 1,
                    value,
                });
            }
            if matrix.shape() != (rows, cols) {
                return Err(GainsFileError::Size {
                    origin: origin.to_owned(),
                    matrix: name,
                    rows: matrix.nrows(),
                    cols: matrix.ncols(),
                    expected_rows: rows,
                    expected_cols: cols,
                    why: format!("{what} with n = {n}, m = {m}, p = {p}, l_f = {l_f}"),
                });
            }
        }
        Ok(())
    }

    /// Checks the file against the model it is to be used with: the hash, the rule count, `n`,
    /// `m`, `p`, `l_f`, and hence every matrix's size.
    ///
    /// # Errors
    /// [`GainsFileError::HashMismatch`] with both hashes, [`GainsFileError::ModelCount`] for a
    /// dimension that differs, [`GainsFileError::Size`] naming a matrix, its size and the size
    /// the model implies.
    pub fn check_model(&self, model: &Model, origin: &str) -> Result<(), GainsFileError> {
        let expected = ModelInfo::of(model);
        for (key, found, want) in [
            ("model.n", self.model.n, expected.n),
            ("model.m", self.model.m, expected.m),
            ("model.p", self.model.p, expected.p),
            ("model.l_f", self.model.l_f, expected.l_f),
            ("model.rules", self.model.rules, expected.rules),
        ] {
            if found != want {
                return Err(GainsFileError::ModelCount {
                    origin: origin.to_owned(),
                    key: key.to_owned(),
                    found,
                    expected: want,
                    model: model.origin.clone(),
                });
            }
        }
        self.check_self(origin)?;
        if self.model.hash != expected.hash {
            return Err(GainsFileError::HashMismatch {
                origin: origin.to_owned(),
                file_hash: self.model.hash.to_string(),
                model_hash: expected.hash.to_string(),
                model: model.origin.clone(),
            });
        }
        Ok(())
    }

    /// Renders the file as TOML with the `toml` crate (deterministic; floats in Rust's
    /// shortest round-trip form, so [`GainsFile::from_toml_str`] gives back the same numbers
    /// bit for bit). Each matrix is one array of rows.
    ///
    /// # Errors
    /// [`GainsFileError::NonFinite`] or [`GainsFileError::Size`] when a matrix is not finite
    /// or not of the size the header implies, [`GainsFileError::Invalid`] for a sample time
    /// that is not positive and finite (`origin` = "(unsaved)"); nothing is rendered.
    pub fn to_toml_string(&self) -> Result<String, GainsFileError> {
        self.check_self(UNSAVED)?;
        // What the reader refuses is not written either (the runtime observer reports a bad
        // sample time of a file built in code as its own error, so it is checked here).
        if let Some(d) = self
            .discrete
            .as_ref()
            .filter(|d| !(d.ts.is_finite() && d.ts > 0.0))
        {
            return Err(invalid(
                UNSAVED,
                "discrete.ts",
                format!("{} s is not positive and finite", d.ts),
            ));
        }
        let info = &self.model;
        let units = [
            ("time", "s"),
            ("ts", "s"),
            ("R", "1/s"),
            (
                "states",
                "as the model file (x̄ = [x; ḟ; f]: ḟ in fault units per s)",
            ),
            ("inputs", "as the model file"),
            ("outputs", "as the model file"),
        ];
        let wire = Wire {
            format: FORMAT_NAME.to_owned(),
            version: FORMAT_VERSION,
            tool: self.tool.clone(),
            model: WireModel {
                hash: info.hash.to_string(),
                name: info.name.clone(),
                file: info.file.clone(),
                class: info.class.clone(),
                n: info.n,
                m: info.m,
                p: info.p,
                l_f: info.l_f,
                n_bar: Some(info.n_bar()),
                rules: info.rules,
            },
            units: units
                .iter()
                .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
                .collect(),
            design: WireDesign {
                method: self.method.clone(),
                gamma: self.gamma,
                time_constants_s: self.time_constants_s.map(|(slow, fast)| vec![slow, fast]),
                options: self.options.clone(),
            },
            verification: self.verification.clone(),
            discrete: self.discrete.as_ref().map(|d| WireDiscrete {
                ts: d.ts,
                spectral_radius: d.spectral_radius.clone(),
            }),
            gains: WireGains {
                H: rows(&self.h),
                T: rows(&self.t),
            },
            rule: self
                .rules
                .iter()
                .map(|r| WireRule {
                    R: rows(&r.r),
                    K_1: rows(&r.k1),
                    K_2: rows(&r.k2),
                    K: rows(&r.k),
                    TB: rows(&r.t_b),
                    Phi: r.phi.as_ref().map(rows),
                    Gamma: r.gamma.as_ref().map(rows),
                })
                .collect(),
        };
        let body = toml::to_string(&wire)
            .map_err(|e| invalid(UNSAVED, "", format!("cannot be written as TOML: {e}")))?;
        Ok(format!(
            "# Observer gains for the unknown-input observer (3-4)/(4-4) of Liu 2017:\n\
             #   ż = R_i z + TB_i u + K_i y,  x̂ = z + H y  (blended by the T-S weights);\n\
             #   discretised: z[k+1] = Phi_i z[k] + Gamma_i [u[k]; y[k]] (zero-order hold).\n\
             # x̄ = [x; ḟ; f] (3-2). Matrices are arrays of rows. Written by {}; do not edit.\n\
             {body}",
            self.tool.replace(['\n', '\r'], " ")
        ))
    }

    /// Parses a gains file. `origin` names the text in messages (normally its path).
    ///
    /// # Errors
    /// [`GainsFileError::Syntax`], [`GainsFileError::Format`], [`GainsFileError::Version`]
    /// (checked first, before anything else is read), [`GainsFileError::Invalid`] (every
    /// problem of the layout or of a header value, located), [`GainsFileError::NonFinite`]
    /// (NaN and infinities are refused), [`GainsFileError::Size`] when a matrix disagrees
    /// with the header.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, GainsFileError> {
        let header: toml::Table =
            textfile::from_toml(text, origin).map_err(GainsFileError::Syntax)?;
        match header.get("format").and_then(toml::Value::as_str) {
            Some(FORMAT_NAME) => {}
            other => {
                return Err(GainsFileError::Format {
                    origin: origin.to_owned(),
                    found: other.map(str::to_owned),
                });
            }
        }
        if let Some(found) = header.get("version").and_then(toml::Value::as_integer) {
            if found != FORMAT_VERSION {
                return Err(GainsFileError::Version {
                    origin: origin.to_owned(),
                    found,
                });
            }
        }
        let wire: Wire = textfile::from_toml(text, origin).map_err(GainsFileError::Invalid)?;
        let mut problems = Problems::new(text, origin);
        let hash = wire
            .model
            .hash
            .parse::<ModelHash>()
            .unwrap_or_else(|message| {
                problems.key("model.hash", message);
                ModelHash(0)
            });
        let model = ModelInfo {
            hash,
            name: wire.model.name,
            file: wire.model.file,
            class: wire.model.class,
            n: wire.model.n,
            m: wire.model.m,
            p: wire.model.p,
            l_f: wire.model.l_f,
            rules: wire.model.rules,
        };
        if let Some(n_bar) = wire.model.n_bar.filter(|&n_bar| n_bar != model.n_bar()) {
            problems.key(
                "model.n_bar",
                format!("{n_bar} but n + 2·l_f = {}", model.n_bar()),
            );
        }
        let design = wire.design;
        let time_constants_s = match design.time_constants_s.as_deref() {
            None => None,
            Some(&[slow, fast]) => Some((slow, fast)),
            Some(other) => {
                problems.key(
                    "design.time_constants_s",
                    format!("{} numbers, expected 2 (slowest, fastest)", other.len()),
                );
                None
            }
        };
        // Metadata may be infinite (a time constant of a marginal mode); never NaN.
        let numbers = [
            (
                "design.gamma".to_owned(),
                design.gamma.into_iter().collect(),
            ),
            (
                "design.time_constants_s".to_owned(),
                design.time_constants_s.clone().unwrap_or_default(),
            ),
        ];
        let values = (design
            .options
            .iter()
            .map(|(k, v)| (format!("design.options.{k}"), v)))
        .chain(
            wire.verification
                .iter()
                .map(|(k, v)| (format!("verification.{k}"), v)),
        )
        .map(|(key, v)| (key, v.numbers()));
        for (key, xs) in numbers.into_iter().chain(values) {
            if xs.iter().any(|x| x.is_nan()) {
                problems.key(&key, "NaN is not a value");
            }
        }
        if let Some(d) = &wire.discrete {
            if !(d.ts.is_finite() && d.ts > 0.0) {
                problems.key(
                    "discrete.ts",
                    format!("{} s is not positive and finite", d.ts),
                );
            }
        }
        let mut matrix = |key: String, rows: Vec<Vec<f64>>| {
            matrix_of(rows).unwrap_or_else(|message| {
                problems.key(&key, message);
                DMatrix::zeros(0, 0)
            })
        };
        let h = matrix("gains.H".to_owned(), wire.gains.H);
        let t = matrix("gains.T".to_owned(), wire.gains.T);
        let rules = wire
            .rule
            .into_iter()
            .enumerate()
            .map(|(i, r)| {
                let key = |name: &str| format!("rule[{}].{name}", i + 1);
                RuleMatrices {
                    r: matrix(key("R"), r.R),
                    k1: matrix(key("K_1"), r.K_1),
                    k2: matrix(key("K_2"), r.K_2),
                    k: matrix(key("K"), r.K),
                    t_b: matrix(key("TB"), r.TB),
                    phi: r.Phi.map(|m| matrix(key("Phi"), m)),
                    gamma: r.Gamma.map(|m| matrix(key("Gamma"), m)),
                }
            })
            .collect();
        problems.finish().map_err(GainsFileError::Invalid)?;
        let file = Self {
            tool: wire.tool,
            model,
            method: design.method,
            gamma: design.gamma,
            time_constants_s,
            options: design.options,
            verification: wire.verification,
            discrete: wire.discrete.map(|d| DiscreteInfo {
                ts: d.ts,
                spectral_radius: d.spectral_radius,
            }),
            h,
            t,
            rules,
        };
        file.check_self(origin).map_err(|e| located(e, text))?;
        Ok(file)
    }

    /// [`GainsFile::from_toml_str`] followed by [`GainsFile::check_model`]: the gains as the
    /// daemon loads them for `model`.
    ///
    /// # Errors
    /// As the two.
    pub fn load_for(text: &str, origin: &str, model: &Model) -> Result<Self, GainsFileError> {
        let file = Self::from_toml_str(text, origin)?;
        file.check_model(model, origin)?;
        Ok(file)
    }
}

/// The origin of a file not written yet, in messages.
const UNSAVED: &str = "(unsaved)";

/// An [`GainsFileError::Invalid`] of `key`, not located.
fn invalid(origin: &str, key: &str, message: String) -> GainsFileError {
    GainsFileError::Invalid(FileError::single(Problem::new(origin, key, message)))
}

/// `error` of a matrix read from `text`, its origin followed by the line and column of the
/// matrix (or of the entry for a non-finite one).
fn located(mut error: GainsFileError, text: &str) -> GainsFileError {
    let (origin, path) = match &mut error {
        GainsFileError::Size { origin, matrix, .. } => (origin, matrix.clone()),
        GainsFileError::NonFinite {
            origin,
            matrix,
            row,
            column,
            ..
        } => (origin, format!("{matrix}[{row}][{column}]")),
        _ => return error,
    };
    if let Some(span) = textfile::span_of(text, &path) {
        *origin = format!("{origin}:{}", textfile::locate(text, span.start));
    }
    error
}

/// A matrix as the file writes it: an array of rows.
fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter()
        .map(|row| row.iter().copied().collect())
        .collect()
}

/// An array of rows as a matrix, or why it is not one.
fn matrix_of(rows: Vec<Vec<f64>>) -> Result<DMatrix<f64>, String> {
    let cols = rows.first().map_or(0, Vec::len);
    if let Some((i, row)) = rows.iter().enumerate().find(|(_, r)| r.len() != cols) {
        return Err(format!(
            "row {} has {} entries, row 1 has {cols}",
            i + 1,
            row.len()
        ));
    }
    let entries: Vec<f64> = rows.iter().flatten().copied().collect();
    Ok(DMatrix::from_row_slice(rows.len(), cols, &entries))
}

/// A matrix of the file: its dotted name, the matrix, its expected shape and why.
type MatrixSlot<'a> = (String, &'a DMatrix<f64>, (usize, usize), &'static str);

// The file's layout, as serde reads and writes it. Plain values come before the tables of
// each table (TOML writes them in that order).

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Wire {
    format: String,
    version: i64,
    tool: String,
    model: WireModel,
    #[serde(default)]
    units: BTreeMap<String, String>,
    design: WireDesign,
    #[serde(default)]
    verification: BTreeMap<String, Value>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    discrete: Option<WireDiscrete>,
    gains: WireGains,
    rule: Vec<WireRule>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WireModel {
    hash: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    name: Option<String>,
    file: String,
    class: String,
    n: usize,
    m: usize,
    p: usize,
    l_f: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    n_bar: Option<usize>,
    rules: usize,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WireDesign {
    method: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    gamma: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    time_constants_s: Option<Vec<f64>>,
    #[serde(default)]
    options: BTreeMap<String, Value>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WireDiscrete {
    ts: f64,
    spectral_radius: Vec<f64>,
}

// Field names are the file's matrix names.
#[allow(non_snake_case)]
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WireGains {
    H: Vec<Vec<f64>>,
    T: Vec<Vec<f64>>,
}

#[allow(non_snake_case)]
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WireRule {
    R: Vec<Vec<f64>>,
    K_1: Vec<Vec<f64>>,
    K_2: Vec<Vec<f64>>,
    K: Vec<Vec<f64>>,
    TB: Vec<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    Phi: Option<Vec<Vec<f64>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    Gamma: Option<Vec<Vec<f64>>>,
}
