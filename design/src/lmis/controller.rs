//! Section 6.1: the pole-region state feedback (6-1-41)–(6-1-43) and the joint
//! observer-controller LMIs (6-1-21)+(6-1-22) for stochastic linear systems.

use estimation::augmented::Augmented;
use estimation::gains::{DecouplingBasis, FixedGains};
use estimation::linalg::DEFAULT_RANK_TOLERANCE;
use estimation::model::Model;
use nalgebra::{DMatrix, DVector};

use super::observer::{
    Candidate, check_options, eigenvalues, lmi_checks, lyapunov_factor, state_scaling, two_stage,
    verified,
};
use super::{Design, DesignError, DesignOptions, Gamma, Method};
use crate::sdp::{BlockMatrix, Expr, LmiProblem, Scaling, SdpError, SolveSettings, he, stack};

/// The region `D(c, μ, δ) = {x + jy : x < −c, |x + jy| < μ, tan(δ)·x < −|y|}` of remark
/// 6.1.1 (minimum decay rate `c`, radius `μ` about the origin, sector half-angle `δ` about the
/// negative real axis, i.e. damping ratio ≥ `cos δ`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoleRegion {
    /// Minimum decay rate `c > 0` [1/s].
    pub c: f64,
    /// Radius `μ > c` [1/s].
    pub mu: f64,
    /// Sector half-angle `δ` in degrees, `0 < δ < 90` (the thesis's `D(0.25, 2, 60)`).
    pub delta_deg: f64,
}

/// A state feedback `u = Kx` from (6-1-41)–(6-1-43).
#[derive(Clone, Debug)]
pub struct ControllerDesign {
    /// `K = ZX⁻¹` (`m×n`).
    pub k: DMatrix<f64>,
    /// `X` (`n×n`).
    pub x: DMatrix<f64>,
    /// Eigenvalues of `A + BK` as `(re, im)`.
    pub eigenvalues: Vec<(f64, f64)>,
    /// `θ_l = −min Re λ(A + BK)` of theorem 6.1.1 (the fastest closed-loop rate).
    pub theta_l: f64,
}

/// Designs `K` with LMIs (6-1-41)–(6-1-43) (remark 6.1.1, after Chilali–Gahinet, thesis ref. 149) so
/// that every eigenvalue of `A + BK` lies in `region`:
///
/// ```text
/// (6-1-41)  AX + BZ + XAᵀ + ZᵀBᵀ + 2cX ≺ 0
/// (6-1-42)  [−μX, AX + BZ; *, −μX] ≺ 0
/// (6-1-43)  [sin δ·(M + Mᵀ), cos δ·(M − Mᵀ); *, sin δ·(M + Mᵀ)] ≺ 0,  M = AX + BZ
/// X ≻ 0,  K = ZX⁻¹.
/// ```
///
/// The print of (6-1-41) ends in `+ XZᵀ`, which is not even square-compatible (`Z` is `m×n`);
/// the Lyapunov form `he(AX + BZ)` needs `ZᵀBᵀ`, used here.
///
/// # Parameters
/// `a` (`n×n`), `b` (`n×m`), the region, the margin of the strict inequalities.
///
/// # Decision variables
/// `X` (`n×n`, symmetric), `Z = KX` (`m×n`).
///
/// # Errors
/// [`DesignError::InvalidOption`] for a bad region or sizes, [`DesignError::Infeasible`],
/// [`DesignError::Verification`] (an eigenvalue of `A + BK` outside the region).
pub fn design_controller_6_1_41(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    region: PoleRegion,
    margin: f64,
) -> Result<ControllerDesign, DesignError> {
    const LABEL: &str = "(6-1-41)–(6-1-43) pole region";
    let n = a.nrows();
    if a.ncols() != n || b.nrows() != n || b.ncols() == 0 {
        return Err(DesignError::InvalidOption(format!(
            "A must be square and B have its rows: A {}×{}, B {}×{}",
            a.nrows(),
            a.ncols(),
            b.nrows(),
            b.ncols()
        )));
    }
    let PoleRegion { c, mu, delta_deg } = region;
    if !(c >= 0.0 && mu > c && delta_deg > 0.0 && delta_deg < 90.0) {
        return Err(DesignError::InvalidOption(format!(
            "the region needs 0 ≤ c < μ and 0 < δ < 90°, got c {c}, μ {mu}, δ {delta_deg}"
        )));
    }
    let sdp_err = |source: SdpError| DesignError::Sdp {
        method: LABEL,
        source,
    };
    let (s, co) = delta_deg.to_radians().sin_cos();
    let mut lmi = LmiProblem::new();
    let x = lmi.symmetric("X", n);
    let z = lmi.matrix("Z", b.ncols(), n);
    let m = a * x + b * z;
    lmi.negative_definite("(6-1-41)", he(m.clone()) + 2.0 * c * Expr::from(x), margin)
        .map_err(sdp_err)?;
    let disk = BlockMatrix::new(&[n, n])
        .block(0, 0, -mu * Expr::from(x))
        .block(0, 1, m.clone())
        .block(1, 1, -mu * Expr::from(x));
    lmi.negative_definite("(6-1-42)", disk, margin)
        .map_err(sdp_err)?;
    let sector = BlockMatrix::new(&[n, n])
        .block(0, 0, s * he(m.clone()))
        .block(0, 1, co * (m.clone() - m.clone().transpose()))
        .block(1, 1, s * he(m));
    lmi.negative_definite("(6-1-43)", sector, margin)
        .map_err(sdp_err)?;
    lmi.positive_definite("X ≻ 0", x, margin).map_err(sdp_err)?;
    let solution = lmi.solve(&SolveSettings::default()).map_err(|source| {
        DesignError::from_solve(
            LABEL,
            format!("c = {c}, μ = {mu}, δ = {delta_deg}°"),
            source,
        )
    })?;
    let x_val = solution.value(x).map_err(sdp_err)?.clone();
    let z_val = solution.value(z).map_err(sdp_err)?.clone();
    let Some(inv) = x_val.clone().try_inverse() else {
        return Err(DesignError::Verification {
            method: LABEL,
            failures: vec!["X is singular".into()],
        });
    };
    let k = z_val * inv;
    let closed = a + b * &k;
    let Some(eigs) = eigenvalues(&closed) else {
        return Err(DesignError::Verification {
            method: LABEL,
            failures: vec!["the eigenvalues of A + BK did not converge".into()],
        });
    };
    let tol = 1e-6;
    let tan = delta_deg.to_radians().tan();
    let mut failures = Vec::new();
    for (re, im) in &eigs {
        if !(*re < -c * (1.0 - tol) && re.hypot(*im) < mu * (1.0 + tol) && tan * re <= -im.abs()) {
            failures.push(format!(
                "eigenvalue {re} + {im}j of A + BK is outside the region"
            ));
        }
    }
    if !failures.is_empty() {
        return Err(DesignError::Verification {
            method: LABEL,
            failures,
        });
    }
    let theta_l = -eigs.iter().map(|e| e.0).fold(f64::INFINITY, f64::min);
    Ok(ControllerDesign {
        k,
        x: x_val,
        eigenvalues: eigs,
        theta_l,
    })
}

