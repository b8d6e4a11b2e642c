//! Pure estimation mathematics for the fault-monitoring daemon, after Liu 2017 (the thesis in
//! `shared/seed/thesis.md`): simultaneous state and fault estimation with an unknown-input
//! observer (UIO) on the augmented state `x̄ = [x; ḟ; f]`, with the unknown inputs split into a
//! decoupled part `d_1` and an attenuated part `d_2`.
//!
//! No tokio, no sockets, no LAPACK; the only file access is [`Model::load`].
//!
//! # What is here
//!
//! - [`model`]: the plant description, read from TOML (format and examples in `MODELS.md`;
//!   thesis examples in the workspace's `examples/`): `A, B, C, D`, faults (`B_f`, `D_f`, built
//!   from actuator/sensor fault lists or given), unknown inputs `B_d1`, `B_d2`, `D_d`, and the
//!   class: linear (3-1), Lipschitz (3-23), quadratic inner-bounded (5-3-1), stochastic
//!   (`W`, `G`), Takagi-Sugeno fuzzy (4-1) with premises, grid and triangular memberships.
//!   Validation reports every problem with file, line, matrix and sizes.
//! - [`augmented`]: the augmented system (3-3)/(4-3)/(5-3-4): `Ā`, `B̄`, `C̄ = [C 0 D_f]`,
//!   `B̄_d1`, `B̄_d2`, `W̄`, per rule.
//! - [`gains`]: `H*` (3-12), `B̄_M` and the general `H` (4-11)/(4-12) with theorem 4.1's `F`,
//!   `G`, `Q`; `T = I − HC̄` (3-9), `Ā_1 = TĀ`; given `K_1` from an LMI, `R` (3-8)/(4-7) and
//!   `K_2 = RH` (3-10)/(4-9), per rule.
//! - [`analysis`]: the existence conditions of theorem 3.1.1 and assumptions 4.1.1–4.1.3, each
//!   with its verdict and the ranks behind it, and the reduced system pencil of condition (iii)
//!   whose generalised eigenvalues the LAPACK-linked design crate computes.
//! - [`linalg`]: SVD-based rank decisions (relative tolerance [`linalg::DEFAULT_RANK_TOLERANCE`]
//!   after row/column equilibration), full-column-rank pseudo-inverses, kernels.
//! - [`discrete`]: the exact zero-order-hold discretisation of the observer and of its error
//!   dynamics at the daemon's sample time `Ts` (per rule `Φ_i = e^{R_iTs}`, `Γ_i`).
//! - [`gains_file`]: the versioned gains file the design tool writes and the daemon loads (text
//!   in and out; no file access).
//! - [`runtime`]: what runs per sample, allocation-free:
//!   [`runtime::observer::RuntimeObserver`] (built once from a model and its discretised gains,
//!   it steps the fuzzy unknown-input observer (4-4): the T-S weights of
//!   [`model::Fuzzy::weights_into`], `x̂ = z + Hy`, the fault estimate `f̂`, the output residual,
//!   `z_{k+1} = Σ h_i(Φ_i z_k + Γ_i[u_k; y_k])`, refusing non-finite inputs and divergence
//!   without touching its state), the signal compensation of section 4.2 with its fail-safe
//!   ([`runtime::compensation`]), the alarms ([`runtime::alarm`]) and the engine that runs the
//!   three in order ([`runtime::engine`]).
//! - [`diagnosis`]: the bank of residual generators beside the observer, for every benchmark
//!   sensor, the pitch actuators and the converter: residuals exact on the benchmark plant,
//!   CUSUM tests with a stated false-alarm bound, isolation to one component, fault class and
//!   size; allocation-free per sample (design and figures: `DIAGNOSIS.md`).
//!
//! The LMI design itself ((3-15), (3-29), (3-42), (4-13), (5-4-15), (6-1-21)) and the
//! wind-turbine T-S model built from the turbine's aerodynamics are in the LAPACK-linked design
//! crate (`fdid-design`) built on this one, which also finishes condition (iii) from the
//! pencils of [`analysis`].

pub mod analysis;
pub mod augmented;
pub mod diagnosis;
pub mod discrete;
pub mod gains;
pub mod gains_file;
pub mod linalg;
pub mod model;
pub mod runtime;

pub use analysis::{
    Condition, ConditionId, Existence, Verdict, ZeroPencil, analyse, system_pencil,
};
pub use augmented::{AugmentError, Augmented, AugmentedRule};
pub use gains::{DecouplingBasis, FixedGains, GainError, ObserverGains, RuleGains, h_star};
pub use model::{Fault, FaultKind, Fuzzy, LocalModel, Model, ModelError, Nonlinearity, Premise};
