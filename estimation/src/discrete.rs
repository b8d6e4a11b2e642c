//! Exact (zero-order-hold) discretisation of the observer error dynamics and of the observer
//! (3-4)/(4-4) at the daemon's fixed sample time `Ts`.
//!
//! The observer of (3-4) is `ż = Rz + TB̄u + Ky`, `x̂ = z + Hy`, and its estimation error obeys
//! `ė = Re + …` (3-11); for a T-S model (4-4)/(4-10) each rule has its own `R_i`, `K_i`. LMI
//! designs give fast poles (the thesis's examples have poles near `−145 ± 96j`), for which
//! explicit Euler `I + TsR` at `Ts = 0.01 s` is unstable. This module discretises exactly,
//! with the inputs `u`, `y` held over a sample (zero-order hold):
//!
//! ```text
//!   z_{k+1} = Φ_i z_k + Γ_i [u_k; y_k],   Φ_i = e^{R_i Ts},   Γ_i = ∫₀^Ts e^{R_i τ} dτ · [TB̄_i  K_i],
//! ```
//!
//! both from one exponential of the augmented matrix `[[R, G], [0, 0]]·Ts`, whose top blocks
//! are `[Φ Γ]` (Van Loan's block trick). The exponential is scaling and squaring with the
//! degree-13 Padé approximant of Higham (2005, SIAM J. Matrix Anal. Appl. 26(4)), using
//! nalgebra's LU only.
//!
//! [`analyse_rule`] reports, per rule vertex, the eigenvalues of `R_i` (continuous time
//! constants), the spectral radius of `Φ_i` (the discrete error dynamics) and, for comparison,
//! that of explicit Euler `I + TsR_i`. [`DiscreteReport::check`] refuses a design whose
//! discrete error dynamics are not stable at `Ts`, or whose fastest mode the sample rate does
//! not resolve (see [`SampleCheck`]).
//!
//! Note: when `R_iᵀP + PR_i < 0` for one `P > 0` at every vertex (what the LMIs (3-15), (3-42),
//! (4-13) certify), `‖e^{R_i t}‖_P < 1` for every `t > 0`, so exact discretisation is stable at
//! every `Ts`, and stays so for any convex blend of the `Φ_i`. What a coarse `Ts` loses is the
//! resolution of the fast modes (and the validity of holding `y` and the T-S weights over a
//! sample); that is what the Nyquist check of [`SampleCheck`] guards.

use nalgebra::{Complex, DMatrix, Schur, SymmetricEigen};

use crate::gains::ObserverGains;

