//! Vectorisation of symmetric matrices in clarabel's PSD-cone convention.
//!
//! clarabel's `PSDTriangleConeT(n)` constrains a slice `s` of length `n(n+1)/2` that holds the
//! **upper triangle of an n×n symmetric matrix, column by column, with every off-diagonal entry
//! multiplied by √2**:
//!
//! ```text
//!         ⎡ s0     s1/√2  s3/√2 ⎤
//! S   =   ⎢ s1/√2  s2     s4/√2 ⎥      svec(S) = [S00, √2·S01, S11, √2·S02, √2·S12, S22]
//!         ⎣ s3/√2  s4/√2  s5    ⎦
//! ```
//!
//! Checked against clarabel 0.11.1: `src/algebra/dense/matrix_math.rs` (`svec_to_mat` and
//! `mat_to_svec`, which the cone itself uses in `src/solver/core/cones/psdtrianglecone.rs`),
//! `src/algebra/scalarmath.rs` (`triangular_index`, `coord_to_upper_triangular_index`) and the
//! example `examples/rust/example_sdp.rs` (whose `A` has `−√2` on the off-diagonal slots).
//! With the √2 factors the map is an isometry: `⟨A, B⟩ = tr(AB) = svec(A)·svec(B)` for
//! symmetric `A`, `B`, which is what makes the dual cone of the vectorised PSD cone the
//! vectorised PSD cone again.

use nalgebra::{DMatrix, DVector};

use super::outcome::SdpError;

/// √2, the factor on off-diagonal entries.
const SQRT_2: f64 = std::f64::consts::SQRT_2;

/// Length of `svec` of an n×n symmetric matrix: the triangular number `n(n+1)/2`.
#[must_use]
pub const fn svec_len(n: usize) -> usize {
    n * (n + 1) / 2
}

/// The side `n` of the symmetric matrix whose `svec` has length `len`, if `len` is a
/// triangular number.
#[must_use]
pub fn svec_side(len: usize) -> Option<usize> {
    // n ≈ (√(8 len + 1) − 1)/2; correct the float estimate by checking the neighbours.
    let estimate = (((8 * len + 1) as f64).sqrt() as usize).saturating_sub(1) / 2;
    (estimate.saturating_sub(1)..=estimate + 1).find(|&n| svec_len(n) == len)
}

/// Position in `svec` of entry `(row, col)` of a symmetric matrix; `(row, col)` and
/// `(col, row)` map to the same position (upper triangle, column by column:
/// `col(col+1)/2 + row` for `row ≤ col`).
#[must_use]
pub const fn svec_index(row: usize, col: usize) -> usize {
    let (r, c) = if row <= col { (row, col) } else { (col, row) };
    c * (c + 1) / 2 + r
}

/// The upper-triangle coordinate `(row, col)`, `row ≤ col`, stored at position `index` of
/// `svec`; the inverse of [`svec_index`].
#[must_use]
pub fn svec_coord(index: usize) -> (usize, usize) {
    // Largest col with col(col+1)/2 ≤ index.
    let mut col = ((((8 * index + 1) as f64).sqrt() as usize).saturating_sub(1)) / 2;
    while svec_len(col + 1) <= index {
        col += 1;
    }
    while col > 0 && svec_len(col) > index {
        col -= 1;
    }
    (index - svec_len(col), col)
}

/// Factor applied to entry `(row, col)` when it is written into `svec`: 1 on the diagonal,
/// √2 off it.
#[must_use]
pub fn svec_scale(row: usize, col: usize) -> f64 {
    if row == col { 1.0 } else { SQRT_2 }
}

/// `svec(M)`: the upper triangle of the square matrix `m`, column by column, off-diagonal
/// entries × √2. The off-diagonal value used is the mean of `m[(r, c)]` and `m[(c, r)]`, so
/// `svec(M) = svec((M + Mᵀ)/2)` (as in clarabel's `mat_to_svec`).
///
/// # Errors
/// [`SdpError::Shape`] if `m` is not square.
pub fn svec(m: &DMatrix<f64>) -> Result<DVector<f64>, SdpError> {
    let n = m.nrows();
    if m.ncols() != n {
        return Err(SdpError::Shape {
            context: "svec".into(),
            detail: format!("matrix must be square, got {}×{}", n, m.ncols()),
        });
    }
    let mut out = DVector::zeros(svec_len(n));
    for col in 0..n {
        for row in 0..=col {
            out[svec_index(row, col)] = if row == col {
                m[(row, col)]
            } else {
                SQRT_2 * 0.5 * (m[(row, col)] + m[(col, row)])
            };
        }
    }
    Ok(out)
}

