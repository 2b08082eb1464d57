//! The real-time iteration (RTI) solver: multiple shooting, Gauss-Newton,
//! condensed or sparse QP, a preparation/feedback split, and no heap
//! allocation after [`RtiSolver::new`].

pub(crate) mod linearize;
mod row_rhs;

pub(crate) use linearize::{is_diagonal, Linearization};

use crate::error::{check_finite, check_len, SolverError};
use crate::linalg::{col, col_mut, copy_matrix};
use crate::model::OcpModel;
use crate::qp::matrix::MatrixSolver;
use crate::qp::riccati::RiccatiIpm;
use crate::qp::{OcpQpSolver, QpStatus, Rows};
use crate::settings::{QpSettings, SolverSettings};
use crate::timing::Timings;
use linearize::{ArrivalCost, Point};
use nalgebra::{DMatrix, DVector};
use row_rhs::{row_rhs_into, Around};
use std::marker::PhantomData;
use std::time::Instant;

/// What one feedback step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// The QP's outcome.
    pub qp_status: QpStatus,
    /// QP iterations.
    pub qp_iterations: u32,
    /// Whether the step was taken. When the QP failed it was not, and
    /// [`RtiSolver::control`] is the first control of the previous
    /// (shifted) solution: the fallback.
    pub step_taken: bool,
    /// The KKT value `|q' z| + sum |lambda_i b_i|` of the QP (ACADO's measure).
    pub kkt: f64,
    /// The largest slack of a soft constraint: positive when a constraint
    /// had to be softened.
    pub max_slack: f64,
}

impl StepReport {
    /// A step not taken: a usable status whose solution could not be used
    /// becomes `Failed`.
    fn not_taken(status: QpStatus, iterations: u32) -> Self {
        let qp_status = if status.is_usable() { QpStatus::Failed } else { status };
        StepReport { qp_status, qp_iterations: iterations, step_taken: false, kkt: f64::INFINITY, max_slack: 0.0 }
    }

    /// Whether a soft constraint is violated in the solution.
    pub fn softened(&self) -> bool {
        self.max_slack > 1e-6
    }
}

/// What [`RtiSolver::solve`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    /// Iterations run.
    pub iterations: usize,
    /// Whether the KKT tolerance was reached.
    pub converged: bool,
    /// The last step.
    pub last: StepReport,
}

/// An RTI Gauss-Newton solver for the model `M`.
///
/// The usual real-time loop, with preparation between samples:
///
/// ```ignore
/// solver.prepare()?;                    // before the new state is known
/// let report = solver.feedback(&x0)?;   // insert it, solve the QP
/// apply(solver.control());
/// solver.shift();
/// ```
///
/// With the Riccati back end the QP can move into the preparation, solved
/// at a predicted state, and the feedback becomes a first-order update (see
/// [`RtiSolver::prepare_advanced`]):
///
/// ```ignore
/// solver.prepare_advanced(&x0_predicted)?; // the QP, before the state is known
/// let report = solver.feedback(&x0)?;      // a tangent step: microseconds
/// ```
pub struct RtiSolver<M: OcpModel> {
    n: usize,
    settings: SolverSettings,
    x: DMatrix<f64>,
    u: DMatrix<f64>,
    p: DMatrix<f64>,
    yref: DMatrix<f64>,
    yref_n: DVector<f64>,
    w: Vec<DMatrix<f64>>,
    w_n: DMatrix<f64>,
    /// Whether each weight is diagonal, kept by the setters: the
    /// linearization takes a cheaper path for those.
    w_diagonal: Vec<bool>,
    w_n_diagonal: bool,
    x_lower: DVector<f64>,
    x_upper: DVector<f64>,
    u_lower: DVector<f64>,
    u_upper: DVector<f64>,
    lin: Linearization,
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
    last: Option<StepReport>,
    timings: Timings,
    sim: DVector<f64>,
    arrival_x: DVector<f64>,
    arrival_w: DMatrix<f64>,
    x_old: DMatrix<f64>,
    u_old: DMatrix<f64>,
    _model: PhantomData<M>,
}

