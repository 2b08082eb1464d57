//! The estimators of the loop: one MHE per observed robot on its
//! range/bearing readings and odometry, and beside it an EKF on the same
//! readings (tuned as the MHE; the MPC does not use it).

use super::config::{Faults, Layout, LoopConfig};
use super::plant::Noise;
use super::summary::Sample;
use crate::models::relative::{huber_thresholds, initial_guess, input_weights, measurement_weights};
use ocp_runtime::{Ekf, Mhe, MheSettings, OcpModel, SolverError};
use rand::rngs::StdRng;
use rand::Rng;
use std::f64::consts::{FRAC_PI_2, PI};
use std::time::Instant;

/// What one robot's sensors deliver at a sample, faults applied.
pub(super) struct Reading {
    /// Range, azimuth, elevation (ground robots use the first two).
    pub y: [f64; 3],
    pub y_lost: bool,
    pub u_lost: bool,
}

/// How many readings the faults took.
#[derive(Default)]
pub(super) struct FaultCounts {
    pub lost_measurements: usize,
    pub lost_odometry: usize,
    pub outliers: usize,
}

/// Robot `truth`'s reading at sample `step`: the noisy measurement, then
/// the fault draws (an outlier, a lost reading or packet, a burst), each
/// from the faults' own generator so the fault-free noise stays the same.
pub(super) fn read_sensors(
    truth: &[f64; 4],
    step: usize,
    in_burst: bool,
    noise: &Noise,
    rng: &mut StdRng,
    faults: (&Faults, &mut StdRng),
    counts: &mut FaultCounts,
) -> Reading {
    let (f, fault_rng) = faults;
    let mut y = noise.measurement(truth, rng);
    if f.outlier_rate > 0.0 && fault_rng.gen::<f64>() < f.outlier_rate {
        y = [fault_rng.gen_range(0.5..6.0), fault_rng.gen_range(-PI..PI), fault_rng.gen_range(-1.5..1.5)];
        counts.outliers += 1;
    }
    let y_lost = step > 0 && (in_burst || (f.measurement_loss > 0.0 && fault_rng.gen::<f64>() < f.measurement_loss));
    let u_lost = step > 0 && (in_burst || (f.odometry_loss > 0.0 && fault_rng.gen::<f64>() < f.odometry_loss));
    counts.lost_measurements += y_lost as usize;
    counts.lost_odometry += u_lost as usize;
    Reading { y, y_lost, u_lost }
}

/// The MHEs and EKFs of the observed robots.
pub(super) struct Estimators<Est: OcpModel> {
    pub mhes: Vec<Mhe<Est>>,
    ekfs: Vec<Ekf<Est>>,
    /// Each robot's last odometry packet received, `(vx, vz, wz, vxo, vzo, wzo)`.
    last_odometry: Vec<[f64; 6]>,
    /// The odometry channels the estimators read, this sample.
    u: Vec<f64>,
    /// The odometry channels of `(vx, vz, wz, vxo, vzo, wzo)` the estimator reads.
    in_idx: &'static [usize],
    /// The components of `(x, y, z, theta)` it estimates.
    est_comps: &'static [usize],
    /// The prior's weight at the first sample.
    a0: Vec<f64>,
    /// Per robot: the sample of its last measurement.
    last_measured: Vec<usize>,
    /// Per robot: the sample its MHE last started (or restarted) at.
    started: Vec<usize>,
    /// The observer's speeds last estimated, held while no MHE has data.
    last_observer_speeds: Option<[f64; 4]>,
}

