//! Moving horizon estimation on a model declared with `mhe!`: the RTI
//! machinery with a free initial state, an arrival cost updated after every
//! step, and the estimate's covariance.
//!
//! The window has `N_E` intervals and `N_E + 1` measurement stages; stage `j`
//! holds measurement `y_j`, interval `j` the input reading `u_j` (odometry
//! over that interval). Each [`Mhe::update`] appends the newest measurement
//! (at stage `N_E`) and the input reading of the interval that just ended.
//!
//! Start-up, while fewer than `N_E + 1` measurements exist: the window is
//! *padded at the front*. Padded intervals are stationary (their inputs are
//! held at zero by a heavy weight, and the models of Chapter 6 stand still
//! under zero inputs) and padded measurements have zero weight, so the
//! arrival cost on `x_0` is a prior on the state at the first measurement.
//! The arrival cost is updated only once the window is full.
//!
//! A lost measurement (`None`) is a sample with zero weight. A lost input
//! reading holds the previous reading at a quarter of the weight: with zero
//! weight the input would be free within its bounds, and the orientation
//! drifts (measured in the fault table of the Chapter 6 loop). A NaN or infinite reading is refused with
//! [`SolverError::NonFinite`] and changes nothing.

use crate::error::{check_input, check_len, check_nonnegative, check_symmetric, SolverError};
use crate::linalg::{copy_matrix, gemm_sized, householder_qr_in_place, spd_inverse_in_place, spd_inverse_sized};
#[allow(unused_imports, reason = "the float methods of `libm`, used only without std")]
use crate::math::Float as _;
use crate::model::wrap_angle;
use crate::model::OcpModel;
use crate::rti::{RtiSolver, StepReport};
use crate::settings::{RiccatiSettings, SolverSettings};
use alloc::vec::Vec;
use nalgebra::{DMatrix, DVector};

/// Weight that holds padded inputs at zero during start-up.
const PADDING_WEIGHT: f64 = 1e6;

/// Share of the input weight kept by a held reading (a lost packet).
const HELD_WEIGHT: f64 = 0.25;

/// Settings of an estimator.
#[derive(Clone, Debug)]
pub struct MheSettings {
    /// Gauss-Newton iterations per update at most (1: real-time iteration).
    pub iterations: usize,
    /// An update stops iterating once a step's KKT value (ACADO's measure,
    /// [`StepReport::kkt`]) is below this; 0 runs every iteration.
    pub kkt_tolerance: f64,
    /// Levenberg-Marquardt term of the Gauss-Newton Hessian.
    pub levenberg_marquardt: f64,
    /// The Riccati QP solver's settings (its tolerance, warm start, tuning).
    pub qp: RiccatiSettings,
}

impl Default for MheSettings {
    fn default() -> Self {
        MheSettings { iterations: 1, kkt_tolerance: 0.0, levenberg_marquardt: 1e-8, qp: RiccatiSettings::default() }
    }
}

/// What one update did.
#[derive(Clone, Copy, Debug)]
pub struct MheReport {
    /// The last RTI step.
    pub step: StepReport,
    /// Measurements in the window (at most `N_E + 1`).
    pub samples: usize,
    /// [`Mhe::finish_update`] took its measurement by the tangent step.
    /// False for [`Mhe::update`], for a lost measurement, and where no
    /// tangent step was possible (the first half's step not taken, the
    /// measurement not predicted, its cost or the step not finite): the
    /// window was then solved again with the measurement, at a whole
    /// update's cost.
    pub tangent_step: bool,
}

