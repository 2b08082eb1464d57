//! The setting of the latency anchors (issue 8): the S1 or S2 MPC in closed
//! loop with true-state feedback and the Euler model as the plant, no
//! estimation, no noise, no safety margin. Times every phase of every step
//! and sums the closed-loop cost `sum ||x_n - xr(t_n)||^2_Q + ||u_n - ur(t_n)||^2_R`.

use super::chapter6::stacked_weights;
use super::chapter6::{s1_observer, s1_references};
use crate::models::{AerialMpcS1, AerialMpcS2};
use ocp_runtime::{OcpModel, RtiSolver, SolverError, SolverSettings};
use std::time::Instant;

/// Per-step times in seconds and the run's figures.
#[derive(Clone, Debug, Default)]
pub struct LatencyRun {
    /// Preparation time per step \[s\].
    pub preparation: Vec<f64>,
    /// Feedback time per step \[s\].
    pub feedback: Vec<f64>,
    /// Whole step (preparation + feedback) \[s\].
    pub step: Vec<f64>,
    /// Linearization (model and Jacobians over the horizon) inside the preparation \[s\].
    pub linearize: Vec<f64>,
    /// The QP solve inside the feedback \[s\].
    pub qp: Vec<f64>,
    /// The shift after the step \[s\].
    pub shift: Vec<f64>,
    /// QP iterations per step.
    pub qp_iterations: Vec<u32>,
    /// `sum ||x_n - xr(t_n)||^2_Q + ||u_n - ur(t_n)||^2_R`.
    pub closed_loop_cost: f64,
    /// Smallest distance between two robots.
    pub min_pair_distance: f64,
    /// Smallest distance to the observing robot.
    pub min_observer_distance: f64,
    /// Steps whose QP failed.
    pub failures: usize,
    /// With a warm-up ([`run`]'s `warm_up`): its time \[s\] and its SQP
    /// iterations.
    pub warm_up: Option<(f64, usize)>,
}

/// Mean of a series.
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Keeps each step's fastest time: `mine[i] = min(mine[i], other[i])`, for
/// runs of a deterministic loop repeated to take the machine's noise out.
pub fn keep_fastest(mine: &mut [f64], other: &[f64]) {
    mine.iter_mut().zip(other).for_each(|(m, o)| *m = m.min(*o));
}

/// Median, 99th percentile and maximum of a series.
pub fn percentiles(v: &[f64]) -> (f64, f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let at = |q: f64| s[((q * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)];
    (at(0.5), at(0.99), *s.last().unwrap_or(&f64::NAN))
}

/// How each step splits its work.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepSplit {
    /// [`RtiSolver::prepare`], then a QP solve in [`RtiSolver::feedback`].
    Rti,
    /// [`RtiSolver::prepare_advanced`] at the state predicted by the model
    /// from the last state and control, then a tangent step in the feedback.
    AdvancedStep,
}

/// S1 (`s2 = false`, 375 steps) or S2 (750 steps), case `case`, with the
/// MPC's `settings` (`SolverSettings::default()` is the shipped solver).
/// `warm_up`: before the loop, [`RtiSolver::solve`] at the initial state
/// with the first step's references, as a controller does before its
/// first deadline; the first step's QP then starts warm instead of cold.
pub fn run(
    s2: bool,
    case: usize,
    steps: Option<usize>,
    settings: SolverSettings,
    split: StepSplit,
    warm_up: bool,
) -> Result<LatencyRun, SolverError> {
    if s2 {
        run_with::<AerialMpcS2>(0.1, case, steps.unwrap_or(750), settings, split, warm_up)
    } else {
        run_with::<AerialMpcS1>(0.2, case, steps.unwrap_or(375), settings, split, warm_up)
    }
}

