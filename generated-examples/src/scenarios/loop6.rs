//! Algorithm 6.1, the Chapter 6 loop: each sample, every observed robot's
//! MHE on its newest range/bearing reading and odometry, then the
//! centralized MPC from the stacked estimates with the observing robot's
//! latest odometry as parameters, its first controls applied to the
//! simulated plant. Scenarios S1, S2 (aerial) and S3 (ground).

use super::chapter6::{plant_step, s1_observer, s1_references, Circle, Noise, Observer};
use std::f64::consts::{FRAC_PI_2, PI};
use crate::models::relative::{huber_thresholds, initial_guess, input_weights, measurement_weights, NOISE_CASES};
use crate::models::{AerialMpcS1, AerialMpcS2, GroundMhe30, GroundMpcS3, RelativeMhe20, RelativeMhe20Robust, RelativeMhe30, RelativeMhe30Robust};
use ocp_runtime::wrap_angle;
use ocp_runtime::{Ekf, Mhe, MheSettings, OcpModel, QpStatus, RtiSolver, SolverError, SolverSettings};
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::time::Instant;

/// Which scenario of SCENARIOS.md.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scenario {
    /// Three aerial robots at 5 Hz, `N_C = N_E = 20`.
    S1,
    /// The same at 10 Hz, `N_C = N_E = 30`.
    S2,
    /// Two ground robots at 10 Hz.
    S3,
}

/// Faults injected into a run (issue 7), each drawn from its own seeded
/// generator so the fault-free noise stays the same.
#[derive(Clone, Debug, Default)]
pub struct Faults {
    /// Probability that a range/bearing reading is lost.
    pub measurement_loss: f64,
    /// Probability that an odometry packet is lost.
    pub odometry_loss: f64,
    /// `(start, duration)` in seconds during which every packet is lost.
    pub burst: Option<(f64, f64)>,
    /// Probability that a reading is replaced by a wrong one (range uniform
    /// in [0.5, 6] m, angles uniform on the circle).
    pub outlier_rate: f64,
    /// Bias added to every linear-speed odometry channel \[m/s\].
    pub odometry_bias: f64,
    /// From this time on, the observer's speed reading stays frozen \[s\].
    pub freeze_observer_at: Option<f64>,
    /// Start every estimator 1 m off in x and y, 0.3 m in z, pi/2 in heading.
    pub far_initial_estimate: bool,
    /// Infeasible start: robot 2 starts 0.25 m from robot 1 (inside `2 rc`)
    /// and robot 3, where there is one, 0.4 m from the observer (inside
    /// `rc + rp`).
    pub colliding_start: bool,
    /// Robot 2 is given robot 1's reference: the references force the two
    /// through each other for the whole run.
    pub crossing_references: bool,
    /// Seed of the fault draws.
    pub seed: u64,
}

impl LoopConfig {
    /// A scenario with the defaults of the `chapter6` binary: case 1, seed 6,
    /// its full duration, a 0.1 m margin, RTI, the MHEs' observer speeds, no fault.
    pub fn new(scenario: Scenario) -> Self {
        LoopConfig {
            scenario,
            case: 1,
            seed: 6,
            steps: None,
            margin: 0.1,
            mpc_iterations: 1,
            true_state_feedback: false,
            raw_observer_odometry: false,
            robust_mhe: false,
            advanced_step: false,
            faults: Faults::default(),
        }
    }
}

impl Faults {
    /// Whether any fault is set.
    pub fn any(&self) -> bool {
        self.measurement_loss > 0.0
            || self.odometry_loss > 0.0
            || self.burst.is_some()
            || self.outlier_rate > 0.0
            || self.odometry_bias != 0.0
            || self.freeze_observer_at.is_some()
            || self.far_initial_estimate
            || self.colliding_start
            || self.crossing_references
    }
}

