//! Solver settings: a builder with defaults and a `validate()`; the QP
//! back end's own settings are in [`QpSettings`].

mod qp;

pub use qp::{ClarabelSettings, IpmTuning, QpForm, QpSettings, RiccatiSettings};

use crate::error::SolverError;

/// The longest horizon a solver is created for: its buffers grow with it,
/// and a horizon beyond memory must be an error, not an abort.
const MAX_HORIZON: usize = 100_000;

/// How [`RtiSolver::solve`](crate::RtiSolver::solve) takes the step of
/// each Gauss-Newton iteration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Globalization {
    /// The full QP step, as RTI does.
    FullStep,
    /// Backtracking on the controls: each step's controls are scaled by
    /// `alpha = 1, 1/2, ...` until the cost of the trajectory simulated
    /// from `x0` (with the soft rows' penalties, plus a fixed large
    /// penalty on the hard bounds' and constraints' violations) does not
    /// rise. Gauss-Newton on nonzero-residual problems (the quartic cost
    /// of S5) needs it. Single shooting: a model whose simulation diverges
    /// under the first guess is better served by the multiple-shooting
    /// searches below.
    SimulatedCost,
    /// Backtracking on the multiple-shooting trajectories with an exact
    /// l1 merit function: the cost with the soft constraints' penalties,
    /// plus `sigma` times the dynamics defects and every hard bound and
    /// constraint's violation, with an Armijo condition on the step's
    /// predicted decrease. `sigma` follows the QP's multipliers (twice the
    /// largest, in cost units, and never decreasing within a solve).
    MeritLineSearch,
    /// Backtracking on the multiple-shooting trajectories with a filter
    /// (IPOPT's line search): a trial point is taken where it reduces the
    /// infeasibility (the defects and the hard rows' violations, as for
    /// [`Globalization::MeritLineSearch`]) or the cost enough, and no
    /// earlier point was better in both; near feasibility a cost-driven
    /// step needs Armijo's decrease of the cost. No penalty weight: a step
    /// that trades some feasibility for cost is not refused far from a
    /// solution, where an l1 merit with a large weight takes tiny steps.
    FilterLineSearch,
}

/// When [`RtiSolver::solve`](crate::RtiSolver::solve) stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Termination {
    /// ACADO's KKT value of the last QP, `|g' z| + sum |lambda_i b_i|`
    /// (the sum over the rows and the dynamics, whose `b` are the
    /// defects), below [`SolverSettings::kkt_tolerance`]: a measure of the step
    /// (the thesis's test). It floors where the QP's complementarity
    /// does (about 1e-8 with the Riccati IPM on large bound rows). A soft
    /// row violated at the solution counts as a step from its violation,
    /// so a solve can end on a softened row.
    StepMeasure,
    /// The first-order residuals at the iterate, each below its tolerance
    /// (acados's test; their values are in every
    /// [`SolveReport`](crate::SolveReport)).
    Residuals(KktTolerances),
}

/// Tolerances of [`Termination::Residuals`], in the units of
/// [`KktResiduals`](crate::KktResiduals).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KktTolerances {
    /// On the Lagrangian's gradient.
    pub stationarity: f64,
    /// On the dynamics' defects.
    pub equality: f64,
    /// On the hard bounds' and constraints' violations.
    pub inequality: f64,
    /// On the products of multipliers and constraint slacks.
    pub complementarity: f64,
}

impl KktTolerances {
    /// The same tolerance on every residual.
    pub fn all(tol: f64) -> Self {
        KktTolerances { stationarity: tol, equality: tol, inequality: tol, complementarity: tol }
    }
}

impl Termination {
    /// [`Termination::Residuals`] with one tolerance on every residual.
    pub fn residuals(tol: f64) -> Self {
        Termination::Residuals(KktTolerances::all(tol))
    }
}

/// The Hessian of each step's QP.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hessian {
    /// Gauss-Newton: `J' W J` of the least-squares residuals, positive
    /// semidefinite and free of second derivatives; a general cost
    /// (`stage_cost`, `terminal_cost`) still enters with its exact Hessian.
    GaussNewton,
    /// The exact Hessian of the Lagrangian: the residuals' and the general
    /// costs' curvature, and the dynamics' and the path and terminal
    /// constraints' contracted with their multipliers (the last QP's, along
    /// the step taken), from the second derivatives the macro emitted.
    /// Kept convex by [`SolverSettings::regularization`].
    Exact,
}

