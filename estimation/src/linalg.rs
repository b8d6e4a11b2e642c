//! Numerical building blocks shared by the gains and the existence analysis: rank decisions,
//! full-column-rank pseudo-inverses (the `(·)⁺` of thesis (3-12) and (4-12)), kernels and a
//! greedy choice of independent columns (the `M` of (4-11)).
//!
//! Everything here is pure Rust on top of nalgebra's SVD; no LAPACK.
//!
//! # Rank tolerance
//!
//! A rank is decided on an *equilibrated* copy of the matrix: every non-zero column is scaled to
//! unit Euclidean norm, then every non-zero row. Scaling rows and columns does not change the
//! rank, but it keeps badly scaled models (the turbine's matrices span 1e-7 … 1e5) from losing
//! small but genuine directions. The rank is then the number of singular values greater than
//! `tol · σ_max` of the equilibrated matrix. [`DEFAULT_RANK_TOLERANCE`] (1e-10) is the default
//! `tol`; exact zeros are always zero, and any non-zero column counts as a direction until it is
//! a combination of the others to within `tol`.

use nalgebra::{DMatrix, DVector, SVD};

/// Relative tolerance of every rank decision in this crate unless a caller passes another:
/// singular values `≤ 1e-10 · σ_max` of the equilibrated matrix count as zero (see the module
/// documentation).
pub const DEFAULT_RANK_TOLERANCE: f64 = 1e-10;

/// Iteration cap handed to nalgebra's SVD; reaching it is reported, never a hang or a panic.
const SVD_MAX_ITERATIONS: usize = 100_000;

/// Failures of the numerical building blocks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinalgError {
    /// A matrix handed to an SVD had a NaN or infinite entry.
    #[error("{what} has a non-finite entry (NaN or infinity)")]
    NonFinite {
        /// Which matrix.
        what: String,
    },
    /// nalgebra's SVD did not converge within its iteration cap.
    #[error("the singular value decomposition of {what} ({rows}×{cols}) did not converge")]
    NoConvergence {
        /// Which matrix.
        what: String,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
    },
    /// A pseudo-inverse of the form `(XᵀX)⁻¹Xᵀ` was asked of a matrix without full column rank.
    #[error(
        "{what} is {rows}×{cols} with rank {rank}: (XᵀX)⁻¹Xᵀ needs full column rank {cols} \
         (relative tolerance {tol:e})"
    )]
    RankDeficient {
        /// Which matrix.
        what: String,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// The rank found.
        rank: usize,
        /// The relative tolerance used.
        tol: f64,
    },
}

fn svd(
    x: &DMatrix<f64>,
    vectors: bool,
    what: &str,
) -> Result<SVD<f64, nalgebra::Dyn, nalgebra::Dyn>, LinalgError> {
    if x.iter().any(|v| !v.is_finite()) {
        return Err(LinalgError::NonFinite {
            what: what.to_owned(),
        });
    }
    SVD::try_new(
        x.clone(),
        vectors,
        vectors,
        f64::EPSILON,
        SVD_MAX_ITERATIONS,
    )
    .ok_or_else(|| LinalgError::NoConvergence {
        what: what.to_owned(),
        rows: x.nrows(),
        cols: x.ncols(),
    })
}

/// Scales every non-zero column of `x` to unit norm, then every non-zero row; returns the scaled
/// matrix and the column factors `s` (scaled = R · x · diag(s)).
fn equilibrate(x: &DMatrix<f64>) -> (DMatrix<f64>, DVector<f64>) {
    let mut y = x.clone();
    let mut col_scale = DVector::from_element(x.ncols(), 1.0);
    for (j, mut col) in y.column_iter_mut().enumerate() {
        let norm = col.norm();
        if norm > 0.0 {
            col /= norm;
            if let Some(s) = col_scale.get_mut(j) {
                *s = 1.0 / norm;
            }
        }
    }
    for mut row in y.row_iter_mut() {
        let norm = row.norm();
        if norm > 0.0 {
            row /= norm;
        }
    }
    (y, col_scale)
}

