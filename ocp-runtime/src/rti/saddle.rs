//! A step away from a saddle point. Where `solve`'s first-order residuals
//! hold but the exact Hessian had to be shifted to be convex, the point is
//! no minimum: a symmetric start (a chain hanging in its plane, two robots
//! head-on) can lead any Newton-type method, IPOPT's too, to a point that
//! is optimal only among symmetric trajectories. A step along the
//! Hessian's direction of negative curvature leaves it, and the SQP goes
//! on from there.

use super::RtiSolver;
use super::SecondOrder;
use crate::error::SolverError;
use crate::linalg::{copy_matrix, max_abs};
use crate::model::OcpModel;
use crate::settings::KktTolerances;
use nalgebra::DMatrix;

/// The residuals within which a point counts as near a first-order one.
pub(super) fn near(tol: &KktTolerances) -> KktTolerances {
    KktTolerances {
        stationarity: NEAR * tol.stationarity,
        equality: NEAR * tol.equality,
        inequality: NEAR * tol.inequality,
        complementarity: NEAR * tol.complementarity,
    }
}

/// The searches along negative curvature one solve may make.
const MAX_ATTEMPTS: usize = 3;
/// How much looser than the solve's tolerances the residuals of a point
/// may be for a search from it.
pub(super) const NEAR: f64 = 1e3;
/// Preparations in a row that find the Hessian indefinite before a search
/// from a point that is not near a first-order one.
const STALLED_AFTER: usize = 5;
/// And the share of the first-order measure of the first of them that the
/// measure must still be above: the shifted steps creep. Where they make
/// progress, far from a solution, the globalization leads.
const STALLED_PROGRESS: f64 = 0.5;
/// The shortest step tried along the direction, of largest entry 1.
const LEAST_STEP: f64 = 1.0 / 1024.0;

/// The saddle searches of one solve.
#[derive(Default)]
pub(super) struct Searches {
    attempts: usize,
    /// The searches that moved the iterate.
    pub escapes: usize,
    /// Consecutive preparations that found the Hessian indefinite.
    indefinite_run: usize,
    /// The first-order measures of the last [`STALLED_AFTER`] of them.
    measures: [f64; STALLED_AFTER],
}

impl Searches {
    /// Whether to search along negative curvature from a point just
    /// prepared, `near` a first-order point or not, with the first-order
    /// `measure`: its Hessian is indefinite, and it is near, or the Hessian
    /// has been indefinite for [`STALLED_AFTER`] preparations in a row
    /// in which the measure fell by less than [`STALLED_PROGRESS`] (the
    /// shifted steps creep, as they do where a symmetric guess keeps the
    /// iterates on a saddle's plane); at most [`MAX_ATTEMPTS`] times a solve.
    pub(super) fn search_now(&mut self, (near, measure): (bool, f64), second_order: Option<SecondOrder>) -> bool {
        if second_order != Some(SecondOrder::Indefinite) {
            self.indefinite_run = 0;
            return false;
        }
        // The oldest of the window, then the newest in its place.
        let slot = self.indefinite_run % STALLED_AFTER;
        let first = self.measures[slot];
        self.measures[slot] = measure;
        self.indefinite_run += 1;
        let stalled = self.indefinite_run > STALLED_AFTER && measure > STALLED_PROGRESS * first;
        if self.attempts >= MAX_ATTEMPTS || !(near || stalled) {
            return false;
        }
        self.attempts += 1;
        self.indefinite_run = 0;
        true
    }
}