/// How each stage block `[Q S; S' R]` of the QP's Hessian is made positive
/// definite where it is not, once the exact Hessian or a general cost put
/// curvature in it (a Gauss-Newton block of least squares alone is left as
/// it is). The solution a solve converges to does not depend on it: only the
/// steps towards it do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Regularization {
    /// The blocks unchanged: a back end may fail on an indefinite one.
    None,
    /// Eigenvalues below `min_eigenvalue` raised to it (acados's `PROJECT`).
    Project {
        /// The smallest eigenvalue a block keeps.
        min_eigenvalue: f64,
    },
    /// Eigenvalues replaced by their magnitudes, at least `min_eigenvalue`
    /// (acados's `MIRROR`): negative curvature becomes positive curvature
    /// of the same size, which keeps steps short where the model is concave.
    Mirror {
        /// The smallest eigenvalue a block keeps.
        min_eigenvalue: f64,
    },
    /// The Hessian as it is wherever the QP is strictly convex on its
    /// dynamics (every reduced block `R + B'PB` of a Riccati recursion of the
    /// Hessian positive definite), else the smallest shift `delta I` of
    /// every block that makes it so: tried from a third of the last shift
    /// (first 1e-4; a convex QP lowers the remembered shift by a third, not
    /// below 1e-4) upwards by factors of ten, IPOPT's inertia correction
    /// on the stagewise QP. Blocks that are indefinite alone but convex
    /// together, as where a cost is bilinear, keep their exact curvature.
    /// The check holds the rows the last QP found active (a soft row whose
    /// slack is positive bends by the slack's curvature instead); should the QP
    /// fail, it is convexified on the dynamics alone and solved again.
    /// clarabel on the sparse QP needs every block semidefinite: there it
    /// is [`Regularization::Project`] with `min_eigenvalue` 1e-4. In
    /// [`RtiSolver::solve`](crate::RtiSolver::solve) the check also finds
    /// saddle points, which the solve leaves along negative curvature.
    Convexify,
}

impl Regularization {
    /// The eigenvalue map, or `None` for [`Regularization::None`].
    pub(crate) fn map(self) -> Option<impl Fn(f64) -> f64> {
        let (floor, mirror) = match self {
            Regularization::None | Regularization::Convexify => return None,
            Regularization::Project { min_eigenvalue } => (min_eigenvalue, false),
            Regularization::Mirror { min_eigenvalue } => (min_eigenvalue, true),
        };
        Some(move |l: f64| if mirror { l.abs().max(floor) } else { l.max(floor) })
    }
}

/// Settings of an [`RtiSolver`](crate::RtiSolver).
#[derive(Clone, Debug)]
pub struct SolverSettings {
    /// Number of intervals `N`; `None` takes the declared horizon.
    pub horizon: Option<usize>,
    /// The QP back end and its settings.
    pub qp: QpSettings,
    /// Bound on iterations of [`RtiSolver::solve`](crate::RtiSolver::solve).
    pub max_iterations: usize,
    /// Tolerance of [`Termination::StepMeasure`].
    pub kkt_tolerance: f64,
    /// When [`RtiSolver::solve`](crate::RtiSolver::solve) stops. On the
    /// residuals, `solve` solves its QPs to a ten-thousandth of the
    /// tightest residual tolerance where the QP's own tolerance is looser,
    /// so that the QP's error does not floor the residuals; the RTI loop
    /// keeps the configured one.
    pub termination: Termination,
    /// Levenberg-Marquardt term `mu I` added to the Gauss-Newton Hessian of
    /// every stage: keeps the QP strictly convex where the residual
    /// Jacobians lose rank (quartic costs at the origin).
    pub levenberg_marquardt: f64,
    /// How [`RtiSolver::solve`](crate::RtiSolver::solve) takes each step:
    /// by default the filter line search (the RTI loop's `feedback` always
    /// takes the full step).
    pub globalization: Globalization,
    /// The Hessian of the RTI loop's QPs ([`RtiSolver::prepare`](crate::RtiSolver::prepare)
    /// and `feedback`): Gauss-Newton by default.
    pub hessian: Hessian,
    /// The Hessian of [`RtiSolver::solve`](crate::RtiSolver::solve)'s
    /// iterations. `None` (the default) takes the exact Hessian where the
    /// model has one (every model but those too large for the macro to
    /// differentiate twice), else Gauss-Newton: iterated to convergence,
    /// Gauss-Newton is only linear where constraints or dynamics have
    /// curvature at the solution, and cycles on some problems.
    pub solve_hessian: Option<Hessian>,
    /// How a stage block of the Hessian with curvature in it is kept convex.
    pub regularization: Regularization,
    /// Estimation: the initial state is a variable, weighted by the arrival
    /// cost ([`RtiSolver::set_arrival_cost`](crate::RtiSolver::set_arrival_cost)),
    /// as in moving horizon estimation. Needs [`QpSettings::Riccati`].
    pub free_initial_state: bool,
}

