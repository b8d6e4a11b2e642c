//! The 4.8 MW benchmark wind turbine of Odgaard, Stoustrup and Kinnaert (IFAC SAFEPROCESS 2009;
//! IEEE TCST 21(4), 2013), as used in thesis chapter 7.
//!
//! This crate is pure: no I/O beyond parsing text handed to it. It holds
//! - [`params`]: the physical parameters of the benchmark ([`TurbineParams::BENCHMARK`]),
//! - [`aero`]: the aerodynamic torque and power coefficients `C_q(λ, β)`, `C_p(λ, β)`, either the
//!   analytic model shipped with the product or a table a user supplies,
//! - [`linear`]: the state-space form (7-1-7) whose only operating-point dependent entry is `A_11`.
//!
//! Units are SI except pitch angles, which are in degrees as in the benchmark.

pub mod aero;
pub mod linear;
pub mod params;

pub use aero::{AeroModel, AeroTable, AeroTableError, AnalyticAero, CoefficientKind};
pub use linear::LinearModel;
pub use params::TurbineParams;