/// Designs the observer gain `L_1` of the joint observer-controller of theorem 6.1.1 for a
/// given state feedback `K` (step iv of procedure 6.1.1), with LMIs (6-1-21) and (6-1-22):
///
/// ```text
/// ⎡ Ω11   −PB_e + CᵀD_e   PB_d1      PB_d2      ⎤
/// ⎢ *     Ω22             0          P̄TB̄_d2     ⎥ ≺ 0,
/// ⎢ *     *              −γ₁²I_ld1   0          ⎥
/// ⎣ *     *               *         −γ₂²I_ld2   ⎦
/// Ω11 = he(P(A + BK)) + WᵀPW + W̄ᵀTᵀP̄TW̄ + Q + CᵀC,
/// Ω22 = he(P̄TĀ − YC̄) + Q̄ + D_eᵀD_e,
/// (6-1-22)  he(P̄TĀ − YC̄) + 2aP̄ ≺ 0,   a = β·θ_l,  θ_l = −min Re λ(A + BK),
/// ```
///
/// with `B_e = BKJ_0 − B_fJ_2`, `D_e = D_fJ_2` (6-1-18), `W̄ = [W; 0; 0]` (`n̄×n`).
///
/// # Parameters
/// * `model`: a one-rule stochastic model (`W`); its drift is treated as linear (section 6.1;
///   the Lipschitz and quadratic inner-bounded versions of sections 6.2/6.3 are not
///   implemented), `B_d1`/`B_d2` as in the model;
/// * `k`: the state feedback (`m×n`), e.g. from [`design_controller_6_1_41`];
/// * `beta`: `β > 1` of theorem 6.1.1 (thesis 2–5);
/// * `options`: the attenuation levels are `γ₁ = s·γ₁⁰`, `γ₂ = s·γ₂⁰` with `γ₁⁰`, `γ₂⁰` the
///   class parameters [`super::ClassParams::gamma1`], [`super::ClassParams::gamma2`]
///   (thesis 10, 20): [`Gamma::Fixed`]`(s)` fixes the factor (`Fixed(1.0)` is the thesis's
///   `γ₁`, `γ₂`), [`Gamma::Minimize`] minimises `s` with their ratio kept. `decay_rate`, if
///   given, overrides `a = βθ_l`; `disk` adds `[−ρP̄, P̄(R − cI); *, −ρP̄] ≺ 0` (every
///   eigenvalue of `R` in `|s − c| < ρ`, with the `P̄` of (6-1-21)); `scale` solves an
///   equivalent scaled problem (states balanced as [`super::state_scaling`], each fault state
///   sized to unit gain into the plant, the Lyapunov level set by the plant's stochastic
///   output Gramian; `joint_scaling` in `controller.rs`), verified on the original data, and
///   the unscaled one where clarabel stops there without an answer; `free_n` is
///   ignored (`H = H*` of (6-1-10)).
///
/// # Decision variables
/// `P`, `Q` (`n×n`), `P̄`, `Q̄` (`n̄×n̄`), `Y = P̄L_1` (`n̄×p`), `s²` when minimised.
///
/// # Returns
/// A [`Design`] with `L_1 = P̄⁻¹Y` as `K_1`, `R` (6-1-6), `L_2 = RH` (6-1-8) as `K_2`; `p` is
/// `P̄`; `gamma` is the factor `s` (`γ₁ = s·γ₁⁰`, `γ₂ = s·γ₂⁰`).
///
/// # Errors
/// [`DesignError::Unsupported`] (no `W`, several rules), [`DesignError::InvalidOption`],
/// [`DesignError::Infeasible`], [`DesignError::Verification`].
///
/// # Limitations
/// `V = xᵀPx + ēᵀP̄ē` is block diagonal (the thesis's proof), so the noise `TW̄x dw` that the
/// plant injects into the error dynamics must be absorbed with the fault-compensation
/// feedback `B_e` fixed. On the 5.5.1 robot plant (`‖B‖ = 21.6`) the LMIs are infeasible for
/// every `β` (and `a = 0`) with the printed `W`, feasible with `W` scaled by ≤ 0.06, certified infeasible from 0.07 (test
/// `section_6_1_robot_is_infeasible_because_of_the_state_noise`).
pub fn design_6_1_21(
    model: &Model,
    k: &DMatrix<f64>,
    beta: f64,
    options: &DesignOptions,
) -> Result<Design, DesignError> {
    check_options(options)?;
    two_stage(options, true, |o| solve_6_1_21(model, k, beta, o, None))
}

