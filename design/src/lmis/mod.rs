//! The observer-design LMIs of the thesis (Liu 2017), each solved with clarabel's PSD cone
//! through [`crate::sdp`], and the completion of existence condition (iii).
//!
//! # Entry points
//!
//! * [`design`]: picks the LMI from the model's nonlinearity class (see the table), solves it
//!   and returns the observer gains, the Lyapunov matrix, the achieved `γ` and an independent
//!   [`Verification`].
//! * [`design_3_15`], [`design_3_29`], [`design_3_42`], [`design_4_13`],
//!   [`design_5_3_14`], [`design_5_4_15`], [`design_6_1_21`] (with
//!   [`design_controller_6_1_41`] for `K`): one LMI each.
//! * [`verify_gains`]: given gains (e.g. the thesis's printed ones), searches a Lyapunov
//!   certificate `P` for the same LMI with `K_1` fixed; an error if there is none or if some
//!   `R_i` is not Hurwitz.
//! * [`existence`]: the existence conditions of [`estimation::analysis`] with condition (iii)
//!   (assumption 4.1.3 for T-S models) decided from the eigenvalues of the reduced pencil.
//!
//! | class (model file) | LMI | function |
//! |---|---|---|
//! | `linear`, no `D_d` | (3-15) | [`design_3_15`] |
//! | `linear` with `D_d` | (3-42) with `θ = 0` and the Lipschitz column dropped | [`design_3_42`] |
//! | `lipschitz`, no `D_d` | (3-29) | [`design_3_29`] |
//! | `lipschitz` with `D_d` | (3-42) | [`design_3_42`] |
//! | `ts_fuzzy` | (4-13), sign of the (1,4) block corrected | [`design_4_13`] |
//! | one rule, stochastic (`W`, `G`), quadratic inner-bounded or linear drift | (5-3-14) | [`design_5_3_14`] |
//! | `quadratic_inner_bounded` without Brownian terms | (5-3-14) needs `W`: refused | — |
//! | `ts_fuzzy` + stochastic | (5-4-15), (1,2) block corrected | [`design_5_4_15`] |
//! | stochastic, with a state feedback `K` (not dispatched: needs `K`, `β`) | (6-1-21)+(6-1-22); `K` from (6-1-41)–(6-1-43) | [`design_6_1_21`], [`design_controller_6_1_41`] |
//! | section 6.4 sliding-mode T-S observer (not dispatched: needs `σ`, `γ`, `γ₁`) | theorem 6.4.3: (6-4-42), (6-4-43), (6-4-52) | [`design_6_4_sliding`] |
//!
//! # Common conventions
//!
//! * Strict inequalities `≺ 0` are imposed as `⪯ −margin·I` ([`DesignOptions::margin`]); with
//!   [`DesignOptions::scale`] the margin applies to the state-scaled matrix (see
//!   [`crate::sdp::scaling`]).
//! * The decay rate `α` adds `2αP` to the (1,1) block (lemma 6.1.1's vertical strip
//!   `Re λ(R_i) < −α`); the disk region adds, per rule, the LMI
//!   `[−ρP, P(R_i − cI); *, −ρP] ≺ 0` (all eigenvalues of `R_i` in `|s − c| < ρ`), with the same
//!   `P` as the performance LMI.
//! * After every solve the LMIs are rebuilt in f64 from the returned values and checked
//!   (`P ≻ 0`, every LMI `≺ 0`, worst eigenvalue reported), and every `R_i` must be Hurwitz (and
//!   satisfy the requested region); a failed check is [`DesignError::Verification`].
//! * [`Gamma::Minimize`]: `min γ²` first, stopped once clarabel's relative duality gap is below
//!   10⁻³ ([`crate::sdp::EarlyStop`]; the iterate is verified like any answer), with bisection
//!   on `γ` by feasibility problems when that answer fails verification or clarabel stops
//!   without one; then `γ_min` is confirmed by a feasibility problem at `0.999·γ_min` (a
//!   certificate of infeasibility bounds the optimum, [`Design::gamma_infeasible`]; a feasible
//!   point there means the minimiser stopped early, and the search goes on downwards by
//!   feasibility problems); then the design is re-solved as a feasibility problem at
//!   `1.01·γ_min` (if that fails, the verified design found at `γ_min` is returned).
//!   [`Design::gamma_min`] holds the minimum found, [`Design::gamma`] the certified level. The
//!   optimum itself drives `P` towards singularity and gives badly conditioned gains. With `N`
//!   free the re-solve keeps the minimiser's `N` (`H` fixed: a smaller SDP), and solves for
//!   `N` again only if that fails.
//! * State scaling ([`DesignOptions::scale`]) is applied to (3-15), (3-29), (3-42), (4-13)
//!   ([`state_scaling`]: half balancing of `Σ|TĀ_i|`) and to (6-1-21)/(6-1-22) (the same
//!   balancing, fault states sized to unit gain into the plant, and the Lyapunov level set
//!   by the plant's output Gramian; see `joint_scaling` in `controller.rs`); the chapter-5
//!   stochastic LMIs are solved unscaled (verified all the same).
//! * With `N` free, `N = N'Uᵀ` where `G = UUᵀ` ([`projector_range`]): `Z = PN'` has only the
//!   columns that reach the LMI.
//! * Failures are typed: [`DesignError::Infeasible`] only with clarabel's certificate of
//!   infeasibility; a stop without an answer (iteration limit, numerical error) is
//!   [`DesignError::NotSolved`].

