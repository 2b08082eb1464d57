//! S6, Chapter 4: model predictive path following (MPFC) without terminal
//! constraints or costs, from the six starts of Fig. 4.4.

pub mod growth_bound;

use super::StepMode;
use crate::models::path_following::{path_point, s6_weights, EPSILON, HORIZON};
use crate::models::{PathFollowing, PathFollowingOnPath};
use ocp_runtime::{OcpModel, RtiSolver, SolverError};

/// The path's end point `z^r` (4.8).
pub fn path_end() -> [f64; 4] {
    let p = path_point(0.0);
    [p[0], p[1], p[2], 0.0]
}

/// `lambda_0 = argmin_{lambda in [-20, -eps]} |x0 - p(lambda)|`, as in the
/// thesis: a grid of step 1e-3, then golden-section refinement around the
/// best grid point (the distance is smooth but not unimodal on the interval).
pub fn initial_path_parameter(x0: &[f64; 3]) -> f64 {
    let dist = |l: f64| {
        let p = path_point(l);
        (0..3).map(|i| (x0[i] - p[i]).powi(2)).sum::<f64>()
    };
    let (lo, hi) = (-20.0, -EPSILON);
    let steps = ((hi - lo) / 1e-3) as usize;
    let grid = |i: usize| lo + (hi - lo) * i as f64 / steps as f64;
    let best = (0..=steps).min_by(|&a, &b| dist(grid(a)).total_cmp(&dist(grid(b)))).unwrap_or(0);
    let (mut a, mut b) = (grid(best.saturating_sub(1)), grid((best + 1).min(steps)));
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..60 {
        let (c, d) = (b - phi * (b - a), a + phi * (b - a));
        if dist(c) < dist(d) {
            b = d;
        } else {
            a = c;
        }
    }
    (a + b) / 2.0
}

/// One closed-loop run.
#[derive(Clone, Debug)]
pub struct S6Config {
    /// The robot's initial posture `(x, y, theta)`; `lambda_0` follows from it.
    pub x0: [f64; 3],
    /// How each step is solved.
    pub mode: StepMode,
    /// Stop once `V_T(z) <= value_target` (the thesis: 1e-6).
    pub value_target: f64,
    /// Give up after this many steps.
    pub max_steps: usize,
    /// KKT tolerance of a converged step.
    pub kkt_tolerance: f64,
    /// Iteration bound of a converged step.
    pub max_iterations: usize,
    /// Prediction horizon `N` (`T = N delta`).
    pub horizon: usize,
    /// Impose the on-path part of `Z_eps` ([`PathFollowingOnPath`]); with
    /// `false`, only its spatial hull ([`PathFollowing`]).
    pub on_path: bool,
}

impl S6Config {
    /// The thesis's settings from `x0`: converged steps, `V <= 1e-6`,
    /// `T = 7.5` s and all of `Z_eps` (its on-path part within 1 mm).
    pub fn new(x0: [f64; 3]) -> Self {
        S6Config {
            x0,
            mode: StepMode::Converged,
            value_target: 1e-6,
            max_steps: 600,
            kkt_tolerance: 1e-8,
            max_iterations: 100,
            horizon: HORIZON,
            on_path: true,
        }
    }
}

/// The six starts of Fig. 4.4. The thesis gives `(-20, 0, 0)` and
/// `(-4, -0.7, 0)`; the other four are ours, spread over `X_eps`, with
/// headings along, across and obliquely against the path.
pub fn figure_4_4_starts() -> [[f64; 3]; 6] {
    use std::f64::consts::FRAC_PI_2;
    let back = -3.0 * std::f64::consts::FRAC_PI_4;
    [[-20.0, 0.0, 0.0], [-4.0, -0.7, 0.0], [-16.0, 0.8, FRAC_PI_2], [-12.0, -0.9, 0.0], [-8.0, 0.9, -FRAC_PI_2], [-14.0, -0.5, back]]
}

/// A start beyond Fig. 4.4, facing against the path: the optimal solution
/// drives backwards along the path and turns at its end, where the quadratic
/// cost (4.9) stalls a few micrometres off the path (Chapter 3's effect):
/// `V` levels out near 1.4e-6, above the thesis's stopping value.
pub const AGAINST_THE_PATH: [f64; 3] = [-10.0, 0.5, std::f64::consts::PI];

