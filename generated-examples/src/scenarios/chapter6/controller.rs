//! The centralized MPC of the loop: the stacked initial state, the
//! observer's speeds as parameters, the references and first guess along
//! the horizon, and one RTI step (or more iterations) per sample.

use super::config::{Layout, LoopConfig, ScenarioData};
use super::summary::{Sample, COLLISION_ACTIVE_BAND};
use ocp_runtime::{wrap_angle, Globalization, Hessian, OcpModel, RtiSolver, SolverError, SolverSettings};
use std::time::Instant;

/// The MPC and the vectors it is given every sample.
pub(super) struct Controller<Mpc: OcpModel> {
    pub mpc: RtiSolver<Mpc>,
    x0: Vec<f64>,
    yref: Vec<f64>,
    yref_n: Vec<f64>,
    guess_x: Vec<f64>,
    guess_u: Vec<f64>,
    /// The parameters: the observer's speeds and the safety margin.
    p: [f64; 5],
    /// Each robot's reference heading at the last sample, to unwrap it.
    theta_ref_prev: Vec<f64>,
    /// The MPC's prediction of the next initial state (advanced step).
    predicted: Option<Vec<f64>>,
    /// The controls applied: the MPC's, or a blind robot's reference speeds.
    applied: Vec<f64>,
}

impl<Mpc: OcpModel> Controller<Mpc> {
    /// The MPC with the weights (6.15) for `lay`'s robots.
    pub fn new(cfg: &LoopConfig, lay: &Layout, sc: &ScenarioData) -> Result<Self, SolverError> {
        // The thesis's iterations: full Gauss-Newton steps, whatever `solve`'s default.
        let settings = SolverSettings::default()
            .hessian(Hessian::GaussNewton)
            .max_iterations(cfg.mpc_iterations.max(1))
            .kkt_tolerance(1e-4)
            .globalization(Globalization::FullStep);
        let mut mpc = RtiSolver::<Mpc>::new(settings)?;
        let (w, wn) = super::stacked_weights(lay.robots, lay.aerial);
        mpc.set_weights_diagonal(&w)?;
        mpc.set_terminal_weight_diagonal(&wn)?;
        let (nx, nu) = (Mpc::NX, Mpc::NU);
        Ok(Controller {
            mpc,
            x0: vec![0.0; nx],
            yref: vec![0.0; Mpc::NY],
            yref_n: vec![0.0; Mpc::NYN],
            guess_x: vec![0.0; nx],
            guess_u: vec![0.0; nu],
            p: [0.0; 5],
            theta_ref_prev: sc.refs.iter().map(|c| c.state(0.0, &sc.observer, 0.0)[3]).collect(),
            predicted: None,
            applied: vec![0.0; nu],
        })
    }

    /// The stacked initial state: the estimates of `s`, or the true states,
    /// each heading moved by whole turns to within half a turn of the
    /// robot's reference heading. (An estimator that restarts finds the
    /// heading only modulo a turn; unmoved, a whole turn's difference would
    /// make the MPC spin the robot around.)
    pub fn set_initial_state(&mut self, s: &Sample, lay: &Layout, true_state: bool) {
        let m = lay.robots;
        let theta_kc = lay.state_comps().len() - 1;
        for (kc, &c) in lay.state_comps().iter().enumerate() {
            for i in 0..m {
                let v = if true_state { s.truth[i][c] } else { s.estimate[i][c] };
                let off = v - self.theta_ref_prev[i];
                let turned = kc == theta_kc && off.abs() > std::f64::consts::PI;
                self.x0[kc * m + i] = if turned { self.theta_ref_prev[i] + wrap_angle(off) } else { v };
            }
        }
    }

    /// The parameters: the observer's speeds `obs`, fixed over the horizon
    /// (6.7), and the safety margin.
    pub fn set_parameters(&mut self, obs: [f64; 4], margin: f64) -> Result<(), SolverError> {
        self.p = [obs[0], obs[1], obs[2], obs[3], margin];
        self.mpc.set_parameters_all(&self.p)
    }

