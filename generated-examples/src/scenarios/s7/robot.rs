//! One robot of Algorithm 5.1: its solvers, what it remembers of what it
//! sent, what it assembled of the others' predictions, and its sample:
//! read the inbox, solve, broadcast. The same code runs in one process
//! with the others ([`super::run`]) and alone in a process of its own
//! (`s7-fleet`); only the [`Transport`] differs.

use super::comm::{Sender, Tuple};
use super::faults::Outbox;
use super::grid::Grid;
use super::link::Link;
use super::message::{Kind, Message};
use super::transport::Transport;
use super::{psi, robot_settings, S7Config, S7Error, HALF_SIDE, ROBOTS, STARTS, TARGETS};
use crate::models::grid_robot::{stage_parameters, OTHERS, S7_WEIGHTS};
use crate::models::{GridRobot, GridRobotRelaxed};
use ocp_runtime::{OcpModel, RtiSolver, SolverError};

/// What one robot's sample did, all that the plant and the run's record need.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RobotStep {
    /// The control applied until the next sample.
    pub control: [f64; 2],
    /// The hard OCP failed and the relaxed one's plan is applied.
    pub relaxed: bool,
    /// The hard OCP's QP was reported infeasible.
    pub infeasible: bool,
    /// The hard OCP's plan stood far from the target, and one solved from
    /// a detour guess was cheaper and applied.
    pub detoured: bool,
    /// The applied plan met its tolerance.
    pub converged: bool,
    /// The planned positions, stages `0..=N`.
    pub prediction: Vec<[f64; 2]>,
    /// The other robots' cell centres the plan kept out of at stage 1.
    pub first_centres: [[f64; 2]; OTHERS],
    /// Tuples in this sample's broadcast (before any loss).
    pub tuples: usize,
    /// Other robots whose prediction was older than the scheme relies on,
    /// missing, or assembled across a lost message.
    pub stale: usize,
    /// The oldest prediction used, in samples beyond the scheme's.
    pub max_age: u32,
}

/// A plan that keeps the robot this close (m) to where it is stands.
const STANDING: f64 = 0.05;
/// The constant controls `(v, w)` a standing robot's detour guesses are
/// simulated under: forward and back, turning either way.
const DETOURS: [[f64; 2]; 4] = [[0.5, 0.5], [0.5, -0.5], [-0.5, 0.5], [-0.5, -0.5]];
/// The fraction by which a detour's plan must be cheaper to be taken.
const DETOUR_GAIN: f64 = 1e-6;

/// One robot.
pub struct Robot {
    id: usize,
    /// OCP (5.5) with hard coupling rows.
    solver: RtiSolver<GridRobot>,
    /// The same OCP relaxed, for the samples where the hard one fails; its
    /// guess is kept equal to the applied plan.
    relaxed: RtiSolver<GridRobotRelaxed>,
    /// The hard OCP again, solved from [`DETOURS`] when the plan stands
    /// far from the target; it takes `solver`'s place when its plan is
    /// cheaper.
    detour: RtiSolver<GridRobot>,
    grid: Grid,
    psi: f64,
    differential: bool,
    sender: Sender,
    outbox: Outbox,
    epoch: u32,
    seq: u32,
    /// Another robot asked for this one's prediction in full.
    asked_full: bool,
    /// Indexed by the other robot's number (its own slot stays unused).
    links: [Link; ROBOTS],
    inbox: Vec<Message>,
    update: Vec<Tuple>,
}

impl Robot {
    /// Robot `id` (from 0) in its incarnation `epoch` (0 at the start of a run).
    pub fn new(id: usize, c: &S7Config, epoch: u32) -> Result<Self, S7Error> {
        if id >= ROBOTS {
            return Err(S7Error::Settings(format!("no robot {id} among {ROBOTS}")));
        }
        let grid = Grid::new(HALF_SIDE, c.cell).map_err(S7Error::Settings)?;
        c.check()?;
        let settings = robot_settings(c.horizon, c.max_iterations);
        let mut solver = RtiSolver::<GridRobot>::new(settings.clone())?;
        solver.set_weights_diagonal(&S7_WEIGHTS)?;
        let mut detour = RtiSolver::<GridRobot>::new(settings.clone())?;
        detour.set_weights_diagonal(&S7_WEIGHTS)?;
        let mut relaxed = RtiSolver::<GridRobotRelaxed>::new(settings)?;
        relaxed.set_weights_diagonal(&S7_WEIGHTS)?;
        Ok(Robot {
            id,
            solver,
            relaxed,
            detour,
            grid,
            psi: psi(c.cell),
            differential: c.differential,
            sender: Sender::default(),
            outbox: Outbox::new(c.faults, id, epoch),
            epoch,
            seq: 0,
            asked_full: false,
            links: Default::default(),
            inbox: Vec::new(),
            update: Vec::new(),
        })
    }