/// Checks a given observer gain `L_1` (`n̄×p`, e.g. the thesis's printed one) against
/// (6-1-21)/(6-1-22): the same LMIs as [`design_6_1_21`] with `Y = P̄L_1`, so that only
/// `P`, `Q`, `P̄`, `Q̄` (and `s²` when minimised) are free. Returns the design made of `L_1`
/// with its certificate; `R` and `L_2` follow from (6-1-6), (6-1-8).
///
/// # Errors
/// As [`design_6_1_21`]; [`DesignError::Infeasible`] when no certificate exists (e.g. `R`
/// not Hurwitz, or faster than `−a` not reached), [`DesignError::InvalidOption`] when `L_1`
/// has the wrong size.
pub fn verify_6_1_21(
    model: &Model,
    k: &DMatrix<f64>,
    beta: f64,
    l1: &DMatrix<f64>,
    options: &DesignOptions,
) -> Result<Design, DesignError> {
    check_options(options)?;
    two_stage(options, true, |o| solve_6_1_21(model, k, beta, o, Some(l1)))
}

#[allow(clippy::too_many_lines)]
fn solve_6_1_21(
    model: &Model,
    k: &DMatrix<f64>,
    beta: f64,
    options: &DesignOptions,
    given_l1: Option<&DMatrix<f64>>,
) -> Result<Design, DesignError> {
    let method = Method::JointStochastic6_1_21;
    let label = method.label();
    let sdp_err = |source: SdpError| DesignError::Sdp {
        method: label,
        source,
    };
    let (Some(rule), true) = (model.rules.first(), model.rules.len() == 1) else {
        return Err(DesignError::Unsupported {
            class: model.class_name(),
            detail: "(6-1-21) is for one-rule models".into(),
        });
    };
    let Some(w) = rule.w.clone() else {
        return Err(DesignError::Unsupported {
            class: model.class_name(),
            detail: "(6-1-21) needs the Brownian term W".into(),
        });
    };
    let n = model.n();
    if k.shape() != (model.m(), n) {
        return Err(DesignError::InvalidOption(format!(
            "K must be {}×{n}, got {}×{}",
            model.m(),
            k.nrows(),
            k.ncols()
        )));
    }
    if !(beta.is_finite() && beta > 1.0) {
        return Err(DesignError::InvalidOption(format!(
            "β must be > 1, got {beta}"
        )));
    }
    let aug = Augmented::new(model)?;
    let basis = DecouplingBasis::of(&aug, DEFAULT_RANK_TOLERANCE)?;
    let fixed = FixedGains::new(&aug, basis.h_particular())?;
    let nb = aug.n_bar();
    let l_f = aug.l_f;
    let a_cl = &rule.a + &rule.b * k;
    let Some(cl_eigs) = eigenvalues(&a_cl) else {
        return Err(DesignError::InvalidOption(
            "the eigenvalues of A + BK did not converge".into(),
        ));
    };
    let theta_l = -cl_eigs.iter().map(|e| e.0).fold(f64::INFINITY, f64::min);
    if cl_eigs.iter().any(|e| e.0 >= 0.0) {
        return Err(DesignError::InvalidOption(
            "A + BK is not Hurwitz (theorem 6.1.1 needs θ_l > 0 and a stable plant)".into(),
        ));
    }
    let a_rate = options.decay_rate.unwrap_or(beta * theta_l);
    // J_0 = [I_n 0 0], J_2 = [0 0 I_lf].
    let mut j0 = DMatrix::zeros(n, nb);
    j0.view_mut((0, 0), (n, n)).fill_with_identity();
    let mut j2 = DMatrix::zeros(l_f, nb);
    j2.view_mut((0, n + l_f), (l_f, l_f)).fill_with_identity();
    let b_e = &rule.b * k * &j0 - &rule.b_f * &j2;
    let d_e = &model.d_f * &j2;
    let c = &rule.c;
    let t = &fixed.t;
    // W̄ = [W; 0; 0] (n̄×n); TW̄.
    let mut w_bar = DMatrix::zeros(nb, n);
    w_bar.view_mut((0, 0), (n, n)).copy_from(&w);
    let tw = t * &w_bar;
    let ar = &aug.rules[0];
    let (l_d1, l_d2) = (rule.b_d1.ncols(), rule.b_d2.ncols());

    let mut lmi = LmiProblem::new();
    let p = lmi.symmetric("P", n);
    let q = lmi.symmetric("Q", n);
    let pb = lmi.symmetric("P̄", nb);
    let qb = lmi.symmetric("Q̄", nb);
    if let Some(l1) = given_l1
        && l1.shape() != (nb, aug.p)
    {
        return Err(DesignError::InvalidOption(format!(
            "L_1 must be {nb}×{}, got {}×{}",
            aug.p,
            l1.nrows(),
            l1.ncols()
        )));
    }
    // Y = P̄L_1: a variable, or P̄ times the given gain.
    let y_var = given_l1.is_none().then(|| lmi.matrix("Y", nb, aug.p));
    let y_expr = match (y_var, given_l1) {
        (Some(v), _) => Expr::from(v),
        (None, Some(l1)) => pb * l1,
        (None, None) => Expr::zeros(nb, aug.p),
    };
    // γ₁ = s·γ₁⁰, γ₂ = s·γ₂⁰ with the ratio of the class parameters; s² is the variable.
    let s2 = (options.gamma == Gamma::Minimize).then(|| lmi.scalar("s²"));
    let scale = match options.gamma {
        Gamma::Fixed(s) => s,
        Gamma::Minimize => 1.0,
    };
    let neg = |g0: f64, k: usize| -> Expr {
        let eye = DMatrix::identity(k, k);
        match s2 {
            Some(v) => -(v * &(eye * (g0 * g0))),
            None => Expr::constant(eye * (-(scale * g0).powi(2))),
        }
    };
    let omega11 = he(p * &a_cl)
        + Expr::product(&w.transpose(), p, &w)
        + Expr::product(&tw.transpose(), pb, &tw)
        + Expr::from(q)
        + Expr::constant(c.transpose() * c);
    let pr = pb * &fixed.a1[0] - y_expr * &aug.c_bar;
    let omega22 = he(pr.clone()) + Expr::from(qb) + Expr::constant(d_e.transpose() * &d_e);
    let mut sizes = vec![n, nb];
    if l_d1 > 0 {
        sizes.push(l_d1);
    }
    if l_d2 > 0 {
        sizes.push(l_d2);
    }
    let mut bm = BlockMatrix::new(&sizes)
        .block(0, 0, omega11)
        .block(0, 1, -(p * &b_e) + Expr::constant(c.transpose() * &d_e))
        .block(1, 1, omega22);
    let mut at = 2;
    if l_d1 > 0 {
        bm = bm
            .block(0, at, p * &rule.b_d1)
            .block(at, at, neg(options.extra.gamma1, l_d1));
        at += 1;
    }
    if l_d2 > 0 {
        bm = bm
            .block(0, at, p * &rule.b_d2)
            .block(1, at, pb * &(t * &ar.b_d2_bar))
            .block(at, at, neg(options.extra.gamma2, l_d2));
    }
    let main_id = lmi
        .negative_definite("(6-1-21)", bm, options.margin)
        .map_err(sdp_err)?;
    let strip_id = lmi
        .negative_definite(
            "(6-1-22)",
            he(pr.clone()) + 2.0 * a_rate * Expr::from(pb),
            options.margin,
        )
        .map_err(sdp_err)?;
    // The disk `|s − centre| < radius` for every eigenvalue of R: [−ρP̄, P̄(R − cI); *, −ρP̄] ≺ 0.
    let disk_id = match options.disk {
        Some(d) => {
            let bm = BlockMatrix::new(&[nb, nb])
                .block(0, 0, -d.radius * Expr::from(pb))
                .block(0, 1, pr.clone() - d.centre * Expr::from(pb))
                .block(1, 1, -d.radius * Expr::from(pb));
            Some(
                lmi.negative_definite("disk", bm, options.margin)
                    .map_err(sdp_err)?,
            )
        }
        None => None,
    };
    let mut pos_ids = Vec::with_capacity(4);
    for (name, v) in [("P ≻ 0", p), ("Q ≻ 0", q), ("P̄ ≻ 0", pb), ("Q̄ ≻ 0", qb)] {
        pos_ids.push((
            v,
            lmi.positive_definite(name, v, options.margin)
                .map_err(sdp_err)?,
        ));
    }
    if let Some(v) = s2 {
        lmi.minimize(v).map_err(sdp_err)?;
    }
    let scaling = match options
        .scale
        .then(|| joint_scaling(&fixed, &a_cl, &w, c))
        .flatten()
    {
        Some(scale) => {
            let root = scale.level.sqrt();
            let mut scaling = Scaling::new(&lmi);
            let d_rows = |k: usize, g0: f64| DVector::from_element(k, 1.0 / (g0 * root));
            let x_cong = scale.x.map(|v| v / root);
            let x_bar_cong = scale.x_bar.map(|v| v / root);
            let mut parts = vec![x_cong.clone(), x_bar_cong.clone()];
            if l_d1 > 0 {
                parts.push(d_rows(l_d1, options.extra.gamma1));
            }
            if l_d2 > 0 {
                parts.push(d_rows(l_d2, options.extra.gamma2));
            }
            let refs: Vec<&DVector<f64>> = parts.iter().collect();
            // P = D P̃ D with D = diag(√c / t).
            let x_sub = scale.x.map(|v| root / v);
            let x_bar_sub = scale.x_bar.map(|v| root / v);
            scaling
                .congruence(main_id, &stack(&refs))
                .and_then(|s| s.congruence(strip_id, &x_bar_cong))
                .map_err(sdp_err)?;
            if let Some(y) = y_var {
                // Y = P̄L_1 = (c·T̄⁻¹) Ỹ.
                scaling
                    .full(
                        y,
                        &scale.x_bar.map(|v| scale.level / v),
                        &DVector::from_element(aug.p, 1.0),
                    )
                    .map_err(sdp_err)?;
            }
            if let Some(v) = s2 {
                scaling.scalar(v, scale.level).map_err(sdp_err)?;
            }
            if let Some(id) = disk_id {
                scaling
                    .congruence(id, &stack(&[&x_bar_cong, &x_bar_cong]))
                    .map_err(sdp_err)?;
            }
            for (v, id) in pos_ids {
                let (sub, cong) = if v == p || v == q {
                    (&x_sub, &x_cong)
                } else {
                    (&x_bar_sub, &x_bar_cong)
                };
                scaling
                    .symmetric(v, sub)
                    .and_then(|s| s.congruence(id, cong))
                    .map_err(sdp_err)?;
            }
            Some(scaling)
        }
        None => None,
    };
    let detail = format!(
        "a = {a_rate} (β = {beta}, θ_l = {theta_l}), γ₁ = s·{}, γ₂ = s·{} with s {}",
        options.extra.gamma1,
        options.extra.gamma2,
        match options.gamma {
            Gamma::Fixed(s) => format!("= {s}"),
            Gamma::Minimize => "minimised".to_owned(),
        }
    );
    let settings = SolveSettings::default();
    // Scaled first; where clarabel stops there without an answer (or one that fails the
    // check), the unscaled problem, whose answer or verdict then stands.
    let solution = match &scaling {
        Some(scaling) => match lmi.solve_scaled(scaling, &settings) {
            Err(SdpError::NotSolved { .. } | SdpError::VerificationFailed { .. }) => {
                lmi.solve(&settings)
            }
            r => r,
        },
        None => lmi.solve(&settings),
    }
    .map_err(|source| DesignError::from_solve(label, detail, source))?;
    let (pb_sym, p_min, chol) = lyapunov_factor(label, "P̄", solution.value(pb).map_err(sdp_err)?)?;
    let l1 = match (y_var, given_l1) {
        (Some(y), _) => chol.solve(solution.value(y).map_err(sdp_err)?),
        (None, Some(l1)) => l1.clone(),
        (None, None) => DMatrix::zeros(nb, aug.p),
    };
    let gains = fixed.complete(&aug, &[l1])?;
    let gamma = match s2 {
        Some(v) => solution.scalar(v).map_err(sdp_err)?.max(0.0).sqrt(),
        None => scale,
    };
    let opts = DesignOptions {
        decay_rate: Some(a_rate),
        ..*options
    };
    verified(
        Candidate {
            kind: method,
            error_method: label,
            gains,
            p: pb_sym,
            p_min,
            n: None,
            gamma: Some(gamma),
            info: solution.info.clone(),
            lmis: lmi_checks(&solution),
        },
        &opts,
        Vec::new(),
    )
}

