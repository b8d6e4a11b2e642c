//! Independent verification of a solution in f64.
//!
//! clarabel's own residuals say that its *vectorised* problem is solved; they cannot notice a
//! wrong vectorisation, a wrong sign, or an answer that is only feasible up to the solver's
//! tolerance on badly scaled data (DESIGN.md §5: a wrong scaling still reports `Solved`). So
//! after every solve each constraint matrix is rebuilt **from the user's expressions and the
//! returned variable values**, with nalgebra, never from clarabel's slack `s`, and its extreme
//! eigenvalue is compared with the margin.

use nalgebra::{DMatrix, SymmetricEigen};

use super::expr::{ConstraintKind, VarValues};
use super::lower::scale_rows_cols;
use super::outcome::{ConstraintCheck, SdpError, VerificationReport, VerifyTolerance};
use super::problem::{Body, LmiProblem};
use super::scaling::Scaling;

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