fn count_above(singular_values: &DVector<f64>, tol: f64) -> usize {
    let max = singular_values.iter().copied().fold(0.0_f64, f64::max);
    if max <= 0.0 {
        return 0;
    }
    singular_values.iter().filter(|&&s| s > tol * max).count()
}

/// Numerical rank of `x` with relative tolerance `tol` after row and column equilibration (see
/// the module documentation). Used for every rank condition of theorem 3.1.1 and assumptions
/// 4.1.1–4.1.3. An empty matrix has rank 0.
///
/// # Errors
/// [`LinalgError::NonFinite`] or [`LinalgError::NoConvergence`].
pub fn rank(x: &DMatrix<f64>, tol: f64, what: &str) -> Result<usize, LinalgError> {
    if x.is_empty() {
        return Ok(0);
    }
    let (y, _) = equilibrate(x);
    let svd = svd(&y, false, what)?;
    Ok(count_above(&svd.singular_values, tol))
}

/// The pseudo-inverse `X⁺ = (XᵀX)⁻¹Xᵀ` of a matrix of full column rank, as thesis (3-12) and
/// (4-12) write it for `C̄B̄_d1` and `C̄B̄_M`.
///
/// It is computed without forming `XᵀX`: with `Y = X·S` (columns of `X` scaled to unit norm by
/// the diagonal `S`) and `Y = UΣVᵀ`, `X⁺ = S·VΣ⁻¹Uᵀ`, which equals `(XᵀX)⁻¹Xᵀ` whenever `X` has
/// full column rank. A matrix with no columns has the `0×rows` pseudo-inverse.
///
/// # Errors
/// [`LinalgError::RankDeficient`] when `rank(X) < cols` at tolerance `tol`, or an SVD failure.
pub fn full_column_pinv(
    x: &DMatrix<f64>,
    tol: f64,
    what: &str,
) -> Result<DMatrix<f64>, LinalgError> {
    let (rows, cols) = x.shape();
    if cols == 0 {
        return Ok(DMatrix::zeros(0, rows));
    }
    let found = rank(x, tol, what)?;
    if found < cols {
        return Err(LinalgError::RankDeficient {
            what: what.to_owned(),
            rows,
            cols,
            rank: found,
            tol,
        });
    }
    let mut y = x.clone();
    let mut scale = DVector::from_element(cols, 1.0);
    for (j, mut col) in y.column_iter_mut().enumerate() {
        let norm = col.norm();
        if norm > 0.0 {
            col /= norm;
            if let Some(s) = scale.get_mut(j) {
                *s = 1.0 / norm;
            }
        }
    }
    let svd = svd(&y, true, what)?;
    let (Some(u), Some(v_t)) = (svd.u.as_ref(), svd.v_t.as_ref()) else {
        return Err(LinalgError::NoConvergence {
            what: what.to_owned(),
            rows,
            cols,
        });
    };
    let mut sigma_inv_ut = u.transpose();
    for (i, mut row) in sigma_inv_ut.row_iter_mut().enumerate() {
        let sigma = svd.singular_values.get(i).copied().unwrap_or(0.0);
        if sigma > 0.0 {
            row /= sigma;
        } else {
            row.fill(0.0);
        }
    }
    let y_pinv = v_t.transpose() * sigma_inv_ut;
    Ok(DMatrix::from_diagonal(&scale) * y_pinv)
}

/// Orthonormal bases of the kernel and of the row space of `x` (both `ncols × ·`), with the rank
/// decided at relative tolerance `tol` on `x` as given (no equilibration: rows may be scaled by
/// the caller, columns must not, since that would change the kernel).
pub(crate) fn kernel_and_row_space(
    x: &DMatrix<f64>,
    tol: f64,
    what: &str,
) -> Result<(DMatrix<f64>, DMatrix<f64>), LinalgError> {
    let n = x.ncols();
    if n == 0 {
        return Ok((DMatrix::zeros(0, 0), DMatrix::zeros(0, 0)));
    }
    // nalgebra's SVD is thin: pad with zero rows so that Vᵀ is n×n.
    let padded = if x.nrows() < n {
        let mut p = DMatrix::zeros(n, n);
        p.view_mut((0, 0), x.shape()).copy_from(x);
        p
    } else {
        x.clone()
    };
    let svd = svd(&padded, true, what)?;
    let Some(v_t) = svd.v_t.as_ref() else {
        return Err(LinalgError::NoConvergence {
            what: what.to_owned(),
            rows: x.nrows(),
            cols: n,
        });
    };
    let r = count_above(&svd.singular_values, tol);
    let v = v_t.transpose();
    let row_space = v.columns(0, r).into_owned();
    let kernel = v.columns(r, n - r).into_owned();
    Ok((kernel, row_space))
}