impl<M: OcpModel> RtiSolver<M> {
    /// At a first-order point whose last preparation found the exact
    /// Hessian indefinite: a direction of negative curvature `d` (see
    /// `ReducedHessian::negative_direction`), and the longest step
    /// `alpha` in `1, 1/2, ..` (either sign) whose simulated trajectory
    /// (the controls `u + alpha d_u` from the initial state) lowers the l1
    /// merit by half the second-order prediction `alpha^2 d'Hd`. The
    /// simulated trial keeps the dynamics, so that the constraints'
    /// curvature does not hide the descent. Leaves the accepted point in
    /// the guess and returns true; false (the guess unchanged) where there
    /// is no direction or no step descends. Allocation-free.
    pub(super) fn escape_saddle(&mut self) -> Result<bool, SolverError> {
        let free = self.settings.free_initial_state;
        let active = Some((&self.rows, self.multipliers.lambda()));
        let step = (&mut self.dx, &mut self.du);
        let Some(curvature) = self.curvature.negative_direction((&self.lin.qp, active), free, step) else {
            return Ok(false);
        };
        let Some(curvature) = unit_direction((&mut self.dx, &mut self.du), curvature) else {
            return Ok(false);
        };
        copy_matrix(&mut self.x_old, &self.data.x);
        copy_matrix(&mut self.u_old, &self.data.u);
        let sigma = escape_sigma(self.merit_sigma, self.multiplier_bound());
        let (x_old, u_old) = (core::mem::take(&mut self.x_old), core::mem::take(&mut self.u_old));
        let searched = self.search_negative_curvature((&x_old, &u_old), sigma, curvature);
        if !matches!(searched, Ok(true)) {
            copy_matrix(&mut self.data.x, &x_old);
            copy_matrix(&mut self.data.u, &u_old);
        }
        (self.x_old, self.u_old) = (x_old, u_old);
        self.prepared = false;
        searched
    }

    fn search_negative_curvature(
        &mut self,
        (x_old, u_old): (&DMatrix<f64>, &DMatrix<f64>),
        sigma: f64,
        curvature: f64,
    ) -> Result<bool, SolverError> {
        let (f0, h0) = self.merit_parts(x_old, u_old)?;
        let merit0 = f0 + sigma * h0;
        for step in trial_steps() {
            self.move_along_step(step, x_old, u_old);
            if self.simulate_guess().is_ok() {
                let (f, h) = self.merit_at_guess()?;
                if descends(f + sigma * h, merit0, step, curvature) {
                    return Ok(true);
                }
            }
        }
        Ok(false)
    }
}

/// Scales the direction `(dx, du)` to largest entry 1 and returns its
/// curvature `d'Hd` in those units; `None` for a zero or non-finite one.
fn unit_direction((dx, du): (&mut DMatrix<f64>, &mut DMatrix<f64>), curvature: f64) -> Option<f64> {
    let size = max_abs(dx.as_slice()).max(max_abs(du.as_slice()));
    if !(size > 0.0 && size.is_finite()) {
        return None;
    }
    *dx /= size;
    *du /= size;
    Some(curvature / (size * size))
}

/// The l1 merit's weight on the constraint violation for the search: the
/// line search's, and at least four times the largest QP multiplier, so
/// that a trial cannot buy its cost decrease with infeasibility.
fn escape_sigma(line_search_sigma: f64, multiplier_bound: f64) -> f64 {
    line_search_sigma.max(4.0 * multiplier_bound)
}

/// The steps along the direction a search tries, longest first: `1, 1/2,
/// ..` down to [`LEAST_STEP`] forwards, then the same backwards.
fn trial_steps() -> impl Iterator<Item = f64> {
    let halvings = || core::iter::successors(Some(1.0_f64), |a| Some(0.5 * a)).take_while(|&a| a >= LEAST_STEP);
    halvings().chain(halvings().map(|a| -a))
}

