//! Existence analysis of the unknown-input observer: the rank conditions of theorem 3.1.1 and
//! assumptions 4.1.1–4.1.3, each reported with its verdict and the ranks found, and the system
//! pencil of condition (iii).
//!
//! | condition | statement | checked here |
//! |---|---|---|
//! | section 3.1.1 | `B_d1` (each `B_di1`) is of full column rank | rank |
//! | theorem 3.1.1 (i) | `rank(C·B_d1) = rank(B_d1)` | rank |
//! | theorem 3.1.1 (ii) | `[A B_f B_d1; C D_f 0]` is of full column rank | rank |
//! | theorem 3.1.1 (iii) | `rank[sI − A, B_d1; C, 0] = n + l_d1` for `Re(s) ≥ 0`, `s ≠ 0` | pencil; see below |
//! | assumption 4.1.1 | `rank(C̄[B̄_d11 … B̄_dr1]) = rank([B̄_d11 … B̄_dr1])` | rank |
//! | assumption 4.1.2 | for every rule, `[A_i B_fi B_di1; C D_f 0]` of full column rank | rank |
//! | assumption 4.1.3 | for every rule, `rank[sI − A_i, B_di1; C, 0] = n + l_d1` | pencil |
//!
//! For a T-S model the conditions use the reference output matrix (the rule named by
//! `output_rule`), since that is the `C̄` the observer of (4-19) uses.
//!
//! # Condition (iii): what this crate does and what remains
//!
//! Condition (iii) asks for the invariant zeros of `(A, B_d1, C)` (the finite `s` where the
//! `(n+p)×(n+l_d1)` pencil `P(s) = [sI − A, B_d1; C, 0]` loses column rank) and needs
//! eigenvalues, which this pure crate does not compute. [`system_pencil`] reduces `P(s)` to a
//! *square, regular* pencil `s·M − N` with exactly those zeros as its finite generalised
//! eigenvalues:
//!
//! 1. When `C·B_d1` has full column rank (conditions (i) and section 3.1.1 hold), `P(s)v = 0`
//!    for `v = [x; d] ≠ 0` exactly when `x ≠ 0`, `Cx = 0` and `(sI − A_1)x = 0` with
//!    `A_1 = (I − B_d1(C·B_d1)⁺C)A` (then `d = (C·B_d1)⁺CAx`): the invariant zeros are the
//!    unobservable eigenvalues of `(C, A_1)`, with multiplicity.
//! 2. The unobservable subspace `𝒩` of `(C, A_1)` (the largest `A_1`-invariant subspace in
//!    `ker C`) is computed with orthogonal bases only: `S_0 = ker C`,
//!    `S_{j+1} = ker[C; Z_j⊥ᵀA_1]` (`Z_j⊥` an orthonormal basis of `S_j`'s complement) until
//!    the dimension stops falling. Kernels come from SVDs with the relative tolerance of
//!    [`crate::linalg`], the `C` and `A_1` blocks each scaled to unit Frobenius norm (no
//!    state balancing: for a model whose `A` spans many decades, scale the states first, as
//!    DESIGN.md §5 asks for the LMIs anyway).
//! 3. With `Z` an orthonormal basis of `𝒩` (`n×k`), `A_z = ZᵀA_1Z` (`k×k`), and the returned
//!    pencil is `M = I_k`, `N = A_z`: its `k` (finite) generalised eigenvalues are the zeros.
//!    `k = 0` means no finite zeros, and the condition passes here.
//!
//! **What remains for the LAPACK-linked design crate**: compute the generalised eigenvalues of
//! `(N, M)` (`N v = s M v`; with `M = I` an ordinary eigenvalue problem), discard `s = 0`
//! within a tolerance (the `s = 0` case is condition (ii)), and fail condition (iii) if any
//! other has `Re(s) ≥ 0` (treat `Re(s) > −ε·‖N‖` as on the axis). The rectangular pencil is
//! returned as well ([`ZeroPencil::rectangular_m`], [`ZeroPencil::rectangular_n`]) for a
//! cross-check with a staircase/QZ zero solver. When `C·B_d1` is rank deficient the reduction
//! does not apply; the observer does not exist then anyway (condition (i)).
//!
//! Assumption 4.1.3 is printed without the `Re(s) ≥ 0, s ≠ 0` qualifier; "according to
//! Chapter 3" it is read here as condition (iii) per rule. A model with no finite zeros passes
//! under either reading.

