//! Decision variables and affine matrix expressions in them.
//!
//! An [`Expr`] is an affine function of the decision variables with a fixed shape `r×c`:
//!
//! ```text
//! F(X₁, …, X_q) = F₀ + Σ_t  L_t · X_{v(t)} · R_t        (or L_t · X_{v(t)}ᵀ · R_t)
//!                    + Σ_s  x_{v(s)} · M_s                 (x scalar variables)
//! ```
//!
//! It is written with ordinary operators: `&a.transpose() * p + p * &a` is `AᵀP + PA`,
//! [`he`]`(p * &a)` is the same thing, `gamma2 * &eye` is `γ²·I`, `-expr`, `2.0 * expr`,
//! `expr - other`. Products of two variables are not affine and do not type-check.
//!
//! Operators cannot return errors, so a dimension mismatch (`L` with the wrong number of
//! columns, adding a 3×3 to a 2×2) is *recorded* in the expression and reported, with the
//! operands' shapes, when the expression is handed to the problem
//! ([`LmiProblem`](super::LmiProblem)): nothing panics on mismatched data.

use std::ops::{Add, Mul, Neg, Sub};

use nalgebra::DMatrix;

/// The kind and shape of a decision variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarKind {
    /// A symmetric `n×n` matrix; `n(n+1)/2` unknowns (its upper triangle, column by column).
    Symmetric {
        /// Side of the matrix.
        n: usize,
    },
    /// A full `rows×cols` matrix; `rows·cols` unknowns (column-major).
    Full {
        /// Number of rows.
        rows: usize,
        /// Number of columns.
        cols: usize,
    },
    /// A scalar (1 unknown). In products with matrices it scales them: `γ · M`.
    Scalar,
}

impl VarKind {
    /// Number of scalar unknowns of a variable of this kind.
    #[must_use]
    pub const fn unknowns(self) -> usize {
        match self {
            Self::Symmetric { n } => n * (n + 1) / 2,
            Self::Full { rows, cols } => rows * cols,
            Self::Scalar => 1,
        }
    }

    /// `(rows, cols)` of the variable's value.
    #[must_use]
    pub const fn shape(self) -> (usize, usize) {
        match self {
            Self::Symmetric { n } => (n, n),
            Self::Full { rows, cols } => (rows, cols),
            Self::Scalar => (1, 1),
        }
    }
}

/// Handle to a decision variable of one [`LmiProblem`](super::LmiProblem); cheap to copy.
///
/// Created by [`LmiProblem::symmetric`](super::LmiProblem::symmetric),
/// [`LmiProblem::matrix`](super::LmiProblem::matrix) and
/// [`LmiProblem::scalar`](super::LmiProblem::scalar). Using a handle with another problem is
/// reported as [`SdpError::ForeignVariable`](super::SdpError::ForeignVariable).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Var {
    pub(crate) problem: u64,
    pub(crate) index: usize,
    pub(crate) kind: VarKind,
}

impl Var {
    /// The variable's kind and shape.
    #[must_use]
    pub const fn kind(self) -> VarKind {
        self.kind
    }

    /// Number of rows of the variable's value.
    #[must_use]
    pub const fn rows(self) -> usize {
        self.kind.shape().0
    }

    /// Number of columns of the variable's value.
    #[must_use]
    pub const fn cols(self) -> usize {
        self.kind.shape().1
    }

    /// The variable as an expression, `X`.
    #[must_use]
    pub fn expr(self) -> Expr {
        Expr::from(self)
    }

    /// The transposed variable, `Xᵀ` (for a symmetric or scalar variable this is `X`).
    #[must_use]
    pub fn t(self) -> Expr {
        Expr::product_transposed(
            &DMatrix::identity(self.cols(), self.cols()),
            self,
            &DMatrix::identity(self.rows(), self.rows()),
        )
    }
}

