//! What a run of the Chapter 6 loop is given: the scenario, its faults and
//! options, the scenario's data (references, initial states, observer,
//! limits), and how its robots are laid out in the MPC's vectors.

use super::plant::{s1_observer, s1_references, Circle, Observer};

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
    /// estimate and control ([`ocp_runtime::RtiSolver::prepare_advanced`]), its feedback
    /// a tangent step to the new estimate.
    pub advanced_step: bool,
    /// Faults to inject.
    pub faults: Faults,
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

/// How a scenario's robots are laid out in the MPC's stacked vectors.
pub(super) struct Layout {
    pub(super) robots: usize,
    pub(super) aerial: bool,
}

impl Layout {
    /// Components per robot of the MPC state: `(x, y, z, theta)` or `(x, y, theta)`.
    pub(super) fn state_comps(&self) -> &'static [usize] {
        if self.aerial {
            &[0, 1, 2, 3]
        } else {
            &[0, 1, 3]
        }
    }
    /// Components of `(vx, vz, wz)` the MPC controls.
    pub(super) fn control_comps(&self) -> &'static [usize] {
        if self.aerial {
            &[0, 1, 2]
        } else {
            &[0, 2]
        }
    }
}

/// A scenario's references, initial states, observer speeds, sample
/// time, duration and collision radii (robot `rc`, observer `rp`).
pub(super) struct ScenarioData {
    pub(super) refs: Vec<Circle>,
    pub(super) x0: Vec<[f64; 4]>,
    pub(super) observer: Observer,
    pub(super) delta: f64,
    pub(super) duration: f64,
    pub(super) rc: f64,
    pub(super) rp: f64,
}

pub(super) fn scenario_data(cfg: &LoopConfig) -> ScenarioData {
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
            refs: vec![Circle { cx: 2.0, cy: 0.0, a: 1.2, w: 0.15, z: 0.0 }, Circle { cx: 2.0, cy: -0.9, a: 1.2, w: 0.2, z: 0.0 }],
            x0: vec![[1.0, 1.5, 0.0, 0.0], [1.0, -1.5, 0.0, 0.0]],
            observer: [0.0; 4],
            delta: 0.1,
            duration: 65.0,
            rc: 0.5,
            rp: 0.3,
        },
    }
}

/// The infeasibility faults: starts inside the collision limits, and
/// references that ask two robots to be at the same place.
pub(super) fn apply_infeasibility(sc: &mut ScenarioData, f: &Faults) {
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
