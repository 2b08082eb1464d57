//! The EKF against the Kalman filter on a linear model, where the two must
//! agree to rounding, and its refusals: bad noise, a covariance that is not
//! one, an innovation covariance that cannot be inverted.

use nalgebra::{DMatrix, DVector};
use ocp_macros::mhe;
use ocp_runtime::{Ekf, SolverError};

mhe! {
    /// A position and speed driven by a measured acceleration, with the
    /// position and the sum of both measured.
    pub struct LinearTrack;
    window = 5;
    state p, v;
    input a;
    dynamics discrete(dt = 0.1) {
        next(p) = p + 0.1 * v + 0.005 * a;
        next(v) = v + 0.1 * a;
    }
    measurement { p; p + v; }
}

#[test]
fn on_a_linear_model_the_ekf_is_the_kalman_filter() {
    let (sa, s1, s2) = (0.3, 0.05, 0.2);
    let mut ekf = Ekf::<LinearTrack>::new(&[sa], &[s1, s2]).unwrap();
    let x0 = [0.5, -0.2];
    let p0 = [0.4, 0.1, 0.1, 0.3];
    ekf.initialize(&x0, &p0).unwrap();
    let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
    let g = DMatrix::from_row_slice(2, 1, &[0.005, 0.1]);
    let h = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 1.0, 1.0]);
    let q = DMatrix::from_element(1, 1, sa * sa);
    let r = DMatrix::from_diagonal(&DVector::from_vec(vec![s1 * s1, s2 * s2]));
    let (mut x, mut p) = (DVector::from_column_slice(&x0), DMatrix::from_column_slice(2, 2, &p0));
    for k in 0..50 {
        let u = [(0.37 * k as f64).sin()];
        let y = [0.1 * (0.11 * k as f64).cos() + 0.02 * k as f64, 0.3 * (0.05 * k as f64).sin()];
        ekf.predict(&u).unwrap();
        ekf.correct(&y).unwrap();
        // The Kalman filter, written out.
        x = &a * &x + &g * u[0];
        p = &a * &p * a.transpose() + &g * &q * g.transpose();
        let s = &h * &p * h.transpose() + &r;
        let gain = &p * h.transpose() * s.try_inverse().unwrap();
        x += &gain * (DVector::from_column_slice(&y) - &h * &x);
        p = (DMatrix::identity(2, 2) - &gain * &h) * &p;
        for i in 0..2 {
            assert!((ekf.estimate()[i] - x[i]).abs() < 1e-12, "step {k}, state {i}: {} against {}", ekf.estimate()[i], x[i]);
            for j in 0..2 {
                assert!((ekf.covariance()[(i, j)] - p[(i, j)]).abs() < 1e-12, "step {k}, covariance ({i}, {j})");
            }
        }
    }
}

#[test]
fn bad_noise_and_covariances_are_refused_and_change_nothing() {
    assert!(matches!(Ekf::<LinearTrack>::new(&[-0.3], &[0.1, 0.1]), Err(SolverError::NotDefinite { .. })));
    assert!(matches!(Ekf::<LinearTrack>::new(&[0.3], &[0.1, -0.1]), Err(SolverError::NotDefinite { .. })));
    let mut ekf = Ekf::<LinearTrack>::new(&[0.3], &[0.1, 0.1]).unwrap();
    ekf.initialize(&[1.0, 2.0], &[1.0, 0.0, 0.0, 1.0]).unwrap();
    assert!(matches!(ekf.initialize(&[5.0, 5.0], &[1.0, 0.0, 0.0, -1.0]), Err(SolverError::NotDefinite { .. })));
    assert!(matches!(ekf.initialize(&[5.0, 5.0], &[1.0, 0.5, 0.0, 1.0]), Err(SolverError::NotSymmetric { .. })));
    assert_eq!(ekf.estimate(), &[1.0, 2.0]);
}

#[test]
fn a_singular_innovation_covariance_is_reported_and_changes_nothing() {
    // No measurement noise and a known state: S = H P H' + R = 0.
    let mut ekf = Ekf::<LinearTrack>::new(&[0.3], &[0.0, 0.0]).unwrap();
    ekf.initialize(&[1.0, 2.0], &[0.0; 4]).unwrap();
    assert_eq!(ekf.correct(&[1.5, 3.0]), Err(SolverError::Singular { what: "innovation covariance" }));
    assert_eq!(ekf.estimate(), &[1.0, 2.0]);
    // After a prediction the input noise makes S invertible again.
    ekf.predict(&[0.0]).unwrap();
    ekf.correct(&[1.2, 3.4]).unwrap();
}

mhe! {
    /// Three states (so that the covariance's length `NX * NX` differs from
    /// `NX + NX`), one drifting by a parameter.
    pub struct Drift;
    window = 3;
    state p, v, w;
    input a;
    param c;
    dynamics discrete(dt = 0.1) {
        next(p) = p + 0.1 * v + c;
        next(v) = v + 0.1 * a;
        next(w) = w;
    }
    measurement { p; w; }
}

#[test]
fn the_parameters_enter_the_prediction_and_a_refused_set_changes_nothing() {
    let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let predicted_p = |c: Option<f64>| {
        let mut ekf = Ekf::<Drift>::new(&[0.1], &[0.1, 0.1]).unwrap();
        ekf.initialize(&[1.0, 2.0, 3.0], &identity).unwrap();
        if let Some(c) = c {
            ekf.set_parameters(&[c]).unwrap();
            // The wrong length is refused and leaves `c` as it was.
            assert!(matches!(ekf.set_parameters(&[7.0, 7.0]), Err(SolverError::Dimension { .. })));
        }
        ekf.predict(&[0.0]).unwrap();
        ekf.estimate()[0]
    };
    assert!((predicted_p(None) - 1.2).abs() < 1e-15);
    assert!((predicted_p(Some(0.5)) - 1.7).abs() < 1e-15);
    let mut ekf = Ekf::<Drift>::new(&[0.1], &[0.1, 0.1]).unwrap();
    assert!(ekf.initialize(&[1.0, 2.0, 3.0], &identity[..6]).is_err());
}
