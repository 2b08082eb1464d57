//! On a linear model with Gaussian noise the MHE with its arrival-cost
//! update is the Kalman filter: its newest estimate must equal the EKF's
//! (itself checked against the Kalman filter written out, `ekf.rs`) at
//! every sample, before the window fills and after, on noisy readings, and
//! so must its covariance.

use ocp_runtime::{mhe, Ekf, Mhe, MheSettings, OcpModel};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

mhe! {
    /// Two positions driven by two measured speeds (standing still at zero
    /// input, as the MHE's padding of a short window assumes), the first
    /// position and the sum measured.
    pub struct Planar;
    window = 8;
    state p, q;
    input a, b;
    dynamics discrete(dt = 0.1) {
        next(p) = p + 0.1 * a;
        next(q) = q + 0.1 * b + 0.05 * a;
    }
    measurement { p; p + q; }
}

/// Standard deviations of the speed readings and of the measurements.
const INPUT_STD: [f64; 2] = [0.3, 0.2];
const MEAS_STD: [f64; 2] = [0.05, 0.1];

/// Settings whose QPs are solved tightly.
fn tight() -> MheSettings {
    MheSettings { qp: ocp_runtime::RiccatiSettings { tolerance: 1e-12, ..Default::default() }, ..MheSettings::default() }
}

/// An MHE of one of this file's models, weighted by the inverse variances.
fn weighted_mhe<M: OcpModel>(settings: MheSettings) -> Mhe<M> {
    let inv_sq = |s: [f64; 2]| s.map(|s| 1.0 / (s * s));
    Mhe::<M>::new(settings, &inv_sq(MEAS_STD), &inv_sq(INPUT_STD)).unwrap()
}

/// The MHE weighted by the inverse variances, its QPs solved tightly.
fn planar_mhe() -> Mhe<Planar> {
    weighted_mhe(tight())
}

/// A truth that wanders away from every guess, read with noise.
struct Truth {
    x: [f64; 2],
    rng: StdRng,
}

impl Truth {
    fn new(seed: u64) -> Self {
        Truth { x: [0.5, -0.1], rng: StdRng::seed_from_u64(seed) }
    }

    /// The measurement of the current state.
    fn measure(&mut self) -> [f64; 2] {
        let x = self.x;
        [x[0] + MEAS_STD[0] * self.rng.gen_range(-1.5..1.5), x[0] + x[1] + MEAS_STD[1] * self.rng.gen_range(-1.5..1.5)]
    }

    /// Moves on by interval `n`'s speeds; returns them as read.
    fn advance(&mut self, n: usize) -> [f64; 2] {
        let u = [(0.3 * n as f64).sin(), 0.5 * (0.2 * n as f64).cos()];
        let read = [u[0] + INPUT_STD[0] * self.rng.gen_range(-1.0..1.0), u[1] + INPUT_STD[1] * self.rng.gen_range(-1.0..1.0)];
        self.x = [self.x[0] + 0.1 * u[0], self.x[1] + 0.1 * u[1] + 0.05 * u[0]];
        read
    }
}

#[test]
fn on_a_linear_model_the_mhe_is_the_kalman_filter() {
    let mut mhe = planar_mhe();
    let mut ekf = Ekf::<Planar>::new(&INPUT_STD, &MEAS_STD).unwrap();
    let (x0, p0) = ([0.4, -0.3], [0.2, 0.05, 0.05, 0.1]);
    // The prior's weight is the covariance's inverse.
    let det = p0[0] * p0[3] - p0[1] * p0[2];
    let a0 = [p0[3] / det, -p0[1] / det, -p0[2] / det, p0[0] / det];
    mhe.initialize(&x0, &a0).unwrap();
    ekf.initialize(&x0, &p0).unwrap();
    let mut truth = Truth::new(7);
    let mut u = [0.0; 2];
    let (mut worst, mut worst_covariance): ([f64; 2], [f64; 2]) = ([0.0; 2], [0.0; 2]);
    for n in 0..40 {
        let y = truth.measure();
        let reading = (n > 0).then_some(&u[..]);
        mhe.update(Some(&y), reading).unwrap();
        if let Some(u) = reading {
            ekf.predict(u).unwrap();
        }
        ekf.correct(&y).unwrap();
        let d = (0..2).map(|i| (mhe.estimate()[i] - ekf.estimate()[i]).abs()).fold(0.0, f64::max);
        let filled = usize::from(n > mhe.window());
        worst[filled] = worst[filled].max(d);
        let dp = (mhe.covariance() - ekf.covariance()).amax() / ekf.covariance().amax();
        worst_covariance[filled] = worst_covariance[filled].max(dp);
        u = truth.advance(n);
    }
    // Before the window fills, its padded stages stand still under a finite
    // weight (1e6 on a zero input): 2.2e-8 measured. After, 2.3e-11.
    assert!(worst[0] < 1e-6 && worst[1] < 1e-9, "MHE against Kalman filter: {worst:?} (before the window fills, after)");
    // The covariance of the newest state too, relative to its largest
    // entry: 1.3e-7 before the window fills, 1.3e-10 after.
    assert!(worst_covariance[0] < 1e-6 && worst_covariance[1] < 1e-9, "covariances: {worst_covariance:?}");
}

