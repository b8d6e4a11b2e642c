//! LMI (5-3-14) of theorems 5.3.1/5.3.2: the stochastic quadratic inner-bounded system
//! (5-3-1).

use estimation::augmented::Augmented;
use estimation::gains::{DecouplingBasis, FixedGains};
use estimation::linalg::DEFAULT_RANK_TOLERANCE;
use estimation::model::{Model, Nonlinearity};
use nalgebra::DMatrix;

use super::observer::{Candidate, check_options, lmi_checks, lyapunov_factor, two_stage, verified};
use super::{Design, DesignError, DesignOptions, Gamma, Method};
use crate::sdp::{BlockMatrix, Expr, LmiProblem, SdpError, SolveSettings, he};

/// Designs `K_1` with LMI (5-3-14) (theorems 5.3.1 and 5.3.2; stochastic system (5-3-1) with
/// `g` quadratic inner-bounded (5-3-3), `H = H*` of (5-3-13)), as re-derived from the proof
/// (see below), with `Ē = [I_n; 0]` (`n̄×n`):
///
/// ```text
/// ⎡ Λ + 2αP   PTĒ + τρ₂Ē   PTB̄_d2     −YG        0                    ⎤
/// ⎢ *         −2τI_n        0          0          0                    ⎥
/// ⎢ *         *            −γ̄₁²I_ld2   0          0                    ⎥ ≺ 0,
/// ⎢ *         *            *          −γ̄₁²I_q     0                    ⎥
/// ⎣ *         *            *          *          W̃ᵀPW̃ − γ̄₁²I_{n̄+q}    ⎦
/// Λ = Ā_1ᵀP + PĀ_1 − C̄ᵀYᵀ − YC̄ + 2τρ₁ĒĒᵀ + Q,   W̃ = [TW̄  −HG],   P ≻ 0,  Q ⪰ I,  τ > 0.
/// ```
///
/// # What is read differently from the print (and why)
/// * The nonlinearity acts on the plant states only: `g̃ = ḡ(x) − ḡ(x̂) = Ēg̃_x` with
///   `g̃_x = g(x) − g(x̂) ∈ R^n`, and (5-3-3) bounds `g̃_x` by `e_x = Ēᵀē` only. The proof's
///   (5-3-17) (thesis line 1516) writes `2τ(ρ₁ēᵀē + ρ₂ēᵀg̃ − g̃ᵀg̃) ≥ 0` with the whole
///   augmented error `ē` and `g̃` of size `2n̄` (printed `I_{2n̄}`); that is implied by (5-3-3)
///   only for `ρ₁ ≥ 0` (conservatively), and is false for `ρ₁ < 0`, where it credits the
///   fault-estimate errors with a dissipation `2τρ₁|e_f|²` that no nonlinearity provides (with
///   the printed form and example 5.5.2's `ρ₁ = −7` the LMI is feasible but admits a
///   non-Hurwitz `R`). The S-procedure term used here is `2τ(ρ₁e_xᵀe_x + ρ₂e_xᵀg̃_x − g̃_xᵀg̃_x)`,
///   hence the `ĒĒᵀ`, `Ē` and `I_n` blocks.
/// * The print has `−γ̄₁²` (scalar) for `w` and `I_{n̄+1}` for `x̃`, i.e. one Brownian motion;
///   the example models have `G` `p×q` with `q > 1`, so the blocks are `I_q` and `I_{n̄+q}`
///   (`W̃` is `n̄×(n̄+q)`). Without `G` the `w` block and the `−HG` columns are dropped.
/// * The bound: (5-3-25) gives `√λ_min(Q)·E‖ē‖ ≤ γ̄₁E‖v‖`, but (5-3-26) writes
///   `γ̄ = γ̄₁/λ_min(Q)` (the square root is missing). Here `Q ⪰ I` is imposed, so that
///   `γ̄ ≤ γ̄₁` whichever reading: [`DesignOptions::gamma`] is `γ̄₁` and is an upper bound
///   of the thesis's `γ̄` (e.g. `γ̄ = 9` of example 5.5.2).
///
/// # Parameters
/// * `model`: a one-rule model with Brownian terms (`W`, optionally `G`); `ρ₁, ρ₂` from a
///   quadratic inner-bounded class, or `g = 0` for a linear drift (then the `g̃` row and
///   column and `τ` are dropped). A Lipschitz drift is refused.
/// * `options`: `γ̄₁` fixed or minimised, `α` (adds `2αP`), disk, margin. `free_n` and
///   `scale` are ignored (limitation: no state scaling for this LMI yet).
///
/// # Decision variables
/// `P`, `Q` (`n̄×n̄`, symmetric), `Y = PK_1` (`n̄×p`), `τ` (scalar), `γ̄₁²` when minimised.
///
/// # Returns
/// `K_1 = P⁻¹Y`, `R` (5-3-10), `K_2 = RH` (5-3-12); `gamma` = `γ̄₁`.
///
/// # Errors
/// [`DesignError::Unsupported`] (no Brownian terms, several rules, Lipschitz drift),
/// [`DesignError::Infeasible`], [`DesignError::Verification`] (which includes a non-Hurwitz
/// `R`).
///
/// # Limitations
/// With `ρ₁ ≥ 0`, `g̃ = 0` is admissible and the LMI implies `he(PR) ≺ 0`, so `R` is Hurwitz.
/// With `ρ₁ < 0` it does not (the certificate then relies on the nonlinearity), so the extra
/// LMI `he(PR) + 2αP ≺ 0` (same `P`) is added: conservative, and not in the thesis.
/// Example 5.5.2 as printed (`ρ₁ = −7`, which (5-3-3) does not allow for its `g` near the
/// origin) is infeasible with this LMI at every `γ̄₁`, with or without that extra LMI; see
/// the tests `example_5_5_2_*` of `tests/thesis_lmis.rs`.
pub fn design_5_3_14(model: &Model, options: &DesignOptions) -> Result<Design, DesignError> {
    check_options(options)?;
    let unsupported = |detail: &str| DesignError::Unsupported {
        class: model.class_name(),
        detail: detail.to_owned(),
    };
    if model.rules.len() != 1 {
        return Err(unsupported("(5-3-14) is for one-rule models; see (5-4-15)"));
    }
    if model.stochastic.is_none() {
        return Err(unsupported("(5-3-14) needs the Brownian terms W (and G)"));
    }
    let (rho1, rho2, with_g) = match model.nonlinearity {
        Nonlinearity::QuadraticInnerBounded { rho1, rho2 } => (rho1, rho2, true),
        Nonlinearity::Linear => (0.0, 0.0, false),
        _ => {
            return Err(unsupported(
                "(5-3-14) needs a quadratic inner-bounded or linear drift",
            ));
        }
    };
    two_stage(options, true, |o| solve_once(model, o, rho1, rho2, with_g))
}

