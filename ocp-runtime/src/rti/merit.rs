//! The merit line search of `solve` (`Globalization::MeritLineSearch`):
//! backtracking along the QP step on the multiple-shooting trajectories,
//! with an exact l1 penalty on the defects and on every hard bound and
//! constraint, so that a step is taken only where it makes progress on
//! the cost and the feasibility together.

use super::RtiSolver;
use crate::error::SolverError;
use crate::linalg::{col, copy_matrix, dot, max_abs};
use crate::model::OcpModel;
use nalgebra::DMatrix;

/// Armijo's fraction of the predicted decrease a step must achieve.
const ARMIJO: f64 = 1e-4;
/// The shortest step tried; it is taken if no longer one is accepted.
const LEAST_STEP: f64 = 1.0 / 1024.0;

/// How far `v` lies outside `[lo, hi]`.
#[inline]
pub(super) fn violation(v: f64, lo: f64, hi: f64) -> f64 {
    (lo - v).max(v - hi).max(0.0)
}

impl<M: OcpModel> RtiSolver<M> {
    /// The merit's two parts at `(x, u)`: the cost with the soft
    /// constraints' penalties (`l1 v + l2 v^2` for a violation `v`, in cost
    /// units), and the infeasibility: the l1 norm of the defects and of the
    /// hard rows' violations (the rows the QP has: a fixed `x_0`'s bounds
    /// and state-only rows at stage 0 are not among them).
    #[allow(clippy::needless_range_loop, reason = "`i` indexes the iterate and both bounds together")]
    pub(super) fn merit_parts(&mut self, x: &DMatrix<f64>, u: &DMatrix<f64>) -> Result<(f64, f64), SolverError> {
        let mut cost = self.lin.cost_at::<M>(x, u, &self.data)?;
        let mut infeasibility = 0.0;
        let free = self.settings.free_initial_state;
        let d = &self.data;
        let soft_or_hard = |v: f64, soft: Option<crate::model::SoftPenalty>, cost: &mut f64, inf: &mut f64| match soft {
            Some(pen) => *cost += pen.l1 * v + pen.l2 * v * v,
            None => *inf += v,
        };
        for k in 0..=self.n {
            let (xk, pk) = (col(x, k), col(&d.p, k));
            if k > 0 || free {
                for i in 0..M::NX {
                    infeasibility += violation(xk[i], d.x_lower[i], d.x_upper[i]);
                }
            }
            if k == self.n {
                if M::NGN > 0 {
                    M::terminal_constraints(xk, pk, self.merit_gn.as_mut_slice())?;
                    for i in 0..M::NGN {
                        let v = violation(self.merit_gn[i], M::TERMINAL_LOWER[i], M::TERMINAL_UPPER[i]);
                        soft_or_hard(v, M::TERMINAL_SOFT[i], &mut cost, &mut infeasibility);
                    }
                }
                break;
            }
            let uk = col(u, k);
            for i in 0..M::NU {
                infeasibility += violation(uk[i], d.u_lower[i], d.u_upper[i]);
            }
            M::dynamics(xk, uk, pk, self.sim.as_mut_slice())?;
            infeasibility += self.sim.iter().zip(col(x, k + 1)).map(|(a, b)| (a - b).abs()).sum::<f64>();
            if M::NG > 0 {
                M::path_constraints(xk, uk, pk, self.merit_g.as_mut_slice())?;
                for i in 0..M::NG {
                    if k == 0 && !M::PATH_USES_CONTROL[i] {
                        continue;
                    }
                    let v = violation(self.merit_g[i], M::PATH_LOWER[i], M::PATH_UPPER[i]);
                    soft_or_hard(v, M::PATH_SOFT[i], &mut cost, &mut infeasibility);
                }
            }
        }
        Ok((cost, infeasibility))
    }

    /// After a full QP step from `(x_old, u_old)` to `(x, u)`: backtracks
    /// along it until the merit `cost + sigma * infeasibility` decreases by
    /// Armijo's fraction of its predicted decrease (the cost's directional
    /// derivative from the QP's gradient, less `sigma` times the
    /// infeasibility the linearized constraints remove), and leaves the
    /// accepted point in `(x, u)`.
    pub(super) fn merit_backtrack(&mut self) -> Result<(), SolverError> {
        // The penalty exceeds the multipliers (cost units are twice the QP's).
        self.merit_sigma = self.merit_sigma.max(4.0 * self.multiplier_bound());
        self.along_step(Self::backtrack_from)
    }