/// The largest gap over 45 samples between the MHE and the Kalman filter
/// written out, the input readings of the intervals ending at `lost` lost:
/// such an interval predicts with the reading before it and four times the
/// input covariance (a quarter of the weight), or, with no reading before
/// it, with a million times it (the MHE leaves that input free in the
/// window and gives it a millionth of the weight in the arrival cost).
fn gap_to_kalman_with_lost_readings(lost: &[usize]) -> f64 {
    use nalgebra::{Matrix2, Vector2};
    let mut mhe = planar_mhe();
    let g = Matrix2::new(0.1, 0.0, 0.05, 0.1);
    let h = Matrix2::new(1.0, 0.0, 1.0, 1.0);
    let q = Matrix2::from_diagonal(&Vector2::new(INPUT_STD[0].powi(2), INPUT_STD[1].powi(2)));
    let r = Matrix2::from_diagonal(&Vector2::new(MEAS_STD[0].powi(2), MEAS_STD[1].powi(2)));
    let (mut xk, mut pk) = (Vector2::new(0.4, -0.3), Matrix2::new(0.2, 0.05, 0.05, 0.1));
    let a0 = pk.try_inverse().unwrap();
    mhe.initialize(xk.as_slice(), a0.as_slice()).unwrap();
    let mut truth = Truth::new(11);
    let (mut u, mut last_reading) = ([0.0; 2], None);
    let mut worst: f64 = 0.0;
    for n in 0..45 {
        let y = truth.measure();
        let reading = if n == 0 || lost.contains(&n) { None } else { Some(u) };
        mhe.update(Some(&y), reading.as_ref().map(|u| &u[..])).unwrap();
        if n > 0 {
            let (used, scale) = match (reading, last_reading) {
                (Some(u), _) => (u, 1.0),
                (None, Some(held)) => (held, 4.0),
                (None, None) => ([0.0; 2], 1e6),
            };
            last_reading = reading.or(last_reading);
            xk += g * Vector2::from(used);
            pk += g * q * g.transpose() * scale;
        }
        let s = h * pk * h.transpose() + r;
        let gain = pk * h.transpose() * s.try_inverse().unwrap();
        xk += gain * (Vector2::from(y) - h * xk);
        pk = (Matrix2::identity() - gain * h) * pk;
        if n > 0 {
            let d = (0..2).map(|i| (mhe.estimate()[i] - xk[i]).abs()).fold(0.0, f64::max);
            worst = worst.max(d);
        }
        u = truth.advance(n);
    }
    worst
}

#[test]
fn a_lost_input_reading_is_the_last_one_held_at_a_quarter_of_the_weight() {
    // Lost readings before the window fills, after it, and two in a row.
    // 1.6e-8 measured (the padding, as above). Before the arrival cost kept
    // a held reading's weight, 4e-3 from the sample its interval left the
    // window, 2.5e-2 at most.
    let worst = gap_to_kalman_with_lost_readings(&[3, 14, 22, 23]);
    assert!(worst < 1e-6, "MHE against the Kalman filter with held readings: {worst:e}");
}

#[test]
fn a_lost_first_reading_with_none_to_hold_leaves_the_input_free() {
    // The first interval's reading lost, then one held from the second.
    let worst = gap_to_kalman_with_lost_readings(&[1, 3]);
    assert!(worst < 1e-5, "MHE against the Kalman filter with a free input: {worst:e}");
}