/// One non-constant term of an [`Expr`].
#[derive(Clone, Debug)]
pub(crate) enum Term {
    /// `left · op(X) · right`, `op(X) = X` or `Xᵀ`; `X` is a matrix (non-scalar) variable.
    Product {
        left: DMatrix<f64>,
        var: Var,
        transposed: bool,
        right: DMatrix<f64>,
    },
    /// `x · matrix`, `x` a scalar variable.
    Scaled { var: Var, matrix: DMatrix<f64> },
}

impl Term {
    pub(crate) const fn var(&self) -> Var {
        match self {
            Self::Product { var, .. } | Self::Scaled { var, .. } => *var,
        }
    }

    fn transpose(self) -> Self {
        match self {
            Self::Product {
                left,
                var,
                transposed,
                right,
            } => Self::Product {
                left: right.transpose(),
                var,
                transposed: !transposed,
                right: left.transpose(),
            },
            Self::Scaled { var, matrix } => Self::Scaled {
                var,
                matrix: matrix.transpose(),
            },
        }
    }

    fn scale(self, factor: f64) -> Self {
        match self {
            Self::Product {
                left,
                var,
                transposed,
                right,
            } => Self::Product {
                left: left * factor,
                var,
                transposed,
                right,
            },
            Self::Scaled { var, matrix } => Self::Scaled {
                var,
                matrix: matrix * factor,
            },
        }
    }

    fn left_mul(self, m: &DMatrix<f64>) -> Self {
        match self {
            Self::Product {
                left,
                var,
                transposed,
                right,
            } => Self::Product {
                left: m * left,
                var,
                transposed,
                right,
            },
            Self::Scaled { var, matrix } => Self::Scaled {
                var,
                matrix: m * matrix,
            },
        }
    }

    fn right_mul(self, m: &DMatrix<f64>) -> Self {
        match self {
            Self::Product {
                left,
                var,
                transposed,
                right,
            } => Self::Product {
                left,
                var,
                transposed,
                right: right * m,
            },
            Self::Scaled { var, matrix } => Self::Scaled {
                var,
                matrix: matrix * m,
            },
        }
    }

    /// Value of the term for the given variable values (`None` if the value is missing or
    /// has the wrong shape).
    pub(crate) fn evaluate(&self, values: &VarValues) -> Option<DMatrix<f64>> {
        match self {
            Self::Product {
                left,
                var,
                transposed,
                right,
            } => {
                let x = values.get(*var)?;
                if x.shape() != var.kind.shape() {
                    return None;
                }
                Some(if *transposed {
                    left * x.transpose() * right
                } else {
                    left * x * right
                })
            }
            Self::Scaled { var, matrix } => {
                let x = values.get(*var)?;
                let x = *x.get(0)?;
                Some(matrix * x)
            }
        }
    }
}

/// An affine matrix expression in the decision variables, of a fixed shape `r×c`:
///
/// ```text
/// F(X₁, …, X_q) = F₀ + Σ_t  L_t · X_{v(t)} · R_t        (or L_t · X_{v(t)}ᵀ · R_t)
///                    + Σ_s  x_{v(s)} · M_s                 (x scalar variables)
/// ```
///
/// Written with ordinary operators: `&a.transpose() * p + p * &a` is `AᵀP + PA`,
/// [`he`]`(p * &a)` is the same thing, `gamma2 * &eye` is `γ²·I`, `-expr`, `2.0 * expr`,
/// `expr - other`, `p.t()` is `Pᵀ`; [`Expr::product`] and [`Expr::product_transposed`] build
/// `L·X·R` and `L·Xᵀ·R` directly. Products of two variables are not affine and do not
/// type-check.
///
/// A dimension mismatch is recorded in the expression (see [`Expr::issues`]) and reported,
/// with the operands' shapes, as [`SdpError::Shape`](super::SdpError::Shape) when the
/// expression is given to an [`LmiProblem`](super::LmiProblem); nothing panics.
#[derive(Clone, Debug)]
pub struct Expr {
    rows: usize,
    cols: usize,
    constant: Option<DMatrix<f64>>,
    terms: Vec<Term>,
    /// Dimension mismatches met while building the expression.
    issues: Vec<String>,
}