/// Checks `v` (length `len`, finite) for stage `stage` of at most `max`,
/// then writes it into column `stage` of `target`.
fn write_stage(
    target: &mut DMatrix<f64>,
    what: &'static str,
    stage: usize,
    max: usize,
    horizon: usize,
    len: usize,
    v: &[f64],
) -> Result<(), SolverError> {
    if stage > max {
        return Err(SolverError::StageOutOfRange { stage, horizon });
    }
    check_len(what, len, v)?;
    check_finite(what, stage, v)?;
    col_mut(target, stage).copy_from_slice(v);
    Ok(())
}

/// The arrival cost of a free initial state, or none.
fn arrival<'a>(free: bool, x_hat: &'a DVector<f64>, weight: &'a DMatrix<f64>) -> Option<ArrivalCost<'a>> {
    free.then_some(ArrivalCost { x_hat, weight })
}

impl<M: OcpModel> RtiSolver<M> {
    /// Creates the solver: every buffer, the QP's pattern and the QP back
    /// end. The guess starts at zero, references at zero, weights at identity.
    pub fn new(settings: SolverSettings) -> Result<Self, SolverError> {
        settings.validate()?;
        let n = settings.horizon.unwrap_or(M::HORIZON);
        let (nx, nu, np, ny, nyn) = (M::NX, M::NU, M::NP, M::NY, M::NYN);
        let rows = Rows::new::<M>(n, settings.free_initial_state);
        let qp_solver: Box<dyn OcpQpSolver> = match &settings.qp {
            QpSettings::Riccati(r) => {
                Box::new(RiccatiIpm::<M>::new(n, &rows, rows.nonzeros::<M>(), *r, settings.free_initial_state))
            }
            QpSettings::Clarabel(c) => Box::new(
                MatrixSolver::clarabel((nx, nu, M::NG, M::NGN), n, rows.clone(), c).map_err(|_| SolverError::QpSetup)?,
            ),
        };
        Ok(RtiSolver {
            n,
            settings,
            x: DMatrix::zeros(nx, n + 1),
            u: DMatrix::zeros(nu, n),
            p: DMatrix::zeros(np, n + 1),
            yref: DMatrix::zeros(ny, n),
            yref_n: DVector::zeros(nyn),
            w: (0..n).map(|_| DMatrix::identity(ny, ny)).collect(),
            w_n: DMatrix::identity(nyn, nyn),
            w_diagonal: vec![true; n],
            w_n_diagonal: true,
            x_lower: DVector::from_column_slice(M::STATE_LOWER),
            x_upper: DVector::from_column_slice(M::STATE_UPPER),
            u_lower: DVector::from_column_slice(M::CONTROL_LOWER),
            u_upper: DVector::from_column_slice(M::CONTROL_UPPER),
            lin: Linearization::new::<M>(n, &rows),
            rows,
            qp_solver,
            dx0: DVector::zeros(nx),
            dx: DMatrix::zeros(nx, n + 1),
            du: DMatrix::zeros(nu, n),
            prepared: false,
            advanced: None,
            linearization_ok: false,
            last: None,
            timings: Timings::default(),
            sim: DVector::zeros(nx),
            arrival_x: DVector::zeros(nx),
            arrival_w: DMatrix::zeros(nx, nx),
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

    fn check_stage(&self, stage: usize, max: usize) -> Result<(), SolverError> {
        if stage > max {
            Err(SolverError::StageOutOfRange { stage, horizon: self.n })
        } else {
            Ok(())
        }
    }

    /// Sets the reference `yref_k` of the stage residual (`k < N`).
    pub fn set_reference(&mut self, stage: usize, yref: &[f64]) -> Result<(), SolverError> {
        write_stage(&mut self.yref, "reference", stage, self.n.saturating_sub(1), self.n, M::NY, yref)?;
        self.prepared = false;
        Ok(())
    }

    /// Sets the reference of the terminal residual.
    pub fn set_terminal_reference(&mut self, yref: &[f64]) -> Result<(), SolverError> {
        check_len("terminal reference", M::NYN, yref)?;
        check_finite("terminal reference", self.n, yref)?;
        self.yref_n.copy_from_slice(yref);
        self.prepared = false;
        Ok(())
    }

    fn check_weight(stage: usize, dim: usize, w: &[f64]) -> Result<(), SolverError> {
        check_len("weight", dim * dim, w)?;
        check_finite("weight", stage, w)?;
        for i in 0..dim {
            for j in 0..i {
                let (a, b) = (w[i + j * dim], w[j + i * dim]);
                if (a - b).abs() > 1e-12 * (1.0 + a.abs().max(b.abs())) {
                    return Err(SolverError::NotSymmetric { stage });
                }
            }
        }
        Ok(())
    }

    /// Sets the weight `W_k` (`NY x NY`, column-major, symmetric) of one stage.
    pub fn set_weight(&mut self, stage: usize, w: &[f64]) -> Result<(), SolverError> {
        self.check_stage(stage, self.n.saturating_sub(1))?;
        Self::check_weight(stage, M::NY, w)?;
        self.w[stage].copy_from_slice(w);
        self.w_diagonal[stage] = is_diagonal(&self.w[stage]);
        self.prepared = false;
        Ok(())
    }

    /// Sets a diagonal weight `W_k` of one stage (`k < N`).
    pub fn set_weight_diagonal(&mut self, stage: usize, diag: &[f64]) -> Result<(), SolverError> {
        self.check_stage(stage, self.n.saturating_sub(1))?;
        check_len("weight diagonal", M::NY, diag)?;
        check_finite("weight diagonal", stage, diag)?;
        // On the slice: nalgebra's `fill` goes entry by entry (the MHE sets
        // every stage's weights on every update).
        let wk = self.w[stage].as_mut_slice();
        wk.fill(0.0);
        for (i, &d) in diag.iter().enumerate() {
            wk[i * (M::NY + 1)] = d;
        }
        self.w_diagonal[stage] = true;
        self.prepared = false;
        Ok(())
    }

    /// Sets the same stage weight for every stage.
    pub fn set_weights(&mut self, w: &[f64]) -> Result<(), SolverError> {
        Self::check_weight(0, M::NY, w)?;
        for wk in &mut self.w {
            wk.copy_from_slice(w);
        }
        let diagonal = is_diagonal(&self.w[0]);
        self.w_diagonal.fill(diagonal);
        self.prepared = false;
        Ok(())
    }

    /// Sets a diagonal weight for every stage.
    pub fn set_weights_diagonal(&mut self, diag: &[f64]) -> Result<(), SolverError> {
        check_len("weight diagonal", M::NY, diag)?;
        check_finite("weight diagonal", 0, diag)?;
        for wk in &mut self.w {
            wk.fill(0.0);
            for (i, &d) in diag.iter().enumerate() {
                wk[(i, i)] = d;
            }
        }
        self.w_diagonal.fill(true);
        self.prepared = false;
        Ok(())
    }

    /// Sets the terminal weight `W_N` (`NYN x NYN`, column-major, symmetric).
    pub fn set_terminal_weight(&mut self, w: &[f64]) -> Result<(), SolverError> {
        Self::check_weight(self.n, M::NYN, w)?;
        self.w_n.copy_from_slice(w);
        self.w_n_diagonal = is_diagonal(&self.w_n);
        self.prepared = false;
        Ok(())
    }

    /// Sets a diagonal terminal weight.
    pub fn set_terminal_weight_diagonal(&mut self, diag: &[f64]) -> Result<(), SolverError> {
        check_len("terminal weight diagonal", M::NYN, diag)?;
        check_finite("terminal weight diagonal", self.n, diag)?;
        self.w_n.fill(0.0);
        for (i, &d) in diag.iter().enumerate() {
            self.w_n[(i, i)] = d;
        }
        self.w_n_diagonal = true;
        self.prepared = false;
        Ok(())
    }

    /// Sets the online parameters of stage `k` (`0..=N`).
    pub fn set_parameters(&mut self, stage: usize, p: &[f64]) -> Result<(), SolverError> {
        write_stage(&mut self.p, "parameters", stage, self.n, self.n, M::NP, p)?;
        self.prepared = false;
        Ok(())
    }

    /// Sets the same parameters for every stage.
    pub fn set_parameters_all(&mut self, p: &[f64]) -> Result<(), SolverError> {
        check_len("parameters", M::NP, p)?;
        check_finite("parameters", 0, p)?;
        for k in 0..=self.n {
            col_mut(&mut self.p, k).copy_from_slice(p);
        }
        self.prepared = false;
        Ok(())
    }

    /// Checks new bounds against the declaration: finite exactly where it
    /// is finite (the QP's rows are fixed at creation), and not crossing.
    fn check_bounds(
        what: &'static str,
        declared_lower: &[f64],
        declared_upper: &[f64],
        lower: &[f64],
        upper: &[f64],
    ) -> Result<(), SolverError> {
        check_len(what, declared_lower.len(), lower)?;
        check_len(what, declared_upper.len(), upper)?;
        for i in 0..lower.len() {
            let (lo, hi) = (lower[i], upper[i]);
            if lo.is_nan() || hi.is_nan() || lo.is_finite() != declared_lower[i].is_finite() || hi.is_finite() != declared_upper[i].is_finite() {
                return Err(SolverError::Bound {
                    what,
                    index: i,
                    reason: "a bound is finite exactly where the declaration makes it finite",
                });
            }
            if lo > hi {
                return Err(SolverError::Bound { what, index: i, reason: "the lower bound exceeds the upper" });
            }
        }
        Ok(())
    }

    /// Changes the state bounds (stages `1..=N`). Components the declaration
    /// leaves unbounded stay unbounded (`inf` there).
    pub fn set_state_bounds(&mut self, lower: &[f64], upper: &[f64]) -> Result<(), SolverError> {
        Self::check_bounds("state bounds", M::STATE_LOWER, M::STATE_UPPER, lower, upper)?;
        self.x_lower.copy_from_slice(lower);
        self.x_upper.copy_from_slice(upper);
        self.prepared = false;
        Ok(())
    }

    /// Changes the control bounds.
    pub fn set_control_bounds(&mut self, lower: &[f64], upper: &[f64]) -> Result<(), SolverError> {
        Self::check_bounds("control bounds", M::CONTROL_LOWER, M::CONTROL_UPPER, lower, upper)?;
        self.u_lower.copy_from_slice(lower);
        self.u_upper.copy_from_slice(upper);
        self.prepared = false;
        Ok(())
    }

    /// Sets the guess of the state at stage `k` (`0..=N`).
    pub fn set_state_guess(&mut self, stage: usize, x: &[f64]) -> Result<(), SolverError> {
        write_stage(&mut self.x, "state guess", stage, self.n, self.n, M::NX, x)?;
        self.prepared = false;
        Ok(())
    }

    /// Sets the guess of the control at stage `k` (`0..N`).
    pub fn set_control_guess(&mut self, stage: usize, u: &[f64]) -> Result<(), SolverError> {
        write_stage(&mut self.u, "control guess", stage, self.n.saturating_sub(1), self.n, M::NU, u)?;
        self.prepared = false;
        Ok(())
    }

    /// Initializes the guess by simulating the model from `x0` under a
    /// constant control `u`.
    pub fn initialize_by_simulation(&mut self, x0: &[f64], u: &[f64]) -> Result<(), SolverError> {
        check_len("initial state", M::NX, x0)?;
        check_finite("initial state", 0, x0)?;
        check_len("control guess", M::NU, u)?;
        check_finite("control guess", 0, u)?;
        col_mut(&mut self.x, 0).copy_from_slice(x0);
        for k in 0..self.n {
            col_mut(&mut self.u, k).copy_from_slice(u);
            M::dynamics(col(&self.x, k), u, col(&self.p, k), self.sim.as_mut_slice())?;
            col_mut(&mut self.x, k + 1).copy_from_slice(self.sim.as_slice());
        }
        self.qp_solver.forget_warm_start();
        self.prepared = false;
        Ok(())
    }

    /// Sets the arrival cost `||x_0 - x_hat||^2_A` of a free initial state
    /// (`A` column-major `NX x NX`, symmetric).
    pub fn set_arrival_cost(&mut self, x_hat: &[f64], weight: &[f64]) -> Result<(), SolverError> {
        if !self.settings.free_initial_state {
            return Err(SolverError::Settings("the arrival cost needs SolverSettings::free_initial_state"));
        }
        check_len("arrival state", M::NX, x_hat)?;
        check_finite("arrival state", 0, x_hat)?;
        Self::check_weight(0, M::NX, weight)?;
        self.arrival_x.copy_from_slice(x_hat);
        self.arrival_w.copy_from_slice(weight);
        self.prepared = false;
        Ok(())
    }

    /// The arrival cost's `(x_hat, A)`.
    pub fn arrival_cost(&self) -> (&DVector<f64>, &DMatrix<f64>) {
        (&self.arrival_x, &self.arrival_w)
    }

    /// The linearization of the last preparation (for estimators built on
    /// the solver: covariances, arrival-cost updates).
    pub(crate) fn linearization(&self) -> &Linearization {
        &self.lin
    }

    /// The parameters of stage `k`.
    pub fn parameters(&self, stage: usize) -> &[f64] {
        col(&self.p, stage.min(self.n))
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
    pub fn prepare(&mut self) -> Result<(), SolverError> {
        self.advanced = None;
        let t0 = Instant::now();
        let pt = Point {
            x: &self.x,
            u: &self.u,
            p: &self.p,
            yref: &self.yref,
            yref_n: &self.yref_n,
            w: &self.w,
            w_n: &self.w_n,
            w_diagonal: &self.w_diagonal,
            w_n_diagonal: self.w_n_diagonal,
            arrival: arrival(self.settings.free_initial_state, &self.arrival_x, &self.arrival_w),
        };
        self.lin.compute::<M>(&pt, self.settings.levenberg_marquardt)?;
        let t1 = Instant::now();
        self.linearization_ok = self.lin.vectors_are_finite();
        if self.linearization_ok {
            let at = Around {
                x: &self.x,
                u: &self.u,
                x_lower: &self.x_lower,
                x_upper: &self.x_upper,
                u_lower: &self.u_lower,
                u_upper: &self.u_upper,
                path_lower: M::PATH_LOWER,
                path_upper: M::PATH_UPPER,
                terminal_lower: M::TERMINAL_LOWER,
                terminal_upper: M::TERMINAL_UPPER,
            };
            row_rhs_into(&self.rows, &at, &mut self.lin.qp);
            // The back end checks the matrices it reads.
            self.linearization_ok = self.qp_solver.prepare(&self.lin.qp);
        }
        let t2 = Instant::now();
        self.timings.linearize = t1 - t0;
        self.timings.condense = t2 - t1;
        self.timings.preparation = t2 - t0;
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
    pub fn prepare_advanced(&mut self, x0_predicted: &[f64]) -> Result<(), SolverError> {
        if self.settings.free_initial_state {
            return Err(SolverError::Settings("an estimator's initial state is free: there is no state to predict"));
        }
        if self.qp_solver.tangents().is_none() {
            return Err(SolverError::Settings("prepare_advanced needs the Riccati back end (QpSettings::Riccati)"));
        }
        check_len("predicted initial state", M::NX, x0_predicted)?;
        check_finite("predicted initial state", 0, x0_predicted)?;
        col_mut(&mut self.x, 0).copy_from_slice(x0_predicted);
        self.prepare()?;
        let t0 = Instant::now();
        self.dx0.fill(0.0);
        let report = if self.linearization_ok {
            let (status, iterations) = self.solve_qp();
            let tangent_ok = status.is_usable() && self.qp_solver.tangents().is_some_and(|t| t.initial_state_ready());
            if tangent_ok {
                let (kkt, max_slack) = self.kkt_and_slack();
                StepReport { qp_status: status, qp_iterations: iterations, step_taken: true, kkt, max_slack }
            } else {
                StepReport::not_taken(status, iterations)
            }
        } else {
            StepReport::not_taken(QpStatus::Failed, 0)
        };
        self.timings.qp = t0.elapsed();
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
    /// [`RtiSolver::control`] returns the fallback.
    pub fn feedback(&mut self, x0: &[f64]) -> Result<StepReport, SolverError> {
        if self.settings.free_initial_state {
            return Err(SolverError::Settings("an estimator's initial state is free: use feedback_estimation"));
        }
        check_len("initial state", M::NX, x0)?;
        check_finite("initial state", 0, x0)?;
        self.feedback_inner(x0, false)
    }

    fn feedback_inner(&mut self, x0: &[f64], free: bool) -> Result<StepReport, SolverError> {
        let advanced = self.advanced.take().filter(|_| self.prepared);
        if !self.prepared {
            self.prepare()?;
        }
        let t0 = Instant::now();
        for i in 0..M::NX {
            self.dx0[i] = if free { 0.0 } else { x0[i] - self.x[(i, 0)] };
        }
        let report = if let Some(report) = advanced {
            if report.step_taken {
                if let Some(t) = self.qp_solver.tangents() {
                    t.move_initial_state(self.dx0.as_slice(), &mut self.dx, &mut self.du);
                }
            }
            // A state far enough from the prediction can overflow the step.
            if report.step_taken && self.dx.iter().chain(self.du.iter()).all(|v| v.is_finite()) {
                self.apply_step();
                report
            } else {
                StepReport::not_taken(report.qp_status, report.qp_iterations)
            }
        } else if self.linearization_ok {
            let tq = Instant::now();
            let (status, iterations) = self.solve_qp();
            self.timings.qp = tq.elapsed();
            if status.is_usable() {
                self.take_step();
                let (kkt, max_slack) = self.kkt_and_slack();
                StepReport { qp_status: status, qp_iterations: iterations, step_taken: true, kkt, max_slack }
            } else {
                StepReport::not_taken(status, iterations)
            }
        } else {
            self.timings.qp = Default::default();
            StepReport::not_taken(QpStatus::Failed, 0)
        };
        // The guess changed (or must be re-linearized after a failure).
        self.prepared = false;
        self.timings.feedback = t0.elapsed();
        self.last = Some(report);
        Ok(report)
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
        self.apply_step();
    }

    /// `x += dx`, `u += du`, the first state the measured one, and the
    /// controls clipped into their bounds: a QP meets a hard bound only to
    /// its tolerance (S2 case 2 of Chapter 6: 3.8e-9 beyond it after an
    /// active-set correction), a tangent step not at all.
    fn apply_step(&mut self) {
        self.x += &self.dx;
        self.u += &self.du;
        if !self.settings.free_initial_state {
            // The first state is the measured one, exactly.
            for i in 0..M::NX {
                self.x[(i, 0)] = self.x[(i, 0)] - self.dx[(i, 0)] + self.dx0[i];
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
        self.x += &self.dx;
        self.u += &self.du;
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
                let v = &mut self.u[(i, k)];
                *v = v.max(self.u_lower[i]).min(self.u_upper[i]);
            }
        }
    }

    /// ACADO's KKT value `|g' z| + sum |lambda_i b_i|`, and the largest slack.
    fn kkt_and_slack(&self) -> (f64, f64) {
        self.qp_solver.kkt_and_slack(&self.lin.qp)
    }

    /// Iterates preparation and feedback from `x0` until the KKT value is
    /// below the tolerance or the iteration bound is reached (with the line
    /// search of [`SolverSettings::line_search`] when it is on).
    pub fn solve(&mut self, x0: &[f64]) -> Result<SolveReport, SolverError> {
        check_len("initial state", M::NX, x0)?;
        check_finite("initial state", 0, x0)?;
        let mut last = None;
        for it in 1..=self.settings.max_iterations {
            self.prepare()?;
            if self.settings.line_search {
                copy_matrix(&mut self.x_old, &self.x);
                copy_matrix(&mut self.u_old, &self.u);
                col_mut(&mut self.x_old, 0).copy_from_slice(x0);
            }
            let r = self.feedback(x0)?;
            last = Some(r);
            if !r.step_taken {
                return Ok(SolveReport { iterations: it, converged: false, last: r });
            }
            if self.settings.line_search {
                self.backtrack()?;
            }
            if r.kkt < self.settings.kkt_tolerance {
                return Ok(SolveReport { iterations: it, converged: true, last: r });
            }
        }
        Ok(SolveReport { iterations: self.settings.max_iterations, converged: false, last: last.expect("at least one iteration") })
    }

    /// The cost of the trajectory simulated from `x_old`'s first state under
    /// the controls `u`, written into `x`, plus a penalty on state-bound
    /// violations.
    fn simulated_merit(&mut self, use_new: bool) -> Result<f64, SolverError> {
        let (x, u) = if use_new { (&mut self.x, &self.u) } else { (&mut self.dx, &self.u_old) };
        x.column_mut(0).copy_from(&self.x_old.column(0));
        let mut violation = 0.0;
        for k in 0..self.n {
            M::dynamics(col(x, k), col(u, k), col(&self.p, k), self.sim.as_mut_slice())?;
            col_mut(x, k + 1).copy_from_slice(self.sim.as_slice());
            for i in 0..M::NX {
                let v = self.sim[i];
                violation += (self.x_lower[i] - v).max(0.0) + (v - self.x_upper[i]).max(0.0);
            }
        }
        let arrival = arrival(self.settings.free_initial_state, &self.arrival_x, &self.arrival_w);
        let pt = Point { x, u, p: &self.p, yref: &self.yref, yref_n: &self.yref_n, w: &self.w, w_n: &self.w_n, w_diagonal: &self.w_diagonal, w_n_diagonal: self.w_n_diagonal, arrival };
        let cost = self.lin.cost_at::<M>(&pt)?;
        Ok(cost + 1e3 * violation)
    }

    /// Backtracking on the simulated cost after a full step from
    /// `(x_old, u_old)` to `(x, u)`; leaves the accepted, simulated
    /// trajectory in `x`, `u`.
    fn backtrack(&mut self) -> Result<(), SolverError> {
        // `dx` serves as scratch for the old trajectory's simulation.
        let before = self.simulated_merit(false)?;
        copy_matrix(&mut self.du, &self.u);
        self.du -= &self.u_old;
        let mut alpha = 1.0;
        loop {
            let merit = self.simulated_merit(true)?;
            if merit.is_finite() && (merit <= before || alpha < 1.0 / 64.0) {
                break;
            }
            alpha *= 0.5;
            for ((u, &old), &d) in self.u.iter_mut().zip(self.u_old.iter()).zip(self.du.iter()) {
                *u = old + alpha * d;
            }
        }
        self.prepared = false;
        Ok(())
    }

    /// Shifts the trajectories by one stage: `x_k <- x_{k+1}`,
    /// `u_k <- u_{k+1}`, the last control repeated and the last state
    /// simulated from it.
    pub fn shift(&mut self) {
        let (nx, nu, n) = (M::NX, M::NU, self.n);
        let xs = self.x.as_mut_slice();
        xs.copy_within(nx.., 0);
        if n > 1 {
            let us = self.u.as_mut_slice();
            us.copy_within(nu.., 0);
        }
        let ok = M::dynamics(col(&self.x, n - 1), col(&self.u, n - 1), col(&self.p, n - 1), self.sim.as_mut_slice());
        if ok.is_ok() && self.sim.iter().all(|v| v.is_finite()) {
            col_mut(&mut self.x, n).copy_from_slice(self.sim.as_slice());
        }
        self.qp_solver.shift_warm_start();
        self.prepared = false;
    }

    /// The first control of the current solution (after a failed step: of
    /// the previous, shifted solution).
    pub fn control(&self) -> &[f64] {
        col(&self.u, 0)
    }

    /// The predicted state at stage `k` (`0..=N`).
    pub fn state(&self, stage: usize) -> &[f64] {
        col(&self.x, stage.min(self.n))
    }

    /// The control at stage `k` (`0..N`).
    pub fn control_at(&self, stage: usize) -> &[f64] {
        col(&self.u, stage.min(self.n - 1))
    }

    /// All predicted states, `NX x (N + 1)`, one column per stage.
    pub fn states(&self) -> &DMatrix<f64> {
        &self.x
    }

    /// All controls, `NU x N`.
    pub fn controls(&self) -> &DMatrix<f64> {
        &self.u
    }

    /// The cost at the last linearization point.
    pub fn cost(&self) -> f64 {
        self.lin.cost
    }

    /// The cost of the current trajectories (after a step: of the new
    /// solution). Allocation-free.
    pub fn objective(&mut self) -> Result<f64, SolverError> {
        let pt = Point {
            x: &self.x,
            u: &self.u,
            p: &self.p,
            yref: &self.yref,
            yref_n: &self.yref_n,
            w: &self.w,
            w_n: &self.w_n,
            w_diagonal: &self.w_diagonal,
            w_n_diagonal: self.w_n_diagonal,
            arrival: arrival(self.settings.free_initial_state, &self.arrival_x, &self.arrival_w),
        };
        Ok(self.lin.cost_at::<M>(&pt)?)
    }

    /// The report of the last feedback.
    pub fn last_report(&self) -> Option<StepReport> {
        self.last
    }

    /// Timings of the last preparation and feedback.
    pub fn timings(&self) -> Timings {
        self.timings
    }

    /// Number of QP variables and rows (for diagnostics).
    pub fn qp_size(&self) -> (usize, usize) {
        self.qp_solver.size()
    }
}