    /// Line 1 of Algorithm 5.1, at the start of the run or when a restarted
    /// robot rejoins at sample `n`: plan to stay at `x` (`u = 0` is admissible
    /// without terminal constraints) and announce that plan in full. A robot
    /// that rejoins asks every other robot for its prediction in full; until
    /// those arrive it applies `u = 0`, which the returned step carries.
    pub fn start(&mut self, n: u32, x: &[f64; 3], rejoin: bool, net: &mut dyn Transport) -> Result<RobotStep, S7Error> {
        self.solver.initialize_by_simulation(x, &[0.0, 0.0])?;
        self.relaxed.initialize_by_simulation(x, &[0.0, 0.0])?;
        let full = self.occupancy(n);
        self.sender.remember(&full);
        let need_full = if rejoin { self.others_mask(|_| true) } else { 0 };
        let tuples = full.len();
        self.broadcast(n, Kind::Full, need_full, full, net)?;
        Ok(RobotStep {
            prediction: self.prediction(),
            converged: true,
            tuples,
            first_centres: [[f64::NAN; 2]; OTHERS],
            ..RobotStep::default()
        })
    }

    /// Sample `n` from state `x`: read what arrived, set the coupling rows
    /// from it, solve, broadcast the new prediction, and shift the plans.
    pub fn step(&mut self, n: u32, x: &[f64; 3], net: &mut dyn Transport) -> Result<RobotStep, S7Error> {
        self.flush(n, net)?;
        self.read_inbox(net)?;
        let mut out = RobotStep::default();
        for q in self.others() {
            let link = &mut self.links[q];
            link.discard_before(n);
            // Robots before this one in the priority order have sent at n,
            // the others at n - 1 (at n = 0: their line-1 broadcast).
            let expected = if q < self.id { n } else { n.saturating_sub(1) };
            let age = link.age(expected);
            if age != Some(0) || !link.consistent() {
                out.stale += 1;
            }
            out.max_age = out.max_age.max(age.unwrap_or(expected));
        }
        for k in 0..=self.solver.horizon() {
            let mut centres = [[0.0; 2]; OTHERS];
            for (slot, q) in self.others().enumerate() {
                let start = self.grid.quantize(STARTS[q][0], STARTS[q][1]);
                centres[slot] = self.grid.centre(self.links[q].cell_at(n + k as u32).unwrap_or(start));
            }
            let p = stage_parameters(&TARGETS[self.id], self.psi, &centres);
            self.solver.set_parameters(k, &p)?;
            self.detour.set_parameters(k, &p)?;
            self.relaxed.set_parameters(k, &p)?;
            if k == 1 {
                out.first_centres = centres;
            }
        }
        self.solve(x, &mut out)?;
        let full = self.occupancy(n);
        let (kind, tuples) = if !self.differential {
            (Kind::Full, full)
        } else if self.asked_full {
            self.sender.remember(&full);
            (Kind::Full, full)
        } else {
            self.sender.differential(&full, &mut self.update);
            (Kind::Differential, self.update.clone())
        };
        self.asked_full = false;
        out.tuples = tuples.len();
        let need_full = self.others_mask(|link| !link.consistent());
        self.broadcast(n, kind, need_full, tuples, net)?;
        out.control = [self.solver.control()[0], self.solver.control()[1]];
        out.prediction = self.prediction();
        self.solver.shift();
        self.relaxed.shift();
        Ok(out)
    }

    /// Messages dropped and sent late by this robot's outbox.
    pub fn faults_suffered(&self) -> (usize, usize) {
        (self.outbox.dropped, self.outbox.delayed)
    }

    /// Messages found missing, over every sender.
    pub fn gaps(&self) -> usize {
        self.links.iter().map(|l| l.gaps).sum()
    }

    fn others(&self) -> impl Iterator<Item = usize> {
        let id = self.id;
        (0..ROBOTS).filter(move |&q| q != id)
    }