/// Why a discretisation or its analysis failed, or why a design is refused at `Ts`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiscreteError {
    /// A matrix is not square or does not fit another.
    #[error("`{what}` is {rows}×{cols}, expected {expected}")]
    Dimension {
        /// Which matrix.
        what: String,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// What was expected.
        expected: String,
    },
    /// A matrix (or `Ts`) has a NaN or infinite entry.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which matrix or value.
        what: String,
    },
    /// The sample time is not positive and finite.
    #[error("sample time Ts = {ts} s must be positive and finite")]
    SampleTime {
        /// The sample time given.
        ts: f64,
    },
    /// The Padé denominator `V − U` is singular (never for a finite, scaled argument).
    #[error("matrix exponential of {what}: the Padé denominator is singular")]
    Singular {
        /// Which matrix.
        what: String,
    },
    /// The Schur iteration did not converge.
    #[error("eigenvalues of {what}: the Schur iteration did not converge")]
    NoConvergence {
        /// Which matrix.
        what: String,
    },
    /// The discrete error dynamics of a rule are not stable at `Ts`.
    #[error(
        "the observer is unstable at Ts = {ts} s: rule {rule} has discrete error-dynamics \
         spectral radius ρ(Φ) = ρ(e^(R·Ts)) = {radius:.6} ≥ {limit} (slowest continuous \
         eigenvalue real part {max_real:.6} 1/s): R is not Hurwitz, or decays too slowly to \
         be told from a marginal mode"
    )]
    Unstable {
        /// 1-based rule.
        rule: usize,
        /// The sample time.
        ts: f64,
        /// `ρ(Φ_rule)`.
        radius: f64,
        /// The largest radius accepted.
        limit: f64,
        /// The largest real part of the rule's continuous eigenvalues.
        max_real: f64,
    },
    /// The sample rate does not resolve the observer's fastest mode.
    #[error(
        "Ts = {ts} s is too large for the observer's poles: rule {rule} has a mode with \
         |λ| = {modulus:.3} rad/s, above the Nyquist frequency π/Ts = {nyquist:.3} rad/s \
         (|λ|·Ts = {ratio:.3} > π); the discrete error-dynamics spectral radius is ρ(Φ) = \
         {radius:.6} (explicit Euler would give {euler_radius:.3}); use Ts ≤ {ts_max:.6} s or \
         a design with slower poles (--disk)"
    )]
    Unresolved {
        /// 1-based rule.
        rule: usize,
        /// The sample time.
        ts: f64,
        /// The largest `|λ(R_rule)|`.
        modulus: f64,
        /// `π/Ts`.
        nyquist: f64,
        /// `|λ|·Ts`.
        ratio: f64,
        /// `ρ(Φ_rule)`.
        radius: f64,
        /// `ρ(I + Ts·R_rule)`.
        euler_radius: f64,
        /// The largest `Ts` this check would accept, `π/|λ|max` over all rules.
        ts_max: f64,
    },
    /// Wrong number of per-rule matrices.
    #[error("{what}: {got} matrices for {expected} rules")]
    RuleCount {
        /// Which matrices.
        what: &'static str,
        /// How many were given.
        got: usize,
        /// How many rules there are.
        expected: usize,
    },
}

/// `θ_13` of Higham (2005), table 2.3: the largest `‖A‖₁` for which the degree-13 Padé
/// approximant is accurate to double precision without scaling.
const THETA_13: f64 = 5.371_920_351_148_152;

/// Coefficients `b_0 … b_13` of the degree-13 Padé approximant of `e^x` (Higham 2005).
const PADE_13: [f64; 14] = [
    64_764_752_532_480_000.0,
    32_382_376_266_240_000.0,
    7_771_770_303_897_600.0,
    1_187_353_796_428_800.0,
    129_060_195_264_000.0,
    10_559_470_521_600.0,
    670_442_572_800.0,
    33_522_128_640.0,
    1_323_241_920.0,
    40_840_800.0,
    960_960.0,
    16_380.0,
    182.0,
    1.0,
];

fn dimension(what: &str, m: &DMatrix<f64>, expected: String) -> DiscreteError {
    DiscreteError::Dimension {
        what: what.to_owned(),
        rows: m.nrows(),
        cols: m.ncols(),
        expected,
    }
}

fn require_square(what: &str, m: &DMatrix<f64>) -> Result<(), DiscreteError> {
    if m.is_square() {
        Ok(())
    } else {
        Err(dimension(what, m, format!("{0}×{0} (square)", m.nrows())))
    }
}

fn require_finite(what: &str, m: &DMatrix<f64>) -> Result<(), DiscreteError> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(DiscreteError::NonFinite {
            what: what.to_owned(),
        })
    }
}

fn require_ts(ts: f64) -> Result<(), DiscreteError> {
    if ts.is_finite() && ts > 0.0 {
        Ok(())
    } else {
        Err(DiscreteError::SampleTime { ts })
    }
}