/// A moving horizon estimator for the `mhe!` model `M`.
///
/// One [`Mhe::update`] per sample; or the same split in two for the
/// shortest time from measurement to estimate: [`Mhe::prepare_update`] with
/// the input reading solves the window with the measurement the model
/// predicts, and [`Mhe::finish_update`] moves that solution along its
/// tangent to the measurement that arrives.
pub struct Mhe<M: OcpModel> {
    solver: RtiSolver<M>,
    /// A split update waiting for its measurement: what its first half
    /// reported.
    pending: Option<MheReport>,
    /// Its predicted measurement.
    y_predicted: DVector<f64>,
    settings: MheSettings,
    n: usize,
    /// Measurements and input readings of the window, and whether each is valid.
    y: DMatrix<f64>,
    y_ok: Vec<bool>,
    u: DMatrix<f64>,
    u_ok: Vec<bool>,
    /// Intervals whose reading was lost and holds the previous one.
    u_held: Vec<bool>,
    samples: usize,
    meas_weight: DVector<f64>,
    input_weight: DVector<f64>,
    /// Huber threshold of each measurement row (infinite: least squares).
    huber: DVector<f64>,
    /// The Huber weight factor `min(1, k / |r|)` of each measurement in the
    /// window, from the latest iterate (1 for least-squares rows).
    huber_scale: DMatrix<f64>,
    /// The arrival cost (x_hat, A).
    x_hat: DVector<f64>,
    a: DMatrix<f64>,
    covariance: DMatrix<f64>,
    // Scratch.
    /// A control guess (sized by the model: no fixed-size arrays).
    u_guess: DVector<f64>,
    yref: DVector<f64>,
    wdiag: DVector<f64>,
    wn: DMatrix<f64>,
    r: DVector<f64>,
    jx: DMatrix<f64>,
    ju: DMatrix<f64>,
    f: DVector<f64>,
    fx: DMatrix<f64>,
    fu: DMatrix<f64>,
    qr: DMatrix<f64>,
    qr_rhs: DVector<f64>,
    g: DMatrix<f64>,
    lt: DMatrix<f64>,
    lt_rhs: DVector<f64>,
    p: DMatrix<f64>,
    p2: DMatrix<f64>,
    work_u: DMatrix<f64>,
    chol_a: DMatrix<f64>,
    rinv: DMatrix<f64>,
    tmp_xu: DMatrix<f64>,
    tmp_xx: DMatrix<f64>,
}

impl<M: OcpModel> Mhe<M> {
    /// An estimator with the declared window; measurement and input weights
    /// (diagonals) as given.
    pub fn new(settings: MheSettings, meas_weight: &[f64], input_weight: &[f64]) -> Result<Self, SolverError> {
        let (nx, nu, nm) = (M::NX, M::NU, M::NMEAS);
        if nm == 0 {
            return Err(SolverError::Settings("Mhe needs a model declared with mhe! (it has no measurement rows)"));
        }
        if settings.iterations == 0 {
            return Err(SolverError::Settings("MheSettings::iterations must be at least 1"));
        }
        if !(settings.kkt_tolerance >= 0.0 && settings.kkt_tolerance.is_finite()) {
            return Err(SolverError::Settings("MheSettings::kkt_tolerance must be finite and not negative"));
        }
        check_input("measurement weights", nm, meas_weight)?;
        check_input("input weights", nu, input_weight)?;
        check_nonnegative("measurement weights", 0, meas_weight)?;
        check_nonnegative("input weights", 0, input_weight)?;
        let s = SolverSettings::default().qp(settings.qp).free_initial_state(true).levenberg_marquardt(settings.levenberg_marquardt);
        let solver = RtiSolver::<M>::new(s)?;
        let n = solver.horizon();
        let ny = M::NY;
        let m_qr = nx + nm + nu;
        Ok(Mhe {
            solver,
            pending: None,
            y_predicted: DVector::zeros(nm),
            settings,
            n,
            y: DMatrix::zeros(nm, n + 1),
            y_ok: vec![false; n + 1],
            u: DMatrix::zeros(nu, n),
            u_ok: vec![false; n],
            u_held: vec![false; n],
            samples: 0,
            meas_weight: DVector::from_column_slice(meas_weight),
            input_weight: DVector::from_column_slice(input_weight),
            huber: DVector::from_fn(nm, |i, _| M::MEASUREMENT_HUBER.get(i).copied().unwrap_or(f64::INFINITY)),
            huber_scale: DMatrix::from_element(nm, n + 1, 1.0),
            x_hat: DVector::zeros(nx),
            a: DMatrix::identity(nx, nx),
            covariance: DMatrix::identity(nx, nx),
            u_guess: DVector::zeros(nu),
            yref: DVector::zeros(ny),
            wdiag: DVector::zeros(ny),
            wn: DMatrix::zeros(nm, nm),
            r: DVector::zeros(ny),
            jx: DMatrix::zeros(ny, nx),
            ju: DMatrix::zeros(ny, nu),
            f: DVector::zeros(nx),
            fx: DMatrix::zeros(nx, nx),
            fu: DMatrix::zeros(nx, nu),
            qr: DMatrix::zeros(m_qr, nx + nu),
            qr_rhs: DVector::zeros(m_qr),
            g: DMatrix::zeros(nx, nx + nu),
            lt: DMatrix::zeros(nx + nu, nx),
            lt_rhs: DVector::zeros(nx + nu),
            p: DMatrix::zeros(nx, nx),
            p2: DMatrix::zeros(nx, nx),
            work_u: DMatrix::zeros(nu, nu),
            chol_a: DMatrix::zeros(nx, nx),
            rinv: DMatrix::zeros(nu, nu),
            tmp_xu: DMatrix::zeros(nx, nu),
            tmp_xx: DMatrix::zeros(nx, nx),
        })
    }

