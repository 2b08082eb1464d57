//! The real-time iteration (RTI) solver: multiple shooting, Gauss-Newton
//! or the exact Hessian, condensed or sparse QP, a preparation/feedback
//! split, and no heap allocation after [`RtiSolver::new`].

use alloc::{boxed::Box, vec::Vec};
mod convexity;
mod curvature;
mod data;
mod filter;
pub(crate) mod linearize;
mod merit;
mod multipliers;
mod report;
mod row_rhs;
mod saddle;
mod solve;

pub(crate) use data::is_diagonal;
pub(crate) use linearize::Linearization;
pub use report::{KktResiduals, SecondOrder, SolveReport, StepReport};

use crate::error::{check_finite, check_len, SolverError};
use crate::linalg::{col, col_mut};
use crate::model::OcpModel;
#[cfg(feature = "std")]
use crate::qp::matrix::MatrixSolver;
use crate::qp::riccati::RiccatiIpm;
use crate::qp::{OcpQpSolver, QpStatus, Rows};
use crate::settings::{Hessian, QpSettings, SolverSettings};
use crate::timing::{Clock, Stopwatch, Timings};
use core::marker::PhantomData;
use curvature::Curvature;
use data::ProblemData;
use multipliers::Multipliers;
use nalgebra::{DMatrix, DVector};
use row_rhs::row_rhs_into;

/// An RTI solver for the model `M` (Gauss-Newton by default; see
/// [`SolverSettings::hessian`](crate::SolverSettings::hessian)).
///
/// The usual real-time loop, with preparation between samples:
///
/// ```
/// # use ocp_runtime::{ocp, OcpModel, RtiSolver, SolverSettings};
/// # ocp! {
/// #     pub struct Cart;
/// #     horizon = 20;
/// #     state p, v;
/// #     control a;
/// #     dynamics ode(rk4, dt = 0.1) { der(p) = v; der(v) = a; }
/// #     stage_residual { p; v; a; }
/// #     terminal_residual { p; v; }
/// #     bounds { -1.0 <= a <= 1.0; }
/// # }
/// # fn main() -> Result<(), Box<dyn core::error::Error>> {
/// let mut solver = RtiSolver::<Cart>::new(SolverSettings::default())?;
/// let mut x = [1.0, 0.0];
/// for _ in 0..30 {
///     solver.prepare()?;                     // before the new state is known
///     let report = solver.feedback(&x)?;     // insert it, solve the QP
///     assert!(report.step_taken);
///     let mut next = [0.0; 2];
///     Cart::dynamics(&x, solver.control(), &[], &mut next)?; // the plant
///     x = next;
///     solver.shift();
/// }
/// assert!(x[0].abs() < 0.5); // on its way to the origin
/// # Ok(())
/// # }
/// ```
///
/// With the Riccati back end the QP can move into the preparation, solved
/// at a predicted state, and the feedback becomes a first-order update (see
/// [`RtiSolver::prepare_advanced`]):
///
/// ```
/// # use ocp_runtime::{ocp, OcpModel, RtiSolver, SolverSettings};
/// # ocp! {
/// #     pub struct Cart;
/// #     horizon = 20;
/// #     state p, v;
/// #     control a;
/// #     dynamics ode(rk4, dt = 0.1) { der(p) = v; der(v) = a; }
/// #     stage_residual { p; v; a; }
/// #     terminal_residual { p; v; }
/// # }
/// # fn main() -> Result<(), Box<dyn core::error::Error>> {
/// let mut solver = RtiSolver::<Cart>::new(SolverSettings::default())?;
/// let (x, x0_predicted) = ([1.0, 0.0], [1.001, 0.0]);
/// solver.prepare_advanced(&x0_predicted)?; // the QP, before the state is known
/// let report = solver.feedback(&x)?;       // a tangent step: microseconds
/// assert!(report.step_taken && !report.resolved_at_state);
/// # Ok(())
/// # }
/// ```
pub struct RtiSolver<M: OcpModel> {
    n: usize,
    settings: SolverSettings,
    /// What the user sets: references, weights, bounds, parameters, guess.
    data: ProblemData,
    // The workspace of the steps.
    lin: Linearization,
    /// What the Gauss-Newton Hessian leaves out, and the multipliers for it.
    curvature: Curvature,
    /// The multiplier estimates, tracked where the exact Hessian or a
    /// running `solve` needs them.
    multipliers: Multipliers,
    track_multipliers: bool,
    rows: Rows,
    qp_solver: Box<dyn OcpQpSolver>,
    dx0: DVector<f64>,
    dx: DMatrix<f64>,
    du: DMatrix<f64>,
    prepared: bool,
    /// The preparation solved the QP at a predicted state (advanced step):
    /// what the feedback will report of it.
    advanced: Option<StepReport>,
    linearization_ok: bool,
    /// Feedbacks in a row whose linearization was not finite (see
    /// [`RtiSolver::feedback`]).
    unusable_guesses: u8,
    last: Option<StepReport>,
    timings: Timings,
    stopwatch: Stopwatch,
    sim: DVector<f64>,
    /// Scratch for the weights' definiteness checks (the largest weight)
    /// and the KKT residuals.
    weight_scratch: Vec<f64>,
    /// The merit line search's scratch (constraint values) and penalty.
    merit_g: DVector<f64>,
    merit_gn: DVector<f64>,
    merit_sigma: f64,
    /// The filter line search's filter.
    filter: filter::Filter,
    x_old: DMatrix<f64>,
    u_old: DMatrix<f64>,
    _model: PhantomData<M>,
}

