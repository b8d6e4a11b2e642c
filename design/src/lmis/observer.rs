//! LMIs (3-15), (3-29), (3-42) and (4-13): one builder, since they share the structure
//!
//! ```text
//!  ⎡ Λ_i + 2αP   (PT)B̄_di2   [PT]     [−Y_iD_d   −(PH)D_d] ⎤
//!  ⎢ *           −γ²I_ld2     0        0          0       ⎥
//!  ⎢ *           *           −εI_n̄     0          0       ⎥  ≺ 0,   P ≻ 0,
//!  ⎢ *           *           *        −γ²I_s      0       ⎥
//!  ⎣ *           *           *        *          −γ²I_s   ⎦
//! ```
//!
//! `Λ_i = c·I_n̄ + he(PTĀ_i − Y_iC̄)` with `c = 1` ((3-15), (4-13)) or `c = 1 + εθ²` ((3-29),
//! (3-42)); the bracketed Lipschitz column is in (3-29) and (3-42) only; the sensor-noise
//! columns are in (3-42) and in (4-13) (when the model has `D_d`). With `H` fixed (`H*` of
//! (3-12)) `PT` and `PH` are `P·T` and `P·H`; with `N` free ((4-12)) `PT = PF − ZGC̄` and
//! `PH = PB̄_MQ + ZG`, both affine in `(P, Z)`.

use estimation::augmented::Augmented;
use estimation::gains::{DecouplingBasis, FixedGains, ObserverGains};
use estimation::linalg::DEFAULT_RANK_TOLERANCE;
use estimation::model::{Model, Nonlinearity};
use nalgebra::{DMatrix, DVector, Schur};

use super::{Design, DesignError, DesignOptions, Gamma, LmiCheck, Method, Verification};
use crate::sdp::{
    BlockMatrix, ConstraintId, EarlyStop, Expr, LmiProblem, Scaling, SdpError, SolveSettings, Var,
    half_balancing_scale, he, stack,
};

/// Designs `K_1` with LMI (3-15) of theorem 3.1.2 (linear system (3-3), `H = H*`):
///
/// ```text
/// ⎡ I_n̄ + Ā_1ᵀP + PĀ_1 − C̄ᵀQᵀ − QC̄ + 2αP   P(I − HC̄)B̄_d2 ⎤
/// ⎣ *                                      −r²I_ld2        ⎦ ≺ 0,   P ≻ 0.
/// ```
///
/// # Parameters
/// * `model`: a linear model (`n` states, `p` outputs, `l_f` faults; `n̄ = n + 2l_f`); its
///   `D_d`, if any, is ignored (use [`design_3_42`]).
/// * `options`: `γ` (= the thesis's `r`) fixed or minimised; `α`, disk, margin, `free_n`
///   (general `H` of (4-12), the thesis uses `H*`), scaling.
///
/// # Decision variables
/// `P` (`n̄×n̄`, symmetric), `Q = PK_1` (`n̄×p`), `γ²` when minimised, `Z = PN` (`n̄×p`) with
/// `free_n`.
///
/// # Returns
/// A [`Design`] with `K_1 = P⁻¹Q`, `R = Ā_1 − K_1C̄` (3-8), `K_2 = RH` (3-10).
///
/// # Errors
/// [`DesignError::Infeasible`], [`DesignError::Verification`], [`DesignError::Gain`] (no
/// `H*`: theorem 3.1.1 (i) fails), [`DesignError::InvalidOption`].
///
/// # Limitations
/// The thesis states the LMI for `d_2` only; a model with no `B_d2` gives just
/// `I + he(PR) + 2αP ≺ 0` and `γ = None`.
pub fn design_3_15(model: &Model, options: &DesignOptions) -> Result<Design, DesignError> {
    solve_observer(model, options, Method::Linear3_15, None)
}

/// Designs `K_1` with LMI (3-29) of theorem 3.2.1 (Lipschitz system (3-25), `H = H*`):
///
/// ```text
/// ⎡ Λ + 2αP   P(I − HC̄)B̄_d2   P(I − HC̄) ⎤
/// ⎢ *         −r²I_ld2         0         ⎥ ≺ 0,   Λ = (εθ² + 1)I_n̄ + he(PĀ_1 − QC̄).
/// ⎣ *         *               −εI_n̄      ⎦
/// ```
///
/// # Parameters
/// * `model`: any one-rule model; `θ` is the model's Lipschitz constant (0 for a linear
///   model) unless [`super::ClassParams::theta`] overrides it; `D_d` is ignored.
/// * `options`: `γ = r`, `ε` ([`super::ClassParams::epsilon`], thesis 50), `α`, disk, …
///
/// # Decision variables
/// `P` (`n̄×n̄`), `Q = PK_1` (`n̄×p`), `γ²` when minimised, `Z` with `free_n`.
///
/// # Returns
/// `K_1 = P⁻¹Q`, `R`, `K_2`, as for [`design_3_15`].
///
/// # Errors
/// As [`design_3_15`].
///
/// # Limitations
/// `ε` is fixed (the LMI is not jointly affine in `ε` and `P` in this form; it is affine in
/// `ε` alone, so a line search over `ε` is possible but not done).
pub fn design_3_29(model: &Model, options: &DesignOptions) -> Result<Design, DesignError> {
    solve_observer(model, options, Method::Lipschitz3_29, None)
}