impl Expr {
    /// The `rows×cols` zero expression.
    #[must_use]
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            constant: None,
            terms: Vec::new(),
            issues: Vec::new(),
        }
    }

    /// A constant (variable-free) expression.
    #[must_use]
    pub fn constant(m: DMatrix<f64>) -> Self {
        Self {
            rows: m.nrows(),
            cols: m.ncols(),
            constant: Some(m),
            terms: Vec::new(),
            issues: Vec::new(),
        }
    }

    /// The constant `n×n` identity, `I_n`.
    #[must_use]
    pub fn identity(n: usize) -> Self {
        Self::constant(DMatrix::identity(n, n))
    }

    /// `L · X · R` for a matrix variable `X` (`L` is `r×rows(X)`, `R` is `cols(X)×c`; the
    /// result is `r×c`). For a scalar variable `x` this is `x · L · R`.
    #[must_use]
    pub fn product(left: &DMatrix<f64>, var: Var, right: &DMatrix<f64>) -> Self {
        Self::make_product(left, var, false, right)
    }

    /// `L · Xᵀ · R` for a matrix variable `X` (`L` is `r×cols(X)`, `R` is `rows(X)×c`). For a
    /// scalar variable `x` this is `x · L · R`.
    #[must_use]
    pub fn product_transposed(left: &DMatrix<f64>, var: Var, right: &DMatrix<f64>) -> Self {
        Self::make_product(left, var, true, right)
    }

    fn make_product(left: &DMatrix<f64>, var: Var, transposed: bool, right: &DMatrix<f64>) -> Self {
        let (vr, vc) = if transposed {
            (var.cols(), var.rows())
        } else {
            (var.rows(), var.cols())
        };
        let mut out = Self::zeros(left.nrows(), right.ncols());
        if left.ncols() != vr || right.nrows() != vc {
            out.issues.push(format!(
                "L·X{t}·R with L {}×{}, X{t} {vr}×{vc}, R {}×{}",
                left.nrows(),
                left.ncols(),
                right.nrows(),
                right.ncols(),
                t = if transposed { "ᵀ" } else { "" },
            ));
            return out;
        }
        let term = if var.kind == VarKind::Scalar {
            Term::Scaled {
                var,
                matrix: left * right,
            }
        } else {
            Term::Product {
                left: left.clone(),
                var,
                transposed,
                right: right.clone(),
            }
        };
        out.terms.push(term);
        out
    }

    /// `x · M` for a scalar variable `x` (e.g. `γ²·I`). For a matrix variable this records a
    /// shape issue.
    #[must_use]
    pub fn scaled(var: Var, m: &DMatrix<f64>) -> Self {
        let mut out = Self::zeros(m.nrows(), m.ncols());
        if var.kind == VarKind::Scalar {
            out.terms.push(Term::Scaled {
                var,
                matrix: m.clone(),
            });
        } else {
            out.issues.push(format!(
                "x·M needs a scalar variable, got a {}×{} matrix variable",
                var.rows(),
                var.cols()
            ));
        }
        out
    }

    /// `(rows, cols)` of the expression's value.
    #[must_use]
    pub const fn shape(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    /// Dimension mismatches recorded while the expression was built (empty if it is well
    /// formed).
    #[must_use]
    pub fn issues(&self) -> &[String] {
        &self.issues
    }

    pub(crate) const fn constant_part(&self) -> Option<&DMatrix<f64>> {
        self.constant.as_ref()
    }

    pub(crate) fn terms(&self) -> &[Term] {
        &self.terms
    }

    /// `Fᵀ`.
    #[must_use]
    pub fn transpose(self) -> Self {
        Self {
            rows: self.cols,
            cols: self.rows,
            constant: self.constant.map(|c| c.transpose()),
            terms: self.terms.into_iter().map(Term::transpose).collect(),
            issues: self.issues,
        }
    }

    /// `He(F) = F + Fᵀ` (the symmetric part times two); `F` must be square.
    #[must_use]
    pub fn he(self) -> Self {
        let mut out = self.clone() + self.transpose();
        if out.rows != out.cols {
            out.issues.push(format!(
                "He(F) needs a square F, got {}×{}",
                out.rows, out.cols
            ));
        }
        out
    }

    /// `M · F` for a constant matrix `M` (`M` must have `rows(F)` columns).
    #[must_use]
    pub fn left_mul(mut self, m: &DMatrix<f64>) -> Self {
        if m.ncols() != self.rows {
            self.issues.push(format!(
                "M·F with M {}×{}, F {}×{}",
                m.nrows(),
                m.ncols(),
                self.rows,
                self.cols
            ));
            return self;
        }
        self.rows = m.nrows();
        self.constant = self.constant.map(|c| m * c);
        self.terms = self.terms.into_iter().map(|t| t.left_mul(m)).collect();
        self
    }

    /// `F · M` for a constant matrix `M` (`M` must have `cols(F)` rows).
    #[must_use]
    pub fn right_mul(mut self, m: &DMatrix<f64>) -> Self {
        if m.nrows() != self.cols {
            self.issues.push(format!(
                "F·M with F {}×{}, M {}×{}",
                self.rows,
                self.cols,
                m.nrows(),
                m.ncols()
            ));
            return self;
        }
        self.cols = m.ncols();
        self.constant = self.constant.map(|c| c * m);
        self.terms = self.terms.into_iter().map(|t| t.right_mul(m)).collect();
        self
    }

    /// `a · F` for a real number `a`.
    #[must_use]
    pub fn scale(mut self, a: f64) -> Self {
        self.constant = self.constant.map(|c| c * a);
        self.terms = self.terms.into_iter().map(|t| t.scale(a)).collect();
        self
    }

    /// `tr(F) = Σᵢ eᵢᵀ F eᵢ` as a 1×1 expression (for objectives such as `min tr(P)`); `F`
    /// must be square.
    #[must_use]
    pub fn trace(self) -> Self {
        if self.rows != self.cols {
            let mut out = Self::zeros(1, 1);
            out.issues = self.issues;
            out.issues.push(format!(
                "tr(F) needs a square F, got {}×{}",
                self.rows, self.cols
            ));
            return out;
        }
        if !self.issues.is_empty() {
            let mut out = Self::zeros(1, 1);
            out.issues = self.issues;
            return out;
        }
        let n = self.rows;
        let mut out = Self::zeros(1, 1);
        for i in 0..n {
            let e = DMatrix::from_fn(n, 1, |r, _| if r == i { 1.0 } else { 0.0 });
            out = out + self.clone().left_mul(&e.transpose()).right_mul(&e);
        }
        out
    }

    /// Value of the expression for the given variable values, computed directly with
    /// nalgebra (`F₀ + Σ L·X·R + …`). `None` if a value is missing or has the wrong shape,
    /// or if the expression has recorded issues.
    #[must_use]
    pub fn evaluate(&self, values: &VarValues) -> Option<DMatrix<f64>> {
        if !self.issues.is_empty() {
            return None;
        }
        let mut out = self
            .constant
            .clone()
            .unwrap_or_else(|| DMatrix::zeros(self.rows, self.cols));
        for term in &self.terms {
            out += term.evaluate(values)?;
        }
        Some(out)
    }

    /// Largest absolute entry over the constant and every term's value: the scale against
    /// which an equality residual is judged.
    pub(crate) fn magnitude(&self, values: &VarValues) -> Option<f64> {
        let mut scale = self.constant.as_ref().map_or(0.0, DMatrix::amax);
        for term in &self.terms {
            scale = scale.max(term.evaluate(values)?.amax());
        }
        Some(scale)
    }
}

