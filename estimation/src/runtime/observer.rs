//! The runtime fuzzy unknown-input observer: the discretised (4-4) of Liu 2017 (chapter 4,
//! applied to the wind turbine in section 7.3), one step per sample, allocation-free.
//!
//! The continuous observer (4-4) is
//!
//! ```text
//!   ż = Σ_i h_i(μ) [R_i z + TB̄_i u + (K_i1 + K_i2) ỹ],   x̂ = z + H ỹ,   ỹ = y − Du   (3-4)
//! ```
//!
//! with `x̄ = [x; ḟ; f]` (3-2)/(4-3), `R_i` (4-7), `T` (4-8), `K_i2 = R_iH` (4-9), and the error
//! dynamics (4-5), which the conditions (4-6)–(4-9) reduce to (4-10). The gains file holds, per
//! rule, the *exact zero-order-hold* discretisation at the sample time `Ts`
//! ([`crate::discrete`]): `Φ_i = e^{R_iTs}` and `Γ_i = ∫₀^Ts e^{R_iτ}dτ·[TB̄_i K_i]`, i.e. rule
//! `i` alone, with `u` and `ỹ` held over the sample, maps `z_k` to `Φ_i z_k + Γ_i [u_k; ỹ_k]`
//! exactly. The runtime blends the rules' discrete maps with the weights held over the sample:
//!
//! ```text
//!   h_k = h(μ_k)                                  (4-2): clamped convex sum, Σ h_i = 1
//!   x̂_k = z_k + H ỹ_k                             (4-4), output equation
//!   f̂_k = [0 I_lf] x̂_k,  x̂_k(plant) = [I_n 0] x̂_k   (procedure 4.1 step vi, (3-21)/(3-22))
//!   r_k = ỹ_k − C̄ x̂_k                             output residual (C̄ = [C 0 D_f], (4-3))
//!   z_{k+1} = Σ_{i: h_i > 0} h_i (Φ_i z_k + Γ_i [u_k; ỹ_k])
//! ```
//!
//! The blend of the exact per-rule maps is not `e^{(Σh_iR_i)Ts}`; it equals it when the active
//! rules share `R_i` (as the turbine's rules do: they differ only along the decoupled direction,
//! see `examples/README.md`) and otherwise differs by `O(Ts²)` per sample. Stability of the
//! blend follows from the common Lyapunov matrix of the LMIs (see
//! [`crate::discrete::lyapunov_margin`]).
//!
//! At most `2^q` rules have `h_i > 0` for `q` premises (triangular memberships), and only those
//! are summed. Rules with identical `[Φ_i Γ_i]` are merged once at construction (their weights
//! are added before the product), so the turbine's 24 identical rules cost one matrix-vector
//! product per sample.
//!
//! # Failure behaviour
//!
//! [`RuntimeObserver::step`] never panics on finite input and allocates nothing. A wrong length
//! or a NaN/infinite entry in `u`, `y` or the premises is refused with [`StepError`] naming the
//! vector and index; a next state (or estimate) that is non-finite or larger in magnitude than
//! the state bound ([`DEFAULT_STATE_BOUND`], configurable) is refused with
//! [`StepError::Diverged`]. On every error the observer is left exactly as it was: state,
//! sample counter and the last [`Estimate`].

use std::fmt;

use nalgebra::{DMatrix, DVector};

use crate::augmented::AugmentError;
use crate::gains_file::{GainsFile, GainsFileError};
use crate::model::{Fuzzy, MembershipError, Model};

/// The default bound on `max |z_{k+1}|` and `max |x̂_k|` beyond which a step is refused as
/// diverged: far above any physical value of the turbine (rad/s, deg, kN·m), far below
/// overflow.
pub const DEFAULT_STATE_BOUND: f64 = 1e12;