    /// The references of every stage from time `t`, with headings unwrapped
    /// along time and along the horizon; at the first sample also the
    /// first guess. The references and their speeds at `t` go into `s`.
    pub fn set_references(&mut self, step: usize, t: f64, sc: &ScenarioData, lay: &Layout, s: &mut Sample) -> Result<(), SolverError> {
        let (m, n, nx) = (lay.robots, self.mpc.horizon(), Mpc::NX);
        let est_comps = lay.state_comps();
        for k in 0..=n {
            let tk = t + k as f64 * sc.delta;
            for i in 0..m {
                let theta_kc = est_comps.len() - 1;
                let prev = if k == 0 { self.theta_ref_prev[i] } else { self.yref[theta_kc * m + i] };
                let st = sc.refs[i].state(tk, &sc.observer, prev);
                if k == 0 {
                    self.theta_ref_prev[i] = st[3];
                    s.reference.push(st);
                }
                let sp = sc.refs[i].speeds(tk, &sc.observer);
                if k == 0 {
                    s.reference_speeds.push(sp);
                }
                for (kc, &c) in est_comps.iter().enumerate() {
                    let v = st[c];
                    if k < n {
                        self.yref[kc * m + i] = v;
                    }
                    if k == n {
                        self.yref_n[kc * m + i] = v;
                    }
                    // The first guess holds the initial state: linearized
                    // there, the collision rows push robots that start too
                    // close apart. (Linearized along the references, which
                    // are far apart, they are inactive, and the first step
                    // drove two robots through each other.)
                    if step == 0 && k <= n {
                        self.guess_x[kc * m + i] = self.x0[kc * m + i];
                    }
                }
                for (kc, &c) in lay.control_comps().iter().enumerate() {
                    self.yref[nx + kc * m + i] = sp[c];
                    if step == 0 {
                        self.guess_u[kc * m + i] = sp[c];
                    }
                }
            }
            if k < n {
                self.mpc.set_reference(k, &self.yref)?;
            }
            if step == 0 {
                self.mpc.set_state_guess(k, &self.guess_x)?;
                if k < n {
                    self.mpc.set_control_guess(k, &self.guess_u)?;
                }
            }
        }
        self.mpc.set_terminal_reference(&self.yref_n)
    }

    /// One sample's MPC: the preparation (advanced: at the predicted
    /// state), the feedback, and, with `mpc_iterations > 1`, further
    /// iterations to the KKT tolerance 1e-4 (counted as feedback time).
    /// Times and the QP's report go into `s`.
    pub fn solve(&mut self, cfg: &LoopConfig, s: &mut Sample) -> Result<(), SolverError> {
        let tp = Instant::now();
        match self.predicted.as_deref() {
            Some(xp) if cfg.advanced_step => self.mpc.prepare_advanced(xp)?,
            _ => self.mpc.prepare()?,
        }
        s.mpc_preparation = tp.elapsed().as_secs_f64();
        let tf = Instant::now();
        let mut report = self.mpc.feedback(&self.x0)?;
        for _ in 1..cfg.mpc_iterations {
            if !report.step_taken || report.kkt < 1e-4 {
                break;
            }
            self.mpc.prepare()?;
            report = self.mpc.feedback(&self.x0)?;
        }
        s.mpc_feedback = tf.elapsed().as_secs_f64();
        s.qp_status = Some(report.qp_status);
        s.qp_iterations = report.qp_iterations;
        s.max_slack = report.max_slack;
        Ok(())
    }

    /// Whether a collision row of the MPC's plan (stages `1..=N`) is within
    /// [`COLLISION_ACTIVE_BAND`] of its distance: `2 rc + margin` between
    /// robots, `rc + rp + margin` to the observer at the origin.
    pub fn collision_active(&self, lay: &Layout, sc: &ScenarioData, margin: f64) -> Result<bool, SolverError> {
        let m = lay.robots;
        let dims = lay.state_comps().len() - 1;
        let pos = |x: &[f64], i: usize, d: usize| x[d * m + i];
        for k in 1..=self.mpc.horizon() {
            let x = self.mpc.state(k)?;
            for i in 0..m {
                let to_observer = (0..dims).map(|d| pos(x, i, d).powi(2)).sum::<f64>().sqrt();
                if to_observer <= sc.rc + sc.rp + margin + COLLISION_ACTIVE_BAND {
                    return Ok(true);
                }
                for j in i + 1..m {
                    let apart = (0..dims).map(|d| (pos(x, i, d) - pos(x, j, d)).powi(2)).sum::<f64>().sqrt();
                    if apart <= 2.0 * sc.rc + margin + COLLISION_ACTIVE_BAND {
                        return Ok(true);
                    }
                }
            }
        }
        Ok(false)
    }

    /// The stacked controls to apply at time `t`: the MPC's, except that a
    /// robot flagged in `blind` (its estimate is dead reckoning, see
    /// [`super::estimators::Estimators::stale`]) gets its reference's speeds.
    /// Steering on an estimate that has drifted drives the robot after the
    /// drift, out of the sensors' region; the reference's speeds keep it
    /// near its reference until it is measured again. With the advanced
    /// step, the next initial state is predicted from these controls.
    pub fn applied_controls(
        &mut self,
        cfg: &LoopConfig,
        blind: &[bool],
        t: f64,
        sc: &ScenarioData,
        lay: &Layout,
    ) -> Result<&[f64], SolverError> {
        let m = lay.robots;
        self.applied.copy_from_slice(self.mpc.control());
        for (i, _) in blind.iter().enumerate().filter(|(_, &b)| b) {
            let sp = sc.refs[i].speeds(t, &sc.observer);
            for (kc, &c) in lay.control_comps().iter().enumerate() {
                self.applied[kc * m + i] = sp[c];
            }
        }
        if cfg.advanced_step {
            let xp = self.predicted.get_or_insert_with(|| vec![0.0; Mpc::NX]);
            Mpc::dynamics(&self.x0, &self.applied, &self.p, xp)?;
        }
        Ok(&self.applied)
    }
}