/// A run's settings.
#[derive(Clone, Debug)]
pub struct LoopConfig {
    /// Which scenario.
    pub scenario: Scenario,
    /// S1/S2 case (1 or 2); ignored by S3.
    pub case: usize,
    /// Seed of every random draw.
    pub seed: u64,
    /// Samples to run; `None` for the scenario's duration.
    pub steps: Option<usize>,
    /// Added to the collision distances `2 rc` and `rc + rp` in the MPC, for
    /// the estimation error (fixed here: 0.1 m, about two standard
    /// deviations of the relative position error between two robots).
    pub margin: f64,
    /// MPC Gauss-Newton iterations per sample: 1 is RTI; more iterate to
    /// the thesis's KKT tolerance 1e-4 (6.4.3), at most this many.
    pub mpc_iterations: usize,
    /// Feed the MPC the true states instead of the estimates (the MHEs still
    /// run): separates estimation from control in the figures.
    pub true_state_feedback: bool,
    /// Give the MPC the observer's raw odometry reading as its parameters
    /// (the thesis's choice) instead of the MHEs' estimate of the observer's
    /// speeds. The raw reading's yaw-rate noise (0.0873 rad/s) rotates the
    /// predicted relative frame by about 0.4 m/s at 5 m.
    pub raw_observer_odometry: bool,
    /// Huber measurement rows in the MHEs (thresholds 3 sigma), against
    /// outliers; S1 and S2 only (S3 stays least squares).
    pub robust_mhe: bool,
    /// The advanced-step split of the estimators and the MPC: each MHE's
    /// update in two halves ([`ocp_runtime::Mhe::prepare_update`] with the odometry,
    /// [`ocp_runtime::Mhe::finish_update`] with the measurement, a tangent step), and the
    /// MPC's QP solved at the state its model predicts from the last
    /// estimate and control ([`RtiSolver::prepare_advanced`]), its feedback
    /// a tangent step to the new estimate.
    pub advanced_step: bool,
    /// Faults to inject.
    pub faults: Faults,
}

/// One sample of the loop, per robot where it says so.
#[derive(Clone, Debug, Default)]
pub struct Sample {
    /// Time \[s\].
    pub t: f64,
    /// True relative states `(x, y, z, theta)` (z = 0 for ground robots).
    pub truth: Vec<[f64; 4]>,
    /// The MHEs' estimates.
    pub estimate: Vec<[f64; 4]>,
    /// Standard deviations from the estimator's covariance.
    pub estimate_std: Vec<[f64; 4]>,
    /// An EKF's estimates on the same readings (tuned as the MHE; not used by the MPC).
    pub ekf_estimate: Vec<[f64; 4]>,
    /// The references.
    pub reference: Vec<[f64; 4]>,
    /// Applied `(vx, vz, wz)`.
    pub control: Vec<[f64; 3]>,
    /// Seconds per MHE update (with the EKF's on the same readings).
    pub mhe_seconds: Vec<f64>,
    /// With the advanced-step split, seconds from each measurement to its
    /// MHE's estimate ([`ocp_runtime::Mhe::finish_update`]); empty otherwise.
    pub mhe_finish_seconds: Vec<f64>,
    /// Seconds of the MPC preparation.
    pub mpc_preparation: f64,
    /// Seconds of the MPC feedback (with any further iterations).
    pub mpc_feedback: f64,
    /// The MPC QP's outcome.
    pub qp_status: Option<QpStatus>,
    /// The MPC QP's iterations.
    pub qp_iterations: u32,
    /// The largest slack of a soft constraint.
    pub max_slack: f64,
}

/// Mean and maximum of a series.
#[derive(Clone, Copy, Debug, Default)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Maximum.
    pub max: f64,
}

impl Stat {
    /// Mean and maximum of `v`.
    pub fn of(v: impl IntoIterator<Item = f64>) -> Stat {
        let (mut s, mut m, mut n) = (0.0, f64::NEG_INFINITY, 0usize);
        for x in v {
            s += x;
            m = m.max(x);
            n += 1;
        }
        Stat { mean: if n > 0 { s / n as f64 } else { f64::NAN }, max: m }
    }
}

