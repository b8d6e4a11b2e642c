//! Diagonal scaling of an LMI problem: state-coordinate changes applied before solving and
//! undone afterwards.
//!
//! # Why
//!
//! The turbine's matrices span 1e-7 … 1e5 (DESIGN.md §5). Interior-point solvers work in
//! f64 with relative tolerances around 1e-8, so on such data they stop early
//! ("almost solved"), fail, or return answers whose constraints do not hold when rebuilt. A
//! change of state coordinates `x = T x̃` with `T = diag(t)` makes the data well scaled
//! without changing the problem: `Ã = T⁻¹AT`, `B̃ = T⁻¹B`, `C̃ = CT`. Measured with CVXPY, a
//! naively chosen scaling made clarabel fail outright, so the scaling is an explicit,
//! separate choice ([`balancing_scale`] and [`balancing_scale_io`] are starting points), and
//! every answer is verified against the
//! original, unscaled data.
//!
//! # What it does
//!
//! A [`Scaling`] holds diagonal factors of two sorts:
//!
//! * **variable substitutions** `X = D_l X̃ D_r` ([`Scaling::symmetric`]: `X = D X̃ D`;
//!   [`Scaling::full`]; [`Scaling::scalar`]: `x = s·x̃`): clarabel solves for `X̃`, and the
//!   solution is mapped back to `X`;
//! * **constraint congruences** `F ↦ D F D` ([`Scaling::congruence`], for LMIs) and
//!   `F ↦ D_l F D_r` ([`Scaling::equality`]). A congruence with a nonsingular `D` does not
//!   change whether `F ≺ 0`, so the scaled problem is equivalent to the original.
//!
//! The factors are applied to the lowered data (every `L·X·R` becomes
//! `(C_l L D_l) X̃ (D_r R C_r)`); the user's expressions are not rebuilt.
//!
//! **The margin is imposed on the scaled matrix**: `D F D ⪯ −margin·I`, i.e. in original
//! coordinates `F ⪯ −margin·D⁻²`. (Imposing `F ⪯ −margin·I` exactly would put
//! `margin·D²` — the very spread the scaling removes — back into the data.) The verification
//! rebuilds `F` from the *original* expressions and the mapped-back values, forms `D F D`, and
//! checks its eigenvalues against the margin; it also reports `F`'s own extreme eigenvalue.
//!
//! # Recipe for a state scaling `x = T x̃`
//!
//! For a quadratic Lyapunov function `xᵀPx = x̃ᵀP̃x̃`, `P̃ = TPT`:
//!
//! * `P = T⁻¹ P̃ T⁻¹`: `scaling.symmetric(p, &t_inv)`;
//! * a gain into the state equation, `L = T L̃` (`n×p`): `scaling.full(l, &t, &ones_p)`;
//!   `Y = P L = T⁻¹ Ỹ`: `scaling.full(y, &t_inv, &ones_p)`;
//! * every LMI whose block rows are indexed by states gets the congruence `T` on those rows and
//!   `I` on the others: `scaling.congruence(c, &stack(&[&t, &ones_m, &ones_p]))`. Then
//!   `T(AᵀP + PA)T = ÃᵀP̃ + P̃Ã`, `T·P·B = P̃B̃`, `T·Cᵀ = C̃ᵀ`.
//!
//! ```
//! use fdid_design::sdp::{LmiProblem, Scaling, SolveSettings, balancing_scale, he};
//! use nalgebra::dmatrix;
//!
//! // A badly scaled stable A (a well-scaled one seen in coordinates T = diag(1e-3, 1, 1e3)).
//! let a = dmatrix![-1.0, 2e-3, 0.0; 0.0, -2.0, 1e-3; 0.0, 0.0, -3.0];
//! let mut lmi = LmiProblem::new();
//! let p = lmi.symmetric("P", 3);
//! let lyap = lmi.negative_definite("AᵀP + PA ≺ 0", he(p * &a), 1e-3).unwrap();
//! let pos = lmi.positive_definite("P ≻ 0", p, 1e-3).unwrap();
//!
//! let t = balancing_scale(&a).unwrap();
//! let t_inv = t.map(|v| 1.0 / v);
//! let mut scaling = Scaling::new(&lmi);
//! scaling.symmetric(p, &t_inv).unwrap();
//! scaling.congruence(lyap, &t).unwrap();
//! scaling.congruence(pos, &t).unwrap();
//! let solution = lmi.solve_scaled(&scaling, &SolveSettings::default()).unwrap();
//! assert!(solution.verification.passed());
//! ```

use nalgebra::{DMatrix, DVector};

use super::expr::{ConstraintKind, Var, VarKind};
use super::lower::Factors;
use super::outcome::SdpError;
use super::problem::{ConstraintId, LmiProblem};

