//! The problem in clarabel's conic form `(q, A, b, cones)`: each LMI a PSD triangle cone of
//! its lowered blocks ([`super::lower`]), each equality a zero cone (see the module docs of
//! [`super`] for the translation).

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;

use super::expr::ConstraintKind;
use super::lower::{Affine, lower_expr};
use super::problem::{Body, LmiProblem};
use super::scaling::Scaling;
use super::svec::{svec_index, svec_len};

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
    let layout = problem.layout();
    let vars = scaling.map(Scaling::var_factors);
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
                        affine: lower_expr(f, &layout, vars, l, r),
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
                let affine = lower_expr(f, &layout, vars, l, r);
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
        let affine = lower_expr(c, &layout, vars, None, None);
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