impl<Est: OcpModel> Estimators<Est> {
    /// One MHE and one EKF per robot, with the weights of noise case
    /// `(sigma_r, sigma_a)` (the EKF's covariances the inverses of the MHE's weights).
    pub fn new(lay: &Layout, (sigma_r, sigma_a): (f64, f64)) -> Result<Self, SolverError> {
        let nm = Est::NMEAS;
        let meas_w = &measurement_weights(sigma_r, sigma_a)[..nm];
        let in_w_all = input_weights(); // (vx, vz, wz, vxo, vzo, wzo)
        let in_idx: &'static [usize] = if lay.aerial { &[0, 1, 2, 3, 4, 5] } else { &[0, 2, 3, 5] };
        let in_w: Vec<f64> = in_idx.iter().map(|&i| in_w_all[i]).collect();
        let (mut mhes, mut ekfs) = (Vec::new(), Vec::new());
        let ekf_in: Vec<f64> = in_w.iter().map(|w| (1.0 / w).sqrt()).collect();
        let ekf_meas: Vec<f64> = meas_w.iter().map(|w| (1.0 / w).sqrt()).collect();
        for _ in 0..lay.robots {
            let mut mhe = Mhe::<Est>::new(MheSettings::default(), meas_w, &in_w)?;
            if Est::MEASUREMENT_HUBER.iter().any(|k| k.is_finite()) {
                mhe.set_huber_thresholds(&huber_thresholds(sigma_r, sigma_a, 3.0)[..nm])?;
            }
            mhes.push(mhe);
            ekfs.push(Ekf::<Est>::new(&ekf_in, &ekf_meas)?);
        }
        let prior_std = [0.2, 0.2, 0.2, 1.0];
        let est_comps = lay.state_comps();
        let nxe = Est::NX;
        let mut a0 = vec![0.0; nxe * nxe];
        for (k, &c) in est_comps.iter().enumerate() {
            a0[k * (nxe + 1)] = 1.0 / prior_std[c];
        }
        let m = lay.robots;
        Ok(Estimators {
            mhes,
            ekfs,
            last_odometry: vec![[0.0; 6]; m],
            u: vec![0.0; in_idx.len()],
            in_idx,
            est_comps,
            a0,
            last_measured: vec![0; m],
            started: vec![0; m],
            last_observer_speeds: None,
        })
    }

    /// Whether robot `i` has had no measurement for longer than its MHE's
    /// window: none is left in the window, and its estimate is dead reckoning.
    pub fn stale(&self, i: usize, step: usize) -> bool {
        step - self.last_measured[i] > self.mhes[i].window()
    }

