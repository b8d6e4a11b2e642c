//! The augmented system of thesis (3-3) (linear, Lipschitz), (4-3) (T-S, per rule) and (5-3-4)
//! (stochastic): the state `x̄ = [x; ḟ; f] ∈ R^n̄`, `n̄ = n + 2 l_f` (3-2), with
//!
//! ```text
//!       ⎡ A  0    B_f ⎤        ⎡ B ⎤         ⎡ B_d ⎤
//!  Ā =  ⎢ 0  0    0   ⎥,  B̄ =  ⎢ 0 ⎥,  B̄_d = ⎢ 0   ⎥,  C̄ = [C 0 D_f],
//!       ⎣ 0  I_lf 0   ⎦        ⎣ 0 ⎦         ⎣ 0   ⎦
//! ```
//!
//! `B̄_d1`, `B̄_d2` are `B_d1`, `B_d2` padded the same way (`[B̄_d1 B̄_d2] = B̄_d`, (3-6)), and for
//! stochastic models `W̄ = diag(W, 0, 0)` (5-3-4); (6-4-5) writes the same term as
//! `W̄_i = [W_i; 0; 0] ∈ R^{n̄×n}` acting on `x`, which is the first `n` columns of this `W̄`.
//! The faults' second derivative is zero piecewise (section 3.1.1: `f̈ = 0`), which is why the
//! `ḟ` rows of `Ā` are zero.
//!
//! For a T-S model whose rules have different `C_i`, (4-19) uses one reference `C̄` (the rule
//! named by `output_rule`, default the first) and treats `(C̄_i − C̄)x̄` as sensor disturbance;
//! [`Augmented::c_bar_rules`] keeps every `C̄_i` and [`Augmented::output_blended`] says so.

use nalgebra::DMatrix;

use crate::model::Model;

/// Size mismatch met while augmenting (a [`Model`] that passed [`Model::validate`] never
/// produces it).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AugmentError {
    /// A matrix does not fit the others.
    #[error("cannot augment: `{matrix}` is {rows}×{cols}, expected {expected}")]
    Dimension {
        /// Which matrix.
        matrix: String,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// What was expected.
        expected: String,
    },
    /// The model has no local model.
    #[error("cannot augment a model without local models")]
    Empty,
}

/// `Ā` of (3-3)/(4-3): `[[A, 0, B_f], [0, 0, 0], [0, I_lf, 0]]` for `A` (`n×n`) and `B_f`
/// (`n×l_f`).
///
/// # Errors
/// [`AugmentError::Dimension`] when `A` is not square or `B_f` has not `n` rows.
pub fn augment_a(a: &DMatrix<f64>, b_f: &DMatrix<f64>) -> Result<DMatrix<f64>, AugmentError> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(dimension("A", a, format!("{n}×{n}")));
    }
    if b_f.nrows() != n {
        return Err(dimension("B_f", b_f, format!("{n} rows")));
    }
    let l_f = b_f.ncols();
    let n_bar = n + 2 * l_f;
    let mut a_bar = DMatrix::zeros(n_bar, n_bar);
    a_bar.view_mut((0, 0), (n, n)).copy_from(a);
    a_bar.view_mut((0, n + l_f), (n, l_f)).copy_from(b_f);
    a_bar
        .view_mut((n + l_f, n), (l_f, l_f))
        .fill_with_identity();
    Ok(a_bar)
}

/// `[X; 0; 0]` with `2 l_f` zero rows: `B̄` (3-3), `B̄_d`, `B̄_d1`, `B̄_d2` (3-6), `B̄_i`,
/// `B̄_di` (4-3).
pub fn augment_rows(x: &DMatrix<f64>, l_f: usize) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(x.nrows() + 2 * l_f, x.ncols());
    out.view_mut((0, 0), x.shape()).copy_from(x);
    out
}

/// `C̄ = [C 0 D_f]` of (3-3)/(4-3) for `C` (`p×n`) and `D_f` (`p×l_f`).
///
/// # Errors
/// [`AugmentError::Dimension`] when `D_f` has not `p` rows.
pub fn augment_c(c: &DMatrix<f64>, d_f: &DMatrix<f64>) -> Result<DMatrix<f64>, AugmentError> {
    let (p, n) = c.shape();
    if d_f.nrows() != p {
        return Err(dimension("D_f", d_f, format!("{p} rows")));
    }
    let l_f = d_f.ncols();
    let mut c_bar = DMatrix::zeros(p, n + 2 * l_f);
    c_bar.view_mut((0, 0), (p, n)).copy_from(c);
    c_bar.view_mut((0, n + l_f), (p, l_f)).copy_from(d_f);
    Ok(c_bar)
}