use std::fmt;

use nalgebra::DMatrix;

use crate::linalg::{self, LinalgError};
use crate::model::Model;

/// Outcome of one condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The condition holds.
    Pass,
    /// The condition fails.
    Fail,
    /// Needs eigenvalues: the design crate decides it from the attached [`ZeroPencil`].
    Deferred,
    /// Not evaluated because a prerequisite failed (the reason says which).
    NotEvaluated,
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Pass => "pass",
            Self::Fail => "FAIL",
            Self::Deferred => "deferred",
            Self::NotEvaluated => "not evaluated",
        })
    }
}

/// Which condition of the thesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ConditionId {
    /// Section 3.1.1: `B_d1` is of full column rank.
    DecoupledFullColumnRank,
    /// Theorem 3.1.1 (i): `rank(C·B_d1) = rank(B_d1)`.
    Theorem311I,
    /// Theorem 3.1.1 (ii): `[A B_f B_d1; C D_f 0]` of full column rank.
    Theorem311II,
    /// Theorem 3.1.1 (iii): no invariant zeros of `(A, B_d1, C)` with `Re(s) ≥ 0`, `s ≠ 0`.
    Theorem311III,
    /// Assumption 4.1.1: `rank(C̄[B̄_d11 … B̄_dr1]) = rank([B̄_d11 … B̄_dr1])`.
    Assumption411,
    /// Assumption 4.1.2: per rule, `[A_i B_fi B_di1; C D_f 0]` of full column rank.
    Assumption412,
    /// Assumption 4.1.3: per rule, condition (iii) for `(A_i, B_di1, C)`.
    Assumption413,
}

impl ConditionId {
    /// Where the condition is in the thesis, e.g. "theorem 3.1.1 (ii)".
    pub fn label(self) -> &'static str {
        match self {
            Self::DecoupledFullColumnRank => "section 3.1.1",
            Self::Theorem311I => "theorem 3.1.1 (i)",
            Self::Theorem311II => "theorem 3.1.1 (ii)",
            Self::Theorem311III => "theorem 3.1.1 (iii)",
            Self::Assumption411 => "assumption 4.1.1",
            Self::Assumption412 => "assumption 4.1.2",
            Self::Assumption413 => "assumption 4.1.3",
        }
    }

    /// The condition as the thesis states it.
    pub fn statement(self) -> &'static str {
        match self {
            Self::DecoupledFullColumnRank => "B_d1 is of full column rank",
            Self::Theorem311I => "rank(C B_d1) = rank(B_d1)",
            Self::Theorem311II => "[A B_f B_d1; C D_f 0] is of full column rank",
            Self::Theorem311III => {
                "rank [sI - A, B_d1; C, 0] = n + l_d1 for all Re(s) >= 0, s != 0"
            }
            Self::Assumption411 => "rank(C̄ [B̄_d11 ... B̄_dr1]) = rank([B̄_d11 ... B̄_dr1])",
            Self::Assumption412 => "[A_i B_fi B_di1; C D_f 0] is of full column rank",
            Self::Assumption413 => "rank [sI - A_i, B_di1; C, 0] = n + l_d1 (Re(s) >= 0, s != 0)",
        }
    }
}

/// One checked condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    /// Which condition.
    pub id: ConditionId,
    /// The rule it was checked on (0-based), for per-rule conditions of a T-S model.
    pub rule: Option<usize>,
    /// The outcome.
    pub verdict: Verdict,
    /// The rank (or count) found, when the condition is a rank test.
    pub found: Option<usize>,
    /// The rank required.
    pub required: Option<usize>,
    /// Why, in words (ranks, sizes, what the design crate must still do).
    pub reason: String,
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}] {}", self.verdict, self.id.label())?;
        if let Some(rule) = self.rule {
            write!(f, " (rule {})", rule + 1)?;
        }
        write!(f, ": {}: {}", self.id.statement(), self.reason)
    }
}