/// `‖A‖₁`, the largest absolute column sum.
fn norm_1(a: &DMatrix<f64>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// The matrix exponential `e^A` of a square matrix: scaling and squaring with the degree-13
/// Padé approximant (Higham 2005): `A` is scaled by `2^−s` so that `‖A/2^s‖₁ ≤ θ_13`, the
/// approximant `r_13 = (V − U)⁻¹(V + U)` is formed, and squared `s` times. Accurate to a few
/// ulps times `‖A‖` for well-conditioned exponentials. `what` names `A` in errors.
///
/// # Errors
/// [`DiscreteError::Dimension`] when `A` is not square, [`DiscreteError::NonFinite`] for a NaN
/// or infinite entry, [`DiscreteError::Singular`] if the Padé denominator cannot be factored.
pub fn expm(a: &DMatrix<f64>, what: &str) -> Result<DMatrix<f64>, DiscreteError> {
    require_square(what, a)?;
    require_finite(what, a)?;
    let n = a.nrows();
    if n == 0 {
        return Ok(DMatrix::zeros(0, 0));
    }
    let norm = norm_1(a);
    let s = if norm > THETA_13 {
        // ceil(log2(norm/θ)) ≥ 1; bounded because `norm` is finite (≤ 2^1024).
        let exponent = (norm / THETA_13).log2().ceil();
        if exponent.is_finite() && exponent > 0.0 {
            // At most 1025 for a finite norm, so the cast is exact.
            exponent as i32
        } else {
            0
        }
    } else {
        0
    };
    let scaled = a * 2f64.powi(-s);
    let b = &PADE_13;
    let identity = DMatrix::<f64>::identity(n, n);
    let a2 = &scaled * &scaled;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let u_inner = &a6 * (&a6 * b[13] + &a4 * b[11] + &a2 * b[9])
        + &a6 * b[7]
        + &a4 * b[5]
        + &a2 * b[3]
        + &identity * b[1];
    let u = &scaled * u_inner;
    let v = &a6 * (&a6 * b[12] + &a4 * b[10] + &a2 * b[8])
        + &a6 * b[6]
        + &a4 * b[4]
        + &a2 * b[2]
        + &identity * b[0];
    let denominator = &v - &u;
    let numerator = &v + &u;
    let mut result = denominator
        .lu()
        .solve(&numerator)
        .ok_or_else(|| DiscreteError::Singular {
            what: what.to_owned(),
        })?;
    for _ in 0..s {
        result = &result * &result;
    }
    require_finite(&format!("e^({what})"), &result)?;
    Ok(result)
}

/// The zero-order-hold discretisation of `ẋ = Rx + Gv` at sample time `Ts`:
/// `Φ = e^{RTs}`, `Γ = ∫₀^Ts e^{Rτ}dτ · G`, from one exponential of `[[R, G], [0, 0]]·Ts`
/// (whose top row of blocks is `[Φ Γ]`; exact also when `R` is singular, unlike
/// `R⁻¹(Φ − I)G`).
#[derive(Debug, Clone, PartialEq)]
pub struct Zoh {
    /// `Φ = e^{RTs}` (`n×n`).
    pub phi: DMatrix<f64>,
    /// `Γ = ∫₀^Ts e^{Rτ}dτ · G` (`n×k`).
    pub gamma: DMatrix<f64>,
}

/// Discretises `ẋ = Rx + Gv` exactly with `v` held over `[kTs, (k+1)Ts)`; see [`Zoh`].
///
/// # Errors
/// [`DiscreteError::SampleTime`] for `Ts ≤ 0` or non-finite; [`DiscreteError::Dimension`] when
/// `R` is not square or `G` has not `n` rows; others as [`expm`].
pub fn zoh(r: &DMatrix<f64>, g: &DMatrix<f64>, ts: f64) -> Result<Zoh, DiscreteError> {
    require_ts(ts)?;
    require_square("R", r)?;
    let n = r.nrows();
    if g.nrows() != n {
        return Err(dimension("G", g, format!("{n} rows (as R)")));
    }
    let k = g.ncols();
    let mut m = DMatrix::zeros(n + k, n + k);
    m.view_mut((0, 0), (n, n)).copy_from(&(r * ts));
    m.view_mut((0, n), (n, k)).copy_from(&(g * ts));
    let e = expm(&m, "[R G; 0 0]·Ts")?;
    Ok(Zoh {
        phi: e.view((0, 0), (n, n)).into_owned(),
        gamma: e.view((0, n), (n, k)).into_owned(),
    })
}

/// The eigenvalues of a square real matrix (complex pairs included), from nalgebra's real
/// Schur decomposition with an iteration cap.
///
/// # Errors
/// [`DiscreteError::Dimension`], [`DiscreteError::NonFinite`], or
/// [`DiscreteError::NoConvergence`] when the Schur iteration does not converge.
pub fn eigenvalues(m: &DMatrix<f64>, what: &str) -> Result<Vec<Complex<f64>>, DiscreteError> {
    require_square(what, m)?;
    require_finite(what, m)?;
    if m.is_empty() {
        return Ok(Vec::new());
    }
    let max_iterations = 1000 * m.nrows().max(10);
    let schur = Schur::try_new(m.clone(), f64::EPSILON, max_iterations).ok_or_else(|| {
        DiscreteError::NoConvergence {
            what: what.to_owned(),
        }
    })?;
    Ok(schur.complex_eigenvalues().iter().copied().collect())
}

/// The spectral radius `max |λ|` of a square matrix.
///
/// # Errors
/// As [`eigenvalues`].
pub fn spectral_radius(m: &DMatrix<f64>, what: &str) -> Result<f64, DiscreteError> {
    Ok(eigenvalues(m, what)?
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max))
}

