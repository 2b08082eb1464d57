//! S7, Chapter 5: occupancy-grid distributed MPC of four unicycles
//! (Algorithm 5.1 with the differential communication of Algorithms 5.2-5.3).
//!
//! Each robot has its own solver and its own view of the others: the cells
//! it assembled from the messages in its inbox. The robots solve in the
//! fixed priority order `1, 2, 3, 4`; robot `i` at time `n` therefore knows
//! the predictions of robots `1..i` made at `n` and those of `i+1..P` made
//! at `n - 1`, whose last time stamp is `n - 1 + N`: for stage `N` it
//! assumes they stay in their last predicted cell.

pub mod comm;
pub mod grid;

use super::StepMode;
use crate::models::grid_robot::{stage_parameters, DELTA, OTHERS, S7_WEIGHTS};
use crate::models::GridRobot;
use comm::{Network, Receiver, Sender, Tuple};
use grid::{inflated_side, min_cell_width, Grid};
use ocp_runtime::{OcpModel, RtiSolver, SolverError};

/// Number of robots `P`.
pub const ROBOTS: usize = OTHERS + 1;
/// Half the side of `X = [-6, 6]^2 x R`.
pub const HALF_SIDE: f64 = 6.0;
/// Minimum distance `d_min` between robots.
pub const D_MIN: f64 = 0.5;
/// Speed bound `v_bar`.
pub const V_MAX: f64 = 1.0;
/// Table 5.1: initial states.
pub const STARTS: [[f64; 3]; ROBOTS] = {
    use std::f64::consts::FRAC_PI_4 as Q;
    [[4.5, 4.5, -3.0 * Q], [-4.5, 4.5, -Q], [4.5, -4.5, 3.0 * Q], [-4.5, -4.5, Q]]
};
/// Table 5.1: references.
pub const TARGETS: [[f64; 3]; ROBOTS] = {
    use std::f64::consts::PI;
    [[-4.5, -4.5, PI], [4.5, -4.5, 0.0], [-4.5, 4.5, PI], [4.5, 4.5, 0.0]]
};

/// The numerical safety margin `epsilon` of `Psi`.
pub const PSI_EPSILON: f64 = 1e-3;

/// One closed-loop run.
#[derive(Clone, Debug)]
pub struct S7Config {
    /// Cell width `c`.
    pub cell: f64,
    /// Horizon `N`.
    pub horizon: usize,
    /// Broadcast differential updates (Algorithm 5.2) or full predictions.
    pub differential: bool,
    /// Stop when every robot is this close to its reference (5.9).
    pub tolerance: f64,
    /// Give up after this many steps.
    pub max_steps: usize,
    /// Gauss-Newton iterations per robot and step, at most (KKT tolerance 1e-8).
    /// The closed loop depends on it: the OCP is nonconvex, and with 20 or
    /// 50 the robots 2 and 3 deadlock in the centre at `c = 2`.
    pub max_iterations: usize,
}

impl S7Config {
    /// The thesis's run for cell width `c`: `N = 9`, differential updates.
    pub fn new(cell: f64) -> Self {
        S7Config { cell, horizon: 9, differential: true, tolerance: 0.01, max_steps: 200, max_iterations: 100 }
    }
}

/// What a run produced.
#[derive(Clone, Debug, Default)]
pub struct S7Result {
    /// `x_i(n)` for every robot, including the final states.
    pub states: Vec<[[f64; 3]; ROBOTS]>,
    /// `u_i(n)`.
    pub controls: Vec<[[f64; 2]; ROBOTS]>,
    /// `l_i(x_i(n), u_i(n))` (5.4).
    pub stage_costs: Vec<[f64; ROBOTS]>,
    /// Each robot's predicted positions at each step (for the snapshots).
    pub predictions: Vec<[Vec<[f64; 2]>; ROBOTS]>,
    /// Tuples broadcast at each step, over all robots.
    pub tuples_per_step: Vec<usize>,
    /// Tuples of the initial broadcast (Algorithm 5.1, line 1).
    pub initial_tuples: usize,
    /// Whether every robot met (5.9).
    pub reached: bool,
    /// Largest slack of a coupling constraint in any robot's solution.
    pub max_slack: f64,
    /// Steps at which a robot's QP failed (it applied its shifted previous plan).
    pub qp_failures: usize,
    /// Steps at which a robot's Gauss-Newton iteration stopped before its tolerance.
    pub not_converged: usize,
}

