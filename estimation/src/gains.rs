//! Observer gains of the unknown-input observer (3-4)/(4-4) that do not need an LMI, and the
//! ones that follow from the LMI's `K_1`:
//!
//! - `H* = B̄_d1 [(C̄B̄_d1)ᵀ(C̄B̄_d1)]⁻¹(C̄B̄_d1)ᵀ` (3-12), the special solution of
//!   `(I − HC̄)B̄_d1 = 0` (3-7);
//! - for T-S models, `B̄_M` of (4-11) (independent columns of `[B̄_d11 … B̄_dr1]`) and the
//!   general solution `H = B̄_M(C̄B̄_M)⁺ + N(I − (C̄B̄_M)(C̄B̄_M)⁺)` (4-12) for a given `N`,
//!   together with `F`, `G`, `Q` of theorem 4.1 that LMI (4-13) is written in;
//! - `T = I − HC̄` (3-9)/(4-8) and `Ā_1 = (I − HC̄)Ā` (lemma 3.1.1, theorem 3.1.2), per rule;
//! - given `K_1` (from LMI (3-15), (3-29), (3-42) or (4-13), solved elsewhere):
//!   `R = Ā − HC̄Ā − K_1C̄` (3-8)/(4-7) and `K_2 = RH` (3-10)/(4-9), per rule.
//!
//! Pseudo-inverses and rank decisions are those of [`crate::linalg`] (SVD, relative tolerance
//! documented there); a rank-deficient `C̄B̄_d1` or `C̄B̄_M` is an error naming the condition
//! that fails.

use nalgebra::DMatrix;

use crate::augmented::Augmented;
use crate::linalg::{self, LinalgError};

/// Why a gain cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GainError {
    /// `C̄B̄_d1` (or `C̄B̄_M`) is not of full column rank, so (3-12)/(4-12) has no solution.
    #[error(
        "{what} is {rows}×{cols} with rank {rank} < {cols}: {equation} needs it of full column \
         rank; {reason}"
    )]
    RankDeficient {
        /// The matrix (e.g. "C̄B̄_d1 (= C·B_d1)").
        what: String,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// The rank found.
        rank: usize,
        /// The thesis equation that needs the inverse.
        equation: &'static str,
        /// Which existence condition this means fails.
        reason: &'static str,
    },
    /// A matrix does not fit.
    #[error("`{what}` is {rows}×{cols}, expected {expected}")]
    Dimension {
        /// Which matrix.
        what: String,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// What was expected.
        expected: String,
    },
    /// Wrong number of per-rule matrices.
    #[error("{what}: {got} matrices for {expected} rules")]
    RuleCount {
        /// Which matrices.
        what: &'static str,
        /// How many were given.
        got: usize,
        /// How many rules there are.
        expected: usize,
    },
    /// A numerical failure (non-finite input, SVD without convergence).
    #[error(transparent)]
    Linalg(LinalgError),
}

fn expect_shape(what: &str, m: &DMatrix<f64>, rows: usize, cols: usize) -> Result<(), GainError> {
    if m.shape() == (rows, cols) {
        Ok(())
    } else {
        Err(GainError::Dimension {
            what: what.to_owned(),
            rows: m.nrows(),
            cols: m.ncols(),
            expected: format!("{rows}×{cols}"),
        })
    }
}

fn pinv(
    x: &DMatrix<f64>,
    tol: f64,
    what: &str,
    equation: &'static str,
    reason: &'static str,
) -> Result<DMatrix<f64>, GainError> {
    linalg::full_column_pinv(x, tol, what).map_err(|e| match e {
        LinalgError::RankDeficient {
            rows, cols, rank, ..
        } => GainError::RankDeficient {
            what: what.to_owned(),
            rows,
            cols,
            rank,
            equation,
            reason,
        },
        other => GainError::Linalg(other),
    })
}

const REASON_3_1_1: &str = "theorem 3.1.1 (i) fails (rank(C·B_d1) < rank(B_d1)) or B_d1 is not \
                            of full column rank (section 3.1.1)";