/// The continuous time constants of a set of eigenvalues, `τ = 1/|Re λ|`: `(slowest,
/// fastest)` in seconds. A mode with `Re λ ≥ 0` has no decay and gives `slowest = ∞`; an
/// empty set gives `(0, 0)`.
pub fn time_constants(eigenvalues: &[Complex<f64>]) -> (f64, f64) {
    if eigenvalues.is_empty() {
        return (0.0, 0.0);
    }
    let tau = |z: &Complex<f64>| {
        if z.re < 0.0 {
            -1.0 / z.re
        } else {
            f64::INFINITY
        }
    };
    let slowest = eigenvalues.iter().map(tau).fold(0.0, f64::max);
    let fastest = eigenvalues.iter().map(tau).fold(f64::INFINITY, f64::min);
    (slowest, fastest)
}

/// The continuous and discrete error dynamics of one rule vertex at `Ts`.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleDiscrete {
    /// Eigenvalues of `R_i` (1/s), the continuous error dynamics (3-11)/(4-10).
    pub eigenvalues: Vec<Complex<f64>>,
    /// `(slowest, fastest)` time constants `1/|Re λ|` of `R_i`, seconds.
    pub time_constants_s: (f64, f64),
    /// The largest `|λ(R_i)|`, rad/s.
    pub max_modulus: f64,
    /// The largest `Re λ(R_i)`, 1/s (negative when `R_i` is Hurwitz).
    pub max_real: f64,
    /// `ρ(Φ_i) = max |e^{λ Ts}|`, the spectral radius of the discrete error dynamics.
    pub radius: f64,
    /// `ρ(I + Ts R_i)`, what explicit Euler would give (for comparison only).
    pub euler_radius: f64,
    /// `Φ_i = e^{R_i Ts}`.
    pub phi: DMatrix<f64>,
    /// `Γ_i = ∫₀^Ts e^{R_i τ}dτ · [TB̄_i  K_i]` (`n̄×(m+p)`; columns: inputs `u`, then outputs
    /// `y`), so that `z_{k+1} = Φ_i z_k + Γ_i [u_k; y_k]`.
    pub gamma: DMatrix<f64>,
}

/// The discretised observer at every rule vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteReport {
    /// The sample time, seconds.
    pub ts: f64,
    /// One entry per rule.
    pub rules: Vec<RuleDiscrete>,
}

/// What [`DiscreteReport::check`] demands of the discretised observer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleCheck {
    /// The largest accepted `ρ(Φ_i)`; below 1 (default `1 − 1e-9`: a marginally stable mode,
    /// e.g. an undetectable fault integrator, is refused).
    pub max_radius: f64,
    /// Refuse when a mode's `|λ|` exceeds the Nyquist frequency `π/Ts` (default on): the sample
    /// rate then cannot resolve that mode, the zero-order hold of `y` and of the T-S weights
    /// over one sample is no longer a small perturbation of (3-4)/(4-4), and the discrete
    /// observer no longer reproduces the continuous design.
    pub nyquist: bool,
}

impl Default for SampleCheck {
    fn default() -> Self {
        Self {
            max_radius: 1.0 - 1e-9,
            nyquist: true,
        }
    }
}