/// Designs `K_1` with LMI (3-42) of theorem 3.3.1 (Lipschitz system with sensor noise
/// (3-39), `H = H*`), `d̄ = [d_2; d_s; ḋ_s]`:
///
/// ```text
/// ⎡ Λ + 2αP   P(I − HC̄)B̄_d2   P(I − HC̄)   −QD_d     −PHD_d  ⎤
/// ⎢ *         −r²I_ld2         0           0         0       ⎥
/// ⎢ *         *               −εI_n̄        0         0       ⎥ ≺ 0
/// ⎢ *         *               *           −r²I_s     0       ⎥
/// ⎣ *         *               *           *         −r²I_s   ⎦
/// ```
///
/// with `Λ` as in (3-29). For a linear model (`θ = 0`) the Lipschitz column is dropped (it
/// is only there to bound `Φ̃`).
///
/// # Parameters, decision variables, returns, errors
/// As [`design_3_29`]; `D_d` (`p×s`) is the model's.
pub fn design_3_42(model: &Model, options: &DesignOptions) -> Result<Design, DesignError> {
    solve_observer(model, options, Method::SensorNoise3_42, None)
}

/// Designs `K_i1` (per rule) and optionally `N` with LMI (4-13) of theorem 4.1 (T-S system
/// (4-3), `H` of (4-12)), `d̄ = [d_2; d_w; ḋ_w]`, for every rule `i`:
///
/// ```text
/// ⎡ Λ_i + 2αP   (PF − ZGC̄)B̄_di2   −Y_iD_d    −(PB̄_MQ + ZG)D_d ⎤
/// ⎢ *           −γ²I_ld2           0          0                ⎥ ≺ 0,
/// ⎢ *           *                 −γ²I_s      0                ⎥
/// ⎣ *           *                 *          −γ²I_s            ⎦
/// Λ_i = I_n̄ + he(PFĀ_i − ZGC̄Ā_i − Y_iC̄),   P ≻ 0.
/// ```
///
/// **Corrections to the printed LMI** (both from the thesis's own proof (4-14)/(4-15)):
/// the (1,4) block is printed `−(PB̄_MQ − ZG)D_d`, but `PH = P(B̄_MQ + NG) = PB̄_MQ + ZG`, and
/// the proof has `−2ēᵀP(B̄_MQ + NG)D_dḋ_w`: the sign is `+`. The (1,3) block is printed `−Y_i`,
/// which is `−Y_iD_d` for `D_d = I`; the error equation (4-10) has `−K_i1D_d d_w`, so `−Y_iD_d`
/// is used. When the rules' `C_i` differ, (4-19) is applied: `D_d = I_p`.
///
/// # Parameters
/// * `model`: a T-S model (`r` rules; also accepts a one-rule model);
/// * `options`: `γ` fixed or minimised, `free_n` (with `false`, `Z = 0`, i.e. `H = H*`), `α`,
///   disk, margin, scaling.
///
/// # Decision variables
/// `P` (`n̄×n̄`), `Y_i = PK_i1` (`n̄×p`, per rule), `Z = PN` (`n̄×p`, with `free_n`), `γ²`.
///
/// # Returns
/// `K_i1 = P⁻¹Y_i`, `N = P⁻¹Z`, `H` (4-12), `R_i` (4-7), `K_i2 = R_iH` (4-9).
///
/// # Errors
/// As [`design_3_15`] (assumption 4.1.1 failing is [`DesignError::Gain`]).
///
/// # Limitations
/// One common `P` for all rules and all regions (the thesis's choice; conservative).
pub fn design_4_13(model: &Model, options: &DesignOptions) -> Result<Design, DesignError> {
    solve_observer(model, options, Method::TsFuzzy4_13, None)
}

/// Checks given gains against LMI `method`: `H` and every `K_i1` are taken from `gains`
/// (`Y_i = P·K_i1`), and a Lyapunov certificate `P ≻ 0` is searched with the same options
/// (`free_n` is ignored). For the thesis's printed gains this is the check that they satisfy
/// the thesis's own LMI.
///
/// # Returns
/// A [`Design`] holding `gains` unchanged, the certificate `P`, and the verification.
///
/// # Errors
/// [`DesignError::Infeasible`] when no `P` exists (the gains do not satisfy the LMI, e.g. a
/// non-Hurwitz `R_i`), [`DesignError::Verification`], [`DesignError::Gain`] when the gains do
/// not fit the model.
pub fn verify_gains(
    model: &Model,
    options: &DesignOptions,
    method: Method,
    gains: &ObserverGains,
) -> Result<Design, DesignError> {
    solve_observer(model, options, method, Some(gains))
}

/// The state scaling `t` of (3-15), (3-29), (3-42) and (4-13) with
/// [`DesignOptions::scale`]: [`half_balancing_scale`] of `Σ_i |TĀ_i|` (the part of every
/// `R_i` fixed before the LMI), or `None` when it cannot be formed (non-finite data). The
/// LMIs are solved for `P̃ = diag(t)·P·diag(t)`, `Ỹ_i = diag(t)·Y_i`, `Z̃ = diag(t)·Z`, with
/// the congruence `diag(t, I, …)` on every LMI (see [`crate::sdp::scaling`]); full balancing
/// is not used because it inflates the constant `I_n̄` weight (see [`half_balancing_scale`]).
#[must_use]
pub fn state_scaling(fixed: &FixedGains) -> Option<DVector<f64>> {
    let nb = fixed.t.nrows();
    let mut sum = DMatrix::<f64>::zeros(nb, nb);
    for a1 in &fixed.a1 {
        if a1.shape() == (nb, nb) {
            sum += a1.abs();
        }
    }
    half_balancing_scale(&sum).ok()
}

