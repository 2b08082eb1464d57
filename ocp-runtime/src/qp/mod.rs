//! The stagewise QP of each step ([`OcpQp`], over the row catalog
//! [`Rows`]) and the back ends that solve it, behind one trait,
//! [`OcpQpSolver`]: the Riccati interior-point method on the stage
//! structure, and general QP solvers (clarabel) on the sparse or the
//! condensed QP through [`matrix::MatrixSolver`]. Nothing here knows the
//! RTI solver that forms the QP.

#[cfg(feature = "std")]
pub(crate) mod matrix;
pub(crate) mod ocp_qp;
pub(crate) mod riccati;
pub(crate) mod rows;
pub(crate) mod step_measure;

pub(crate) use ocp_qp::OcpQp;
pub(crate) use rows::{RowKind, Rows};

use nalgebra::DMatrix;

/// What a QP solve ended with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved to the back end's tolerance.
    Solved,
    /// Solved to a reduced accuracy.
    AlmostSolved,
    /// No point satisfies the (linearized, hard) constraints.
    Infeasible,
    /// Iteration limit reached.
    MaxIterations,
    /// A numerical failure or lack of progress.
    Failed,
}

impl QpStatus {
    /// Whether the solution can be used.
    pub fn is_usable(self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::AlmostSolved)
    }
}

/// A solver of the stagewise QP, created once for a problem's sizes and
/// row catalog, then called every step. The RTI solver talks to every back
/// end through it alone.
pub(crate) trait OcpQpSolver {
    /// The preparation: takes the QP's values, everything but the initial
    /// state, and does what it can before that arrives. False, with its
    /// warm start as it was, when a value it reads is not finite: no
    /// [`OcpQpSolver::solve`] may follow before the next preparation.
    fn prepare(&mut self, qp: &OcpQp) -> bool;

    /// Solves the prepared QP with the initial step `dx0` (zero for a free
    /// initial state). A usable status means a finite solution.
    fn solve(&mut self, qp: &OcpQp, dx0: &[f64]) -> QpStatus;

    /// Iterations of the last solve.
    fn iterations(&self) -> u32;

    /// The last solution's step `(dx, du)` (`nx x (N + 1)`, `nu x N`).
    fn step_into(&self, qp: &OcpQp, dx0: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>);

    /// ACADO's KKT value `|g' z| + sum |lambda_i b_i|` of the last solution
    /// (the sum over the rows and, where the back end keeps them, the
    /// dynamics, whose `b` are the defects), with each soft row's slack
    /// counted from the violation the row has at the linearization point
    /// (see `step_measure`), and its largest slack of a soft row.
    fn kkt_and_slack(&self, qp: &OcpQp) -> (f64, f64);

    /// The last solution's multipliers of the catalog's rows, in its
    /// order (`lambda >= 0` of `C_r z - s <= rhs_r`), in QP units.
    fn row_multipliers(&self) -> &[f64];

    /// The largest magnitude of the last solution's multipliers (dynamics
    /// and rows), in QP units (half the cost): what an exact penalty on
    /// the constraints' violation must exceed.
    fn multiplier_bound(&self) -> f64;

    /// Moves the warm start one stage forward, as the guess is shifted.
    fn shift_warm_start(&mut self) {}

    /// The next solve starts cold.
    fn forget_warm_start(&mut self) {}

    /// Whether it needs every stage block of the Hessian positive
    /// semidefinite, not only the QP convex on its dynamics.
    fn needs_semidefinite_blocks(&self) -> bool {
        false
    }

    /// `(variables, rows)` of the QP as this back end sees it.
    fn size(&self) -> (usize, usize);

    /// The tolerance the next solves are solved to.
    fn tolerance(&self) -> f64;

    /// Solves to `tol` from the next solve on (`solve` tightens it as the
    /// NLP's residuals fall).
    fn set_tolerance(&mut self, tol: f64);

    /// Solves to the tolerance on every residual (`true`), or with the
    /// floors a back end keeps for the robustness of real-time steps (the
    /// Riccati IPM's [`IpmTuning::complementarity_floor`](crate::IpmTuning::complementarity_floor)).
    /// `solve` asks for it while it stops on the KKT residuals.
    fn set_floorless(&mut self, _floorless: bool) {}

    /// The tangent steps of the advanced-step split, where the back end
    /// has them.
    fn tangents(&mut self) -> Option<&mut dyn Tangents> {
        None
    }
}

/// First-order moves of the last solution, on the factorization that the
/// last solve left (the advanced-step split of the MPC and of the MHE).
pub(crate) trait Tangents {
    /// Whether [`Tangents::move_initial_state`] can run.
    fn initial_state_ready(&self) -> bool;

    /// The last solution moved to first order by `delta` on the initial
    /// state, into `(dx, du)`.
    fn move_initial_state(&self, delta: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>);

    /// Whether the step `(dx, du)` meets the QP's hard rows (state bounds,
    /// hard path and terminal constraints; the controls are clipped into
    /// their bounds anyway) to within the back end's tolerance.
    fn tangent_satisfies_hard_rows(&mut self, qp: &OcpQp, dx: &DMatrix<f64>, du: &DMatrix<f64>) -> bool;

    /// Whether [`Tangents::move_state_gradient`] can run.
    fn gradient_ready(&self) -> bool;

    /// The last solution's change, to first order, when the state gradient
    /// of `stage` moves by `dq`, into `(dx, du)`.
    fn move_state_gradient(&mut self, stage: usize, dq: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>);
}