/// Discretises one rule of an observer: `R` (`n̄×n̄`) and the input gain `G = [TB̄  K]`
/// (`n̄×(m+p)`), with the spectra of `R`, `e^{RTs}` and `I + TsR`.
///
/// # Errors
/// As [`zoh`] and [`eigenvalues`].
pub fn analyse_rule(
    r: &DMatrix<f64>,
    g: &DMatrix<f64>,
    ts: f64,
) -> Result<RuleDiscrete, DiscreteError> {
    let Zoh { phi, gamma } = zoh(r, g, ts)?;
    let continuous = eigenvalues(r, "R")?;
    let radius = spectral_radius(&phi, "Φ = e^(R·Ts)")?;
    let euler = DMatrix::identity(r.nrows(), r.nrows()) + r * ts;
    let euler_radius = spectral_radius(&euler, "I + Ts·R")?;
    let max_modulus = continuous.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let max_real = continuous
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max);
    Ok(RuleDiscrete {
        time_constants_s: time_constants(&continuous),
        eigenvalues: continuous,
        max_modulus,
        max_real,
        radius,
        euler_radius,
        phi,
        gamma,
    })
}

/// Discretises a complete observer (3-4)/(4-4) at `Ts`, rule by rule:
/// `Φ_i = e^{R_i Ts}` and `Γ_i` for the input gain `[T B̄_i  K_i]` (`T B̄_i` from
/// [`crate::gains::FixedGains::t_b`], `K_i = K_i1 + K_i2`).
///
/// # Errors
/// [`DiscreteError::RuleCount`] when the gains have a different number of `TB̄_i` and rules;
/// otherwise as [`analyse_rule`].
pub fn discretise(gains: &ObserverGains, ts: f64) -> Result<DiscreteReport, DiscreteError> {
    require_ts(ts)?;
    if gains.fixed.t_b.len() != gains.rules.len() {
        return Err(DiscreteError::RuleCount {
            what: "TB̄",
            got: gains.fixed.t_b.len(),
            expected: gains.rules.len(),
        });
    }
    let mut rules = Vec::with_capacity(gains.rules.len());
    for (rule, t_b) in gains.rules.iter().zip(&gains.fixed.t_b) {
        let n_bar = rule.r.nrows();
        if t_b.nrows() != n_bar {
            return Err(dimension("TB̄", t_b, format!("{n_bar} rows (as R)")));
        }
        if rule.k.nrows() != n_bar {
            return Err(dimension("K", &rule.k, format!("{n_bar} rows (as R)")));
        }
        let mut g = DMatrix::zeros(n_bar, t_b.ncols() + rule.k.ncols());
        g.view_mut((0, 0), t_b.shape()).copy_from(t_b);
        g.view_mut((0, t_b.ncols()), rule.k.shape())
            .copy_from(&rule.k);
        rules.push(analyse_rule(&rule.r, &g, ts)?);
    }
    Ok(DiscreteReport { ts, rules })
}

