//! The filter line search of `solve` (`Globalization::FilterLineSearch`),
//! after Wächter and Biegler's (IPOPT's): a trial point along the QP step
//! is taken where it reduces the infeasibility or the cost enough against
//! the current point and is not dominated by a point the filter keeps,
//! with an Armijo condition on the cost where the step is cost-driven.
//! Unlike the l1 merit it needs no penalty weight, so a step that trades a
//! little feasibility for much cost (or the reverse) is not refused far
//! from a solution.

use super::RtiSolver;
use crate::error::SolverError;
#[allow(unused_imports, reason = "the float methods of `libm`, used only without std")]
use crate::math::Float as _;
use crate::model::OcpModel;
use nalgebra::DMatrix;

/// The filter's margins: the sufficient decrease of infeasibility and cost.
const GAMMA_THETA: f64 = 1e-5;
const GAMMA_PHI: f64 = 1e-5;
/// The switching condition `alpha (-slope)^S_PHI > DELTA theta^S_THETA`.
const DELTA: f64 = 1.0;
const S_THETA: f64 = 1.1;
const S_PHI: f64 = 2.3;
/// Armijo's fraction of the cost's predicted decrease.
const ETA: f64 = 1e-4;
/// The shortest step tried; it is taken (and the filter augmented) if no
/// longer one is accepted.
const LEAST_STEP: f64 = 1.0 / 1024.0;
/// The pairs the filter keeps: where it is full the one of least
/// infeasibility gives way (it constrains the fewest trial points).
pub(super) const FILTER_CAPACITY: usize = 64;

/// The filter: pairs `(theta, phi)` of infeasibility and cost that a trial
/// point must not be dominated by, and the bound on the infeasibility.
pub(super) struct Filter {
    pairs: [(f64, f64); FILTER_CAPACITY],
    len: usize,
    theta_max: f64,
    theta_min: f64,
}

impl Filter {
    pub(super) fn new() -> Self {
        Filter { pairs: [(0.0, 0.0); FILTER_CAPACITY], len: 0, theta_max: f64::INFINITY, theta_min: 0.0 }
    }

    /// Empties the filter for a solve that starts at infeasibility `theta0`.
    pub(super) fn reset(&mut self, theta0: f64) {
        self.len = 0;
        self.theta_max = 1e4 * theta0.max(1.0);
        self.theta_min = 1e-4 * theta0.max(1.0);
    }

    /// Whether `(theta, phi)` is refused: beyond the bound on the
    /// infeasibility, or no better than a kept pair in both.
    fn refuses(&self, theta: f64, phi: f64) -> bool {
        theta > self.theta_max || self.pairs[..self.len].iter().any(|&(t, p)| theta >= t && phi >= p)
    }

    /// Adds the pair of a point left by an infeasibility-driven step, with
    /// the margins, and drops the pairs it dominates.
    fn augment(&mut self, theta: f64, phi: f64) {
        let (t, p) = ((1.0 - GAMMA_THETA) * theta, phi - GAMMA_PHI * theta);
        let mut kept = 0;
        for i in 0..self.len {
            let (ti, pi) = self.pairs[i];
            if !(ti >= t && pi >= p) {
                self.pairs[kept] = (ti, pi);
                kept += 1;
            }
        }
        self.len = kept;
        if self.len == FILTER_CAPACITY {
            let least = (0..self.len).min_by(|&a, &b| self.pairs[a].0.total_cmp(&self.pairs[b].0)).unwrap_or(0);
            self.pairs[least] = self.pairs[self.len - 1];
            self.len -= 1;
        }
        self.pairs[self.len] = (t, p);
        self.len += 1;
    }
}

/// How a trial point along the step fares against the current point
/// `(theta0, phi0)` with the cost's directional derivative `slope`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Trial {
    Refused,
    /// Accepted for the cost's decrease (Armijo): the filter stays.
    CostStep,
    /// Accepted for a sufficient decrease of either: the filter grows.
    FeasibilityStep,
}