/// What a run produced, one entry per closed-loop step.
#[derive(Clone, Debug, Default)]
pub struct S6Result {
    /// `z(n) = (x, y, theta, lambda)`, including the final state.
    pub states: Vec<[f64; 4]>,
    /// `w(n) = (v, w, g)`.
    pub controls: Vec<[f64; 3]>,
    /// `V_T(z(n))`, the optimal value at each step.
    pub values: Vec<f64>,
    /// KKT value of each step's last iteration.
    pub kkt: Vec<f64>,
    /// Gauss-Newton iterations per step.
    pub iterations: Vec<usize>,
    /// Largest slack of the `Z_eps` rows in each step's solution.
    pub max_slack: Vec<f64>,
    /// Steps whose last QP failed (the previous solution's control was applied).
    pub qp_failures: usize,
    /// Whether `V` reached the target.
    pub reached_target: bool,
}

impl S6Result {
    /// Distance of the final augmented state from the path's end `z^r`.
    pub fn final_distance(&self) -> f64 {
        let z = self.states.last().copied().unwrap_or_default();
        let r = path_end();
        (0..4).map(|i| (z[i] - r[i]).powi(2)).sum::<f64>().sqrt()
    }

    /// Whether `V` decreased strictly at every step.
    pub fn value_strictly_decreasing(&self) -> bool {
        self.values.windows(2).all(|w| w[1] < w[0])
    }

    /// The smallest relative decrease `1 - V(n+1)/V(n)` along the loop.
    pub fn worst_relative_decrease(&self) -> f64 {
        self.values.windows(2).map(|w| 1.0 - w[1] / w[0]).fold(f64::INFINITY, f64::min)
    }

    /// Whether `lambda` never decreased (Problem 4.1, part 2).
    pub fn lambda_monotone(&self) -> bool {
        self.states.windows(2).all(|w| w[1][3] >= w[0][3] - 1e-12)
    }

    /// The largest distance `|x - p(lambda)|` over the steps with `lambda > -eps`.
    pub fn worst_path_error_near_end(&self) -> f64 {
        self.states
            .iter()
            .filter(|z| z[3] > -EPSILON)
            .map(|z| {
                let p = path_point(z[3]);
                (0..3).map(|i| (z[i] - p[i]).powi(2)).sum::<f64>().sqrt()
            })
            .fold(0.0, f64::max)
    }
}

/// Runs one closed loop on the nominal plant (the model's own RK4 step, as
/// the thesis's nominal case). `lambda` is the controller's virtual state:
/// each step starts from its predicted value.
pub fn run(c: &S6Config) -> Result<S6Result, SolverError> {
    if c.on_path {
        run_with::<PathFollowingOnPath>(c)
    } else {
        run_with::<PathFollowing>(c)
    }
}

/// [`run`] for another declaration of the same problem (four states, three
/// controls, the residual rows of (4.9)): to compare treatments of `Z_eps`.
pub fn run_with<M: OcpModel>(c: &S6Config) -> Result<S6Result, SolverError> {
    let settings = c.mode.settings(c.horizon, c.kkt_tolerance, c.max_iterations);
    let mut s = RtiSolver::<M>::new(settings)?;
    s.set_weights_diagonal(&s6_weights())?;
    let mut z = [c.x0[0], c.x0[1], c.x0[2], initial_path_parameter(&c.x0)];
    s.initialize_by_simulation(&z, &[0.0; 3])?;
    let mut out = S6Result::default();
    out.states.push(z);
    for _ in 0..c.max_steps {
        let (report, iters) = match c.mode {
            StepMode::Converged => {
                let r = s.solve(&z)?;
                (r.last, r.iterations)
            }
            StepMode::Rti => {
                s.prepare()?;
                (s.feedback(&z)?, 1)
            }
        };
        let value = s.objective()?;
        out.values.push(value);
        out.kkt.push(report.kkt);
        out.iterations.push(iters);
        out.max_slack.push(report.max_slack);
        out.qp_failures += !report.step_taken as usize;
        if value <= c.value_target {
            out.reached_target = true;
            break;
        }
        let w = [s.control()[0], s.control()[1], s.control()[2]];
        let mut next = [0.0; 4];
        M::dynamics(&z, &w, &[], &mut next)?;
        out.controls.push(w);
        z = next;
        out.states.push(z);
        s.shift();
    }
    Ok(out)
}

/// The shortest of `horizons` (in samples, ascending) at which the closed
/// loop from every start reaches `V_T <= 1e-6` with `V_T` strictly
/// decreasing: the numerical counterpart of `T^`. `None` if none does.
pub fn shortest_decreasing_horizon(
    starts: &[[f64; 3]],
    on_path: bool,
    horizons: impl IntoIterator<Item = usize>,
) -> Result<Option<usize>, SolverError> {
    for n in horizons {
        let mut all = true;
        for x0 in starts {
            let r = run(&S6Config { horizon: n, on_path, ..S6Config::new(*x0) })?;
            if !(r.reached_target && r.value_strictly_decreasing()) {
                all = false;
                break;
            }
        }
        if all {
            return Ok(Some(n));
        }
    }
    Ok(None)
}