/// `He(F) = F + Fᵀ`, the symmetric helper of LMI papers (`He(PA) = AᵀP + PA`).
#[must_use]
pub fn he(f: impl Into<Expr>) -> Expr {
    f.into().he()
}

impl From<Var> for Expr {
    fn from(var: Var) -> Self {
        Self::product(
            &DMatrix::identity(var.rows(), var.rows()),
            var,
            &DMatrix::identity(var.cols(), var.cols()),
        )
    }
}

impl From<DMatrix<f64>> for Expr {
    fn from(m: DMatrix<f64>) -> Self {
        Self::constant(m)
    }
}

impl From<&DMatrix<f64>> for Expr {
    fn from(m: &DMatrix<f64>) -> Self {
        Self::constant(m.clone())
    }
}

impl Add for Expr {
    type Output = Self;

    fn add(mut self, rhs: Self) -> Self {
        self.issues.extend(rhs.issues);
        if (self.rows, self.cols) != (rhs.rows, rhs.cols) {
            self.issues.push(format!(
                "F + G with F {}×{}, G {}×{}",
                self.rows, self.cols, rhs.rows, rhs.cols
            ));
            return self;
        }
        self.constant = match (self.constant, rhs.constant) {
            (Some(a), Some(b)) => Some(a + b),
            (a, b) => a.or(b),
        };
        self.terms.extend(rhs.terms);
        self
    }
}