fn judge(filter: &Filter, (theta0, phi0, slope): (f64, f64, f64), alpha: f64, (theta, phi): (f64, f64)) -> Trial {
    if !(theta.is_finite() && phi.is_finite()) || filter.refuses(theta, phi) {
        return Trial::Refused;
    }
    // The comparisons allow the cost's rounding, as IPOPT's do.
    let rounding = 10.0 * f64::EPSILON * phi0.abs();
    let switching = slope < 0.0 && alpha * (-slope).powf(S_PHI) > DELTA * theta0.powf(S_THETA);
    if switching && theta0 <= filter.theta_min {
        return if phi <= phi0 + ETA * alpha * slope + rounding { Trial::CostStep } else { Trial::Refused };
    }
    if theta <= (1.0 - GAMMA_THETA) * theta0 || phi <= phi0 - GAMMA_PHI * theta0 + rounding {
        Trial::FeasibilityStep
    } else {
        Trial::Refused
    }
}

impl<M: OcpModel> RtiSolver<M> {
    /// After a full QP step from `(x_old, u_old)` to `(x, u)`: backtracks
    /// along it until the filter accepts the trial point, and leaves the
    /// accepted point in `(x, u)`.
    pub(super) fn filter_backtrack(&mut self, first: bool) -> Result<(), SolverError> {
        self.along_step(|s, x_old, u_old| s.filter_search(x_old, u_old, first))
    }