/// The factors `left`, `right` (as given, checked by the caller).
fn factors(left: &[f64], right: &[f64]) -> Option<Factors> {
    Some(Factors {
        left: left.to_vec(),
        right: right.to_vec(),
    })
}

/// Diagonal variable substitutions and constraint congruences for one problem (see the
/// [module docs](self)).
#[derive(Clone, Debug)]
pub struct Scaling {
    problem: u64,
    var_kinds: Vec<VarKind>,
    constraint_shapes: Vec<(ConstraintKind, usize, usize)>,
    vars: Vec<Option<Factors>>,
    constraints: Vec<Option<Factors>>,
}

fn check_factors(what: &str, d: &[f64], len: usize) -> Result<(), SdpError> {
    if d.len() != len {
        return Err(SdpError::InvalidScaling {
            detail: format!("{what}: needs {len} factors, got {}", d.len()),
        });
    }
    if let Some(bad) = d.iter().find(|v| !v.is_finite() || **v == 0.0) {
        return Err(SdpError::InvalidScaling {
            detail: format!("{what}: factors must be finite and non-zero, got {bad}"),
        });
    }
    Ok(())
}

impl Scaling {
    /// No scaling yet, for the variables and constraints `problem` has now.
    #[must_use]
    pub fn new(problem: &LmiProblem) -> Self {
        Self {
            problem: problem.tag,
            var_kinds: problem.vars.iter().map(|v| v.kind).collect(),
            constraint_shapes: problem
                .constraints
                .iter()
                .map(|c| {
                    let (r, k) = c.shape();
                    (c.kind, r, k)
                })
                .collect(),
            vars: vec![None; problem.vars.len()],
            constraints: vec![None; problem.constraints.len()],
        }
    }

    fn var_slot(&mut self, var: Var) -> Result<&mut Option<Factors>, SdpError> {
        let known = self
            .var_kinds
            .get(var.index)
            .is_some_and(|k| *k == var.kind);
        if var.problem != self.problem || !known {
            return Err(SdpError::ForeignVariable {
                context: "Scaling".into(),
            });
        }
        self.vars
            .get_mut(var.index)
            .ok_or_else(|| SdpError::ForeignVariable {
                context: "Scaling".into(),
            })
    }

    /// Substitutes `X = D X̃ D`, `D = diag(d)`, for a symmetric `n×n` variable (`d` has `n`
    /// entries). For a Lyapunov matrix under `x = T x̃`, `d = t⁻¹`.
    ///
    /// # Errors
    /// [`SdpError::InvalidScaling`] (wrong kind or length, zero or non-finite factors),
    /// [`SdpError::ForeignVariable`].
    pub fn symmetric(&mut self, var: Var, d: &DVector<f64>) -> Result<&mut Self, SdpError> {
        let VarKind::Symmetric { n } = var.kind else {
            return Err(SdpError::InvalidScaling {
                detail: "Scaling::symmetric needs a symmetric variable".into(),
            });
        };
        check_factors("symmetric variable", d.as_slice(), n)?;
        *self.var_slot(var)? = factors(d.as_slice(), d.as_slice());
        Ok(self)
    }

    /// Substitutes `X = diag(left) X̃ diag(right)` for a full `m×n` variable.
    ///
    /// # Errors
    /// As [`symmetric`](Self::symmetric).
    pub fn full(
        &mut self,
        var: Var,
        left: &DVector<f64>,
        right: &DVector<f64>,
    ) -> Result<&mut Self, SdpError> {
        let VarKind::Full { rows, cols } = var.kind else {
            return Err(SdpError::InvalidScaling {
                detail: "Scaling::full needs a full matrix variable".into(),
            });
        };
        check_factors("full variable (left)", left.as_slice(), rows)?;
        check_factors("full variable (right)", right.as_slice(), cols)?;
        *self.var_slot(var)? = factors(left.as_slice(), right.as_slice());
        Ok(self)
    }

    /// Substitutes `x = s·x̃` for a scalar variable.
    ///
    /// # Errors
    /// As [`symmetric`](Self::symmetric).
    pub fn scalar(&mut self, var: Var, s: f64) -> Result<&mut Self, SdpError> {
        if var.kind != VarKind::Scalar {
            return Err(SdpError::InvalidScaling {
                detail: "Scaling::scalar needs a scalar variable".into(),
            });
        }
        check_factors("scalar variable", &[s], 1)?;
        *self.var_slot(var)? = factors(&[s], &[1.0]);
        Ok(self)
    }

    fn constraint_slot(
        &mut self,
        id: ConstraintId,
    ) -> Result<(&mut Option<Factors>, ConstraintKind, usize, usize), SdpError> {
        let shape = self.constraint_shapes.get(id.index).copied();
        let slot = self.constraints.get_mut(id.index);
        match (id.problem == self.problem, shape, slot) {
            (true, Some((kind, r, c)), Some(slot)) => Ok((slot, kind, r, c)),
            _ => Err(SdpError::ForeignVariable {
                context: "Scaling".into(),
            }),
        }
    }