    /// Robot `i`'s estimators on its reading and its odometry of the last
    /// sample; the estimates, their standard deviations and the times
    /// into `s`. A lost odometry packet is replaced by what the controller
    /// knows: the speeds it `commanded` the robot, `(vx, vz, wz)`, and the
    /// observer's speeds of the last packet received. (Holding the robot's
    /// last reading instead lets the estimate drift from the robot as soon
    /// as the commands change, and the MPC then steers after the drift.)
    #[allow(
        clippy::too_many_arguments,
        reason = "one robot's reading, odometry and commands of one sample; a struct for them would be built and taken apart at the one call"
    )]
    pub fn update(
        &mut self,
        i: usize,
        step: usize,
        r: &Reading,
        odometry: &[f64; 6],
        commanded: &[f64; 3],
        cfg: &LoopConfig,
        aerial: bool,
        s: &mut Sample,
    ) -> Result<(), SolverError> {
        // Ground robots (z = 0) read range and azimuth only.
        let y = &r.y[..Est::NMEAS];
        let t0 = Instant::now();
        // After a gap longer than the window no measurement is left in it:
        // the MHE restarts from the new reading as at the first sample, and
        // the arrival cost it carried through the gap is dropped. (Its
        // estimate had drifted on odometry alone, and its hard state bounds
        // may hold it far from where the robot reappears.)
        let restart = step > 0 && !r.y_lost && self.stale(i, step);
        if step == 0 || restart {
            // A restart keeps the heading the MHE dead-reckoned through the
            // gap (on the commanded turn rates): the reading gives only the
            // position, and (6.14)'s heading 0 can be half a turn off.
            let heading = restart.then(|| self.mhes[i].estimate()[Est::NX - 1]);
            self.initialize(i, y, cfg.faults.far_initial_estimate && step == 0, aerial, heading)?;
            self.started[i] = step;
        } else {
            if r.u_lost {
                let held = &mut self.last_odometry[i];
                held[..3].copy_from_slice(commanded);
            } else {
                self.last_odometry[i] = *odometry;
            }
            for (v, &k) in self.u.iter_mut().zip(self.in_idx) {
                *v = self.last_odometry[i][k];
            }
            let y_read = if r.y_lost { None } else { Some(y) };
            if cfg.advanced_step {
                self.mhes[i].prepare_update(Some(&self.u))?;
                let tf = Instant::now();
                self.mhes[i].finish_update(y_read)?;
                s.mhe_finish_seconds.push(tf.elapsed().as_secs_f64());
            } else {
                self.mhes[i].update(y_read, Some(&self.u))?;
            }
            self.ekfs[i].predict(&self.u)?;
            if !r.y_lost {
                self.ekfs[i].correct(y)?;
            }
        }
        if !r.y_lost {
            self.last_measured[i] = step;
        }
        s.mhe_seconds.push(t0.elapsed().as_secs_f64());
        s.restarted.push(restart);
        let mut ek = [0.0; 4];
        for (k, &c) in self.est_comps.iter().enumerate() {
            ek[c] = self.ekfs[i].estimate()[k];
        }
        s.ekf_estimate.push(ek);
        let e = self.mhes[i].estimate();
        let cov = self.mhes[i].covariance();
        let (mut est, mut sd) = ([0.0; 4], [0.0; 4]);
        for (k, &c) in self.est_comps.iter().enumerate() {
            est[c] = e[k];
            sd[c] = cov[(k, k)].max(0.0).sqrt();
        }
        s.estimate.push(est);
        s.estimate_std.push(sd);
        Ok(())
    }

    /// The first sample: both estimators start at the guess (6.14) from the
    /// first reading (or 1 m, 0.3 m and pi/2 off it), then take that reading.
    /// A restart gives the `heading` to start from.
    fn initialize(&mut self, i: usize, y: &[f64], far: bool, aerial: bool, heading: Option<f64>) -> Result<(), SolverError> {
        let mut g = if aerial { initial_guess(y).to_vec() } else { vec![y[0] * y[1].cos(), y[0] * y[1].sin(), 0.0] };
        if let Some(h) = heading {
            g[Est::NX - 1] = h;
        }
        if far {
            let offsets: &[f64] = if aerial { &[1.0, 1.0, 0.3, FRAC_PI_2] } else { &[1.0, 1.0, FRAC_PI_2] };
            for (v, o) in g.iter_mut().zip(offsets) {
                *v += o;
            }
        }
        self.mhes[i].initialize(&g, &self.a0)?;
        self.mhes[i].update(Some(y), None)?;
        let nxe = Est::NX;
        let mut p0 = self.a0.clone();
        for k in 0..nxe {
            p0[k * (nxe + 1)] = 1.0 / self.a0[k * (nxe + 1)];
        }
        self.ekfs[i].initialize(&g, &p0)?;
        self.ekfs[i].correct(y)
    }

    /// The observer's speeds `(vxo, vyo, vzo, wzo)` as the MHEs estimate
    /// them: every MHE estimates them, averaged over the intervals of its
    /// window since it (re)started and over the robots. While no MHE has
    /// such an interval (just after every one restarted), the last
    /// estimate, or `fallback` if there is none.
    pub fn observer_speeds(&mut self, step: usize, aerial: bool, fallback: [f64; 4]) -> [f64; 4] {
        let (ivxo, ivzo, iwzo) = if aerial { (3, Some(4), 5) } else { (2, None, 3) };
        let window = self.mhes[0].window();
        let first = |r: usize| window.saturating_sub(step - self.started[r]);
        let intervals: usize = (0..self.mhes.len()).map(|r| window - first(r)).sum();
        if intervals == 0 {
            return self.last_observer_speeds.unwrap_or(fallback);
        }
        let mean = |i: usize| {
            let total: f64 =
                self.mhes.iter().enumerate().map(|(r, h)| (first(r)..window).map(|k| h.solver().controls()[(i, k)]).sum::<f64>()).sum();
            total / intervals as f64
        };
        let speeds = [mean(ivxo), 0.0, ivzo.map_or(0.0, mean), mean(iwzo)];
        self.last_observer_speeds = Some(speeds);
        speeds
    }
}
