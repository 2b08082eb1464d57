//! `RtiSolver::solve`: SQP iterations (Gauss-Newton or the exact Hessian)
//! until the step measure or the KKT residuals say converged, each step
//! full or backtracked (on the simulated cost here, on the merit function
//! in `merit.rs`).

use super::{saddle, KktResiduals, RtiSolver, SolveReport, StepReport};
use crate::error::{check_finite, check_len, SolverError};
use crate::linalg::{col, col_mut, copy_matrix};
use crate::model::OcpModel;
use crate::settings::{Globalization, Hessian, KktTolerances, Termination};
use nalgebra::DMatrix;

/// [`qp_tolerance_for`]: the QP's tolerance as a share of the
/// tightest residual tolerance.
const QP_TOLERANCE_SHARE: f64 = 1e-4;
/// Below this the IPM's steps are rounding.
const QP_TOLERANCE_FLOOR: f64 = 1e-14;
/// The weight of the hard rows' violations in the simulated merit, in
/// cost units: large against the costs of the scenarios, so that a step
/// that violates a row is shortened.
const SIMULATED_PENALTY: f64 = 1e3;
/// The simulated-cost search takes the first step shorter than this
/// whatever its merit, if that is finite.
const LEAST_SIMULATED_STEP: f64 = 1.0 / 64.0;

/// What the termination test found at a point.
struct FirstOrder {
    /// The test holds.
    converged: bool,
    /// It holds within [`saddle::NEAR`] times its tolerances.
    near: bool,
    /// The measure it tests: the stationarity, or the step's KKT value.
    measure: f64,
    /// The residuals, where the test computed them.
    residuals: Option<KktResiduals>,
}

impl<M: OcpModel> RtiSolver<M> {
    /// Iterates preparation and feedback from `x0` until the KKT value is
    /// below the tolerance or the iteration bound is reached, each step
    /// taken as [`SolverSettings::globalization`](crate::SolverSettings::globalization) says.
    /// It starts from the current guess and the QP's warm start
    /// ([`RtiSolver::reset_warm_start`] forgets it). An estimator's window
    /// (a free initial state) is solved by [`RtiSolver::solve_estimation`].
    ///
    /// With the exact Hessian and [`Regularization::Convexify`](crate::Regularization::Convexify)
    /// a solve does not stop at a saddle point: where the Hessian is
    /// indefinite near a first-order point (or stays indefinite for
    /// several steps), it steps along a direction of negative curvature
    /// that lowers the merit, and iterates on
    /// ([`SolveReport::saddle_escapes`]); the report says whether the
    /// Hessian is positive definite where it ends ([`SolveReport::second_order`]).
    pub fn solve(&mut self, x0: &[f64]) -> Result<SolveReport, SolverError> {
        if self.settings.free_initial_state {
            return Err(SolverError::Settings("an estimator's initial state is free: use solve_estimation"));
        }
        check_len("initial state", M::NX, x0)?;
        check_finite("initial state", 0, x0)?;
        self.iterate_to_convergence(Some(x0))
    }

    /// [`RtiSolver::solve`] for a free initial state (moving horizon
    /// estimation): the window's states, the initial one included, are
    /// iterated to convergence under the arrival cost.
    pub fn solve_estimation(&mut self) -> Result<SolveReport, SolverError> {
        if !self.settings.free_initial_state {
            return Err(SolverError::Settings("solve_estimation needs SolverSettings::free_initial_state"));
        }
        self.iterate_to_convergence(None)
    }

    fn iterate_to_convergence(&mut self, x0: Option<&[f64]>) -> Result<SolveReport, SolverError> {
        self.track_multipliers = true;
        let configured = self.qp_solver.tolerance();
        let on_residuals = matches!(self.settings.termination, Termination::Residuals(_));
        if let Termination::Residuals(tol) = self.settings.termination {
            self.qp_solver.set_tolerance(qp_tolerance_for(&tol, configured));
        }
        self.qp_solver.set_floorless(on_residuals);
        let rti_exact = self.curvature.exact;
        self.curvature.exact = self.settings.solve_hessian_for(M::HAS_EXACT_HESSIAN) == Hessian::Exact;
        let report = self.iterate(x0);
        if self.curvature.exact != rti_exact {
            // The last preparation's Hessian is solve's: the next feedback
            // prepares anew with the RTI loop's.
            self.curvature.exact = rti_exact;
            self.prepared = false;
        }
        self.qp_solver.set_tolerance(configured);
        self.qp_solver.set_floorless(false);
        self.track_multipliers = false;
        report
    }