impl Sub for Expr {
    type Output = Self;

    fn sub(self, rhs: Self) -> Self {
        self + rhs.scale(-1.0)
    }
}

impl Neg for Expr {
    type Output = Self;

    fn neg(self) -> Self {
        self.scale(-1.0)
    }
}

impl Neg for Var {
    type Output = Expr;

    fn neg(self) -> Expr {
        Expr::from(self).scale(-1.0)
    }
}

impl Add<Var> for Expr {
    type Output = Self;

    fn add(self, rhs: Var) -> Self {
        self + Self::from(rhs)
    }
}

impl Sub<Var> for Expr {
    type Output = Self;

    fn sub(self, rhs: Var) -> Self {
        self - Self::from(rhs)
    }
}

impl Add<Expr> for Var {
    type Output = Expr;

    fn add(self, rhs: Expr) -> Expr {
        Expr::from(self) + rhs
    }
}

impl Sub<Expr> for Var {
    type Output = Expr;

    fn sub(self, rhs: Expr) -> Expr {
        Expr::from(self) - rhs
    }
}

impl Add for Var {
    type Output = Expr;

    fn add(self, rhs: Self) -> Expr {
        Expr::from(self) + Expr::from(rhs)
    }
}

impl Sub for Var {
    type Output = Expr;

    fn sub(self, rhs: Self) -> Expr {
        Expr::from(self) - Expr::from(rhs)
    }
}

impl Mul<Expr> for f64 {
    type Output = Expr;

    fn mul(self, rhs: Expr) -> Expr {
        rhs.scale(self)
    }
}

impl Mul<Var> for f64 {
    type Output = Expr;

    fn mul(self, rhs: Var) -> Expr {
        Expr::from(rhs).scale(self)
    }
}

impl Mul<f64> for Expr {
    type Output = Self;

    fn mul(self, rhs: f64) -> Self {
        self.scale(rhs)
    }
}

impl Mul<&DMatrix<f64>> for Expr {
    type Output = Self;

    fn mul(self, rhs: &DMatrix<f64>) -> Self {
        self.right_mul(rhs)
    }
}

impl Mul<Expr> for &DMatrix<f64> {
    type Output = Expr;

    fn mul(self, rhs: Expr) -> Expr {
        rhs.left_mul(self)
    }
}