/// The square pencil `s·M − N` whose finite generalised eigenvalues are the invariant zeros of
/// `(A, B_d1, C)`, for condition (iii) (see the module documentation for the reduction).
#[derive(Debug, Clone, PartialEq)]
pub struct ZeroPencil {
    /// The rule (0-based) whose `(A_i, B_di1, C)` this is.
    pub rule: usize,
    /// `M` (`k×k`, the identity).
    pub m: DMatrix<f64>,
    /// `N = ZᵀA_1Z` (`k×k`).
    pub n: DMatrix<f64>,
    /// `Z` (`n×k`): orthonormal basis of the unobservable subspace of `(C, A_1)`.
    pub basis: DMatrix<f64>,
    /// `A_1 = (I − B_d1(C·B_d1)⁺C)A` (`n×n`).
    pub a1: DMatrix<f64>,
    /// `‖A_1Z − ZN‖_F / ‖A_1‖_F`: how invariant the computed subspace is (≈ rounding).
    pub invariance_residual: f64,
    /// `M` of the unreduced `P(s) = s·M − N = [sI − A, B_d1; C, 0]`: `[I_n 0; 0 0]`,
    /// `(n+p)×(n+l_d1)`.
    pub rectangular_m: DMatrix<f64>,
    /// `N` of the unreduced pencil: `[A, −B_d1; −C, 0]`, `(n+p)×(n+l_d1)`.
    pub rectangular_n: DMatrix<f64>,
}

impl ZeroPencil {
    /// Number of finite invariant zeros `k` (the size of the square pencil).
    pub fn zero_count(&self) -> usize {
        self.n.nrows()
    }
}

/// Why [`system_pencil`] cannot reduce the pencil.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PencilError {
    /// `B_d1` is not of full column rank: `P(s)` has rank below `n + l_d1` for every `s`.
    #[error("B_d1 ({rows}×{cols}) has rank {rank}: the pencil is rank deficient for every s")]
    DecoupledRankDeficient {
        /// Rows of `B_d1`.
        rows: usize,
        /// Columns of `B_d1`.
        cols: usize,
        /// Its rank.
        rank: usize,
    },
    /// `C·B_d1` is not of full column rank (theorem 3.1.1 (i) fails); the reduction needs it.
    #[error(
        "C·B_d1 ({rows}×{cols}) has rank {rank} < {cols}: the reduction to a square pencil needs \
         theorem 3.1.1 (i)"
    )]
    ConditionIFails {
        /// Rows of `C·B_d1`.
        rows: usize,
        /// Columns.
        cols: usize,
        /// Its rank.
        rank: usize,
    },
    /// Sizes do not fit.
    #[error("`{what}` is {rows}×{cols}, expected {expected}")]
    Dimension {
        /// Which matrix.
        what: &'static str,
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
        /// What was expected.
        expected: String,
    },
    /// Numerical failure.
    #[error(transparent)]
    Linalg(#[from] LinalgError),
}