    /// The backtracking itself; returns the step's length.
    fn filter_search(&mut self, x_old: &DMatrix<f64>, u_old: &DMatrix<f64>, first: bool) -> Result<f64, SolverError> {
        let (phi0, theta0) = self.merit_parts(x_old, u_old)?;
        if first {
            self.filter.reset(theta0);
        }
        let slope = self.cost_slope();
        let mut alpha = 1.0;
        loop {
            let (phi, theta) = self.merit_at_guess()?;
            let trial = judge(&self.filter, (theta0, phi0, slope), alpha, (theta, phi));
            if trial == Trial::FeasibilityStep || (trial == Trial::Refused && alpha <= LEAST_STEP) {
                self.filter.augment(theta0, phi0);
            }
            if trial != Trial::Refused || alpha <= LEAST_STEP {
                return Ok(alpha);
            }
            alpha *= 0.5;
            self.move_along_step(alpha, x_old, u_old);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dominated_point_is_refused_and_a_better_one_taken() {
        let mut f = Filter::new();
        f.reset(1.0);
        f.augment(1.0, 10.0);
        // Worse in both than the kept pair (with its margins): refused.
        assert!(f.refuses(1.0, 10.0));
        // Better infeasibility, worse cost: kept apart from the pair.
        assert!(!f.refuses(0.5, 11.0));
        // A step that halves the infeasibility with a cost rise is taken.
        assert_eq!(judge(&f, (1.0, 10.0, -1.0), 1.0, (0.5, 10.5)), Trial::FeasibilityStep);
        // Neither better: refused.
        assert_eq!(judge(&f, (1.0, 10.0, -1.0), 1.0, (1.0, 10.5)), Trial::Refused);
        // Beyond the infeasibility bound: refused whatever the cost.
        assert!(f.refuses(2e4, -1e9));
    }

    #[test]
    fn a_cost_driven_step_near_feasibility_needs_armijo() {
        let mut f = Filter::new();
        f.reset(0.0);
        let current = (1e-12, 5.0, -1.0);
        assert_eq!(judge(&f, current, 1.0, (1e-12, 4.0)), Trial::CostStep);
        // The cost decreases, but by less than Armijo's fraction.
        assert_eq!(judge(&f, current, 1.0, (1e-12, 5.0 - 1e-6)), Trial::Refused);
    }

    #[test]
    fn a_full_filter_drops_its_least_infeasible_pair() {
        let mut f = Filter::new();
        f.reset(1.0);
        for i in 0..FILTER_CAPACITY + 3 {
            // Each pair trades infeasibility for cost: none dominates another.
            f.augment(1.0 + i as f64, 100.0 - i as f64);
        }
        assert_eq!(f.len, FILTER_CAPACITY);
        assert!(f.pairs[..f.len].iter().all(|&(t, _)| t > 3.0));
    }

    #[test]
    fn the_bounds_follow_the_first_infeasibility() {
        // theta_max = 1e4 max(theta0, 1), theta_min = 1e-4 max(theta0, 1).
        let mut f = Filter::new();
        f.reset(100.0);
        assert!(!f.refuses(5e5, 0.0) && f.refuses(2e6, 0.0));
        // Below theta_min (1e-2) a cost-driven step needs Armijo: a step that
        // halves the infeasibility but raises the cost is refused.
        assert_eq!(judge(&f, (5e-3, 10.0, -10.0), 1.0, (2.5e-3, 11.0)), Trial::Refused);
        // Above it the same trade is a feasibility step.
        f.reset(1.0);
        assert_eq!(judge(&f, (0.5, 10.0, -10.0), 1.0, (0.25, 11.0)), Trial::FeasibilityStep);
    }

    #[test]
    fn a_kept_pair_carries_both_margins() {
        let mut f = Filter::new();
        f.reset(1.0);
        f.augment(2.0, 10.0);
        // Kept as ((1 - 1e-5) 2, 10 - 1e-5 2): a point between the cost and
        // the cost less its margin is still refused.
        assert!(f.refuses(2.0, 10.0 - 1e-5));
        assert!(!f.refuses(2.0, 10.0 - 3e-5));
    }

    #[test]
    fn a_new_pair_drops_only_the_pairs_it_dominates() {
        let mut f = Filter::new();
        f.reset(1.0);
        f.augment(5.0, 1.0);
        // Less infeasible but costlier: both pairs stay.
        f.augment(1.0, 10.0);
        assert_eq!(f.len, 2);
        assert!(f.refuses(6.0, 2.0), "the first pair must still refuse what it dominates");
        // Better in both than the first: it goes.
        f.augment(4.0, 0.5);
        assert_eq!(f.len, 2);
    }

    #[test]
    fn a_trial_point_that_is_not_finite_is_refused() {
        let mut f = Filter::new();
        f.reset(1.0);
        assert_eq!(judge(&f, (0.5, 10.0, -1.0), 1.0, (f64::NAN, 0.0)), Trial::Refused);
        assert_eq!(judge(&f, (0.5, 10.0, -1.0), 1.0, (0.1, f64::NAN)), Trial::Refused);
    }

    #[test]
    fn the_sufficient_decreases_are_ipopts() {
        let mut f = Filter::new();
        f.reset(1.0);
        // Feasibility-driven (theta0 = 0.5 above theta_min): the
        // infeasibility must fall by its margin 1e-5 theta0, or the cost by 1e-5 theta0.
        let current = (0.5, 10.0, -1e-3);
        assert_eq!(judge(&f, current, 1.0, (0.5 * (1.0 - 0.5e-5), 10.0)), Trial::Refused);
        assert_eq!(judge(&f, current, 1.0, (0.5 * (1.0 - 2e-5), 10.0)), Trial::FeasibilityStep);
        assert_eq!(judge(&f, current, 1.0, (0.5, 10.0 - 0.25e-5)), Trial::Refused);
        assert_eq!(judge(&f, current, 1.0, (0.5, 10.0 - 1e-5)), Trial::FeasibilityStep);
        // Cost-driven (theta0 below theta_min): Armijo's 1e-4 alpha slope.
        let current = (1e-9, 10.0, -2.0);
        assert_eq!(judge(&f, current, 0.5, (1e-9, 10.0 - 0.5e-4)), Trial::Refused);
        assert_eq!(judge(&f, current, 0.5, (1e-9, 10.0 - 2e-4)), Trial::CostStep);
    }
}