    /// The window `N_E`.
    pub fn window(&self) -> usize {
        self.n
    }

    /// Overrides the Huber thresholds declared with `huber(k)`, one per
    /// measurement row in the row's units; `f64::INFINITY` makes a row plain
    /// least squares. Takes effect at the next update.
    #[allow(clippy::neg_cmp_op_on_partial_ord, reason = "`!(v > 0.0)` also refuses NaN")]
    pub fn set_huber_thresholds(&mut self, k: &[f64]) -> Result<(), SolverError> {
        check_len("Huber thresholds", M::NMEAS, k)?;
        if k.iter().any(|&v| !(v > 0.0)) {
            return Err(SolverError::Settings("a Huber threshold must be positive (or infinite)"));
        }
        self.huber.copy_from_slice(k);
        Ok(())
    }

    /// The Huber thresholds in use.
    pub fn huber_thresholds(&self) -> &[f64] {
        self.huber.as_slice()
    }

    /// Measurements in the window that the Huber penalty currently treats
    /// as outliers (residual beyond its threshold).
    pub fn downweighted_measurements(&self) -> usize {
        self.huber_scale.iter().filter(|&&s| s < 1.0).count()
    }

    /// Sets the online parameters of every stage.
    pub fn set_parameters(&mut self, p: &[f64]) -> Result<(), SolverError> {
        // Checked before the pending split update is dropped: a refused
        // call changes nothing.
        check_input("parameters", M::NP, p)?;
        self.drop_pending();
        self.solver.set_parameters_all(p)
    }

    /// Changes the state bounds of the window (as
    /// [`RtiSolver::set_state_bounds`]: finite exactly where the declaration
    /// bounds a state). A refused call changes nothing.
    pub fn set_state_bounds(&mut self, lower: &[f64], upper: &[f64]) -> Result<(), SolverError> {
        self.solver.set_state_bounds(lower, upper)?;
        self.drop_pending();
        Ok(())
    }

    /// Sets the prior: the first guess `x0` and the weight `A0` (column-major,
    /// symmetric positive definite) of the arrival cost. Call before the
    /// first update (again to restart). A refused prior changes nothing.
    pub fn initialize(&mut self, x0: &[f64], a0: &[f64]) -> Result<(), SolverError> {
        check_input("initial estimate", M::NX, x0)?;
        check_input("arrival weight", M::NX * M::NX, a0)?;
        // The prior's covariance first: a weight that has none is refused
        // before anything is written.
        let nx = M::NX;
        check_symmetric(0, nx, a0)?;
        // Inverted in the arrival update's scratch, so that a restart in a
        // running loop allocates nothing either.
        self.p2.copy_from_slice(a0);
        if !spd_inverse_in_place(&mut self.p2, &mut self.tmp_xx) {
            return Err(SolverError::Settings(
                "the arrival weight must be positive definite: a zero or singular weight leaves the prior's covariance \
                 undefined (for an uninformative prior, give a small weight such as 1e-6 I)",
            ));
        }
        self.pending = None;
        self.x_hat.copy_from_slice(x0);
        self.a.copy_from_slice(a0);
        self.solver.set_arrival_cost(x0, a0)?;
        for k in 0..=self.n {
            self.solver.set_state_guess(k, x0)?;
        }
        self.u_guess.fill(0.0);
        for k in 0..self.n {
            self.solver.set_control_guess(k, self.u_guess.as_slice())?;
        }
        self.samples = 0;
        self.y_ok.iter_mut().for_each(|v| *v = false);
        self.u_ok.iter_mut().for_each(|v| *v = false);
        self.u_held.iter_mut().for_each(|v| *v = false);
        self.covariance.copy_from(&self.p2);
        Ok(())
    }