/// An orthonormal basis `U` of the range of the orthogonal projector `g` (`g = UUᵀ`): its
/// left singular vectors with singular value above ½ (a projector's are 0 or 1). With `N`
/// free, (4-13) is solved for `Z = PN'` with `N = N'Uᵀ` and `U` from `G` of (4-12).
#[must_use]
pub fn projector_range(g: &DMatrix<f64>) -> DMatrix<f64> {
    let svd = g.clone().svd(true, false);
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&k| svd.singular_values[k] > 0.5)
        .collect();
    match &svd.u {
        Some(u) => u.select_columns(&keep),
        // Not reached: `svd(true, _)` computes `U`.
        None => g.clone(),
    }
}

/// For every rule, the first rule whose LMI data coincide with its own (itself if none).
///
/// Rule `i` enters its LMIs only through `PTĀ_i` and `PTB̄_di2` (with `H` fixed), or through
/// `(PF − ZGC̄)Ā_i` and `(PF − ZGC̄)B̄_di2` (with `N` free): so if `T` (resp. `F` and
/// `UᵀC̄`, `G = UUᵀ`) maps `Ā_i − Ā_j` and `B̄_di2 − B̄_dj2` to zero, rules `i` and `j` have the
/// same LMIs, and any solution for `j` with `Y_i = Y_j` solves `i` (the turbine's 24 rules
/// differ only in `A_11`, along the decoupled direction, and all coincide: one LMI instead of
/// 24). "Zero" is `10⁻¹²` relative to the rule's own data; the merged LMIs are still verified
/// one by one ([`LmiProblem::verify_only`]).
fn coinciding_rules(
    aug: &Augmented,
    fixed: &FixedGains,
    basis: &DecouplingBasis,
    g_range: Option<&DMatrix<f64>>,
) -> Vec<usize> {
    let maps: Vec<DMatrix<f64>> = match g_range {
        Some(u) => vec![basis.f.clone(), u.transpose() * &aug.c_bar],
        None => vec![fixed.t.clone()],
    };
    let same = |a: &DMatrix<f64>, b: &DMatrix<f64>| -> bool {
        if a.shape() != b.shape() {
            return false;
        }
        let diff = a - b;
        maps.iter().all(|m| {
            let size = (m * a).amax().max((m * b).amax());
            (m * &diff).amax() <= 1e-12 * size
        })
    };
    let mut rep: Vec<usize> = Vec::with_capacity(aug.rules.len());
    for (i, rule) in aug.rules.iter().enumerate() {
        let found = rep.iter().enumerate().find_map(|(j, &r)| {
            let other = aug.rules.get(j)?;
            (r == j && same(&rule.a_bar, &other.a_bar) && same(&rule.b_d2_bar, &other.b_d2_bar))
                .then_some(j)
        });
        rep.push(found.unwrap_or(i));
    }
    rep
}

/// Unwraps a builder result.
fn sdp(method: Method, r: Result<ConstraintId, SdpError>) -> Result<ConstraintId, DesignError> {
    r.map_err(|source| DesignError::Sdp {
        method: method.label(),
        source,
    })
}

fn ones(n: usize) -> DVector<f64> {
    DVector::from_element(n, 1.0)
}

/// Eigenvalues of a real square matrix as `(re, im)`.
pub(crate) fn eigenvalues(m: &DMatrix<f64>) -> Option<Vec<(f64, f64)>> {
    if m.nrows() == 0 {
        return Some(Vec::new());
    }
    let schur = Schur::try_new(m.clone(), f64::EPSILON, 10_000)?;
    Some(
        schur
            .complex_eigenvalues()
            .iter()
            .map(|c| (c.re, c.im))
            .collect(),
    )
}

pub(crate) fn check_options(options: &DesignOptions) -> Result<(), DesignError> {
    let bad = |s: String| Err(DesignError::InvalidOption(s));
    if let Gamma::Fixed(g) = options.gamma
        && !(g.is_finite() && g > 0.0)
    {
        return bad(format!("γ must be finite and > 0, got {g}"));
    }
    if let Some(a) = options.decay_rate
        && !(a.is_finite() && a >= 0.0)
    {
        return bad(format!("the decay rate α must be finite and ≥ 0, got {a}"));
    }
    if let Some(d) = options.disk
        && !(d.centre.is_finite() && d.radius.is_finite() && d.radius > 0.0)
    {
        return bad(format!(
            "the disk needs a finite centre and a radius > 0, got centre {} radius {}",
            d.centre, d.radius
        ));
    }
    if !(options.margin.is_finite() && options.margin >= 0.0) {
        return bad(format!("the margin must be ≥ 0, got {}", options.margin));
    }
    if !(options.extra.epsilon.is_finite() && options.extra.epsilon > 0.0) {
        return bad(format!("ε must be > 0, got {}", options.extra.epsilon));
    }
    Ok(())
}

/// Relative back-off of `γ` from its minimum for the final, well-conditioned solve.
const GAMMA_BACKOFF: f64 = 1e-2;

/// How far below the minimiser's `γ_min` the confirming feasibility problem is posed: a
/// certificate of infeasibility there puts `γ_min` within 0.1 % of the optimum.
const CONFIRM_BELOW: f64 = 1e-3;