/// `smat(v)`: the symmetric matrix whose `svec` is `v` (inverse of [`svec`] on symmetric
/// matrices).
///
/// # Errors
/// [`SdpError::Shape`] if `v.len()` is not a triangular number `n(n+1)/2`.
pub fn smat(v: &[f64]) -> Result<DMatrix<f64>, SdpError> {
    let Some(n) = svec_side(v.len()) else {
        return Err(SdpError::Shape {
            context: "smat".into(),
            detail: format!("length {} is not a triangular number n(n+1)/2", v.len()),
        });
    };
    let mut m = DMatrix::zeros(n, n);
    for (index, &value) in v.iter().enumerate() {
        let (row, col) = svec_coord(index);
        let entry = value / svec_scale(row, col);
        m[(row, col)] = entry;
        m[(col, row)] = entry;
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn symmetric(n: usize, seed: u64) -> DMatrix<f64> {
        // Small deterministic pseudo-random generator (no rand dependency needed here).
        let mut state = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let m = DMatrix::from_fn(n, n, |_, _| next());
        (&m + m.transpose()) * 0.5
    }

    #[test]
    fn lengths_and_sides() {
        assert_eq!(svec_len(0), 0);
        assert_eq!(svec_len(1), 1);
        assert_eq!(svec_len(3), 6);
        assert_eq!(svec_len(20), 210);
        for n in 0..200 {
            assert_eq!(svec_side(svec_len(n)), Some(n));
        }
        assert_eq!(svec_side(2), None);
        assert_eq!(svec_side(7), None);
    }

    #[test]
    fn index_and_coord_are_inverse() {
        let mut expected = 0;
        for col in 0..40 {
            for row in 0..=col {
                assert_eq!(svec_index(row, col), expected);
                assert_eq!(svec_index(col, row), expected);
                assert_eq!(svec_coord(expected), (row, col));
                expected += 1;
            }
        }
    }

    #[test]
    fn hand_written_3x3_ordering() {
        #[rustfmt::skip]
        let m = DMatrix::from_row_slice(3, 3, &[
            1.0, 2.0, 4.0,
            2.0, 3.0, 5.0,
            4.0, 5.0, 6.0,
        ]);
        let r = SQRT_2;
        let expected = [1.0, r * 2.0, 3.0, r * 4.0, r * 5.0, 6.0];
        let v = svec(&m).unwrap();
        assert_eq!(v.len(), 6);
        for (got, want) in v.iter().zip(expected) {
            assert!((got - want).abs() < 1e-15, "{v:?}");
        }
        assert_eq!(svec_coord(3), (0, 2));
        assert_eq!(svec_coord(4), (1, 2));
    }

    #[test]
    fn same_convention_as_clarabel_example() {
        // clarabel's examples/rust/example_sdp.rs imposes s = −A x ∈ PSD with
        // A = −diag(1, √2, 1, √2, √2, 1): x must be the *unscaled* upper triangle, i.e.
        // s = svec(X) with X = [x0 x1 x3; x1 x2 x4; x3 x4 x5].
        let x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let r = SQRT_2;
        let a_diag = [1.0, r, 1.0, r, r, 1.0];
        let s: Vec<f64> = x.iter().zip(a_diag).map(|(xi, ai)| xi * ai).collect();
        let m = smat(&s).unwrap();
        #[rustfmt::skip]
        let expected = DMatrix::from_row_slice(3, 3, &[
            1.0, 2.0, 4.0,
            2.0, 3.0, 5.0,
            4.0, 5.0, 6.0,
        ]);
        assert!((m - expected).abs().max() < 1e-15);
    }

    #[test]
    fn round_trip() {
        for n in [1, 2, 3, 5, 8] {
            let m = symmetric(n, n as u64);
            let back = smat(svec(&m).unwrap().as_slice()).unwrap();
            assert!((&back - &m).abs().max() < 1e-15, "n = {n}");
        }
    }

    #[test]
    fn svec_symmetrises() {
        let m = DMatrix::from_row_slice(2, 2, &[1.0, 4.0, 0.0, 2.0]);
        let v = svec(&m).unwrap();
        assert!((v[1] - SQRT_2 * 2.0).abs() < 1e-15);
    }

    #[test]
    fn inner_product_is_preserved() {
        for n in [1, 2, 3, 6, 10] {
            let a = symmetric(n, 10 + n as u64);
            let b = symmetric(n, 20 + n as u64);
            let trace = (&a * &b).trace();
            let dot = svec(&a).unwrap().dot(&svec(&b).unwrap());
            assert!((trace - dot).abs() < 1e-12 * (1.0 + trace.abs()), "n = {n}");
        }
    }

    #[test]
    fn rejects_bad_shapes() {
        assert!(matches!(
            svec(&DMatrix::zeros(2, 3)),
            Err(SdpError::Shape { .. })
        ));
        assert!(matches!(smat(&[1.0, 2.0]), Err(SdpError::Shape { .. })));
    }
}
