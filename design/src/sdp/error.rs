//! Errors of the SDP/LMI layer.

use clarabel::solver::SolverStatus;

use super::solve::Solution;
use super::verify::VerificationReport;

/// Everything that can go wrong while building, solving or checking an LMI problem.
#[derive(Debug, thiserror::Error)]
pub enum SdpError {
    /// Operands or data of the wrong shape.
    #[error("{context}: dimension mismatch: {detail}")]
    Shape {
        /// What was being built (constraint name, function).
        context: String,
        /// Which operand and what was expected.
        detail: String,
    },

    /// A variable handle (or constraint id) of a different problem was used.
    #[error("{context}: variable or constraint belongs to another problem")]
    ForeignVariable {
        /// Where it was used.
        context: String,
    },

    /// A diagonal block of an LMI is not symmetric, so the LMI is not well defined (the PSD
    /// cone only sees the upper triangle).
    #[error(
        "constraint '{constraint}': diagonal block {block} is not symmetric \
         (largest |F − Fᵀ| in its data: {asymmetry:e})"
    )]
    NotSymmetric {
        /// Constraint name.
        constraint: String,
        /// Index of the diagonal block.
        block: usize,
        /// Largest asymmetry found in the block's constant or coefficient matrices.
        asymmetry: f64,
    },

    /// A margin that is negative or not finite.
    #[error("constraint '{constraint}': the margin must be finite and ≥ 0, got {margin}")]
    InvalidMargin {
        /// Constraint name.
        constraint: String,
        /// The margin given.
        margin: f64,
    },

    /// Problem data with NaN or infinite entries.
    #[error("{context}: data contains NaN or infinity")]
    NonFinite {
        /// Where.
        context: String,
    },

    /// A scaling that does not fit the problem (wrong length, zero or non-finite entries,
    /// different left and right factors on a symmetric variable).
    #[error("invalid scaling: {detail}")]
    InvalidScaling {
        /// What is wrong.
        detail: String,
    },

    /// The problem has no decision variables.
    #[error("the problem has no decision variables")]
    Empty,

    /// clarabel rejected the assembled data (should not happen: the builder checks shapes).
    #[error("clarabel rejected the problem data: {0}")]
    Setup(#[from] clarabel::solver::SolverError),

    /// The constraints admit no solution: clarabel found a certificate of primal
    /// infeasibility.
    #[error(
        "infeasible: no values of the decision variables satisfy the constraints \
         (clarabel: {status:?} after {iterations} iterations)"
    )]
    Infeasible {
        /// clarabel's status (`PrimalInfeasible` or `AlmostPrimalInfeasible`).
        status: SolverStatus,
        /// Interior-point iterations.
        iterations: u32,
    },

    /// The objective is unbounded below on the feasible set (certificate of dual
    /// infeasibility).
    #[error(
        "unbounded: the objective has no lower bound on the feasible set \
         (clarabel: {status:?} after {iterations} iterations)"
    )]
    Unbounded {
        /// clarabel's status (`DualInfeasible` or `AlmostDualInfeasible`).
        status: SolverStatus,
        /// Interior-point iterations.
        iterations: u32,
    },

    /// clarabel stopped without converging (iteration or time limit, numerical trouble). The
    /// last iterate, mapped back and verified, is attached for inspection.
    #[error(
        "clarabel stopped without a solution: {:?} after {} iterations; the last iterate {}",
        partial.info.status,
        partial.info.iterations,
        if partial.verification.passed() { "passes verification" } else { "fails verification" }
    )]
    NotSolved {
        /// The last iterate with its solver information and verification report.
        partial: Box<Solution>,
    },

    /// clarabel reported success but the independent f64 check of the constraints, rebuilt
    /// from the returned variable values, failed. The answer must not be used.
    #[error("clarabel reported {status:?} but the independent check failed:\n{report}")]
    VerificationFailed {
        /// clarabel's status.
        status: SolverStatus,
        /// The failing report.
        report: Box<VerificationReport>,
    },
}