    fn iterate(&mut self, x0: Option<&[f64]>) -> Result<SolveReport, SolverError> {
        let mut last: Option<StepReport> = None;
        // Whether the last step moved the initial state to `x0`: its KKT
        // value is then the price of a step at the old `x_0` (the cost's
        // gradient there, zero on a guess of zero residuals), blind to
        // where the move leaves the rest.
        let mut moved_x0 = false;
        self.merit_sigma = 0.0;
        let searched = self.settings.globalization != Globalization::FullStep;
        let mut saddle = saddle::Searches::default();
        for it in 1..=self.settings.max_iterations {
            self.prepare()?;
            let mut escaped = false;
            if let Some(r) = last {
                let point = self.first_order(&r, moved_x0);
                if saddle.search_now((point.near, point.measure), self.curvature.second_order()) {
                    escaped = self.escape_saddle()?;
                }
                if escaped {
                    saddle.escapes += 1;
                    self.prepare()?;
                } else if point.converged {
                    return Ok(self.report((it - 1, saddle.escapes), true, r, point.residuals));
                }
            }
            if searched {
                copy_matrix(&mut self.x_old, &self.data.x);
                copy_matrix(&mut self.u_old, &self.data.u);
                if let Some(x0) = x0 {
                    col_mut(&mut self.x_old, 0).copy_from_slice(x0);
                }
            }
            moved_x0 = x0.is_some_and(|x0| col(&self.data.x, 0) != x0);
            let r = match x0 {
                Some(x0) => self.feedback(x0)?,
                None => self.feedback_estimation()?,
            };
            last = Some(r);
            if !r.step_taken {
                // A guess that could not be linearized: replaced at once
                // (the feedback waits for a second failure), then once
                // more with zero controls, iterating on from each.
                if let Some(x0) = x0.filter(|_| !self.linearization_ok && self.unusable_guesses <= 3) {
                    if self.unusable_guesses == 1 {
                        self.unusable_guesses = 2;
                        self.reseed_guess(x0);
                    }
                    continue;
                }
                self.prepare()?;
                return Ok(self.report((it, saddle.escapes), false, r, None));
            }
            match self.settings.globalization {
                Globalization::FullStep => {}
                Globalization::SimulatedCost => {
                    if !self.backtrack()? {
                        self.prepare()?;
                        return Ok(self.report((it, saddle.escapes), false, StepReport { step_taken: false, ..r }, None));
                    }
                }
                Globalization::MeritLineSearch => self.merit_backtrack()?,
                // A step off a saddle starts the filter afresh, as the first does.
                Globalization::FilterLineSearch => self.filter_backtrack(it == 1 || escaped)?,
            }
        }
        // Out of iterations: the last step may still say converged.
        let last = last.expect("at least one iteration");
        self.prepare()?;
        let point = self.first_order(&last, moved_x0);
        Ok(self.report((self.settings.max_iterations, saddle.escapes), point.converged, last, point.residuals))
    }

    /// The termination test at a point just prepared after the step `r`
    /// (which moved the initial state: `moved_x0`).
    fn first_order(&mut self, r: &StepReport, moved_x0: bool) -> FirstOrder {
        match self.settings.termination {
            Termination::Residuals(tol) => {
                let residuals = self.kkt_residuals();
                FirstOrder {
                    converged: residuals.within(&tol),
                    near: residuals.within(&saddle::near(&tol)),
                    measure: residuals.stationarity,
                    residuals: Some(residuals),
                }
            }
            Termination::StepMeasure => {
                let tol = self.settings.kkt_tolerance;
                let measured = !moved_x0;
                FirstOrder {
                    converged: measured && r.kkt < tol,
                    near: measured && r.kkt < saddle::NEAR * tol,
                    measure: r.kkt,
                    residuals: None,
                }
            }
        }
    }

    /// The report of a solve that ends at the point just prepared, with
    /// the residuals there (`residuals`, where the termination test has
    /// computed them already).
    fn report(
        &mut self,
        (iterations, saddle_escapes): (usize, usize),
        converged: bool,
        last: StepReport,
        residuals: Option<KktResiduals>,
    ) -> SolveReport {
        let second_order = self.curvature.second_order();
        let residuals = residuals.unwrap_or_else(|| self.kkt_residuals());
        SolveReport { iterations, converged, last, residuals, second_order, saddle_escapes }
    }

    /// The first-order residuals at the last linearization with the
    /// current multiplier estimates, in cost units (twice the QP's).
    fn kkt_residuals(&mut self) -> KktResiduals {
        let est = (self.multipliers.nu(), self.multipliers.lambda());
        let free = self.settings.free_initial_state;
        let [stationarity, equality, inequality, complementarity] =
            self.lin.qp.kkt_residuals(&self.rows, est, free, self.weight_scratch.as_mut_slice());
        KktResiduals { stationarity: 2.0 * stationarity, equality, inequality, complementarity: 2.0 * complementarity }
    }