impl<M: OcpModel> RtiSolver<M> {
    /// Creates the solver: every buffer, the QP's pattern and the QP back
    /// end. The guess starts at zero, references at zero, weights at identity.
    pub fn new(settings: SolverSettings) -> Result<Self, SolverError> {
        settings.validate()?;
        let asks_exact = settings.hessian == Hessian::Exact || settings.solve_hessian == Some(Hessian::Exact);
        if asks_exact && !M::HAS_EXACT_HESSIAN {
            return Err(SolverError::Model(crate::ModelError::NoHessian));
        }
        let n = settings.horizon.unwrap_or(M::HORIZON);
        let (nx, nu) = (M::NX, M::NU);
        let rows = Rows::new::<M>(n, settings.free_initial_state);
        let qp_solver: Box<dyn OcpQpSolver> = match &settings.qp {
            QpSettings::Riccati(r) => Box::new(RiccatiIpm::<M>::new(n, &rows, rows.nonzeros::<M>(), *r, settings.free_initial_state)),
            #[cfg(feature = "std")]
            QpSettings::Clarabel(c) => {
                Box::new(MatrixSolver::clarabel((nx, nu, M::NG, M::NGN), n, rows.clone(), c).map_err(|_| SolverError::QpSetup)?)
            }
            #[cfg(not(feature = "std"))]
            QpSettings::Clarabel(_) => return Err(SolverError::Settings("the clarabel back end needs the `std` feature")),
        };
        // A back end that needs each block semidefinite takes the projection.
        let regularization = match settings.regularization {
            crate::Regularization::Convexify if qp_solver.needs_semidefinite_blocks() => {
                crate::Regularization::Project { min_eigenvalue: 1e-4 }
            }
            r => r,
        };
        let curvature = Curvature::new::<M>(n, settings.hessian, regularization);
        let multipliers = Multipliers::new((nx, M::NG, M::NGN), n, &rows);
        Ok(RtiSolver {
            n,
            data: ProblemData::new::<M>(n, settings.free_initial_state),
            settings,
            lin: Linearization::new::<M>(n, &rows),
            curvature,
            multipliers,
            track_multipliers: false,
            rows,
            qp_solver,
            dx0: DVector::zeros(nx),
            dx: DMatrix::zeros(nx, n + 1),
            du: DMatrix::zeros(nu, n),
            prepared: false,
            advanced: None,
            linearization_ok: false,
            unusable_guesses: 0,
            last: None,
            timings: Timings::default(),
            stopwatch: Stopwatch::default(),
            sim: DVector::zeros(nx),
            weight_scratch: vec![0.0; M::NY.max(M::NYN).max(nx).pow(2).max(nx + nu)],
            merit_g: DVector::zeros(M::NG),
            merit_gn: DVector::zeros(M::NGN),
            merit_sigma: 0.0,
            filter: filter::Filter::new(),
            x_old: DMatrix::zeros(nx, n + 1),
            u_old: DMatrix::zeros(nu, n),
            _model: PhantomData,
        })
    }