/// `H* = B̄_d1 [(C̄B̄_d1)ᵀ(C̄B̄_d1)]⁻¹(C̄B̄_d1)ᵀ`, thesis (3-12): the special solution of (3-7)
/// `(I − HC̄)B̄_d1 = 0` for `C̄` (`p×n̄`) and `B̄_d1` (`n̄×l_d1`). With no decoupled inputs
/// (`l_d1 = 0`) it is the zero `n̄×p` matrix.
///
/// # Errors
/// [`GainError::RankDeficient`] when `C̄B̄_d1` (which equals `C·B_d1`) is not of full column
/// rank at tolerance `tol` (see [`crate::linalg`]); [`GainError::Dimension`] on a size
/// mismatch.
pub fn h_star(
    c_bar: &DMatrix<f64>,
    b_d1_bar: &DMatrix<f64>,
    tol: f64,
) -> Result<DMatrix<f64>, GainError> {
    let (p, n_bar) = c_bar.shape();
    if b_d1_bar.nrows() != n_bar {
        return Err(GainError::Dimension {
            what: "B̄_d1".to_owned(),
            rows: b_d1_bar.nrows(),
            cols: b_d1_bar.ncols(),
            expected: format!("{n_bar} rows (as C̄ has columns)"),
        });
    }
    let cb = c_bar * b_d1_bar;
    let cb_pinv = pinv(&cb, tol, "C̄B̄_d1 (= C·B_d1)", "(3-12)", REASON_3_1_1)?;
    if cb_pinv.is_empty() {
        return Ok(DMatrix::zeros(n_bar, p));
    }
    Ok(b_d1_bar * cb_pinv)
}

/// `B̄_M` of (4-11) and the matrices theorem 4.1 builds from it, for a chosen reference `C̄`.
///
/// `(B̄_d11 … B̄_dr1)·M = (B̄_M 0)` with `B̄_M` of full column rank: `M` here selects a maximal
/// set of independent columns, greedily from the left ([`linalg::independent_columns`]), so
/// that when every rule shares one full-column-rank `B_d1`, `B̄_M = B̄_d1` and
/// [`DecouplingBasis::h_particular`] is exactly the `H*` of (3-12). (Every admissible `M`
/// gives the same `H` for the same `N`: `B̄_M(C̄B̄_M)⁺` and `G` depend only on the column
/// space.)
///
/// # Notes for LMI (4-13), built elsewhere from these matrices
///
/// With `H = B̄_MQ + NG` and `Z = PN`, `PT = PF − ZGC̄` (as (4-14) uses) and
/// `PH = PB̄_MQ + ZG`. The thesis prints the (1,4) block of (4-13)/(4-16) as
/// `−(PB̄_MQ − ZG)D_d`, but its own proof (4-15) has `−2ēᵀP(B̄_MQ + NG)D_d ḋ_w`: the block is
/// `−(PB̄_MQ + ZG)D_d = −PHD_d`. The (1,3) block `−Y_i` comes from the error term `−K_i1 d_w`
/// of (4-10), which assumes `D_d = I` (the output is `y = C̄x̄ + D_d d_w`, so the term is
/// `−K_i1D_d d_w` and the block `−Y_iD_d`); (4-19) does replace `D_d` by `I_p`.
#[derive(Debug, Clone, PartialEq)]
pub struct DecouplingBasis {
    /// `B̄_M` (`n̄×k`), full column rank.
    pub b_m: DMatrix<f64>,
    /// Which columns of `[B̄_d11 … B̄_dr1]` make up `B̄_M` (0-based).
    pub columns: Vec<usize>,
    /// `Q = (C̄B̄_M)⁺ = [(C̄B̄_M)ᵀ(C̄B̄_M)]⁻¹(C̄B̄_M)ᵀ` (`k×p`), theorem 4.1.
    pub q: DMatrix<f64>,
    /// `F = I_n̄ − B̄_M(C̄B̄_M)⁺C̄` (`n̄×n̄`), theorem 4.1.
    pub f: DMatrix<f64>,
    /// `G = I_p − (C̄B̄_M)(C̄B̄_M)⁺` (`p×p`), theorem 4.1.
    pub g: DMatrix<f64>,
}

