//! The plant and the record of a run, apart from the robots: what a
//! simulator owns. [`super::run`] drives it in one process, `s7-fleet`'s
//! simulator process over a network.

use super::robot::RobotStep;
use super::{distance3, psi, squircle_depth, stage_cost, S7Config, S7Error, S7Result, ROBOTS, STARTS, TARGETS};
use crate::models::grid_robot::{stage_parameters, OTHERS};
use crate::models::GridRobot;
use ocp_runtime::{OcpModel, SolverError};

/// A robot that has not met (5.9) and moves less than this (m) in a step stands still.
const STANDSTILL: f64 = 1e-6;
/// Steps every robot far from its reference must stand still for the run
/// to count as deadlocked.
const DEADLOCK_STEPS: usize = 10;
/// Far from the reference: ten times the tolerance of (5.9), so that a
/// robot creeping in on the quartic cost's flat bottom is not taken for
/// a deadlocked one.
const FAR: f64 = 10.0;

/// The plant (the Euler model (5.1)) and everything recorded of the run.
pub struct ClosedLoop {
    config: S7Config,
    psi: f64,
    out: S7Result,
    still: usize,
    stopped: bool,
}

impl ClosedLoop {
    /// The run of `config` at Table 5.1's start.
    pub fn new(config: &S7Config) -> Self {
        let psi = psi(config.cell);
        let mut out = S7Result::default();
        out.states.push(STARTS);
        ClosedLoop { config: config.clone(), psi, out, still: 0, stopped: false }
    }

    /// The robots' states now.
    pub fn states(&self) -> [[f64; 3]; ROBOTS] {
        self.out.states.last().copied().unwrap_or(STARTS)
    }

    /// Steps recorded so far: the sample that comes next.
    pub fn sample(&self) -> u32 {
        self.out.controls.len() as u32
    }

    /// Whether another sample is to run: (5.9) not yet met, no deadlock,
    /// and fewer than the configured steps.
    pub fn running(&mut self) -> bool {
        if self.stopped {
            return false;
        }
        let x = self.states();
        if (0..ROBOTS).all(|i| distance3(&x[i], &TARGETS[i]) <= self.config.tolerance) {
            self.out.reached = true;
            self.stopped = true;
        }
        self.stopped |= self.out.controls.len() >= self.config.max_steps;
        !self.stopped
    }

    /// Counts the tuples of the line-1 broadcasts.
    pub fn record_start(&mut self, tuples: usize) {
        self.out.initial_tuples += tuples;
    }

    /// Applies one sample's controls to the plant and records it.
    pub fn record(&mut self, steps: &[RobotStep; ROBOTS]) -> Result<(), S7Error> {
        let prev = self.states();
        let mut next = [[0.0; 3]; ROBOTS];
        let mut costs = [0.0; ROBOTS];
        let mut short = 0;
        for (i, s) in steps.iter().enumerate() {
            costs[i] = stage_cost(&prev[i], &s.control, &TARGETS[i]);
            // The Euler model reads no parameter: the centres do not matter here.
            let p = stage_parameters(&TARGETS[i], self.psi, &[[0.0; 2]; OTHERS]);
            GridRobot::dynamics(&prev[i], &s.control, &p, &mut next[i]).map_err(SolverError::from)?;
            let worst = if s.relaxed { &mut self.out.worst_relaxed_violation } else { &mut self.out.worst_row_violation };
            for centre in s.first_centres.iter().filter(|c| c[0].is_finite()) {
                *worst = worst.max(squircle_depth(&[next[i][0], next[i][1]], centre, self.psi));
            }
            self.out.relaxed_steps += s.relaxed as usize;
            self.out.infeasible_steps += s.infeasible as usize;
            self.out.detour_steps += s.detoured as usize;
            self.out.stale_predictions += s.stale;
            self.out.max_prediction_age = self.out.max_prediction_age.max(s.max_age);
            short += !s.converged as usize;
        }
        self.out.not_converged_at.push(short);
        self.out.tuples_per_step.push(steps.iter().map(|s| s.tuples).sum());
        self.out.controls.push(steps.each_ref().map(|s| s.control));
        self.out.stage_costs.push(costs);
        self.out.predictions.push(steps.each_ref().map(|s| s.prediction.clone()));
        let mut far = (0..ROBOTS).filter(|&i| distance3(&prev[i], &TARGETS[i]) > FAR * self.config.tolerance).peekable();
        let stands = far.peek().is_some() && far.all(|i| (next[i][0] - prev[i][0]).hypot(next[i][1] - prev[i][1]) < STANDSTILL);
        self.out.states.push(next);
        self.still = if stands { self.still + 1 } else { 0 };
        if self.still >= DEADLOCK_STEPS {
            self.out.deadlocked_at = Some(self.out.controls.len() - self.still);
            self.stopped = true;
        }
        Ok(())
    }

    /// The record, once the run has stopped.
    pub fn finish(mut self) -> S7Result {
        if !self.out.reached {
            self.out.reached = self.out.final_errors().iter().all(|&e| e <= self.config.tolerance);
        }
        self.out
    }
}