    /// The horizon `N`.
    pub fn horizon(&self) -> usize {
        self.n
    }

    /// The settings it was created with.
    pub fn settings(&self) -> &SolverSettings {
        &self.settings
    }

    /// The linearization of the last preparation (for estimators built on
    /// the solver: covariances, arrival-cost updates).
    pub(crate) fn linearization(&self) -> &Linearization {
        &self.lin
    }

    /// The feedback of an estimator: the initial state is free, so no state
    /// is inserted; solves the QP and takes the step.
    pub fn feedback_estimation(&mut self) -> Result<StepReport, SolverError> {
        if !self.settings.free_initial_state {
            return Err(SolverError::Settings("feedback_estimation needs SolverSettings::free_initial_state"));
        }
        let x0: [f64; 0] = [];
        self.feedback_inner(&x0, true)
    }

    /// Preparation: linearize around the current guess and build the QP,
    /// everything that does not need the new initial state.
    // Not inlined: benches/callgrind_s1.sh counts it by its symbol.
    #[inline(never)]
    pub fn prepare(&mut self) -> Result<(), SolverError> {
        self.advanced = None;
        let t0 = self.stopwatch.now();
        self.lin.compute::<M>(&self.data, self.settings.levenberg_marquardt, (&mut self.curvature, &self.multipliers))?;
        if self.curvature.active::<M>() {
            let active = Some((&self.rows, self.multipliers.lambda()));
            self.curvature.convexify(&mut self.lin.qp, active, self.settings.free_initial_state);
        }
        let t1 = self.stopwatch.now();
        self.linearization_ok = self.lin.vectors_are_finite();
        if self.linearization_ok {
            row_rhs_into::<M>(&self.rows, &self.data, &mut self.lin.qp);
            // The back end checks the matrices it reads.
            self.linearization_ok = self.qp_solver.prepare(&self.lin.qp);
        }
        let t2 = self.stopwatch.now();
        self.timings.linearize = t1.saturating_sub(t0);
        self.timings.condense = t2.saturating_sub(t1);
        self.timings.preparation = t2.saturating_sub(t0);
        self.prepared = true;
        Ok(())
    }

    /// The advanced-step preparation (MPC with the Riccati back end): puts
    /// the predicted initial state `x0_predicted` (for instance the model
    /// simulated from the current state under the control being applied)
    /// into the guess, prepares around it and solves the QP there, keeping
    /// the factorization of the solver's last iteration. The next
    /// [`RtiSolver::feedback`] then does no QP solve: it moves that solution
    /// along its tangent to the measured state, a forward sweep over the
    /// horizon, exact to first order in `x0 - x0_predicted` (the tangent of
    /// the interior point's central path: rows active at the solution stay
    /// active, inactive ones do not pull; the controls are then clipped
    /// into their bounds). When the prediction is exact the
    /// step is the one [`RtiSolver::prepare`] and `feedback` would take at
    /// the predicted state; a large error in the prediction can leave a
    /// constraint violated by its second-order term until the next step.
    /// Any change of data before the feedback (references, weights, ...)
    /// makes the feedback prepare and solve as usual.
    // Not inlined: benches/callgrind_s1.sh counts it by its symbol.
    #[inline(never)]
    pub fn prepare_advanced(&mut self, x0_predicted: &[f64]) -> Result<(), SolverError> {
        if self.settings.free_initial_state {
            return Err(SolverError::Settings("an estimator's initial state is free: there is no state to predict"));
        }
        if self.qp_solver.tangents().is_none() {
            return Err(SolverError::Settings("prepare_advanced needs the Riccati back end (QpSettings::Riccati)"));
        }
        check_len("predicted initial state", M::NX, x0_predicted)?;
        check_finite("predicted initial state", 0, x0_predicted)?;
        col_mut(&mut self.data.x, 0).copy_from_slice(x0_predicted);
        self.prepare()?;
        let t0 = self.stopwatch.now();
        self.dx0.fill(0.0);
        let report = if self.linearization_ok {
            let (status, iterations) = self.solve_qp();
            let tangent_ok = status.is_usable() && self.qp_solver.tangents().is_some_and(|t| t.initial_state_ready());
            if tangent_ok {
                let (kkt, max_slack) = self.kkt_and_slack();
                StepReport { qp_status: status, qp_iterations: iterations, step_taken: true, kkt, max_slack, resolved_at_state: false }
            } else {
                StepReport::not_taken(status, iterations)
            }
        } else {
            StepReport::not_taken(QpStatus::Failed, 0)
        };
        self.timings.qp = self.stopwatch.since(t0);
        self.timings.preparation += self.timings.qp;
        self.advanced = Some(report);
        Ok(())
    }

