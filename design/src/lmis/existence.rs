//! Existence condition (iii) of theorem 3.1.1 (assumption 4.1.3 per rule for T-S models),
//! finished from the reduced pencil of [`estimation::analysis::system_pencil`].
//!
//! The pencil is `s·I − N` (`M = I`), so its finite eigenvalues — the invariant zeros of
//! `(A, B_d1, C)` — are the eigenvalues of `N`, computed with nalgebra's real Schur form. A zero
//! with `|s| ≤ tol·max(‖N‖, 1)` is `s = 0`, which is condition (ii)'s business and ignored here;
//! a zero with `Re(s) ≥ −tol·max(‖N‖, 1)` otherwise fails the condition (on the axis counts as
//! unstable), with `tol = 1e-9`.

use estimation::analysis::{ConditionId, Existence, Verdict, ZeroPencil, analyse};
use estimation::linalg::DEFAULT_RANK_TOLERANCE;
use estimation::model::Model;

use super::DesignError;
use super::observer::eigenvalues;

/// Relative tolerance for "on the imaginary axis" and "at zero".
const AXIS_TOL: f64 = 1e-9;

/// The verdict on one pencil's zeros.
#[derive(Clone, Debug, PartialEq)]
pub struct ZeroVerdict {
    /// The invariant zeros `(re, im)` [1/s].
    pub zeros: Vec<(f64, f64)>,
    /// The zeros with `Re(s) ≥ 0`, `s ≠ 0` (within the tolerance).
    pub unstable: Vec<(f64, f64)>,
}

/// The invariant zeros of a reduced pencil and those that violate condition (iii); `None` if
/// the eigenvalue iteration does not converge.
#[must_use]
pub fn pencil_zeros(pencil: &ZeroPencil) -> Option<ZeroVerdict> {
    let zeros = eigenvalues(&pencil.n)?;
    let scale = pencil.n.norm().max(1.0) * AXIS_TOL;
    let unstable = zeros
        .iter()
        .copied()
        .filter(|(re, im)| re.hypot(*im) > scale && *re >= -scale)
        .collect();
    Some(ZeroVerdict { zeros, unstable })
}

fn format_zero((re, im): (f64, f64)) -> String {
    if im.abs() > 0.0 {
        format!(
            "s = {re:.6} {} {:.6}j",
            if im < 0.0 { '-' } else { '+' },
            im.abs()
        )
    } else {
        format!("s = {re:.6}")
    }
}

/// The existence conditions of `model` ([`estimation::analysis::analyse`] at the default rank
/// tolerance), with every deferred condition (iii) / assumption 4.1.3 decided here from the
/// eigenvalues of its reduced pencil: `Pass` if no zero `s ≠ 0` has `Re(s) ≥ 0`, else `Fail`
/// with a reason naming the offending zeros.
///
/// # Errors
/// [`DesignError::Analysis`] when the analysis cannot run (inconsistent model).
pub fn existence(model: &Model) -> Result<Existence, DesignError> {
    let mut ex = analyse(model, DEFAULT_RANK_TOLERANCE)?;
    let fuzzy = model.rules.len() > 1;
    for pencil in &ex.pencils {
        let tag = fuzzy.then_some(pencil.rule);
        let Some(cond) = ex.conditions.iter_mut().find(|c| {
            c.verdict == Verdict::Deferred
                && matches!(
                    c.id,
                    ConditionId::Theorem311III | ConditionId::Assumption413
                )
                && c.rule == tag
        }) else {
            continue;
        };
        match pencil_zeros(pencil) {
            None => {
                cond.verdict = Verdict::NotEvaluated;
                cond.reason = "the eigenvalues of the reduced pencil did not converge".into();
            }
            Some(v) => {
                let all: Vec<String> = v.zeros.iter().copied().map(format_zero).collect();
                if v.unstable.is_empty() {
                    cond.verdict = Verdict::Pass;
                    cond.reason = format!(
                        "invariant zeros {} all have Re(s) < 0 (or are s = 0, condition (ii))",
                        all.join(", ")
                    );
                } else {
                    let bad: Vec<String> = v.unstable.iter().copied().map(format_zero).collect();
                    cond.verdict = Verdict::Fail;
                    cond.found = Some(v.unstable.len());
                    cond.required = Some(0);
                    cond.reason = format!(
                        "invariant zero(s) with Re(s) ≥ 0: {} (all zeros: {}); the pencil \
                         [sI − A, B_d1; C, 0] loses rank there",
                        bad.join(", "),
                        all.join(", ")
                    );
                }
            }
        }
    }
    Ok(ex)
}