mod controller;
mod drivetrain;
mod existence;
mod observer;
mod stochastic;

use std::fmt;

use estimation::gains::ObserverGains;
use estimation::model::{Model, Nonlinearity};
use nalgebra::DMatrix;

use crate::sdp::{SdpError, SolveInfo};

pub use controller::{
    ControllerDesign, PoleRegion, SlidingModeDesign, SlidingParams, design_6_1_21,
    design_6_4_sliding, design_controller_6_1_41, verify_6_1_21,
};
pub use drivetrain::{
    THESIS_7_4_B_D, THESIS_7_4_GAMMAS, THESIS_7_4_W, drivetrain_7_4_1, drivetrain_7_4_model,
    drivetrain_7_4_toml,
};
pub use existence::{ZeroVerdict, existence, pencil_zeros};
pub use observer::{
    design_3_15, design_3_29, design_3_42, design_4_13, projector_range, state_scaling,
    verify_gains,
};
pub use stochastic::{design_5_3_14, design_5_4_15};

/// How the attenuation level `γ` (the thesis's `r` in chapter 3, `γ` in chapter 4) is set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gamma {
    /// A given `γ > 0`: a feasibility problem with the constant blocks `−γ²I`.
    Fixed(f64),
    /// `γ²` is a decision variable and is minimised.
    Minimize,
}

/// A disk pole region `|s − centre| < radius` for the eigenvalues of every `R_i` [1/s].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disk {
    /// Centre on the real axis [1/s] (negative for a region in the left half-plane).
    pub centre: f64,
    /// Radius [1/s], `> 0`.
    pub radius: f64,
}

/// Class-specific design parameters (those the thesis fixes before solving), with the
/// thesis's defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClassParams {
    /// `ε > 0` of (3-29)/(3-42) (lemma 3.2.1's free scalar). Default 50 (section 3.3.2).
    pub epsilon: f64,
    /// Override of the Lipschitz constant `θ` of (3-24); `None` takes the model's.
    pub theta: Option<f64>,
    /// `γ_1` of (6-1-21) (attenuation of `d_1`), scaled by [`DesignOptions::gamma`] there.
    /// Default 10 (the thesis's section 6.3 example).
    pub gamma1: f64,
    /// `γ_2` of (6-1-21) (attenuation of `d_2`). Default 20.
    pub gamma2: f64,
}

impl Default for ClassParams {
    fn default() -> Self {
        Self {
            epsilon: 50.0,
            theta: None,
            gamma1: 10.0,
            gamma2: 20.0,
        }
    }
}