#[allow(clippy::too_many_lines)]
fn solve_once(
    model: &Model,
    options: &DesignOptions,
    rho1: f64,
    rho2: f64,
    with_g: bool,
) -> Result<Design, DesignError> {
    let method = Method::StochasticQib5_3_14;
    let label = method.label();
    let sdp_err = |source: SdpError| DesignError::Sdp {
        method: label,
        source,
    };
    let aug = Augmented::new(model)?;
    let basis = DecouplingBasis::of(&aug, DEFAULT_RANK_TOLERANCE)?;
    let fixed = FixedGains::new(&aug, basis.h_particular())?;
    let nb = aug.n_bar();
    let n = aug.n;
    let p_out = aug.p;
    let c_bar = &aug.c_bar;
    let rule = aug.rules.first().ok_or(DesignError::Augment(
        estimation::augmented::AugmentError::Empty,
    ))?;
    let w_bar = rule.w_bar.clone().unwrap_or_else(|| DMatrix::zeros(nb, nb));
    let g_mat = aug.g.clone().unwrap_or_else(|| DMatrix::zeros(p_out, 0));
    let q = g_mat.ncols();
    let l_d2 = rule.b_d2_bar.ncols();
    let t = &fixed.t;
    let h = &fixed.h;
    // W̃ = [TW̄  −HG]  (n̄×(n̄+q)).
    let mut w_tilde = DMatrix::zeros(nb, nb + q);
    w_tilde.view_mut((0, 0), (nb, nb)).copy_from(&(t * &w_bar));
    if q > 0 {
        w_tilde
            .view_mut((0, nb), (nb, q))
            .copy_from(&(-(h * &g_mat)));
    }

    let mut lmi = LmiProblem::new();
    let p = lmi.symmetric("P", nb);
    let qv = lmi.symmetric("Q", nb);
    let y = lmi.matrix("Y", nb, p_out);
    let tau = with_g.then(|| lmi.scalar("τ"));
    let g2 = (options.gamma == Gamma::Minimize).then(|| lmi.scalar("γ̄₁²"));
    let neg_gamma = |k: usize| -> Expr {
        let eye = DMatrix::identity(k, k);
        match (g2, options.gamma) {
            (Some(v), _) => -(v * &eye),
            (None, Gamma::Fixed(g)) => Expr::constant(eye * (-g * g)),
            (None, Gamma::Minimize) => Expr::constant(-eye),
        }
    };
    // Ē = [I_n; 0]: g̃ = Ēg̃_x, e_x = Ēᵀē.
    let mut e_state = DMatrix::<f64>::zeros(nb, n);
    e_state.view_mut((0, 0), (n, n)).fill_with_identity();
    let pr = p * &fixed.a1[0] - y * c_bar;
    let mut lam = he(pr.clone()) + Expr::from(qv);
    if let Some(tau) = tau {
        lam = lam + tau * &(&e_state * e_state.transpose() * (2.0 * rho1));
    }
    if let Some(a) = options.decay_rate
        && a > 0.0
    {
        lam = lam + 2.0 * a * Expr::from(p);
    }
    let mut sizes = vec![nb];
    let mut blocks: Vec<(Expr, Expr)> = Vec::new();
    if let Some(tau) = tau {
        sizes.push(n);
        blocks.push((
            p * &(t * &e_state) + tau * &(&e_state * rho2),
            -(tau * &(DMatrix::identity(n, n) * 2.0)),
        ));
    }
    if l_d2 > 0 {
        sizes.push(l_d2);
        blocks.push((p * &(t * &rule.b_d2_bar), neg_gamma(l_d2)));
    }
    if q > 0 {
        sizes.push(q);
        blocks.push((-(y * &g_mat), neg_gamma(q)));
    }
    sizes.push(nb + q);
    blocks.push((
        Expr::zeros(nb, nb + q),
        Expr::product(&w_tilde.transpose(), p, &w_tilde) + neg_gamma(nb + q),
    ));
    let mut bm = BlockMatrix::new(&sizes).block(0, 0, lam);
    for (j, (off, diag)) in blocks.into_iter().enumerate() {
        bm = bm.block(0, j + 1, off).block(j + 1, j + 1, diag);
    }
    lmi.negative_definite(label, bm, options.margin)
        .map_err(sdp_err)?;
    if with_g && rho1 < 0.0 {
        // With ρ₁ < 0, g̃ = 0 is not admissible and the LMI does not bound he(PR); R Hurwitz
        // is imposed separately.
        let mut lyap = he(pr.clone());
        if let Some(a) = options.decay_rate
            && a > 0.0
        {
            lyap = lyap + 2.0 * a * Expr::from(p);
        }
        lmi.negative_definite("R Hurwitz: he(PR) ≺ 0", lyap, options.margin)
            .map_err(sdp_err)?;
    }
    if let Some(d) = options.disk {
        let off = pr - d.centre * Expr::from(p);
        let bm = BlockMatrix::new(&[nb, nb])
            .block(0, 0, -d.radius * Expr::from(p))
            .block(0, 1, off)
            .block(1, 1, -d.radius * Expr::from(p));
        lmi.negative_definite("disk rule 1", bm, options.margin)
            .map_err(sdp_err)?;
    }
    lmi.positive_definite("P ≻ 0", p, options.margin)
        .map_err(sdp_err)?;
    // Q ⪰ I (see the function's documentation).
    lmi.positive_definite("Q ⪰ I", Expr::from(qv) - Expr::identity(nb), 0.0)
        .map_err(sdp_err)?;
    if let Some(tau) = tau {
        lmi.positive_definite("τ > 0", tau, options.margin)
            .map_err(sdp_err)?;
    }
    if let Some(v) = g2 {
        lmi.minimize(v).map_err(sdp_err)?;
    }
    let detail = match options.gamma {
        Gamma::Fixed(g) => format!("γ̄₁ = {g}, ρ₁ = {rho1}, ρ₂ = {rho2}"),
        Gamma::Minimize => format!("γ̄₁ minimised, ρ₁ = {rho1}, ρ₂ = {rho2}"),
    };
    let solution = lmi
        .solve(&SolveSettings::default())
        .map_err(|source| DesignError::from_solve(label, detail, source))?;
    let (p_sym, p_min, chol) = lyapunov_factor(label, "P", solution.value(p).map_err(sdp_err)?)?;
    let k1 = chol.solve(solution.value(y).map_err(sdp_err)?);
    let gains = fixed.complete(&aug, &[k1])?;
    let gamma = match (g2, options.gamma) {
        (Some(v), _) => solution.scalar(v).map_err(sdp_err)?.max(0.0).sqrt(),
        (None, Gamma::Fixed(g)) => g,
        (None, Gamma::Minimize) => f64::NAN,
    };
    verified(
        Candidate {
            kind: method,
            error_method: label,
            gains,
            p: p_sym,
            p_min,
            n: None,
            gamma: Some(gamma),
            info: solution.info.clone(),
            lmis: lmi_checks(&solution),
        },
        options,
        Vec::new(),
    )
}