    /// The merit of the trajectory simulated from `x_old`'s first state
    /// under the controls `u` (`use_new`) or `u_old`: its cost with the
    /// soft rows' penalties, plus [`SIMULATED_PENALTY`] times the hard
    /// bounds' and constraints' violations ([`RtiSolver::merit_parts`]; a
    /// simulation has no defects). The trajectory is simulated into `dx`
    /// (as scratch), and with `use_new` then written into `x`.
    fn simulated_merit(&mut self, use_new: bool) -> Result<f64, SolverError> {
        let mut x = core::mem::take(&mut self.dx);
        let u = core::mem::take(if use_new { &mut self.data.u } else { &mut self.u_old });
        let parts = self.simulate(&mut x, &u).and_then(|()| self.merit_parts(&x, &u));
        if use_new {
            self.data.u = u;
            if parts.is_ok() {
                copy_matrix(&mut self.data.x, &x);
            }
        } else {
            self.u_old = u;
        }
        self.dx = x;
        let (cost, infeasibility) = parts?;
        Ok(cost + SIMULATED_PENALTY * infeasibility)
    }

    /// Simulates `x` from `x_old`'s first state under the controls `u`.
    fn simulate(&mut self, x: &mut DMatrix<f64>, u: &DMatrix<f64>) -> Result<(), SolverError> {
        x.column_mut(0).copy_from(&self.x_old.column(0));
        for k in 0..self.n {
            M::dynamics(col(x, k), col(u, k), col(&self.data.p, k), self.sim.as_mut_slice())?;
            col_mut(x, k + 1).copy_from_slice(self.sim.as_slice());
        }
        Ok(())
    }

    /// Backtracking on the simulated cost after a full step from
    /// `(x_old, u_old)` to `(x, u)`; leaves the accepted, simulated
    /// trajectory in `x`, `u`. False where no step length gives a finite
    /// merit (the simulation overflows): the iterate from before the step
    /// is then kept, as it is where the model fails to evaluate (`Err`).
    fn backtrack(&mut self) -> Result<bool, SolverError> {
        let searched = self.simulated_search();
        match searched {
            Ok(Some(alpha)) => {
                self.prepared = false;
                self.multipliers.shorten(alpha, &self.rows);
            }
            Ok(None) | Err(_) => self.keep_old_iterate(),
        }
        searched.map(|alpha| alpha.is_some())
    }

    /// The search of [`RtiSolver::backtrack`]: the accepted step's length,
    /// `None` where none has a finite merit.
    fn simulated_search(&mut self) -> Result<Option<f64>, SolverError> {
        // `dx` serves as scratch for the old trajectory's simulation.
        let before = self.simulated_merit(false)?;
        copy_matrix(&mut self.du, &self.data.u);
        self.du -= &self.u_old;
        let mut alpha = 1.0;
        loop {
            let merit = self.simulated_merit(true)?;
            if merit.is_finite() && (merit <= before || alpha < LEAST_SIMULATED_STEP) {
                return Ok(Some(alpha));
            }
            if alpha < LEAST_SIMULATED_STEP {
                return Ok(None);
            }
            alpha *= 0.5;
            for ((u, &old), &d) in self.data.u.iter_mut().zip(self.u_old.iter()).zip(self.du.iter()) {
                *u = old + alpha * d;
            }
        }
    }

    /// Back to the iterate from before the step, multipliers included.
    fn keep_old_iterate(&mut self) {
        copy_matrix(&mut self.data.x, &self.x_old);
        copy_matrix(&mut self.data.u, &self.u_old);
        self.prepared = false;
        self.multipliers.shorten(0.0, &self.rows);
    }
}

/// The QP tolerance of a solve that stops on the residuals `tol`: a share
/// of the tightest, so that the QP's own error does not floor the NLP's
/// residuals (the Riccati IPM relaxes its stationarity test a thousandfold
/// at tight tolerances, and scales it by the gradient). The configured one
/// where that is tighter already.
fn qp_tolerance_for(tol: &KktTolerances, configured: f64) -> f64 {
    let tightest = [tol.stationarity, tol.equality, tol.inequality, tol.complementarity].into_iter().fold(f64::INFINITY, f64::min);
    configured.min((QP_TOLERANCE_SHARE * tightest).max(QP_TOLERANCE_FLOOR))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_qp_tolerance_is_a_share_of_the_tightest_residual_tolerance() {
        let tol = |tightest| KktTolerances { stationarity: 1e-6, equality: 1e-6, inequality: tightest, complementarity: 1e-6 };
        assert_eq!(qp_tolerance_for(&tol(1e-8), 1e-8), QP_TOLERANCE_SHARE * 1e-8);
        assert_eq!(qp_tolerance_for(&tol(1e-8), 1e-13), 1e-13, "the configured one where tighter");
        assert_eq!(qp_tolerance_for(&tol(1e-12), 1e-8), QP_TOLERANCE_FLOOR, "never below the floor");
    }
}