/// What the summary tables report.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    /// Observed robots.
    pub robots: usize,
    /// Sample time \[s\].
    pub delta: f64,
    /// MPC horizon.
    pub horizon: usize,
    /// MHE window.
    pub window: usize,
    /// Per robot: estimation RMSE and worst error after the first second (position, orientation).
    pub est_rmse: Vec<(f64, f64)>,
    /// Per robot: the side-by-side EKF's estimation RMSE after the first second.
    pub ekf_rmse: Vec<(f64, f64)>,
    /// Readings lost (measurements, odometry packets) and replaced by outliers.
    pub lost_measurements: usize,
    /// Odometry packets lost.
    pub lost_odometry: usize,
    /// Readings replaced by outliers.
    pub outliers: usize,
    /// Per robot: worst estimation error after the first second (position, orientation).
    pub est_worst: Vec<(f64, f64)>,
    /// Per robot: tracking RMSE and worst error over the second half of the run.
    pub track_rmse: Vec<(f64, f64)>,
    /// Per robot: worst tracking error over the second half (position, orientation).
    pub track_worst: Vec<(f64, f64)>,
    /// Smallest true distance between two robots.
    pub min_pair_distance: f64,
    /// Its limit `2 rc`.
    pub pair_limit: f64,
    /// The safety margin the MPC added.
    pub margin: f64,
    /// Smallest true distance to the observer.
    pub min_observer_distance: f64,
    /// Its limit `rc + rp`.
    pub observer_limit: f64,
    /// Largest violation of the control bounds (6.12).
    pub worst_control_violation: f64,
    /// Steps with a softened soft constraint.
    pub softened_steps: usize,
    /// Steps whose QP failed, with the status.
    pub qp_failures: Vec<(usize, QpStatus)>,
    /// Steps longer than the sample time.
    pub deadline_overruns: usize,
    /// Per robot: MHE time per update.
    pub mhe_time: Vec<Stat>,
    /// Per robot, with the advanced-step split: time from the measurement
    /// to the MHE's estimate (empty without the split).
    pub mhe_finish_time: Vec<Stat>,
    /// With the advanced-step split: time from the measurements to the
    /// control, the MHEs' second halves and the MPC's feedback.
    pub measurement_to_control: Option<Stat>,
    /// MPC preparation time.
    pub mpc_preparation: Stat,
    /// MPC feedback time.
    pub mpc_feedback: Stat,
    /// MPC time.
    pub mpc_total: Stat,
    /// Whole step time.
    pub total: Stat,
    /// MPC QP iterations.
    pub qp_iterations: Stat,
}

/// How a scenario's robots are laid out in the MPC's stacked vectors.
struct Layout {
    robots: usize,
    aerial: bool,
}

impl Layout {
    /// Components per robot of the MPC state: `(x, y, z, theta)` or `(x, y, theta)`.
    fn state_comps(&self) -> &'static [usize] {
        if self.aerial {
            &[0, 1, 2, 3]
        } else {
            &[0, 1, 3]
        }
    }
    /// Components of `(vx, vz, wz)` the MPC controls.
    fn control_comps(&self) -> &'static [usize] {
        if self.aerial {
            &[0, 1, 2]
        } else {
            &[0, 2]
        }
    }
}

struct ScenarioData {
    refs: Vec<Circle>,
    x0: Vec<[f64; 4]>,
    observer: Observer,
    delta: f64,
    duration: f64,
    rc: f64,
    rp: f64,
}

fn scenario_data(cfg: &LoopConfig) -> ScenarioData {
    use std::f64::consts::FRAC_PI_2;
    match cfg.scenario {
        Scenario::S1 | Scenario::S2 => ScenarioData {
            refs: s1_references(cfg.case).to_vec(),
            x0: vec![[5.0, -1.0, 0.0, FRAC_PI_2], [1.0, -2.5, 0.0, 0.0], [1.0, 2.5, 1.0, -FRAC_PI_2]],
            observer: s1_observer(cfg.case),
            delta: if cfg.scenario == Scenario::S1 { 0.2 } else { 0.1 },
            duration: 75.0,
            rc: 0.225,
            rp: 0.3,
        },
        Scenario::S3 => ScenarioData {
            refs: vec![
                Circle { cx: 2.0, cy: 0.0, a: 1.2, w: 0.15, z: 0.0 },
                Circle { cx: 2.0, cy: -0.9, a: 1.2, w: 0.2, z: 0.0 },
            ],
            x0: vec![[1.0, 1.5, 0.0, 0.0], [1.0, -1.5, 0.0, 0.0]],
            observer: [0.0; 4],
            delta: 0.1,
            duration: 65.0,
            rc: 0.5,
            rp: 0.3,
        },
    }
}

