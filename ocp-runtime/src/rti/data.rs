//! What the user gives the solver, apart from its workspace: references,
//! weights, bounds, parameters, the arrival cost and the guess, with their
//! setters and checks. A setter that refuses its input changes nothing.

use super::RtiSolver;
use crate::error::{check_finite, check_len, check_nonnegative, check_symmetric, SolverError};
use crate::linalg::{col, col_mut, is_positive_semidefinite, StageMatrices};
use crate::model::OcpModel;
use alloc::vec::Vec;
use nalgebra::{DMatrix, DVector};

/// `||x_0 - x_hat||^2_A` on a free initial state.
pub struct ArrivalCost<'a> {
    /// `x_hat`.
    pub x_hat: &'a DVector<f64>,
    /// `A`.
    pub weight: &'a DMatrix<f64>,
}

/// Whether a square matrix has no nonzero entry off its diagonal.
pub(crate) fn is_diagonal(w: &[f64], n: usize) -> bool {
    n == 0 || w.chunks_exact(n).enumerate().all(|(j, col)| col.iter().enumerate().all(|(i, &v)| v == 0.0 || i == j))
}

/// The problem's data and the guess, one column per stage.
pub(crate) struct ProblemData {
    pub x: DMatrix<f64>,
    pub u: DMatrix<f64>,
    pub p: DMatrix<f64>,
    pub yref: DMatrix<f64>,
    pub yref_n: DVector<f64>,
    pub w: StageMatrices,
    pub w_n: DMatrix<f64>,
    /// Whether each weight is diagonal, kept by the setters: the
    /// linearization takes a cheaper path for those.
    pub w_diagonal: Vec<bool>,
    pub w_n_diagonal: bool,
    pub x_lower: DVector<f64>,
    pub x_upper: DVector<f64>,
    pub u_lower: DVector<f64>,
    pub u_upper: DVector<f64>,
    /// The arrival cost `||x_0 - x_hat||^2_A` of a free initial state.
    pub arrival_x: DVector<f64>,
    pub arrival_w: DMatrix<f64>,
    pub free_initial_state: bool,
}

impl ProblemData {
    /// Zero guess and references, identity weights, the declared bounds.
    pub fn new<M: OcpModel>(n: usize, free_initial_state: bool) -> Self {
        let (nx, nu, np, ny, nyn) = (M::NX, M::NU, M::NP, M::NY, M::NYN);
        ProblemData {
            x: DMatrix::zeros(nx, n + 1),
            u: DMatrix::zeros(nu, n),
            p: DMatrix::zeros(np, n + 1),
            yref: DMatrix::zeros(ny, n),
            yref_n: DVector::zeros(nyn),
            w: StageMatrices::identities(ny, n),
            w_n: DMatrix::identity(nyn, nyn),
            w_diagonal: vec![true; n],
            w_n_diagonal: true,
            x_lower: DVector::from_column_slice(M::STATE_LOWER),
            x_upper: DVector::from_column_slice(M::STATE_UPPER),
            u_lower: DVector::from_column_slice(M::CONTROL_LOWER),
            u_upper: DVector::from_column_slice(M::CONTROL_UPPER),
            arrival_x: DVector::zeros(nx),
            arrival_w: DMatrix::zeros(nx, nx),
            free_initial_state,
        }
    }

    /// The arrival cost of a free initial state, or none.
    pub fn arrival(&self) -> Option<ArrivalCost<'_>> {
        self.free_initial_state.then_some(ArrivalCost { x_hat: &self.arrival_x, weight: &self.arrival_w })
    }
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

impl<M: OcpModel> RtiSolver<M> {
    fn check_stage(&self, stage: usize, max: usize) -> Result<(), SolverError> {
        if stage > max {
            Err(SolverError::StageOutOfRange { stage, horizon: self.n })
        } else {
            Ok(())
        }
    }

    /// Sets the reference `yref_k` of the stage residual (`k < N`).
    pub fn set_reference(&mut self, stage: usize, yref: &[f64]) -> Result<(), SolverError> {
        write_stage(&mut self.data.yref, "reference", stage, self.n.saturating_sub(1), self.n, M::NY, yref)?;
        self.prepared = false;
        Ok(())
    }

