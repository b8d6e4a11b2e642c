//! Aerodynamic torque and power coefficients `C_q(λ, β)` and `C_p(λ, β) = λ C_q(λ, β)`.
//!
//! `λ = ω_r R / v` is the tip-speed ratio [-] and `β` the blade pitch angle in **degrees**, as in the
//! benchmark. Two sources are offered:
//!
//! - [`AnalyticAero`]: a smooth closed form shipped with the product ([`AnalyticAero::SHIPPED`]),
//!   fitted offline to the benchmark's coefficient table by `examples/fit_aero.rs`. The product
//!   does not embed that table.
//! - [`AeroTable`]: a user-supplied table (CSV, the benchmark's layout) holding either `C_q` or
//!   `C_p`, interpolated bilinearly inside the grid and extrapolated linearly outside it.
//!
//! [`AeroModel`] wraps either one behind the same two calls, [`AeroModel::cq`] and
//! [`AeroModel::cp`]. The plant evaluates `C_q` a dozen times per millisecond of simulated time:
//! both paths are allocation-free and cheap (the analytic model costs two `exp` and three
//! `sqrt`; a table lookup two binary searches).

use std::fmt;
use std::path::Path;

/// Smallest tip-speed ratio at which a `C_p` table is divided by `λ` to answer `C_q`.
///
/// `C_q = C_p / λ` has no limit at `λ = 0` for a table whose extrapolated `C_p(0, β)` is not
/// zero, so [`AeroTable::cq`] of a `C_p` table holds `C_q` at its value for this `λ` below it (and
/// for negative `λ`). `C_q` tables and the analytic model need no such guard. A `C_p` table
/// extrapolated far below its first row gives poor `C_q` there; supply a `C_q` table (as the
/// benchmark does) when start-up from standstill matters.
pub const MIN_TIP_SPEED_RATIO: f64 = 0.1;

/// Which coefficient a table holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoefficientKind {
    /// Torque coefficient `C_q` (aerodynamic torque over `½ ρ π R³ v²`).
    Cq,
    /// Power coefficient `C_p = λ C_q` (aerodynamic power over `½ ρ π R² v³`).
    Cp,
}

impl fmt::Display for CoefficientKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Cq => "C_q",
            Self::Cp => "C_p",
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Analytic model
// ---------------------------------------------------------------------------------------------

/// The closed-form aerodynamic model shipped with the product.
///
/// A generalised Heier form, with `β` in degrees, `s = β/100` and `λ ≥ 0`:
///
/// ```text
/// β₊     = ½ (β + √(β² + 1))                        smooth positive part of β [deg]
/// S(β)   = ½ (1 − t/√(1 + t²)),  t = k_s (β − β_s)    smooth step: 1 for β ≪ β_s, 0 for β ≫ β_s
/// S₂(β)  = the same step with centre β₂ and rate k₂
/// 1/λᵢ   = 1/(λ + k_λ β₊) − c₈ S(β) − c₉ S₂(β)
/// L      = c₁ (c₂/λᵢ − c₃ β − c₄) exp(−c₅/λᵢ)          the Heier lobe
/// σ(β)   = 1 / (1 + exp(k_g (β_g − β)))               logistic step
/// Q₀     = q₀(s) + a₀ σ + b₀ S,  Q₁ = q₁(s) + a₁ σ + b₁ S,  G = d(s) + a_d σ + b_d S
/// C_q    = L λ/(λ² + λ₀²) + Q₀ + λ Q₁ − λ² G
/// C_p    = λ C_q
/// ```
///
/// with `q₀`, `q₁` quartic and `d` cubic polynomials. The textbook Heier formula has
/// `1/λᵢ = 1/(λ + 0.08 β) − 0.035/(β³ + 1)`, singular at `β = −1°` and, for `β < 0`, at
/// `λ = −0.08 β`. Here the pitch shift uses `β₊ > 0` and the `β³ + 1` term is replaced by bounded
/// smooth steps, so every denominator stays positive: the model is finite and smooth for `λ ≥ 0`
/// and any pitch (tested on λ ∈ [0, 30], β ∈ [−10°, 100°]). The factor
/// `λ²/(λ² + λ₀²)` on the lobe makes `C_p → 0` and `C_q` finite as `λ → 0` without a guard; the
/// `λ²` and `λ³` terms of `C_p` reproduce the strongly negative `C_p` of a fast rotor with pitched
/// blades (the benchmark table reaches −21 at λ = 13, β = 90°). Negative `λ` is evaluated as
/// `λ = 0` for `C_q` (and `C_p = λ C_q` still holds).
///
/// Cost per call: two `exp`, three `sqrt`, six divisions, no `powf`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalyticAero {
    /// `c₁ … c₅` of the lobe.
    lobe: [f64; 5],
    /// `k_λ` [1/deg]: pitch shift of `λᵢ` (≥ 0).
    shift_per_deg: f64,
    /// Step `S`: depth `c₈`, centre `β_s` [deg], rate `k_s` [1/deg].
    step: [f64; 3],
    /// Step `S₂`: depth `c₉`, centre `β₂` [deg], rate `k₂` [1/deg].
    step2: [f64; 3],
    /// `λ₀²` (> 0): damping of the lobe near standstill.
    standstill_sq: f64,
    /// `q₀(s)`, coefficients of `s⁰ … s⁴`.
    q0: [f64; 5],
    /// `q₁(s)`, coefficients of `s⁰ … s⁴`.
    q1: [f64; 5],
    /// `d(s)`, coefficients of `s⁰ … s³`.
    drag: [f64; 4],
    /// Logistic `σ`: centre `β_g` [deg], rate `k_g` [1/deg].
    logistic: [f64; 2],
    /// Weights `a₀, a₁, a_d` of `σ` in `Q₀, Q₁, G`.
    logistic_weights: [f64; 3],
    /// Weights `b₀, b₁, b_d` of `S` in `Q₀, Q₁, G`.
    step_weights: [f64; 3],
}

