//! Independent verification of a solution in f64.
//!
//! clarabel's own residuals say that its *vectorised* problem is solved; they cannot notice a
//! wrong vectorisation, a wrong sign, or an answer that is only feasible up to the solver's
//! tolerance on badly scaled data (DESIGN.md §5: a wrong scaling still reports `Solved`). So
//! after every solve each constraint matrix is rebuilt **from the user's expressions and the
//! returned variable values**, with nalgebra, never from clarabel's slack `s`, and its extreme
//! eigenvalue is compared with the margin.

use std::fmt;

use nalgebra::{DMatrix, SymmetricEigen};

use super::error::SdpError;
use super::lower::scale_rows_cols;
use super::problem::{Body, ConstraintKind, LmiProblem};
use super::scaling::Scaling;
use super::values::VarValues;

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

/// Extreme eigenvalue of the symmetric part of `m`: the largest if `largest`, else the
/// smallest. NaN if `m` has non-finite entries or the eigensolver does not converge.
fn extreme_eigenvalue(m: &DMatrix<f64>, largest: bool) -> f64 {
    if m.iter().any(|v| !v.is_finite()) {
        return f64::NAN;
    }
    if m.is_empty() {
        return if largest {
            f64::NEG_INFINITY
        } else {
            f64::INFINITY
        };
    }
    let sym = (m + m.transpose()) * 0.5;
    match SymmetricEigen::try_new(sym, f64::EPSILON, 100_000) {
        Some(e) if largest => e.eigenvalues.max(),
        Some(e) => e.eigenvalues.min(),
        None => f64::NAN,
    }
}

impl LmiProblem {
    /// Checks every constraint at `values` in f64: rebuilds each constraint matrix from its
    /// expressions with nalgebra, applies the scaling's congruence if any, and compares its
    /// extreme eigenvalue with the margin (see [`VerifyTolerance`]). Missing or non-finite
    /// values fail the check (`worst` is NaN). [`solve`](Self::solve) calls this; it is public
    /// so that stored designs can be re-checked.
    ///
    /// # Errors
    /// [`SdpError::ForeignVariable`] if `values` or `scaling` belong to another problem.
    pub fn verify(
        &self,
        values: &VarValues,
        scaling: Option<&Scaling>,
        tolerance: VerifyTolerance,
    ) -> Result<VerificationReport, SdpError> {
        if values.problem != self.tag {
            return Err(SdpError::ForeignVariable {
                context: "verify".into(),
            });
        }
        if let Some(s) = scaling {
            s.check_for(self)?;
        }
        let mut checks = Vec::with_capacity(self.constraints.len());
        for (index, c) in self.constraints.iter().enumerate() {
            let outer = scaling.and_then(|s| s.constraint_scale(index));
            let shape = c.shape();
            let (worst, bound, original_worst) = match &c.body {
                Body::Lmi(m) => {
                    let largest = c.kind == ConstraintKind::NegativeDefinite;
                    let full = m.evaluate(values);
                    let worst_of = |f: Option<&DMatrix<f64>>| {
                        f.map_or(f64::NAN, |f| extreme_eigenvalue(f, largest))
                    };
                    let scaled = match (outer, &full) {
                        (Some((d, _)), Some(f)) => Some(scale_rows_cols(f, Some(d), Some(d))),
                        _ => None,
                    };
                    let required = c.margin * (1.0 - tolerance.margin_rel);
                    let bound = if largest {
                        -required + tolerance.abs
                    } else {
                        required - tolerance.abs
                    };
                    match scaled {
                        Some(s) => (worst_of(Some(&s)), bound, Some(worst_of(full.as_ref()))),
                        None => (worst_of(full.as_ref()), bound, None),
                    }
                }
                Body::Equality(f) => {
                    let (l, r) = outer.map_or((None, None), |(l, r)| (Some(l), Some(r)));
                    let residual = f.evaluate(values);
                    let scale = f.magnitude(values).unwrap_or(f64::NAN);
                    let worst_of = |m: &DMatrix<f64>| {
                        if m.iter().all(|v| v.is_finite()) {
                            m.amax()
                        } else {
                            f64::NAN
                        }
                    };
                    match residual {
                        Some(res) => {
                            let scaled = scale_rows_cols(&res, l, r);
                            // The term magnitude in scaled coordinates: bound it by the
                            // largest scaled entry of the unscaled magnitude.
                            let factor = l
                                .map_or(1.0, |l| l.iter().fold(0.0_f64, |a, v| a.max(v.abs())))
                                * r.map_or(1.0, |r| r.iter().fold(0.0_f64, |a, v| a.max(v.abs())));
                            let bound = tolerance.equality_rel * scale * factor + tolerance.abs;
                            let original = outer.map(|_| worst_of(&res));
                            (worst_of(&scaled), bound, original)
                        }
                        None => (f64::NAN, 0.0, None),
                    }
                }
            };
            let passed = match c.kind {
                ConstraintKind::NegativeDefinite | ConstraintKind::Equality => worst <= bound,
                ConstraintKind::PositiveDefinite => worst >= bound,
            };
            checks.push(ConstraintCheck {
                name: c.name.clone(),
                kind: c.kind,
                shape,
                margin: c.margin,
                worst,
                bound,
                original_worst,
                passed,
            });
        }
        let objective = self.objective.as_ref().map(|o| {
            o.evaluate(values)
                .and_then(|v| v.get(0).copied())
                .unwrap_or(f64::NAN)
        });
        Ok(VerificationReport {
            checks,
            objective,
            tolerance,
        })
    }
}
