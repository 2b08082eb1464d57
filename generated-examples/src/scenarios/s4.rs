//! S4, Section 6.5.1: MHE against EKF. Three aerial robots fly open loop
//! with S1 case 1's reference speeds from the references' start poses,
//! observed from a ground robot moving with `vxo = 0.1`; `delta = 0.1`,
//! `N_E = 30`; Monte-Carlo runs per noise case of Table 6.1.

use super::chapter6::{plant_step, s1_observer, s1_references, Noise};
use super::latency::mean;
use crate::models::relative::{initial_guess, input_weights, measurement_weights, INPUT_STD, NOISE_CASES};
use crate::models::RelativeMhe30;
use ocp_runtime::wrap_angle;
use ocp_runtime::{Ekf, Mhe, MheSettings, SolverError};
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::time::Instant;

/// Prior standard deviations around (6.14), fixed here: 0.2 m on each
/// position, 1 rad on the orientation (which (6.14) sets to 0).
pub const PRIOR_STD: [f64; 4] = [0.2, 0.2, 0.2, 1.0];

/// One noise case's Monte-Carlo result: RMSE over all robot runs, per step.
#[derive(Clone, Debug, Default)]
pub struct CaseResult {
    /// Noise case of Table 6.1.
    pub case: usize,
    /// MHE position RMSE per step.
    pub mhe_position: Vec<f64>,
    /// MHE orientation RMSE per step.
    pub mhe_orientation: Vec<f64>,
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
}

impl CaseResult {
    /// Time-averaged RMSE `(mhe position, mhe orientation, ekf position,
    /// ekf orientation, true-variance ekf position, its orientation)`.
    pub fn averages(&self) -> [f64; 6] {
        [
            mean(&self.mhe_position),
            mean(&self.mhe_orientation),
            mean(&self.ekf_position),
            mean(&self.ekf_orientation),
            mean(&self.ekf_true_position),
            mean(&self.ekf_true_orientation),
        ]
    }

    /// Averages over the first `k` steps, the start-up transient:
    /// `(mhe position, mhe orientation, ekf position, ekf orientation)`.
    pub fn early(&self, k: usize) -> [f64; 4] {
        let k = k.min(self.mhe_position.len());
        [mean(&self.mhe_position[..k]), mean(&self.mhe_orientation[..k]), mean(&self.ekf_position[..k]), mean(&self.ekf_orientation[..k])]
    }

    /// The first step from which the tuned-alike EKF's RMSE, as a 10-step
    /// moving average, stays within 10% of the MHE's (position, orientation).
    pub fn ekf_catch_up(&self) -> (usize, usize) {
        let stay = |ekf: &[f64], mhe: &[f64]| {
            let ma = |v: &[f64], j: usize| mean(&v[j..(j + 10).min(v.len())]);
            let mut at = 0;
            for j in 0..ekf.len() {
                if ma(ekf, j) > 1.1 * ma(mhe, j) {
                    at = j + 1;
                }
            }
            at
        };
        (stay(&self.ekf_position, &self.mhe_position), stay(&self.ekf_orientation, &self.mhe_orientation))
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
pub fn run_case(case: usize, runs: usize, steps: usize, seed: u64, mut progress: impl FnMut()) -> Result<CaseResult, SolverError> {
    let (sigma_r, sigma_a) = NOISE_CASES[case - 1];
    let noise = Noise::new(sigma_r, sigma_a);
    let observer = s1_observer(1);
    let delta = 0.1;
    let mut sq: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0; steps + 1]);
    let (mut t_sum, mut t_max, mut count, mut failures) = (0.0, 0.0f64, 0usize, 0usize);
    // The thesis weights with inverse standard deviations (`B = diag(sigma)^-1`);
    // the EKF tuned alike takes their inverses, `diag(sigma)`, as covariances,
    // and a second EKF the true variances `diag(sigma^2)`.
    let a0 = diag(&PRIOR_STD.map(|s| 1.0 / s));
    let p0_alike = diag(&PRIOR_STD);
    let p0 = diag(&PRIOR_STD.map(|s| s * s));
    let mut mhe = Mhe::<RelativeMhe30>::new(MheSettings::default(), &measurement_weights(sigma_r, sigma_a), &input_weights())?;
    let sqrt = |v: &[f64]| v.iter().map(|s| s.sqrt()).collect::<Vec<_>>();
    let mut ekf = Ekf::<RelativeMhe30>::new(&sqrt(&INPUT_STD), &sqrt(&[sigma_r, sigma_a, sigma_a]))?;
    let mut ekf_true = Ekf::<RelativeMhe30>::new(&INPUT_STD, &[sigma_r, sigma_a, sigma_a])?;
    let mut robot_runs = 0;
    for run in 0..runs {
        for (robot, circle) in s1_references(1).iter().enumerate() {
            let mut rng = StdRng::seed_from_u64(seed ^ ((case as u64) << 40) ^ ((run as u64) << 20) ^ robot as u64);
            let mut x = circle.state(0.0, &observer, 0.0);
            let mut odometry = [0.0; 6];
            for n in 0..=steps {
                let y = noise.measurement(&x, &mut rng);
                let t0 = Instant::now();
                let report = if n == 0 {
                    let g = initial_guess(&y);
                    mhe.initialize(&g, &a0)?;
                    ekf.initialize(&g, &p0_alike)?;
                    ekf_true.initialize(&g, &p0)?;
                    mhe.update(Some(&y), None)?
                } else {
                    mhe.update(Some(&y), Some(&odometry))?
                };
                let dt = t0.elapsed().as_secs_f64();
                (t_sum, t_max, count) = (t_sum + dt, t_max.max(dt), count + 1);
                failures += (!report.step.step_taken) as usize;
                for f in [&mut ekf, &mut ekf_true] {
                    if n > 0 {
                        f.predict(&odometry)?;
                    }
                    f.correct(&y)?;
                }
                for (k, est) in [mhe.estimate(), ekf.estimate(), ekf_true.estimate()].into_iter().enumerate() {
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
        mhe_time_mean: t_sum / count.max(1) as f64,
        mhe_time_max: t_max,
        mhe_failures: failures,
    })
}