/// Why a [`RuntimeObserver`] cannot be built from a model and a gains file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObserverError {
    /// The gains do not fit the model (hash, dimensions, matrix sizes, non-finite entries), as
    /// [`GainsFile::check_model`] reports it.
    #[error("the gains do not fit the model: {0}")]
    Gains(#[from] GainsFileError),
    /// The model's augmented system cannot be built.
    #[error("the model's augmented system (4-3) cannot be built: {0}")]
    Augment(#[from] AugmentError),
    /// The gains file was not discretised (no `[discrete]` table).
    #[error(
        "the gains file has no discretisation (no [discrete] table with the sample time): \
         the runtime observer needs Phi_i and Gamma_i; re-run fdid-design with --ts"
    )]
    NotDiscretised,
    /// A rule lacks `Φ_i` or `Γ_i`.
    #[error(
        "rule {rule} of the gains file has no `{matrix}` (the exact discretisation at Ts); \
         re-run fdid-design with --ts"
    )]
    MissingDiscreteMatrix {
        /// The rule, 1-based as in the file.
        rule: usize,
        /// `Phi` or `Gamma`.
        matrix: &'static str,
    },
    /// The sample time is not positive and finite.
    #[error("sample time Ts = {ts} s in the gains file is not positive and finite")]
    SampleTime {
        /// The sample time in the file.
        ts: f64,
    },
    /// A matrix has a NaN or infinite entry.
    #[error("`{matrix}` has a non-finite entry ({value}) at row {row}, column {column}")]
    NonFinite {
        /// The matrix.
        matrix: String,
        /// 1-based row.
        row: usize,
        /// 1-based column.
        column: usize,
        /// The entry.
        value: f64,
    },
    /// A matrix has the wrong size (for a gains file built in code).
    #[error("`{matrix}` is {rows}×{cols}, expected {expected_rows}×{expected_cols}")]
    Size {
        /// The matrix.
        matrix: String,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// Expected rows.
        expected_rows: usize,
        /// Expected columns.
        expected_cols: usize,
    },
    /// A model with several rules has no T-S memberships, or their grid points do not match
    /// the rules.
    #[error("the model has {rules} rules but {what}")]
    Memberships {
        /// Rules of the model.
        rules: usize,
        /// What is wrong.
        what: String,
    },
    /// The state bound is not a positive number.
    #[error("the state bound {bound} must be positive (use f64::INFINITY for none)")]
    StateBound {
        /// The bound given.
        bound: f64,
    },
}

/// Which vector a [`StepError`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// The input `u_k` (`m` values).
    Input,
    /// The measured output `y_k` (`p` values).
    Output,
    /// The premise values `μ_k` (`q` values).
    Premise,
}

impl fmt::Display for Signal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Input => "input u",
            Self::Output => "output y",
            Self::Premise => "premise μ",
        })
    }
}

/// Which vector [`StepError::Diverged`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Diverging {
    /// The next observer state `z_{k+1}`.
    NextState,
    /// The estimate `x̂_k = z_k + Hỹ_k`.
    Estimate,
}

impl fmt::Display for Diverging {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::NextState => "next observer state z[k+1]",
            Self::Estimate => "estimate x̂[k]",
        })
    }
}

/// Why one step was refused. The observer is unchanged after any of these. Carries no heap
/// data, so that the error path does not allocate either.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A vector has the wrong number of entries.
    #[error("{signal} has {got} entries, expected {expected}")]
    Length {
        /// Which vector.
        signal: Signal,
        /// Entries expected.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// An entry is NaN or infinite.
    #[error("{signal}[{index}] is not finite ({value}); sample {sample} refused, state kept")]
    NonFinite {
        /// Which vector.
        signal: Signal,
        /// 0-based index of the first non-finite entry.
        index: usize,
        /// The entry.
        value: f64,
        /// The sample index `k` that was refused.
        sample: u64,
    },
    /// The memberships could not be evaluated (cannot happen after the checks above; kept so
    /// that no error is silent).
    #[error("T-S memberships: {0}")]
    Membership(#[from] MembershipError),
    /// The memberships do not form a convex sum (all zero): a degenerate grid.
    #[error("the T-S weights sum to {sum}, not 1")]
    Weights {
        /// The sum of the clamped weights.
        sum: f64,
    },
    /// The update produced a non-finite value or one beyond the state bound; the previous state
    /// is kept. Persistent divergence means the gains do not fit the plant (or are unstable).
    #[error(
        "observer diverged at sample {sample}: {what} has max |entry| = {max_abs:e} \
         (bound {bound:e}); previous state kept"
    )]
    Diverged {
        /// The sample index `k` that was refused.
        sample: u64,
        /// Which vector.
        what: Diverging,
        /// Its largest magnitude (NaN when an entry is NaN).
        max_abs: f64,
        /// The bound in force.
        bound: f64,
    },
}