impl DecouplingBasis {
    /// `B̄_M`, `Q`, `F`, `G` for `C̄` (`p×n̄`) and the decoupled columns of every rule side by
    /// side, `[B̄_d11 … B̄_dr1]` (`n̄×Σl_d1`; [`Augmented::b_d1_bar_stacked`]).
    ///
    /// # Errors
    /// [`GainError::RankDeficient`] when `C̄B̄_M` is not of full column rank (assumption 4.1.1
    /// fails); [`GainError::Dimension`] on a size mismatch.
    pub fn new(
        c_bar: &DMatrix<f64>,
        b_d1_stacked: &DMatrix<f64>,
        tol: f64,
    ) -> Result<Self, GainError> {
        let (p, n_bar) = c_bar.shape();
        if b_d1_stacked.nrows() != n_bar {
            return Err(GainError::Dimension {
                what: "[B̄_d11 … B̄_dr1]".to_owned(),
                rows: b_d1_stacked.nrows(),
                cols: b_d1_stacked.ncols(),
                expected: format!("{n_bar} rows (as C̄ has columns)"),
            });
        }
        let columns = linalg::independent_columns(b_d1_stacked, tol, "[B̄_d11 … B̄_dr1]")
            .map_err(GainError::Linalg)?;
        let b_m = b_d1_stacked.select_columns(columns.iter());
        let cb_m = c_bar * &b_m;
        let q = pinv(
            &cb_m,
            tol,
            "C̄B̄_M",
            "(4-12)",
            "assumption 4.1.1 fails (rank(C̄[B̄_d11 … B̄_dr1]) < rank([B̄_d11 … B̄_dr1]))",
        )?;
        let (f, g) = if q.is_empty() {
            (DMatrix::identity(n_bar, n_bar), DMatrix::identity(p, p))
        } else {
            (
                DMatrix::identity(n_bar, n_bar) - &b_m * &q * c_bar,
                DMatrix::identity(p, p) - &cb_m * &q,
            )
        };
        Ok(Self {
            b_m,
            columns,
            q,
            f,
            g,
        })
    }

    /// The basis of an augmented system's decoupled columns (all rules) and its reference
    /// `C̄`.
    ///
    /// # Errors
    /// As [`DecouplingBasis::new`].
    pub fn of(augmented: &Augmented, tol: f64) -> Result<Self, GainError> {
        Self::new(&augmented.c_bar, &augmented.b_d1_bar_stacked(), tol)
    }

    /// `B̄_M(C̄B̄_M)⁺`, the `N = 0` member of (4-12); equals `H*` of (3-12), (5-4-13) and
    /// (6-4-14). `n̄×p`.
    pub fn h_particular(&self) -> DMatrix<f64> {
        let n_bar = self.f.nrows();
        let p = self.g.nrows();
        if self.q.is_empty() {
            DMatrix::zeros(n_bar, p)
        } else {
            &self.b_m * &self.q
        }
    }

    /// The general solution `H = B̄_M(C̄B̄_M)⁺ + N(I − (C̄B̄_M)(C̄B̄_M)⁺)` of (4-12) for a given
    /// `N` (`n̄×p`; from LMI (4-13) as `N = P⁻¹Z`).
    ///
    /// # Errors
    /// [`GainError::Dimension`] when `N` is not `n̄×p`.
    pub fn h(&self, n: &DMatrix<f64>) -> Result<DMatrix<f64>, GainError> {
        expect_shape("N", n, self.f.nrows(), self.g.nrows())?;
        Ok(self.h_particular() + n * &self.g)
    }
}

/// `T = I_n̄ − HC̄`, thesis (3-9)/(4-8)/(5-3-11).
///
/// # Errors
/// [`GainError::Dimension`] when `H` is not `n̄×p` for `C̄` `p×n̄`.
pub fn t_matrix(h: &DMatrix<f64>, c_bar: &DMatrix<f64>) -> Result<DMatrix<f64>, GainError> {
    let (p, n_bar) = c_bar.shape();
    expect_shape("H", h, n_bar, p)?;
    Ok(DMatrix::identity(n_bar, n_bar) - h * c_bar)
}