impl AnalyticAero {
    /// Number of coefficients of the form, in the order of [`AnalyticAero::coefficients`].
    pub const COEFFICIENT_COUNT: usize = 35;

    /// The coefficients shipped with the product, fitted by `examples/fit_aero.rs` (see below).
    // Printed by `cargo run --release -p turbine --example fit_aero` (deterministic, default
    // options): Levenberg–Marquardt on the benchmark's C_p table (operating region λ ∈ [3, 13],
    // β ∈ [−2°, 30°] weighted 4, C_p,max pinned to 0.4554, C_q at standstill anchored to the
    // table's first two rows), then constrained so that C_p falls strictly with β for
    // β ∈ [0°, 30°] at λ ∈ [3, 9], which the table itself does not do at λ ≤ 5.5. Against the
    // table: RMS 0.0238 over all 825 cells, 0.0249 over the operating region, max |error| 0.122;
    // C_p,max 0.4556 at λ = 8.00, β = −0.65°. The terms act as a flexible basis rather than as
    // Heier's physical constants (c₂ < 0 here); S₂ ended as a steep step at β ≈ 35° (rate at the
    // fit's cap of 2 /deg), where the table changes regime.
    pub const SHIPPED: Self = Self::from_coefficients([
        9.047433172450173e-2,
        -1.904517739675837e1,
        2.2168383796827985e-2,
        2.1611033767784087e0,
        4.347248611738989e1,
        2.3822203543395007e-1,
        1.0507629363719391e-1,
        3.1219572542545876e1,
        1.0072629582057258e-1,
        3.8872369585990794e-2,
        3.5255956517864526e1,
        1.9999999999999851e0,
        1.5738621768140492e1,
        -3.8651216060952465e-1,
        1.7845611132903136e0,
        2.8988158990094686e0,
        -8.927822261840214e0,
        5.141908150144783e0,
        5.6344418240738825e-2,
        -6.425690712733017e-1,
        2.0283285423318084e-1,
        8.563711419304127e-1,
        -6.379133907566046e-1,
        3.940750303352059e-3,
        -4.883750143230196e-2,
        9.669123748815618e-2,
        -5.298918914444038e-2,
        7.46642184921204e0,
        2.0368978588161818e-1,
        -4.557619402998778e-1,
        1.5050127942277186e-1,
        9.601118033757152e-3,
        4.4001341811951034e-1,
        -6.0822503466712946e-2,
        -4.841059856731599e-3,
    ]);

    /// The same functional form with other coefficients (for refits such as
    /// `examples/fit_aero.rs`).
    ///
    /// Order: `c₁ c₂ c₃ c₄ c₅`, `k_λ`, `c₈ β_s k_s`, `c₉ β₂ k₂`, `λ₀²`, `q₀` (5, constant term
    /// first), `q₁` (5), `d` (4), `β_g k_g`, `a₀ a₁ a_d`, `b₀ b₁ b_d`. Finiteness over the
    /// documented domain is tested for [`AnalyticAero::SHIPPED`]; in general `k_λ ≥ 0` and
    /// `λ₀² > 0` keep every denominator positive.
    #[must_use]
    pub const fn from_coefficients(c: [f64; Self::COEFFICIENT_COUNT]) -> Self {
        Self {
            lobe: [c[0], c[1], c[2], c[3], c[4]],
            shift_per_deg: c[5],
            step: [c[6], c[7], c[8]],
            step2: [c[9], c[10], c[11]],
            standstill_sq: c[12],
            q0: [c[13], c[14], c[15], c[16], c[17]],
            q1: [c[18], c[19], c[20], c[21], c[22]],
            drag: [c[23], c[24], c[25], c[26]],
            logistic: [c[27], c[28]],
            logistic_weights: [c[29], c[30], c[31]],
            step_weights: [c[32], c[33], c[34]],
        }
    }