/// The observer's output for one sample `k` (all vectors preallocated, overwritten each step).
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// The sample index `k` this estimate is for (0 for the first step after construction or
    /// [`RuntimeObserver::reset`]).
    pub sample: u64,
    /// `x̂_k = z_k + Hỹ_k` (`n̄` values: `[x̂; ḟ̂; f̂]`), (4-4).
    pub x_hat: DVector<f64>,
    /// `f̂_k`, the last `l_f` entries of `x̂_k`, in the model's fault order.
    pub fault: DVector<f64>,
    /// `r_k = ỹ_k − C̄x̂_k` (`p` values), `ỹ = y − Du`.
    pub output_residual: DVector<f64>,
    /// The clamped, normalised rule weights `h_i(μ_k)` (one per rule, summing to 1).
    pub weights: Vec<f64>,
    /// How many rules had `h_i > 0` (at most `2^q`).
    pub active_rules: usize,
}

impl Estimate {
    fn zeros(n_bar: usize, l_f: usize, p: usize, rules: usize) -> Self {
        Self {
            sample: 0,
            x_hat: DVector::zeros(n_bar),
            fault: DVector::zeros(l_f),
            output_residual: DVector::zeros(p),
            weights: vec![0.0; rules],
            active_rules: 0,
        }
    }

    /// `n`, from the sizes: `n̄ − 2l_f`.
    fn n(&self) -> usize {
        self.x_hat.len().saturating_sub(2 * self.fault.len())
    }

    /// The plant-state estimate `x̂_k = [I_n 0] x̂̄_k` (`n` values), (3-21).
    pub fn state(&self) -> &[f64] {
        self.x_hat.as_slice().get(..self.n()).unwrap_or(&[])
    }

    /// The fault-rate estimate `ḟ̂_k` (`l_f` values).
    pub fn fault_rate(&self) -> &[f64] {
        let (n, l_f) = (self.n(), self.fault.len());
        self.x_hat.as_slice().get(n..n + l_f).unwrap_or(&[])
    }
}

/// The discretised fuzzy unknown-input observer (4-4) at run time; see the module
/// documentation for the equations.
///
/// Built once from a [`Model`] and its [`GainsFile`]; every matrix and work vector is
/// allocated in [`RuntimeObserver::new`], and [`RuntimeObserver::step`] only writes into them.
#[derive(Debug, Clone)]
pub struct RuntimeObserver {
    n: usize,
    m: usize,
    p: usize,
    l_f: usize,
    n_bar: usize,
    ts: f64,
    /// `H` (`n̄×p`).
    h: DMatrix<f64>,
    /// `C̄` (`p×n̄`), the reference output matrix.
    c_bar: DMatrix<f64>,
    /// `D` (`p×m`), applied only when non-zero.
    d: Option<DMatrix<f64>>,
    /// Distinct `[Φ_i Γ_i]` (`n̄×(n̄+m+p)`), so `z_{k+1} = Σ_b w_b M_b [z; u; ỹ]`.
    blocks: Vec<DMatrix<f64>>,
    /// For each rule, its index in `blocks`.
    rule_block: Vec<usize>,
    /// The memberships (`None` for a one-rule model).
    fuzzy: Option<Fuzzy>,
    state_names: Vec<String>,
    fault_names: Vec<String>,
    state_bound: f64,
    /// `z_k`.
    z: DVector<f64>,
    /// Index of the next sample.
    next_sample: u64,
    // Work storage.
    /// `[z_k; u_k; ỹ_k]`.
    zw: DVector<f64>,
    /// `ỹ_k`.
    y_tilde: DVector<f64>,
    /// `z_{k+1}` before it is accepted.
    z_next: DVector<f64>,
    /// `x̂_k` before it is accepted.
    x_hat: DVector<f64>,
    /// `h(μ_k)` before it is accepted.
    weights: Vec<f64>,
    /// Summed weight per block.
    block_weight: Vec<f64>,
    estimate: Estimate,
}