/// Indices of a maximal set of linearly independent columns of `x`, chosen greedily from the
/// left (a column is kept when it raises the rank at tolerance `tol`). Selecting these columns
/// is one admissible non-singular `M` of thesis (4-11): `(B̄_d11 … B̄_dr1)·M = (B̄_M 0)`.
///
/// # Errors
/// An SVD failure.
pub fn independent_columns(
    x: &DMatrix<f64>,
    tol: f64,
    what: &str,
) -> Result<Vec<usize>, LinalgError> {
    let mut kept: Vec<usize> = Vec::new();
    for j in 0..x.ncols() {
        let mut candidate = kept.clone();
        candidate.push(j);
        let sub = x.select_columns(candidate.iter());
        if rank(&sub, tol, what)? == candidate.len() {
            kept = candidate;
        }
    }
    Ok(kept)
}

/// `max |a_ij − b_ij|`, or infinity when the shapes differ: the measure of residual checks such
/// as the decoupling condition (3-7) and of the golden tests against the thesis's printed gains.
pub fn max_abs_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    if a.shape() != b.shape() {
        return f64::INFINITY;
    }
    a.iter()
        .zip(b.iter())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rank_survives_bad_scaling() {
        // Columns of very different scale: still rank 2.
        let x = DMatrix::from_row_slice(3, 2, &[1e5, 0.0, 0.0, 1e-7, 1.0, 0.0]);
        assert_eq!(rank(&x, DEFAULT_RANK_TOLERANCE, "x").unwrap(), 2);
        let dependent = DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 2.0, 4.0, 3.0, 6.0]);
        assert_eq!(rank(&dependent, DEFAULT_RANK_TOLERANCE, "x").unwrap(), 1);
        assert_eq!(
            rank(&DMatrix::zeros(3, 0), DEFAULT_RANK_TOLERANCE, "x").unwrap(),
            0
        );
        assert_eq!(
            rank(&DMatrix::zeros(2, 2), DEFAULT_RANK_TOLERANCE, "x").unwrap(),
            0
        );
    }

    #[test]
    fn pinv_matches_normal_equations() {
        let x = DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 0.5, -1.0, 3.0, 0.25]);
        let pinv = full_column_pinv(&x, DEFAULT_RANK_TOLERANCE, "x").unwrap();
        let xtx = x.transpose() * &x;
        let expected = xtx.try_inverse().unwrap() * x.transpose();
        assert!(max_abs_diff(&pinv, &expected) < 1e-12);
        let bad = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]);
        assert!(matches!(
            full_column_pinv(&bad, DEFAULT_RANK_TOLERANCE, "bad"),
            Err(LinalgError::RankDeficient {
                rank: 1,
                cols: 2,
                ..
            })
        ));
    }

    #[test]
    fn kernel_of_wide_matrix() {
        let x = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 0.0]);
        let (k, r) = kernel_and_row_space(&x, DEFAULT_RANK_TOLERANCE, "x").unwrap();
        assert_eq!(k.ncols(), 2);
        assert_eq!(r.ncols(), 1);
        assert!((&x * &k).norm() < 1e-12);
    }

    #[test]
    fn greedy_columns() {
        let x = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 0.0, 1.0, 2.0, 1.0]);
        assert_eq!(
            independent_columns(&x, DEFAULT_RANK_TOLERANCE, "x").unwrap(),
            vec![0, 2]
        );
    }
}