/// Runs one scenario to the end; `progress` is called after every sample.
pub fn run(cfg: &LoopConfig, progress: impl FnMut(usize, usize)) -> Result<(Vec<Sample>, Summary), SolverError> {
    match cfg.scenario {
        Scenario::S1 if cfg.robust_mhe => run_with::<AerialMpcS1, RelativeMhe20Robust>(cfg, progress),
        Scenario::S2 if cfg.robust_mhe => run_with::<AerialMpcS2, RelativeMhe30Robust>(cfg, progress),
        Scenario::S1 => run_with::<AerialMpcS1, RelativeMhe20>(cfg, progress),
        Scenario::S2 => run_with::<AerialMpcS2, RelativeMhe30>(cfg, progress),
        Scenario::S3 => run_with::<GroundMpcS3, GroundMhe30>(cfg, progress),
    }
}

/// The weights (6.15) in the order of the stacked residuals: per robot
/// `Q = diag(10, 10, 10, 0.1)`, `R = diag(25, 25, 25)`, `P = diag(50, 50, 50, 0.5)`,
/// ground robots without the z entries. Returns the stage and terminal diagonals.
pub fn stacked_weights(robots: usize, aerial: bool) -> (Vec<f64>, Vec<f64>) {
    let lay = Layout { robots, aerial };
    let (q, r, p) = ([10.0, 10.0, 10.0, 0.1], [25.0, 25.0, 25.0], [50.0, 50.0, 50.0, 0.5]);
    let (mut w, mut wn) = (Vec::new(), Vec::new());
    for &c in lay.state_comps() {
        for _ in 0..robots {
            w.push(q[c]);
            wn.push(p[c]);
        }
    }
    for &c in lay.control_comps() {
        for _ in 0..robots {
            w.push(r[c]);
        }
    }
    (w, wn)
}

/// The infeasibility faults: starts inside the collision limits, and
/// references that ask two robots to be at the same place.
fn apply_infeasibility(sc: &mut ScenarioData, f: &Faults) {
    if f.colliding_start && sc.x0.len() > 1 {
        let mut x = sc.x0[0];
        x[1] += 0.25;
        sc.x0[1] = x;
        if sc.x0.len() > 2 {
            sc.x0[2] = [0.4, 0.0, sc.x0[2][2].min(0.1), sc.x0[2][3]];
        }
    }
    if f.crossing_references && sc.refs.len() > 1 {
        sc.refs[1] = sc.refs[0];
    }
}

