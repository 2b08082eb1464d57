//! The MHE's measurement and input rows on a linear model.
//!
//! Huber rows: beyond its threshold a row's penalty is linear, so its
//! gradient is the threshold's: the converged estimate cannot tell an
//! outlier of 5 m from one of 50 m, where least squares follows the
//! outlier. Whole and split updates both.
//!
//! Refusals: a reading whose weighted cost would overflow, and bounds the
//! declaration does not have, are refused and change nothing.

use ocp_runtime::{mhe, Mhe, MheSettings, RiccatiSettings};

mhe! {
    /// A cart's position and speed driven by a measured acceleration; the
    /// position read with a Huber row, the speed with a square. The speed
    /// bound, far from the readings, gives the QP rows (and the state
    /// bounds something to set).
    pub struct Cart;
    window = 6;
    state p, v;
    input a;
    dynamics discrete(dt = 0.1) {
        next(p) = p + 0.1 * v;
        next(v) = v + 0.1 * a;
    }
    measurement { huber(0.2) p; v; }
    bounds { -10.0 <= v <= 10.0; }
}

const THRESHOLD: f64 = 0.2;
/// The sample whose position reading is the outlier.
const OUTLIER_AT: usize = 3;

/// An MHE whose updates iterate the reweighting to convergence.
fn converged_mhe() -> Mhe<Cart> {
    let qp = RiccatiSettings { tolerance: 1e-12, ..Default::default() };
    let settings = MheSettings { iterations: 200, kkt_tolerance: 1e-14, qp, ..MheSettings::default() };
    Mhe::<Cart>::new(settings, &[100.0, 25.0], &[4.0]).unwrap()
}

/// Sample `k` of a cart moving at 1 m/s under a small acceleration: the
/// readings of position and speed, within the threshold of the truth.
fn reading(k: usize) -> [f64; 2] {
    let t = 0.1 * k as f64;
    [t + 0.05 * (1.7 * k as f64).sin(), 1.0 + 0.05 * (2.3 * k as f64).cos()]
}

/// The estimates after each of `samples` whole updates, the position
/// reading at [`OUTLIER_AT`] off by `outlier`, and the downweighted
/// measurements after each.
fn run(mhe: &mut Mhe<Cart>, outlier: f64, samples: usize) -> (Vec<[f64; 2]>, Vec<usize>) {
    let (mut estimates, mut downweighted) = (Vec::new(), Vec::new());
    for k in 0..samples {
        let mut y = reading(k);
        if k == OUTLIER_AT {
            y[0] += outlier;
        }
        let u = (k > 0).then_some([0.1]);
        mhe.update(Some(&y), u.as_ref().map(|u| &u[..])).unwrap();
        estimates.push([mhe.estimate()[0], mhe.estimate()[1]]);
        downweighted.push(mhe.downweighted_measurements());
    }
    (estimates, downweighted)
}