/// `Ā_1 = (I_n̄ − HC̄)Ā` (lemma 3.1.1 (ii), theorem 3.1.2; `Ā_i1` of theorem 5.4.1 per rule).
///
/// # Errors
/// [`GainError::Dimension`] on a size mismatch.
pub fn a1(
    h: &DMatrix<f64>,
    c_bar: &DMatrix<f64>,
    a_bar: &DMatrix<f64>,
) -> Result<DMatrix<f64>, GainError> {
    let t = t_matrix(h, c_bar)?;
    let n_bar = t.nrows();
    expect_shape("Ā", a_bar, n_bar, n_bar)?;
    Ok(t * a_bar)
}

/// `R = Ā − HC̄Ā − K_1C̄`, thesis (3-8)/(4-7)/(5-3-10), for `K_1` `n̄×p`.
///
/// # Errors
/// [`GainError::Dimension`] on a size mismatch.
pub fn r_matrix(
    h: &DMatrix<f64>,
    c_bar: &DMatrix<f64>,
    a_bar: &DMatrix<f64>,
    k1: &DMatrix<f64>,
) -> Result<DMatrix<f64>, GainError> {
    let a1 = a1(h, c_bar, a_bar)?;
    expect_shape("K_1", k1, c_bar.ncols(), c_bar.nrows())?;
    Ok(a1 - k1 * c_bar)
}

/// `K_2 = RH`, thesis (3-10)/(4-9)/(5-3-12).
///
/// # Errors
/// [`GainError::Dimension`] on a size mismatch.
pub fn k2(r: &DMatrix<f64>, h: &DMatrix<f64>) -> Result<DMatrix<f64>, GainError> {
    let n_bar = r.nrows();
    expect_shape("R", r, n_bar, n_bar)?;
    expect_shape("H", h, n_bar, h.ncols())?;
    Ok(r * h)
}

/// `max |(I − HC̄)B̄_d1|`, the residual of the decoupling condition (3-7)/(4-6); zero up to
/// rounding for every `H` of (3-12)/(4-12).
///
/// # Errors
/// [`GainError::Dimension`] on a size mismatch.
pub fn decoupling_residual(
    h: &DMatrix<f64>,
    c_bar: &DMatrix<f64>,
    b_d1_bar: &DMatrix<f64>,
) -> Result<f64, GainError> {
    let t = t_matrix(h, c_bar)?;
    expect_shape("B̄_d1", b_d1_bar, t.nrows(), b_d1_bar.ncols())?;
    Ok((t * b_d1_bar).amax())
}

/// Everything fixed once `H` is chosen, before any LMI: the inputs of LMIs (3-15), (3-29),
/// (3-42), (4-13), (5-4-15).
#[derive(Debug, Clone, PartialEq)]
pub struct FixedGains {
    /// `H` (`n̄×p`): `H*` of (3-12) or (4-12) for some `N`.
    pub h: DMatrix<f64>,
    /// `T = I − HC̄` (`n̄×n̄`), (3-9).
    pub t: DMatrix<f64>,
    /// Per rule, `Ā_1 = TĀ` (`n̄×n̄`).
    pub a1: Vec<DMatrix<f64>>,
    /// Per rule, `TB̄` (`n̄×m`), the input gain of the observer (3-4)/(4-4).
    pub t_b: Vec<DMatrix<f64>>,
    /// Per rule, `(I − HC̄)B̄_d2` (`n̄×l_d2`), the disturbance term left in (3-11)/(4-10).
    pub t_b_d2: Vec<DMatrix<f64>>,
    /// Per rule, `max |(I − HC̄)B̄_d1|` (3-7)/(4-6): zero up to rounding when `H` decouples.
    pub decoupling_residual: Vec<f64>,
}