    /// Feedback: insert the initial state `x0`, solve the QP, take the full
    /// step. Prepares first if the data changed since the last preparation.
    /// After [`RtiSolver::prepare_advanced`] (and no change since) it takes
    /// the prepared solution's tangent step to `x0` instead of solving.
    /// A non-finite `x0` is refused and changes nothing; a failed QP is
    /// reported in the [`StepReport`] and the guess is kept, so
    /// [`RtiSolver::control`] returns the fallback. The one exception is a
    /// guess whose linearization is not finite at two feedbacks in a row
    /// (a state or control that overflows the model, after a divergence),
    /// from which no step can come: the second replaces it by a cold start
    /// at `x0`, every state `x0` and the controls kept within their bounds
    /// (zero, clipped, from the third on), with the warm start forgotten,
    /// and the next preparation starts from there. [`RtiSolver::solve`]
    /// replaces such a guess at once and iterates on.
    // Not inlined: benches/callgrind_s1.sh counts it by its symbol.
    #[inline(never)]
    pub fn feedback(&mut self, x0: &[f64]) -> Result<StepReport, SolverError> {
        if self.settings.free_initial_state {
            return Err(SolverError::Settings("an estimator's initial state is free: use feedback_estimation"));
        }
        check_len("initial state", M::NX, x0)?;
        check_finite("initial state", 0, x0)?;
        self.feedback_inner(x0, false)
    }

    #[allow(clippy::needless_range_loop, reason = "`i` indexes the measured state, the first stage and the step together")]
    fn feedback_inner(&mut self, x0: &[f64], free: bool) -> Result<StepReport, SolverError> {
        let advanced = self.advanced.take().filter(|_| self.prepared);
        if !self.prepared {
            self.prepare()?;
        }
        let t0 = self.stopwatch.now();
        for i in 0..M::NX {
            self.dx0[i] = if free { 0.0 } else { x0[i] - self.data.x[(i, 0)] };
        }
        let report = if let Some(report) = advanced {
            let mut feasible = false;
            if report.step_taken {
                if let Some(t) = self.qp_solver.tangents() {
                    t.move_initial_state(self.dx0.as_slice(), &mut self.dx, &mut self.du);
                    // A state far enough from the prediction can overflow
                    // the step, or (first order on a linear model) leave the
                    // plan beyond a hard constraint.
                    feasible = self.dx.iter().chain(self.du.iter()).all(|v| v.is_finite())
                        && t.tangent_satisfies_hard_rows(&self.lin.qp, &self.dx, &self.du);
                }
            }
            if feasible {
                self.apply_step();
                report
            } else if report.step_taken {
                let mut r = self.solve_and_step();
                r.resolved_at_state = true;
                r
            } else {
                StepReport::not_taken(report.qp_status, report.qp_iterations)
            }
        } else if self.linearization_ok {
            self.solve_and_step()
        } else {
            self.timings.qp = Default::default();
            StepReport::not_taken(QpStatus::Failed, 0)
        };
        if report.step_taken {
            self.unusable_guesses = 0;
        } else if !self.linearization_ok && !free {
            // One failure may be the user's (a kink at the guess they set);
            // a second in a row is the guess's.
            self.unusable_guesses = self.unusable_guesses.saturating_add(1);
            if self.unusable_guesses >= 2 {
                self.reseed_guess(x0);
            }
        }
        // The guess changed (or must be re-linearized after a failure).
        self.prepared = false;
        self.timings.feedback = self.stopwatch.since(t0);
        self.last = Some(report);
        Ok(report)
    }