/// Options of a design.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DesignOptions {
    /// Fixed `γ` or minimisation of `γ²`.
    pub gamma: Gamma,
    /// Minimum decay rate `α ≥ 0` [1/s]: `Re λ(R_i) < −α` (adds `2αP` to the (1,1) block).
    pub decay_rate: Option<f64>,
    /// Disk pole region for every `R_i`.
    pub disk: Option<Disk>,
    /// Margin of the strict inequalities (`F ⪯ −margin·I`, `P ⪰ margin·I`). Default 1e-6.
    pub margin: f64,
    /// Use the general `H` of (4-12) with `N = P⁻¹Z` a decision variable (through `Z`);
    /// otherwise `H = H*` of (3-12).
    pub free_n: bool,
    /// Scale the states before solving (diagonal balancing of `Σ|TĀ_i|`, see
    /// [`crate::sdp::scaling`]); the answer is verified on the unscaled data.
    pub scale: bool,
    /// Let T-S rules whose LMI data coincide share one LMI (solved once, verified per rule;
    /// see `coinciding_rules` in `observer.rs`). Default `true`; `false` solves every rule's
    /// LMI (same answer, slower).
    pub merge_rules: bool,
    /// Class parameters (`ε`, `θ`, …).
    pub extra: ClassParams,
}

impl Default for DesignOptions {
    fn default() -> Self {
        Self {
            gamma: Gamma::Minimize,
            decay_rate: None,
            disk: None,
            margin: 1e-6,
            free_n: false,
            scale: true,
            merge_rules: true,
            extra: ClassParams::default(),
        }
    }
}

/// Which LMI a design solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// (3-15), theorem 3.1.2: linear system, process disturbance `d_2`.
    Linear3_15,
    /// (3-29), theorem 3.2.1: Lipschitz system, process disturbance `d_2`.
    Lipschitz3_29,
    /// (3-42), theorem 3.3.1: Lipschitz (or, with `θ = 0`, linear) system with sensor noise
    /// `D_d d_s`.
    SensorNoise3_42,
    /// (4-13), theorem 4.1: T-S fuzzy system.
    TsFuzzy4_13,
    /// (5-3-14), theorems 5.3.1/5.3.2: stochastic quadratic inner-bounded (or linear) system.
    StochasticQib5_3_14,
    /// (5-4-15), theorem 5.4.1: stochastic T-S fuzzy system.
    StochasticTs5_4_15,
    /// (6-1-21)+(6-1-22), theorem 6.1.1: joint observer-controller, stochastic linear system.
    JointStochastic6_1_21,
    /// Theorem 6.4.3: sliding-mode T-S stochastic observer with state feedback.
    SlidingMode6_4,
}