impl FixedGains {
    /// `T`, `Ā_1`, `TB̄`, `TB̄_d2` for a given `H` on every rule of `augmented`.
    ///
    /// # Errors
    /// [`GainError::Dimension`] when `H` is not `n̄×p`.
    pub fn new(augmented: &Augmented, h: DMatrix<f64>) -> Result<Self, GainError> {
        let t = t_matrix(&h, &augmented.c_bar)?;
        let mut a1 = Vec::with_capacity(augmented.rules.len());
        let mut t_b = Vec::with_capacity(augmented.rules.len());
        let mut t_b_d2 = Vec::with_capacity(augmented.rules.len());
        let mut residual = Vec::with_capacity(augmented.rules.len());
        for rule in &augmented.rules {
            a1.push(&t * &rule.a_bar);
            t_b.push(&t * &rule.b_bar);
            t_b_d2.push(&t * &rule.b_d2_bar);
            residual.push((&t * &rule.b_d1_bar).amax());
        }
        Ok(Self {
            h,
            t,
            a1,
            t_b,
            t_b_d2,
            decoupling_residual: residual,
        })
    }

    /// `H = H*` of (3-12) (from [`DecouplingBasis::h_particular`], which equals (3-12) for one
    /// rule and (5-4-13)/(6-4-14) for T-S models).
    ///
    /// # Errors
    /// [`GainError::RankDeficient`] when `C̄B̄_M` is rank deficient.
    pub fn with_h_star(augmented: &Augmented, tol: f64) -> Result<Self, GainError> {
        let basis = DecouplingBasis::of(augmented, tol)?;
        Self::new(augmented, basis.h_particular())
    }

    /// Completes the observer with the LMI's `K_1` per rule (one matrix for a one-rule model):
    /// `R_i = Ā_i1 − K_i1C̄` (3-8)/(4-7) and `K_i2 = R_iH` (3-10)/(4-9).
    ///
    /// # Errors
    /// [`GainError::RuleCount`] or [`GainError::Dimension`] for wrong `K_1`.
    pub fn complete(
        &self,
        augmented: &Augmented,
        k1: &[DMatrix<f64>],
    ) -> Result<ObserverGains, GainError> {
        if k1.len() != self.a1.len() {
            return Err(GainError::RuleCount {
                what: "K_1",
                got: k1.len(),
                expected: self.a1.len(),
            });
        }
        let c_bar = &augmented.c_bar;
        let mut rules = Vec::with_capacity(k1.len());
        for (a1, k1) in self.a1.iter().zip(k1) {
            expect_shape("K_1", k1, c_bar.ncols(), c_bar.nrows())?;
            let r = a1 - k1 * c_bar;
            let k2 = &r * &self.h;
            let k = k1 + &k2;
            rules.push(RuleGains {
                k1: k1.clone(),
                r,
                k2,
                k,
            });
        }
        Ok(ObserverGains {
            fixed: self.clone(),
            rules,
        })
    }
}

/// The gains of one rule once `K_1` is known.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleGains {
    /// `K_1` (`n̄×p`) as given (from the LMI: `K_1 = P⁻¹Q` (3-15) or `P⁻¹Y_i` (4-13)).
    pub k1: DMatrix<f64>,
    /// `R = Ā − HC̄Ā − K_1C̄` (`n̄×n̄`), (3-8)/(4-7).
    pub r: DMatrix<f64>,
    /// `K_2 = RH` (`n̄×p`), (3-10)/(4-9).
    pub k2: DMatrix<f64>,
    /// `K = K_1 + K_2`, the output gain of (3-4)/(4-4) (the thesis prints this sum).
    pub k: DMatrix<f64>,
}

/// A complete set of observer gains for (3-4)/(4-4).
#[derive(Debug, Clone, PartialEq)]
pub struct ObserverGains {
    /// `H`, `T` and the per-rule matrices fixed by them.
    pub fixed: FixedGains,
    /// Per rule, `K_1`, `R`, `K_2`, `K`.
    pub rules: Vec<RuleGains>,
}