    /// The coefficients, in the order of [`AnalyticAero::from_coefficients`].
    #[must_use]
    pub const fn coefficients(&self) -> [f64; Self::COEFFICIENT_COUNT] {
        let [c1, c2, c3, c4, c5] = self.lobe;
        let [s0, s1, s2] = self.step;
        let [t0, t1, t2] = self.step2;
        let [a0, a1, a2, a3, a4] = self.q0;
        let [b0, b1, b2, b3, b4] = self.q1;
        let [d0, d1, d2, d3] = self.drag;
        let [g0, g1] = self.logistic;
        let [w0, w1, w2] = self.logistic_weights;
        let [v0, v1, v2] = self.step_weights;
        [
            c1,
            c2,
            c3,
            c4,
            c5,
            self.shift_per_deg,
            s0,
            s1,
            s2,
            t0,
            t1,
            t2,
            self.standstill_sq,
            a0,
            a1,
            a2,
            a3,
            a4,
            b0,
            b1,
            b2,
            b3,
            b4,
            d0,
            d1,
            d2,
            d3,
            g0,
            g1,
            w0,
            w1,
            w2,
            v0,
            v1,
            v2,
        ]
    }

    /// Power coefficient `C_p(λ, β) = λ C_q(λ, β)` [-]; `pitch_deg` in degrees.
    #[inline]
    #[must_use]
    pub fn cp(&self, tip_speed_ratio: f64, pitch_deg: f64) -> f64 {
        tip_speed_ratio * self.cq(tip_speed_ratio, pitch_deg)
    }

    /// Torque coefficient `C_q(λ, β) = C_p / λ` [-]; `pitch_deg` in degrees.
    ///
    /// Finite for every finite `β` and every `λ ≥ 0`, including `λ = 0` (no guard needed);
    /// negative `λ` is evaluated as `λ = 0`. NaN propagates.
    #[inline]
    #[must_use]
    pub fn cq(&self, tip_speed_ratio: f64, pitch_deg: f64) -> f64 {
        let lambda = if tip_speed_ratio < 0.0 {
            0.0
        } else {
            tip_speed_ratio
        };
        let beta = pitch_deg;
        let [c1, c2, c3, c4, c5] = self.lobe;
        let root = (beta * beta + 1.0).sqrt();
        // ½(β + √(β²+1)), written without cancellation for β < 0.
        let beta_pos = if beta >= 0.0 {
            0.5 * (beta + root)
        } else {
            0.5 / (root - beta)
        };
        let step = smooth_step(beta, self.step[1], self.step[2]);
        let step2 = smooth_step(beta, self.step2[1], self.step2[2]);
        let inv_lambda_i = 1.0 / (lambda + self.shift_per_deg * beta_pos)
            - self.step[0] * step
            - self.step2[0] * step2;
        let lobe = c1 * (c2 * inv_lambda_i - c3 * beta - c4) * (-c5 * inv_lambda_i).exp();
        let logistic = 1.0 / (1.0 + (self.logistic[1] * (self.logistic[0] - beta)).exp());
        let s = 0.01 * beta;
        let [w0, w1, w2] = self.logistic_weights;
        let [v0, v1, v2] = self.step_weights;
        let q0 = horner5(&self.q0, s) + w0 * logistic + v0 * step;
        let q1 = horner5(&self.q1, s) + w1 * logistic + v1 * step;
        let [d0, d1, d2, d3] = self.drag;
        let drag = d0 + s * (d1 + s * (d2 + s * d3)) + w2 * logistic + v2 * step;
        lobe * lambda / (lambda * lambda + self.standstill_sq) + q0 + lambda * (q1 - lambda * drag)
    }
}

/// `½ (1 − t/√(1 + t²))` with `t = rate (x − centre)`: a smooth step from 1 to 0, without `exp`.
#[inline]
fn smooth_step(x: f64, centre: f64, rate: f64) -> f64 {
    let t = rate * (x - centre);
    0.5 * (1.0 - t / (1.0 + t * t).sqrt())
}

/// `Σ cₖ xᵏ` for five coefficients, constant term first.
#[inline]
fn horner5(c: &[f64; 5], x: f64) -> f64 {
    c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * c[4])))
}

// ---------------------------------------------------------------------------------------------
// Table
// ---------------------------------------------------------------------------------------------

