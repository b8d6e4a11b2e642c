//! Lowering of expressions to coefficient matrices, and assembly of clarabel's conic form.
//!
//! The unknown vector `x` stacks the variables in declaration order. A symmetric `n×n`
//! variable contributes its upper triangle column by column (`X = Σ_k x_k E_k`,
//! `E_k = e_i e_jᵀ + e_j e_iᵀ` for `i < j`, `e_i e_iᵀ` on the diagonal, `k =`
//! [`svec_index`]`(i, j)`); a full `m×n` variable its entries column-major
//! (`E_k = e_i e_jᵀ`, `k = j·m + i`); a scalar one unknown.
//!
//! An expression lowers to `F(x) = F₀ + Σ_k x_k F_k` ([`Affine`]). A scaling substitutes
//! `X = D_l X̃ D_r` in every term and applies `F ↦ C_l F C_r` to the whole constraint, with
//! all `D`, `C` diagonal, so that the unknowns seen by clarabel are those of `X̃`.
//!
//! clarabel solves `min ½xᵀPx + qᵀx  s.t.  s = b − A x ∈ K`. Here `P = 0` and
//!
//! * `G(x) ⪰ 0` (a PSD triangle cone of side `d`): `b = svec(G₀)`, column `k` of `A` is
//!   `−svec(G_k)`, with `G = −F − margin·I` for `F ⪯ −margin·I` and `G = F − margin·I` for
//!   `F ⪰ margin·I`;
//! * `F(x) = 0` (a zero cone): `b = −vec(F₀)`, column `k` of `A` is `vec(F_k)`.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector, RowDVector};

use super::expr::{Expr, Term, VarKind};
use super::svec::{svec_coord, svec_len};

/// Position of every variable's unknowns in `x`.
#[derive(Clone, Debug)]
pub(crate) struct Layout {
    pub(crate) offsets: Vec<usize>,
    pub(crate) kinds: Vec<VarKind>,
    pub(crate) total: usize,
}

impl Layout {
    /// The layout of variables of these kinds, in declaration order.
    pub(crate) fn new(kinds: impl IntoIterator<Item = VarKind>) -> Self {
        let kinds: Vec<VarKind> = kinds.into_iter().collect();
        let mut offsets = Vec::with_capacity(kinds.len());
        let mut total = 0;
        for kind in &kinds {
            offsets.push(total);
            total += kind.unknowns();
        }
        Self {
            offsets,
            kinds,
            total,
        }
    }

    /// The value of every variable from the unknown vector `x̃` of the (possibly scaled)
    /// problem: `X = D_l X̃ D_r`.
    pub(crate) fn unpack(&self, x: &[f64], vars: Option<&[Option<Factors>]>) -> Vec<DMatrix<f64>> {
        let mut out = Vec::with_capacity(self.kinds.len());
        for (v, (&kind, &offset)) in self.kinds.iter().zip(&self.offsets).enumerate() {
            let get = |k: usize| x.get(offset + k).copied().unwrap_or(f64::NAN);
            let mut m = match kind {
                VarKind::Symmetric { n } => {
                    let mut m = DMatrix::zeros(n, n);
                    for k in 0..svec_len(n) {
                        let (i, j) = svec_coord(k);
                        m[(i, j)] = get(k);
                        m[(j, i)] = get(k);
                    }
                    m
                }
                VarKind::Full { rows, cols } => {
                    DMatrix::from_fn(rows, cols, |i, j| get(j * rows + i))
                }
                VarKind::Scalar => DMatrix::from_element(1, 1, get(0)),
            };
            if let Some((dl, dr)) = var_scale(vars, v) {
                m = scale_rows_cols(&m, Some(dl), Some(dr));
            }
            out.push(m);
        }
        out
    }
}

/// `F(x) = F₀ + Σ_k x_k F_k` with dense `F_k` for the unknowns that appear.
#[derive(Clone, Debug)]
pub(crate) struct Affine {
    pub(crate) constant: DMatrix<f64>,
    pub(crate) coeffs: BTreeMap<usize, DMatrix<f64>>,
}

impl Affine {
    /// Largest `|M − Mᵀ|` over the constant and the coefficients (square matrices only).
    pub(crate) fn asymmetry(&self) -> f64 {
        std::iter::once(&self.constant)
            .chain(self.coeffs.values())
            .map(|m| (m - m.transpose()).amax())
            .fold(0.0, f64::max)
    }

    /// Largest absolute entry over the constant and the coefficients.
    pub(crate) fn magnitude(&self) -> f64 {
        std::iter::once(&self.constant)
            .chain(self.coeffs.values())
            .map(DMatrix::amax)
            .fold(0.0, f64::max)
    }