/// The scalings of (6-1-21)/(6-1-22) (see [`joint_scaling`]).
struct JointScaling {
    /// Plant-state factors `t` (`n`): `x = diag(t)·x̃`.
    x: DVector<f64>,
    /// Augmented-state factors `t̄` (`n̄`): `ē = diag(t̄)·ẽ`.
    x_bar: DVector<f64>,
    /// The level `c > 0` of the Lyapunov matrices: `P = c·T⁻¹P̃T⁻¹`.
    level: f64,
}

/// The scaling of [`design_6_1_21`] with [`DesignOptions::scale`].
///
/// * States: `t̄` is [`state_scaling`] (half balancing of `|TĀ|`), `t` its first `n` entries
///   (the plant part of the augmented state, so that `B_e = −B_fJ_2` and `TW̄` keep their
///   relative scale).
/// * Level: `c = λ_max(X)` with `X` the solution of the stochastic Lyapunov equation
///   `X Ã + ÃᵀX + W̃ᵀXW̃ + C̃ᵀC̃ = 0` in the scaled coordinates (`Ã = T⁻¹(A + BK)T`,
///   `W̃ = T⁻¹WT`, `C̃ = CT`): the output-energy bound that `P̃` of (6-1-21) must exceed
///   (its (1,1) block contains `he(P(A + BK)) + WᵀPW + CᵀC`). Without it the constant
///   `C̃ᵀC̃` of a plant with slow modes (the drive train of (7-4-1): rigid mode −0.0072 1/s,
///   `ω_g` ≈ 95·`ω_r`) puts `P̃` near 10⁹ while the margin is 10⁻⁶, beyond clarabel's relative
///   tolerances. `c = 1` when the equation has no positive definite solution.
///
/// The LMIs are solved for `P̃ = T P T / c`, `Q̃` likewise, `P̄̃ = T̄ P̄ T̄ / c`, `Q̄̃` likewise,
/// `Ỹ = T̄ Y / c`, `s̃² = s²/c`, with the congruences `diag(t, t̄, 1/γ₁⁰, 1/γ₂⁰)/√c` on (6-1-21),
/// `t̄/√c` on (6-1-22) and the matching factors on `P, Q, P̄, Q̄ ≻ 0`. Congruences do not change
/// whether a matrix is negative definite, so the scaled problem is the same problem; the
/// margin applies to the scaled matrices ([`crate::sdp::scaling`]) and the answer is verified
/// on the original data. Where clarabel stops on the scaled problem without an answer (or
/// with one that fails the check), the unscaled problem is solved and its answer or verdict
/// stands.
fn joint_scaling(
    fixed: &FixedGains,
    a_cl: &DMatrix<f64>,
    w: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> Option<JointScaling> {
    let n = a_cl.nrows();
    let mut x_bar = state_scaling(fixed)?;
    // A fault state sits at the end of the integrator chain ḟ → f → plant, whose ḟ row is
    // zero, so balancing cannot size it; size it so that the fault enters the scaled plant
    // with unit gain (`‖T⁻¹(TĀ)_{x,f}‖ = 1`; the drive train's `B_f = −1/J_g` in N·m makes
    // `t_f ≈ 2.5·10⁴`), and `ḟ` alike (unit gain along the chain).
    let l_f = (fixed.t.nrows() - n) / 2;
    for j in 0..l_f {
        let col = n + l_f + j;
        let gain = (0..n)
            .map(|i| fixed.a1[0][(i, col)] / x_bar[i])
            .fold(0.0_f64, f64::hypot);
        if gain.is_finite() && gain > 0.0 {
            x_bar[col] = 1.0 / gain;
            x_bar[n + j] = 1.0 / gain;
        }
    }
    let x = x_bar.rows(0, n).into_owned();
    let t = DMatrix::from_diagonal(&x);
    let t_inv = DMatrix::from_diagonal(&x.map(|v| 1.0 / v));
    let level = stochastic_gramian_max(&(&t_inv * a_cl * &t), &(&t_inv * w * &t), &(c * &t))
        .filter(|l| l.is_finite() && *l > 0.0)
        .unwrap_or(1.0);
    Some(JointScaling { x, x_bar, level })
}

/// `λ_max(X)` for `XA + AᵀX + WᵀXW + CᵀC = 0` (Kronecker form, `n² × n²`), or `None` when the
/// equation is singular or `X` is not positive definite.
fn stochastic_gramian_max(a: &DMatrix<f64>, w: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<f64> {
    let n = a.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    // vec(XA) = (Aᵀ ⊗ I) vec X, vec(AᵀX) = (I ⊗ Aᵀ) vec X, vec(WᵀXW) = (Wᵀ ⊗ Wᵀ) vec X.
    let op = a.transpose().kronecker(&eye)
        + eye.kronecker(&a.transpose())
        + w.transpose().kronecker(&w.transpose());
    let rhs = -(c.transpose() * c);
    let rhs = DVector::from_column_slice(rhs.as_slice());
    let sol = op.lu().solve(&rhs)?;
    let x = DMatrix::from_column_slice(n, n, sol.as_slice());
    let sym = (&x + x.transpose()) * 0.5;
    let eig = nalgebra::SymmetricEigen::new(sym).eigenvalues;
    (eig.min() > 0.0).then(|| eig.max())
}

/// Scalars of theorem 6.4.3 that the thesis leaves to the designer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlidingParams {
    /// `σ > 0` of (6-4-38)/(6-4-42) (splits the closed-loop Lyapunov inequality between the
    /// two stages).
    pub sigma: f64,
    /// `γ` of (6-4-25), `> γ₁`.
    pub gamma: f64,
    /// `γ₁` of (6-4-38), `0 < γ₁ < γ`.
    pub gamma1: f64,
}

/// The sequential design of theorem 6.4.3 (section 6.4: T-S stochastic system with the
/// sliding-mode UIO (6-4-7)).
#[derive(Clone, Debug)]
pub struct SlidingModeDesign {
    /// Per rule `j`, the state feedback `K_j = Y_jX⁻¹` (`m×n`) of (6-4-19).
    pub k: Vec<DMatrix<f64>>,
    /// `P = X⁻¹` (`n×n`) of stage 1.
    pub p_plant: DMatrix<f64>,
    /// The observer: `L_i1 = P̄⁻¹Q_i` as `K_1`, `R_i` (6-4-10), `L_i2 = R_iH` (6-4-12);
    /// its `p` is `P̄`.
    pub observer: Design,
    /// `N` (`l_f×p`) of the sliding surface `s = Ny − NC̄x̂` (6-4-16)/(6-4-17).
    pub n: DMatrix<f64>,
    /// `L_si = TJ_1` (`n̄×l_f`), the same for every rule (the thesis's choice).
    pub l_s: DMatrix<f64>,
    /// The minimised `θ` of (6-4-53).
    pub theta: f64,
    /// `‖J_1ᵀTᵀP̄ − NC̄‖_F / ‖J_1ᵀTᵀP̄‖_F`: how far (6-4-44) is from holding.
    pub surface_residual: f64,
}

/// Theorem 6.4.3 (section 6.4), solved in its two stages.
///
/// **Stage 1**, LMIs (6-4-42) for every pair of rules `(i, j)`, as corrected below:
///
/// ```text
/// ⎡ Ψ_ij   XW_iᵀ   XCᵀ    B_di            ⎤
/// ⎢ *      −X      0      0               ⎥ ≺ 0,   X ≻ 0,
/// ⎢ *      *      −I_p    0               ⎥
/// ⎣ *      *      *      (γ₁² − γ²)I_ld   ⎦
/// Ψ_ij = A_iX + XA_iᵀ + B_iY_j + Y_jᵀB_iᵀ + σI_n,   K_j = Y_jX⁻¹,  P = X⁻¹.
/// ```
///
/// **Stage 2**, LMIs (6-4-43) for every `(i, j)` and (6-4-52), minimising `θ` (6-4-53):
///
/// ```text
/// ⎡ −σPP + W̄_iᵀTᵀP̄TW̄_i   −PB_eij + CᵀD_e ⎤ ≺ 0,    ⎡ −θI_n̄   Mᵀ    ⎤ ≺ 0,
/// ⎣ *                    Φ_i33          ⎦          ⎣ *       −I_lf ⎦
/// Φ_i33 = he(P̄TĀ_i − Q_iC̄) + D_eᵀD_e,  M = J_1ᵀTᵀP̄ − NC̄,  B_eij = B_iK_jJ_0 − B_fiJ_2,
/// L_i1 = P̄⁻¹Q_i.
/// ```
///
/// # Corrections and choices (what the thesis leaves undefined)
/// * (6-4-42) as printed has `XA_i` for `XA_iᵀ`, `Y_iᵀB_iᵀ` for `Y_jᵀB_iᵀ`, `−I_n` for the
///   `XCᵀ` block (it is `p×p`) and `PB_di` in the (1,4) block, which after the congruence
///   with `X = P⁻¹` of its own proof (6-4-46) is `B_di`. `B_di` is `[B_d1 B_d2]` of rule `i`.
/// * The `−γ₁²I` row/column of (6-4-43) has no coupling to the others, so it holds trivially
///   and is dropped.
/// * (6-4-44) is an equality the thesis only relaxes to `MᵀM ≺ θI` with `θ` minimised; the
///   design reports how far it is from holding ([`SlidingModeDesign::surface_residual`]), so
///   the sliding surface is only approximately `s = NC̄ē`.
/// * The sliding gain `u_s = (δ + ε)sgn(s)` (6-4-18) needs `δ ≥ ‖f̈‖` and `ε > 0`, which are
///   runtime choices not designed here; `L_si = TJ_1` (the thesis's choice) is returned.
/// * `σ`, `γ`, `γ₁` are not given by the thesis for its example: [`SlidingParams`].
///
/// # Parameters
/// A stochastic model (`W_i` per rule), `params`, and `options.margin` (the rest of
/// `options` is not used).
///
/// # Errors
/// [`DesignError::Unsupported`] without `W`, [`DesignError::InvalidOption`],
/// [`DesignError::Infeasible`] (either stage), [`DesignError::Verification`].
#[allow(clippy::too_many_lines)]
pub fn design_6_4_sliding(
    model: &Model,
    params: SlidingParams,
    options: &DesignOptions,
) -> Result<SlidingModeDesign, DesignError> {
    check_options(options)?;
    const S1: &str = "(6-4-42) stage 1";
    const S2: &str = "(6-4-43)+(6-4-52) stage 2";
    let SlidingParams {
        sigma,
        gamma,
        gamma1,
    } = params;
    if !(sigma > 0.0 && gamma1 > 0.0 && gamma > gamma1 && gamma.is_finite()) {
        return Err(DesignError::InvalidOption(format!(
            "theorem 6.4.3 needs σ > 0 and 0 < γ₁ < γ, got σ {sigma}, γ {gamma}, γ₁ {gamma1}"
        )));
    }
    let mut ws = Vec::with_capacity(model.rules.len());
    for rule in &model.rules {
        match &rule.w {
            Some(w) => ws.push(w.clone()),
            None => {
                return Err(DesignError::Unsupported {
                    class: model.class_name(),
                    detail: "theorem 6.4.3 needs the Brownian terms W_i".into(),
                });
            }
        }
    }
    let margin = options.margin;
    let n = model.n();
    let m = model.m();
    let p_out = model.p();
    let r = model.rules.len();
    let e1 = |source: SdpError| DesignError::Sdp { method: S1, source };
    let e2 = |source: SdpError| DesignError::Sdp { method: S2, source };
    let detail = || format!("σ = {sigma}, γ = {gamma}, γ₁ = {gamma1}");

    // Stage 1.
    let mut lmi = LmiProblem::new();
    let x = lmi.symmetric("X", n);
    let ys: Vec<_> = (0..r)
        .map(|j| lmi.matrix(&format!("Y_{}", j + 1), m, n))
        .collect();
    for (i, rule) in model.rules.iter().enumerate() {
        let b_d = {
            let (l1, l2) = (rule.b_d1.ncols(), rule.b_d2.ncols());
            let mut b = DMatrix::zeros(n, l1 + l2);
            b.view_mut((0, 0), (n, l1)).copy_from(&rule.b_d1);
            b.view_mut((0, l1), (n, l2)).copy_from(&rule.b_d2);
            b
        };
        for (j, y) in ys.iter().enumerate() {
            let psi = he(&rule.a * x + &rule.b * *y) + Expr::identity(n) * sigma;
            let mut sizes = vec![n, n, p_out];
            if b_d.ncols() > 0 {
                sizes.push(b_d.ncols());
            }
            let mut bm = BlockMatrix::new(&sizes)
                .block(0, 0, psi)
                .block(0, 1, x * &ws[i].transpose())
                .block(0, 2, x * &rule.c.transpose())
                .block(1, 1, -Expr::from(x))
                .block(2, 2, -Expr::identity(p_out));
            if b_d.ncols() > 0 {
                bm = bm.block(0, 3, Expr::constant(b_d.clone())).block(
                    3,
                    3,
                    Expr::identity(b_d.ncols()) * (gamma1 * gamma1 - gamma * gamma),
                );
            }
            lmi.negative_definite(&format!("(6-4-42) i={} j={}", i + 1, j + 1), bm, margin)
                .map_err(e1)?;
        }
    }
    lmi.positive_definite("X ≻ 0", x, margin).map_err(e1)?;
    let sol1 = lmi
        .solve(&SolveSettings::default())
        .map_err(|e| DesignError::from_solve(S1, detail(), e))?;
    let x_val = sol1.value(x).map_err(e1)?.clone();
    let Some(p_plant) = x_val.clone().try_inverse() else {
        return Err(DesignError::Verification {
            method: S1,
            failures: vec!["X is singular".into()],
        });
    };
    let mut ks = Vec::with_capacity(r);
    for y in &ys {
        ks.push(sol1.value(*y).map_err(e1)? * &p_plant);
    }

    // Stage 2.
    let aug = Augmented::new(model)?;
    let basis = DecouplingBasis::of(&aug, DEFAULT_RANK_TOLERANCE)?;
    let fixed = FixedGains::new(&aug, basis.h_particular())?;
    let nb = aug.n_bar();
    let l_f = aug.l_f;
    let t = &fixed.t;
    let mut j0 = DMatrix::zeros(n, nb);
    j0.view_mut((0, 0), (n, n)).fill_with_identity();
    let mut j1 = DMatrix::zeros(nb, l_f);
    j1.view_mut((n, 0), (l_f, l_f)).fill_with_identity();
    let mut j2 = DMatrix::zeros(l_f, nb);
    j2.view_mut((0, n + l_f), (l_f, l_f)).fill_with_identity();
    let d_e = &model.d_f * &j2;
    let c = &aug.c_bar.columns(0, n).into_owned();
    let mut lmi = LmiProblem::new();
    let pb = lmi.symmetric("P̄", nb);
    let qs: Vec<_> = (0..r)
        .map(|i| lmi.matrix(&format!("Q_{}", i + 1), nb, p_out))
        .collect();
    let nv = lmi.matrix("N", l_f, p_out);
    let theta = lmi.scalar("θ");
    let spp = &p_plant * &p_plant * sigma;
    for (i, rule) in model.rules.iter().enumerate() {
        let mut w_bar = DMatrix::zeros(nb, n);
        w_bar.view_mut((0, 0), (n, n)).copy_from(&ws[i]);
        let tw = t * &w_bar;
        let phi =
            he(pb * &fixed.a1[i] - qs[i] * &aug.c_bar) + Expr::constant(d_e.transpose() * &d_e);
        for (j, k) in ks.iter().enumerate() {
            let b_e = &rule.b * k * &j0 - &rule.b_f * &j2;
            let off = -(&p_plant * &b_e) + c.transpose() * &d_e;
            let bm = BlockMatrix::new(&[n, nb])
                .block(
                    0,
                    0,
                    Expr::constant(-spp.clone()) + Expr::product(&tw.transpose(), pb, &tw),
                )
                .block(0, 1, Expr::constant(off))
                .block(1, 1, phi.clone());
            lmi.negative_definite(&format!("(6-4-43) i={} j={}", i + 1, j + 1), bm, margin)
                .map_err(e2)?;
        }
    }
    // (6-4-52): M = J_1ᵀTᵀP̄ − NC̄.
    let jt = j1.transpose() * t.transpose();
    let m_expr = &jt * pb - nv * &aug.c_bar;
    let relax = BlockMatrix::new(&[nb, l_f])
        .block(0, 0, -(theta * &DMatrix::identity(nb, nb)))
        .block(0, 1, m_expr.transpose())
        .block(1, 1, -Expr::identity(l_f));
    lmi.negative_definite("(6-4-52)", relax, 0.0).map_err(e2)?;
    lmi.positive_definite("P̄ ≻ 0", pb, margin).map_err(e2)?;
    lmi.minimize(theta).map_err(e2)?;
    let sol2 = lmi
        .solve(&SolveSettings::default())
        .map_err(|e| DesignError::from_solve(S2, detail(), e))?;
    let (pb_sym, p_min, chol) = lyapunov_factor(S2, "P̄", sol2.value(pb).map_err(e2)?)?;
    let mut l1 = Vec::with_capacity(r);
    for q in &qs {
        l1.push(chol.solve(sol2.value(*q).map_err(e2)?));
    }
    let gains = fixed.complete(&aug, &l1)?;
    let n_val = sol2.value(nv).map_err(e2)?.clone();
    let lhs = &jt * &pb_sym;
    let surface_residual = (&lhs - &n_val * &aug.c_bar).norm() / lhs.norm().max(f64::MIN_POSITIVE);
    let theta_val = sol2.scalar(theta).map_err(e2)?;
    let mut lmis = lmi_checks(&sol1);
    lmis.extend(lmi_checks(&sol2));
    let observer = verified(
        Candidate {
            kind: Method::SlidingMode6_4,
            error_method: S2,
            gains,
            p: pb_sym,
            p_min,
            n: None,
            gamma: Some(gamma),
            info: sol2.info.clone(),
            lmis,
        },
        options,
        Vec::new(),
    )?;
    Ok(SlidingModeDesign {
        k: ks,
        p_plant,
        observer,
        n: n_val,
        l_s: t * &j1,
        theta: theta_val,
        surface_residual,
    })
}