/// A coefficient table on a `λ × β` grid, e.g. the benchmark's `cq_table.csv`.
///
/// Text layout (CSV): optional comment lines starting with `#` (the first one may name the
/// coefficient, `# Cq(lambda, beta) …` or `# Cp(lambda, beta) …`), a header row whose first cell
/// is a label (e.g. `lambda\beta_deg`) and whose other cells are the pitch angles in degrees,
/// then one row per tip-speed ratio: `λ, value at β₁, value at β₂, …`. Both axes must be strictly
/// increasing and may be non-uniform; at least two rows and two pitch columns are needed.
///
/// Lookup is bilinear inside the grid and linear outside it, using the two nearest grid lines on
/// each axis; it uses binary search and does not allocate.
#[derive(Debug, Clone, PartialEq)]
pub struct AeroTable {
    kind: CoefficientKind,
    tip_speed_ratios: Vec<f64>,
    pitches_deg: Vec<f64>,
    /// Row-major: `values[lambda_index * pitches_deg.len() + pitch_index]`.
    values: Vec<f64>,
}

/// Why a coefficient table could not be read.
///
/// Carries the source name (usually the file path), the 1-based line, the column when one cell
/// is at fault, and what was expected. Displayed as
/// ``cq_table.csv:5: column `beta=10`: expected a number, found `abc` ``.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{source_name}{line}: {column}{expected}", line = LinePart(*.line), column = ColumnPart(.column.as_ref()))]
pub struct AeroTableError {
    source_name: String,
    line: Option<usize>,
    column: Option<TableColumn>,
    expected: String,
}

/// The column a table error points at.
#[derive(Debug, Clone, PartialEq, Eq)]
struct TableColumn {
    /// 1-based column index.
    index: usize,
    /// Name such as `lambda` or `beta=10`, when the header gives one.
    name: Option<String>,
}

struct LinePart(Option<usize>);

impl fmt::Display for LinePart {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(line) => write!(f, ":{line}"),
            None => Ok(()),
        }
    }
}

struct ColumnPart<'a>(Option<&'a TableColumn>);

impl fmt::Display for ColumnPart<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(TableColumn {
                name: Some(name), ..
            }) => write!(f, "column `{name}`: "),
            Some(TableColumn { index, name: None }) => write!(f, "column {index}: "),
            None => Ok(()),
        }
    }
}

impl AeroTableError {
    fn at(source_name: &str, line: usize, expected: impl Into<String>) -> Self {
        Self {
            source_name: source_name.to_owned(),
            line: Some(line),
            column: None,
            expected: expected.into(),
        }
    }

    fn in_column(mut self, index: usize, name: Option<String>) -> Self {
        self.column = Some(TableColumn { index, name });
        self
    }

    /// The source name given to [`AeroTable::parse`] or the path given to [`AeroTable::load`].
    #[must_use]
    pub fn source_name(&self) -> &str {
        &self.source_name
    }

    /// The 1-based line at fault; `None` when the file could not be read at all.
    #[must_use]
    pub fn line(&self) -> Option<usize> {
        self.line
    }

    /// The 1-based column index, when a single cell is at fault.
    #[must_use]
    pub fn column_index(&self) -> Option<usize> {
        self.column.as_ref().map(|c| c.index)
    }

    /// The column name (`lambda`, `beta=10`, …), when a single cell of a named column is at fault.
    #[must_use]
    pub fn column_name(&self) -> Option<&str> {
        self.column.as_ref().and_then(|c| c.name.as_deref())
    }

    /// What was expected and what was found instead.
    #[must_use]
    pub fn expected(&self) -> &str {
        &self.expected
    }
}

/// Parses one cell as a finite number; `what` names the expected quantity.
fn parse_cell(cell: &str, what: &str) -> Result<f64, String> {
    if cell.is_empty() {
        return Err(format!("expected {what}, found an empty cell"));
    }
    match cell.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("expected {what} (finite), found `{cell}`")),
        Err(_) => Err(format!("expected {what}, found `{cell}`")),
    }
}

/// The coefficient a comment line names, if any (`# Cq(` / `# Cp(`, also `C_q(` / `C_p(`).
fn kind_from_comment(comment: &str) -> Option<CoefficientKind> {
    let text = comment.trim_start_matches('#').trim_start();
    if text.starts_with("Cq(") || text.starts_with("C_q(") {
        Some(CoefficientKind::Cq)
    } else if text.starts_with("Cp(") || text.starts_with("C_p(") {
        Some(CoefficientKind::Cp)
    } else {
        None
    }
}

