//! S7, Chapter 5: occupancy-grid distributed MPC of four unicycles
//! (Algorithm 5.1 with the differential communication of Algorithms 5.2-5.3).
//!
//! Each robot has its own solver and its own view of the others: the cells
//! it assembled from the messages it received. The robots solve in the
//! fixed priority order `1, 2, 3, 4`; robot `i` at time `n` therefore knows
//! the predictions of robots `1..i` made at `n` and those of `i+1..P` made
//! at `n - 1`, whose last time stamp is `n - 1 + N`: for stage `N` it
//! assumes they stay in their last predicted cell.
//!
//! [`run`] runs the robots in one process over [`transport::InMemory`];
//! the `s7-fleet` crate runs each in a process of its own over zenoh. The
//! network's faults ([`faults::Faults`]) and a robot's restart are
//! injected the same way in both.

pub mod closed_loop;
pub mod comm;
pub mod faults;
pub mod grid;
pub mod link;
pub mod message;
pub mod robot;
pub mod transport;

use super::StepMode;
use crate::models::grid_robot::{DELTA, OTHERS, S7_WEIGHTS};
use closed_loop::ClosedLoop;
use faults::Faults;
use grid::{inflated_side, min_cell_width, Grid};
use ocp_runtime::{Globalization, Hessian, Regularization, RiccatiSettings, SolverError, SolverSettings};
use robot::{Robot, RobotStep};
use std::fmt;
use transport::{InMemory, Transport, TransportError};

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
    /// SQP iterations per robot and step, at most (KKT tolerance 1e-8).
    pub max_iterations: usize,
    /// What the network does to the robots' messages.
    pub faults: Faults,
    /// `(robot, n)`: the robot (from 0) is lost after sample `n - 1` and a
    /// new incarnation of it rejoins at sample `n` (Algorithm 5.1's line 1
    /// from the state the plant is in).
    pub restart: Option<(usize, u32)>,
}

impl S7Config {
    /// Refuses fault fractions outside `[0, 1]` and a restart of a robot
    /// that does not exist.
    pub fn check(&self) -> Result<(), S7Error> {
        self.faults.check().map_err(S7Error::Settings)?;
        match self.restart {
            Some((r, _)) if r >= ROBOTS => Err(S7Error::Settings(format!("no robot {r} to restart among {ROBOTS} (from 0)"))),
            _ => Ok(()),
        }
    }

