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

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use nalgebra::{DMatrix, DVector, RowDVector};

use super::expr::{Expr, Term, VarKind};
use super::problem::{Body, ConstraintKind, LmiProblem};
use super::scaling::Scaling;
use super::svec::{svec_coord, svec_index, svec_len};

/// Position of every variable's unknowns in `x`.
#[derive(Clone, Debug)]
pub(crate) struct Layout {
    pub(crate) offsets: Vec<usize>,
    pub(crate) kinds: Vec<VarKind>,
    pub(crate) total: usize,
}

impl Layout {
    pub(crate) fn new(problem: &LmiProblem) -> Self {
        let mut offsets = Vec::with_capacity(problem.vars.len());
        let mut total = 0;
        for v in &problem.vars {
            offsets.push(total);
            total += v.kind.unknowns();
        }
        Self {
            offsets,
            kinds: problem.vars.iter().map(|v| v.kind).collect(),
            total,
        }
    }

    /// The value of every variable from the unknown vector `x̃` of the (possibly scaled)
    /// problem: `X = D_l X̃ D_r`.
    pub(crate) fn unpack(&self, x: &[f64], scaling: Option<&Scaling>) -> Vec<DMatrix<f64>> {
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
            if let Some((dl, dr)) = scaling.and_then(|s| s.var_scale(v)) {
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

/// Lowers `expr` to an [`Affine`] over the unknowns of `layout`, with the variable
/// substitutions of `scaling` and the outer factors `diag(left) · F · diag(right)`.
pub(crate) fn lower_expr(
    expr: &Expr,
    layout: &Layout,
    scaling: Option<&Scaling>,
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
        let sub = scaling.and_then(|s| s.var_scale(var.index));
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

/// clarabel's data `(q, A, b, cones)` (with `P = 0`) for a problem.
pub(crate) struct ConicData {
    pub(crate) q: Vec<f64>,
    pub(crate) objective_constant: f64,
    pub(crate) a: CscMatrix<f64>,
    pub(crate) b: Vec<f64>,
    pub(crate) cones: Vec<SupportedConeT<f64>>,
}

/// One block of an LMI, lowered: its position in the whole matrix, its shape, its data.
struct LoweredBlock {
    offset: (usize, usize),
    shape: (usize, usize),
    affine: Affine,
}

/// Triplet accumulator for `A` and the vector `b`.
struct Rows {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    fn push_row(&mut self, b: f64, entries: impl IntoIterator<Item = (usize, f64)>) {
        let row = self.b.len();
        self.b.push(b);
        for (col, val) in entries {
            if val != 0.0 {
                self.i.push(row);
                self.j.push(col);
                self.v.push(val);
            }
        }
    }
}

/// Assembles clarabel's conic form. Each LMI's margin is imposed as
/// `margin·(1 + backoff)`. `offdiag` is the factor on off-diagonal entries of the PSD cones'
/// vectorisation: √2 is clarabel's convention (anything else is a deliberately wrong
/// vectorisation, used by a test of the verification).
pub(crate) fn assemble(
    problem: &LmiProblem,
    scaling: Option<&Scaling>,
    backoff: f64,
    offdiag: f64,
) -> ConicData {
    let layout = Layout::new(problem);
    let mut rows = Rows {
        i: Vec::new(),
        j: Vec::new(),
        v: Vec::new(),
        b: Vec::new(),
    };
    let mut cones = Vec::with_capacity(problem.constraints.len());

    for (index, constraint) in problem.constraints.iter().enumerate() {
        if !constraint.solved {
            continue; // verified only
        }
        let outer = scaling.and_then(|s| s.constraint_scale(index));
        match &constraint.body {
            Body::Lmi(m) => {
                let d = m.dim();
                let offsets = m.offsets();
                // Upper triangle of the full matrix: upper triangles of the diagonal blocks
                // and all of the blocks above the diagonal.
                let mut upper = Vec::with_capacity(m.upper_blocks().len());
                for (bi, bj, f) in m.upper_blocks() {
                    let (Some(&oi), Some(&oj)) = (offsets.get(*bi), offsets.get(*bj)) else {
                        continue;
                    };
                    let (ri, rj) = (oi..oi + f.shape().0, oj..oj + f.shape().1);
                    let l = outer.and_then(|(cl, _)| cl.get(ri));
                    let r = outer.and_then(|(_, cr)| cr.get(rj));
                    upper.push(LoweredBlock {
                        offset: (oi, oj),
                        shape: f.shape(),
                        affine: lower_expr(f, &layout, scaling, l, r),
                    });
                }
                let sign = match constraint.kind {
                    ConstraintKind::NegativeDefinite => -1.0,
                    _ => 1.0,
                };
                // Collect per svec position: b and the A entries.
                let mut b = vec![0.0; svec_len(d)];
                let mut a_cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); svec_len(d)];
                for LoweredBlock {
                    offset: (oi, oj),
                    shape: (br, bc),
                    affine,
                } in &upper
                {
                    for c in 0..*bc {
                        for r in 0..*br {
                            let (gr, gc) = (oi + r, oj + c);
                            if gr > gc {
                                continue; // lower triangle of a diagonal block
                            }
                            let idx = svec_index(gr, gc);
                            let scale = if gr == gc { 1.0 } else { offdiag };
                            if let Some(slot) = b.get_mut(idx) {
                                *slot += sign * scale * affine.constant[(r, c)];
                            }
                            if let Some(col) = a_cols.get_mut(idx) {
                                for (&k, fk) in &affine.coeffs {
                                    col.push((k, -sign * scale * fk[(r, c)]));
                                }
                            }
                        }
                    }
                }
                for i in 0..d {
                    if let Some(slot) = b.get_mut(svec_index(i, i)) {
                        *slot -= constraint.margin * (1.0 + backoff);
                    }
                }
                for (bv, entries) in b.into_iter().zip(a_cols) {
                    rows.push_row(bv, entries);
                }
                cones.push(SupportedConeT::PSDTriangleConeT(d));
            }
            Body::Equality(f) => {
                let l = outer.map(|(cl, _)| cl);
                let r = outer.map(|(_, cr)| cr);
                let affine = lower_expr(f, &layout, scaling, l, r);
                let (fr, fc) = f.shape();
                let symmetric = fr == fc && affine.asymmetry() == 0.0;
                let mut count = 0;
                for c in 0..fc {
                    for r in 0..fr {
                        if symmetric && r > c {
                            continue;
                        }
                        let b = -affine.constant[(r, c)];
                        let entries: Vec<(usize, f64)> = affine
                            .coeffs
                            .iter()
                            .map(|(&k, fk)| (k, fk[(r, c)]))
                            .filter(|(_, v)| *v != 0.0)
                            .collect();
                        if entries.is_empty() && b == 0.0 {
                            continue;
                        }
                        rows.push_row(b, entries);
                        count += 1;
                    }
                }
                if count > 0 {
                    cones.push(SupportedConeT::ZeroConeT(count));
                }
            }
        }
    }

    let mut q = vec![0.0; layout.total];
    let mut objective_constant = 0.0;
    if let Some(c) = &problem.objective {
        let affine = lower_expr(c, &layout, scaling, None, None);
        objective_constant = affine.constant[(0, 0)];
        for (&k, ck) in &affine.coeffs {
            if let Some(slot) = q.get_mut(k) {
                *slot += ck[(0, 0)];
            }
        }
    }

    let m = rows.b.len();
    let a = CscMatrix::new_from_triplets(m, layout.total, rows.i, rows.j, rows.v);
    ConicData {
        q,
        objective_constant,
        a,
        b: rows.b,
        cones,
    }
}