impl AeroTable {
    /// Parses a table from text.
    ///
    /// `source_name` (e.g. the file name) is only used in error messages. `kind` states whether
    /// the table holds `C_q` or `C_p`; with `None` it is read from a comment line before the
    /// header (`# Cq(…` or `# Cp(…`). A stated kind that contradicts the comment is an error.
    ///
    /// # Errors
    ///
    /// An [`AeroTableError`] with the line (and column) at fault for: an empty file, a missing
    /// header row, a cell that is not a number or not finite (NaN, inf), a row with the wrong
    /// number of cells, an axis that is not strictly increasing, fewer than two rows or pitch
    /// columns, or an unknown or contradictory coefficient kind.
    pub fn parse(
        text: &str,
        source_name: &str,
        kind: Option<CoefficientKind>,
    ) -> Result<Self, AeroTableError> {
        let err = |line: usize, expected: String| AeroTableError::at(source_name, line, expected);
        let mut comment_kind: Option<(CoefficientKind, usize)> = None;
        let mut header: Option<(usize, Vec<String>)> = None;
        let mut pitches: Vec<f64> = Vec::new();
        let mut lambdas: Vec<f64> = Vec::new();
        let mut values: Vec<f64> = Vec::new();
        let mut last_line = 0;
        let mut saw_content = false;

        for (index, raw) in text.lines().enumerate() {
            let line_no = index + 1;
            last_line = line_no;
            let line = raw.trim();
            if line.is_empty() {
                continue;
            }
            saw_content = true;
            if line.starts_with('#') {
                if header.is_none()
                    && let Some(found) = kind_from_comment(line)
                {
                    match comment_kind {
                        Some((previous, previous_line)) if previous != found => {
                            return Err(err(
                                line_no,
                                format!(
                                    "expected one coefficient kind, found {found} here and \
                                     {previous} on line {previous_line}"
                                ),
                            ));
                        }
                        Some(_) => {}
                        None => comment_kind = Some((found, line_no)),
                    }
                }
                continue;
            }
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            let Some((_, names)) = &header else {
                // First non-comment line: the header row.
                let label = cells.first().copied().unwrap_or_default();
                if label.parse::<f64>().is_ok() {
                    return Err(err(
                        line_no,
                        "expected a header row (`lambda\\beta_deg,<pitch angles in degrees>`), \
                         found a data row"
                            .to_owned(),
                    ));
                }
                for (j, cell) in cells.iter().enumerate().skip(1) {
                    let pitch = parse_cell(cell, "a pitch angle in degrees")
                        .map_err(|e| err(line_no, e).in_column(j + 1, None))?;
                    if let Some(&previous) = pitches.last()
                        && pitch <= previous
                    {
                        return Err(err(
                            line_no,
                            format!(
                                "expected strictly increasing pitch angles, found `{cell}` after \
                                 `{previous}`"
                            ),
                        )
                        .in_column(j + 1, None));
                    }
                    pitches.push(pitch);
                }
                if pitches.len() < 2 {
                    return Err(err(
                        line_no,
                        format!(
                            "expected a header row with at least two pitch angles, found {}",
                            pitches.len()
                        ),
                    ));
                }
                let names = cells
                    .iter()
                    .enumerate()
                    .map(|(j, c)| {
                        if j == 0 {
                            "lambda".to_owned()
                        } else {
                            format!("beta={c}")
                        }
                    })
                    .collect();
                header = Some((line_no, names));
                continue;
            };
            if cells.len() != names.len() {
                return Err(err(
                    line_no,
                    format!(
                        "expected {} cells (λ and {} pitch angles), found {}",
                        names.len(),
                        names.len() - 1,
                        cells.len()
                    ),
                ));
            }
            for (j, cell) in cells.iter().enumerate() {
                let column = || Some(names.get(j).cloned().unwrap_or_default());
                if j == 0 {
                    let lambda = parse_cell(cell, "a tip-speed ratio")
                        .map_err(|e| err(line_no, e).in_column(1, column()))?;
                    if let Some(&previous) = lambdas.last()
                        && lambda <= previous
                    {
                        return Err(err(
                            line_no,
                            format!(
                                "expected strictly increasing tip-speed ratios, found `{cell}` \
                                 after `{previous}`"
                            ),
                        )
                        .in_column(1, column()));
                    }
                    lambdas.push(lambda);
                } else {
                    let value = parse_cell(cell, "a number")
                        .map_err(|e| err(line_no, e).in_column(j + 1, column()))?;
                    values.push(value);
                }
            }
        }

        if !saw_content {
            return Err(err(
                1,
                "expected a C_q or C_p table, found an empty file".to_owned(),
            ));
        }
        if header.is_none() {
            return Err(err(
                last_line + 1,
                "expected a header row (`lambda\\beta_deg,<pitch angles in degrees>`), found the \
                 end of the file"
                    .to_owned(),
            ));
        }
        if lambdas.len() < 2 {
            return Err(err(
                last_line + 1,
                format!(
                    "expected at least two tip-speed-ratio rows, found {}",
                    lambdas.len()
                ),
            ));
        }
        let kind = match (kind, comment_kind) {
            (Some(stated), Some((found, line))) if stated != found => {
                return Err(err(
                    line,
                    format!(
                        "expected a {stated} table as stated by the caller, found a {found} comment"
                    ),
                ));
            }
            (Some(stated), _) => stated,
            (None, Some((found, _))) => found,
            (None, None) => {
                return Err(err(
                    1,
                    "cannot tell whether the table holds C_q or C_p: state it, either with a \
                     first comment line `# Cq(lambda, beta) ...` or `# Cp(lambda, beta) ...`, or \
                     by passing the coefficient kind when loading"
                        .to_owned(),
                ));
            }
        };
        Ok(Self {
            kind,
            tip_speed_ratios: lambdas,
            pitches_deg: pitches,
            values,
        })
    }