impl S7Result {
    /// `n_#`: closed-loop iterations until (5.9) held.
    pub fn iterations(&self) -> usize {
        self.controls.len()
    }

    /// `K` (5.10): tuples broadcast in the closed loop, `n = 0..n_#`. The
    /// initial broadcast of line 1 (the same in both schemes) is
    /// [`S7Result::initial_tuples`].
    pub fn communication(&self) -> usize {
        self.tuples_per_step.iter().sum::<usize>()
    }

    /// `M_P(n)`: the robots' summed stage costs at each step (Fig. 5.6 left).
    pub fn summed_stage_costs(&self) -> Vec<f64> {
        self.stage_costs.iter().map(|c| c.iter().sum()).collect()
    }

    /// `M` (5.11).
    pub fn accumulated_cost(&self) -> f64 {
        self.stage_costs.iter().flatten().sum()
    }

    /// The smallest distance between two robots over the closed loop.
    pub fn min_pair_distance(&self) -> f64 {
        let mut d = f64::INFINITY;
        for x in &self.states {
            for i in 0..ROBOTS {
                for j in i + 1..ROBOTS {
                    d = d.min((x[i][0] - x[j][0]).hypot(x[i][1] - x[j][1]));
                }
            }
        }
        d
    }

    /// The worst closed-loop violation of a coupling constraint: how far a
    /// robot was inside the squircle around the cell another robot actually
    /// occupied at the same step (0 if never).
    pub fn worst_squircle_violation(&self, cell: f64) -> f64 {
        let Ok(grid) = Grid::new(HALF_SIDE, cell) else { return f64::NAN };
        let psi = inflated_side(cell, D_MIN, min_cell_width(V_MAX, DELTA), PSI_EPSILON);
        let mut worst: f64 = 0.0;
        for x in &self.states {
            for i in 0..ROBOTS {
                for q in (0..ROBOTS).filter(|&q| q != i) {
                    let [cx, cy] = grid.centre(grid.quantize(x[q][0], x[q][1]));
                    let (dx, dy) = (x[i][0] - cx, x[i][1] - cy);
                    let r = dx.hypot(dy);
                    let radius = if r > 0.0 { psi * ((dx.abs() + dy.abs()) / r).sqrt() / 2f64.powf(0.75) } else { psi / 2f64.powf(0.75) };
                    worst = worst.max(radius - r);
                }
            }
        }
        worst
    }

    /// Each robot's final distance to its reference.
    pub fn final_errors(&self) -> [f64; ROBOTS] {
        let x = self.states.last().copied().unwrap_or(STARTS);
        std::array::from_fn(|i| distance3(&x[i], &TARGETS[i]))
    }
}

fn distance3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// (5.4) at one state and control.
pub fn stage_cost(x: &[f64; 3], u: &[f64; 2], target: &[f64; 3]) -> f64 {
    let [q1, q2, q3, r1, r2] = S7_WEIGHTS;
    q1 * (x[0] - target[0]).powi(4)
        + q2 * (x[1] - target[1]).powi(2)
        + q3 * (x[2] - target[2]).powi(4)
        + r1 * u[0].powi(4)
        + r2 * u[1].powi(2).powi(2)
}

/// One robot: its solver, its memory of what it sent and what it received.
struct Robot {
    solver: RtiSolver<GridRobot>,
    sender: Sender,
    /// Indexed by the other robot's number (its own slot stays empty).
    received: [Receiver; ROBOTS],
    x: [f64; 3],
}

/// A robot's occupancy grid prediction (5.3) from its solver's trajectory.
fn occupancy(s: &RtiSolver<GridRobot>, grid: &Grid, n: u32) -> Vec<Tuple> {
    (0..=s.horizon())
        .map(|k| {
            let x = s.states().column(k);
            Tuple { time: n + k as u32, cell: grid.quantize(x[0], x[1]) }
        })
        .collect()
}