/// Designs `K_i1` (per rule) with LMIs (5-4-15) of theorem 5.4.1 (stochastic T-S system
/// (5-4-5), `H = H*` of (5-4-13)), `v = [d_2; d_s; ḋ_s; x̄]`, for every rule `i`:
///
/// ```text
/// ⎡ Λ_i + 2αP   PTB̄_di2     −Y_iD_d    −PHD_d     0     ⎤
/// ⎢ *           −γ̄²I_ld2     0          0          0     ⎥
/// ⎢ *           *           −γ̄²I_s      0          0     ⎥ ≺ 0,
/// ⎢ *           *           *          −γ̄²I_s      0     ⎥
/// ⎣ *           *           *          *          Π_i   ⎦
/// Λ_i = I_n̄ + Ā_i1ᵀP + PĀ_i1 − C̄ᵀY_iᵀ − Y_iC̄ + P̄,   Π_i = W̄_iᵀTᵀPTW̄_i − γ̄²I_n̄,
/// P ≻ 0,  P̄ ≻ 0.
/// ```
///
/// # What is read differently from the print (and why)
/// * The (1,2) block is printed `(I − HC̄)B̄_di2` without `P`; the proof (5-4-17) has
///   `2ēᵀPTB̄_di2d_2`, so the block is `PTB̄_di2`.
/// * `Π_i` is printed with `γ²`; the only attenuation level of the theorem is `γ̄`, used here.
/// * (5-4-5) has `y = C̄x̄ + d_s` (`D_d = I_p`); a model with `D_d` uses it (`−Y_iD_d`,
///   `−PHD_d`), one without uses `I_p`.
///
/// # Parameters
/// * `model`: a stochastic model (`W_i` per rule), one or more rules, linear local drifts;
/// * `options`: `γ̄` fixed or minimised, `α`, disk, margin (`free_n`, `scale` ignored).
///
/// # Decision variables
/// `P`, `P̄` (`n̄×n̄`), `Y_i = PK_i1` (`n̄×p` per rule), `γ̄²` when minimised.
///
/// # Returns
/// `K_i1 = P⁻¹Y_i`, `R_i = Ā_i1 − K_i1C̄` (5-4-9), `K_i2 = R_iH` (5-4-11).
///
/// # Errors
/// [`DesignError::Unsupported`] without Brownian terms, [`DesignError::Infeasible`],
/// [`DesignError::Verification`].
pub fn design_5_4_15(model: &Model, options: &DesignOptions) -> Result<Design, DesignError> {
    check_options(options)?;
    if model.stochastic.is_none() {
        return Err(DesignError::Unsupported {
            class: model.class_name(),
            detail: "(5-4-15) needs the Brownian terms W_i".into(),
        });
    }
    two_stage(options, true, |o| solve_5_4_15(model, o))
}