/// Builds the system pencil of theorem 3.1.1 (iii), `P(s) = [sI − A, B_d1; C, 0]`, and its
/// reduction to a square regular pencil whose finite generalised eigenvalues are the invariant
/// zeros of `(A, B_d1, C)` (module documentation, steps 1–3). `rule` is stored for reports.
///
/// # Errors
/// [`PencilError::DecoupledRankDeficient`] or [`PencilError::ConditionIFails`] when the
/// reduction does not apply; [`PencilError::Dimension`] for inconsistent sizes.
pub fn system_pencil(
    a: &DMatrix<f64>,
    b_d1: &DMatrix<f64>,
    c: &DMatrix<f64>,
    rule: usize,
    tol: f64,
) -> Result<ZeroPencil, PencilError> {
    let n = a.nrows();
    let dim = |what, m: &DMatrix<f64>, expected: String| PencilError::Dimension {
        what,
        rows: m.nrows(),
        cols: m.ncols(),
        expected,
    };
    if a.ncols() != n {
        return Err(dim("A", a, format!("{n}×{n}")));
    }
    if b_d1.nrows() != n {
        return Err(dim("B_d1", b_d1, format!("{n} rows")));
    }
    if c.ncols() != n {
        return Err(dim("C", c, format!("{n} columns")));
    }
    let p = c.nrows();
    let l = b_d1.ncols();
    let rank_b = linalg::rank(b_d1, tol, "B_d1")?;
    if rank_b < l {
        return Err(PencilError::DecoupledRankDeficient {
            rows: n,
            cols: l,
            rank: rank_b,
        });
    }
    let cb = c * b_d1;
    let a1 = if l == 0 {
        a.clone()
    } else {
        let cb_pinv = match linalg::full_column_pinv(&cb, tol, "C·B_d1") {
            Ok(x) => x,
            Err(LinalgError::RankDeficient { rank, .. }) => {
                return Err(PencilError::ConditionIFails {
                    rows: p,
                    cols: l,
                    rank,
                });
            }
            Err(other) => return Err(other.into()),
        };
        (DMatrix::identity(n, n) - b_d1 * cb_pinv * c) * a
    };

    // Unobservable subspace of (C, A_1) by the kernel recursion.
    let scaled = |m: &DMatrix<f64>| {
        let norm = m.norm();
        if norm > 0.0 { m / norm } else { m.clone() }
    };
    let c_scaled = scaled(c);
    let a1_norm = a1.norm();
    let (mut z, mut z_perp) = linalg::kernel_and_row_space(&c_scaled, tol, "C")?;
    for _ in 0..n {
        if z.ncols() == 0 {
            break;
        }
        let mut constraint = z_perp.transpose() * &a1;
        if a1_norm > 0.0 {
            constraint /= a1_norm;
        }
        let stacked = stack_rows(&c_scaled, &constraint);
        let (z_next, z_perp_next) = linalg::kernel_and_row_space(&stacked, tol, "[C; Z⊥ᵀA_1]")?;
        if z_next.ncols() >= z.ncols() {
            break;
        }
        z = z_next;
        z_perp = z_perp_next;
    }
    let k = z.ncols();
    let (a_z, residual) = if k == 0 {
        (DMatrix::zeros(0, 0), 0.0)
    } else {
        let a_z = z.transpose() * &a1 * &z;
        let r = (&a1 * &z - &z * &a_z).norm();
        (a_z, if a1_norm > 0.0 { r / a1_norm } else { r })
    };

    let mut rect_m = DMatrix::zeros(n + p, n + l);
    rect_m.view_mut((0, 0), (n, n)).fill_with_identity();
    let mut rect_n = DMatrix::zeros(n + p, n + l);
    rect_n.view_mut((0, 0), (n, n)).copy_from(a);
    rect_n.view_mut((0, n), (n, l)).copy_from(&(-b_d1));
    rect_n.view_mut((n, 0), (p, n)).copy_from(&(-c));
    Ok(ZeroPencil {
        rule,
        m: DMatrix::identity(k, k),
        n: a_z,
        basis: z,
        a1,
        invariance_residual: residual,
        rectangular_m: rect_m,
        rectangular_n: rect_n,
    })
}

fn stack_rows(top: &DMatrix<f64>, bottom: &DMatrix<f64>) -> DMatrix<f64> {
    let cols = top.ncols().max(bottom.ncols());
    let mut out = DMatrix::zeros(top.nrows() + bottom.nrows(), cols);
    out.view_mut((0, 0), top.shape()).copy_from(top);
    out.view_mut((top.nrows(), 0), bottom.shape())
        .copy_from(bottom);
    out
}

/// Every checked condition of a model and the pencils left for the design crate.
#[derive(Debug, Clone, PartialEq)]
pub struct Existence {
    /// The conditions, in thesis order (per-rule ones rule by rule).
    pub conditions: Vec<Condition>,
    /// One pencil per rule whose condition (iii) / assumption 4.1.3 is [`Verdict::Deferred`].
    pub pencils: Vec<ZeroPencil>,
}

impl Existence {
    /// The failed conditions.
    pub fn failures(&self) -> impl Iterator<Item = &Condition> {
        self.conditions
            .iter()
            .filter(|c| c.verdict == Verdict::Fail)
    }

    /// The conditions left to the design crate.
    pub fn deferred(&self) -> impl Iterator<Item = &Condition> {
        self.conditions
            .iter()
            .filter(|c| c.verdict == Verdict::Deferred)
    }

    /// Whether any condition failed.
    pub fn any_failed(&self) -> bool {
        self.failures().next().is_some()
    }

    /// Whether every condition passed (nothing failed, deferred or skipped): the observer
    /// exists (theorem 3.1.1; assumptions 4.1.1–4.1.3 for T-S models).
    pub fn all_passed(&self) -> bool {
        self.conditions.iter().all(|c| c.verdict == Verdict::Pass)
    }

    /// The condition `id` (on `rule`, for per-rule conditions).
    pub fn condition(&self, id: ConditionId, rule: Option<usize>) -> Option<&Condition> {
        self.conditions
            .iter()
            .find(|c| c.id == id && c.rule == rule)
    }
}

impl fmt::Display for Existence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, condition) in self.conditions.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{condition}")?;
        }
        Ok(())
    }
}

