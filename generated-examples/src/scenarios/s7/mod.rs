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
use crate::models::{GridRobot, GridRobotRelaxed};
use comm::{Network, Receiver, Sender, Tuple};
use grid::{inflated_side, min_cell_width, Grid};
use ocp_runtime::{Globalization, Hessian, OcpModel, Regularization, RtiSolver, SolverError, SolverSettings};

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

/// A robot that has not met (5.9) and moves less than this (m) in a step stands still.
const STANDSTILL: f64 = 1e-6;
/// Steps every robot far from its reference must stand still for the run
/// to count as deadlocked.
const DEADLOCK_STEPS: usize = 10;
/// Far from the reference: ten times the tolerance of (5.9), so that a
/// robot creeping in on the quartic cost's flat bottom is not taken for
/// a deadlocked one.
const FAR: f64 = 10.0;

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
    /// SQP iterations per robot and step, at most (KKT tolerance 1e-8).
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
    /// The step from which every robot still far from its reference stood
    /// still, where the run stopped (a deadlock of the fixed priority order).
    pub deadlocked_at: Option<usize>,
    /// Robot-steps whose hard problem the solver did not solve (a QP
    /// found infeasible or failed, or the iteration stopped short of its
    /// tolerance), so the robot applied the relaxed problem's plan.
    pub relaxed_steps: usize,
    /// Robot-steps whose hard QP was reported infeasible (among `relaxed_steps`).
    pub infeasible_steps: usize,
    /// Per closed-loop step: robots whose applied plan (hard or relaxed)
    /// stopped before its tolerance.
    pub not_converged_at: Vec<usize>,
    /// The worst violation of a coupling row as posed (by the robot, against
    /// the cells it had received) at the state the robot reached, over the
    /// steps that applied the hard OCP's plan: how far inside the squircle,
    /// in metres (0 if never).
    pub worst_row_violation: f64,
    /// The same over the steps that applied the relaxed OCP's plan.
    pub worst_relaxed_violation: f64,
}

impl S7Result {
    /// `n_#`: closed-loop iterations until (5.9) held.
    pub fn iterations(&self) -> usize {
        self.controls.len()
    }