/// `W̄ = diag(W, 0_lf, 0_lf)` of (5-3-4) (`n̄×n̄`).
///
/// # Errors
/// [`AugmentError::Dimension`] when `W` is not square.
pub fn augment_w(w: &DMatrix<f64>, l_f: usize) -> Result<DMatrix<f64>, AugmentError> {
    let n = w.nrows();
    if w.ncols() != n {
        return Err(dimension("W", w, format!("{n}×{n}")));
    }
    let mut out = DMatrix::zeros(n + 2 * l_f, n + 2 * l_f);
    out.view_mut((0, 0), (n, n)).copy_from(w);
    Ok(out)
}

fn dimension(matrix: &str, m: &DMatrix<f64>, expected: String) -> AugmentError {
    AugmentError::Dimension {
        matrix: matrix.to_owned(),
        rows: m.nrows(),
        cols: m.ncols(),
        expected,
    }
}

/// One rule of the augmented system (the whole system for a non-fuzzy model).
#[derive(Debug, Clone, PartialEq)]
pub struct AugmentedRule {
    /// `Ā` / `Ā_i` (`n̄×n̄`), (3-3)/(4-3).
    pub a_bar: DMatrix<f64>,
    /// `B̄` / `B̄_i` (`n̄×m`).
    pub b_bar: DMatrix<f64>,
    /// `B̄_d1` / `B̄_di1` (`n̄×l_d1`), the decoupled part.
    pub b_d1_bar: DMatrix<f64>,
    /// `B̄_d2` / `B̄_di2` (`n̄×l_d2`), the attenuated part.
    pub b_d2_bar: DMatrix<f64>,
    /// `W̄` / `W̄_i` (`n̄×n̄`) of (5-3-4) for stochastic models.
    pub w_bar: Option<DMatrix<f64>>,
}

/// The augmented system (3-3)/(4-3)/(5-3-4) of a [`Model`].
#[derive(Debug, Clone, PartialEq)]
pub struct Augmented {
    /// States of the plant, `n`.
    pub n: usize,
    /// Faults, `l_f`.
    pub l_f: usize,
    /// Inputs, `m`.
    pub m: usize,
    /// Outputs, `p`.
    pub p: usize,
    /// One entry per rule.
    pub rules: Vec<AugmentedRule>,
    /// The (reference) output matrix `C̄ = [C 0 D_f]` (`p×n̄`).
    pub c_bar: DMatrix<f64>,
    /// `C̄_i = [C_i 0 D_f]` per rule (all equal to `c_bar` unless the rules' `C_i` differ).
    pub c_bar_rules: Vec<DMatrix<f64>>,
    /// Whether the rules' `C̄_i` differ, so that (4-19) applies: the observer uses `c_bar`, the
    /// rest is sensor disturbance `d_s` with `D_d` replaced by `I_p` (remark 4.1).
    pub output_blended: bool,
    /// Feedthrough `D` (`p×m`), unchanged by the augmentation.
    pub d: DMatrix<f64>,
    /// Sensor-disturbance distribution `D_d` (`p×l_dw`), unchanged.
    pub d_d: DMatrix<f64>,
    /// Measurement Brownian distribution `G` (`p×q`) of a stochastic model, unchanged.
    pub g: Option<DMatrix<f64>>,
}