/// When the `min γ²` stage stops: relative duality gap 10⁻³ with a relative dual residual of
/// 10⁻⁶ and a primal one of 10⁻⁹ (at the optimum the margins are active, and a looser primal
/// residual leaves the rebuilt LMI short of its margin); the iterate is verified in f64 like
/// any answer, and [`CONFIRM_BELOW`] checks the `γ` it gives. On the turbine's 24-rule
/// (4-13) this saves about a third of clarabel's iterations.
const MINIMIZE_STOP: EarlyStop = EarlyStop {
    gap_rel: 1e-3,
    primal_residual: 1e-9,
    dual_residual: 1e-6,
};

/// When a feasibility solve (`γ` given, or the final solve at `1.01·γ_min`) stops: as soon
/// as the primal residual is 10⁻⁹ (the dual is irrelevant to a feasible point); the iterate
/// is verified in f64, and solved again to clarabel's own tolerances if it fails.
const FEASIBLE_STOP: EarlyStop = EarlyStop {
    gap_rel: f64::INFINITY,
    primal_residual: 1e-9,
    dual_residual: f64::INFINITY,
};

/// Whether the LMI of `method` has a `γ` at all for `model`.
fn has_gamma(model: &Model, method: Method) -> bool {
    let l_d2 = model.l_d2();
    let noise = matches!(method, Method::SensorNoise3_42 | Method::TsFuzzy4_13)
        && (model.l_dw() > 0 || model.has_rule_outputs());
    l_d2 > 0 || noise
}

/// `γ` fixed: one solve. `γ` minimised: `min γ²` first (falling back to bisection on `γ`
/// when the optimum does not pass verification, as happens when the minimiser drives `P`
/// towards singularity), then a feasibility solve at `γ_min·(1 + GAMMA_BACKOFF)`, whose
/// interior solution has far better conditioned gains than the optimum itself.
fn solve_observer(
    model: &Model,
    options: &DesignOptions,
    method: Method,
    given: Option<&ObserverGains>,
) -> Result<Design, DesignError> {
    // Merged rules are verified one by one; should the shared solution fail a rule, the
    // problem is solved again with every rule on its own.
    let once = |o: &DesignOptions, keep_n: Option<(&DMatrix<f64>, &DMatrix<f64>)>| match solve_once(
        model,
        o,
        method,
        given,
        keep_n,
        o.merge_rules,
    ) {
        Err(DesignError::Verification { .. }) if o.merge_rules => {
            solve_once(model, o, method, given, keep_n, false)
        }
        r => r,
    };
    let solve = |o: &DesignOptions| once(o, None);
    two_stage_with(options, has_gamma(model, method), solve, |o, first| {
        // With N free, the final solve keeps the minimiser's N (so H is fixed, and the SDP is
        // as small as with H*): far cheaper than solving for N again, and feasible because
        // the minimiser's iterate is a strictly feasible point at γ_min < 1.01·γ_min. If it
        // fails all the same, N is solved for again.
        match first {
            Some(d) if o.free_n && given.is_none() => match &d.n {
                Some(n) => once(o, Some((&d.gains.fixed.h, n))).or_else(|_| solve(o)),
                None => solve(o),
            },
            _ => solve(o),
        }
    })
}

/// The `γ` strategy shared by every LMI (see [`solve_observer`]): `solve` is one SDP with
/// the given options.
pub(crate) fn two_stage(
    options: &DesignOptions,
    has_gamma: bool,
    solve: impl Fn(&DesignOptions) -> Result<Design, DesignError>,
) -> Result<Design, DesignError> {
    two_stage_with(options, has_gamma, &solve, |o, _| solve(o))
}

/// [`two_stage`] with its own final solve: `finish` gets the options at `1.01·γ_min` and the
/// minimiser's design (`None` when `γ_min` came from the bisection).
fn two_stage_with(
    options: &DesignOptions,
    has_gamma: bool,
    solve: impl Fn(&DesignOptions) -> Result<Design, DesignError>,
    finish: impl Fn(&DesignOptions, Option<&Design>) -> Result<Design, DesignError>,
) -> Result<Design, DesignError> {
    if options.gamma != Gamma::Minimize || !has_gamma {
        return solve(options);
    }
    let with = |g: f64| DesignOptions {
        gamma: Gamma::Fixed(g),
        ..*options
    };
    // Smallest feasible γ in (lo, hi] to 0.1 %, by feasibility problems; `hi` is feasible.
    // Also returns the largest γ certified infeasible on the way.
    let bisect = |mut lo: f64, mut hi: f64, mut at_hi: Option<Design>| {
        let mut certified = None;
        while hi - lo > 1e-3 * hi {
            let mid = 0.5 * (lo + hi);
            match solve(&with(mid)) {
                Ok(d) => {
                    hi = mid;
                    at_hi = Some(d);
                }
                Err(e) => {
                    if matches!(e, DesignError::Infeasible { .. }) {
                        certified = Some(mid);
                    }
                    lo = mid;
                }
            }
        }
        (hi, at_hi, certified)
    };
    let (mut gamma_min, mut first) = match solve(options) {
        Ok(d) => (d.gamma.unwrap_or(0.0), Some(d)),
        Err(e @ (DesignError::Infeasible { .. } | DesignError::InvalidOption(_))) => {
            return Err(e);
        }
        Err(
            e @ (DesignError::Sdp { .. }
            | DesignError::NotSolved { .. }
            | DesignError::Verification { .. }),
        ) => {
            // Bisection on γ with feasibility problems.
            let mut hi = 1.0;
            let mut at_hi = None;
            for _ in 0..40 {
                if let Ok(d) = solve(&with(hi)) {
                    at_hi = Some(d);
                    break;
                }
                hi *= 4.0;
            }
            if at_hi.is_none() {
                return Err(e);
            }
            let (hi, at_hi, _) = bisect(0.0, hi, at_hi);
            (hi, at_hi)
        }
        Err(e) => return Err(e),
    };
    // The minimiser can stop at a point that is feasible and verified but not optimal (seen on
    // the turbine's merged (4-13) with α and a disk: γ 1.482 while 1.475 is feasible). So
    // γ_min is confirmed by a feasibility problem just below it: infeasible (clarabel's
    // certificate) bounds the optimum from below; feasible sends the search further down.
    // (The probe is 0.1 % below γ_min: the `min γ²` stage's early stop is at a 10⁻³ gap.)
    let mut lower = None;
    let probe = gamma_min * (1.0 - CONFIRM_BELOW);
    if probe > 0.0 {
        match solve(&with(probe)) {
            Ok(d) => {
                let mut hi = (probe, Some(d));
                let mut lo = probe;
                for _ in 0..60 {
                    lo *= 0.9;
                    match solve(&with(lo)) {
                        Ok(d) => hi = (lo, Some(d)),
                        Err(DesignError::Infeasible { .. }) => {
                            lower = Some(lo);
                            break;
                        }
                        Err(_) => break,
                    }
                }
                let (g, d, certified) = bisect(lo.min(hi.0), hi.0, hi.1);
                (gamma_min, first) = (g, d);
                lower = certified.or(lower);
            }
            Err(DesignError::Infeasible { .. }) => lower = Some(probe),
            Err(_) => {}
        }
    }
    // The final solve; should it fail, the verified design found at γ_min stands.
    let mut design = match finish(&with(gamma_min * (1.0 + GAMMA_BACKOFF)), first.as_ref()) {
        Ok(d) => d,
        Err(e) => first.ok_or(e)?,
    };
    design.gamma_min = Some(gamma_min);
    design.gamma_infeasible = lower;
    Ok(design)
}