fn rank_condition(
    id: ConditionId,
    rule: Option<usize>,
    found: usize,
    required: usize,
    detail: String,
) -> Condition {
    let verdict = if found == required {
        Verdict::Pass
    } else {
        Verdict::Fail
    };
    Condition {
        id,
        rule,
        verdict,
        found: Some(found),
        required: Some(required),
        reason: detail,
    }
}

/// Checks the existence conditions of `model`'s observer: theorem 3.1.1 (i)–(iii) for a
/// one-rule model, assumptions 4.1.1–4.1.3 for a T-S model, and in both cases the full column
/// rank of each `B_d1` (section 3.1.1). Ranks use relative tolerance `tol` (see
/// [`crate::linalg`]; [`crate::linalg::DEFAULT_RANK_TOLERANCE`] normally).
///
/// # Errors
/// [`AnalysisError::Model`] when the model's sizes are inconsistent ([`Model::validate`]; never
/// for a parsed model), [`AnalysisError::Linalg`] on an SVD that does not converge.
pub fn analyse(model: &Model, tol: f64) -> Result<Existence, AnalysisError> {
    model.validate().map_err(AnalysisError::Model)?;
    Ok(analyse_valid(model, tol)?)
}

/// Why [`analyse`] could not run.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The model is inconsistent.
    #[error(transparent)]
    Model(crate::model::ModelError),
    /// A numerical failure.
    #[error(transparent)]
    Linalg(#[from] LinalgError),
}

