//! S4, Section 6.5.1: MHE against EKF. Three aerial robots fly open loop
//! with S1 case 1's reference speeds from S1's true initial positions, each
//! run drawing every robot's initial orientation uniformly from
//! `[-pi, pi)`, unknown to both estimators; observed from a ground robot
//! moving with `vxo = 0.1`; `delta = 0.1`, `N_E = 30`; Monte-Carlo runs per
//! noise case of Table 6.1.

use super::chapter6::{plant_step, s1_observer, s1_references, Noise};
use super::latency::mean;
use crate::models::relative::{initial_guess, input_weights, measurement_weights, INPUT_STD, NOISE_CASES};
use crate::models::RelativeMhe30;
use ocp_runtime::wrap_angle;
use ocp_runtime::{Ekf, Mhe, MheSettings, SolverError};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;
use std::time::Instant;

/// Prior standard deviations around (6.14), fixed here: 0.2 m on each
/// position, 1 rad on the orientation (which (6.14) sets to 0).
pub const PRIOR_STD: [f64; 4] = [0.2, 0.2, 0.2, 1.0];

/// S1's true initial positions (SCENARIOS.md), where S4's robots start.
pub const START_POSITIONS: [[f64; 3]; 3] = [[5.0, -1.0, 0.0], [1.0, -2.5, 0.0], [1.0, 2.5, 1.0]];

/// The region the MHE's states are bounded to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MheRegion {
    /// X of (6.12), as declared: [0, 6] x [-3, 3] x [0, 1]. Flying open
    /// loop from a random orientation, the robots leave it in most samples,
    /// and the estimates are then held on its edge.
    Thesis,
    /// X with x and y widened to [-50, 50], which S4's flights never leave:
    /// a bound that excludes the truth is no test of an estimator.
    Wide,
}

impl MheRegion {
    fn bounds(self) -> ([f64; 4], [f64; 4]) {
        let inf = f64::INFINITY;
        match self {
            MheRegion::Thesis => ([0.0, -3.0, 0.0, -inf], [6.0, 3.0, 1.0, inf]),
            MheRegion::Wide => ([-50.0, -50.0, 0.0, -inf], [50.0, 50.0, 1.0, inf]),
        }
    }

    fn contains(self, x: &[f64; 4]) -> bool {
        let (lower, upper) = self.bounds();
        (0..4).all(|i| (lower[i]..=upper[i]).contains(&x[i]))
    }

    /// An MHE of the relative state with these settings and weights, its
    /// states bounded to this region.
    fn mhe(self, settings: &MheSettings, (wy, wu): (&[f64], &[f64])) -> Result<Mhe<RelativeMhe30>, SolverError> {
        let mut m = Mhe::<RelativeMhe30>::new(settings.clone(), wy, wu)?;
        let (lower, upper) = self.bounds();
        m.set_state_bounds(&lower, &upper)?;
        Ok(m)
    }
}

/// One noise case's Monte-Carlo result: RMSE over all robot runs, per step.
#[derive(Clone, Debug, Default)]
pub struct CaseResult {
    /// Noise case of Table 6.1.
    pub case: usize,
    /// MHE position RMSE per step.
    pub mhe_position: Vec<f64>,
    /// MHE orientation RMSE per step.
    pub mhe_orientation: Vec<f64>,
    /// The MHE started from four orientations ([`MultiStart`]).
    pub multi_start_position: Vec<f64>,
    /// Its orientation RMSE per step.
    pub multi_start_orientation: Vec<f64>,
    /// The EKF tuned as the MHE (covariances the inverses of its weights).
    pub ekf_position: Vec<f64>,
    /// Its orientation RMSE per step.
    pub ekf_orientation: Vec<f64>,
    /// The EKF with the true noise variances.
    pub ekf_true_position: Vec<f64>,
    /// Its orientation RMSE per step.
    pub ekf_true_orientation: Vec<f64>,
    /// Seconds per MHE update: mean and maximum.
    pub mhe_time_mean: f64,
    /// Seconds of the slowest MHE update.
    pub mhe_time_max: f64,
    /// Updates whose QP failed (the estimator kept its previous solution).
    pub mhe_failures: usize,
    /// Robot-samples whose true state was outside the MHE's state bounds
    /// X = [0, 6] x [-3, 3] x [0, 1] of (6.6), and all robot-samples.
    pub outside_bounds: (usize, usize),
}

impl CaseResult {
    /// Time-averaged RMSE `(mhe position, mhe orientation, ekf position,
    /// ekf orientation, true-variance ekf position, its orientation,
    /// multi-start mhe position, its orientation)`.
    pub fn averages(&self) -> [f64; 8] {
        [
            mean(&self.mhe_position),
            mean(&self.mhe_orientation),
            mean(&self.ekf_position),
            mean(&self.ekf_orientation),
            mean(&self.ekf_true_position),
            mean(&self.ekf_true_orientation),
            mean(&self.multi_start_position),
            mean(&self.multi_start_orientation),
        ]
    }