    /// Reads and parses a table file; see [`AeroTable::parse`]. Errors name the path.
    ///
    /// # Errors
    ///
    /// As [`AeroTable::parse`], plus an error without line number when the file cannot be read.
    pub fn load(path: &Path, kind: Option<CoefficientKind>) -> Result<Self, AeroTableError> {
        let source_name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| AeroTableError {
            source_name: source_name.clone(),
            line: None,
            column: None,
            expected: format!("expected a readable table file, found an error: {e}"),
        })?;
        Self::parse(&text, &source_name, kind)
    }

    /// Which coefficient the table holds.
    #[must_use]
    pub fn kind(&self) -> CoefficientKind {
        self.kind
    }

    /// The tip-speed-ratio axis [-], strictly increasing.
    #[must_use]
    pub fn tip_speed_ratios(&self) -> &[f64] {
        &self.tip_speed_ratios
    }

    /// The pitch axis in degrees, strictly increasing.
    #[must_use]
    pub fn pitches_deg(&self) -> &[f64] {
        &self.pitches_deg
    }

    /// The stored value (of [`AeroTable::kind`]) at a grid node, `None` outside the grid.
    #[must_use]
    pub fn grid_value(&self, lambda_index: usize, pitch_index: usize) -> Option<f64> {
        if lambda_index >= self.tip_speed_ratios.len() || pitch_index >= self.pitches_deg.len() {
            return None;
        }
        self.values
            .get(lambda_index * self.pitches_deg.len() + pitch_index)
            .copied()
    }

    /// The stored coefficient at `(λ, β)`: bilinear inside the grid, linear outside.
    #[inline]
    fn interpolate(&self, tip_speed_ratio: f64, pitch_deg: f64) -> f64 {
        let (i, t) = bracket(&self.tip_speed_ratios, tip_speed_ratio);
        let (j, s) = bracket(&self.pitches_deg, pitch_deg);
        let columns = self.pitches_deg.len();
        let row = i * columns + j;
        let v00 = self.values[row];
        let v01 = self.values[row + 1];
        let v10 = self.values[row + columns];
        let v11 = self.values[row + columns + 1];
        // Weights (1 − s, s) and (1 − t, t) reproduce grid values exactly at the nodes.
        let low = (1.0 - s) * v00 + s * v01;
        let high = (1.0 - s) * v10 + s * v11;
        (1.0 - t) * low + t * high
    }

    /// Power coefficient `C_p(λ, β)` [-], `pitch_deg` in degrees; `λ C_q` for a `C_q` table.
    #[inline]
    #[must_use]
    pub fn cp(&self, tip_speed_ratio: f64, pitch_deg: f64) -> f64 {
        match self.kind {
            CoefficientKind::Cp => self.interpolate(tip_speed_ratio, pitch_deg),
            CoefficientKind::Cq => tip_speed_ratio * self.interpolate(tip_speed_ratio, pitch_deg),
        }
    }

    /// Torque coefficient `C_q(λ, β)` [-], `pitch_deg` in degrees; `C_p/λ` for a `C_p` table,
    /// with `λ` raised to [`MIN_TIP_SPEED_RATIO`] when below it.
    #[inline]
    #[must_use]
    pub fn cq(&self, tip_speed_ratio: f64, pitch_deg: f64) -> f64 {
        match self.kind {
            CoefficientKind::Cq => self.interpolate(tip_speed_ratio, pitch_deg),
            CoefficientKind::Cp => {
                let lambda = if tip_speed_ratio < MIN_TIP_SPEED_RATIO {
                    MIN_TIP_SPEED_RATIO
                } else {
                    tip_speed_ratio
                };
                self.interpolate(lambda, pitch_deg) / lambda
            }
        }
    }
}

/// Index `i` of the grid interval `[axis[i], axis[i+1]]` to use for `x` (the nearest one when `x`
/// is outside the axis) and the fraction `(x − axis[i]) / (axis[i+1] − axis[i])`.
///
/// `axis` has at least two strictly increasing entries (checked when the table is built).
#[inline]
fn bracket(axis: &[f64], x: f64) -> (usize, f64) {
    let above = axis.partition_point(|&node| node <= x);
    let i = above.saturating_sub(1).min(axis.len() - 2);
    let (low, high) = (axis[i], axis[i + 1]);
    (i, (x - low) / (high - low))
}