/// The shared builder, solver and verifier (one SDP).
///
/// `keep_n`: `H` (and the `N` it came from) fixed, with only `P` and the `Y_i` free (the final
/// solve of a design with `N` free; see [`solve_observer`]). `merge`: rules with coinciding
/// LMI data share one LMI (see [`coinciding_rules`]).
#[allow(clippy::too_many_lines)]
fn solve_once(
    model: &Model,
    options: &DesignOptions,
    method: Method,
    given: Option<&ObserverGains>,
    keep_n: Option<(&DMatrix<f64>, &DMatrix<f64>)>,
    merge: bool,
) -> Result<Design, DesignError> {
    check_options(options)?;
    let aug = Augmented::new(model)?;
    let basis = DecouplingBasis::of(&aug, DEFAULT_RANK_TOLERANCE)?;
    let nb = aug.n_bar();
    let p_out = aug.p;
    let c_bar = &aug.c_bar;
    let rules = aug.rules.len();
    if method != Method::TsFuzzy4_13 && rules != 1 {
        return Err(DesignError::Unsupported {
            class: model.class_name(),
            detail: format!("{} is for one-rule models; use (4-13)", method.label()),
        });
    }
    let theta = options.extra.theta.unwrap_or(match model.nonlinearity {
        Nonlinearity::Lipschitz { theta } => theta,
        _ => 0.0,
    });
    let eps = options.extra.epsilon;
    let lipschitz_column = matches!(method, Method::Lipschitz3_29)
        || (method == Method::SensorNoise3_42 && theta > 0.0);
    let c_id = if lipschitz_column {
        1.0 + eps * theta * theta
    } else {
        1.0
    };
    // Sensor noise distribution: D_d, or I_p under (4-19).
    let d_d = if aug.output_blended {
        DMatrix::identity(p_out, p_out)
    } else {
        aug.d_d.clone()
    };
    let noise = matches!(method, Method::SensorNoise3_42 | Method::TsFuzzy4_13) && d_d.ncols() > 0;
    let l_d2 = aug.rules.first().map_or(0, |r| r.b_d2_bar.ncols());
    let has_gamma = l_d2 > 0 || noise;
    let free_n = options.free_n && given.is_none() && keep_n.is_none();

    // H-dependent data.
    let fixed = match given {
        Some(g) => {
            if g.rules.len() != rules {
                return Err(DesignError::InvalidOption(format!(
                    "{} gain sets for {rules} rules",
                    g.rules.len()
                )));
            }
            g.fixed.clone()
        }
        None => FixedGains::new(
            &aug,
            keep_n.map_or_else(|| basis.h_particular(), |(h, _)| h.clone()),
        )?,
    };
    let t_mat = fixed.t.clone();
    let h_mat = fixed.h.clone();

    let scale_t = if options.scale {
        state_scaling(&fixed)
    } else {
        None
    };

    let mut lmi = LmiProblem::new();
    let p = lmi.symmetric("P", nb);
    // `N` enters (4-12) only through `NG`, and `G` is the orthogonal projector onto the
    // outputs that `B̄_M` does not reach: with `G = UUᵀ` (`U` orthonormal, `p×r`), `N = N'Uᵀ`
    // loses nothing, and `Z = PN'` (`n̄×r`) has no directions that the LMI cannot see (a full
    // `n̄×p` `Z` leaves the problem degenerate: slower and less accurate).
    let g_range = free_n.then(|| projector_range(&basis.g));
    let z: Option<Var> = g_range.as_ref().map(|u| lmi.matrix("Z", nb, u.ncols()));
    // Rules whose LMI data coincide share one LMI and one `Y_i` (see `coinciding_rules`).
    let rep: Vec<usize> = if given.is_none() && merge {
        coinciding_rules(&aug, &fixed, &basis, g_range.as_ref())
    } else {
        (0..rules).collect()
    };
    let y_vars: Vec<Option<Var>> = (0..rules)
        .map(|i| {
            (given.is_none() && rep.get(i) == Some(&i))
                .then(|| lmi.matrix(&format!("Y_{}", i + 1), nb, p_out))
        })
        .collect();
    let gamma2: Option<Var> =
        (has_gamma && options.gamma == Gamma::Minimize).then(|| lmi.scalar("γ²"));

    // PT and PH.
    let (e_pt, e_ph) = match z {
        Some(z) => {
            let ut = g_range
                .as_ref()
                .map_or_else(|| basis.g.clone(), DMatrix::transpose);
            let gc = &ut * c_bar;
            (p * &basis.f - z * &gc, p * &basis.h_particular() + z * &ut)
        }
        None => (p * &t_mat, p * &h_mat),
    };
    let neg_gamma = |k: usize| -> Expr {
        let eye = DMatrix::identity(k, k);
        match (gamma2, options.gamma) {
            (Some(g2), _) => -(g2 * &eye),
            (None, Gamma::Fixed(g)) => Expr::constant(eye * (-g * g)),
            (None, Gamma::Minimize) => Expr::constant(eye * -1.0),
        }
    };

    // `≺ 0` with the margin; a rule sharing another's LMI is only verified.
    let add_lmi = |lmi: &mut LmiProblem,
                   name: &str,
                   bm: BlockMatrix,
                   shared: bool|
     -> Result<ConstraintId, DesignError> {
        let id = sdp(method, lmi.negative_definite(name, bm, options.margin))?;
        if shared {
            lmi.verify_only(id).map_err(|source| DesignError::Sdp {
                method: method.label(),
                source,
            })?;
        }
        Ok(id)
    };
    let mut main_ids = Vec::with_capacity(rules);
    let mut main_sizes = Vec::with_capacity(rules);
    let mut disk_ids = Vec::new();
    for (i, rule) in aug.rules.iter().enumerate() {
        let shared = rep.get(i).is_some_and(|&r| r != i);
        let y_of_rule = rep.get(i).and_then(|&r| y_vars.get(r).copied().flatten());
        let y_i: Expr = match (y_of_rule, given) {
            (Some(y), _) => Expr::from(y),
            (None, Some(g)) => match g.rules.get(i) {
                Some(rg) => p * &rg.k1,
                None => continue,
            },
            (None, None) => continue,
        };
        // PR_i = PTĀ_i − Y_iC̄.
        let pr = e_pt.clone() * &rule.a_bar - y_i.clone() * c_bar;
        let mut lam = he(pr.clone()) + Expr::constant(DMatrix::identity(nb, nb) * c_id);
        if let Some(a) = options.decay_rate
            && a > 0.0
        {
            lam = lam + 2.0 * a * Expr::from(p);
        }
        let mut sizes = vec![nb];
        let mut blocks: Vec<(usize, Expr, Expr)> = Vec::new();
        if l_d2 > 0 {
            blocks.push((l_d2, e_pt.clone() * &rule.b_d2_bar, neg_gamma(l_d2)));
        }
        if lipschitz_column {
            blocks.push((
                nb,
                e_pt.clone(),
                Expr::constant(DMatrix::identity(nb, nb) * -eps),
            ));
        }
        if noise {
            let s = d_d.ncols();
            blocks.push((s, -(y_i.clone() * &d_d), neg_gamma(s)));
            blocks.push((s, -(e_ph.clone() * &d_d), neg_gamma(s)));
        }
        for (k, _, _) in &blocks {
            sizes.push(*k);
        }
        let mut bm = BlockMatrix::new(&sizes).block(0, 0, lam);
        for (j, (_, off, diag)) in blocks.into_iter().enumerate() {
            bm = bm.block(0, j + 1, off).block(j + 1, j + 1, diag);
        }
        let name = if rules > 1 {
            format!("{} rule {}", method.label(), i + 1)
        } else {
            method.label().to_owned()
        };
        main_ids.push(add_lmi(&mut lmi, &name, bm, shared)?);
        main_sizes.push(sizes);
        if let Some(d) = options.disk {
            // [−ρP, P(R − cI); *, −ρP] ≺ 0.
            let off = pr - d.centre * Expr::from(p);
            let bm = BlockMatrix::new(&[nb, nb])
                .block(0, 0, -d.radius * Expr::from(p))
                .block(0, 1, off)
                .block(1, 1, -d.radius * Expr::from(p));
            disk_ids.push(add_lmi(
                &mut lmi,
                &format!("disk rule {}", i + 1),
                bm,
                shared,
            )?);
        }
    }
    let pos = sdp(method, lmi.positive_definite("P ≻ 0", p, options.margin))?;
    if let Some(g2) = gamma2 {
        lmi.minimize(g2).map_err(|source| DesignError::Sdp {
            method: method.label(),
            source,
        })?;
    }

    let scaling = match &scale_t {
        Some(t) => {
            let t_inv = t.map(|v| 1.0 / v);
            let mut scaling = Scaling::new(&lmi);
            let map = |r: Result<&mut Scaling, SdpError>| -> Result<(), DesignError> {
                r.map(|_| ()).map_err(|source| DesignError::Sdp {
                    method: method.label(),
                    source,
                })
            };
            map(scaling.symmetric(p, &t_inv))?;
            if let Some(z) = z {
                let r = g_range.as_ref().map_or(p_out, DMatrix::ncols);
                map(scaling.full(z, &t_inv, &ones(r)))?;
            }
            for y in y_vars.iter().flatten() {
                map(scaling.full(*y, &t_inv, &ones(p_out)))?;
            }
            for (id, sizes) in main_ids.iter().zip(&main_sizes) {
                let parts: Vec<DVector<f64>> = std::iter::once(t.clone())
                    .chain(sizes.iter().skip(1).map(|k| ones(*k)))
                    .collect();
                let refs: Vec<&DVector<f64>> = parts.iter().collect();
                map(scaling.congruence(*id, &stack(&refs)))?;
            }
            for id in &disk_ids {
                map(scaling.congruence(*id, &stack(&[t, t])))?;
            }
            map(scaling.congruence(pos, t))?;
            Some(scaling)
        }
        None => None,
    };
    // The `min γ²` stage only has to find a verified γ near the optimum (the design is
    // re-solved at 1.01·γ_min, see `two_stage`), a feasibility solve any verified point.
    let early = SolveSettings {
        early_stop: Some(if gamma2.is_some() {
            MINIMIZE_STOP
        } else {
            FEASIBLE_STOP
        }),
        ..SolveSettings::default()
    };
    let solve = |settings: &SolveSettings| match &scaling {
        Some(scaling) => lmi.solve_scaled(scaling, settings),
        None => lmi.solve(settings),
    };
    let result = match solve(&early) {
        Err(SdpError::VerificationFailed { .. } | SdpError::NotSolved { .. }) => {
            solve(&SolveSettings::default())
        }
        r => r,
    };
    let detail = || {
        let mut s = match options.gamma {
            Gamma::Fixed(g) => format!("γ = {g}"),
            Gamma::Minimize => "γ minimised".to_owned(),
        };
        if lipschitz_column {
            s.push_str(&format!(", ε = {eps}, θ = {theta}"));
        }
        if let Some(a) = options.decay_rate {
            s.push_str(&format!(", α = {a}"));
        }
        if let Some(d) = options.disk {
            s.push_str(&format!(", disk centre {} radius {}", d.centre, d.radius));
        }
        s
    };
    let solution =
        result.map_err(|source| DesignError::from_solve(method.label(), detail(), source))?;
    let value = |v: Var| -> Result<DMatrix<f64>, DesignError> {
        solution
            .value(v)
            .cloned()
            .map_err(|source| DesignError::Sdp {
                method: method.label(),
                source,
            })
    };
    let p_val = value(p)?;
    let p_sym = (&p_val + p_val.transpose()) * 0.5;
    let mut failures = Vec::new();
    let p_min = nalgebra::SymmetricEigen::new(p_sym.clone())
        .eigenvalues
        .min();
    if p_min.is_nan() || p_min <= 0.0 {
        failures.push(format!("P is not positive definite (λ_min = {p_min:e})"));
    }
    let chol = p_sym.clone().cholesky();

    // Recover the gains.
    let (gains, n_val) = match given {
        Some(g) => (g.clone(), None),
        None => {
            let Some(chol) = chol else {
                return Err(DesignError::Verification {
                    method: method.label(),
                    failures,
                });
            };
            let n_val = match z {
                Some(z) => {
                    let n_reduced = chol.solve(&value(z)?);
                    Some(match &g_range {
                        Some(u) => n_reduced * u.transpose(),
                        None => n_reduced,
                    })
                }
                None => None,
            };
            let h = match &n_val {
                Some(n) => basis.h(n)?,
                None => h_mat.clone(),
            };
            let fixed = FixedGains::new(&aug, h)?;
            let mut k1 = Vec::with_capacity(rules);
            for i in 0..rules {
                let Some(y) = rep.get(i).and_then(|&r| y_vars.get(r).copied().flatten()) else {
                    continue;
                };
                k1.push(chol.solve(&value(y)?));
            }
            (fixed.complete(&aug, &k1)?, n_val)
        }
    };
    let gamma = if has_gamma {
        match (gamma2, options.gamma) {
            (Some(g2), _) => Some(
                solution
                    .scalar(g2)
                    .map_err(|source| DesignError::Sdp {
                        method: method.label(),
                        source,
                    })?
                    .max(0.0)
                    .sqrt(),
            ),
            (None, Gamma::Fixed(g)) => Some(g),
            (None, Gamma::Minimize) => None,
        }
    } else {
        None
    };

    verified(
        Candidate {
            kind: method,
            error_method: method.label(),
            gains,
            p: p_sym,
            p_min,
            n: n_val.or_else(|| keep_n.map(|(_, n)| n.clone())),
            gamma,
            info: solution.info.clone(),
            lmis: lmi_checks(&solution),
        },
        options,
        failures,
    )
}