    /// Applies the congruence `F ↦ D F D`, `D = diag(d)`, to an LMI (`d` has `dim F`
    /// entries; use [`stack`] to build it block by block). The LMI's margin then applies to
    /// `D F D`.
    ///
    /// # Errors
    /// [`SdpError::InvalidScaling`] (an equality constraint, wrong length, zero or non-finite
    /// factors), [`SdpError::ForeignVariable`].
    pub fn congruence(
        &mut self,
        id: ConstraintId,
        d: &DVector<f64>,
    ) -> Result<&mut Self, SdpError> {
        let (slot, kind, n, _) = self.constraint_slot(id)?;
        if kind == ConstraintKind::Equality {
            return Err(SdpError::InvalidScaling {
                detail: "use Scaling::equality for an equality constraint".into(),
            });
        }
        check_factors("LMI congruence", d.as_slice(), n)?;
        *slot = factors(d.as_slice(), d.as_slice());
        Ok(self)
    }

    /// Scales an equality constraint: `F = 0 ↦ diag(left) F diag(right) = 0`.
    ///
    /// # Errors
    /// [`SdpError::InvalidScaling`] (an LMI, wrong lengths, zero or non-finite factors),
    /// [`SdpError::ForeignVariable`].
    pub fn equality(
        &mut self,
        id: ConstraintId,
        left: &DVector<f64>,
        right: &DVector<f64>,
    ) -> Result<&mut Self, SdpError> {
        let (slot, kind, r, c) = self.constraint_slot(id)?;
        if kind != ConstraintKind::Equality {
            return Err(SdpError::InvalidScaling {
                detail: "use Scaling::congruence for an LMI".into(),
            });
        }
        check_factors("equality (left)", left.as_slice(), r)?;
        check_factors("equality (right)", right.as_slice(), c)?;
        *slot = factors(left.as_slice(), right.as_slice());
        Ok(self)
    }

    /// Checks that the scaling was made for `problem`.
    pub(crate) fn check_for(&self, problem: &LmiProblem) -> Result<(), SdpError> {
        if self.problem != problem.tag {
            return Err(SdpError::ForeignVariable {
                context: "Scaling".into(),
            });
        }
        Ok(())
    }

    /// The substitution `(D_l, D_r)` of each variable, `None` where there is none.
    pub(crate) fn var_factors(&self) -> &[Option<Factors>] {
        &self.vars
    }

    /// `(C_l, C_r)` of constraint `index`, if it is scaled.
    pub(crate) fn constraint_scale(&self, index: usize) -> Option<(&[f64], &[f64])> {
        self.constraints
            .get(index)?
            .as_ref()
            .map(|f| (f.left.as_slice(), f.right.as_slice()))
    }
}

/// Concatenates diagonal factors block by block, e.g. `stack(&[&t, &ones(m), &ones(p)])` for
/// a congruence `diag(T, I_m, I_p)`.
#[must_use]
pub fn stack(parts: &[&DVector<f64>]) -> DVector<f64> {
    DVector::from_iterator(
        parts.iter().map(|p| p.len()).sum(),
        parts.iter().flat_map(|p| p.iter().copied()),
    )
}

