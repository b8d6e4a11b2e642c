//! What building, solving and checking an LMI problem gives back: the [`Solution`] with its
//! [`SolveInfo`] and [`VerificationReport`], or an [`SdpError`]. Data only (the solve is in
//! `solve`, the check in `verify`), so that every stage can return these types without
//! depending on the stages that make them.

use std::fmt;
use std::time::Duration;

use clarabel::solver::SolverStatus;
use nalgebra::DMatrix;

use super::expr::{ConstraintKind, Var, VarValues};

/// Everything that can go wrong while building, solving or checking an LMI problem.
#[derive(Debug, thiserror::Error)]
pub enum SdpError {
    /// Operands or data of the wrong shape.
    #[error("{context}: dimension mismatch: {detail}")]
    Shape {
        /// What was being built (constraint name, function).
        context: String,
        /// Which operand and what was expected.
        detail: String,
    },

    /// A variable handle (or constraint id) of a different problem was used.
    #[error("{context}: variable or constraint belongs to another problem")]
    ForeignVariable {
        /// Where it was used.
        context: String,
    },

    /// A diagonal block of an LMI is not symmetric, so the LMI is not well defined (the PSD
    /// cone only sees the upper triangle).
    #[error(
        "constraint '{constraint}': diagonal block {block} is not symmetric \
         (largest |F − Fᵀ| in its data: {asymmetry:e})"
    )]
    NotSymmetric {
        /// Constraint name.
        constraint: String,
        /// Index of the diagonal block.
        block: usize,
        /// Largest asymmetry found in the block's constant or coefficient matrices.
        asymmetry: f64,
    },

    /// A margin that is negative or not finite.
    #[error("constraint '{constraint}': the margin must be finite and ≥ 0, got {margin}")]
    InvalidMargin {
        /// Constraint name.
        constraint: String,
        /// The margin given.
        margin: f64,
    },

    /// Problem data with NaN or infinite entries.
    #[error("{context}: data contains NaN or infinity")]
    NonFinite {
        /// Where.
        context: String,
    },

    /// A scaling that does not fit the problem (wrong length, zero or non-finite entries,
    /// different left and right factors on a symmetric variable).
    #[error("invalid scaling: {detail}")]
    InvalidScaling {
        /// What is wrong.
        detail: String,
    },

    /// The problem has no decision variables.
    #[error("the problem has no decision variables")]
    Empty,

    /// clarabel rejected the assembled data (should not happen: the builder checks shapes).
    #[error("clarabel rejected the problem data: {0}")]
    Setup(#[from] clarabel::solver::SolverError),

    /// The constraints admit no solution: clarabel found a certificate of primal
    /// infeasibility.
    #[error(
        "infeasible: no values of the decision variables satisfy the constraints \
         (clarabel: {status:?} after {iterations} iterations)"
    )]
    Infeasible {
        /// clarabel's status (`PrimalInfeasible` or `AlmostPrimalInfeasible`).
        status: SolverStatus,
        /// Interior-point iterations.
        iterations: u32,
    },

    /// The objective is unbounded below on the feasible set (certificate of dual
    /// infeasibility).
    #[error(
        "unbounded: the objective has no lower bound on the feasible set \
         (clarabel: {status:?} after {iterations} iterations)"
    )]
    Unbounded {
        /// clarabel's status (`DualInfeasible` or `AlmostDualInfeasible`).
        status: SolverStatus,
        /// Interior-point iterations.
        iterations: u32,
    },

    /// clarabel stopped without converging (iteration or time limit, numerical trouble). The
    /// last iterate, mapped back and verified, is attached for inspection.
    #[error(
        "clarabel stopped without a solution: {:?} after {} iterations; the last iterate {}",
        partial.info.status,
        partial.info.iterations,
        if partial.verification.passed() { "passes verification" } else { "fails verification" }
    )]
    NotSolved {
        /// The last iterate with its solver information and verification report.
        partial: Box<Solution>,
    },

    /// clarabel reported success but the independent f64 check of the constraints, rebuilt
    /// from the returned variable values, failed. The answer must not be used.
    #[error("clarabel reported {status:?} but the independent check failed:\n{report}")]
    VerificationFailed {
        /// clarabel's status.
        status: SolverStatus,
        /// The failing report.
        report: Box<VerificationReport>,
    },
}