/// `(P, λ_min(P), chol(P))` of [`lyapunov_factor`].
pub(crate) type LyapunovFactor = (DMatrix<f64>, f64, nalgebra::Cholesky<f64, nalgebra::Dyn>);

/// A solved Lyapunov matrix made symmetric, its smallest eigenvalue and its Cholesky factor
/// (from which the gains `K = P⁻¹Y` are recovered); `name` is how errors call it (`"P"`,
/// `"P̄"`).
///
/// # Errors
/// [`DesignError::Verification`] under `method` when it is not positive definite.
pub(crate) fn lyapunov_factor(
    method: &'static str,
    name: &str,
    value: &DMatrix<f64>,
) -> Result<LyapunovFactor, DesignError> {
    let sym = (value + value.transpose()) * 0.5;
    let min = nalgebra::SymmetricEigen::new(sym.clone()).eigenvalues.min();
    match sym.clone().cholesky() {
        Some(chol) => Ok((sym, min, chol)),
        None => Err(DesignError::Verification {
            method,
            failures: vec![format!("{name} is not positive definite (λ_min = {min:e})")],
        }),
    }
}

/// What a design has computed, before the independent checks of [`verified`].
pub(crate) struct Candidate {
    /// The LMI, as reported in the [`Design`].
    pub(crate) kind: Method,
    /// The name under which a failed check is reported.
    pub(crate) error_method: &'static str,
    /// The gains.
    pub(crate) gains: ObserverGains,
    /// The (symmetric) Lyapunov matrix and its smallest eigenvalue.
    pub(crate) p: DMatrix<f64>,
    pub(crate) p_min: f64,
    /// `N` of (4-12), if solved for.
    pub(crate) n: Option<DMatrix<f64>>,
    /// The certified attenuation level.
    pub(crate) gamma: Option<f64>,
    /// clarabel's report of the solve the design comes from.
    pub(crate) info: crate::sdp::SolveInfo,
    /// The sdp layer's checks of every constraint (see [`lmi_checks`]).
    pub(crate) lmis: Vec<LmiCheck>,
}