/// A diagonal state scaling `t` (powers of two, so that scaling is exact in floating point)
/// that balances `A`: the off-diagonal parts of each row and column of `T⁻¹AT`,
/// `T = diag(t)`, have comparable 2-norms (Osborne's iteration, as LAPACK's `dgebal` without
/// permutations).
///
/// A heuristic starting point, not a guarantee: the scaling of an LMI should also suit its
/// other matrices (`B`, `C`, the margins), and the result must be verified (it is, by
/// [`LmiProblem::solve_scaled`]).
///
/// # Errors
/// [`SdpError::Shape`] if `a` is not square, [`SdpError::NonFinite`].
pub fn balancing_scale(a: &DMatrix<f64>) -> Result<DVector<f64>, SdpError> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(SdpError::Shape {
            context: "balancing_scale".into(),
            detail: format!("A must be square, got {}×{}", n, a.ncols()),
        });
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(SdpError::NonFinite {
            context: "balancing_scale".into(),
        });
    }
    let mut t = DVector::from_element(n, 1.0);
    for _sweep in 0..200 {
        let mut changed = false;
        for i in 0..n {
            // Ã = T⁻¹AT: Ã_ji = A_ji t_i / t_j (column i), Ã_ij = A_ij t_j / t_i (row i).
            let (mut c, mut r) = (0.0_f64, 0.0_f64);
            for j in (0..n).filter(|&j| j != i) {
                c = c.hypot(a[(j, i)] * t[i] / t[j]);
                r = r.hypot(a[(i, j)] * t[j] / t[i]);
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            // Multiplying t_i by f scales column i by f and row i by 1/f.
            let f = 2.0_f64.powf((0.5 * (r / c).log2()).round());
            if f != 1.0 && c * f + r / f < 0.95 * (c + r) {
                t[i] *= f;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    Ok(t)
}

/// The square root of [`balancing_scale`] of `A`, rounded to powers of two: a scaling that
/// reduces the spread of `A`'s entries to about its square root.
///
/// For LMIs that also carry a *constant* weight on the scaled states — the observer LMIs'
/// `I_n̄` in the (1,1) block becomes `diag(t²)` under the congruence `diag(t)` — full
/// balancing moves the whole spread of `A` into that weight. On the turbine's (4-13)
/// (`t` from 1 to 3·10⁴, so a weight from 1 to 10⁹) clarabel then reports `Solved` at a
/// `γ` 2.6 times the optimum (its residuals are relative to the data's norm, so the
/// certificate is worthless there). Half balancing leaves both spreads near the square
/// root of the original one.
///
/// # Errors
/// As [`balancing_scale`].
pub fn half_balancing_scale(a: &DMatrix<f64>) -> Result<DVector<f64>, SdpError> {
    Ok(balancing_scale(a)?.map(|t| 2.0_f64.powf((0.5 * t.log2()).round())))
}

/// [`balancing_scale`] of `A`, times the common power of two that makes the scaled input and
/// output matrices `T⁻¹B` and `CT` of comparable size (Frobenius norms). Balancing `A` alone
/// fixes `t` only up to a common factor; that factor still matters to an LMI because it
/// sets the size of `P̃` relative to the margins (`P̃` scales like `C̃ᵀC̃`).
///
/// # Errors
/// [`SdpError::Shape`] if `a` is not square or `b`, `c` do not fit it,
/// [`SdpError::NonFinite`].
pub fn balancing_scale_io(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> Result<DVector<f64>, SdpError> {
    let mut t = balancing_scale(a)?;
    let n = a.nrows();
    if b.nrows() != n || c.ncols() != n {
        return Err(SdpError::Shape {
            context: "balancing_scale_io".into(),
            detail: format!(
                "A is {n}×{n}, B is {}×{} (needs {n} rows), C is {}×{} (needs {n} columns)",
                b.nrows(),
                b.ncols(),
                c.nrows(),
                c.ncols()
            ),
        });
    }
    if b.iter().chain(c.iter()).any(|v| !v.is_finite()) {
        return Err(SdpError::NonFinite {
            context: "balancing_scale_io".into(),
        });
    }
    let b_norm = DMatrix::from_fn(n, b.ncols(), |i, j| b[(i, j)] / t[i]).norm();
    let c_norm = DMatrix::from_fn(c.nrows(), n, |i, j| c[(i, j)] * t[j]).norm();
    if b_norm > 0.0 && c_norm > 0.0 {
        // T → αT: ‖T⁻¹B‖ → ‖T⁻¹B‖/α, ‖CT‖ → α‖CT‖; equal when α² = ‖T⁻¹B‖/‖CT‖.
        let alpha = 2.0_f64.powf((0.5 * (b_norm / c_norm).log2()).round());
        t *= alpha;
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::dmatrix;

    #[test]
    fn balancing_undoes_a_diagonal_similarity() {
        let a0 = dmatrix![-1.0, 2.0, 0.5; 0.3, -2.0, 1.0; 0.2, 0.4, -3.0];
        let t0 = DVector::from_vec(vec![1e-4, 1.0, 1e4]);
        // A = T0 A0 T0⁻¹ is badly scaled; balancing should find t ≈ t0 (up to a common
        // factor and powers of two).
        let a = DMatrix::from_fn(3, 3, |i, j| t0[i] * a0[(i, j)] / t0[j]);
        let t = balancing_scale(&a).unwrap();
        let balanced = DMatrix::from_fn(3, 3, |i, j| a[(i, j)] * t[j] / t[i]);
        let (max, min) = balanced
            .iter()
            .filter(|v| **v != 0.0)
            .fold((0.0_f64, f64::INFINITY), |(mx, mn), v| {
                (mx.max(v.abs()), mn.min(v.abs()))
            });
        assert!(max / min < 100.0, "balanced {balanced}");
    }

    #[test]
    fn stack_concatenates() {
        let a = DVector::from_vec(vec![1.0, 2.0]);
        let b = DVector::from_vec(vec![3.0]);
        assert_eq!(stack(&[&a, &b]).as_slice(), &[1.0, 2.0, 3.0]);
    }
}
