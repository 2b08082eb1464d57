//! The moving horizon estimator against exact data and against an EKF.

use generated_examples::models::relative::{initial_guess, input_weights, measurement_weights};
use generated_examples::models::RelativeMhe30;
use generated_examples::scenarios::chapter6::{measure, s1_observer, s1_references};
use ocp_runtime::{Mhe, MheSettings, OcpModel, SolverError};

/// A robot flying S1's first reference circle, simulated with the
/// estimator's own discrete model: readings without noise.
fn exact_run(steps: usize) -> (Vec<[f64; 4]>, Vec<[f64; 3]>, Vec<[f64; 6]>) {
    let circle = s1_references(1)[0];
    let o = s1_observer(1);
    let delta = 0.1;
    // Seven seconds into the circle, where the heading is far from 0.
    let t0 = 7.0;
    let mut x = circle.state(t0, &o, 0.0);
    let (mut xs, mut ys, mut us) = (vec![x], vec![measure(&x)], vec![]);
    for n in 0..steps {
        let v = circle.speeds(t0 + n as f64 * delta, &o);
        let u = [v[0], v[1], v[2], o[0], o[2], o[3]];
        let mut next = [0.0; 4];
        RelativeMhe30::dynamics(&x, &u, &[], &mut next).unwrap();
        x = next;
        xs.push(x);
        ys.push(measure(&x));
        us.push(u);
    }
    (xs, ys, us)
}

fn arrival(w: f64) -> Vec<f64> {
    let mut a = vec![0.0; 16];
    for i in 0..4 {
        a[i * 5] = w;
    }
    a
}

#[test]
fn exact_data_gives_the_true_state_once_the_window_is_full() {
    let (xs, ys, us) = exact_run(90);
    let mut mhe = Mhe::<RelativeMhe30>::new(MheSettings::default(), &measurement_weights(0.0167, 0.0175), &input_weights()).unwrap();
    // A wrong start: (6.14) has orientation 0, the truth does not.
    let guess = initial_guess(&ys[0]);
    assert!((guess[3] - xs[0][3]).abs() > 0.5);
    mhe.initialize(&guess, &arrival(1e-3)).unwrap();
    let mut worst_after_full: f64 = 0.0;
    for n in 0..ys.len() {
        let u = if n > 0 { Some(&us[n - 1][..]) } else { None };
        let rep = mhe.update(Some(&ys[n]), u).unwrap();
        assert!(rep.step.step_taken, "step {n}: {rep:?}");
        let e = mhe.estimate();
        let err = (0..4).map(|i| (e[i] - xs[n][i]).abs()).fold(0.0, f64::max);
        if n >= 2 * mhe.window() {
            worst_after_full = worst_after_full.max(err);
        }
    }
    assert!(worst_after_full < 1e-6, "estimation error {worst_after_full:e} after the window filled");
}

#[test]
fn bad_readings_are_refused_and_lost_ones_are_skipped() {
    let (xs, ys, us) = exact_run(40);
    let mut mhe = Mhe::<RelativeMhe30>::new(MheSettings::default(), &measurement_weights(0.0167, 0.0175), &input_weights()).unwrap();
    mhe.initialize(&initial_guess(&ys[0]), &arrival(1e-3)).unwrap();
    for n in 0..ys.len() {
        let u = if n > 0 { Some(&us[n - 1][..]) } else { None };
        if n == 10 {
            let before = mhe.estimate().to_vec();
            let nan = [f64::NAN, 0.0, 0.0];
            let err = mhe.update(Some(&nan), u).unwrap_err();
            assert!(matches!(err, SolverError::NonFinite { what: "measurement", .. }), "{err:?}");
            assert_eq!(mhe.estimate(), &before[..], "a refused reading changes nothing");
        }
        // Every fifth measurement and every seventh odometry packet is lost.
        let y = if n % 5 == 3 { None } else { Some(&ys[n][..]) };
        let u = if n % 7 == 2 { None } else { u };
        mhe.update(y, u).unwrap();
    }
    let e = mhe.estimate();
    let pos_err = ((e[0] - xs[40][0]).powi(2) + (e[1] - xs[40][1]).powi(2) + (e[2] - xs[40][2]).powi(2)).sqrt();
    assert!(pos_err < 1e-3, "position error {pos_err} with lost packets");
}