/// The end of every design: checks every `R_i` (Hurwitz, the decay rate and disk of
/// `options`) and every LMI of the candidate; with `failures` found earlier, any failure is
/// [`DesignError::Verification`], else the [`Design`].
pub(crate) fn verified(
    c: Candidate,
    options: &DesignOptions,
    mut failures: Vec<String>,
) -> Result<Design, DesignError> {
    let (max_re, all_eigs) = check_rules(&c.gains, options, &mut failures);
    for check in c.lmis.iter().filter(|check| !check.passed) {
        failures.push(format!(
            "{}: worst eigenvalue {:e}",
            check.name, check.worst
        ));
    }
    if !failures.is_empty() {
        return Err(DesignError::Verification {
            method: c.error_method,
            failures,
        });
    }
    let time_constants_s = time_constants(&all_eigs);
    Ok(Design {
        method: c.kind.label(),
        kind: c.kind,
        gains: c.gains,
        p: c.p,
        n: c.n,
        gamma: c.gamma,
        gamma_min: None,
        gamma_infeasible: None,
        info: c.info,
        verification: Verification {
            lmis: c.lmis,
            p_min_eigenvalue: c.p_min,
            max_re_r: max_re,
            r_eigenvalues: all_eigs,
            passed: true,
            failures: Vec::new(),
        },
        time_constants_s,
    })
}

