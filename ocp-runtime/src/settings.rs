//! Solver settings: a builder with defaults and a `validate()`.

use crate::error::SolverError;

/// How the QP of each step is formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpForm {
    /// Full condensing: the states are eliminated, leaving a dense QP in the
    /// controls (and slacks), built by an O(N^2) algorithm as ACADO does.
    Condensed,
    /// The uncondensed multiple-shooting QP, states and controls of every stage.
    Sparse,
}

/// Which QP solver runs the QP.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpSolverKind {
    /// `clarabel`, the general interior-point reference.
    Clarabel,
    /// Our structure-exploiting interior-point method: Riccati recursion
    /// over the stages (HPIPM's approach); needs [`QpForm::Sparse`].
    RiccatiIpm,
}

/// Settings of an [`RtiSolver`](crate::RtiSolver).
#[derive(Clone, Debug)]
pub struct SolverSettings {
    /// Number of intervals `N`; `None` takes the declared horizon.
    pub horizon: Option<usize>,
    /// Condensed or sparse QP.
    pub qp_form: QpForm,
    /// The QP solver.
    pub qp_solver: QpSolverKind,
    /// Bound on iterations of [`RtiSolver::solve`](crate::RtiSolver::solve).
    pub max_iterations: usize,
    /// KKT tolerance of [`RtiSolver::solve`](crate::RtiSolver::solve).
    pub kkt_tolerance: f64,
    /// Levenberg-Marquardt term `mu I` added to the Gauss-Newton Hessian of
    /// every stage: keeps the QP strictly convex where the residual
    /// Jacobians lose rank (quartic costs at the origin).
    pub levenberg_marquardt: f64,
    /// Backtracking line search in [`RtiSolver::solve`](crate::RtiSolver::solve):
    /// each step's controls are scaled by `alpha = 1, 1/2, ...` until the
    /// cost of the trajectory simulated from `x0` (plus a penalty on bound
    /// violations) decreases. Off, every iteration takes the full step, as
    /// RTI does. Gauss-Newton on nonzero-residual problems (the quartic
    /// cost of S5) needs it to converge.
    pub line_search: bool,
    /// Estimation: the initial state is a variable, weighted by the arrival
    /// cost ([`RtiSolver::set_arrival_cost`](crate::RtiSolver::set_arrival_cost)),
    /// as in moving horizon estimation. Needs [`QpSolverKind::RiccatiIpm`].
    pub free_initial_state: bool,
    /// Tolerance of the Riccati interior-point method on its residuals and
    /// complementarity (the mean below it, the largest below the larger of
    /// it and 1e-8). An RTI step needs no more than the accuracy of its
    /// linearization; tighten it to compare QP back ends.
    pub qp_tolerance: f64,
    /// Warm start of the Riccati interior-point method from the previous
    /// step's multipliers, shifted with the guess: first speculatively,
    /// with the last active set kept (one or two Newton steps where it has
    /// not moved), then, if that does not converge, moved away from the
    /// boundary (`qp::riccati_ipm::SPECULATIVE_FLOOR`, `WARM_START_FLOOR`).
    pub qp_warm_start: bool,
}

impl Default for SolverSettings {
    /// The sparse QP with the Riccati interior-point method (allocation-free),
    /// and the thesis's 10 iterations at 1e-4.
    fn default() -> Self {
        SolverSettings {
            horizon: None,
            qp_form: QpForm::Sparse,
            qp_solver: QpSolverKind::RiccatiIpm,
            max_iterations: 10,
            kkt_tolerance: 1e-4,
            levenberg_marquardt: 0.0,
            line_search: false,
            free_initial_state: false,
            qp_tolerance: 1e-6,
            qp_warm_start: true,
        }
    }
}

impl SolverSettings {
    /// Sets the horizon.
    pub fn horizon(mut self, n: usize) -> Self {
        self.horizon = Some(n);
        self
    }
    /// Sets the QP form.
    pub fn qp_form(mut self, form: QpForm) -> Self {
        self.qp_form = form;
        self
    }
    /// Sets the QP solver.
    pub fn qp_solver(mut self, kind: QpSolverKind) -> Self {
        self.qp_solver = kind;
        self
    }
    /// Sets the iteration bound of `solve`.
    pub fn max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = n;
        self
    }
    /// Sets the KKT tolerance of `solve`.
    pub fn kkt_tolerance(mut self, tol: f64) -> Self {
        self.kkt_tolerance = tol;
        self
    }

    /// Sets the Levenberg-Marquardt term.
    pub fn levenberg_marquardt(mut self, mu: f64) -> Self {
        self.levenberg_marquardt = mu;
        self
    }

    /// Turns the line search of `solve` on or off.
    pub fn line_search(mut self, on: bool) -> Self {
        self.line_search = on;
        self
    }

    /// Makes the initial state a variable (estimation).
    pub fn free_initial_state(mut self, on: bool) -> Self {
        self.free_initial_state = on;
        self
    }

    /// Sets the Riccati interior-point method's tolerance.
    pub fn qp_tolerance(mut self, tol: f64) -> Self {
        self.qp_tolerance = tol;
        self
    }

    /// Turns the Riccati interior-point method's warm start on or off.
    pub fn qp_warm_start(mut self, on: bool) -> Self {
        self.qp_warm_start = on;
        self
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SolverError> {
        if self.horizon == Some(0) {
            return Err(SolverError::Settings("the horizon must be at least 1"));
        }
        if self.max_iterations == 0 {
            return Err(SolverError::Settings("max_iterations must be at least 1"));
        }
        if !(self.kkt_tolerance.is_finite() && self.kkt_tolerance > 0.0) {
            return Err(SolverError::Settings("kkt_tolerance must be positive and finite"));
        }
        if self.free_initial_state && self.qp_solver != QpSolverKind::RiccatiIpm {
            return Err(SolverError::Settings("a free initial state needs QpSolverKind::RiccatiIpm"));
        }
        if !(self.qp_tolerance.is_finite() && self.qp_tolerance > 0.0) {
            return Err(SolverError::Settings("qp_tolerance must be positive and finite"));
        }
        if !(self.levenberg_marquardt.is_finite() && self.levenberg_marquardt >= 0.0) {
            return Err(SolverError::Settings("levenberg_marquardt must be finite and not negative"));
        }
        Ok(())
    }
}