    /// Sets the reference of the terminal residual.
    pub fn set_terminal_reference(&mut self, yref: &[f64]) -> Result<(), SolverError> {
        check_len("terminal reference", M::NYN, yref)?;
        check_finite("terminal reference", self.n, yref)?;
        self.data.yref_n.copy_from_slice(yref);
        self.prepared = false;
        Ok(())
    }

    /// Checks a full weight: its length, finite, symmetric, and positive
    /// semidefinite (an indefinite weight makes the QP nonconvex).
    fn check_weight(&mut self, stage: usize, dim: usize, w: &[f64]) -> Result<(), SolverError> {
        check_len("weight", dim * dim, w)?;
        check_finite("weight", stage, w)?;
        check_symmetric(stage, dim, w)?;
        if !is_positive_semidefinite(w, dim, &mut self.weight_scratch) {
            return Err(SolverError::NotDefinite { what: "weight", stage, reason: "is not positive semidefinite" });
        }
        Ok(())
    }

    /// Sets the weight `W_k` (`NY x NY`, column-major, symmetric) of one stage.
    pub fn set_weight(&mut self, stage: usize, w: &[f64]) -> Result<(), SolverError> {
        self.check_stage(stage, self.n.saturating_sub(1))?;
        self.check_weight(stage, M::NY, w)?;
        self.data.w.slice_mut(stage).copy_from_slice(w);
        self.data.w_diagonal[stage] = is_diagonal(w, M::NY);
        self.prepared = false;
        Ok(())
    }

    /// Sets a diagonal weight `W_k` of one stage (`k < N`).
    pub fn set_weight_diagonal(&mut self, stage: usize, diag: &[f64]) -> Result<(), SolverError> {
        self.check_stage(stage, self.n.saturating_sub(1))?;
        check_len("weight diagonal", M::NY, diag)?;
        check_finite("weight diagonal", stage, diag)?;
        check_nonnegative("weight diagonal", stage, diag)?;
        // On the slice: nalgebra's `fill` goes entry by entry (the MHE sets
        // every stage's weights on every update).
        let wk = self.data.w.slice_mut(stage);
        wk.fill(0.0);
        for (i, &d) in diag.iter().enumerate() {
            wk[i * (M::NY + 1)] = d;
        }
        self.data.w_diagonal[stage] = true;
        self.prepared = false;
        Ok(())
    }

    /// Sets the same stage weight for every stage.
    pub fn set_weights(&mut self, w: &[f64]) -> Result<(), SolverError> {
        self.check_weight(0, M::NY, w)?;
        for k in 0..self.data.w.len() {
            self.data.w.slice_mut(k).copy_from_slice(w);
        }
        let diagonal = is_diagonal(w, M::NY);
        self.data.w_diagonal.fill(diagonal);
        self.prepared = false;
        Ok(())
    }

    /// Sets a diagonal weight for every stage.
    pub fn set_weights_diagonal(&mut self, diag: &[f64]) -> Result<(), SolverError> {
        check_len("weight diagonal", M::NY, diag)?;
        check_finite("weight diagonal", 0, diag)?;
        check_nonnegative("weight diagonal", 0, diag)?;
        for k in 0..self.data.w.len() {
            let wk = self.data.w.slice_mut(k);
            wk.fill(0.0);
            for (i, &d) in diag.iter().enumerate() {
                wk[i * (M::NY + 1)] = d;
            }
        }
        self.data.w_diagonal.fill(true);
        self.prepared = false;
        Ok(())
    }

    /// Sets the terminal weight `W_N` (`NYN x NYN`, column-major, symmetric).
    pub fn set_terminal_weight(&mut self, w: &[f64]) -> Result<(), SolverError> {
        self.check_weight(self.n, M::NYN, w)?;
        self.data.w_n.copy_from_slice(w);
        self.data.w_n_diagonal = is_diagonal(self.data.w_n.as_slice(), M::NYN);
        self.prepared = false;
        Ok(())
    }