fn run_with<Mpc: OcpModel, Est: OcpModel>(
    cfg: &LoopConfig,
    mut progress: impl FnMut(usize, usize),
) -> Result<(Vec<Sample>, Summary), SolverError> {
    let mut sc = scenario_data(cfg);
    apply_infeasibility(&mut sc, &cfg.faults);
    let lay = Layout { robots: sc.refs.len(), aerial: cfg.scenario != Scenario::S3 };
    let m = lay.robots;
    let delta = sc.delta;
    let steps = cfg.steps.unwrap_or((sc.duration / delta).round() as usize);
    let (sigma_r, sigma_a) = NOISE_CASES[1];
    let noise = Noise::new(sigma_r, sigma_a);
    let mut rng = StdRng::seed_from_u64(cfg.seed);
    let mut fault_rng = StdRng::seed_from_u64(cfg.faults.seed ^ 0x5eed_fa17);
    let f = &cfg.faults;
    let (mut lost_y, mut lost_u, mut outliers) = (0usize, 0usize, 0usize);

    // One MHE per observed robot: its measurement and input weights.
    let nm = Est::NMEAS;
    let meas_w = &measurement_weights(sigma_r, sigma_a)[..nm];
    let in_w_all = input_weights(); // (vx, vz, wz, vxo, vzo, wzo)
    let in_idx: &[usize] = if lay.aerial { &[0, 1, 2, 3, 4, 5] } else { &[0, 2, 3, 5] };
    let in_w: Vec<f64> = in_idx.iter().map(|&i| in_w_all[i]).collect();
    let mut mhes = Vec::new();
    let mut ekfs = Vec::new();
    // The EKF tuned as the MHE: covariances the inverses of its weights.
    let ekf_in: Vec<f64> = in_w.iter().map(|w| (1.0 / w).sqrt()).collect();
    let ekf_meas: Vec<f64> = meas_w.iter().map(|w| (1.0 / w).sqrt()).collect();
    for _ in 0..m {
        let mut mhe = Mhe::<Est>::new(MheSettings::default(), meas_w, &in_w)?;
        if Est::MEASUREMENT_HUBER.iter().any(|k| k.is_finite()) {
            mhe.set_huber_thresholds(&huber_thresholds(sigma_r, sigma_a, 3.0)[..nm])?;
        }
        mhes.push(mhe);
        ekfs.push(Ekf::<Est>::new(&ekf_in, &ekf_meas)?);
    }
    let mut last_u: Vec<Vec<f64>> = vec![vec![0.0; in_idx.len()]; m];
    let mut frozen_observer: Option<[f64; 6]> = None;
    let prior_std = [0.2, 0.2, 0.2, 1.0];
    let est_comps = lay.state_comps();
    let nxe = Est::NX;
    let mut a0 = vec![0.0; nxe * nxe];
    for (k, &c) in est_comps.iter().enumerate() {
        a0[k * (nxe + 1)] = 1.0 / prior_std[c];
    }

    let settings = SolverSettings::default().max_iterations(cfg.mpc_iterations.max(1)).kkt_tolerance(1e-4);
    let mut mpc = RtiSolver::<Mpc>::new(settings)?;
    let (w, wn) = stacked_weights(m, lay.aerial);
    mpc.set_weights_diagonal(&w)?;
    mpc.set_terminal_weight_diagonal(&wn)?;
    let n = mpc.horizon();
    let (nx, nu) = (Mpc::NX, Mpc::NU);

    let mut truth = sc.x0.clone();
    let mut theta_ref_prev: Vec<f64> = sc.refs.iter().map(|c| c.state(0.0, &sc.observer, 0.0)[3]).collect();
    let mut odometry: Vec<[f64; 6]> = vec![[0.0; 6]; m];
    let mut observer_reading = sc.observer;
    let mut samples = Vec::with_capacity(steps + 1);
    let mut x0 = vec![0.0; nx];
    let mut yref = vec![0.0; Mpc::NY];
    let mut yref_n = vec![0.0; Mpc::NYN];
    let mut guess_x = vec![0.0; nx];
    let mut guess_u = vec![0.0; nu];
    // The MPC's prediction of the next initial state (advanced step).
    let mut predicted: Option<Vec<f64>> = None;

    for step in 0..=steps {
        let t = step as f64 * delta;
        let mut s = Sample { t, truth: truth.clone(), ..Sample::default() };
        // 1. The estimators.
        let in_burst = f.burst.is_some_and(|(b, d)| t >= b && t < b + d);
        for i in 0..m {
            let mut y4 = noise.measurement(&truth[i], &mut rng);
            use rand::Rng;
            if f.outlier_rate > 0.0 && fault_rng.gen::<f64>() < f.outlier_rate {
                y4 = [fault_rng.gen_range(0.5..6.0), fault_rng.gen_range(-PI..PI), fault_rng.gen_range(-1.5..1.5)];
                outliers += 1;
            }
            let y_lost = step > 0 && (in_burst || (f.measurement_loss > 0.0 && fault_rng.gen::<f64>() < f.measurement_loss));
            let u_lost = step > 0 && (in_burst || (f.odometry_loss > 0.0 && fault_rng.gen::<f64>() < f.odometry_loss));
            lost_y += y_lost as usize;
            lost_u += u_lost as usize;
            // Ground robots (z = 0) read range and azimuth only.
            let y = &y4[..nm];
            let t0 = Instant::now();
            if step == 0 {
                let mut g = if lay.aerial { initial_guess(y).to_vec() } else { vec![y[0] * y[1].cos(), y[0] * y[1].sin(), 0.0] };
                if f.far_initial_estimate {
                    let offsets: &[f64] = if lay.aerial { &[1.0, 1.0, 0.3, FRAC_PI_2] } else { &[1.0, 1.0, FRAC_PI_2] };
                    for (v, o) in g.iter_mut().zip(offsets) {
                        *v += o;
                    }
                }
                mhes[i].initialize(&g, &a0)?;
                mhes[i].update(Some(y), None)?;
                let mut p0 = a0.clone();
                for k in 0..nxe {
                    p0[k * (nxe + 1)] = 1.0 / a0[k * (nxe + 1)];
                }
                ekfs[i].initialize(&g, &p0)?;
                ekfs[i].correct(y)?;
            } else {
                let u: Vec<f64> = in_idx.iter().map(|&k| odometry[i][k]).collect();
                let (y_read, u_read) = (if y_lost { None } else { Some(y) }, if u_lost { None } else { Some(&u[..]) });
                if cfg.advanced_step {
                    mhes[i].prepare_update(u_read)?;
                    let tf = Instant::now();
                    mhes[i].finish_update(y_read)?;
                    s.mhe_finish_seconds.push(tf.elapsed().as_secs_f64());
                } else {
                    mhes[i].update(y_read, u_read)?;
                }
                // The EKF holds its last input reading through a lost packet.
                if !u_lost {
                    last_u[i].copy_from_slice(&u);
                }
                ekfs[i].predict(&last_u[i])?;
                if !y_lost {
                    ekfs[i].correct(y)?;
                }
            }
            s.mhe_seconds.push(t0.elapsed().as_secs_f64());
            let mut ek = [0.0; 4];
            for (k, &c) in est_comps.iter().enumerate() {
                ek[c] = ekfs[i].estimate()[k];
            }
            s.ekf_estimate.push(ek);
            let e = mhes[i].estimate();
            let cov = mhes[i].covariance();
            let (mut est, mut sd) = ([0.0; 4], [0.0; 4]);
            for (k, &c) in est_comps.iter().enumerate() {
                est[c] = e[k];
                sd[c] = cov[(k, k)].max(0.0).sqrt();
            }
            s.estimate.push(est);
            s.estimate_std.push(sd);
        }
        // 2. The MPC from the stacked estimates.
        for (kc, &c) in est_comps.iter().enumerate() {
            for i in 0..m {
                x0[kc * m + i] = if cfg.true_state_feedback { truth[i][c] } else { s.estimate[i][c] };
            }
        }
        // The observer's speeds, fixed over the horizon (6.7): by default the
        // MHEs' estimates (every MHE estimates them), averaged over the
        // window's intervals that hold data and over the robots.
        let mut obs = observer_reading;
        if !cfg.raw_observer_odometry && step > 0 {
            let (ivxo, ivzo, iwzo) = if lay.aerial { (3, Some(4), 5) } else { (2, None, 3) };
            let window = mhes[0].window();
            let first = window.saturating_sub(step);
            let mean = |i: usize| {
                let total: f64 = mhes.iter().map(|h| (first..window).map(|k| h.input_estimate(k)[i]).sum::<f64>()).sum();
                total / (m * (window - first)) as f64
            };
            obs = [mean(ivxo), 0.0, ivzo.map_or(0.0, mean), mean(iwzo)];
        }
        let p = [obs[0], obs[1], obs[2], obs[3], cfg.margin];
        mpc.set_parameters_all(&p)?;
        for k in 0..=n {
            let tk = t + k as f64 * delta;
            for i in 0..m {
                // Headings unwrapped along time and along the horizon.
                let theta_kc = est_comps.len() - 1;
                let prev = if k == 0 { theta_ref_prev[i] } else { yref[theta_kc * m + i] };
                let st = sc.refs[i].state(tk, &sc.observer, prev);
                if k == 0 {
                    theta_ref_prev[i] = st[3];
                    s.reference.push(st);
                }
                let sp = sc.refs[i].speeds(tk, &sc.observer);
                for (kc, &c) in est_comps.iter().enumerate() {
                    let v = st[c];
                    if k < n {
                        yref[kc * m + i] = v;
                    }
                    if k == n {
                        yref_n[kc * m + i] = v;
                    }
                    // The first guess holds the initial state: linearized
                    // there, the collision rows push robots that start too
                    // close apart. (Linearized along the references, which
                    // are far apart, they are inactive, and the first step
                    // drove two robots through each other.)
                    if step == 0 && k <= n {
                        guess_x[kc * m + i] = x0[kc * m + i];
                    }
                }
                for (kc, &c) in lay.control_comps().iter().enumerate() {
                    yref[nx + kc * m + i] = sp[c];
                    if step == 0 {
                        guess_u[kc * m + i] = sp[c];
                    }
                }
            }
            if k < n {
                mpc.set_reference(k, &yref)?;
            }
            if step == 0 {
                mpc.set_state_guess(k, &guess_x)?;
                if k < n {
                    mpc.set_control_guess(k, &guess_u)?;
                }
            }
        }
        mpc.set_terminal_reference(&yref_n)?;
        let tp = Instant::now();
        match predicted.as_deref() {
            Some(xp) if cfg.advanced_step => mpc.prepare_advanced(xp)?,
            _ => mpc.prepare()?,
        }
        s.mpc_preparation = tp.elapsed().as_secs_f64();
        let tf = Instant::now();
        let mut report = mpc.feedback(&x0)?;
        // Further iterations (prepare + feedback) count as feedback time.
        for _ in 1..cfg.mpc_iterations {
            if !report.step_taken || report.kkt < 1e-4 {
                break;
            }
            mpc.prepare()?;
            report = mpc.feedback(&x0)?;
        }
        s.mpc_feedback = tf.elapsed().as_secs_f64();
        s.qp_status = Some(report.qp_status);
        s.qp_iterations = report.qp_iterations;
        s.max_slack = report.max_slack;
        // 3. Apply the first controls; the plant moves; odometry reads them back.
        let u = mpc.control();
        if cfg.advanced_step {
            let xp = predicted.get_or_insert_with(|| vec![0.0; nx]);
            Mpc::dynamics(&x0, u, &p, xp)?;
        }
        for i in 0..m {
            let mut ui = [0.0; 3];
            for (kc, &c) in lay.control_comps().iter().enumerate() {
                ui[c] = u[kc * m + i];
            }
            s.control.push(ui);
            odometry[i] = noise.odometry(&ui, &sc.observer, &mut rng);
            for k in [0, 1, 3, 4] {
                odometry[i][k] += f.odometry_bias;
            }
            if let Some(frozen) = frozen_observer {
                odometry[i][3..6].copy_from_slice(&frozen[3..6]);
            }
            plant_step(&mut truth[i], &ui, &sc.observer, delta);
            if !lay.aerial {
                truth[i][2] = 0.0;
            }
        }
        let o = noise.odometry(&[0.0; 3], &sc.observer, &mut rng);
        observer_reading = [o[3], 0.0, if lay.aerial { o[4] } else { 0.0 }, o[5]];
        if f.freeze_observer_at.is_some_and(|tf| t >= tf) {
            let frozen = *frozen_observer.get_or_insert(odometry[0]);
            observer_reading = [frozen[3], 0.0, frozen[4], frozen[5]];
        }
        mpc.shift();
        samples.push(s);
        progress(step, steps);
    }
    let mut summary = summarize(&samples, &lay, &sc, n, mhes[0].window());
    summary.margin = cfg.margin;
    (summary.lost_measurements, summary.lost_odometry, summary.outliers) = (lost_y, lost_u, outliers);
    Ok((samples, summary))
}