#[allow(clippy::too_many_lines)]
fn solve_5_4_15(model: &Model, options: &DesignOptions) -> Result<Design, DesignError> {
    let method = Method::StochasticTs5_4_15;
    let label = method.label();
    let sdp_err = |source: SdpError| DesignError::Sdp {
        method: label,
        source,
    };
    let aug = Augmented::new(model)?;
    let basis = DecouplingBasis::of(&aug, DEFAULT_RANK_TOLERANCE)?;
    let fixed = FixedGains::new(&aug, basis.h_particular())?;
    let nb = aug.n_bar();
    let p_out = aug.p;
    let c_bar = &aug.c_bar;
    let t = &fixed.t;
    let h = &fixed.h;
    let d_d = if aug.d_d.ncols() > 0 && !aug.output_blended {
        aug.d_d.clone()
    } else {
        DMatrix::identity(p_out, p_out)
    };
    let s = d_d.ncols();
    let mut lmi = LmiProblem::new();
    let p = lmi.symmetric("P", nb);
    let p_bar = lmi.symmetric("P̄", nb);
    let ys: Vec<_> = (0..aug.rules.len())
        .map(|i| lmi.matrix(&format!("Y_{}", i + 1), nb, p_out))
        .collect();
    let g2 = (options.gamma == Gamma::Minimize).then(|| lmi.scalar("γ̄²"));
    let neg_gamma = |k: usize| -> Expr {
        let eye = DMatrix::identity(k, k);
        match (g2, options.gamma) {
            (Some(v), _) => -(v * &eye),
            (None, Gamma::Fixed(g)) => Expr::constant(eye * (-g * g)),
            (None, Gamma::Minimize) => Expr::constant(-eye),
        }
    };
    for (i, (rule, y)) in aug.rules.iter().zip(&ys).enumerate() {
        let pr = p * &fixed.a1[i] - *y * c_bar;
        let mut lam = he(pr.clone()) + Expr::from(p_bar) + Expr::identity(nb);
        if let Some(a) = options.decay_rate
            && a > 0.0
        {
            lam = lam + 2.0 * a * Expr::from(p);
        }
        let l_d2 = rule.b_d2_bar.ncols();
        let mut sizes = vec![nb];
        let mut blocks: Vec<(Expr, Expr)> = Vec::new();
        if l_d2 > 0 {
            sizes.push(l_d2);
            blocks.push((p * &(t * &rule.b_d2_bar), neg_gamma(l_d2)));
        }
        sizes.push(s);
        blocks.push((-(*y * &d_d), neg_gamma(s)));
        sizes.push(s);
        blocks.push((-(p * &(h * &d_d)), neg_gamma(s)));
        if let Some(w) = &rule.w_bar {
            let tw = t * w;
            sizes.push(nb);
            blocks.push((
                Expr::zeros(nb, nb),
                Expr::product(&tw.transpose(), p, &tw) + neg_gamma(nb),
            ));
        }
        let mut bm = BlockMatrix::new(&sizes).block(0, 0, lam);
        for (j, (off, diag)) in blocks.into_iter().enumerate() {
            bm = bm.block(0, j + 1, off).block(j + 1, j + 1, diag);
        }
        let name = format!("{label} rule {}", i + 1);
        lmi.negative_definite(&name, bm, options.margin)
            .map_err(sdp_err)?;
        if let Some(d) = options.disk {
            let off = pr - d.centre * Expr::from(p);
            let bm = BlockMatrix::new(&[nb, nb])
                .block(0, 0, -d.radius * Expr::from(p))
                .block(0, 1, off)
                .block(1, 1, -d.radius * Expr::from(p));
            lmi.negative_definite(&format!("disk rule {}", i + 1), bm, options.margin)
                .map_err(sdp_err)?;
        }
    }
    lmi.positive_definite("P ≻ 0", p, options.margin)
        .map_err(sdp_err)?;
    lmi.positive_definite("P̄ ≻ 0", p_bar, options.margin)
        .map_err(sdp_err)?;
    if let Some(v) = g2 {
        lmi.minimize(v).map_err(sdp_err)?;
    }
    let detail = match options.gamma {
        Gamma::Fixed(g) => format!("γ̄ = {g}"),
        Gamma::Minimize => "γ̄ minimised".to_owned(),
    };
    let solution = lmi
        .solve(&SolveSettings::default())
        .map_err(|source| DesignError::from_solve(label, detail, source))?;
    let (p_sym, p_min, chol) = lyapunov_factor(label, "P", solution.value(p).map_err(sdp_err)?)?;
    let mut k1 = Vec::with_capacity(ys.len());
    for y in &ys {
        k1.push(chol.solve(solution.value(*y).map_err(sdp_err)?));
    }
    let gains = fixed.complete(&aug, &k1)?;
    let gamma = match (g2, options.gamma) {
        (Some(v), _) => solution.scalar(v).map_err(sdp_err)?.max(0.0).sqrt(),
        (None, Gamma::Fixed(g)) => g,
        (None, Gamma::Minimize) => f64::NAN,
    };
    verified(
        Candidate {
            kind: method,
            error_method: label,
            gains,
            p: p_sym,
            p_min,
            n: None,
            gamma: Some(gamma),
            info: solution.info.clone(),
            lmis: lmi_checks(&solution),
        },
        options,
        Vec::new(),
    )
}