    /// The largest multiplier of the last QP, dynamics and rows, in QP
    /// units: the back end's, or the dynamics' estimates where it has none
    /// of its own (the condensed form eliminates the dynamics).
    pub(super) fn multiplier_bound(&self) -> f64 {
        self.qp_solver.multiplier_bound().max(max_abs(self.multipliers.nu().as_slice()))
    }

    /// After a full QP step from `(x_old, u_old)` to `(x, u)`: the step
    /// into `(dx, du)`, then `search` along it (which leaves the accepted
    /// point in `(x, u)` and returns its length), the multiplier estimates
    /// shortened with it. Shared by both line searches.
    pub(super) fn along_step(
        &mut self,
        search: impl FnOnce(&mut Self, &DMatrix<f64>, &DMatrix<f64>) -> Result<f64, SolverError>,
    ) -> Result<(), SolverError> {
        copy_matrix(&mut self.dx, &self.data.x);
        self.dx -= &self.x_old;
        copy_matrix(&mut self.du, &self.data.u);
        self.du -= &self.u_old;
        let (x_old, u_old) = (core::mem::take(&mut self.x_old), core::mem::take(&mut self.u_old));
        let result = search(self, &x_old, &u_old);
        (self.x_old, self.u_old) = (x_old, u_old);
        self.prepared = false;
        self.multipliers.shorten(result?, &self.rows);
        Ok(())
    }

    /// The cost's directional derivative along `(dx, du)`, in cost units
    /// (twice the QP's gradient: the QP minimizes half the cost).
    pub(super) fn cost_slope(&self) -> f64 {
        2.0 * (dot(self.lin.qp.q_x.as_slice(), self.dx.as_slice()) + dot(self.lin.qp.r_u.as_slice(), self.du.as_slice()))
    }

    /// The guess at `alpha` along `(dx, du)` from `(x_old, u_old)`.
    pub(super) fn move_along_step(&mut self, alpha: f64, x_old: &DMatrix<f64>, u_old: &DMatrix<f64>) {
        for ((x, &old), &d) in self.data.x.iter_mut().zip(x_old.iter()).zip(self.dx.iter()) {
            *x = old + alpha * d;
        }
        for ((u, &old), &d) in self.data.u.iter_mut().zip(u_old.iter()).zip(self.du.iter()) {
            *u = old + alpha * d;
        }
    }

    /// [`RtiSolver::merit_parts`] at the guess (moved out and back, which
    /// neither allocates nor copies).
    pub(super) fn merit_at_guess(&mut self) -> Result<(f64, f64), SolverError> {
        let (x, u) = (core::mem::take(&mut self.data.x), core::mem::take(&mut self.data.u));
        let parts = self.merit_parts(&x, &u);
        (self.data.x, self.data.u) = (x, u);
        parts
    }

    /// The backtracking itself; returns the step's length.
    fn backtrack_from(&mut self, x_old: &DMatrix<f64>, u_old: &DMatrix<f64>) -> Result<f64, SolverError> {
        let sigma = self.merit_sigma;
        let (f0, h0) = self.merit_parts(x_old, u_old)?;
        let merit0 = f0 + sigma * h0;
        let predicted = (self.cost_slope() - sigma * h0).min(0.0);
        let mut alpha = 1.0;
        loop {
            let (f, h) = self.merit_at_guess()?;
            let merit = f + sigma * h;
            if (merit.is_finite() && merit <= merit0 + ARMIJO * alpha * predicted) || alpha <= LEAST_STEP {
                return Ok(alpha);
            }
            alpha *= 0.5;
            self.move_along_step(alpha, x_old, u_old);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::violation;

    #[test]
    fn violation_is_the_distance_outside_the_interval() {
        assert_eq!(violation(0.5, 0.0, 1.0), 0.0);
        assert_eq!(violation(1.25, 0.0, 1.0), 0.25);
        assert_eq!(violation(-0.5, 0.0, 1.0), 0.5);
        assert_eq!(violation(3.0, f64::NEG_INFINITY, f64::INFINITY), 0.0);
    }
}