    /// Solves the prepared QP with the initial step `dx0` and takes its
    /// step, or reports why not.
    fn solve_and_step(&mut self) -> StepReport {
        let tq = self.stopwatch.now();
        let (mut status, mut iterations) = self.solve_qp();
        let kinks = self.curvature.held_kinks();
        if self.curvature.active::<M>() && (!status.is_usable() || kinks && self.step_bends_down()) {
            // Convex where the last active set holds, the QP may not be
            // where its own leaves it (it fails, or it opened the slack of
            // a soft row held at its kink along negative curvature):
            // convex on the dynamics alone, again.
            let shift = self.curvature.convexify(&mut self.lin.qp, None, self.settings.free_initial_state);
            if shift > 0.0 && self.qp_solver.prepare(&self.lin.qp) {
                let (retried, more) = self.solve_qp();
                (status, iterations) = (retried, iterations + more);
            }
        }
        self.timings.qp = self.stopwatch.since(tq);
        if status.is_usable() {
            self.take_step();
            let (kkt, max_slack) = self.kkt_and_slack();
            StepReport { qp_status: status, qp_iterations: iterations, step_taken: true, kkt, max_slack, resolved_at_state: false }
        } else {
            StepReport::not_taken(status, iterations)
        }
    }

    /// Whether the QP's step has negative curvature under the QP's Hessian,
    /// beyond rounding: it left the rows the convexity check held.
    fn step_bends_down(&mut self) -> bool {
        self.qp_solver.step_into(&self.lin.qp, self.dx0.as_slice(), &mut self.dx, &mut self.du);
        convexity::bends_down(&self.lin.qp, &self.dx, &self.du)
    }

    /// Solves the QP with the initial step `dx0`: status and iterations
    /// (a usable status has a finite solution).
    fn solve_qp(&mut self) -> (QpStatus, u32) {
        let status = self.qp_solver.solve(&self.lin.qp, self.dx0.as_slice());
        (status, self.qp_solver.iterations())
    }

    /// The QP's solution into `dx`, `du`, then the step.
    fn take_step(&mut self) {
        self.qp_solver.step_into(&self.lin.qp, self.dx0.as_slice(), &mut self.dx, &mut self.du);
        if self.tracks_multipliers() {
            let lambda = self.qp_solver.row_multipliers();
            self.multipliers.take(&self.lin.qp, &self.rows, (&self.dx, &self.du), lambda);
        }
        self.apply_step();
    }

    /// `x += dx`, `u += du`, the first state the measured one, and the
    /// controls clipped into their bounds: a QP meets a hard bound only to
    /// its tolerance (S2 case 2 of Chapter 6: 3.8e-9 beyond it after an
    /// active-set correction), a tangent step not at all.
    fn apply_step(&mut self) {
        self.data.x += &self.dx;
        self.data.u += &self.du;
        if !self.settings.free_initial_state {
            // The first state is the measured one, exactly.
            for i in 0..M::NX {
                self.data.x[(i, 0)] = self.data.x[(i, 0)] - self.dx[(i, 0)] + self.dx0[i];
            }
        }
        self.clip_controls();
    }