/// `(slowest, fastest)` time constants `1/|Re λ|` [s] over all eigenvalues.
pub(crate) fn time_constants(all_eigs: &[Vec<(f64, f64)>]) -> (f64, f64) {
    let rates: Vec<f64> = all_eigs.iter().flatten().map(|e| -e.0).collect();
    let slow = rates.iter().copied().fold(f64::INFINITY, f64::min);
    let fast = rates.iter().copied().fold(0.0_f64, f64::max);
    (1.0 / slow, 1.0 / fast)
}

/// The sdp layer's independent check of every constraint, summarised.
pub(crate) fn lmi_checks(solution: &crate::sdp::Solution) -> Vec<LmiCheck> {
    solution
        .verification
        .checks
        .iter()
        .map(|c| LmiCheck {
            name: c.name.clone(),
            dim: c.shape.0,
            negative: c.kind == crate::sdp::ConstraintKind::NegativeDefinite,
            worst: c.worst,
            worst_unscaled: c.original_worst.unwrap_or(c.worst),
            passed: c.passed,
        })
        .collect()
}

/// Eigenvalues of every `R_i`; pushes a failure for a non-Hurwitz `R_i` or one outside the
/// requested decay rate or disk. Returns `max Re λ(R_i)` and the eigenvalues per rule.
pub(crate) fn check_rules(
    gains: &ObserverGains,
    options: &DesignOptions,
    failures: &mut Vec<String>,
) -> (Vec<f64>, Vec<Vec<(f64, f64)>>) {
    let rules = gains.rules.len();
    let mut max_re = Vec::with_capacity(rules);
    let mut all_eigs = Vec::with_capacity(rules);
    for (i, rg) in gains.rules.iter().enumerate() {
        let Some(eigs) = eigenvalues(&rg.r) else {
            failures.push(format!(
                "rule {}: the eigenvalues of R did not converge",
                i + 1
            ));
            max_re.push(f64::NAN);
            all_eigs.push(Vec::new());
            continue;
        };
        let m = eigs.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max);
        if m.is_nan() || m >= 0.0 {
            failures.push(format!(
                "rule {}: R is not Hurwitz (max Re λ = {m:e})",
                i + 1
            ));
        }
        if let Some(a) = options.decay_rate
            && m > -a * (1.0 - 1e-6)
        {
            failures.push(format!(
                "rule {}: max Re λ(R) = {m:e} is not below −α = {:e}",
                i + 1,
                -a
            ));
        }
        if let Some(d) = options.disk {
            let far = eigs
                .iter()
                .map(|e| (e.0 - d.centre).hypot(e.1))
                .fold(0.0_f64, f64::max);
            if far > d.radius * (1.0 + 1e-6) {
                failures.push(format!(
                    "rule {}: an eigenvalue of R is {far:e} from the disk centre, radius {:e}",
                    i + 1,
                    d.radius
                ));
            }
        }
        max_re.push(m);
        all_eigs.push(eigs);
    }
    (max_re, all_eigs)
}
