//! Solving with clarabel, mapping the solution back, and checking it.

use std::time::{Duration, Instant};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultInfo, DefaultSettings, DefaultSolver, IPSolver as _, SolverStatus};

use super::conic::assemble;
use super::expr::VarValues;
use super::outcome::{SdpError, Solution, SolveInfo, VerifyTolerance};
use super::problem::LmiProblem;
use super::scaling::Scaling;

/// Settings of a solve: the clarabel options that matter for LMI design, and the tolerances of
/// the verification that follows every solve.
#[derive(Clone, Debug, PartialEq)]
pub struct SolveSettings {
    /// Print clarabel's iteration log.
    pub verbose: bool,
    /// Iteration limit.
    pub max_iter: u32,
    /// Time limit in seconds (`f64::INFINITY`: none).
    pub time_limit: f64,
    /// Absolute duality-gap tolerance.
    pub tol_gap_abs: f64,
    /// Relative duality-gap tolerance.
    pub tol_gap_rel: f64,
    /// Feasibility tolerance (relative primal and dual residuals).
    pub tol_feas: f64,
    /// Let clarabel split sparse PSD cones (chordal decomposition).
    pub chordal_decomposition: bool,
    /// Relative back-off of the margins: clarabel is asked for `F ⪯ −margin·(1 + backoff)·I`
    /// while the verification accepts `λ_max(F) ≤ −margin·(1 − verify.margin_rel)`. An
    /// interior-point answer is feasible only up to clarabel's residual (relative to
    /// `1 + ‖b‖ + ‖x‖ + ‖s‖`), and at an optimum the margin is active; the back-off keeps that
    /// residual from pushing the rebuilt matrix past the verified bound.
    pub margin_backoff: f64,
    /// Tolerances of the verification.
    pub verify: VerifyTolerance,
    /// Stop the interior-point iteration early, as soon as its iterate is close enough to
    /// optimal for the caller's purpose (see [`EarlyStop`]); `None`: clarabel's own
    /// termination only.
    pub early_stop: Option<EarlyStop>,
}

/// An early termination rule, for a solve whose answer only has to be *a verified feasible
/// point*: the `min γ²` stage of a design that is re-solved at `1.01·γ_min` (near optimal
/// suffices), or a feasibility problem (any feasible point will do).
///
/// clarabel stops (status `CallbackTerminated`) once its relative duality gap is at most
/// `gap_rel`, its relative primal residual at most `primal_residual` and its relative dual
/// residual at most `dual_residual` (`f64::INFINITY`: not checked). The iterate is then
/// returned like a solved one and verified in f64 like any other answer: an interior-point
/// iterate is strictly inside the cones, so with a small primal residual the rebuilt LMIs
/// hold with the margin. For a minimisation its objective is then an upper bound of the
/// optimum within about `gap_rel` of the dual objective.
///
/// On LMIs whose infimum is not attained (the turbine's (4-13): `P` grows without bound
/// near `γ_min`) clarabel's last third of the iterations only polishes the dual towards
/// `tol_feas`; on a feasibility problem the dual never matters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EarlyStop {
    /// Largest relative duality gap to stop at.
    pub gap_rel: f64,
    /// Largest relative primal residual to stop at.
    pub primal_residual: f64,
    /// Largest relative dual residual to stop at.
    pub dual_residual: f64,
}

impl Default for SolveSettings {
    /// clarabel's defaults (tolerances 1e-8, 200 iterations, no time limit), quiet; margins
    /// backed off by 1 %, verified to within 1 %.
    fn default() -> Self {
        let d = DefaultSettings::<f64>::default();
        Self {
            verbose: false,
            max_iter: d.max_iter,
            time_limit: d.time_limit,
            tol_gap_abs: d.tol_gap_abs,
            tol_gap_rel: d.tol_gap_rel,
            tol_feas: d.tol_feas,
            chordal_decomposition: d.chordal_decomposition_enable,
            margin_backoff: 1e-2,
            verify: VerifyTolerance::default(),
            early_stop: None,
        }
    }
}

impl SolveSettings {
    fn clarabel(&self) -> DefaultSettings<f64> {
        DefaultSettings {
            verbose: self.verbose,
            max_iter: self.max_iter,
            time_limit: self.time_limit,
            tol_gap_abs: self.tol_gap_abs,
            tol_gap_rel: self.tol_gap_rel,
            tol_feas: self.tol_feas,
            chordal_decomposition_enable: self.chordal_decomposition,
            ..DefaultSettings::default()
        }
    }
}

impl LmiProblem {
    /// Solves the problem with clarabel and verifies the answer.
    ///
    /// Builds `min qᵀx s.t. s = b − A x ∈ K` (`P = 0`; `K` a product of PSD triangle cones,
    /// one per LMI, and zero cones for equalities; see [`super::svec`] for the vectorisation),
    /// runs `DefaultSolver`, maps `x` back to the variables' matrices and checks every
    /// constraint with [`verify`](Self::verify).
    ///
    /// # Errors
    /// [`SdpError::Infeasible`], [`SdpError::Unbounded`], [`SdpError::NotSolved`] (with the
    /// last iterate), [`SdpError::VerificationFailed`] (clarabel reported success but the
    /// check failed), [`SdpError::Empty`], [`SdpError::Setup`].
    pub fn solve(&self, settings: &SolveSettings) -> Result<Solution, SdpError> {
        self.solve_impl(None, settings, std::f64::consts::SQRT_2)
    }