// ---------------------------------------------------------------------------------------------
// Model
// ---------------------------------------------------------------------------------------------

/// The aerodynamic model the plant uses: the shipped closed form or a user table.
#[derive(Debug, Clone, PartialEq)]
pub enum AeroModel {
    /// A closed form, normally [`AnalyticAero::SHIPPED`].
    Analytic(AnalyticAero),
    /// A user-supplied table.
    Table(AeroTable),
}

impl Default for AeroModel {
    /// The shipped analytic model.
    fn default() -> Self {
        Self::Analytic(AnalyticAero::SHIPPED)
    }
}

impl From<AnalyticAero> for AeroModel {
    fn from(model: AnalyticAero) -> Self {
        Self::Analytic(model)
    }
}

impl From<AeroTable> for AeroModel {
    fn from(table: AeroTable) -> Self {
        Self::Table(table)
    }
}

impl AeroModel {
    /// Power coefficient `C_p(λ, β)` [-]; `pitch_deg` in degrees.
    #[inline]
    #[must_use]
    pub fn cp(&self, tip_speed_ratio: f64, pitch_deg: f64) -> f64 {
        match self {
            Self::Analytic(model) => model.cp(tip_speed_ratio, pitch_deg),
            Self::Table(table) => table.cp(tip_speed_ratio, pitch_deg),
        }
    }