    /// Averages over the first `k` steps, the start-up transient:
    /// `(mhe, multi-start mhe, ekf)` position, then the same orientation.
    pub fn early(&self, k: usize) -> [f64; 6] {
        let k = k.min(self.mhe_position.len());
        [
            mean(&self.mhe_position[..k]),
            mean(&self.multi_start_position[..k]),
            mean(&self.ekf_position[..k]),
            mean(&self.mhe_orientation[..k]),
            mean(&self.multi_start_orientation[..k]),
            mean(&self.ekf_orientation[..k]),
        ]
    }

    /// The first step from which the tuned-alike EKF's RMSE, as a 10-step
    /// moving average, stays within 10% of the single-start MHE's
    /// (position, orientation) and of the multi-start MHE's.
    pub fn ekf_catch_up(&self) -> [usize; 4] {
        [
            catch_up(&self.ekf_position, &self.mhe_position),
            catch_up(&self.ekf_orientation, &self.mhe_orientation),
            catch_up(&self.ekf_position, &self.multi_start_position),
            catch_up(&self.ekf_orientation, &self.multi_start_orientation),
        ]
    }
}

/// The first step from which `ekf`'s 10-step moving average stays within
/// 10% of `mhe`'s.
fn catch_up(ekf: &[f64], mhe: &[f64]) -> usize {
    let ma = |v: &[f64], j: usize| mean(&v[j..(j + 10).min(v.len())]);
    let mut at = 0;
    for j in 0..ekf.len() {
        if ma(ekf, j) > 1.1 * ma(mhe, j) {
            at = j + 1;
        }
    }
    at
}

/// The MHE started from (6.14)'s positions with four orientations, 0,
/// pi/2, pi and -pi/2. Until its window is full each update reports the
/// start whose window cost is lowest; from then on that start goes on
/// alone. With one start, an orientation guess near pi from the truth can
/// hold the estimate in a wrong basin for tens of seconds.
pub struct MultiStart {
    starts: Vec<Mhe<RelativeMhe30>>,
    best: usize,
    chosen: bool,
}

impl MultiStart {
    /// Four estimators with these settings, weights and state bounds.
    pub fn new(settings: MheSettings, weights: (&[f64], &[f64]), region: MheRegion) -> Result<Self, SolverError> {
        let starts = (0..4).map(|_| region.mhe(&settings, weights)).collect::<Result<_, _>>()?;
        Ok(MultiStart { starts, best: 0, chosen: false })
    }

    /// Restarts every start from `guess`'s positions with prior weight `a0`.
    pub fn initialize(&mut self, guess: &[f64; 4], a0: &[f64]) -> Result<(), SolverError> {
        for (k, m) in self.starts.iter_mut().enumerate() {
            let mut g = *guess;
            g[3] = wrap_angle(k as f64 * PI / 2.0);
            m.initialize(&g, a0)?;
        }
        (self.best, self.chosen) = (0, false);
        Ok(())
    }

    /// One update of every start still in the race.
    pub fn update(&mut self, y: &[f64], u: Option<&[f64]>) -> Result<(), SolverError> {
        if self.chosen {
            self.starts[self.best].update(Some(y), u)?;
            return Ok(());
        }
        let mut lowest = f64::INFINITY;
        for (k, m) in self.starts.iter_mut().enumerate() {
            let report = m.update(Some(y), u)?;
            let cost = m.solver().cost();
            if report.step.step_taken && cost < lowest {
                (lowest, self.best) = (cost, k);
            }
            self.chosen |= report.samples > m.window();
        }
        Ok(())
    }

    /// The estimate of the best start.
    pub fn estimate(&self) -> &[f64] {
        self.starts[self.best].estimate()
    }
}

fn diag(v: &[f64]) -> Vec<f64> {
    let n = v.len();
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        m[i * (n + 1)] = v[i];
    }
    m
}