/// `X · M` (matrix variable) or `x · M` (scalar variable).
impl Mul<&DMatrix<f64>> for Var {
    type Output = Expr;

    fn mul(self, rhs: &DMatrix<f64>) -> Expr {
        if self.kind == VarKind::Scalar {
            Expr::scaled(self, rhs)
        } else {
            Expr::product(&DMatrix::identity(self.rows(), self.rows()), self, rhs)
        }
    }
}

/// `M · X` (matrix variable) or `x · M` (scalar variable).
impl Mul<Var> for &DMatrix<f64> {
    type Output = Expr;

    fn mul(self, rhs: Var) -> Expr {
        if rhs.kind == VarKind::Scalar {
            Expr::scaled(rhs, self)
        } else {
            Expr::product(self, rhs, &DMatrix::identity(rhs.cols(), rhs.cols()))
        }
    }
}

/// A symmetric block matrix whose blocks are [`Expr`]s: the usual way an LMI is written.
///
/// The caller gives the block sizes and the blocks on and above the diagonal; the blocks below
/// are their transposes (the `*` of LMI papers), blocks not given are zero. Diagonal blocks
/// must be symmetric (checked when the LMI is added to a problem).
///
/// ```
/// use fdid_design::sdp::{BlockMatrix, Expr, LmiProblem, he};
/// use nalgebra::{DMatrix, dmatrix};
///
/// let a = dmatrix![-1.0, 2.0; 0.0, -3.0];
/// let b = dmatrix![0.0; 1.0];
/// let c = dmatrix![1.0, 0.0];
/// let mut lmi = LmiProblem::new();
/// let p = lmi.symmetric("P", 2);
/// let g = lmi.scalar("gamma2");
/// // [AᵀP + PA, PB, Cᵀ; *, −γ²I, 0; *, *, −I]
/// let brl = BlockMatrix::new(&[2, 1, 1])
///     .block(0, 0, he(p * &a))
///     .block(0, 1, p * &b)
///     .block(0, 2, c.transpose())
///     .block(1, 1, -(g * &DMatrix::identity(1, 1)))
///     .block(2, 2, -Expr::identity(1));
/// lmi.negative_definite("bounded real", brl, 1e-6).unwrap();
/// ```
#[derive(Clone, Debug)]
pub struct BlockMatrix {
    sizes: Vec<usize>,
    /// Upper-triangle blocks `(i, j, F_ij)`, `i ≤ j`.
    blocks: Vec<(usize, usize, Expr)>,
    issues: Vec<String>,
}

impl BlockMatrix {
    /// An all-zero symmetric block matrix with diagonal blocks of the given sizes.
    #[must_use]
    pub fn new(sizes: &[usize]) -> Self {
        Self {
            sizes: sizes.to_vec(),
            blocks: Vec::new(),
            issues: Vec::new(),
        }
    }

    /// Sets block `(row, col)`, `row ≤ col`, to `f` (`sizes[row]×sizes[col]`); block
    /// `(col, row)` becomes `fᵀ`. Lower-triangle positions, repeated positions and wrong
    /// shapes are recorded and reported when the LMI is added to a problem.
    #[must_use]
    pub fn block(mut self, row: usize, col: usize, f: impl Into<Expr>) -> Self {
        let f = f.into();
        let (Some(&r), Some(&c)) = (self.sizes.get(row), self.sizes.get(col)) else {
            self.issues.push(format!(
                "block ({row}, {col}) is outside a {}×{} block matrix",
                self.sizes.len(),
                self.sizes.len()
            ));
            return self;
        };
        if row > col {
            self.issues.push(format!(
                "block ({row}, {col}) is below the diagonal; give ({col}, {row}) instead"
            ));
        } else if self.blocks.iter().any(|(i, j, _)| (*i, *j) == (row, col)) {
            self.issues
                .push(format!("block ({row}, {col}) is given twice"));
        } else if f.shape() != (r, c) {
            self.issues.push(format!(
                "block ({row}, {col}) must be {r}×{c}, got {}×{}",
                f.shape().0,
                f.shape().1
            ));
        } else {
            for issue in f.issues() {
                self.issues.push(format!("block ({row}, {col}): {issue}"));
            }
            self.blocks.push((row, col, f));
        }
        self
    }