    fn add_coeff(&mut self, k: usize, m: DMatrix<f64>) {
        match self.coeffs.get_mut(&k) {
            Some(c) => *c += m,
            None => {
                self.coeffs.insert(k, m);
            }
        }
    }

    fn add_outer(&mut self, k: usize, col: &DVector<f64>, row: &RowDVector<f64>) {
        if col.iter().all(|v| *v == 0.0) || row.iter().all(|v| *v == 0.0) {
            return;
        }
        self.add_coeff(k, col * row);
    }
}

/// `diag(l) · M · diag(r)` (a missing factor is the identity).
pub(crate) fn scale_rows_cols(
    m: &DMatrix<f64>,
    l: Option<&[f64]>,
    r: Option<&[f64]>,
) -> DMatrix<f64> {
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| {
        let li = l.and_then(|l| l.get(i)).copied().unwrap_or(1.0);
        let rj = r.and_then(|r| r.get(j)).copied().unwrap_or(1.0);
        li * m[(i, j)] * rj
    })
}

/// Left and right diagonal factors: of a variable substitution `X = D_l X̃ D_r` or of a
/// constraint's congruence (kept by [`super::Scaling`]).
#[derive(Clone, Debug)]
pub(crate) struct Factors {
    pub(crate) left: Vec<f64>,
    pub(crate) right: Vec<f64>,
}

/// `(D_l, D_r)` of variable `index` among `vars` (a scaling's substitutions), if it is scaled.
pub(crate) fn var_scale(
    vars: Option<&[Option<Factors>]>,
    index: usize,
) -> Option<(&[f64], &[f64])> {
    vars?
        .get(index)?
        .as_ref()
        .map(|f| (f.left.as_slice(), f.right.as_slice()))
}

/// Lowers `expr` to an [`Affine`] over the unknowns of `layout`, with the variable
/// substitutions `vars` (a scaling's) and the outer factors `diag(left) · F · diag(right)`.
pub(crate) fn lower_expr(
    expr: &Expr,
    layout: &Layout,
    vars: Option<&[Option<Factors>]>,
    left: Option<&[f64]>,
    right: Option<&[f64]>,
) -> Affine {
    let (rows, cols) = expr.shape();
    let constant = expr.constant_part().map_or_else(
        || DMatrix::zeros(rows, cols),
        |c| scale_rows_cols(c, left, right),
    );
    let mut out = Affine {
        constant,
        coeffs: BTreeMap::new(),
    };
    for term in expr.terms() {
        let var = term.var();
        let (Some(&offset), Some(&kind)) =
            (layout.offsets.get(var.index), layout.kinds.get(var.index))
        else {
            continue; // refused when the constraint was added
        };
        let sub = var_scale(vars, var.index);
        match term {
            Term::Scaled { matrix, .. } => {
                let s = sub.map_or(1.0, |(dl, dr)| {
                    dl.first().copied().unwrap_or(1.0) * dr.first().copied().unwrap_or(1.0)
                });
                let m = scale_rows_cols(matrix, left, right) * s;
                if m.iter().any(|v| *v != 0.0) {
                    out.add_coeff(offset, m);
                }
            }
            Term::Product {
                left: l,
                transposed,
                right: r,
                ..
            } => {
                // X = D_l X̃ D_r: L·X·R = (L D_l) X̃ (D_r R), L·Xᵀ·R = (L D_r) X̃ᵀ (D_l R).
                let (inner_l, inner_r) = match (sub, transposed) {
                    (None, _) => (None, None),
                    (Some((dl, dr)), false) => (Some(dl), Some(dr)),
                    (Some((dl, dr)), true) => (Some(dr), Some(dl)),
                };
                let l = scale_rows_cols(l, left, inner_l);
                let r = scale_rows_cols(r, inner_r, right);
                let col = |i: usize| l.column(i).into_owned();
                let row = |j: usize| r.row(j).into_owned();
                match kind {
                    VarKind::Symmetric { n } => {
                        for k in 0..svec_len(n) {
                            let (i, j) = svec_coord(k);
                            out.add_outer(offset + k, &col(i), &row(j));
                            if i != j {
                                out.add_outer(offset + k, &col(j), &row(i));
                            }
                        }
                    }
                    VarKind::Full { rows: m, cols: n } => {
                        for j in 0..n {
                            for i in 0..m {
                                // E = e_i e_jᵀ; Eᵀ = e_j e_iᵀ.
                                let (a, b) = if *transposed { (j, i) } else { (i, j) };
                                out.add_outer(offset + j * m + i, &col(a), &row(b));
                            }
                        }
                    }
                    VarKind::Scalar => {
                        // Scalar variables are always stored as `Term::Scaled`.
                        out.add_coeff(offset, &l * &r);
                    }
                }
            }
        }
    }
    out
}