fn analyse_valid(model: &Model, tol: f64) -> Result<Existence, LinalgError> {
    let fuzzy = model.rules.len() > 1;
    let reference = model.reference_rule_index();
    let Some(c) = model.reference_rule().map(|r| &r.c) else {
        return Ok(Existence {
            conditions: Vec::new(),
            pencils: Vec::new(),
        });
    };
    let n = model.n();
    let p = c.nrows();
    let l_f = model.l_f();
    let mut conditions = Vec::new();
    let mut pencils = Vec::new();
    let (id_ii, id_iii) = if fuzzy {
        (ConditionId::Assumption412, ConditionId::Assumption413)
    } else {
        (ConditionId::Theorem311II, ConditionId::Theorem311III)
    };

    if fuzzy {
        let stacked = {
            let cols: usize = model.rules.iter().map(|r| r.b_d1.ncols()).sum();
            let mut s = DMatrix::zeros(n, cols);
            let mut at = 0;
            for rule in &model.rules {
                s.view_mut((0, at), rule.b_d1.shape()).copy_from(&rule.b_d1);
                at += rule.b_d1.ncols();
            }
            s
        };
        // C̄[B̄_d11 …] = C[B_d11 …]: the padding rows of B̄_di1 are zero.
        let rank_stacked = linalg::rank(&stacked, tol, "[B_d11 … B_dr1]")?;
        let rank_c_stacked = linalg::rank(&(c * &stacked), tol, "C̄[B̄_d11 … B̄_dr1]")?;
        conditions.push(rank_condition(
            ConditionId::Assumption411,
            None,
            rank_c_stacked,
            rank_stacked,
            format!(
                "rank(C̄[B̄_d11 … B̄_dr1]) = {rank_c_stacked}, rank([B̄_d11 … B̄_dr1]) = \
                 {rank_stacked} ({} rules, {} columns; C̄ of rule {})",
                model.rules.len(),
                stacked.ncols(),
                reference + 1
            ),
        ));
    }

    for (i, rule) in model.rules.iter().enumerate() {
        let rule_tag = fuzzy.then_some(i);
        let l = rule.b_d1.ncols();
        let rank_b = linalg::rank(&rule.b_d1, tol, "B_d1")?;
        let b_full = rank_b == l;
        conditions.push(rank_condition(
            ConditionId::DecoupledFullColumnRank,
            rule_tag,
            rank_b,
            l,
            if l == 0 {
                "no decoupled unknown inputs (l_d1 = 0)".to_owned()
            } else {
                format!("rank(B_d1) = {rank_b}, columns l_d1 = {l} (B_d1 is {n}×{l})")
            },
        ));

        let cb = c * &rule.b_d1;
        let rank_cb = linalg::rank(&cb, tol, "C·B_d1")?;
        if !fuzzy {
            conditions.push(rank_condition(
                ConditionId::Theorem311I,
                None,
                rank_cb,
                rank_b,
                format!("rank(C B_d1) = {rank_cb}, rank(B_d1) = {rank_b} (C B_d1 is {p}×{l})"),
            ));
        }

        // (ii): [A B_f B_d1; C D_f 0].
        let cols = n + l_f + l;
        let mut big = DMatrix::zeros(n + p, cols);
        big.view_mut((0, 0), (n, n)).copy_from(&rule.a);
        big.view_mut((0, n), rule.b_f.shape()).copy_from(&rule.b_f);
        big.view_mut((0, n + l_f), rule.b_d1.shape())
            .copy_from(&rule.b_d1);
        big.view_mut((n, 0), (p, n)).copy_from(c);
        big.view_mut((n, n), model.d_f.shape())
            .copy_from(&model.d_f);
        let rank_big = linalg::rank(&big, tol, "[A B_f B_d1; C D_f 0]")?;
        let mut why = format!(
            "rank {rank_big}, required {cols} = n + l_f + l_d1 = {n} + {l_f} + {l} (the matrix \
             is {}×{cols})",
            n + p
        );
        if n + p < cols {
            why.push_str(&format!(
                "; it has fewer rows than columns: needs p ≥ l_f + l_d1, but p = {p}"
            ));
        }
        conditions.push(rank_condition(id_ii, rule_tag, rank_big, cols, why));

        // (iii): the pencil.
        let cb_full = rank_cb == l;
        let condition_iii = if !b_full {
            Condition {
                id: id_iii,
                rule: rule_tag,
                verdict: Verdict::Fail,
                found: Some(n + rank_b),
                required: Some(n + l),
                reason: format!(
                    "B_d1 has rank {rank_b} < {l} columns, so the pencil's rank is at most \
                     n + {rank_b} < n + l_d1 = {} for every s",
                    n + l
                ),
            }
        } else if !cb_full {
            Condition {
                id: id_iii,
                rule: rule_tag,
                verdict: Verdict::NotEvaluated,
                found: None,
                required: Some(n + l),
                reason: format!(
                    "C B_d1 has rank {rank_cb} < {l}: the reduction to a square pencil needs \
                     rank(C B_d1) = l_d1 (theorem 3.1.1 (i)), without which the observer does \
                     not exist anyway"
                ),
            }
        } else {
            match system_pencil(&rule.a, &rule.b_d1, c, i, tol) {
                Ok(pencil) if pencil.zero_count() == 0 => Condition {
                    id: id_iii,
                    rule: rule_tag,
                    verdict: Verdict::Pass,
                    found: Some(0),
                    required: Some(0),
                    reason: "no finite invariant zeros: the unobservable subspace of (C, A_1) \
                             is {0}"
                        .to_owned(),
                },
                Ok(pencil) => {
                    let k = pencil.zero_count();
                    pencils.push(pencil);
                    Condition {
                        id: id_iii,
                        rule: rule_tag,
                        verdict: Verdict::Deferred,
                        found: Some(k),
                        required: None,
                        reason: format!(
                            "{k} finite invariant zero(s): the design crate must compute the \
                             generalised eigenvalues of the {k}×{k} pencil (M, N) and fail if \
                             any s ≠ 0 has Re(s) ≥ 0"
                        ),
                    }
                }
                Err(PencilError::Linalg(e)) => return Err(e),
                Err(other) => Condition {
                    id: id_iii,
                    rule: rule_tag,
                    verdict: Verdict::NotEvaluated,
                    found: None,
                    required: Some(n + l),
                    reason: other.to_string(),
                },
            }
        };
        conditions.push(condition_iii);
    }
    Ok(Existence {
        conditions,
        pencils,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pencil_of_known_zero() {
        // G(s) = (s - 2)/((s + 1)(s + 3)) in controllable form: one zero at s = 2.
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -3.0, -4.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let c = DMatrix::from_row_slice(1, 2, &[-2.0, 1.0]);
        let pencil = system_pencil(&a, &b, &c, 0, linalg::DEFAULT_RANK_TOLERANCE).unwrap();
        assert_eq!(pencil.zero_count(), 1);
        assert!((pencil.n[(0, 0)] - 2.0).abs() < 1e-12);
        assert!(pencil.invariance_residual < 1e-12);
        // P(2) loses rank.
        let p2 = &pencil.rectangular_m * 2.0 - &pencil.rectangular_n;
        assert!(p2.determinant().abs() < 1e-12);
    }
}