/// Whether a trial `step` lowered the merit from `merit0` by at least half
/// the second-order prediction `step^2 d'Hd` (`curvature` negative; the
/// cost changes by about `step^2 d'Hd`, twice the QP's half of it).
fn descends(merit: f64, merit0: f64, step: f64, curvature: f64) -> bool {
    merit.is_finite() && merit <= merit0 + 0.5 * step * step * curvature
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_search_needs_an_indefinite_hessian_near_a_first_order_point_or_a_stall() {
        let (indefinite, definite) = (Some(SecondOrder::Indefinite), Some(SecondOrder::PositiveDefinite));
        let mut s = Searches::default();
        assert!(!s.search_now((true, 1.0), definite) && !s.search_now((true, 1.0), None));
        assert!(s.search_now((true, 1.0), indefinite));
        // Far from one: only once the measure has fallen by less than half
        // over STALLED_AFTER indefinite preparations.
        for m in [8.0, 4.0, 2.0, 1.0, 0.5, 0.25] {
            assert!(!s.search_now((false, m), indefinite), "progress at {m}");
        }
        for m in [0.2, 0.2, 0.2, 0.2] {
            assert!(!s.search_now((false, m), indefinite));
        }
        assert!(s.search_now((false, 0.2), indefinite), "no progress over the window");
        // Halved over the window exactly: progress still.
        let mut halving = Searches::default();
        for m in [0.4, 1.0, 1.0, 1.0, 1.0] {
            assert!(!halving.search_now((false, m), indefinite));
        }
        assert!(!halving.search_now((false, 0.2), indefinite), "halved: not stalled");
        // A convex preparation restarts the count.
        for _ in 0..STALLED_AFTER {
            assert!(!s.search_now((false, 0.2), indefinite));
        }
        assert!(!s.search_now((false, 0.2), definite));
        assert!(!s.search_now((false, 0.2), indefinite));
        // At most MAX_ATTEMPTS searches a solve.
        assert!(s.search_now((true, 1e-4), indefinite));
        assert!(!s.search_now((true, 1e-4), indefinite));
        assert_eq!(s.attempts, MAX_ATTEMPTS);
    }

    #[test]
    fn a_direction_is_scaled_to_largest_entry_one_and_its_curvature_with_it() {
        let mut dx = DMatrix::from_row_slice(2, 2, &[0.5, -4.0, 1.0, 2.0]);
        let mut du = DMatrix::from_row_slice(1, 2, &[3.0, -1.0]);
        assert_eq!(unit_direction((&mut dx, &mut du), -8.0), Some(-0.5));
        assert_eq!(dx.as_slice(), [0.125, 0.25, -1.0, 0.5]);
        assert_eq!(du.as_slice(), [0.75, -0.25]);
        // The largest entry in the controls.
        let (mut dx, mut du) = (DMatrix::from_element(2, 1, 1.0), DMatrix::from_element(1, 1, -2.0));
        assert_eq!(unit_direction((&mut dx, &mut du), -2.0), Some(-0.5));
        assert_eq!((dx.as_slice(), du.as_slice()), ([0.5, 0.5].as_slice(), [-1.0].as_slice()));
        for bad in [0.0, f64::NAN, f64::INFINITY] {
            let (mut dx, mut du) = (DMatrix::from_element(2, 1, bad), DMatrix::from_element(1, 1, 0.0));
            assert_eq!(unit_direction((&mut dx, &mut du), -1.0), None, "{bad}");
        }
    }

    #[test]
    fn the_search_tries_halving_steps_forwards_then_backwards() {
        let mut steps = trial_steps();
        let mut want = vec![];
        for sign in [1.0, -1.0] {
            want.extend((0..=10).map(|k| sign / f64::from(1 << k)));
        }
        assert_eq!(LEAST_STEP, 1.0 / 1024.0);
        assert!(steps.by_ref().eq(want.iter().copied()));
        assert_eq!(steps.next(), None);
    }

    #[test]
    fn a_trial_descends_by_half_the_second_order_prediction() {
        // merit0 10, step 0.5, curvature -8: the prediction is -2, half of it -1.
        assert!(descends(9.0, 10.0, 0.5, -8.0));
        assert!(descends(8.5, 10.0, -0.5, -8.0));
        assert!(!descends(9.0 + 1e-12, 10.0, 0.5, -8.0));
        assert!(!descends(9.5, 10.0, -0.5, -8.0));
        assert!(!descends(f64::NAN, 10.0, 0.5, -8.0) && !descends(f64::NEG_INFINITY, 10.0, 0.5, -8.0));
        assert_eq!(escape_sigma(3.0, 0.5), 3.0);
        assert_eq!(escape_sigma(1.0, 0.5), 2.0);
    }

    #[test]
    fn near_is_the_tolerances_loosened_by_near() {
        let tol = KktTolerances { stationarity: 1e-8, equality: 2e-8, inequality: 3e-8, complementarity: 4e-8 };
        let near = near(&tol);
        let got = [near.stationarity, near.equality, near.inequality, near.complementarity];
        for (g, t) in got.iter().zip([1e-8, 2e-8, 3e-8, 4e-8]) {
            assert!((g / t - NEAR).abs() < 1e-9 * NEAR, "{g} from {t}");
        }
    }
}