    /// Appends the newest measurement and the input reading of the interval
    /// that just ended (ignored at the first update), solves, and returns.
    /// A reading of the wrong length, not finite, or whose weighted cost
    /// overflows (its weighted square on a least-squares row, its linear
    /// cost on a Huber row) is refused ([`SolverError::NonFinite`]) and
    /// changes nothing.
    pub fn update(&mut self, y: Option<&[f64]>, u: Option<&[f64]>) -> Result<MheReport, SolverError> {
        if let Some(y) = y {
            self.check_measurement(y)?;
        }
        if let Some(u) = u {
            self.check_input_reading(u)?;
        }
        self.drop_pending();
        self.append_input(u)?;
        self.append_measurement(y);
        self.solve_window()
    }

    /// The first half of a split update, before the measurement arrives:
    /// appends the input reading `u` as [`Mhe::update`] does, and as the
    /// newest measurement the one the model predicts from the window's
    /// guess of the newest state (a zero residual), then solves the window
    /// and computes the covariance. [`Mhe::finish_update`] then takes the
    /// measurement. A split update left unfinished counts its measurement
    /// as lost at the next update.
    pub fn prepare_update(&mut self, u: Option<&[f64]>) -> Result<(), SolverError> {
        if let Some(u) = u {
            self.check_input_reading(u)?;
        }
        self.drop_pending();
        self.append_input(u)?;
        let n = self.n;
        let (x, _, p) = self.solver.stage_data(n);
        M::terminal_residual(x, p, &mut self.r.as_mut_slice()[..M::NMEAS])?;
        self.y_predicted.copy_from_slice(&self.r.as_slice()[..M::NMEAS]);
        // A prediction the model cannot make (not finite) counts as lost.
        self.append_measurement(None);
        if self.y_predicted.iter().all(|v| v.is_finite()) {
            self.y.column_mut(n).copy_from(&self.y_predicted);
            self.y_ok[n] = true;
        }
        let report = self.solve_window()?;
        self.pending = Some(report);
        Ok(())
    }