    /// For an estimator after a taken step: moves the solution, to first
    /// order, by the change of stage `stage`'s state gradient `dq` (a
    /// measurement that differs from the one the QP was solved with), on the
    /// QP's last factorization. False, changing nothing, when there is none
    /// (another back end, a failed step) or the move is not finite.
    pub(crate) fn apply_gradient_tangent(&mut self, stage: usize, dq: &[f64]) -> bool {
        let taken = self.last.is_some_and(|r| r.step_taken);
        let Some(t) = self.qp_solver.tangents().filter(|t| taken && t.gradient_ready()) else { return false };
        t.move_state_gradient(stage, dq, &mut self.dx, &mut self.du);
        if !self.dx.iter().chain(self.du.iter()).all(|v| v.is_finite()) {
            return false;
        }
        self.data.x += &self.dx;
        self.data.u += &self.du;
        self.clip_controls();
        self.prepared = false;
        true
    }

    /// Every control into its bounds: the tangent of a step does not see a
    /// bound inactive at the solution (Chapter 6 with estimates: a control
    /// 0.39 beyond its bound without this), and a QP's solution meets them
    /// only to its tolerance.
    fn clip_controls(&mut self) {
        for k in 0..self.n {
            for i in 0..M::NU {
                let v = &mut self.data.u[(i, k)];
                *v = v.max(self.data.u_lower[i]).min(self.data.u_upper[i]);
            }
        }
    }

    /// ACADO's KKT value `|g' z| + sum |lambda_i b_i|`, and the largest slack.
    fn kkt_and_slack(&self) -> (f64, f64) {
        self.qp_solver.kkt_and_slack(&self.lin.qp)
    }

    /// Shifts the trajectories by one stage: `x_k <- x_{k+1}`,
    /// `u_k <- u_{k+1}`, the last control repeated and the last state
    /// simulated from it.
    pub fn shift(&mut self) {
        let (nx, nu, n) = (M::NX, M::NU, self.n);
        let xs = self.data.x.as_mut_slice();
        xs.copy_within(nx.., 0);
        // With one stage there is nothing to move: the range is empty.
        self.data.u.as_mut_slice().copy_within(nu.., 0);
        let ok = M::dynamics(col(&self.data.x, n - 1), col(&self.data.u, n - 1), col(&self.data.p, n - 1), self.sim.as_mut_slice());
        if ok.is_ok() && self.sim.iter().all(|v| v.is_finite()) {
            col_mut(&mut self.data.x, n).copy_from_slice(self.sim.as_slice());
        }
        self.qp_solver.shift_warm_start();
        if self.tracks_multipliers() {
            self.multipliers.shift(&self.rows);
        }
        self.prepared = false;
    }

    /// Whether the steps update the multiplier estimates: in `solve`, and
    /// where a QP's Hessian reads them (the exact Hessian) or its
    /// convexity check does (a general cost's curvature). A Gauss-Newton
    /// loop of least squares alone skips them: nothing there reads them.
    fn tracks_multipliers(&self) -> bool {
        self.track_multipliers || self.curvature.active::<M>()
    }

    /// The cost at the last linearization point.
    pub fn cost(&self) -> f64 {
        self.lin.cost
    }

    /// The cost of the current trajectories (after a step: of the new
    /// solution). Allocation-free.
    pub fn objective(&mut self) -> Result<f64, SolverError> {
        Ok(self.lin.cost_at::<M>(&self.data.x, &self.data.u, &self.data)?)
    }

    /// The report of the last feedback.
    pub fn last_report(&self) -> Option<StepReport> {
        self.last
    }

    /// Timings of the last preparation and feedback.
    pub fn timings(&self) -> Timings {
        self.timings
    }

    /// The clock [`timings`](Self::timings) reads, or `None` to stop timing
    /// (the phases then report zero). Without the `std` feature there is
    /// none until one is set here.
    pub fn set_clock(&mut self, clock: Option<Clock>) {
        self.stopwatch.set(clock);
    }

    /// Number of QP variables and rows (for diagnostics).
    pub fn qp_size(&self) -> (usize, usize) {
        self.qp_solver.size()
    }
}