impl Method {
    /// A label naming the equation, e.g. `"(4-13) T-S fuzzy"`.
    #[must_use]
    pub const fn label(self) -> &'static str {
        match self {
            Self::Linear3_15 => "(3-15) linear",
            Self::Lipschitz3_29 => "(3-29) Lipschitz",
            Self::SensorNoise3_42 => "(3-42) Lipschitz with sensor noise",
            Self::TsFuzzy4_13 => "(4-13) T-S fuzzy",
            Self::StochasticQib5_3_14 => "(5-3-14) stochastic quadratic inner-bounded",
            Self::StochasticTs5_4_15 => "(5-4-15) stochastic T-S fuzzy",
            Self::JointStochastic6_1_21 => "(6-1-21)+(6-1-22) joint observer-controller",
            Self::SlidingMode6_4 => "(6-4-42)+(6-4-43)+(6-4-52) sliding-mode T-S",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

/// The independent check of one LMI.
#[derive(Clone, Debug, PartialEq)]
pub struct LmiCheck {
    /// The constraint's name (e.g. `"(4-13) rule 2"`).
    pub name: String,
    /// Its side.
    pub dim: usize,
    /// Whether it is a `≺ 0` constraint (else `≻ 0`, e.g. `P ≻ 0`).
    pub negative: bool,
    /// Worst eigenvalue of the matrix the margin applies to (`λ_max` for `≺ 0`, `λ_min` for
    /// `≻ 0`; of the scaled matrix when the problem was scaled).
    pub worst: f64,
    /// The same for the unscaled matrix (equals `worst` without scaling).
    pub worst_unscaled: f64,
    /// Whether it passed.
    pub passed: bool,
}

/// The independent verification of a design.
#[derive(Clone, Debug, PartialEq)]
pub struct Verification {
    /// Every LMI (including `P ≻ 0` and the disk LMIs).
    pub lmis: Vec<LmiCheck>,
    /// `λ_min(P)` of the unscaled `P`.
    pub p_min_eigenvalue: f64,
    /// Per rule, `max Re λ(R_i)` [1/s].
    pub max_re_r: Vec<f64>,
    /// Per rule, the eigenvalues of `R_i` as `(re, im)` [1/s].
    pub r_eigenvalues: Vec<Vec<(f64, f64)>>,
    /// Whether everything passed (LMIs, `P ≻ 0`, `R_i` Hurwitz, requested region).
    pub passed: bool,
    /// What failed, in words (empty when `passed`).
    pub failures: Vec<String>,
}

impl Verification {
    /// The largest `worst` over the `≺ 0` LMIs (the worst eigenvalue of the design).
    #[must_use]
    pub fn worst_lmi_eigenvalue(&self) -> f64 {
        self.lmis
            .iter()
            .filter(|c| c.negative)
            .map(|c| c.worst)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// A solved and verified observer design.
#[derive(Clone, Debug)]
pub struct Design {
    /// The LMI solved, e.g. `"(4-13) T-S fuzzy"`.
    pub method: &'static str,
    /// Which LMI, as an enum.
    pub kind: Method,
    /// `H`, `T`, and per rule `K_1 = P⁻¹Y_i`, `R_i`, `K_2`, `K`.
    pub gains: ObserverGains,
    /// The Lyapunov matrix `P` (`n̄×n̄`, unscaled coordinates).
    pub p: DMatrix<f64>,
    /// `N = P⁻¹Z` of (4-12) when [`DesignOptions::free_n`] was set.
    pub n: Option<DMatrix<f64>>,
    /// The attenuation level the design is certified for: the given `γ`, or `1.01·γ_min`;
    /// `None` when the LMI has no disturbance channel at all.
    pub gamma: Option<f64>,
    /// With [`Gamma::Minimize`], the minimum `γ` found; the design itself (gains, `P`,
    /// verification, [`Design::gamma`]) is then solved at `γ_min·1.01`, whose interior
    /// solution has better conditioned gains than the optimum.
    pub gamma_min: Option<f64>,
    /// With [`Gamma::Minimize`], a `γ` at which clarabel certified the LMI infeasible
    /// (normally `0.999·γ_min`): the optimum lies between it and [`Design::gamma_min`].
    /// `None` when no certificate was obtained.
    pub gamma_infeasible: Option<f64>,
    /// clarabel's report (iterations, times, residuals).
    pub info: SolveInfo,
    /// The independent check.
    pub verification: Verification,
    /// `(slowest, fastest)` error time constants `1/|Re λ|` over every `R_i`, in seconds.
    pub time_constants_s: (f64, f64),
}

/// Why a design failed.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// The model cannot be augmented.
    #[error(transparent)]
    Augment(#[from] estimation::augmented::AugmentError),
    /// `H` (or `B̄_M`) cannot be formed, or a gain has the wrong size.
    #[error(transparent)]
    Gain(#[from] estimation::gains::GainError),
    /// The existence analysis could not run.
    #[error(transparent)]
    Analysis(#[from] estimation::analysis::AnalysisError),
    /// Building or solving the SDP failed (other than infeasibility).
    #[error("{method}: {source}")]
    Sdp {
        /// The LMI.
        method: &'static str,
        /// The SDP error.
        source: SdpError,
    },
    /// The LMI has no solution with these options.
    #[error("{method} is infeasible with {detail}: {source}")]
    Infeasible {
        /// The LMI.
        method: &'static str,
        /// The options that matter (γ, α, disk, ε).
        detail: String,
        /// clarabel's verdict.
        source: SdpError,
    },
    /// clarabel stopped without an answer (iteration or time limit, numerical error, slow
    /// progress): nothing is known about feasibility. Often a sign of bad scaling; try
    /// another scaling, margin or γ.
    #[error("{method} with {detail}: no answer, and no proof of infeasibility: {source}")]
    NotSolved {
        /// The LMI.
        method: &'static str,
        /// The options that matter (γ, α, disk, ε).
        detail: String,
        /// clarabel's report (status, iterations).
        source: SdpError,
    },
    /// The solution failed the independent check.
    #[error("{method}: the solution fails verification: {}", failures.join("; "))]
    Verification {
        /// The LMI.
        method: &'static str,
        /// What failed.
        failures: Vec<String>,
    },
    /// The model's class has no LMI here (yet).
    #[error("{class}: {detail}")]
    Unsupported {
        /// The model's class.
        class: String,
        /// What is missing.
        detail: String,
    },
    /// Options out of range.
    #[error("invalid option: {0}")]
    InvalidOption(String),
}

impl DesignError {
    /// Maps a failed solve of the LMI `method` to a design error: a certificate of
    /// infeasibility is [`DesignError::Infeasible`], a stop without an answer
    /// [`DesignError::NotSolved`], a failed independent check [`DesignError::Verification`],
    /// anything else [`DesignError::Sdp`]. `detail` names the options (γ, α, disk, …).
    pub(crate) fn from_solve(method: &'static str, detail: String, source: SdpError) -> Self {
        match source {
            SdpError::Infeasible { .. } => Self::Infeasible {
                method,
                detail,
                source,
            },
            SdpError::NotSolved { .. } => Self::NotSolved {
                method,
                detail,
                source,
            },
            SdpError::VerificationFailed { report, .. } => Self::Verification {
                method,
                failures: report
                    .failures()
                    .map(|c| {
                        format!(
                            "{}: worst eigenvalue {:e} (bound {:e})",
                            c.name, c.worst, c.bound
                        )
                    })
                    .collect(),
            },
            source => Self::Sdp { method, source },
        }
    }
}

/// Designs the observer of `model`, choosing the LMI from its class (see the module table):
/// (3-15) linear, (3-29) Lipschitz, (3-42) either with sensor noise `D_d`, (4-13) T-S fuzzy,
/// (5-3-14) one-rule stochastic, (5-4-15) stochastic T-S.
///
/// # Errors
/// [`DesignError::Unsupported`] for stochastic Lipschitz models and quadratic inner-bounded
/// models without Brownian terms; otherwise the errors of the chosen function.
pub fn design(model: &Model, options: &DesignOptions) -> Result<Design, DesignError> {
    if model.stochastic.is_some() {
        return match &model.nonlinearity {
            Nonlinearity::TsFuzzy(_) => design_5_4_15(model, options),
            Nonlinearity::Lipschitz { .. } => Err(DesignError::Unsupported {
                class: model.class_name(),
                detail: "no LMI of the thesis covers a stochastic Lipschitz system".into(),
            }),
            _ => design_5_3_14(model, options),
        };
    }
    let noise = model.l_dw() > 0;
    match &model.nonlinearity {
        Nonlinearity::Linear if noise => design_3_42(model, options),
        Nonlinearity::Linear => design_3_15(model, options),
        Nonlinearity::Lipschitz { .. } if noise => design_3_42(model, options),
        Nonlinearity::Lipschitz { .. } => design_3_29(model, options),
        Nonlinearity::TsFuzzy(_) => design_4_13(model, options),
        Nonlinearity::QuadraticInnerBounded { .. } => Err(DesignError::Unsupported {
            class: model.class_name(),
            detail: "LMI (5-3-14) is stated for stochastic systems (W, G); the model has none"
                .into(),
        }),
    }
}