fn largest_gap(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    a.iter().flatten().zip(b.iter().flatten()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn an_outlier_beyond_the_threshold_moves_the_estimate_by_its_sign_alone() {
    // While the outlier is in the window (samples 3 to 9).
    let samples = OUTLIER_AT + 7;
    let (near, near_down) = run(&mut converged_mhe(), 5.0, samples);
    let (far, far_down) = run(&mut converged_mhe(), 50.0, samples);
    let (clean, clean_down) = run(&mut converged_mhe(), 0.0, samples);
    assert!(largest_gap(&near, &far) < 1e-7, "{near:?} against {far:?}");
    assert!(largest_gap(&near, &clean) > 1e-2, "the outlier must move the estimate: {near:?}");
    assert_eq!(clean_down, vec![0; samples], "no reading of the clean run is beyond the threshold");
    let expected: Vec<usize> = (0..samples).map(|k| usize::from(k >= OUTLIER_AT)).collect();
    assert_eq!(near_down, expected);
    assert_eq!(far_down, expected);

    // Least squares follows the outlier: ten times the error at ten times it.
    let mut squares = converged_mhe();
    squares.set_huber_thresholds(&[f64::INFINITY, f64::INFINITY]).unwrap();
    let (ls_near, ls_down) = run(&mut squares, 5.0, samples);
    let mut squares = converged_mhe();
    squares.set_huber_thresholds(&[f64::INFINITY, f64::INFINITY]).unwrap();
    let (ls_far, _) = run(&mut squares, 50.0, samples);
    assert_eq!(ls_down, vec![0; samples]);
    let (e_near, e_far) = (largest_gap(&ls_near, &clean), largest_gap(&ls_far, &clean));
    assert!((e_far / e_near - 10.0).abs() < 1e-6, "{e_near} {e_far}");
    assert!(largest_gap(&near, &clean) < 0.1 * e_near, "Huber {} against least squares {e_near}", largest_gap(&near, &clean));
}

#[test]
fn an_outlier_that_left_the_window_is_no_longer_counted() {
    let (_, down) = run(&mut converged_mhe(), 5.0, OUTLIER_AT + 10);
    // The window holds 7 samples: the outlier leaves it at the 8th after it.
    assert_eq!(&down[OUTLIER_AT..], &[1, 1, 1, 1, 1, 1, 1, 0, 0, 0]);
}

#[test]
fn the_split_update_clips_the_outlier_at_the_threshold() {
    // The tangent step of `finish_update` takes the Huber gradient at the
    // prediction: the same for every outlier beyond the threshold.
    let split = |outlier: f64| {
        let mut mhe = converged_mhe();
        run(&mut mhe, 0.0, OUTLIER_AT);
        mhe.prepare_update(Some(&[0.1])).unwrap();
        let mut y = reading(OUTLIER_AT);
        y[0] += outlier;
        let report = mhe.finish_update(Some(&y)).unwrap();
        assert!(report.tangent_step);
        [mhe.estimate()[0], mhe.estimate()[1]]
    };
    let (clean, near, far) = (split(0.0), split(5.0), split(50.0));
    assert!(largest_gap(&[near], &[far]) < 1e-9, "{near:?} against {far:?}");
    assert!(largest_gap(&[near], &[clean]) > 1e-3, "{near:?} against {clean:?}");

    // Within the threshold the Huber row is a square and the problem
    // quadratic: the tangent step is the whole update.
    let mut whole = converged_mhe();
    let (estimates, _) = run(&mut whole, 0.0, OUTLIER_AT + 1);
    assert!(largest_gap(&[clean], &estimates[OUTLIER_AT..]) < 1e-8, "{clean:?} against {:?}", estimates[OUTLIER_AT]);
}

#[test]
fn a_huber_threshold_must_be_positive_and_a_refused_one_changes_nothing() {
    let mut mhe = converged_mhe();
    assert_eq!(mhe.huber_thresholds(), &[THRESHOLD, f64::INFINITY]);
    for bad in [[0.0, 1.0], [-0.1, 1.0], [f64::NAN, 1.0], [0.3, 0.0]] {
        assert!(mhe.set_huber_thresholds(&bad).is_err(), "{bad:?}");
        assert_eq!(mhe.huber_thresholds(), &[THRESHOLD, f64::INFINITY]);
    }
    assert!(mhe.set_huber_thresholds(&[0.3]).is_err(), "a wrong length");
    mhe.set_huber_thresholds(&[0.3, 1.5]).unwrap();
    assert_eq!(mhe.huber_thresholds(), &[0.3, 1.5]);
}

#[test]
fn a_split_update_whose_first_half_failed_solves_the_window_again() {
    // One interior-point iteration does not solve the QP: no step is taken,
    // so there is no solution to move along its tangent.
    let qp = RiccatiSettings { tolerance: 1e-12, max_iterations: 1, ..Default::default() };
    let mut mhe = Mhe::<Cart>::new(MheSettings { qp, ..MheSettings::default() }, &[100.0, 25.0], &[4.0]).unwrap();
    mhe.update(Some(&reading(0)), None).unwrap();
    mhe.prepare_update(Some(&[0.1])).unwrap();
    let report = mhe.finish_update(Some(&reading(1))).unwrap();
    assert!(!report.tangent_step && !report.step.step_taken, "{report:?}");
}

/// The estimates of `run` on clean readings, refusing `bad` (a measurement
/// or an input reading) before sample 2: the refusal must change nothing.
fn refused_before_sample_two(refuse: impl Fn(&mut Mhe<Cart>) -> Result<ocp_runtime::MheReport, ocp_runtime::SolverError>) {
    let (clean, _) = run(&mut converged_mhe(), 0.0, 5);
    let mut mhe = converged_mhe();
    run(&mut mhe, 0.0, 2);
    assert!(refuse(&mut mhe).is_err());
    let mut estimates = Vec::new();
    for k in 2..5 {
        mhe.update(Some(&reading(k)), Some(&[0.1])).unwrap();
        estimates.push([mhe.estimate()[0], mhe.estimate()[1]]);
    }
    assert!(largest_gap(&estimates, &clean[2..]) < 1e-12, "{estimates:?} against {:?}", &clean[2..]);
}

#[test]
fn a_reading_whose_weighted_cost_overflows_is_refused_and_changes_nothing() {
    // The Huber row's cost reaches w k |r|, r = h - y up to twice y:
    // 2 x 100 x 0.2 x 6e306 overflows where half of it would not.
    refused_before_sample_two(|m| m.update(Some(&[6e306, 1.0]), Some(&[0.1])));
    // The speed's square: 25 x (1e154)^2 overflows, (1e154)^2 does not.
    refused_before_sample_two(|m| m.update(Some(&[0.2, 1e154]), Some(&[0.1])));
    // The input reading's square: 4 x (1e154)^2.
    refused_before_sample_two(|m| m.update(Some(&reading(2)), Some(&[1e154])));
    refused_before_sample_two(|m| m.update(Some(&[0.2, f64::NAN]), Some(&[0.1])));
    refused_before_sample_two(|m| m.update(Some(&[0.2]), Some(&[0.1])));
    refused_before_sample_two(|m| m.update(Some(&reading(2)), Some(&[0.1, 0.0])));
    // The second half of a split update refuses as the whole does, and
    // its update stays pending: the good reading then finishes it.
    let mut mhe = converged_mhe();
    run(&mut mhe, 0.0, 2);
    mhe.prepare_update(Some(&[0.1])).unwrap();
    assert!(mhe.finish_update(Some(&[6e306, 1.0])).is_err());
    assert!(mhe.prepare_update(Some(&[1e154])).is_err());
    assert!(mhe.finish_update(Some(&reading(2))).unwrap().tangent_step);
    // Readings just inside every limit are taken.
    let mut mhe = converged_mhe();
    run(&mut mhe, 0.0, 2);
    mhe.update(Some(&[3e306, 2e153]), Some(&[2e153])).unwrap();
}

#[test]
fn state_bounds_hold_where_declared_and_a_refused_set_changes_nothing() {
    let settings = || {
        let qp = RiccatiSettings { tolerance: 1e-10, ..Default::default() };
        MheSettings { iterations: 20, kkt_tolerance: 1e-12, qp, ..MheSettings::default() }
    };
    let mut bounded = Mhe::<Cart>::new(settings(), &[100.0, 25.0], &[4.0]).unwrap();
    // The readings say 1 m/s; a bound of 0.5 holds the estimate there.
    bounded.set_state_bounds(&[f64::NEG_INFINITY, -0.5], &[f64::INFINITY, 0.5]).unwrap();
    // Not declared bounded, so not boundable; the wrong length; crossed.
    assert!(bounded.set_state_bounds(&[-1.0, -0.5], &[1.0, 0.5]).is_err());
    assert!(bounded.set_state_bounds(&[-0.5], &[0.5]).is_err());
    assert!(bounded.set_state_bounds(&[f64::NEG_INFINITY, 0.5], &[f64::INFINITY, -0.5]).is_err());
    let mut free = Mhe::<Cart>::new(settings(), &[100.0, 25.0], &[4.0]).unwrap();
    for k in 0..5 {
        let u = (k > 0).then_some([0.1]);
        bounded.update(Some(&reading(k)), u.as_ref().map(|u| &u[..])).unwrap();
        free.update(Some(&reading(k)), u.as_ref().map(|u| &u[..])).unwrap();
    }
    assert!(bounded.estimate()[1] <= 0.5 + 1e-6, "{:?}", bounded.estimate());
    assert!(free.estimate()[1] > 0.9, "{:?}", free.estimate());
}

#[test]
fn the_input_estimates_follow_readings_weighted_far_above_the_measurements() {
    let qp = RiccatiSettings { tolerance: 1e-12, ..Default::default() };
    let settings = MheSettings { iterations: 20, kkt_tolerance: 1e-14, qp, ..MheSettings::default() };
    let mut mhe = Mhe::<Cart>::new(settings, &[100.0, 25.0], &[1e8]).unwrap();
    let readings = |k: usize| [0.1 + 0.05 * (0.7 * k as f64).sin()];
    for k in 0..10 {
        let u = (k > 0).then(|| readings(k - 1));
        mhe.update(Some(&reading(k)), u.as_ref().map(|u| &u[..])).unwrap();
    }
    // After 10 updates the window's 6 intervals hold the readings of
    // intervals 3 to 8, the newest last.
    for k in 0..6 {
        let got = mhe.input_estimate(k).unwrap();
        assert_eq!(got.len(), 1);
        assert!((got[0] - readings(k + 3)[0]).abs() < 1e-5, "interval {k}: {got:?} against {:?}", readings(k + 3));
    }
    assert!(mhe.input_estimate(6).is_err(), "one beyond the newest interval");
}
