//! What a feedback step and a solve report.

use crate::qp::QpStatus;

/// What one feedback step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// The QP's outcome.
    pub qp_status: QpStatus,
    /// QP iterations.
    pub qp_iterations: u32,
    /// Whether the step was taken. When the QP failed it was not, and
    /// [`RtiSolver::control`](crate::RtiSolver::control) is the first control of the previous
    /// (shifted) solution: the fallback.
    pub step_taken: bool,
    /// The KKT value `|q' z| + sum |lambda_i b_i|` of the QP (ACADO's
    /// measure), the sum over the rows and the dynamics' defects.
    pub kkt: f64,
    /// The largest slack of a soft constraint: positive when a constraint
    /// had to be softened.
    pub max_slack: f64,
    /// After [`RtiSolver::prepare_advanced`](crate::RtiSolver::prepare_advanced):
    /// the tangent step to the actual state was not finite or violated a
    /// hard constraint of the plan beyond the QP's tolerance, so the QP was
    /// solved at the actual state instead (and this report is that solve's).
    pub resolved_at_state: bool,
}

impl StepReport {
    /// A step not taken: a usable status whose solution could not be used
    /// becomes `Failed`.
    pub(super) fn not_taken(status: QpStatus, iterations: u32) -> Self {
        let qp_status = if status.is_usable() { QpStatus::Failed } else { status };
        StepReport { qp_status, qp_iterations: iterations, step_taken: false, kkt: f64::INFINITY, max_slack: 0.0, resolved_at_state: false }
    }

    /// Whether a soft constraint is violated in the solution.
    pub fn softened(&self) -> bool {
        self.max_slack > 1e-6
    }
}

/// The first-order residuals of the NLP at the solution, with the
/// multiplier estimates of its last QP (taken along the step), as acados
/// reports them; in cost units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KktResiduals {
    /// The largest entry of the Lagrangian's gradient (in the controls and
    /// the states; not in a fixed initial state).
    pub stationarity: f64,
    /// The largest dynamics defect `|F(x_k, u_k) - x_{k+1}|`.
    pub equality: f64,
    /// The largest violation of a hard bound or constraint.
    pub inequality: f64,
    /// The largest product of a hard row's multiplier and its slack.
    pub complementarity: f64,
}

impl KktResiduals {
    /// Whether every residual is within its tolerance.
    pub fn within(&self, tol: &crate::KktTolerances) -> bool {
        self.stationarity <= tol.stationarity
            && self.equality <= tol.equality
            && self.inequality <= tol.inequality
            && self.complementarity <= tol.complementarity
    }
}

/// What [`RtiSolver::solve`](crate::RtiSolver::solve) did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    /// QP steps taken.
    pub iterations: usize,
    /// Whether the settings' [`Termination`](crate::Termination) test was met.
    pub converged: bool,
    /// The last step.
    pub last: StepReport,
    /// The first-order residuals at the point it ended at.
    pub residuals: KktResiduals,
    /// What the exact Hessian says of that point, where it was checked.
    pub second_order: Option<SecondOrder>,
    /// Steps taken along a direction of negative curvature, away from a
    /// point where the first-order conditions held (a saddle).
    pub saddle_escapes: usize,
}

/// The second-order conditions at the end of a
/// [`solve`](crate::RtiSolver::solve) with the exact Hessian and
/// [`Regularization::Convexify`](crate::Regularization::Convexify): the
/// Hessian of the Lagrangian with the multiplier estimates, on the
/// dynamics and the rows those estimates hold active (as in the
/// convexification's check).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SecondOrder {
    /// Positive definite there: a strict local minimum, where the
    /// first-order residuals are small too.
    PositiveDefinite,
    /// Not: a saddle point or a maximum where the first-order residuals
    /// are small (the solve found no descent along its negative curvature),
    /// or a point still far from one.
    Indefinite,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::KktTolerances;

    #[test]
    fn within_means_every_residual_at_most_its_tolerance() {
        let tol = KktTolerances { stationarity: 1.0, equality: 2.0, inequality: 3.0, complementarity: 4.0 };
        let at = KktResiduals { stationarity: 1.0, equality: 2.0, inequality: 3.0, complementarity: 4.0 };
        assert!(at.within(&tol));
        let beyond = [
            KktResiduals { stationarity: 1.5, ..at },
            KktResiduals { equality: 2.5, ..at },
            KktResiduals { inequality: 3.5, ..at },
            KktResiduals { complementarity: 4.5, ..at },
        ];
        for r in beyond {
            assert!(!r.within(&tol), "{r:?}");
        }
    }

    #[test]
    fn softened_means_a_slack_above_a_millionth() {
        let report = |max_slack| StepReport { max_slack, ..StepReport::not_taken(QpStatus::Solved, 3) };
        assert!(!report(0.0).softened() && !report(1e-6).softened());
        assert!(report(2e-6).softened());
        assert_eq!(report(0.0).qp_status, QpStatus::Failed, "a usable status whose step was not taken");
        assert_eq!(report(0.0).qp_iterations, 3);
    }
}