    /// Block sizes (rows of each block row).
    #[must_use]
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Side of the whole matrix, `Σ sizes`.
    #[must_use]
    pub fn dim(&self) -> usize {
        self.sizes.iter().sum()
    }

    /// Row offset of each block row.
    #[must_use]
    pub fn offsets(&self) -> Vec<usize> {
        self.sizes
            .iter()
            .scan(0, |acc, &s| {
                let o = *acc;
                *acc += s;
                Some(o)
            })
            .collect()
    }

    /// Issues recorded while building (empty if well formed).
    #[must_use]
    pub fn issues(&self) -> &[String] {
        &self.issues
    }

    /// The given upper-triangle blocks `(row, col, F_row,col)`.
    pub(crate) fn upper_blocks(&self) -> &[(usize, usize, Expr)] {
        &self.blocks
    }

    /// The full symmetric matrix for the given variable values (upper blocks as evaluated,
    /// lower blocks their transposes). `None` if a value is missing.
    #[must_use]
    pub fn evaluate(&self, values: &VarValues) -> Option<DMatrix<f64>> {
        let offsets = self.offsets();
        let n = self.dim();
        let mut out = DMatrix::zeros(n, n);
        for (i, j, f) in &self.blocks {
            let v = f.evaluate(values)?;
            let (oi, oj) = (*offsets.get(*i)?, *offsets.get(*j)?);
            out.view_mut((oi, oj), v.shape()).copy_from(&v);
            if i != j {
                out.view_mut((oj, oi), (v.ncols(), v.nrows()))
                    .copy_from(&v.transpose());
            }
        }
        Some(out)
    }
}

impl From<Expr> for BlockMatrix {
    /// A single square block.
    fn from(f: Expr) -> Self {
        let (r, c) = f.shape();
        let mut out = Self::new(&[r]);
        if r != c {
            out.issues.extend(f.issues().iter().cloned());
            out.issues
                .push(format!("an LMI matrix must be square, got {r}×{c}"));
            return out;
        }
        out.block(0, 0, f)
    }
}

impl From<Var> for BlockMatrix {
    fn from(v: Var) -> Self {
        Self::from(Expr::from(v))
    }
}

/// The kind of a constraint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConstraintKind {
    /// `F(x) ⪯ −margin·I` (strict `F ≺ 0` with an explicit margin).
    NegativeDefinite,
    /// `F(x) ⪰ margin·I` (strict `F ≻ 0` with an explicit margin).
    PositiveDefinite,
    /// `F(x) = G(x)`, entry by entry.
    Equality,
}

/// One value (a matrix; scalars are 1×1) per decision variable of one problem, in the
/// variables' declaration order. Returned inside a [`Solution`](super::Solution); can also be
/// built by hand (e.g. from a stored design) and checked with
/// [`LmiProblem::verify`](super::LmiProblem::verify).
#[derive(Clone, Debug, PartialEq)]
pub struct VarValues {
    pub(crate) problem: u64,
    pub(crate) values: Vec<DMatrix<f64>>,
}

impl VarValues {
    /// The value of `var`, if it belongs to this problem.
    #[must_use]
    pub fn get(&self, var: Var) -> Option<&DMatrix<f64>> {
        if var.problem != self.problem {
            return None;
        }
        self.values.get(var.index)
    }

    /// All values, in declaration order.
    #[must_use]
    pub fn as_slice(&self) -> &[DMatrix<f64>] {
        &self.values
    }
}