/// Runs Algorithm 5.1 on the nominal plant (the Euler model (5.1)).
pub fn run(c: &S7Config) -> Result<S7Result, SolverError> {
    let grid = Grid::new(HALF_SIDE, c.cell).map_err(|_| SolverError::Settings("the cell width must divide 12"))?;
    let psi = inflated_side(c.cell, D_MIN, min_cell_width(V_MAX, DELTA), PSI_EPSILON);
    let settings = StepMode::Converged.settings(c.horizon, 1e-8, c.max_iterations);
    let mut net = Network::new(ROBOTS);
    let mut robots = Vec::with_capacity(ROBOTS);
    // Line 1: u = 0 is admissible without terminal constraints; every robot
    // announces that it stays where it is.
    for (i, x0) in STARTS.iter().enumerate() {
        let mut solver = RtiSolver::<GridRobot>::new(settings.clone())?;
        solver.set_weights_diagonal(&S7_WEIGHTS)?;
        solver.initialize_by_simulation(x0, &[0.0, 0.0])?;
        let full = occupancy(&solver, &grid, 0);
        let mut sender = Sender::default();
        sender.remember(&full);
        net.broadcast(i, &full);
        robots.push(Robot { solver, sender, received: Default::default(), x: *x0 });
    }
    let mut out = S7Result { initial_tuples: net.tuples_sent(), ..Default::default() };
    out.states.push(STARTS);
    let mut update = Vec::new();
    for n in 0..c.max_steps as u32 {
        if out.states.last().map(|x| (0..ROBOTS).all(|i| distance3(&x[i], &TARGETS[i]) <= c.tolerance)) == Some(true) {
            out.reached = true;
            break;
        }
        let sent_before = net.tuples_sent();
        let mut controls = [[0.0; 2]; ROBOTS];
        let mut predictions: [Vec<[f64; 2]>; ROBOTS] = Default::default();
        for i in 0..ROBOTS {
            let r = &mut robots[i];
            for (from, message) in net.take_inbox(i) {
                r.received[from].receive(&message);
            }
            for rec in r.received.iter_mut() {
                rec.discard_before(n);
            }
            for k in 0..=c.horizon {
                let mut centres = [[0.0; 2]; OTHERS];
                for (slot, q) in (0..ROBOTS).filter(|&q| q != i).enumerate() {
                    let cell = r.received[q].cell_at(n + k as u32).unwrap_or(grid.quantize(STARTS[q][0], STARTS[q][1]));
                    centres[slot] = grid.centre(cell);
                }
                r.solver.set_parameters(k, &stage_parameters(&TARGETS[i], psi, &centres))?;
            }
            let report = r.solver.solve(&r.x)?;
            out.qp_failures += !report.last.step_taken as usize;
            out.not_converged += !report.converged as usize;
            out.max_slack = out.max_slack.max(report.last.max_slack);
            let full = occupancy(&r.solver, &grid, n);
            if c.differential {
                r.sender.differential(&full, &mut update);
                net.broadcast(i, &update);
            } else {
                net.broadcast(i, &full);
            }
            controls[i] = [r.solver.control()[0], r.solver.control()[1]];
            predictions[i] = (0..=c.horizon).map(|k| [r.solver.states()[(0, k)], r.solver.states()[(1, k)]]).collect();
        }
        let mut next = [[0.0; 3]; ROBOTS];
        let mut costs = [0.0; ROBOTS];
        for (i, r) in robots.iter_mut().enumerate() {
            costs[i] = stage_cost(&r.x, &controls[i], &TARGETS[i]);
            GridRobot::dynamics(&r.x, &controls[i], r.solver.parameters(0)?, &mut next[i])?;
            r.x = next[i];
            r.solver.shift();
        }
        out.tuples_per_step.push(net.tuples_sent() - sent_before);
        out.controls.push(controls);
        out.stage_costs.push(costs);
        out.predictions.push(predictions);
        out.states.push(next);
    }
    if !out.reached {
        out.reached = out.final_errors().iter().all(|&e| e <= c.tolerance);
    }
    Ok(out)
}
