//! S5, Chapter 3: point stabilization of the unicycle without terminal
//! cost or constraints, quartic running cost (3.5) against the quadratic one.

pub mod horizon_search;
pub mod maneuvers;
pub mod stabilizing_horizon;

use crate::models::unicycle::s5_weights;
use crate::models::{UnicycleQuadratic, UnicycleQuartic};
use ocp_runtime::{OcpModel, RtiSolver, SolverError};

/// Which running cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cost {
    /// (3.5): `q1 x^4 + q2 y^2 + q3 theta^4 + r1 v^4 + r2 w^4`.
    Quartic,
    /// `x' diag(q1, q2, q3) x + u' diag(r1, r2) u`.
    Quadratic,
}

pub use super::StepMode;

/// One closed-loop run.
#[derive(Clone, Debug)]
pub struct S5Config {
    /// Running cost.
    pub cost: Cost,
    /// Horizon `N`.
    pub horizon: usize,
    /// Initial state.
    pub x0: [f64; 3],
    /// Closed-loop steps.
    pub steps: usize,
    /// How each step is solved.
    pub mode: StepMode,
    /// KKT tolerance of a converged step.
    pub kkt_tolerance: f64,
    /// Iteration bound of a converged step.
    pub max_iterations: usize,
    /// Divide the weights by `l*(x(n))` before each step (and multiply the
    /// value back), so that the KKT tolerance is relative to the size of
    /// the problem: the minimizer is the same, but near the origin an
    /// absolute tolerance accepts a guess that is far from it.
    pub relative_tolerance: bool,
}

impl S5Config {
    /// Fig. 3.7 / 3.8: `x0 = (0, 0.1, 0)`, `N = 37`.
    pub fn figure_3_7(cost: Cost) -> Self {
        S5Config {
            cost,
            horizon: 37,
            x0: [0.0, 0.1, 0.0],
            steps: 120,
            mode: StepMode::Converged,
            kkt_tolerance: 1e-8,
            max_iterations: 100,
            relative_tolerance: false,
        }
    }
}

/// What a run produced, one entry per closed-loop step.
#[derive(Clone, Debug, Default)]
pub struct S5Result {
    /// `x(n)`, including the final state (`steps + 1` entries).
    pub states: Vec<[f64; 3]>,
    /// `u(n)`.
    pub controls: Vec<[f64; 2]>,
    /// `V_N(x(n))`: the optimal value at each step.
    pub values: Vec<f64>,
    /// KKT value of the last iteration of each step.
    pub kkt: Vec<f64>,
    /// Gauss-Newton iterations per step.
    pub iterations: Vec<usize>,
    /// Whether each step met the KKT tolerance (always true for RTI).
    pub converged: Vec<bool>,
}