    /// Robot-steps whose applied plan stopped before its tolerance.
    pub fn not_converged(&self) -> usize {
        self.not_converged_at.iter().sum()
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

    /// The worst violation in the closed loop of a squircle around the cell
    /// another robot actually occupied at the same step (0 if never). The
    /// scheme does not promise this for every pair: a robot that solves
    /// before another knows only that one's prediction of the step before;
    /// [`S7Result::worst_row_violation`] is what the hard rows promise.
    pub fn worst_squircle_violation(&self, cell: f64) -> f64 {
        let Ok(grid) = Grid::new(HALF_SIDE, cell) else { return f64::NAN };
        let psi = inflated_side(cell, D_MIN, min_cell_width(V_MAX, DELTA), PSI_EPSILON);
        let mut worst: f64 = 0.0;
        for x in &self.states {
            for i in 0..ROBOTS {
                for q in (0..ROBOTS).filter(|&q| q != i) {
                    let centre = grid.centre(grid.quantize(x[q][0], x[q][1]));
                    worst = worst.max(squircle_depth(&[x[i][0], x[i][1]], &centre, psi));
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

/// How far `p` lies inside the squircle of side `psi` around `centre`
/// (negative outside): the coupling row of [`GridRobot`] without its smoothing.
pub fn squircle_depth(p: &[f64; 2], centre: &[f64; 2], psi: f64) -> f64 {
    let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
    let r = dx.hypot(dy);
    let shape = if r > 0.0 { ((dx.abs() + dy.abs()) / r).sqrt() } else { 1.0 };
    psi * shape / 2f64.powf(0.75) - r
}

/// The settings of every robot's solvers: SQP on the exact Hessian, with
/// negative curvature mirrored and IPOPT's filter line search. The quartic
/// cost (5.4) has large residuals far from the target, where Gauss-Newton
/// converges slowly or cycles, and the squircle rows are nonconvex.
pub fn robot_settings(horizon: usize, max_iterations: usize) -> SolverSettings {
    StepMode::Converged
        .settings(horizon, 1e-8, max_iterations)
        .hessian(Hessian::Exact)
        .regularization(Regularization::Mirror { min_eigenvalue: 1e-6 })
        .globalization(Globalization::FilterLineSearch)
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

/// One robot: its solvers, its memory of what it sent and what it received.
struct Robot {
    /// OCP (5.5) with hard coupling rows.
    solver: RtiSolver<GridRobot>,
    /// The same OCP relaxed, for the steps where the hard one fails; its
    /// guess is kept equal to the applied plan.
    relaxed: RtiSolver<GridRobotRelaxed>,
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

/// Sets `to`'s guess to `from`'s plan.
fn copy_plan<M: OcpModel, T: OcpModel>(from: &RtiSolver<M>, to: &mut RtiSolver<T>) -> Result<(), SolverError> {
    for k in 0..=from.horizon() {
        to.set_state_guess(k, from.state(k)?)?;
    }
    for k in 0..from.horizon() {
        to.set_control_guess(k, from.control_at(k)?)?;
    }
    Ok(())
}

/// What one robot's step did.
struct RobotStep {
    relaxed: bool,
    infeasible: bool,
    converged: bool,
}

impl Robot {
    /// Solves the hard OCP from `self.x`; where that fails, the relaxed one
    /// from the same guess. The applied plan ends in both solvers.
    fn solve(&mut self) -> Result<RobotStep, SolverError> {
        let hard = self.solver.solve(&self.x)?;
        if hard.converged && hard.last.step_taken {
            copy_plan(&self.solver, &mut self.relaxed)?;
            return Ok(RobotStep { relaxed: false, infeasible: false, converged: true });
        }
        let infeasible = hard.last.qp_status == ocp_runtime::QpStatus::Infeasible;
        let soft = self.relaxed.solve(&self.x)?;
        copy_plan(&self.relaxed, &mut self.solver)?;
        Ok(RobotStep { relaxed: true, infeasible, converged: soft.converged && soft.last.step_taken })
    }
}

/// Runs Algorithm 5.1 on the nominal plant (the Euler model (5.1)).
pub fn run(c: &S7Config) -> Result<S7Result, SolverError> {
    let grid = Grid::new(HALF_SIDE, c.cell).map_err(|_| SolverError::Settings("the cell width must divide 12"))?;
    let psi = inflated_side(c.cell, D_MIN, min_cell_width(V_MAX, DELTA), PSI_EPSILON);
    let settings = robot_settings(c.horizon, c.max_iterations);
    let mut net = Network::new(ROBOTS);
    let mut robots = Vec::with_capacity(ROBOTS);
    // Line 1: u = 0 is admissible without terminal constraints; every robot
    // announces that it stays where it is.
    for (i, x0) in STARTS.iter().enumerate() {
        let mut solver = RtiSolver::<GridRobot>::new(settings.clone())?;
        solver.set_weights_diagonal(&S7_WEIGHTS)?;
        solver.initialize_by_simulation(x0, &[0.0, 0.0])?;
        let mut relaxed = RtiSolver::<GridRobotRelaxed>::new(settings.clone())?;
        relaxed.set_weights_diagonal(&S7_WEIGHTS)?;
        relaxed.initialize_by_simulation(x0, &[0.0, 0.0])?;
        let full = occupancy(&solver, &grid, 0);
        let mut sender = Sender::default();
        sender.remember(&full);
        net.broadcast(i, &full);
        robots.push(Robot { solver, relaxed, sender, received: Default::default(), x: *x0 });
    }
    let mut out = S7Result { initial_tuples: net.tuples_sent(), ..Default::default() };
    out.states.push(STARTS);
    let mut update = Vec::new();
    let mut still = 0;
    for n in 0..c.max_steps as u32 {
        if out.states.last().map(|x| (0..ROBOTS).all(|i| distance3(&x[i], &TARGETS[i]) <= c.tolerance)) == Some(true) {
            out.reached = true;
            break;
        }
        let sent_before = net.tuples_sent();
        let mut controls = [[0.0; 2]; ROBOTS];
        let mut predictions: [Vec<[f64; 2]>; ROBOTS] = Default::default();
        let mut first_centres = [[[0.0; 2]; OTHERS]; ROBOTS];
        let mut relaxed = [false; ROBOTS];
        let mut short = 0;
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
                let p = stage_parameters(&TARGETS[i], psi, &centres);
                r.solver.set_parameters(k, &p)?;
                r.relaxed.set_parameters(k, &p)?;
                if k == 1 {
                    first_centres[i] = centres;
                }
            }
            let step = r.solve()?;
            relaxed[i] = step.relaxed;
            out.relaxed_steps += step.relaxed as usize;
            out.infeasible_steps += step.infeasible as usize;
            short += !step.converged as usize;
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
            let worst = if relaxed[i] { &mut out.worst_relaxed_violation } else { &mut out.worst_row_violation };
            for centre in &first_centres[i] {
                *worst = worst.max(squircle_depth(&[r.x[0], r.x[1]], centre, psi));
            }
            r.solver.shift();
            r.relaxed.shift();
        }
        out.not_converged_at.push(short);
        out.tuples_per_step.push(net.tuples_sent() - sent_before);
        out.controls.push(controls);
        out.stage_costs.push(costs);
        out.predictions.push(predictions);
        let prev = out.states.last().copied().unwrap_or(STARTS);
        let mut far = (0..ROBOTS).filter(|&i| distance3(&prev[i], &TARGETS[i]) > FAR * c.tolerance).peekable();
        let stands = far.peek().is_some() && far.all(|i| (next[i][0] - prev[i][0]).hypot(next[i][1] - prev[i][1]) < STANDSTILL);
        out.states.push(next);
        still = if stands { still + 1 } else { 0 };
        if still >= DEADLOCK_STEPS {
            out.deadlocked_at = Some(n as usize + 1 - still);
            break;
        }
    }
    if !out.reached {
        out.reached = out.final_errors().iter().all(|&e| e <= c.tolerance);
    }
    Ok(out)
}
