//! The LMI problem builder: decision variables, constraints, objective.

use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::DMatrix;

use super::expr::{BlockMatrix, ConstraintKind, Expr, Term, Var, VarKind, VarValues};
use super::lower::{Layout, lower_expr};
use super::outcome::SdpError;

/// Source of unique problem tags (so that a handle of one problem is refused by another).
static NEXT_PROBLEM: AtomicU64 = AtomicU64::new(1);

/// Relative tolerance of the symmetry check of diagonal blocks.
const SYMMETRY_TOL: f64 = 1e-12;

/// Identifies a constraint of one problem (returned when it is added; used by
/// [`Scaling`](super::Scaling)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConstraintId {
    pub(crate) problem: u64,
    pub(crate) index: usize,
}

/// A declared decision variable.
#[derive(Clone, Debug)]
pub(crate) struct VarInfo {
    pub(crate) name: String,
    pub(crate) kind: VarKind,
}

/// The matrix of a constraint.
#[derive(Clone, Debug)]
pub(crate) enum Body {
    /// A symmetric block matrix (LMIs).
    Lmi(BlockMatrix),
    /// `lhs − rhs` (equalities).
    Equality(Expr),
}

/// A declared constraint.
#[derive(Clone, Debug)]
pub(crate) struct Constraint {
    pub(crate) name: String,
    pub(crate) kind: ConstraintKind,
    pub(crate) margin: f64,
    pub(crate) body: Body,
    /// Sent to clarabel (`false`: only verified, see [`LmiProblem::verify_only`]).
    pub(crate) solved: bool,
}

impl Constraint {
    /// `(rows, cols)` of the constraint matrix.
    pub(crate) fn shape(&self) -> (usize, usize) {
        match &self.body {
            Body::Lmi(m) => (m.dim(), m.dim()),
            Body::Equality(e) => e.shape(),
        }
    }
}

/// A semidefinite program written as LMIs.
///
/// Declare variables, add constraints written with [`Expr`] and [`BlockMatrix`], optionally
/// set an objective, then [`solve`](Self::solve) (or [`solve_scaled`](Self::solve_scaled)).
///
/// * Variables: [`symmetric`](Self::symmetric) `n×n`, [`matrix`](Self::matrix) `m×n`,
///   [`scalar`](Self::scalar).
/// * Constraints: [`negative_definite`](Self::negative_definite) `F(x) ⪯ −margin·I`,
///   [`positive_definite`](Self::positive_definite) `F(x) ⪰ margin·I`,
///   [`equal`](Self::equal) `F(x) = G(x)`. Strict inequalities of the theory (`≺ 0`) are
///   imposed with an explicit margin > 0; margin 0 gives the non-strict inequality.
/// * Objective: feasibility (default) or [`minimize`](Self::minimize) a linear function.
///
/// Every solve is followed by an independent check in f64 ([`verify`](Self::verify)); a solve
/// whose check fails is an error whatever clarabel's status.
///
/// ```
/// use fdid_design::sdp::{LmiProblem, SolveSettings, he};
/// use nalgebra::dmatrix;
///
/// // Lyapunov: find P ≻ 0 with AᵀP + PA ≺ 0.
/// let a = dmatrix![-1.0, 1.0; 0.0, -2.0];
/// let mut lmi = LmiProblem::new();
/// let p = lmi.symmetric("P", 2);
/// lmi.negative_definite("AᵀP + PA ≺ 0", he(p * &a), 1e-3).unwrap();
/// lmi.positive_definite("P ≻ 0", p, 1e-3).unwrap();
/// let solution = lmi.solve(&SolveSettings::default()).unwrap();
/// assert!(solution.verification.passed());
/// let p_value = solution.value(p).unwrap();
/// assert!(p_value[(0, 0)] > 0.0);
/// ```
#[derive(Clone, Debug)]
pub struct LmiProblem {
    pub(crate) tag: u64,
    pub(crate) vars: Vec<VarInfo>,
    pub(crate) constraints: Vec<Constraint>,
    pub(crate) objective: Option<Expr>,
}

impl Default for LmiProblem {
    fn default() -> Self {
        Self::new()
    }
}

impl LmiProblem {
    /// Where each variable's unknowns sit in clarabel's `x`.
    pub(crate) fn layout(&self) -> Layout {
        Layout::new(self.vars.iter().map(|v| v.kind))
    }

    /// An empty feasibility problem.
    #[must_use]
    pub fn new() -> Self {
        Self {
            tag: NEXT_PROBLEM.fetch_add(1, Ordering::Relaxed),
            vars: Vec::new(),
            constraints: Vec::new(),
            objective: None,
        }
    }

