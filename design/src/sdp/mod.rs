//! LMIs (semidefinite programs) in the notation of control papers, solved with clarabel.
//!
//! # The model
//!
//! * **Variables** ([`LmiProblem::symmetric`], [`LmiProblem::matrix`],
//!   [`LmiProblem::scalar`]): symmetric `n×n` matrices (`P`), full `m×n` matrices (`Y = PL`),
//!   scalars (`γ²`).
//! * **Expressions** ([`Expr`]): affine in the variables, sums of `L·X·R`, `L·Xᵀ·R`,
//!   `x·M` and constants, written with operators; [`he`]`(F) = F + Fᵀ`.
//! * **LMIs** ([`BlockMatrix`]): symmetric block matrices given by their upper blocks (the
//!   `*` entries are the transposes), constrained by [`LmiProblem::negative_definite`]
//!   `F(x) ⪯ −margin·I` or [`LmiProblem::positive_definite`] `F(x) ⪰ margin·I` — the strict
//!   `≺ 0`/`≻ 0` of the theory with an explicit margin — and equalities
//!   [`LmiProblem::equal`].
//! * **Objective**: feasibility, or [`LmiProblem::minimize`] a linear function (`γ²`,
//!   `tr P`).
//!
//! # Translation to clarabel
//!
//! clarabel solves `min ½xᵀPx + qᵀx` subject to `s = b − A·x ∈ K`. Here `P = 0`, `x` stacks
//! the variables' unknowns (the upper triangle of each symmetric variable, column by column;
//! full matrices column-major), and each LMI `G(x) = G₀ + Σ x_k G_k ⪰ 0` becomes a
//! `PSDTriangleConeT(d)` block with `b = svec(G₀)` and `A[:, k] = −svec(G_k)`, where
//! [`svec`](svec::svec) is clarabel's vectorisation (upper triangle by columns, off-diagonal
//! entries × √2; see [`svec`] for where this was checked). Equalities become a `ZeroConeT`.
//!
//! # Verification
//!
//! Every solve is followed by [`LmiProblem::verify`]: each constraint matrix is rebuilt from
//! the expressions and the returned values with nalgebra and its extreme eigenvalue compared
//! with the margin. A solve whose check fails is [`SdpError::VerificationFailed`] whatever
//! clarabel's status.
//!
//! # Scaling
//!
//! [`Scaling`] applies diagonal variable substitutions and constraint congruences (a change
//! of state coordinates) before solving and undoes them afterwards; see [`scaling`].
//!
//! # Example: the bounded-real lemma
//!
//! `‖G‖∞ < γ` for `G(s) = C(sI − A)⁻¹B + D` iff there is `P ≻ 0` with
//! `[AᵀP + PA, PB, Cᵀ; *, −γ²I, Dᵀ; *, *, −I] ≺ 0`:
//!
//! ```
//! use fdid_design::sdp::{BlockMatrix, Expr, LmiProblem, SolveSettings, he};
//! use nalgebra::{DMatrix, dmatrix};
//!
//! let (a, b, c, d) = (dmatrix![-2.0], dmatrix![1.0], dmatrix![1.0], dmatrix![0.0]);
//! let mut lmi = LmiProblem::new();
//! let p = lmi.symmetric("P", 1);
//! let gamma2 = lmi.scalar("γ²");
//! let brl = BlockMatrix::new(&[1, 1, 1])
//!     .block(0, 0, he(p * &a))
//!     .block(0, 1, p * &b)
//!     .block(0, 2, c.transpose())
//!     .block(1, 1, -(gamma2 * &DMatrix::identity(1, 1)))
//!     .block(1, 2, d.transpose())
//!     .block(2, 2, -Expr::identity(1));
//! lmi.negative_definite("bounded real", brl, 1e-6).unwrap();
//! lmi.positive_definite("P ≻ 0", p, 1e-6).unwrap();
//! lmi.minimize(gamma2).unwrap();
//! let solution = lmi.solve(&SolveSettings::default()).unwrap();
//! let gamma = solution.scalar(gamma2).unwrap().sqrt();
//! assert!((gamma - 0.5).abs() < 1e-4); // ‖1/(s + 2)‖∞ = 1/2
//! ```

// The modules in the order of their dependencies: each uses only those above it.
mod conic;
mod expr;
mod lower;
mod outcome;
mod problem;
pub mod scaling;
mod solve;
pub mod svec;
mod verify;

pub use clarabel::solver::SolverStatus;
pub use expr::{BlockMatrix, ConstraintKind, Expr, Var, VarKind, VarValues, he};
pub use outcome::{
    ConstraintCheck, SdpError, Solution, SolveInfo, VerificationReport, VerifyTolerance,
};
pub use problem::{ConstraintId, LmiProblem};
pub use scaling::{Scaling, balancing_scale, balancing_scale_io, half_balancing_scale, stack};
pub use solve::{EarlyStop, SolveSettings};