/// Runs `runs` Monte-Carlo runs of `steps` samples for noise case `case`
/// (1..=3), every robot of every run; `progress` is called after each run.
#[allow(clippy::needless_range_loop, reason = "`n` is the sample: it also starts the estimators and indexes the records")]
pub fn run_case(
    case: usize,
    runs: usize,
    steps: usize,
    seed: u64,
    region: MheRegion,
    mut progress: impl FnMut(),
) -> Result<CaseResult, SolverError> {
    let (sigma_r, sigma_a) = NOISE_CASES[case - 1];
    let noise = Noise::new(sigma_r, sigma_a);
    let observer = s1_observer(1);
    let delta = 0.1;
    let mut sq: [Vec<f64>; 8] = std::array::from_fn(|_| vec![0.0; steps + 1]);
    let (mut t_sum, mut t_max, mut count, mut failures) = (0.0, 0.0f64, 0usize, 0usize);
    // The thesis weights with inverse standard deviations (`B = diag(sigma)^-1`);
    // the EKF tuned alike takes their inverses, `diag(sigma)`, as covariances,
    // and a second EKF the true variances `diag(sigma^2)`.
    let a0 = diag(&PRIOR_STD.map(|s| 1.0 / s));
    let p0_alike = diag(&PRIOR_STD);
    let p0 = diag(&PRIOR_STD.map(|s| s * s));
    // Section 6.5: at most 10 Gauss-Newton iterations, KKT tolerance 1e-4.
    let settings = MheSettings { iterations: 10, kkt_tolerance: 1e-4, ..MheSettings::default() };
    let (wy, wu) = (measurement_weights(sigma_r, sigma_a), input_weights());
    let mut mhe = region.mhe(&settings, (&wy, &wu))?;
    let mut multi = MultiStart::new(settings, (&wy, &wu), region)?;
    let sqrt = |v: &[f64]| v.iter().map(|s| s.sqrt()).collect::<Vec<_>>();
    let mut ekf = Ekf::<RelativeMhe30>::new(&sqrt(&INPUT_STD), &sqrt(&[sigma_r, sigma_a, sigma_a]))?;
    let mut ekf_true = Ekf::<RelativeMhe30>::new(&INPUT_STD, &[sigma_r, sigma_a, sigma_a])?;
    let mut robot_runs = 0;
    let mut outside = 0;
    for run in 0..runs {
        for (robot, circle) in s1_references(1).iter().enumerate() {
            let mut rng = StdRng::seed_from_u64(seed ^ ((case as u64) << 40) ^ ((run as u64) << 20) ^ robot as u64);
            let [px, py, pz] = START_POSITIONS[robot];
            let mut x = [px, py, pz, rng.gen_range(-PI..PI)];
            let mut odometry = [0.0; 6];
            for n in 0..=steps {
                let y = noise.measurement(&x, &mut rng);
                outside += !MheRegion::Thesis.contains(&x) as usize;
                let t0 = Instant::now();
                let report = if n == 0 {
                    let g = initial_guess(&y);
                    mhe.initialize(&g, &a0)?;
                    multi.initialize(&g, &a0)?;
                    ekf.initialize(&g, &p0_alike)?;
                    ekf_true.initialize(&g, &p0)?;
                    mhe.update(Some(&y), None)?
                } else {
                    mhe.update(Some(&y), Some(&odometry))?
                };
                let dt = t0.elapsed().as_secs_f64();
                (t_sum, t_max, count) = (t_sum + dt, t_max.max(dt), count + 1);
                multi.update(&y, (n > 0).then_some(&odometry[..]))?;
                failures += (!report.step.step_taken) as usize;
                for f in [&mut ekf, &mut ekf_true] {
                    if n > 0 {
                        f.predict(&odometry)?;
                    }
                    f.correct(&y)?;
                }
                for (k, est) in [mhe.estimate(), ekf.estimate(), ekf_true.estimate(), multi.estimate()].into_iter().enumerate() {
                    let pos = (0..3).map(|i| (est[i] - x[i]).powi(2)).sum::<f64>();
                    let ang = wrap_angle(est[3] - x[3]).powi(2);
                    sq[2 * k][n] += pos;
                    sq[2 * k + 1][n] += ang;
                }
                // Fly on: the reference speeds, read back with odometry noise.
                let u = circle.speeds(n as f64 * delta, &observer);
                odometry = noise.odometry(&u, &observer, &mut rng);
                plant_step(&mut x, &u, &observer, delta);
            }
            robot_runs += 1;
        }
        progress();
    }
    let rmse = |v: &[f64]| v.iter().map(|s| (s / robot_runs as f64).sqrt()).collect::<Vec<_>>();
    Ok(CaseResult {
        case,
        mhe_position: rmse(&sq[0]),
        mhe_orientation: rmse(&sq[1]),
        ekf_position: rmse(&sq[2]),
        ekf_orientation: rmse(&sq[3]),
        ekf_true_position: rmse(&sq[4]),
        ekf_true_orientation: rmse(&sq[5]),
        multi_start_position: rmse(&sq[6]),
        multi_start_orientation: rmse(&sq[7]),
        mhe_time_mean: t_sum / count.max(1) as f64,
        mhe_time_max: t_max,
        mhe_failures: failures,
        outside_bounds: (outside, robot_runs * (steps + 1)),
    })
}
