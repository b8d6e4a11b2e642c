//! The estimation engine at run time (thesis chapter 4, section 7.3): one step per sample.
//!
//! - [`observer`]: the discretised fuzzy unknown-input observer (4-4), blended by the T-S
//!   weights, `x̂ = z + Hy`, the fault estimate and the output residual; preallocated, no
//!   allocation per step.
//! - [`compensation`]: compensated command `u_c = u − K_f f̂` (4-22), (4-24) and corrected
//!   measurement `y_c = y − D_f f̂` (4-26), with magnitude and rate limits and the fail-safe
//!   pass-through.
//! - [`alarm`]: per fault channel, threshold, persistence, hysteresis, latching and severity.
//! - [`engine`]: the three for one sample, in order, with the health carried between them.

pub mod alarm;
pub mod compensation;
pub mod engine;
pub mod observer;