impl Augmented {
    /// Builds the augmented system of `model`: (3-3) for one rule, (4-3) per rule for a T-S
    /// model, plus `W̄` of (5-3-4) when the model is stochastic.
    ///
    /// # Errors
    /// [`AugmentError`] when the model's sizes are inconsistent (never for a validated model).
    pub fn new(model: &Model) -> Result<Self, AugmentError> {
        let first = model.rules.first().ok_or(AugmentError::Empty)?;
        let reference = model.reference_rule().unwrap_or(first);
        let n = first.a.nrows();
        let l_f = model.l_f();
        let mut rules = Vec::with_capacity(model.rules.len());
        let mut c_bar_rules = Vec::with_capacity(model.rules.len());
        let p = reference.c.nrows();
        for rule in &model.rules {
            if rule.a.shape() != (n, n) {
                return Err(dimension("A", &rule.a, format!("{n}×{n} (as rule 1)")));
            }
            if rule.c.nrows() != p {
                return Err(dimension(
                    "C",
                    &rule.c,
                    format!("{p} rows (as the reference C)"),
                ));
            }
            for (name, m) in [("B", &rule.b), ("B_d1", &rule.b_d1), ("B_d2", &rule.b_d2)] {
                if m.nrows() != n {
                    return Err(dimension(name, m, format!("{n} rows")));
                }
            }
            if rule.b_f.ncols() != l_f {
                return Err(dimension(
                    "B_f",
                    &rule.b_f,
                    format!("{l_f} columns (as D_f)"),
                ));
            }
            if rule.c.ncols() != n {
                return Err(dimension("C", &rule.c, format!("{n} columns")));
            }
            let w_bar = rule.w.as_ref().map(|w| augment_w(w, l_f)).transpose()?;
            rules.push(AugmentedRule {
                a_bar: augment_a(&rule.a, &rule.b_f)?,
                b_bar: augment_rows(&rule.b, l_f),
                b_d1_bar: augment_rows(&rule.b_d1, l_f),
                b_d2_bar: augment_rows(&rule.b_d2, l_f),
                w_bar,
            });
            c_bar_rules.push(augment_c(&rule.c, &model.d_f)?);
        }
        let c_bar = augment_c(&reference.c, &model.d_f)?;
        let output_blended = c_bar_rules.iter().any(|c| *c != c_bar);
        Ok(Self {
            n,
            l_f,
            m: first.b.ncols(),
            p: c_bar.nrows(),
            rules,
            c_bar,
            c_bar_rules,
            output_blended,
            d: model.d.clone(),
            d_d: model.d_d.clone(),
            g: model.stochastic.as_ref().map(|s| s.g.clone()),
        })
    }

    /// `n̄ = n + 2 l_f` (3-2).
    pub fn n_bar(&self) -> usize {
        self.n + 2 * self.l_f
    }

    /// `[B̄_d11 B̄_d21 … B̄_dr1]`, the decoupled columns of all rules side by side (assumption
    /// 4.1.1, (4-11)); `B̄_d1` for a one-rule model.
    pub fn b_d1_bar_stacked(&self) -> DMatrix<f64> {
        let cols: usize = self.rules.iter().map(|r| r.b_d1_bar.ncols()).sum();
        let mut out = DMatrix::zeros(self.n_bar(), cols);
        let mut at = 0;
        for rule in &self.rules {
            let k = rule.b_d1_bar.ncols();
            out.view_mut((0, at), (self.n_bar(), k))
                .copy_from(&rule.b_d1_bar);
            at += k;
        }
        out
    }

    /// `[I_n 0_{n×2l_f}]`, which picks `x̂` out of `x̂̄` (3-21).
    pub fn state_selector(&self) -> DMatrix<f64> {
        let mut s = DMatrix::zeros(self.n, self.n_bar());
        s.view_mut((0, 0), (self.n, self.n)).fill_with_identity();
        s
    }

    /// `[0_{l_f×(n+l_f)} I_lf]`, which picks `f̂` out of `x̂̄` (3-22; the thesis prints the zero
    /// block as `0_{n×(n+l_f)}`, which cannot be: it has `l_f` rows).
    pub fn fault_selector(&self) -> DMatrix<f64> {
        let mut s = DMatrix::zeros(self.l_f, self.n_bar());
        s.view_mut((0, self.n + self.l_f), (self.l_f, self.l_f))
            .fill_with_identity();
        s
    }

    /// `[0_{l_f×n} I_lf 0_{l_f×l_f}]`, which picks the estimate of `ḟ`.
    pub fn fault_rate_selector(&self) -> DMatrix<f64> {
        let mut s = DMatrix::zeros(self.l_f, self.n_bar());
        s.view_mut((0, self.n), (self.l_f, self.l_f))
            .fill_with_identity();
        s
    }
}

impl Model {
    /// The augmented system of this model; see [`Augmented::new`].
    ///
    /// # Errors
    /// As [`Augmented::new`].
    pub fn augment(&self) -> Result<Augmented, AugmentError> {
        Augmented::new(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_structure() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 4.0]);
        let b_f = DMatrix::from_row_slice(2, 1, &[5.0, 6.0]);
        let a_bar = augment_a(&a, &b_f).unwrap();
        #[rustfmt::skip]
        let expected = DMatrix::from_row_slice(4, 4, &[
            1.0, 2.0, 0.0, 5.0,
            3.0, 4.0, 0.0, 6.0,
            0.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 1.0, 0.0,
        ]);
        assert_eq!(a_bar, expected);
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let d_f = DMatrix::from_row_slice(1, 1, &[7.0]);
        assert_eq!(
            augment_c(&c, &d_f).unwrap(),
            DMatrix::from_row_slice(1, 4, &[1.0, 0.0, 0.0, 7.0])
        );
        assert!(augment_a(&a, &DMatrix::zeros(3, 1)).is_err());
    }
}