fn summarize(samples: &[Sample], lay: &Layout, sc: &ScenarioData, n: usize, window: usize) -> Summary {
    let m = lay.robots;
    let delta = sc.delta;
    let mut sum = Summary {
        robots: m,
        delta,
        horizon: n,
        window,
        pair_limit: 2.0 * sc.rc,
        observer_limit: sc.rc + sc.rp,
        min_pair_distance: f64::INFINITY,
        min_observer_distance: f64::INFINITY,
        ..Summary::default()
    };
    let pos_err = |a: &[f64; 4], b: &[f64; 4]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let half = samples.len() / 2;
    for i in 0..m {
        let est: Vec<(f64, f64)> = samples
            .iter()
            .filter(|s| s.t >= 1.0)
            .map(|s| (pos_err(&s.estimate[i], &s.truth[i]), wrap_angle(s.estimate[i][3] - s.truth[i][3]).abs()))
            .collect();
        let track: Vec<(f64, f64)> = samples[half..]
            .iter()
            .map(|s| (pos_err(&s.truth[i], &s.reference[i]), wrap_angle(s.truth[i][3] - s.reference[i][3]).abs()))
            .collect();
        let rms = |v: &[(f64, f64)]| {
            let k = v.len().max(1) as f64;
            ((v.iter().map(|e| e.0 * e.0).sum::<f64>() / k).sqrt(), (v.iter().map(|e| e.1 * e.1).sum::<f64>() / k).sqrt())
        };
        let worst = |v: &[(f64, f64)]| (v.iter().map(|e| e.0).fold(0.0, f64::max), v.iter().map(|e| e.1).fold(0.0, f64::max));
        sum.est_rmse.push(rms(&est));
        let ekf: Vec<(f64, f64)> = samples
            .iter()
            .filter(|s| s.t >= 1.0)
            .map(|s| (pos_err(&s.ekf_estimate[i], &s.truth[i]), wrap_angle(s.ekf_estimate[i][3] - s.truth[i][3]).abs()))
            .collect();
        sum.ekf_rmse.push(rms(&ekf));
        sum.est_worst.push(worst(&est));
        sum.track_rmse.push(rms(&track));
        sum.track_worst.push(worst(&track));
        sum.mhe_time.push(Stat::of(samples.iter().map(|s| s.mhe_seconds[i])));
        if samples.iter().skip(1).all(|s| s.mhe_finish_seconds.len() == m) && samples.len() > 1 {
            sum.mhe_finish_time.push(Stat::of(samples.iter().skip(1).map(|s| s.mhe_finish_seconds[i])));
        }
    }
    let limits: [(f64, f64); 3] = [(-0.25, 0.6), (-0.25, 0.6), (-0.7, 0.7)];
    for s in samples {
        for i in 0..m {
            let p = &s.truth[i];
            sum.min_observer_distance = sum.min_observer_distance.min((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt());
            for j in i + 1..m {
                sum.min_pair_distance = sum.min_pair_distance.min(pos_err(&s.truth[i], &s.truth[j]));
            }
            for c in 0..3 {
                let (lo, hi) = limits[c];
                let u = s.control[i][c];
                sum.worst_control_violation = sum.worst_control_violation.max(lo - u).max(u - hi);
            }
        }
        if s.max_slack > 1e-6 {
            sum.softened_steps += 1;
        }
        if let Some(st) = s.qp_status {
            if !st.is_usable() {
                sum.qp_failures.push(((s.t / delta).round() as usize, st));
            }
        }
        let total = s.mhe_seconds.iter().sum::<f64>() + s.mpc_preparation + s.mpc_feedback;
        if total > delta {
            sum.deadline_overruns += 1;
        }
    }
    sum.mpc_preparation = Stat::of(samples.iter().map(|s| s.mpc_preparation));
    sum.mpc_feedback = Stat::of(samples.iter().map(|s| s.mpc_feedback));
    sum.mpc_total = Stat::of(samples.iter().map(|s| s.mpc_preparation + s.mpc_feedback));
    sum.qp_iterations = Stat::of(samples.iter().map(|s| s.qp_iterations as f64));
    sum.total = Stat::of(samples.iter().map(|s| s.mhe_seconds.iter().sum::<f64>() + s.mpc_preparation + s.mpc_feedback));
    if !sum.mhe_finish_time.is_empty() {
        // From the second step: the first has no prediction to start from.
        let latency = samples.iter().skip(1).map(|s| s.mhe_finish_seconds.iter().sum::<f64>() + s.mpc_feedback);
        sum.measurement_to_control = Some(Stat::of(latency));
    }
    sum
}