    fn add_var(&mut self, name: &str, kind: VarKind) -> Var {
        let index = self.vars.len();
        self.vars.push(VarInfo {
            name: name.to_owned(),
            kind,
        });
        Var {
            problem: self.tag,
            index,
            kind,
        }
    }

    /// A symmetric `n×n` decision variable (`n(n+1)/2` unknowns), e.g. a Lyapunov matrix `P`.
    pub fn symmetric(&mut self, name: &str, n: usize) -> Var {
        self.add_var(name, VarKind::Symmetric { n })
    }

    /// A full `rows×cols` decision variable (`rows·cols` unknowns), e.g. `Y = P·L` of an
    /// observer LMI.
    pub fn matrix(&mut self, name: &str, rows: usize, cols: usize) -> Var {
        self.add_var(name, VarKind::Full { rows, cols })
    }

    /// A scalar decision variable, e.g. `γ²` of a bounded-real LMI.
    pub fn scalar(&mut self, name: &str) -> Var {
        self.add_var(name, VarKind::Scalar)
    }

    /// Names of the variables, in declaration order.
    #[must_use]
    pub fn variable_names(&self) -> Vec<&str> {
        self.vars.iter().map(|v| v.name.as_str()).collect()
    }

    /// Total number of scalar unknowns.
    #[must_use]
    pub fn unknowns(&self) -> usize {
        self.vars.iter().map(|v| v.kind.unknowns()).sum()
    }

    /// `F(x) ⪯ −margin·I`: the LMI `F ≺ 0` with an explicit margin (`margin ≥ 0`; 0 gives
    /// `F ⪯ 0`). `f` is a square [`Expr`] or a [`BlockMatrix`] whose upper blocks are given.
    ///
    /// Sent to clarabel as the PSD cone `−F(x) − margin·I ⪰ 0` of side `dim F`.
    ///
    /// # Errors
    /// [`SdpError::Shape`] for recorded dimension mismatches, [`SdpError::NotSymmetric`] if a
    /// diagonal block is not symmetric, [`SdpError::InvalidMargin`],
    /// [`SdpError::ForeignVariable`], [`SdpError::NonFinite`].
    pub fn negative_definite(
        &mut self,
        name: &str,
        f: impl Into<BlockMatrix>,
        margin: f64,
    ) -> Result<ConstraintId, SdpError> {
        self.add_lmi(name, f.into(), margin, ConstraintKind::NegativeDefinite)
    }

    /// `F(x) ⪰ margin·I`: the LMI `F ≻ 0` with an explicit margin (`margin ≥ 0`), e.g.
    /// `P ≻ 0`. Sent to clarabel as the PSD cone `F(x) − margin·I ⪰ 0`.
    ///
    /// # Errors
    /// As [`negative_definite`](Self::negative_definite).
    pub fn positive_definite(
        &mut self,
        name: &str,
        f: impl Into<BlockMatrix>,
        margin: f64,
    ) -> Result<ConstraintId, SdpError> {
        self.add_lmi(name, f.into(), margin, ConstraintKind::PositiveDefinite)
    }

    /// `F(x) = G(x)` entry by entry (both `r×c`), e.g. the decoupling condition `T·E = 0`
    /// of an unknown-input observer. Sent to clarabel as a zero cone on the entries of
    /// `F − G` (only the upper triangle when `F − G` is symmetric in all its data; entries
    /// that are identically `0 = 0` are dropped).
    ///
    /// # Errors
    /// [`SdpError::Shape`], [`SdpError::ForeignVariable`], [`SdpError::NonFinite`].
    pub fn equal(
        &mut self,
        name: &str,
        f: impl Into<Expr>,
        g: impl Into<Expr>,
    ) -> Result<ConstraintId, SdpError> {
        let (f, g) = (f.into(), g.into());
        if f.shape() != g.shape() {
            return Err(SdpError::Shape {
                context: format!("constraint '{name}'"),
                detail: format!(
                    "F = G with F {}×{}, G {}×{}",
                    f.shape().0,
                    f.shape().1,
                    g.shape().0,
                    g.shape().1
                ),
            });
        }
        let body = f - g;
        self.check_expr(name, &body)?;
        Ok(self.push(name, ConstraintKind::Equality, 0.0, Body::Equality(body)))
    }