/// The discrete common-Lyapunov margin of a set of vertex transition matrices for a given
/// `P ≻ 0` (normally the LMI's): `max_i λ_max(Φ_iᵀPΦ_i − P) / λ_max(P)`.
///
/// A negative value certifies that `V(e) = eᵀPe` decreases at every vertex, and hence (by
/// convexity of `Φ ↦ ΦᵀPΦ`) for every convex blend `Σ h_iΦ_i` of them — the runtime T-S
/// observer with weights held over a sample (4-2). When `R_iᵀP + PR_i ≺ 0` (LMIs (3-15),
/// (3-42), (4-13)), the margin is negative at every `Ts`.
///
/// # Errors
/// [`DiscreteError::Dimension`] when `P` or a `Φ_i` is not `n×n`; [`DiscreteError::NonFinite`];
/// [`DiscreteError::NoConvergence`] if the symmetric eigenvalue iteration fails.
pub fn lyapunov_margin(phis: &[&DMatrix<f64>], p: &DMatrix<f64>) -> Result<f64, DiscreteError> {
    require_square("P", p)?;
    require_finite("P", p)?;
    let n = p.nrows();
    let p_sym = (p + p.transpose()) * 0.5;
    let max_eig = |m: DMatrix<f64>, what: &str| -> Result<f64, DiscreteError> {
        let max_iterations = 1000 * n.max(10);
        SymmetricEigen::try_new(m, f64::EPSILON, max_iterations)
            .map(|e| {
                e.eigenvalues
                    .iter()
                    .copied()
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .ok_or_else(|| DiscreteError::NoConvergence {
                what: what.to_owned(),
            })
    };
    let scale = max_eig(p_sym.clone(), "P")?;
    let mut worst = f64::NEG_INFINITY;
    for (i, phi) in phis.iter().enumerate() {
        if phi.shape() != (n, n) {
            return Err(dimension(
                &format!("Φ_{}", i + 1),
                phi,
                format!("{n}×{n} (as P)"),
            ));
        }
        require_finite("Φ", phi)?;
        let m = phi.transpose() * &p_sym * *phi - &p_sym;
        let m = (&m + m.transpose()) * 0.5;
        worst = worst.max(max_eig(m, "ΦᵀPΦ − P")?);
    }
    Ok(if scale > 0.0 { worst / scale } else { worst })
}

impl DiscreteReport {
    /// The largest `ρ(Φ_i)` over the rules (0 for no rules).
    pub fn max_radius(&self) -> f64 {
        self.rules.iter().map(|r| r.radius).fold(0.0, f64::max)
    }

    /// `(slowest, fastest)` continuous time constants over all rules, seconds.
    pub fn time_constants_s(&self) -> (f64, f64) {
        let slowest = self
            .rules
            .iter()
            .map(|r| r.time_constants_s.0)
            .fold(0.0, f64::max);
        let fastest = self
            .rules
            .iter()
            .map(|r| r.time_constants_s.1)
            .fold(f64::INFINITY, f64::min);
        (slowest, fastest)
    }

    /// The largest `Ts` the Nyquist check accepts, `π / max_i |λ(R_i)|` (∞ with no modes).
    pub fn ts_max(&self) -> f64 {
        let modulus = self.rules.iter().map(|r| r.max_modulus).fold(0.0, f64::max);
        if modulus > 0.0 {
            std::f64::consts::PI / modulus
        } else {
            f64::INFINITY
        }
    }

    /// Refuses a design that is not usable at this `Ts`: the first rule (in order) whose
    /// discrete error dynamics have `ρ(Φ_i) > check.max_radius`, or, with `check.nyquist`, a
    /// mode faster than `π/Ts`.
    ///
    /// # Errors
    /// [`DiscreteError::Unstable`] or [`DiscreteError::Unresolved`], with the rule, the
    /// spectral radius and the numbers behind the verdict.
    pub fn check(&self, check: &SampleCheck) -> Result<(), DiscreteError> {
        for (i, rule) in self.rules.iter().enumerate() {
            if rule.radius.is_nan() || rule.radius > check.max_radius {
                return Err(DiscreteError::Unstable {
                    rule: i + 1,
                    ts: self.ts,
                    radius: rule.radius,
                    limit: check.max_radius,
                    max_real: rule.max_real,
                });
            }
        }
        if check.nyquist {
            let nyquist = std::f64::consts::PI / self.ts;
            for (i, rule) in self.rules.iter().enumerate() {
                if rule.max_modulus > nyquist {
                    return Err(DiscreteError::Unresolved {
                        rule: i + 1,
                        ts: self.ts,
                        modulus: rule.max_modulus,
                        nyquist,
                        ratio: rule.max_modulus * self.ts,
                        radius: rule.radius,
                        euler_radius: rule.euler_radius,
                        ts_max: self.ts_max(),
                    });
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn norm_1_is_max_column_sum() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, -4.0, -2.0, 1.0]);
        assert_eq!(norm_1(&a), 5.0);
    }

    #[test]
    fn empty_and_zero() {
        assert_eq!(expm(&DMatrix::zeros(0, 0), "A").unwrap().shape(), (0, 0));
        let e = expm(&DMatrix::zeros(3, 3), "A").unwrap();
        assert_eq!(e, DMatrix::identity(3, 3));
        assert_eq!(time_constants(&[]), (0.0, 0.0));
    }
}