impl RuntimeObserver {
    /// Builds the observer for `model` from its gains: checks them with
    /// [`GainsFile::check_model`] (hash, `n`, `m`, `p`, `l_f`, rule count, every matrix's size
    /// and finiteness), requires the discretisation (`Ts > 0`, `Φ_i` and `Γ_i` for every rule),
    /// builds `C̄` (4-3) from the model, and preallocates every matrix and work vector. The
    /// state starts at `z_0 = 0`.
    ///
    /// # Errors
    /// [`ObserverError::Gains`] when the gains do not fit the model,
    /// [`ObserverError::NotDiscretised`] / [`ObserverError::MissingDiscreteMatrix`] /
    /// [`ObserverError::SampleTime`] without a usable discretisation,
    /// [`ObserverError::Memberships`] when a multi-rule model has no usable T-S memberships,
    /// [`ObserverError::Augment`], [`ObserverError::Size`], [`ObserverError::NonFinite`] for
    /// inconsistencies a checked file cannot have (a file or model built in code).
    pub fn new(model: &Model, gains: &GainsFile) -> Result<Self, ObserverError> {
        gains.check_model(model, "gains file")?;
        let discrete = gains
            .discrete
            .as_ref()
            .ok_or(ObserverError::NotDiscretised)?;
        let ts = discrete.ts;
        if !(ts.is_finite() && ts > 0.0) {
            return Err(ObserverError::SampleTime { ts });
        }
        let augmented = model.augment()?;
        let (n, m, p, l_f) = (augmented.n, augmented.m, augmented.p, augmented.l_f);
        let n_bar = augmented.n_bar();
        let rules = model.rules.len();
        expect_size("C̄", &augmented.c_bar, p, n_bar)?;
        expect_finite("C̄", &augmented.c_bar)?;
        expect_size("gains.H", &gains.h, n_bar, p)?;
        expect_finite("gains.H", &gains.h)?;
        expect_size("D", &model.d, p, m)?;
        expect_finite("D", &model.d)?;

        let mut blocks: Vec<DMatrix<f64>> = Vec::new();
        let mut rule_block = Vec::with_capacity(rules);
        for (i, rule) in gains.rules.iter().enumerate() {
            let missing = |matrix| ObserverError::MissingDiscreteMatrix {
                rule: i + 1,
                matrix,
            };
            let phi = rule.phi.as_ref().ok_or_else(|| missing("Phi"))?;
            let gamma = rule.gamma.as_ref().ok_or_else(|| missing("Gamma"))?;
            let key = |name: &str| format!("rule[{}].{name}", i + 1);
            expect_size(&key("Phi"), phi, n_bar, n_bar)?;
            expect_size(&key("Gamma"), gamma, n_bar, m + p)?;
            expect_finite(&key("Phi"), phi)?;
            expect_finite(&key("Gamma"), gamma)?;
            let mut block = DMatrix::zeros(n_bar, n_bar + m + p);
            block.view_mut((0, 0), (n_bar, n_bar)).copy_from(phi);
            block.view_mut((0, n_bar), (n_bar, m + p)).copy_from(gamma);
            let index = match blocks.iter().position(|b| *b == block) {
                Some(index) => index,
                None => {
                    blocks.push(block);
                    blocks.len() - 1
                }
            };
            rule_block.push(index);
        }
        if rule_block.len() != rules {
            return Err(ObserverError::Memberships {
                rules,
                what: format!("the gains file has {} rules", rule_block.len()),
            });
        }

        let fuzzy = match model.fuzzy() {
            Some(fuzzy) if fuzzy.vertices.len() == rules => Some(fuzzy.clone()),
            Some(fuzzy) => {
                return Err(ObserverError::Memberships {
                    rules,
                    what: format!("{} grid points", fuzzy.vertices.len()),
                });
            }
            None if rules == 1 => None,
            None => {
                return Err(ObserverError::Memberships {
                    rules,
                    what: "no T-S memberships (class is not ts_fuzzy)".to_owned(),
                });
            }
        };

        let d = (model.d.iter().any(|&v| v != 0.0)).then(|| model.d.clone());
        let fault_names = model
            .faults
            .iter()
            .enumerate()
            .map(|(k, fault)| {
                fault
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("fault {}", k + 1))
            })
            .collect();
        let block_count = blocks.len();
        Ok(Self {
            n,
            m,
            p,
            l_f,
            n_bar,
            ts,
            h: gains.h.clone(),
            c_bar: augmented.c_bar,
            d,
            blocks,
            rule_block,
            fuzzy,
            state_names: model.state_names.clone(),
            fault_names,
            state_bound: DEFAULT_STATE_BOUND,
            z: DVector::zeros(n_bar),
            next_sample: 0,
            zw: DVector::zeros(n_bar + m + p),
            y_tilde: DVector::zeros(p),
            z_next: DVector::zeros(n_bar),
            x_hat: DVector::zeros(n_bar),
            weights: vec![0.0; rules],
            block_weight: vec![0.0; block_count],
            estimate: Estimate::zeros(n_bar, l_f, p, rules),
        })
    }

    /// One sample `k`: the T-S weights `h(μ_k)` (4-2), `x̂_k = z_k + Hỹ_k` (4-4), `f̂_k`, the
    /// output residual `r_k = ỹ_k − C̄x̂_k`, and the update
    /// `z_{k+1} = Σ_{h_i>0} h_i(Φ_iz_k + Γ_i[u_k; ỹ_k])` (exact ZOH per rule, blended), with
    /// `ỹ = y − Du` (3-4).
    ///
    /// `u` has `m` entries, `y` has `p`, `premises` one per T-S premise in the model's order
    /// (empty for a one-rule model). No allocation.
    ///
    /// # Errors
    /// [`StepError::Length`], [`StepError::NonFinite`] (the first bad entry of `u`, then `y`,
    /// then `premises`), [`StepError::Diverged`] when `z_{k+1}` or `x̂_k` is non-finite or
    /// beyond the state bound. On error nothing changes: the state, the sample counter and
    /// [`RuntimeObserver::estimate`] stay as they were.
    pub fn step(&mut self, u: &[f64], y: &[f64], premises: &[f64]) -> Result<&Estimate, StepError> {
        let sample = self.next_sample;
        let q = self.fuzzy.as_ref().map_or(0, |f| f.premises.len());
        check_vector(Signal::Input, u, self.m, sample)?;
        check_vector(Signal::Output, y, self.p, sample)?;
        check_vector(Signal::Premise, premises, q, sample)?;

        // h(μ_k), (4-2): clamped to [0, 1] and normalised to a convex sum.
        match &self.fuzzy {
            Some(fuzzy) => fuzzy.weights_into(premises, &mut self.weights)?,
            None => self.weights.fill(1.0),
        }
        let mut sum = 0.0;
        for w in &mut self.weights {
            *w = w.clamp(0.0, 1.0);
            sum += *w;
        }
        if !(sum > 0.0 && sum.is_finite()) {
            return Err(StepError::Weights { sum });
        }
        if sum != 1.0 {
            for w in &mut self.weights {
                *w /= sum;
            }
        }

        // ỹ_k = y_k − D u_k and the stacked [z_k; u_k; ỹ_k].
        self.y_tilde.copy_from_slice(y);
        let (n_bar, m, p) = (self.n_bar, self.m, self.p);
        self.zw.rows_mut(0, n_bar).copy_from(&self.z);
        self.zw.rows_mut(n_bar, m).copy_from_slice(u);
        if let Some(d) = &self.d {
            let u_view = self.zw.rows(n_bar, m);
            self.y_tilde.gemv(-1.0, d, &u_view, 1.0);
        }
        self.zw.rows_mut(n_bar + m, p).copy_from(&self.y_tilde);

        // x̂_k = z_k + H ỹ_k, (4-4).
        self.x_hat.copy_from(&self.z);
        self.x_hat.gemv(1.0, &self.h, &self.y_tilde, 1.0);
        let x_max = max_abs(&self.x_hat);
        if x_max.is_nan() || x_max > self.state_bound {
            return Err(StepError::Diverged {
                sample,
                what: Diverging::Estimate,
                max_abs: x_max,
                bound: self.state_bound,
            });
        }

        // z_{k+1} = Σ_{h_i > 0} h_i [Φ_i Γ_i] [z_k; u_k; ỹ_k], rules with equal matrices merged.
        self.block_weight.fill(0.0);
        for (&w, &b) in self.weights.iter().zip(&self.rule_block) {
            if let Some(bw) = self.block_weight.get_mut(b) {
                *bw += w;
            }
        }
        self.z_next.fill(0.0);
        for (block, &w) in self.blocks.iter().zip(&self.block_weight) {
            if w > 0.0 {
                self.z_next.gemv(w, block, &self.zw, 1.0);
            }
        }
        let z_max = max_abs(&self.z_next);
        if z_max.is_nan() || z_max > self.state_bound {
            return Err(StepError::Diverged {
                sample,
                what: Diverging::NextState,
                max_abs: z_max,
                bound: self.state_bound,
            });
        }

        // Accept: publish the estimate, advance the state.
        let estimate = &mut self.estimate;
        estimate.sample = sample;
        std::mem::swap(&mut estimate.x_hat, &mut self.x_hat);
        std::mem::swap(&mut estimate.weights, &mut self.weights);
        estimate.active_rules = estimate.weights.iter().filter(|&&w| w > 0.0).count();
        estimate
            .fault
            .copy_from(&estimate.x_hat.rows(self.n + self.l_f, self.l_f));
        // r_k = ỹ_k − C̄ x̂_k.
        estimate.output_residual.copy_from(&self.y_tilde);
        estimate
            .output_residual
            .gemv(-1.0, &self.c_bar, &estimate.x_hat, 1.0);
        std::mem::swap(&mut self.z, &mut self.z_next);
        self.next_sample = sample.wrapping_add(1);
        Ok(&self.estimate)
    }

    /// Back to `z = 0` and sample 0, with the last estimate cleared (e.g. after a gap in the
    /// data or a change of operating mode).
    pub fn reset(&mut self) {
        self.z.fill(0.0);
        self.next_sample = 0;
        let estimate = &mut self.estimate;
        estimate.sample = 0;
        estimate.x_hat.fill(0.0);
        estimate.fault.fill(0.0);
        estimate.output_residual.fill(0.0);
        estimate.weights.fill(0.0);
        estimate.active_rules = 0;
    }

    /// Sets the bound on `max |z_{k+1}|` and `max |x̂_k|` beyond which a step is refused as
    /// [`StepError::Diverged`] (default [`DEFAULT_STATE_BOUND`]; `f64::INFINITY` keeps only the
    /// finiteness check).
    ///
    /// # Errors
    /// [`ObserverError::StateBound`] unless `bound > 0` (NaN is refused).
    pub fn set_state_bound(&mut self, bound: f64) -> Result<(), ObserverError> {
        if bound.is_nan() || bound <= 0.0 {
            return Err(ObserverError::StateBound { bound });
        }
        self.state_bound = bound;
        Ok(())
    }

    /// The bound in force, see [`RuntimeObserver::set_state_bound`].
    pub fn state_bound(&self) -> f64 {
        self.state_bound
    }

    /// The last accepted estimate (all zeros before the first step).
    pub fn estimate(&self) -> &Estimate {
        &self.estimate
    }

    /// The observer state `z_k` for the next sample (`n̄` values).
    pub fn state(&self) -> &DVector<f64> {
        &self.z
    }

    /// The index `k` of the next sample to be stepped.
    pub fn next_sample(&self) -> u64 {
        self.next_sample
    }

    /// The sample time `Ts` the gains were discretised at, seconds.
    pub fn ts_s(&self) -> f64 {
        self.ts
    }

    /// Plant states `n`.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Inputs `m` (length of `u`).
    pub fn m(&self) -> usize {
        self.m
    }

    /// Outputs `p` (length of `y`).
    pub fn p(&self) -> usize {
        self.p
    }

    /// Faults `l_f` (length of `f̂`).
    pub fn l_f(&self) -> usize {
        self.l_f
    }

    /// Augmented states `n̄ = n + 2l_f` (3-2).
    pub fn n_bar(&self) -> usize {
        self.n_bar
    }

    /// Rules `r` (length of the weights).
    pub fn rules(&self) -> usize {
        self.rule_block.len()
    }

    /// Distinct `[Φ_i Γ_i]` after merging equal rules (the number of matrix-vector products a
    /// step may need is at most this and at most `2^q`).
    pub fn distinct_rules(&self) -> usize {
        self.blocks.len()
    }

    /// The premise names, in the order `step` expects their values (empty for a one-rule
    /// model).
    pub fn premise_names(&self) -> impl Iterator<Item = &str> {
        self.fuzzy
            .iter()
            .flat_map(|f| f.premises.iter().map(|p| p.name.as_str()))
    }

    /// The model's names of the `n` plant states (empty when the model gives none).
    pub fn state_names(&self) -> &[String] {
        &self.state_names
    }

    /// The names of the `l_f` faults, in the order of `f̂` (`fault k`, 1-based, where the
    /// model gives none).
    pub fn fault_names(&self) -> &[String] {
        &self.fault_names
    }
}