#[test]
fn an_abandoned_split_update_counts_its_measurement_as_lost() {
    // One MHE leaves a split update unfinished; its twin loses the sample.
    let (mut abandoned, mut lost) = (planar_mhe(), planar_mhe());
    let mut truth = Truth::new(5);
    let mut u = [0.0; 2];
    for n in 0..14 {
        let y = truth.measure();
        let reading = (n > 0).then_some(&u[..]);
        if n == 6 {
            abandoned.prepare_update(reading).unwrap();
            lost.update(None, reading).unwrap();
        } else {
            let a = abandoned.update(Some(&y), reading).unwrap();
            let b = lost.update(Some(&y), reading).unwrap();
            assert_eq!(a.samples, b.samples, "sample {n}");
            // Apart in the last bits only: the abandoned half left a warm
            // start of its own (1e-16 measured).
            let apart = (0..2).map(|i| (abandoned.estimate()[i] - lost.estimate()[i]).abs()).fold(0.0, f64::max);
            assert!(apart < 1e-9, "sample {n}: {apart:e}");
        }
        u = truth.advance(n);
    }
    // Filled, the window holds N_E + 1 measurements.
    let last = lost.update(Some(&truth.measure()), Some(&u)).unwrap();
    assert_eq!(last.samples, lost.window() + 1);
}

mhe! {
    /// `Planar` with the shortest window: one interval.
    pub struct PlanarShort;
    window = 1;
    state p, q;
    input a, b;
    dynamics discrete(dt = 0.1) {
        next(p) = p + 0.1 * a;
        next(q) = q + 0.1 * b + 0.05 * a;
    }
    measurement { p; p + q; }
}

#[test]
fn a_window_of_one_interval_holds_a_lost_reading() {
    // No reading before the lost one is in the window: nothing to hold.
    let mut mhe = weighted_mhe::<PlanarShort>(MheSettings::default());
    let mut truth = Truth::new(9);
    let mut u = [0.0; 2];
    for n in 0..6 {
        let y = truth.measure();
        let reading = (n > 0 && n != 3).then_some(&u[..]);
        let report = mhe.update(Some(&y), reading).unwrap();
        assert!(report.step.step_taken && mhe.estimate().iter().all(|v| v.is_finite()), "sample {n}: {report:?}");
        assert_eq!(report.samples, (n + 1).min(2));
        u = truth.advance(n);
    }
}

#[test]
fn a_split_update_is_the_whole_update_on_a_linear_model() {
    // The solution is affine in the measurement, so the tangent step from
    // the predicted one is exact.
    let (mut whole, mut split) = (planar_mhe(), planar_mhe());
    let mut truth = Truth::new(13);
    let mut u = [0.0; 2];
    let mut worst: f64 = 0.0;
    for n in 0..20 {
        let y = truth.measure();
        let reading = (n > 0).then_some(&u[..]);
        whole.update(Some(&y), reading).unwrap();
        split.prepare_update(reading).unwrap();
        let report = split.finish_update(Some(&y)).unwrap();
        assert!(report.tangent_step, "sample {n}: {report:?}");
        worst = worst.max((0..2).map(|i| (whole.estimate()[i] - split.estimate()[i]).abs()).fold(0.0, f64::max));
        u = truth.advance(n);
    }
    assert!(worst < 1e-9, "{worst:e}");
}

mhe! {
    /// `Planar` whose first sensor reads off by a parameter.
    pub struct PlanarOffset;
    window = 8;
    state p, q;
    input a, b;
    param offset;
    dynamics discrete(dt = 0.1) {
        next(p) = p + 0.1 * a;
        next(q) = q + 0.1 * b + 0.05 * a;
    }
    measurement { p + offset; p + q; }
}

#[test]
fn the_parameters_reach_every_stage_of_the_window() {
    let mut offset = weighted_mhe::<PlanarOffset>(tight());
    let mut plain = planar_mhe();
    assert!(offset.set_parameters(&[0.5, 0.0]).is_err());
    offset.set_parameters(&[0.5]).unwrap();
    let mut truth = Truth::new(17);
    let mut u = [0.0; 2];
    for n in 0..12 {
        let y = truth.measure();
        let reading = (n > 0).then_some(&u[..]);
        plain.update(Some(&y), reading).unwrap();
        offset.update(Some(&[y[0] + 0.5, y[1]]), reading).unwrap();
        let apart = (0..2).map(|i| (plain.estimate()[i] - offset.estimate()[i]).abs()).fold(0.0, f64::max);
        assert!(apart < 1e-9, "sample {n}: {apart:e}");
        u = truth.advance(n);
    }
}