    /// Minimise the linear function `c(x)` (a 1×1 expression, e.g. a scalar variable `γ²`, or
    /// [`Expr::trace`] of a matrix). Replaces any previous objective. Without an objective the
    /// problem is a feasibility problem (`q = 0`).
    ///
    /// # Errors
    /// [`SdpError::Shape`] if `c` is not 1×1 or has recorded issues,
    /// [`SdpError::ForeignVariable`], [`SdpError::NonFinite`].
    pub fn minimize(&mut self, c: impl Into<Expr>) -> Result<(), SdpError> {
        let c = c.into();
        if c.shape() != (1, 1) {
            return Err(SdpError::Shape {
                context: "objective".into(),
                detail: format!("must be 1×1, got {}×{}", c.shape().0, c.shape().1),
            });
        }
        self.check_expr("objective", &c)?;
        self.objective = Some(c);
        Ok(())
    }

    /// Marks constraint `id` as implied by the others (e.g. an exact duplicate of another
    /// constraint, as for T-S rules whose LMI data coincide): it is not sent to clarabel, but
    /// the verification after the solve still checks it like every other constraint, so a
    /// wrong claim is caught ([`SdpError::VerificationFailed`]), never silently accepted.
    ///
    /// # Errors
    /// [`SdpError::ForeignVariable`] if `id` belongs to another problem.
    pub fn verify_only(&mut self, id: ConstraintId) -> Result<(), SdpError> {
        match self.constraints.get_mut(id.index) {
            Some(c) if id.problem == self.tag => {
                c.solved = false;
                Ok(())
            }
            _ => Err(SdpError::ForeignVariable {
                context: "LmiProblem::verify_only".into(),
            }),
        }
    }

    /// Variable values of the right shapes, all zero (a starting point for building values by
    /// hand, see [`VarValues::set`]).
    #[must_use]
    pub fn zero_values(&self) -> VarValues {
        VarValues {
            problem: self.tag,
            values: self
                .vars
                .iter()
                .map(|v| {
                    let (r, c) = v.kind.shape();
                    DMatrix::zeros(r, c)
                })
                .collect(),
        }
    }

    fn push(&mut self, name: &str, kind: ConstraintKind, margin: f64, body: Body) -> ConstraintId {
        let index = self.constraints.len();
        self.constraints.push(Constraint {
            name: name.to_owned(),
            kind,
            margin,
            body,
            solved: true,
        });
        ConstraintId {
            problem: self.tag,
            index,
        }
    }

    fn add_lmi(
        &mut self,
        name: &str,
        m: BlockMatrix,
        margin: f64,
        kind: ConstraintKind,
    ) -> Result<ConstraintId, SdpError> {
        if !margin.is_finite() || margin < 0.0 {
            return Err(SdpError::InvalidMargin {
                constraint: name.to_owned(),
                margin,
            });
        }
        if let Some(issue) = m.issues().first() {
            return Err(SdpError::Shape {
                context: format!("constraint '{name}'"),
                detail: issue.clone(),
            });
        }
        for (_, _, f) in m.upper_blocks() {
            self.check_expr(name, f)?;
        }
        // Diagonal blocks must be symmetric in every coefficient.
        let layout = self.layout();
        for (i, j, f) in m.upper_blocks() {
            if i != j {
                continue;
            }
            let affine = lower_expr(f, &layout, None, None, None);
            let asymmetry = affine.asymmetry();
            let scale = affine.magnitude().max(f64::MIN_POSITIVE);
            if asymmetry > SYMMETRY_TOL * scale {
                return Err(SdpError::NotSymmetric {
                    constraint: name.to_owned(),
                    block: *i,
                    asymmetry,
                });
            }
        }
        Ok(self.push(name, kind, margin, Body::Lmi(m)))
    }

    /// Checks an expression's recorded issues, the origin of its variables and the finiteness
    /// of its data.
    fn check_expr(&self, name: &str, f: &Expr) -> Result<(), SdpError> {
        if let Some(issue) = f.issues().first() {
            return Err(SdpError::Shape {
                context: format!("constraint '{name}'"),
                detail: issue.clone(),
            });
        }
        let finite = |m: &DMatrix<f64>| m.iter().all(|v| v.is_finite());
        if !f.constant_part().is_none_or(finite) {
            return Err(SdpError::NonFinite {
                context: format!("constraint '{name}'"),
            });
        }
        for term in f.terms() {
            let var = term.var();
            let known = self.vars.get(var.index).is_some_and(|v| v.kind == var.kind);
            if var.problem != self.tag || !known {
                return Err(SdpError::ForeignVariable {
                    context: format!("constraint '{name}'"),
                });
            }
            let data_finite = match term {
                Term::Product { left, right, .. } => finite(left) && finite(right),
                Term::Scaled { matrix, .. } => finite(matrix),
            };
            if !data_finite {
                return Err(SdpError::NonFinite {
                    context: format!("constraint '{name}'"),
                });
            }
        }
        Ok(())
    }
}