    /// The thesis's run for cell width `c`: `N = 9`, differential updates.
    pub fn new(cell: f64) -> Self {
        S7Config {
            cell,
            horizon: 9,
            differential: true,
            tolerance: 0.01,
            max_steps: 200,
            max_iterations: 100,
            faults: Faults::NONE,
            restart: None,
        }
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
    /// Robot-steps that applied a plan solved from a detour guess, cheaper
    /// than the standing plan of the warm start.
    pub detour_steps: usize,
    /// Per closed-loop step: robots whose applied plan (hard or relaxed)
    /// stopped before its tolerance.
    pub not_converged_at: Vec<usize>,
    /// Robot-steps times other robots whose prediction a robot used was
    /// older than the scheme relies on, missing, or assembled across a
    /// lost message (0 on a perfect network).
    pub stale_predictions: usize,
    /// The oldest prediction a robot used, in samples beyond the scheme's.
    pub max_prediction_age: u32,
    /// Messages the network lost.
    pub messages_dropped: usize,
    /// Messages the network delivered late.
    pub messages_delayed: usize,
    /// Lost messages the receivers noticed (each receiver counts its own).
    pub gaps_noticed: usize,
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
        let psi = psi(cell);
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

/// `Psi` (5.4.1) for cell width `cell`: the side of the squircle every
/// robot keeps out of around another robot's cell.
pub fn psi(cell: f64) -> f64 {
    inflated_side(cell, D_MIN, min_cell_width(V_MAX, DELTA), PSI_EPSILON)
}

/// How far `p` lies inside the squircle of side `psi` around `centre`
/// (negative outside): the coupling row of [`GridRobot`](crate::models::grid_robot::GridRobot) without its smoothing.
pub fn squircle_depth(p: &[f64; 2], centre: &[f64; 2], psi: f64) -> f64 {
    let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
    let r = dx.hypot(dy);
    let shape = if r > 0.0 { ((dx.abs() + dy.abs()) / r).sqrt() } else { 1.0 };
    psi * shape / 2f64.powf(0.75) - r
}

/// The settings of every robot's solvers: SQP on the exact Hessian,
/// convexified only where it is not convex on the active rows, with
/// IPOPT's filter line search, each QP warm-started from the last. The
/// quartic cost (5.4) has large residuals far from the target, where
/// Gauss-Newton converges slowly or cycles, and the squircle rows are
/// nonconvex. A robot standing against a squircle couples its heading and
/// speed strongly in the exact Hessian; mirroring that block's negative
/// eigenvalue turns the heading's small curvature into a large one, and the
/// steps shrink a thousandfold.
pub fn robot_settings(horizon: usize, max_iterations: usize) -> SolverSettings {
    StepMode::Converged
        .settings(horizon, 1e-8, max_iterations)
        .hessian(Hessian::Exact)
        .regularization(Regularization::Convexify)
        .qp(RiccatiSettings::default().tolerance(1e-11))
        .globalization(Globalization::FilterLineSearch)
}

pub(crate) fn distance3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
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

/// Why a run stopped before its end.
#[derive(Debug)]
pub enum S7Error {
    /// A solver refused its input or failed.
    Solver(SolverError),
    /// The messages could not be carried.
    Transport(TransportError),
    /// The configuration cannot be run.
    Settings(String),
}

impl fmt::Display for S7Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            S7Error::Solver(e) => write!(f, "{e}"),
            S7Error::Transport(e) => write!(f, "{e}"),
            S7Error::Settings(e) => write!(f, "S7 settings: {e}"),
        }
    }
}

impl std::error::Error for S7Error {}

impl From<SolverError> for S7Error {
    fn from(e: SolverError) -> Self {
        S7Error::Solver(e)
    }
}

impl From<TransportError> for S7Error {
    fn from(e: TransportError) -> Self {
        S7Error::Transport(e)
    }
}

/// Runs Algorithm 5.1 with every robot in this process.
pub fn run(c: &S7Config) -> Result<S7Result, S7Error> {
    let mut net = InMemory::new(ROBOTS);
    let mut robots = Vec::with_capacity(ROBOTS);
    let mut record = ClosedLoop::new(c);
    for (i, x0) in STARTS.iter().enumerate() {
        let mut robot = Robot::new(i, c, 0)?;
        record.record_start(robot.start(0, x0, false, &mut net)?.tuples);
        robots.push(robot);
    }
    let mut lost = Vec::new();
    while record.running() {
        let n = record.sample();
        let x = record.states();
        let mut steps: [RobotStep; ROBOTS] = Default::default();
        for (i, robot) in robots.iter_mut().enumerate() {
            steps[i] = match c.restart {
                Some((r, at)) if r == i && at == n => {
                    // What was in flight to the lost robot is lost with it.
                    net.receive(i, &mut Vec::new())?;
                    lost.push(std::mem::replace(robot, Robot::new(i, c, 1)?));
                    robot.start(n, &x[i], true, &mut net)?
                }
                _ => robot.step(n, &x[i], &mut net)?,
            };
        }
        record.record(&steps)?;
    }
    let mut out = record.finish();
    tally_faults(&mut out, robots.iter().chain(&lost));
    Ok(out)
}

/// Adds the robots' counts of lost, late and missed messages to the record.
fn tally_faults<'a>(out: &mut S7Result, robots: impl Iterator<Item = &'a Robot>) {
    for r in robots {
        let (dropped, delayed) = r.faults_suffered();
        out.messages_dropped += dropped;
        out.messages_delayed += delayed;
        out.gaps_noticed += r.gaps();
    }
}