    /// The second half of a split update: the measurement `y` (or `None`
    /// if it was lost) moves the prepared solution along its tangent, one
    /// Riccati vector pass on the QP's last factorization, exact to first
    /// order in `y` minus the prediction (with a Huber row, the measurement's
    /// residual is clipped at its threshold, the Huber gradient). Where no
    /// tangent step is possible the window is solved again with `y`
    /// ([`MheReport::tangent_step`] tells which). A lost
    /// measurement keeps the prepared solution, which held the predicted
    /// one. A bad `y` is refused and the update stays pending. After a
    /// tangent step the estimate's covariance is that of the prepared solution.
    #[allow(
        clippy::needless_range_loop,
        reason = "`i` indexes the predicted and measured readings, the angle flags and the weights together"
    )]
    pub fn finish_update(&mut self, y: Option<&[f64]>) -> Result<MheReport, SolverError> {
        let Some(pending) = self.pending else {
            return Err(SolverError::Settings("finish_update needs a prepare_update before it"));
        };
        if let Some(y) = y {
            self.check_measurement(y)?;
        }
        self.pending = None;
        let (n, nm) = (self.n, M::NMEAS);
        // Whether the window was solved with a predicted measurement (the
        // model may have failed to predict one).
        let predicted = self.y_ok[n];
        match y {
            None => self.y_ok[n] = false,
            Some(y) => {
                self.y.column_mut(n).copy_from_slice(y);
                self.y_ok[n] = true;
                // dq = J' W psi(h - y), h the prediction (its residual was 0),
                // into the scratch `f`.
                let lin = self.solver.linearization();
                let dq = self.f.as_mut_slice();
                dq.fill(0.0);
                // Whether the measurement's cost is finite: where it is not,
                // the whole update refuses its linearization, and so must
                // this one (a tangent step from it is finite and absurd).
                let mut cost = 0.0;
                for i in 0..nm {
                    let mut r = self.y_predicted[i] - y[i];
                    if M::TERMINAL_RESIDUAL_ANGLES[i] {
                        r = wrap_angle(r);
                    }
                    let k = self.huber[i];
                    let wr = self.meas_weight[i] * self.huber_scale[(i, n)] * r.clamp(-k, k);
                    cost += wr * r;
                    for (j, dqj) in dq.iter_mut().enumerate() {
                        *dqj += lin.jac_x_n[(i, j)] * wr;
                    }
                }
                // The solver refuses a tangent where the first half's step
                // was not taken.
                let possible = predicted && cost.is_finite();
                if !(possible && self.solver.apply_gradient_tangent(n, self.f.as_slice())) {
                    // No tangent step: the window is solved again with the
                    // measurement (keeping the prepared solution would drop
                    // it without a word).
                    return self.solve_window();
                }
                return Ok(MheReport { tangent_step: true, ..pending });
            }
        }
        Ok(pending)
    }

    /// Refuses a measurement of the wrong length, not finite, or whose
    /// weighted cost overflows: on a least-squares row its weighted square (a
    /// range of 1e300 m), on a Huber row `w k |y|`, which its cost `w k |r|`
    /// reaches far from the threshold `k` (1.7e308 m; twice it, for the
    /// prediction in `r = h - y`). Its cost would not be finite, and every
    /// update would fail until it left the window (30 samples, found for
    /// both row kinds).
    fn check_measurement(&self, y: &[f64]) -> Result<(), SolverError> {
        check_input("measurement", M::NMEAS, y)?;
        let overflows = |i: usize| {
            let (w, k) = (self.meas_weight[i], self.huber[i]);
            let cost = if k.is_infinite() { w * y[i] * y[i] } else { 2.0 * w * k * y[i] };
            !cost.is_finite()
        };
        match (0..M::NMEAS).find(|&i| overflows(i)) {
            Some(index) => Err(SolverError::NonFinite { what: "measurement's weighted cost", stage: 0, index }),
            None => Ok(()),
        }
    }

    /// Refuses an input reading as [`Mhe::check_measurement`] does (its
    /// rows are least squares).
    fn check_input_reading(&self, u: &[f64]) -> Result<(), SolverError> {
        check_input("input reading", M::NU, u)?;
        match (0..M::NU).find(|&i| !(self.input_weight[i] * u[i] * u[i]).is_finite()) {
            Some(index) => Err(SolverError::NonFinite { what: "input reading's weighted square", stage: 0, index }),
            None => Ok(()),
        }
    }

    /// An unfinished split update's measurement counts as lost.
    fn drop_pending(&mut self) {
        if self.pending.take().is_some() {
            self.y_ok[self.n] = false;
        }
    }

    /// Moves the window one sample on (from the second update on) and
    /// appends the input reading of the interval that just ended.
    fn append_input(&mut self, u: Option<&[f64]>) -> Result<(), SolverError> {
        let n = self.n;
        if self.samples > 0 {
            if self.samples > n {
                self.update_arrival_cost()?;
            }
            // Shift the window by one sample.
            self.y.as_mut_slice().copy_within(M::NMEAS.., 0);
            self.y_ok.copy_within(1.., 0);
            self.huber_scale.as_mut_slice().copy_within(M::NMEAS.., 0);
            if n > 1 {
                self.u.as_mut_slice().copy_within(M::NU.., 0);
                self.u_ok.copy_within(1.., 0);
                self.u_held.copy_within(1.., 0);
            }
            self.solver.shift();
            let u_new = self.u.column_mut(n - 1);
            match u {
                Some(u) => {
                    let mut u_new = u_new;
                    u_new.copy_from_slice(u);
                    self.u_ok[n - 1] = true;
                    self.u_held[n - 1] = false;
                    // The new interval's guess: the reading, clamped into the bounds.
                    for (i, g) in self.u_guess.iter_mut().enumerate() {
                        *g = u[i].clamp(M::CONTROL_LOWER[i], M::CONTROL_UPPER[i]);
                    }
                    self.solver.set_control_guess(n - 1, self.u_guess.as_slice())?;
                    let (x, _, p) = self.solver.stage_data(n - 1);
                    M::dynamics(x, self.u_guess.as_slice(), p, self.f.as_mut_slice())?;
                    if self.f.iter().all(|v| v.is_finite()) {
                        self.solver.set_state_guess(n, self.f.as_slice())?;
                    }
                }
                None => {
                    // A lost odometry packet: the previous reading, held at a
                    // quarter of the weight (a zero weight would leave the
                    // input free within its bounds).
                    let held = n > 1 && (self.u_ok[n - 2] || self.u_held[n - 2]);
                    self.u_ok[n - 1] = false;
                    self.u_held[n - 1] = held;
                    if held {
                        let (prev, mut last) = self.u.columns_range_pair_mut(n - 2, n - 1);
                        last.copy_from(&prev);
                    }
                }
            }
        }
        Ok(())
    }

    /// The newest measurement, `None` for a lost one.
    fn append_measurement(&mut self, y: Option<&[f64]>) {
        let n = self.n;
        match y {
            Some(y) => {
                self.y.column_mut(n).copy_from_slice(y);
                self.y_ok[n] = true;
            }
            None => self.y_ok[n] = false,
        }
        self.huber_scale.column_mut(n).fill(1.0);
        self.samples += 1;
    }

    /// Solves the window (Huber reweighting each iteration) and computes
    /// the covariance.
    fn solve_window(&mut self) -> Result<MheReport, SolverError> {
        let n = self.n;
        let robust = self.huber.iter().any(|k| k.is_finite());
        if !robust {
            self.huber_scale.fill(1.0);
            self.write_window()?;
        }
        let mut step = None;
        for _ in 0..self.settings.iterations {
            // Huber by iteratively reweighted least squares: each Gauss-Newton
            // iteration weighs a row by min(1, k / |r|) at the current iterate,
            // which gives the Huber gradient exactly and its Gauss-Newton Hessian.
            if robust {
                self.reweight()?;
                self.write_window()?;
            }
            self.solver.prepare()?;
            let r = self.solver.feedback_estimation()?;
            step = Some(r);
            if !r.step_taken || r.kkt < self.settings.kkt_tolerance {
                break;
            }
        }
        self.compute_covariance();
        Ok(MheReport { step: step.expect("at least one iteration"), samples: self.samples.min(n + 1), tangent_step: false })
    }

    /// The Huber factors of every valid measurement at the current iterate.
    fn reweight(&mut self) -> Result<(), SolverError> {
        let (n, nm) = (self.n, M::NMEAS);
        for k in 0..=n {
            if !self.y_ok[k] {
                continue;
            }
            // `mhe!` makes the terminal residual the measurement function
            // (the stage one appends the inputs): it serves every stage.
            let (x, _, p) = self.solver.stage_data(k);
            M::terminal_residual(x, p, &mut self.r.as_mut_slice()[..nm])?;
            for i in 0..nm {
                let mut r = self.r[i] - self.y[(i, k)];
                if M::TERMINAL_RESIDUAL_ANGLES[i] {
                    r = wrap_angle(r);
                }
                let k_i = self.huber[i];
                self.huber_scale[(i, k)] = if r.abs() > k_i { k_i / r.abs() } else { 1.0 };
            }
        }
        Ok(())
    }

    /// References and weights of every stage from the window's samples.
    fn write_window(&mut self) -> Result<(), SolverError> {
        let (n, nm, nu) = (self.n, M::NMEAS, M::NU);
        let first_real = (n + 1).saturating_sub(self.samples);
        for k in 0..=n {
            let padded = k < first_real;
            for i in 0..nm {
                self.yref[i] = self.y[(i, k)];
                self.wdiag[i] = if self.y_ok[k] && !padded { self.meas_weight[i] * self.huber_scale[(i, k)] } else { 0.0 };
            }
            if k == n {
                self.wn.fill(0.0);
                for i in 0..nm {
                    self.wn[(i, i)] = self.wdiag[i];
                }
                self.solver.set_terminal_reference(&self.yref.as_slice()[..nm])?;
                self.solver.set_terminal_weight(self.wn.as_slice())?;
                continue;
            }
            // Interval k: padded intervals stand still.
            let padded_interval = k < first_real;
            for i in 0..nu {
                let (v, w) = if padded_interval {
                    (0.0, PADDING_WEIGHT)
                } else if self.u_ok[k] {
                    (self.u[(i, k)], self.input_weight[i])
                } else if self.u_held[k] {
                    (self.u[(i, k)], HELD_WEIGHT * self.input_weight[i])
                } else {
                    (0.0, 0.0)
                };
                self.yref[nm + i] = v;
                self.wdiag[nm + i] = w;
            }
            self.solver.set_reference(k, self.yref.as_slice())?;
            self.solver.set_weight_diagonal(k, self.wdiag.as_slice())?;
        }
        Ok(())
    }

    /// The arrival cost for the window starting one sample later, from the
    /// solution's first stage: a QR-based smoothed EKF update.
    ///
    /// With `dz = (x_0 - xs, w_0 - ws)` around the smoothed solution, the
    /// first stage's least squares is `|| M dz - m ||^2` with
    /// `M = [R_A 0; V H 0; 0 W]` (`A = R_A' R_A`, `V`, `W` the square roots of
    /// the measurement and input weights) and `m` the prior, measurement and
    /// input residuals. A QR of `M` gives the mean and covariance of `dz`;
    /// through `x_1 = F + [X U] dz` they give the new `x_hat` and, by a second
    /// QR, the new weight `A_1 = P_1^-1`.
    #[allow(clippy::needless_range_loop, reason = "`i` indexes rows of the QR stack, its right-hand side and the weights together")]
    fn update_arrival_cost(&mut self) -> Result<(), SolverError> {
        let (nx, nu, nm) = (M::NX, M::NU, M::NMEAS);
        let (xs, ws, p) = self.solver.stage_data(0);
        M::stage_residual_jac(xs, ws, p, self.r.as_mut_slice(), self.jx.as_mut_slice(), self.ju.as_mut_slice())?;
        M::dynamics_jac(xs, ws, p, self.f.as_mut_slice(), self.fx.as_mut_slice(), self.fu.as_mut_slice())?;
        // R_A from the Cholesky factor of A (upper = L').
        self.chol_a.copy_from(&self.a);
        if !crate::linalg::cholesky_in_place(&mut self.chol_a) {
            return Ok(()); // keep the previous arrival cost
        }
        let l = &self.chol_a;
        self.qr.fill(0.0);
        self.qr_rhs.fill(0.0);
        for i in 0..nx {
            for j in i..nx {
                self.qr[(i, j)] = l[(j, i)];
            }
        }
        for i in 0..nx {
            let mut acc = 0.0;
            for j in i..nx {
                acc += l[(j, i)] * (self.x_hat[j] - xs[j]);
            }
            self.qr_rhs[i] = acc;
        }
        let angles = M::STAGE_RESIDUAL_ANGLES;
        for i in 0..nm {
            let w = if self.y_ok[0] { self.meas_weight[i] * self.huber_scale[(i, 0)] } else { 0.0 };
            let v = w.sqrt();
            for j in 0..nx {
                self.qr[(nx + i, j)] = v * self.jx[(i, j)];
            }
            let mut res = self.y[(i, 0)] - self.r[i];
            if angles[i] {
                res = wrap_angle(res);
            }
            self.qr_rhs[nx + i] = v * res;
        }
        for i in 0..nu {
            // A held reading keeps the weight it had in the window; a lost
            // one still bounds the input a little, so that the marginal
            // stays proper.
            let w = if self.u_ok[0] {
                self.input_weight[i]
            } else if self.u_held[0] {
                HELD_WEIGHT * self.input_weight[i]
            } else {
                1e-6 * self.input_weight[i]
            };
            let v = w.sqrt();
            self.qr[(nx + nm + i, nx + i)] = v;
            self.qr_rhs[nx + nm + i] = v * (self.u[(i, 0)] - ws[i]);
        }
        householder_qr_in_place(&mut self.qr, &mut self.qr_rhs);
        let nz = nx + nu;
        for i in 0..nz {
            if self.qr[(i, i)].abs() < 1e-12 {
                self.qr[(i, i)] = 1e-12;
            }
        }
        // dz = R^-1 Q' m.
        for i in (0..nz).rev() {
            let mut v = self.qr_rhs[i];
            for j in i + 1..nz {
                v -= self.qr[(i, j)] * self.qr_rhs[j];
            }
            self.qr_rhs[i] = v / self.qr[(i, i)];
        }
        // G = [X U]; x_hat_1 = F + G dz.
        self.g.view_mut((0, 0), (nx, nx)).copy_from(&self.fx);
        self.g.view_mut((0, nx), (nx, nu)).copy_from(&self.fu);
        for i in 0..nx {
            let mut v = self.f[i];
            for j in 0..nz {
                v += self.g[(i, j)] * self.qr_rhs[j];
            }
            self.x_hat[i] = v;
        }
        // L' = R^-T G' (solve R' L' = G'), then QR of L' gives P_1 = R2' R2.
        for c in 0..nx {
            for i in 0..nz {
                let mut v = self.g[(c, i)];
                for j in 0..i {
                    v -= self.qr[(j, i)] * self.lt[(j, c)];
                }
                self.lt[(i, c)] = v / self.qr[(i, i)];
            }
        }
        self.lt_rhs.fill(0.0);
        householder_qr_in_place(&mut self.lt, &mut self.lt_rhs);
        // P_1 = R2' R2, A_1 = P_1^-1.
        for i in 0..nx {
            for j in 0..nx {
                let mut acc = 0.0;
                for k in 0..=i.min(j) {
                    acc += self.lt[(k, i)] * self.lt[(k, j)];
                }
                self.p[(i, j)] = acc + if i == j { 1e-12 } else { 0.0 };
            }
        }
        self.p2.copy_from(&self.p);
        if !spd_inverse_in_place(&mut self.p2, &mut self.tmp_xx) {
            return Ok(());
        }
        self.a.copy_from(&self.p2);
        self.solver.set_arrival_cost(self.x_hat.as_slice(), self.a.as_slice())?;
        Ok(())
    }

    /// The covariance of the current estimate: an information filter pass
    /// along the window's linearization, from the arrival cost.
    #[allow(clippy::neg_cmp_op_on_partial_ord, reason = "`!(d > 0.0)` also refuses NaN")]
    fn compute_covariance(&mut self) {
        // On slices with the model's sizes as constants: the kernels unroll
        // for the 4 x 4 blocks (see `linalg::cholesky_sized`).
        let (n, nx, nu) = (self.n, M::NX, M::NU);
        let lin = self.solver.linearization();
        let (p, p2, tmp_xx, tmp_xu) =
            (self.p.as_mut_slice(), self.p2.as_mut_slice(), self.tmp_xx.as_mut_slice(), self.tmp_xu.as_mut_slice());
        // P = (A + H_0' B H_0)^-1: lin.qp.q_xx[0] holds both (and the LM term).
        p.copy_from_slice(lin.qp.q_xx.slice(0));
        if !spd_inverse_sized(p, tmp_xx, nx) {
            return;
        }
        for k in 0..n {
            // Predict: P = X P X' + U R^-1 U'. R is diagonal for diagonal
            // input weights (the usual case): its inverse is the reciprocals
            // (the general inverse was a fifth of an update's time).
            self.rinv.as_mut_slice().copy_from_slice(lin.qp.r_uu.slice(k));
            if crate::rti::is_diagonal(self.rinv.as_slice(), nu) {
                let r = self.rinv.as_mut_slice();
                for i in 0..nu {
                    let d = r[i * (nu + 1)];
                    if !(d > 0.0) {
                        return;
                    }
                    r[i * (nu + 1)] = 1.0 / d;
                }
            } else if !spd_inverse_in_place(&mut self.rinv, &mut self.work_u) {
                return;
            }
            let (a, b) = (lin.qp.a.slice(k), lin.qp.b.slice(k));
            gemm_sized(a, (nx, nx), p, nx, false, 0.0, tmp_xx);
            gemm_sized(tmp_xx, (nx, nx), a, nx, true, 0.0, p2);
            gemm_sized(b, (nx, nu), self.rinv.as_slice(), nu, false, 0.0, tmp_xu);
            gemm_sized(tmp_xu, (nx, nu), b, nx, true, 1.0, p2);
            // Update with stage k+1's information.
            if !spd_inverse_sized(p2, tmp_xx, nx) {
                return;
            }
            for (v, q) in p2.iter_mut().zip(lin.qp.q_xx.slice(k + 1)) {
                *v += q;
            }
            p.copy_from_slice(p2);
            if !spd_inverse_sized(p, tmp_xx, nx) {
                return;
            }
        }
        copy_matrix(&mut self.covariance, &self.p);
    }

    /// The current estimate (the window's last state).
    pub fn estimate(&self) -> &[f64] {
        self.solver.stage_data(self.n).0
    }

    /// The estimated inputs of interval `k` of the window (`N_E - 1` is the
    /// newest; one beyond is [`SolverError::StageOutOfRange`]).
    pub fn input_estimate(&self, k: usize) -> Result<&[f64], SolverError> {
        self.solver.control_at(k)
    }

    /// The covariance of the estimate (in the units of the weights).
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.covariance
    }

    /// The arrival cost `(x_hat, A)`.
    pub fn arrival_cost(&self) -> (&DVector<f64>, &DMatrix<f64>) {
        (&self.x_hat, &self.a)
    }

    /// The underlying solver (trajectories, timings).
    pub fn solver(&self) -> &RtiSolver<M> {
        &self.solver
    }
}
