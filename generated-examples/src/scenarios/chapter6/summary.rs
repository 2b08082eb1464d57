//! What a run records per sample, and the summary its tables print.

use super::config::{Layout, ScenarioData};
use ocp_runtime::{wrap_angle, QpStatus};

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
    /// Each reference's speeds `(vx, vz, wz)` at `t`: the controls that
    /// would keep a robot on its reference.
    pub reference_speeds: Vec<[f64; 3]>,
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
    /// Whether collision avoidance was acting: a collision row of the
    /// MPC's plan within [`COLLISION_ACTIVE_BAND`] of its bound.
    pub collision_active: bool,
    /// Per robot: its estimators restarted from this sample's reading
    /// after a gap in its measurements longer than the MHE's window.
    pub restarted: Vec<bool>,
    /// Per robot: it was driven blind (its reference's speeds, not the
    /// MPC's controls) because its last measurement was too old.
    pub blind: Vec<bool>,
    /// The observer's speeds `(vx, vy, vz, wz)` the MPC took as parameters
    /// less its true ones.
    pub observer_speed_error: [f64; 4],
}

/// How close (m) to its distance a collision row of the plan must come to
/// count as acting: interior-point solutions stop short of a binding row.
pub const COLLISION_ACTIVE_BAND: f64 = 5e-3;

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
    /// Estimator restarts after a gap in the measurements (all robots).
    pub restarts: usize,
    /// Robot-steps driven blind on the reference's speeds.
    pub blind_robot_steps: usize,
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
    /// RMS of the observer's yaw rate as the MPC took it less the true one
    /// \[rad/s\], over the whole run.
    pub observer_yaw_rate_error: f64,
    /// The robots' mean true distance from the observer \[m\].
    pub mean_range: f64,
}

pub(super) fn summarize(samples: &[Sample], lay: &Layout, sc: &ScenarioData, n: usize, window: usize) -> Summary {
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
            for (&(lo, hi), &u) in limits.iter().zip(&s.control[i]) {
                sum.worst_control_violation = sum.worst_control_violation.max(lo - u).max(u - hi);
            }
        }
        if s.max_slack > 1e-6 {
            sum.softened_steps += 1;
        }
        sum.restarts += s.restarted.iter().filter(|&&r| r).count();
        sum.blind_robot_steps += s.blind.iter().filter(|&&b| b).count();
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
    let k = samples.len().max(1) as f64;
    sum.observer_yaw_rate_error = (samples.iter().map(|s| s.observer_speed_error[3].powi(2)).sum::<f64>() / k).sqrt();
    let ranges = samples.iter().flat_map(|s| s.truth.iter().map(|p| p[0].hypot(p[1]).hypot(p[2])));
    sum.mean_range = Stat::of(ranges).mean;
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