/// What the solver reported, and how long each stage took.
#[derive(Clone, Debug, PartialEq)]
pub struct SolveInfo {
    /// clarabel's termination status.
    pub status: SolverStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Primal objective (`qᵀx` plus the objective's constant; 0 for a feasibility problem).
    pub primal_objective: f64,
    /// Dual objective (plus the objective's constant).
    pub dual_objective: f64,
    /// clarabel's relative primal residual.
    pub primal_residual: f64,
    /// clarabel's relative dual residual.
    pub dual_residual: f64,
    /// Time clarabel reports for setup and solve.
    pub solve_time: Duration,
    /// Time to lower the expressions to `(q, A, b, cones)`.
    pub build_time: Duration,
    /// Time of the verification.
    pub verify_time: Duration,
    /// Wall-clock time of the whole call (build, clarabel, mapping back, verification).
    pub wall_time: Duration,
    /// Number of scalar unknowns.
    pub unknowns: usize,
    /// Rows of `A` (the total cone dimension).
    pub rows: usize,
    /// Side of each PSD cone, in constraint order.
    pub psd_sides: Vec<usize>,
}

impl SolveInfo {
    /// The status in words: clarabel's name, or `"stopped early"` when an [`EarlyStop`] rule
    /// ended the iteration (clarabel's `CallbackTerminated`; the answer was verified like any
    /// other).
    #[must_use]
    pub fn status_label(&self) -> String {
        match self.status {
            SolverStatus::CallbackTerminated => "stopped early".to_owned(),
            other => format!("{other:?}"),
        }
    }
}

impl fmt::Display for SolveInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} in {} iterations; primal {:.10e}, dual {:.10e}; residuals {:.1e}/{:.1e}; \
             {} unknowns, {} rows, PSD sides {:?}; build {:.2?}, clarabel {:.2?}, verify {:.2?}, \
             total {:.2?}",
            self.status_label(),
            self.iterations,
            self.primal_objective,
            self.dual_objective,
            self.primal_residual,
            self.dual_residual,
            self.unknowns,
            self.rows,
            self.psd_sides,
            self.build_time,
            self.solve_time,
            self.verify_time,
            self.wall_time
        )
    }
}

/// A verified solution: the variables' values, the solver's report and the verification.
#[derive(Clone, Debug)]
pub struct Solution {
    /// The value of every variable (in original coordinates when the problem was scaled).
    pub values: VarValues,
    /// What the solver reported.
    pub info: SolveInfo,
    /// The independent check of every constraint at `values`.
    pub verification: VerificationReport,
}

impl Solution {
    /// The value of a variable.
    ///
    /// # Errors
    /// [`SdpError::ForeignVariable`] if `var` is not a variable of the solved problem.
    pub fn value(&self, var: Var) -> Result<&DMatrix<f64>, SdpError> {
        self.values
            .get(var)
            .ok_or_else(|| SdpError::ForeignVariable {
                context: "Solution::value".into(),
            })
    }

    /// The value of a scalar variable (or entry (0, 0) of a matrix one).
    ///
    /// # Errors
    /// As [`value`](Self::value).
    pub fn scalar(&self, var: Var) -> Result<f64, SdpError> {
        let m = self.value(var)?;
        m.get(0).copied().ok_or_else(|| SdpError::ForeignVariable {
            context: "Solution::scalar".into(),
        })
    }
}

/// Tolerances of the verification.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VerifyTolerance {
    /// Relative slack on the margin: `F ⪯ −margin·I` passes if `λ_max(F) ≤ −margin·(1 −
    /// margin_rel) + abs`.
    pub margin_rel: f64,
    /// Absolute slack (matters only for margin 0, i.e. non-strict inequalities).
    pub abs: f64,
    /// Equalities pass if `max |F − G| ≤ equality_rel · (largest entry of any term) + abs`.
    pub equality_rel: f64,
}