impl Default for SolverSettings {
    /// The Riccati interior-point method (allocation-free), Gauss-Newton
    /// in the RTI loop, and for `solve` the exact Hessian, at most 200
    /// iterations, stopped on the step measure at 1e-4 (the thesis's
    /// test), each step backtracked by the filter line search.
    fn default() -> Self {
        SolverSettings {
            horizon: None,
            qp: QpSettings::default(),
            max_iterations: 200,
            kkt_tolerance: 1e-4,
            termination: Termination::StepMeasure,
            levenberg_marquardt: 0.0,
            globalization: Globalization::FilterLineSearch,
            hessian: Hessian::GaussNewton,
            solve_hessian: None,
            regularization: Regularization::Convexify,
            free_initial_state: false,
        }
    }
}

impl SolverSettings {
    /// Sets the horizon.
    pub fn horizon(mut self, n: usize) -> Self {
        self.horizon = Some(n);
        self
    }
    /// Sets the QP back end and its settings: a [`RiccatiSettings`] or a
    /// [`ClarabelSettings`].
    pub fn qp(mut self, qp: impl Into<QpSettings>) -> Self {
        self.qp = qp.into();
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

    /// Sets when `solve` stops.
    pub fn termination(mut self, t: Termination) -> Self {
        self.termination = t;
        self
    }

    /// Sets the Levenberg-Marquardt term.
    pub fn levenberg_marquardt(mut self, mu: f64) -> Self {
        self.levenberg_marquardt = mu;
        self
    }

    /// Sets how `solve` takes its steps.
    pub fn globalization(mut self, g: Globalization) -> Self {
        self.globalization = g;
        self
    }

    /// Sets the Hessian of every QP: the RTI loop's and `solve`'s.
    pub fn hessian(mut self, h: Hessian) -> Self {
        self.hessian = h;
        self.solve_hessian = Some(h);
        self
    }

    /// Sets the Hessian of `solve`'s iterations alone (the RTI loop keeps
    /// [`SolverSettings::hessian`]).
    pub fn solve_hessian(mut self, h: Hessian) -> Self {
        self.solve_hessian = Some(h);
        self
    }

    /// The Hessian `solve` iterates with for a model that has the exact
    /// Hessian (`has_exact`) or not.
    pub(crate) fn solve_hessian_for(&self, has_exact: bool) -> Hessian {
        match self.solve_hessian {
            Some(h) => h,
            None if has_exact => Hessian::Exact,
            None => Hessian::GaussNewton,
        }
    }

    /// Sets how blocks with curvature are kept convex.
    pub fn regularization(mut self, r: Regularization) -> Self {
        self.regularization = r;
        self
    }

    /// Makes the initial state a variable (estimation).
    pub fn free_initial_state(mut self, on: bool) -> Self {
        self.free_initial_state = on;
        self
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SolverError> {
        if self.horizon == Some(0) {
            return Err(SolverError::Settings("the horizon must be at least 1"));
        }
        if self.horizon.is_some_and(|n| n > MAX_HORIZON) {
            return Err(SolverError::Settings("the horizon must be at most 100,000 intervals"));
        }
        if self.max_iterations == 0 {
            return Err(SolverError::Settings("max_iterations must be at least 1"));
        }
        if !(self.kkt_tolerance.is_finite() && self.kkt_tolerance > 0.0) {
            return Err(SolverError::Settings("kkt_tolerance must be positive and finite"));
        }
        if self.free_initial_state && !matches!(self.qp, QpSettings::Riccati(_)) {
            return Err(SolverError::Settings("a free initial state needs the Riccati back end (QpSettings::Riccati)"));
        }
        self.qp.validate()?;
        if !(self.levenberg_marquardt.is_finite() && self.levenberg_marquardt >= 0.0) {
            return Err(SolverError::Settings("levenberg_marquardt must be finite and not negative"));
        }
        if let Termination::Residuals(t) = self.termination {
            if ![t.stationarity, t.equality, t.inequality, t.complementarity].iter().all(|v| v.is_finite() && *v > 0.0) {
                return Err(SolverError::Settings("every KKT tolerance must be positive and finite"));
            }
        }
        if let Regularization::Project { min_eigenvalue } | Regularization::Mirror { min_eigenvalue } = self.regularization {
            if !(min_eigenvalue.is_finite() && min_eigenvalue > 0.0) {
                return Err(SolverError::Settings("a regularization's min_eigenvalue must be positive and finite"));
            }
        }
        Ok(())
    }
}