#[allow(clippy::needless_range_loop, reason = "`k` is the stage, for the state guess at every stage and the control guess before the last")]
fn run_with<M: OcpModel>(
    delta: f64,
    case: usize,
    steps: usize,
    settings: SolverSettings,
    split: StepSplit,
    warm_up: bool,
) -> Result<LatencyRun, SolverError> {
    let refs = s1_references(case);
    let o = s1_observer(case);
    let mut mpc = RtiSolver::<M>::new(settings)?;
    let (w, wn) = stacked_weights(3, true);
    mpc.set_weights_diagonal(&w)?;
    mpc.set_terminal_weight_diagonal(&wn)?;
    mpc.set_parameters_all(&[o[0], o[1], o[2], o[3], 0.0])?;
    let n = mpc.horizon();
    use std::f64::consts::FRAC_PI_2;
    let starts = [[5.0, -1.0, 0.0, FRAC_PI_2], [1.0, -2.5, 0.0, 0.0], [1.0, 2.5, 1.0, -FRAC_PI_2]];
    let mut x = vec![0.0; 12];
    for i in 0..3 {
        for c in 0..4 {
            x[c * 3 + i] = starts[i][c];
        }
    }
    // References on the time grid, headings unwrapped along it.
    let grid = steps + n + 1;
    let mut xr = vec![[0.0; 12]; grid];
    let mut ur = vec![[0.0; 9]; grid];
    let mut prev = [0.0; 3];
    for j in 0..grid {
        let t = j as f64 * delta;
        for (i, c) in refs.iter().enumerate() {
            let st = c.state(t, &o, prev[i]);
            prev[i] = st[3];
            let sp = c.speeds(t, &o);
            for k in 0..4 {
                xr[j][k * 3 + i] = st[k];
            }
            for k in 0..3 {
                ur[j][k * 3 + i] = sp[k];
            }
        }
    }
    let mut run = LatencyRun { min_pair_distance: f64::INFINITY, min_observer_distance: f64::INFINITY, ..Default::default() };
    let mut yref = vec![0.0; 21];
    // The first guess holds the initial state and takes the reference
    // controls: linearized along the references instead (far from the start),
    // the first steps are worse (closed-loop cost 2714.9 against 2613.4 for
    // S1 case 1) and the collision rows are inactive where they matter.
    for k in 0..=n {
        mpc.set_state_guess(k, &x)?;
        if k < n {
            mpc.set_control_guess(k, &ur[k])?;
        }
    }
    let mut next = vec![0.0; 12];
    let p = [o[0], o[1], o[2], o[3], 0.0];
    // The controller's own prediction of the next state (advanced step):
    // the model from the last state under the control applied. The plant is
    // the same Euler model, so here it is exact; the feedback still takes
    // the tangent step to the state that arrives.
    let mut predicted = x.clone();
    let mut set_references = |mpc: &mut RtiSolver<M>, step: usize| -> Result<(), SolverError> {
        for k in 0..n {
            yref[..12].copy_from_slice(&xr[step + k]);
            yref[12..].copy_from_slice(&ur[step + k]);
            mpc.set_reference(k, &yref)?;
        }
        mpc.set_terminal_reference(&xr[step + n])
    };
    if warm_up {
        set_references(&mut mpc, 0)?;
        let t = Instant::now();
        let r = mpc.solve(&x)?;
        run.warm_up = Some((t.elapsed().as_secs_f64(), r.iterations));
    }
    for step in 0..steps {
        set_references(&mut mpc, step)?;
        let t0 = Instant::now();
        match split {
            StepSplit::Rti => mpc.prepare()?,
            StepSplit::AdvancedStep => mpc.prepare_advanced(&predicted)?,
        }
        let t1 = Instant::now();
        let r = mpc.feedback(&x)?;
        let t2 = Instant::now();
        run.preparation.push((t1 - t0).as_secs_f64());
        run.feedback.push((t2 - t1).as_secs_f64());
        run.step.push((t2 - t0).as_secs_f64());
        let tm = mpc.timings();
        run.linearize.push(tm.linearize.as_secs_f64());
        run.qp.push(tm.qp.as_secs_f64());
        run.qp_iterations.push(r.qp_iterations);
        run.failures += (!r.step_taken) as usize;
        let u = mpc.control();
        for i in 0..12 {
            let q = [10.0, 10.0, 10.0, 0.1][i / 3];
            run.closed_loop_cost += q * (x[i] - xr[step][i]).powi(2);
        }
        for j in 0..9 {
            run.closed_loop_cost += 25.0 * (u[j] - ur[step][j]).powi(2);
        }
        M::dynamics(&x, u, &p, &mut predicted)?;
        M::dynamics(&x, u, &p, &mut next)?;
        x.copy_from_slice(&next);
        for i in 0..3 {
            let pi = [x[i], x[3 + i], x[6 + i]];
            run.min_observer_distance = run.min_observer_distance.min((pi[0] * pi[0] + pi[1] * pi[1] + pi[2] * pi[2]).sqrt());
            for j in i + 1..3 {
                let d = ((x[i] - x[j]).powi(2) + (x[3 + i] - x[3 + j]).powi(2) + (x[6 + i] - x[6 + j]).powi(2)).sqrt();
                run.min_pair_distance = run.min_pair_distance.min(d);
            }
        }
        let t3 = Instant::now();
        mpc.shift();
        run.shift.push(t3.elapsed().as_secs_f64());
    }
    Ok(run)
}