impl Default for VerifyTolerance {
    fn default() -> Self {
        Self {
            margin_rel: 1e-2,
            abs: 1e-9,
            equality_rel: 1e-6,
        }
    }
}

/// The check of one constraint.
#[derive(Clone, Debug, PartialEq)]
pub struct ConstraintCheck {
    /// The constraint's name.
    pub name: String,
    /// Its kind.
    pub kind: ConstraintKind,
    /// `(rows, cols)` of its matrix.
    pub shape: (usize, usize),
    /// Its margin.
    pub margin: f64,
    /// The worst value found: `λ_max` for `⪯ −margin·I`, `λ_min` for `⪰ margin·I` (of the
    /// matrix the margin applies to, i.e. `D F D` when the constraint is scaled), the largest
    /// absolute residual for an equality. NaN if the matrix could not be evaluated.
    pub worst: f64,
    /// The bound `worst` was compared with.
    pub bound: f64,
    /// For a scaled constraint, the same quantity for the unscaled matrix `F` (for
    /// information: on badly scaled data its small eigenvalues are not accurate in f64).
    pub original_worst: Option<f64>,
    /// Whether the constraint holds.
    pub passed: bool,
}

/// The result of [`LmiProblem::verify`]: one [`ConstraintCheck`] per constraint.
#[derive(Clone, Debug, PartialEq)]
pub struct VerificationReport {
    /// One check per constraint, in declaration order.
    pub checks: Vec<ConstraintCheck>,
    /// The objective evaluated at the values (`None` for a feasibility problem).
    pub objective: Option<f64>,
    /// The tolerances used.
    pub tolerance: VerifyTolerance,
}

impl VerificationReport {
    /// Whether every constraint holds.
    #[must_use]
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.passed)
    }

    /// The failing checks.
    pub fn failures(&self) -> impl Iterator<Item = &ConstraintCheck> {
        self.checks.iter().filter(|c| !c.passed)
    }

    /// The check of the constraint called `name`.
    #[must_use]
    pub fn check(&self, name: &str) -> Option<&ConstraintCheck> {
        self.checks.iter().find(|c| c.name == name)
    }
}

impl fmt::Display for VerificationReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for c in &self.checks {
            let (what, op) = match c.kind {
                ConstraintKind::NegativeDefinite => ("λ_max", "≤"),
                ConstraintKind::PositiveDefinite => ("λ_min", "≥"),
                ConstraintKind::Equality => ("max|res|", "≤"),
            };
            write!(
                f,
                "  [{}] {} ({}×{}, margin {:e}): {what} = {:.6e} {op} {:.6e}",
                if c.passed { "ok" } else { "FAIL" },
                c.name,
                c.shape.0,
                c.shape.1,
                c.margin,
                c.worst,
                c.bound
            )?;
            if let Some(o) = c.original_worst {
                write!(f, " (unscaled: {o:.6e})")?;
            }
            writeln!(f)?;
        }
        if let Some(o) = self.objective {
            writeln!(f, "  objective = {o:.12e}")?;
        }
        Ok(())
    }
}

impl VarValues {
    /// Replaces the value of `var`.
    ///
    /// # Errors
    /// [`SdpError::ForeignVariable`] if `var` is not a variable of this problem,
    /// [`SdpError::Shape`] if `value` does not have the variable's shape.
    pub fn set(&mut self, var: Var, value: DMatrix<f64>) -> Result<(), SdpError> {
        if var.problem != self.problem {
            return Err(SdpError::ForeignVariable {
                context: "VarValues::set".into(),
            });
        }
        let Some(slot) = self.values.get_mut(var.index) else {
            return Err(SdpError::ForeignVariable {
                context: "VarValues::set".into(),
            });
        };
        if value.shape() != var.kind().shape() {
            return Err(SdpError::Shape {
                context: "VarValues::set".into(),
                detail: format!(
                    "variable is {}×{}, value is {}×{}",
                    var.rows(),
                    var.cols(),
                    value.nrows(),
                    value.ncols()
                ),
            });
        }
        *slot = value;
        Ok(())
    }
}