    /// Torque coefficient `C_q(λ, β)` [-]; `pitch_deg` in degrees.
    #[inline]
    #[must_use]
    pub fn cq(&self, tip_speed_ratio: f64, pitch_deg: f64) -> f64 {
        match self {
            Self::Analytic(model) => model.cq(tip_speed_ratio, pitch_deg),
            Self::Table(table) => table.cq(tip_speed_ratio, pitch_deg),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: AnalyticAero = AnalyticAero::SHIPPED;

    #[test]
    fn shipped_model_is_finite_over_the_domain() {
        // λ ∈ [0, 30], β ∈ [−10°, 100°], plus standstill, tiny and negative λ.
        for il in 0..=600 {
            let lambda = 0.05 * f64::from(il);
            for ib in 0..=1100 {
                let beta = -10.0 + 0.1 * f64::from(ib);
                let (cq, cp) = (SHIPPED.cq(lambda, beta), SHIPPED.cp(lambda, beta));
                assert!(cq.is_finite() && cp.is_finite(), "λ = {lambda}, β = {beta}");
            }
        }
        for beta in [-10.0, -2.0, -1.0, 0.0, 1.0, 45.0, 100.0] {
            for lambda in [0.0, 1e-300, 1e-12, -1.0, -1e6] {
                assert!(
                    SHIPPED.cq(lambda, beta).is_finite(),
                    "λ = {lambda}, β = {beta}"
                );
            }
        }
        assert!(SHIPPED.cq(f64::NAN, 0.0).is_nan());
        assert!(SHIPPED.cq(8.0, f64::NAN).is_nan());
    }

    #[test]
    fn shipped_model_is_smooth_over_the_domain() {
        // No poles: finite differences stay bounded on a fine grid (β³ + 1 = 0 at β = −1° was
        // the textbook form's pole; λ + 0.08 β = 0 its other one).
        let h = 1e-4;
        for il in 0..=300 {
            let lambda = 0.1 * f64::from(il);
            for ib in 0..=440 {
                let beta = -10.0 + 0.25 * f64::from(ib);
                let d_beta =
                    (SHIPPED.cq(lambda, beta + h) - SHIPPED.cq(lambda, beta - h)) / (2.0 * h);
                let d_lambda = (SHIPPED.cq(lambda + h, beta)
                    - SHIPPED.cq((lambda - h).max(0.0), beta))
                    / (lambda + h - (lambda - h).max(0.0));
                assert!(
                    d_beta.abs() < 1.0,
                    "∂C_q/∂β = {d_beta} at λ = {lambda}, β = {beta}"
                );
                assert!(
                    d_lambda.abs() < 10.0,
                    "∂C_q/∂λ = {d_lambda} at λ = {lambda}, β = {beta}"
                );
            }
        }
    }

    #[test]
    fn shipped_cp_falls_with_pitch_in_the_operating_region() {
        // λ ∈ [3, 9], β ∈ [0°, 30°] (the operating region; the pitch the controller uses up to
        // 25 m/s is below 20°): pitching to feather always sheds power.
        for il in 0..=120 {
            let lambda = 3.0 + 0.05 * f64::from(il);
            let mut previous = SHIPPED.cp(lambda, 0.0);
            for ib in 1..=600 {
                let beta = 0.05 * f64::from(ib);
                let cp = SHIPPED.cp(lambda, beta);
                assert!(
                    cp < previous,
                    "C_p rises at λ = {lambda}, β = {beta}: {previous} → {cp}"
                );
                previous = cp;
            }
        }
    }

    #[test]
    fn shipped_cp_is_high_near_the_optimal_tip_speed_ratio() {
        for il in 0..=300 {
            let lambda = 6.0 + 0.01 * f64::from(il);
            let cp = SHIPPED.cp(lambda, 0.0);
            assert!(cp > 0.35, "C_p({lambda}, 0) = {cp}");
            assert!(cp < 0.46, "C_p({lambda}, 0) = {cp}");
        }
    }

    #[test]
    fn shipped_cq_is_finite_and_continuous_at_standstill() {
        for ib in 0..=110 {
            let beta = -10.0 + f64::from(ib);
            let at_zero = SHIPPED.cq(0.0, beta);
            assert!(at_zero.is_finite());
            assert!(
                (SHIPPED.cq(1e-6, beta) - at_zero).abs() < 1e-5,
                "β = {beta}"
            );
            assert_eq!(SHIPPED.cq(-3.0, beta), at_zero);
            assert_eq!(SHIPPED.cp(0.0, beta), 0.0);
            // The standstill torque coefficient stays modest. The table has no data below
            // λ = 1 (its C_q there is within ±0.03); the fit anchors C_q(0, β) to the linear
            // extrapolation of its first two rows, so this is plausible, not validated.
            // Within the table's pitch range the bound is tighter than in the extrapolation.
            let bound = if (-2.0..=95.0).contains(&beta) {
                0.06
            } else {
                0.15
            };
            assert!(at_zero.abs() < bound, "C_q(0, {beta}) = {at_zero}");
        }
    }

    #[test]
    fn cp_is_lambda_times_cq() {
        for (lambda, beta) in [
            (0.5, 0.0),
            (3.9, 20.0),
            (8.0, 0.0),
            (12.0, 60.0),
            (25.0, -5.0),
        ] {
            let (cq, cp) = (SHIPPED.cq(lambda, beta), SHIPPED.cp(lambda, beta));
            assert!((cp - lambda * cq).abs() <= 1e-15 * cp.abs().max(1.0));
        }
    }

    #[test]
    fn coefficients_round_trip() {
        let c = SHIPPED.coefficients();
        assert_eq!(AnalyticAero::from_coefficients(c), SHIPPED);
        let mut other = c;
        other[0] *= 2.0;
        assert_ne!(AnalyticAero::from_coefficients(other), SHIPPED);
    }

    #[test]
    fn shipped_cq_speed() {
        // Not a benchmark, a tripwire: the plant calls this ~5e7 times per 4400 s run.
        let start = std::time::Instant::now();
        let mut sum = 0.0;
        let n = 1_000_000;
        for k in 0..n {
            let x = f64::from(k) * 1e-6;
            sum += SHIPPED.cq(2.0 + 10.0 * x, 25.0 * x);
        }
        let per_call = start.elapsed().as_secs_f64() / f64::from(n);
        println!(
            "AnalyticAero::cq: {:.0} ns per call (checksum {sum:.3})",
            per_call * 1e9
        );
        assert!(per_call < 2e-6);
    }

    #[test]
    fn kind_display() {
        assert_eq!(CoefficientKind::Cq.to_string(), "C_q");
        assert_eq!(CoefficientKind::Cp.to_string(), "C_p");
    }

    #[test]
    fn bracket_picks_the_nearest_interval() {
        let axis = [-2.0, 0.0, 5.0, 95.0];
        assert_eq!(bracket(&axis, -2.0), (0, 0.0));
        assert_eq!(bracket(&axis, -4.0), (0, -1.0));
        assert_eq!(bracket(&axis, 0.0), (1, 0.0));
        assert_eq!(bracket(&axis, 2.5), (1, 0.5));
        assert_eq!(bracket(&axis, 95.0), (2, 1.0));
        assert_eq!(bracket(&axis, 185.0), (2, 2.0));
        assert!(bracket(&axis, f64::NAN).1.is_nan());
    }

    #[test]
    fn error_display() {
        let e = AeroTableError::at("cq_table.csv", 5, "expected a number, found `abc`")
            .in_column(16, Some("beta=10".to_owned()));
        assert_eq!(
            e.to_string(),
            "cq_table.csv:5: column `beta=10`: expected a number, found `abc`"
        );
        let e = AeroTableError::at("t.csv", 2, "x").in_column(3, None);
        assert_eq!(e.to_string(), "t.csv:2: column 3: x");
        let e = AeroTableError {
            source_name: "t.csv".into(),
            line: None,
            column: None,
            expected: "y".into(),
        };
        assert_eq!(e.to_string(), "t.csv: y");
    }

    #[test]
    fn default_model_is_shipped() {
        assert_eq!(AeroModel::default(), AeroModel::Analytic(SHIPPED));
    }
}