    fn others_mask(&self, pick: impl Fn(&Link) -> bool) -> u8 {
        self.others().filter(|&q| pick(&self.links[q])).fold(0, |mask, q| mask | 1 << q)
    }

    fn read_inbox(&mut self, net: &mut dyn Transport) -> Result<(), S7Error> {
        self.inbox.clear();
        net.receive(self.id, &mut self.inbox)?;
        for m in &self.inbox {
            let from = usize::from(m.from);
            if from == self.id || from >= ROBOTS {
                continue;
            }
            self.asked_full |= m.need_full & (1 << self.id) != 0;
            self.links[from].accept(m);
        }
        Ok(())
    }

    /// Hands the transport every queued message due at `n`.
    fn flush(&mut self, n: u32, net: &mut dyn Transport) -> Result<(), S7Error> {
        while let Some(m) = self.outbox.pop_due(n) {
            net.publish(&m)?;
        }
        Ok(())
    }

    fn broadcast(&mut self, n: u32, kind: Kind, need_full: u8, tuples: Vec<Tuple>, net: &mut dyn Transport) -> Result<(), S7Error> {
        let from = self.id as u8;
        let m = Message { from, epoch: self.epoch, seq: self.seq, stamp: n, kind, need_full, sent_nanos: 0, tuples };
        self.seq += 1;
        self.outbox.push(n, m);
        self.flush(n, net)
    }

    /// Solves the hard OCP from `x`; where that fails, the relaxed one from
    /// the same guess. The applied plan ends in both solvers.
    fn solve(&mut self, x: &[f64; 3], out: &mut RobotStep) -> Result<(), SolverError> {
        let hard = self.solver.solve(x)?;
        if hard.converged && hard.last.step_taken {
            if self.plan_stands(x) {
                let standing = self.solver.objective()?;
                out.detoured = self.try_detours(x, standing)?;
            }
            copy_plan(&self.solver, &mut self.relaxed)?;
            out.converged = true;
            return Ok(());
        }
        // An infeasible QP is the linearization's, not the OCP's: the hard
        // OCP from the detour guesses before the relaxed one.
        if self.try_detours(x, f64::INFINITY)? {
            copy_plan(&self.solver, &mut self.relaxed)?;
            out.detoured = true;
            out.converged = true;
            return Ok(());
        }
        out.infeasible = hard.last.qp_status == ocp_runtime::QpStatus::Infeasible;
        let soft = self.relaxed.solve(x)?;
        copy_plan(&self.relaxed, &mut self.solver)?;
        out.relaxed = true;
        out.converged = soft.converged && soft.last.step_taken;
        Ok(())
    }

    /// Whether the plan keeps the robot within [`STANDING`] of `x` at every
    /// stage while it is farther than that from its target.
    fn plan_stands(&self, x: &[f64; 3]) -> bool {
        let target = &TARGETS[self.id];
        let s = self.solver.states();
        (x[0] - target[0]).hypot(x[1] - target[1]) > STANDING
            && (0..=self.solver.horizon()).all(|k| (s[(0, k)] - x[0]).hypot(s[(1, k)] - x[1]) <= STANDING)
    }

    /// Solves the hard OCP from each of [`DETOURS`] and keeps the cheapest
    /// converged plan, where it is cheaper than `best` (the objective of
    /// the plan standing); returns whether one was.
    fn try_detours(&mut self, x: &[f64; 3], mut best: f64) -> Result<bool, SolverError> {
        let mut found = false;
        for u in DETOURS {
            self.detour.initialize_by_simulation(x, &u)?;
            self.detour.reset_warm_start();
            let r = self.detour.solve(x)?;
            if !(r.converged && r.last.step_taken) {
                continue;
            }
            let cost = self.detour.objective()?;
            if cost < best * (1.0 - DETOUR_GAIN) {
                best = cost;
                found = true;
                core::mem::swap(&mut self.solver, &mut self.detour);
            }
        }
        Ok(found)
    }

    /// The occupancy grid prediction (5.3) of the solver's trajectory.
    fn occupancy(&self, n: u32) -> Vec<Tuple> {
        (0..=self.solver.horizon())
            .map(|k| {
                let x = self.solver.states().column(k);
                Tuple { time: n + k as u32, cell: self.grid.quantize(x[0], x[1]) }
            })
            .collect()
    }

    fn prediction(&self) -> Vec<[f64; 2]> {
        let s = self.solver.states();
        (0..=self.solver.horizon()).map(|k| [s[(0, k)], s[(1, k)]]).collect()
    }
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