impl S5Result {
    /// Distance of the final position (and orientation) from the origin.
    pub fn final_distance(&self) -> f64 {
        let x = self.states.last().copied().unwrap_or_default();
        (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt()
    }

    /// Whether `V` never increased by more than `tol` (relative) from step to step.
    pub fn value_decreasing(&self, tol: f64) -> bool {
        self.values.windows(2).all(|w| w[1] <= w[0] * (1.0 + tol) + 1e-14)
    }
}

fn configure<M: OcpModel>(c: &S5Config) -> Result<RtiSolver<M>, SolverError> {
    let settings = c.mode.settings(c.horizon, c.kkt_tolerance, c.max_iterations);
    let mut s = RtiSolver::<M>::new(settings)?;
    s.set_weights_diagonal(&s5_weights())?;
    Ok(s)
}

/// Runs one closed loop. The plant is the exact discrete model (3.2).
/// The quartic problem's first guess is the quadratic problem's solution.
pub fn run(c: &S5Config) -> Result<S5Result, SolverError> {
    match c.cost {
        Cost::Quartic => run_with::<UnicycleQuartic>(c, true),
        Cost::Quadratic => run_with::<UnicycleQuadratic>(c, false),
    }
}

/// `V_N(x0) / l*(x0)` for each of `horizons`, with `c`'s cost and start.
///
/// The problem is not convex, and from the first guess of [`run`] the
/// solver can stop at a worse local minimum for one horizon than for its
/// neighbours (standing still, `V_N = N l*`, where a longer horizon's
/// solution costs less). So each horizon is also solved from the best
/// solution of the next longer one, truncated, and of the next shorter
/// one, extended by standing still, and the lowest value is kept:
/// `V_N <= V_{N+1}` then holds as it must. Each solve has the weights
/// divided by `l*(x0)` and the KKT tolerance `c.kkt_tolerance`.
pub fn scaled_open_loop_values(c: &S5Config, horizons: &[usize]) -> Result<Vec<(usize, f64)>, SolverError> {
    match c.cost {
        Cost::Quartic => scaled_values_with::<UnicycleQuartic>(c, horizons, true),
        Cost::Quadratic => scaled_values_with::<UnicycleQuadratic>(c, horizons, false),
    }
}

/// A solution: its value, states `x_0..=x_N` and controls `u_0..u_N`.
type Solution = (f64, Vec<[f64; 3]>, Vec<[f64; 2]>);

fn scaled_values_with<M: OcpModel>(c: &S5Config, horizons: &[usize], warm_from_quadratic: bool) -> Result<Vec<(usize, f64)>, SolverError> {
    let mut sorted = horizons.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let mut best = sorted.iter().map(|&n| solve_scaled::<M>(c, n, None, warm_from_quadratic)).collect::<Result<Vec<_>, _>>()?;
    for i in (0..sorted.len().saturating_sub(1)).rev() {
        let longer = best[i + 1].clone();
        keep_lower(&mut best[i], solve_scaled::<M>(c, sorted[i], Some(&longer), false)?);
    }
    for i in 1..sorted.len() {
        let shorter = best[i - 1].clone();
        keep_lower(&mut best[i], solve_scaled::<M>(c, sorted[i], Some(&shorter), false)?);
    }
    Ok(sorted.into_iter().zip(best).map(|(n, b)| (n, b.0)).collect())
}

fn keep_lower(best: &mut Solution, candidate: Solution) {
    if candidate.0 < best.0 {
        *best = candidate;
    }
}

/// Solves horizon `n` from `guess` (cut to `n` stages, or continued by
/// standing still: `u = 0` keeps the state), or from [`first_guess`].
fn solve_scaled<M: OcpModel>(c: &S5Config, n: usize, guess: Option<&Solution>, warm_from_quadratic: bool) -> Result<Solution, SolverError> {
    let cn = S5Config { horizon: n, ..c.clone() };
    let mut s = match guess {
        None => first_guess::<M>(&cn, warm_from_quadratic)?,
        Some((_, xs, us)) => {
            let mut s = configure::<M>(&cn)?;
            let last = xs.last().copied().unwrap_or(c.x0);
            for k in 0..=n {
                s.set_state_guess(k, xs.get(k).unwrap_or(&last))?;
            }
            for k in 0..n {
                s.set_control_guess(k, us.get(k).unwrap_or(&[0.0, 0.0]))?;
            }
            s
        }
    };
    s.set_weights_diagonal(&s5_weights().map(|w| w / smallest_running_cost(c.cost, c.x0)))?;
    s.solve(&c.x0)?;
    let xs = (0..=n).map(|k| s.state(k).map(|x| [x[0], x[1], x[2]])).collect::<Result<_, _>>()?;
    let us = (0..n).map(|k| s.control_at(k).map(|u| [u[0], u[1]])).collect::<Result<_, _>>()?;
    Ok((s.objective()?, xs, us))
}

/// `l*(x0) = min_u l(x0, u)`, attained at `u = 0` by both costs:
/// `q1 x^4 + q2 y^2 + q3 theta^4` or `q1 x^2 + q2 y^2 + q3 theta^2`.
pub fn smallest_running_cost(cost: Cost, x0: [f64; 3]) -> f64 {
    let w = s5_weights();
    let p = if cost == Cost::Quartic { 4 } else { 2 };
    w[0] * x0[0].powi(p) + w[1] * x0[1].powi(2) + w[2] * x0[2].powi(p)
}

fn first_guess<M: OcpModel>(c: &S5Config, warm_from_quadratic: bool) -> Result<RtiSolver<M>, SolverError> {
    let mut s = configure::<M>(c)?;
    // (0, y, 0) with zero controls is a stationary point of both problems
    // (no first-order effect of v or w on y): start every guess off it.
    let nudge = [1e-3, 1e-3];
    s.initialize_by_simulation(&c.x0, &nudge)?;
    if warm_from_quadratic {
        let mut q = configure::<UnicycleQuadratic>(c)?;
        q.initialize_by_simulation(&c.x0, &nudge)?;
        q.solve(&c.x0)?;
        // The quartic Gauss-Newton model is also flat where states and
        // controls vanish (every residual Jacobian is zero there).
        for k in 0..c.horizon {
            let u = q.control_at(k)?;
            s.set_control_guess(k, &[u[0] + nudge[0], u[1] + nudge[1]])?;
        }
        for k in 0..=c.horizon {
            s.set_state_guess(k, q.state(k)?)?;
        }
    }
    Ok(s)
}

fn run_with<M: OcpModel>(c: &S5Config, warm_from_quadratic: bool) -> Result<S5Result, SolverError> {
    let mut s = first_guess::<M>(c, warm_from_quadratic)?;
    let mut out = S5Result::default();
    let mut x = c.x0;
    out.states.push(x);
    let weights = s5_weights();
    for _ in 0..c.steps {
        let scale = if c.relative_tolerance { smallest_running_cost(c.cost, x).max(f64::MIN_POSITIVE) } else { 1.0 };
        if c.relative_tolerance {
            s.set_weights_diagonal(&weights.map(|w| w / scale))?;
        }
        let (kkt, iters) = match c.mode {
            StepMode::Converged => {
                let r = s.solve(&x)?;
                (r.last.kkt, r.iterations)
            }
            StepMode::Rti => {
                s.prepare()?;
                let r = s.feedback(&x)?;
                (r.kkt, 1)
            }
        };
        out.values.push(s.objective()? * scale);
        out.kkt.push(kkt);
        out.iterations.push(iters);
        out.converged.push(c.mode == StepMode::Rti || kkt < c.kkt_tolerance);
        let u = [s.control()[0], s.control()[1]];
        let mut next = [0.0; 3];
        M::dynamics(&x, &u, &[], &mut next)?;
        out.controls.push(u);
        x = next;
        out.states.push(x);
        s.shift();
    }
    Ok(out)
}

/// Fig. 3.10: 8 starts on the circle of radius 1.9 (`N = 7`, `V` must reach
/// 1e-9) and 5 on the circle of radius 0.1 (`N = 15`, 1e-11). The thesis
/// does not list the points; fixed here: start `i` at polar angle `i pi/4`
/// with orientation `i pi/4` (`i = 0..8` on the large circle, `i = 0..5`
/// on the small one).
pub fn figure_3_10_starts() -> Vec<(S5Config, f64)> {
    let mut out = Vec::new();
    for (radius, count, horizon, target) in [(1.9, 8, 7, 1e-9), (0.1, 5, 15, 1e-11)] {
        for i in 0..count {
            let a = i as f64 * std::f64::consts::FRAC_PI_4;
            let mut c = S5Config::figure_3_7(Cost::Quartic);
            c.x0 = [radius * a.cos(), radius * a.sin(), a];
            c.horizon = horizon;
            c.steps = 160;
            out.push((c, target));
        }
    }
    out
}