    /// As [`solve`](Self::solve), after applying `scaling` (variable substitutions and
    /// constraint congruences, see [`Scaling`]) to the data; the values are mapped back to the
    /// original variables and verified against the original expressions.
    ///
    /// # Errors
    /// As [`solve`](Self::solve), and [`SdpError::ForeignVariable`] if `scaling` was made for
    /// another problem.
    pub fn solve_scaled(
        &self,
        scaling: &Scaling,
        settings: &SolveSettings,
    ) -> Result<Solution, SdpError> {
        scaling.check_for(self)?;
        self.solve_impl(Some(scaling), settings, std::f64::consts::SQRT_2)
    }

    /// The solve, with the off-diagonal factor of the PSD vectorisation as a parameter (√2 is
    /// right; tests use another value to show that verification catches the mistake).
    pub(crate) fn solve_impl(
        &self,
        scaling: Option<&Scaling>,
        settings: &SolveSettings,
        offdiag: f64,
    ) -> Result<Solution, SdpError> {
        if self.unknowns() == 0 {
            return Err(SdpError::Empty);
        }
        let wall = Instant::now();
        let start = Instant::now();
        let data = assemble(self, scaling, settings.margin_backoff, offdiag);
        let layout = self.layout();
        let build_time = start.elapsed();

        let p = CscMatrix::zeros((layout.total, layout.total));
        let mut solver = DefaultSolver::new(
            &p,
            &data.q,
            &data.a,
            &data.b,
            &data.cones,
            settings.clarabel(),
        )?;
        if let Some(stop) = settings.early_stop {
            solver.set_termination_callback(move |info: &DefaultInfo<f64>| {
                info.gap_rel <= stop.gap_rel
                    && info.res_primal <= stop.primal_residual
                    && info.res_dual <= stop.dual_residual
            });
        }
        solver.solve();
        let sol = &solver.solution;

        let values = VarValues {
            problem: self.tag,
            values: layout.unpack(&sol.x, scaling.map(Scaling::var_factors)),
        };
        let start = Instant::now();
        let verification = self.verify(&values, scaling, settings.verify)?;
        let verify_time = start.elapsed();

        let info = SolveInfo {
            status: sol.status,
            iterations: sol.iterations,
            primal_objective: sol.obj_val + data.objective_constant,
            dual_objective: sol.obj_val_dual + data.objective_constant,
            primal_residual: sol.r_prim,
            dual_residual: sol.r_dual,
            solve_time: Duration::from_secs_f64(sol.solve_time.max(0.0)),
            build_time,
            verify_time,
            wall_time: wall.elapsed(),
            unknowns: layout.total,
            rows: data.b.len(),
            psd_sides: data
                .cones
                .iter()
                .filter_map(|c| match c {
                    clarabel::solver::SupportedConeT::PSDTriangleConeT(n) => Some(*n),
                    _ => None,
                })
                .collect(),
        };
        let (status, iterations) = (info.status, info.iterations);
        match status {
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                Err(SdpError::Infeasible { status, iterations })
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                Err(SdpError::Unbounded { status, iterations })
            }
            SolverStatus::Solved
            | SolverStatus::AlmostSolved
            | SolverStatus::CallbackTerminated => {
                if verification.passed() {
                    Ok(Solution {
                        values,
                        info,
                        verification,
                    })
                } else {
                    Err(SdpError::VerificationFailed {
                        status,
                        report: Box::new(verification),
                    })
                }
            }
            _ => Err(SdpError::NotSolved {
                partial: Box::new(Solution {
                    values,
                    info,
                    verification,
                }),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sdp::{BlockMatrix, Expr, Var, he};
    use nalgebra::DMatrix;
    use nalgebra::dmatrix;

    /// The bounded-real LMI of `1/(s² + 0.2s + 1)`, `min γ²` (‖G‖∞ ≈ 5.025).
    fn brl() -> (LmiProblem, Var) {
        let a = dmatrix![0.0, 1.0; -1.0, -0.2];
        let (b, c) = (dmatrix![0.0; 1.0], dmatrix![1.0, 0.0]);
        let mut lmi = LmiProblem::new();
        let p = lmi.symmetric("P", 2);
        let g = lmi.scalar("gamma2");
        let m = BlockMatrix::new(&[2, 1, 1])
            .block(0, 0, he(p * &a))
            .block(0, 1, p * &b)
            .block(0, 2, c.transpose())
            .block(1, 1, -(g * &DMatrix::identity(1, 1)))
            .block(2, 2, -Expr::identity(1));
        lmi.negative_definite("bounded real", m, 1e-6).unwrap();
        lmi.positive_definite("P > 0", p, 1e-6).unwrap();
        lmi.minimize(g).unwrap();
        (lmi, g)
    }

    #[test]
    fn right_vectorisation_solves_and_verifies() {
        let (lmi, g) = brl();
        let s = lmi.solve(&SolveSettings::default()).unwrap();
        let exact = 1.0 / (2.0 * 0.1 * (1.0_f64 - 0.01).sqrt());
        assert!((s.scalar(g).unwrap().sqrt() - exact).abs() < 1e-4 * exact);
    }

    #[test]
    fn wrong_vectorisation_reports_solved_but_fails_verification() {
        // Off-diagonal entries without the √2: clarabel solves a different problem and says
        // so with confidence; only the independent check notices.
        let (lmi, _) = brl();
        let err = lmi
            .solve_impl(None, &SolveSettings::default(), 1.0)
            .unwrap_err();
        println!("{err}");
        match err {
            SdpError::VerificationFailed { status, report } => {
                assert!(matches!(
                    status,
                    SolverStatus::Solved | SolverStatus::AlmostSolved
                ));
                assert!(!report.passed());
            }
            other => panic!("expected a verification failure, got {other:?}"),
        }
    }
}