/// Length and finiteness of one input vector.
fn check_vector(
    signal: Signal,
    values: &[f64],
    expected: usize,
    sample: u64,
) -> Result<(), StepError> {
    if values.len() != expected {
        return Err(StepError::Length {
            signal,
            expected,
            got: values.len(),
        });
    }
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(StepError::NonFinite {
            signal,
            index,
            value: values.get(index).copied().unwrap_or(f64::NAN),
            sample,
        }),
    }
}

/// `max |v_i|`, NaN when an entry is NaN.
fn max_abs(v: &DVector<f64>) -> f64 {
    v.iter().fold(0.0, |acc: f64, &x| {
        if x.is_nan() || acc.is_nan() {
            f64::NAN
        } else {
            acc.max(x.abs())
        }
    })
}

fn expect_size(
    matrix: &str,
    m: &DMatrix<f64>,
    expected_rows: usize,
    expected_cols: usize,
) -> Result<(), ObserverError> {
    if m.shape() == (expected_rows, expected_cols) {
        Ok(())
    } else {
        Err(ObserverError::Size {
            matrix: matrix.to_owned(),
            rows: m.nrows(),
            cols: m.ncols(),
            expected_rows,
            expected_cols,
        })
    }
}

fn expect_finite(matrix: &str, m: &DMatrix<f64>) -> Result<(), ObserverError> {
    let rows = m.nrows().max(1);
    match m.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(k) => Err(ObserverError::NonFinite {
            matrix: matrix.to_owned(),
            // nalgebra stores column-major.
            row: k % rows + 1,
            column: k / rows + 1,
            value: m.iter().nth(k).copied().unwrap_or(f64::NAN),
        }),
    }
}