    /// Sets a diagonal terminal weight.
    pub fn set_terminal_weight_diagonal(&mut self, diag: &[f64]) -> Result<(), SolverError> {
        check_len("terminal weight diagonal", M::NYN, diag)?;
        check_finite("terminal weight diagonal", self.n, diag)?;
        check_nonnegative("terminal weight diagonal", self.n, diag)?;
        self.data.w_n.fill(0.0);
        for (i, &d) in diag.iter().enumerate() {
            self.data.w_n[(i, i)] = d;
        }
        self.data.w_n_diagonal = true;
        self.prepared = false;
        Ok(())
    }

    /// Sets the online parameters of stage `k` (`0..=N`).
    pub fn set_parameters(&mut self, stage: usize, p: &[f64]) -> Result<(), SolverError> {
        write_stage(&mut self.data.p, "parameters", stage, self.n, self.n, M::NP, p)?;
        self.prepared = false;
        Ok(())
    }

    /// Sets the same parameters for every stage.
    pub fn set_parameters_all(&mut self, p: &[f64]) -> Result<(), SolverError> {
        check_len("parameters", M::NP, p)?;
        check_finite("parameters", 0, p)?;
        for k in 0..=self.n {
            col_mut(&mut self.data.p, k).copy_from_slice(p);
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
            if lo.is_nan()
                || hi.is_nan()
                || lo.is_finite() != declared_lower[i].is_finite()
                || hi.is_finite() != declared_upper[i].is_finite()
            {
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
        self.data.x_lower.copy_from_slice(lower);
        self.data.x_upper.copy_from_slice(upper);
        self.prepared = false;
        Ok(())
    }

    /// Changes the control bounds.
    pub fn set_control_bounds(&mut self, lower: &[f64], upper: &[f64]) -> Result<(), SolverError> {
        Self::check_bounds("control bounds", M::CONTROL_LOWER, M::CONTROL_UPPER, lower, upper)?;
        self.data.u_lower.copy_from_slice(lower);
        self.data.u_upper.copy_from_slice(upper);
        self.prepared = false;
        Ok(())
    }

    /// Sets the guess of the state at stage `k` (`0..=N`). The QP's warm
    /// start (the last solve's multipliers and active set) is kept, as for
    /// a guess near the last solution; [`RtiSolver::reset_warm_start`]
    /// forgets it, so that a solve from this guess does not depend on
    /// earlier ones.
    pub fn set_state_guess(&mut self, stage: usize, x: &[f64]) -> Result<(), SolverError> {
        write_stage(&mut self.data.x, "state guess", stage, self.n, self.n, M::NX, x)?;
        self.prepared = false;
        Ok(())
    }

    /// Sets the guess of the control at stage `k` (`0..N`); the warm start
    /// is kept, as by [`RtiSolver::set_state_guess`].
    pub fn set_control_guess(&mut self, stage: usize, u: &[f64]) -> Result<(), SolverError> {
        write_stage(&mut self.data.u, "control guess", stage, self.n.saturating_sub(1), self.n, M::NU, u)?;
        self.prepared = false;
        Ok(())
    }

    /// Forgets the QP's warm start: the next QP starts cold, as on a new
    /// solver, and the exact Hessian's multiplier estimates are zero
    /// again. The guess setters keep both.
    pub fn reset_warm_start(&mut self) {
        self.qp_solver.forget_warm_start();
        self.multipliers.forget();
        self.prepared = false;
    }

    /// Replaces a guess whose linearization is not finite, from which no
    /// step can exist, by a cold start at the measured state `x0`: every
    /// state `x0`, the controls clipped into their bounds, or zero
    /// (clipped) once a replacement has failed too; the warm start and the
    /// multiplier estimates are forgotten.
    pub(super) fn reseed_guess(&mut self, x0: &[f64]) {
        for k in 0..=self.n {
            col_mut(&mut self.data.x, k).copy_from_slice(x0);
        }
        let replaced_before = self.unusable_guesses >= 3;
        for v in self.data.u.iter_mut() {
            if replaced_before || !v.is_finite() {
                *v = 0.0;
            }
        }
        self.clip_controls();
        self.reset_warm_start();
    }

    /// Initializes the guess by simulating the model from `x0` under a
    /// constant control `u`, and forgets the QP's warm start.
    pub fn initialize_by_simulation(&mut self, x0: &[f64], u: &[f64]) -> Result<(), SolverError> {
        check_len("initial state", M::NX, x0)?;
        check_finite("initial state", 0, x0)?;
        check_len("control guess", M::NU, u)?;
        check_finite("control guess", 0, u)?;
        col_mut(&mut self.data.x, 0).copy_from_slice(x0);
        for k in 0..self.n {
            col_mut(&mut self.data.u, k).copy_from_slice(u);
        }
        self.simulate_guess()?;
        self.qp_solver.forget_warm_start();
        self.prepared = false;
        Ok(())
    }

    /// The guess's states from its initial one under its controls.
    pub(super) fn simulate_guess(&mut self) -> Result<(), SolverError> {
        for k in 0..self.n {
            M::dynamics(col(&self.data.x, k), col(&self.data.u, k), col(&self.data.p, k), self.sim.as_mut_slice())?;
            col_mut(&mut self.data.x, k + 1).copy_from_slice(self.sim.as_slice());
        }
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
        self.check_weight(0, M::NX, weight)?;
        self.data.arrival_x.copy_from_slice(x_hat);
        self.data.arrival_w.copy_from_slice(weight);
        self.prepared = false;
        Ok(())
    }

    /// The arrival cost's `(x_hat, A)`.
    pub fn arrival_cost(&self) -> (&DVector<f64>, &DMatrix<f64>) {
        (&self.data.arrival_x, &self.data.arrival_w)
    }

    /// The parameters of stage `k`.
    pub fn parameters(&self, stage: usize) -> Result<&[f64], SolverError> {
        self.check_stage(stage, self.n)?;
        Ok(col(&self.data.p, stage))
    }

    /// The first control of the current solution (after a failed step: of
    /// the previous, shifted solution).
    pub fn control(&self) -> &[f64] {
        col(&self.data.u, 0)
    }

    /// The predicted state at stage `k` (`0..=N`; a stage beyond is
    /// [`SolverError::StageOutOfRange`]).
    pub fn state(&self, stage: usize) -> Result<&[f64], SolverError> {
        self.check_stage(stage, self.n)?;
        Ok(col(&self.data.x, stage))
    }

    /// The control at stage `k` (`0..N`; a stage beyond is
    /// [`SolverError::StageOutOfRange`]).
    pub fn control_at(&self, stage: usize) -> Result<&[f64], SolverError> {
        self.check_stage(stage, self.n - 1)?;
        Ok(col(&self.data.u, stage))
    }

    /// Stage `k`'s state, control and parameters, for a stage the caller
    /// knows is in range (the estimator's window).
    pub(crate) fn stage_data(&self, k: usize) -> (&[f64], &[f64], &[f64]) {
        (col(&self.data.x, k), col(&self.data.u, k.min(self.n - 1)), col(&self.data.p, k))
    }

    /// All predicted states, `NX x (N + 1)`, one column per stage.
    pub fn states(&self) -> &DMatrix<f64> {
        &self.data.x
    }

    /// All controls, `NU x N`.
    pub fn controls(&self) -> &DMatrix<f64> {
        &self.data.u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_means_every_entry_off_the_diagonal_is_zero() {
        assert!(is_diagonal(&[], 0));
        assert!(is_diagonal(DMatrix::from_diagonal(&DVector::from_column_slice(&[2.0, 0.0, -1.0])).as_slice(), 3));
        for (i, j) in [(1, 0), (0, 2), (2, 1)] {
            let mut w = DMatrix::identity(3, 3);
            w[(i, j)] = 1e-300;
            assert!(!is_diagonal(w.as_slice(), 3), "({i}, {j})");
        }
    }
}
