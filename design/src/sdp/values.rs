//! Values of a problem's decision variables.

use nalgebra::DMatrix;

use super::error::SdpError;
use super::expr::Var;

/// One value (a matrix; scalars are 1×1) per decision variable of one problem, in the
/// variables' declaration order. Returned inside a [`Solution`](super::Solution); can also be
/// built by hand (e.g. from a stored design) and checked with
/// [`LmiProblem::verify`](super::LmiProblem::verify).
#[derive(Clone, Debug, PartialEq)]
pub struct VarValues {
    pub(crate) problem: u64,
    pub(crate) values: Vec<DMatrix<f64>>,
}

impl VarValues {
    /// The value of `var`, if it belongs to this problem.
    #[must_use]
    pub fn get(&self, var: Var) -> Option<&DMatrix<f64>> {
        if var.problem != self.problem {
            return None;
        }
        self.values.get(var.index)
    }

    /// Replaces the value of `var`.
    ///
    /// # Errors
    /// [`SdpError::ForeignVariable`] if `var` is not a variable of this problem,
    /// [`SdpError::Shape`] if `value` does not have the variable's shape.
    pub fn set(&mut self, var: Var, value: DMatrix<f64>) -> Result<(), SdpError> {
        if var.problem != self.problem {
            return Err(SdpError::ForeignVariable {
                context: "VarValues::set".into(),
            });
        }
        let Some(slot) = self.values.get_mut(var.index) else {
            return Err(SdpError::ForeignVariable {
                context: "VarValues::set".into(),
            });
        };
        if value.shape() != var.kind().shape() {
            return Err(SdpError::Shape {
                context: "VarValues::set".into(),
                detail: format!(
                    "variable is {}×{}, value is {}×{}",
                    var.rows(),
                    var.cols(),
                    value.nrows(),
                    value.ncols()
                ),
            });
        }
        *slot = value;
        Ok(())
    }

    /// All values, in declaration order.
    #[must_use]
    pub fn as_slice(&self) -> &[DMatrix<f64>] {
        &self.values
    }
}
