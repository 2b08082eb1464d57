//! The moving horizon estimator against exact data and against an EKF.

use generated_examples::models::relative::{initial_guess, input_weights, measurement_weights};
use generated_examples::models::RelativeMhe30;
use generated_examples::scenarios::chapter6::{measure, s1_observer, s1_references};
use ocp_runtime::{Mhe, MheSettings, OcpModel, SolverError};

/// A run's true states, controls and odometry, one entry per sample.
type Run = (Vec<[f64; 4]>, Vec<[f64; 3]>, Vec<[f64; 6]>);

/// A robot flying S1's first reference circle, simulated with the
/// estimator's own discrete model: readings without noise.
fn exact_run(steps: usize) -> Run {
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

/// An MHE of the relative state (`RelativeMhe30` or its Huber twin) with
/// the thesis's weights.
fn thesis_mhe<M: OcpModel>() -> Mhe<M> {
    Mhe::<M>::new(MheSettings::default(), &measurement_weights(0.0167, 0.0175), &input_weights()).unwrap()
}

/// [`thesis_mhe`], initialized at `guess` with arrival weight `w` on every
/// state.
fn initialized_mhe<M: OcpModel>(guess: &[f64], w: f64) -> Mhe<M> {
    let mut m = thesis_mhe::<M>();
    m.initialize(guess, &arrival(w)).unwrap();
    m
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
    let mut mhe = thesis_mhe::<RelativeMhe30>();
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
    let mut mhe = thesis_mhe::<RelativeMhe30>();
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

/// Final position error after the exact run with one wild range reading
/// (5 m too long) at sample `at`, for the MHE model `M`, with whole
/// updates or (`split`) with `prepare_update` and `finish_update`.
fn error_after_outlier<M: OcpModel>(at: usize, iterations: usize, split: bool) -> (f64, usize) {
    let (xs, ys, us) = exact_run(at + 1);
    let settings = MheSettings { iterations, ..MheSettings::default() };
    let mut mhe = Mhe::<M>::new(settings, &measurement_weights(0.0167, 0.0175), &input_weights()).unwrap();
    mhe.initialize(&initial_guess(&ys[0]), &arrival(1e-3)).unwrap();
    for n in 0..ys.len() {
        let u = if n > 0 { Some(&us[n - 1][..]) } else { None };
        let mut y = ys[n];
        if n == at {
            y[0] += 5.0;
        }
        if split {
            mhe.prepare_update(u).unwrap();
            mhe.finish_update(Some(&y)).unwrap();
        } else {
            mhe.update(Some(&y), u).unwrap();
        }
    }
    let e = mhe.estimate();
    let x = xs[at];
    (((e[0] - x[0]).powi(2) + (e[1] - x[1]).powi(2) + (e[2] - x[2]).powi(2)).sqrt(), mhe.downweighted_measurements())
}

#[test]
fn huber_rows_bound_the_pull_of_an_outlier() {
    use generated_examples::models::RelativeMhe30Robust;
    for iterations in [1, 5] {
        let (plain, plain_down) = error_after_outlier::<RelativeMhe30>(35, iterations, false);
        let (robust, robust_down) = error_after_outlier::<RelativeMhe30Robust>(35, iterations, false);
        assert_eq!(plain_down, 0, "least-squares rows are never downweighted");
        assert_eq!(robust_down, 1, "exactly the wild reading is downweighted");
        // Least squares follows the 5 m error in proportion to its weight;
        // the Huber penalty's pull is bounded by its threshold.
        assert!(plain > 0.3, "least squares: {plain} m");
        eprintln!("{iterations} iteration(s): position error {plain:.4} m (least squares), {robust:.4} m (Huber)");
        assert!(robust < 0.05 && robust < plain / 10.0, "Huber: {robust} m against least squares {plain} m ({iterations} iterations)");
    }
}

#[test]
fn huber_thresholds_are_checked_and_infinite_ones_give_least_squares() {
    use generated_examples::models::RelativeMhe30Robust;
    let mut mhe = thesis_mhe::<RelativeMhe30Robust>();
    assert_eq!(mhe.huber_thresholds(), RelativeMhe30Robust::MEASUREMENT_HUBER);
    assert!(matches!(mhe.set_huber_thresholds(&[0.1, 0.1]), Err(SolverError::Dimension { .. })));
    assert!(matches!(mhe.set_huber_thresholds(&[0.1, -1.0, 0.1]), Err(SolverError::Settings(_))));
    assert!(matches!(mhe.set_huber_thresholds(&[0.1, 0.0, 0.1]), Err(SolverError::Settings(_))), "a zero threshold");
    assert!(matches!(mhe.set_huber_thresholds(&[0.1, f64::NAN, 0.1]), Err(SolverError::Settings(_))));
    assert_eq!(mhe.huber_thresholds(), RelativeMhe30Robust::MEASUREMENT_HUBER, "refused thresholds change nothing");
    mhe.set_huber_thresholds(&[f64::INFINITY; 3]).unwrap();
    // With infinite thresholds the robust model is the plain one, to the bit.
    let (_, ys, us) = exact_run(12);
    let mut plain = thesis_mhe::<RelativeMhe30>();
    run_with_range_errors(&mut plain, &ys, &us);
    run_with_range_errors(&mut mhe, &ys, &us);
    assert_eq!(plain.estimate(), mhe.estimate());
}

/// The exact readings with range errors of 0, 0.3 and 0.6 m in turn.
fn run_with_range_errors<M: OcpModel>(mhe: &mut Mhe<M>, ys: &[[f64; 3]], us: &[[f64; 6]]) {
    mhe.initialize(&initial_guess(&ys[0]), &arrival(1e-3)).unwrap();
    for n in 0..ys.len() {
        let y = [ys[n][0] + 0.3 * (n % 3) as f64, ys[n][1], ys[n][2]];
        mhe.update(Some(&y), if n > 0 { Some(&us[n - 1][..]) } else { None }).unwrap();
    }
}

/// The exact run's readings with a deterministic error of about 2 cm and
/// 0.02 rad, so that every measurement differs from the model's prediction.
fn noisy_run(steps: usize) -> Run {
    let (xs, mut ys, us) = exact_run(steps);
    for (n, y) in ys.iter_mut().enumerate() {
        for (i, v) in y.iter_mut().enumerate() {
            *v += 0.02 * ((7 * n + 3 * i) as f64).sin();
        }
    }
    (xs, ys, us)
}

/// The split update (`prepare_update` with the input reading, then
/// `finish_update` with the measurement: a tangent step) against the whole
/// update on the same readings: the same estimates to the QP's tolerance,
/// where keeping the prediction's solution would be off by centimetres.
#[test]
fn split_update_follows_the_whole_update() {
    let (_, ys, us) = noisy_run(60);
    let make = || initialized_mhe::<RelativeMhe30>(&initial_guess(&ys[0]), 1e-3);
    let (mut whole, mut split) = (make(), make());
    let (mut worst, mut worst_predicted) = (0.0f64, 0.0f64);
    for n in 0..ys.len() {
        let u = if n > 0 { Some(&us[n - 1][..]) } else { None };
        let a = whole.update(Some(&ys[n]), u).unwrap();
        split.prepare_update(u).unwrap();
        let predicted: Vec<f64> = split.estimate().to_vec();
        let b = split.finish_update(Some(&ys[n])).unwrap();
        assert!(a.step.step_taken && b.step.step_taken, "step {n}: {a:?} {b:?}");
        if n >= whole.window() {
            let diff = |e: &[f64]| (0..4).map(|i| (e[i] - whole.estimate()[i]).abs()).fold(0.0, f64::max);
            worst = worst.max(diff(split.estimate()));
            worst_predicted = worst_predicted.max(diff(&predicted));
        }
    }
    println!("split against whole: {worst:.2e}; the prediction's solution: {worst_predicted:.2e}");
    assert!(worst < 1e-5 && worst < 1e-2 * worst_predicted, "split {worst:e}, prediction {worst_predicted:e}");
}

/// A robot at rest with the same reading at every sample: after a while the
/// window's QP is solved at its start point, with no Newton step. A split
/// update must still take a new measurement, as the whole update does; it
/// once kept the prediction instead, the converged solve leaving no
/// factorization for the tangent step.
#[test]
fn split_update_takes_the_measurement_of_a_window_at_rest() {
    let x = [3.0, 0.5, 0.5, 0.0];
    let y = measure(&x);
    let u = [0.0; 6];
    let make = || initialized_mhe::<RelativeMhe30>(&[2.8, 0.6, 0.4, 0.1], 1.0);
    let (mut whole, mut split) = (make(), make());
    for _ in 0..400 {
        whole.update(Some(&y), Some(&u)).unwrap();
        split.prepare_update(Some(&u)).unwrap();
        split.finish_update(Some(&y)).unwrap();
    }
    // At rest: the split's solves take no Newton step (checked below).
    let off = [y[0] + 0.01, y[1] + 0.01, y[2] - 0.01];
    whole.update(Some(&off), Some(&u)).unwrap();
    let at_rest = split.prepare_update(Some(&u)).map(|_| split.estimate().to_vec()).unwrap();
    let report = split.finish_update(Some(&off)).unwrap();
    assert_eq!(report.step.qp_iterations, 0, "the window is not at rest: {report:?}");
    let diff = |e: &[f64]| (0..4).map(|i| (e[i] - whole.estimate()[i]).abs()).fold(0.0, f64::max);
    let (got, kept) = (diff(split.estimate()), diff(&at_rest));
    assert!(got < 1e-5 && got < 1e-2 * kept, "split {got:e} from the whole update, the prediction {kept:e}");
}

/// The split update's second half refuses bad input and stays pending;
/// without a first half it is refused; a lost measurement keeps the
/// prediction's solution; an unfinished split counts its measurement lost.
#[test]
fn split_update_refuses_bad_input_and_handles_lost_measurements() {
    let (xs, ys, us) = noisy_run(50);
    let mut mhe = thesis_mhe::<RelativeMhe30>();
    mhe.initialize(&initial_guess(&ys[0]), &arrival(1e-3)).unwrap();
    assert!(matches!(mhe.finish_update(Some(&ys[0])), Err(SolverError::Settings(_))));
    for n in 0..ys.len() {
        let u = if n > 0 { Some(&us[n - 1][..]) } else { None };
        mhe.prepare_update(u).unwrap();
        if n == 20 {
            let before = mhe.estimate().to_vec();
            assert!(matches!(mhe.finish_update(Some(&[f64::NAN, 0.0, 0.0])), Err(SolverError::NonFinite { .. })));
            assert!(matches!(mhe.finish_update(Some(&[1.0, 0.0])), Err(SolverError::Dimension { .. })));
            assert_eq!(mhe.estimate(), &before[..], "a refused reading changes nothing");
        }
        if n % 9 == 4 {
            // Lost: the estimate is the prediction's solution.
            let before = mhe.estimate().to_vec();
            mhe.finish_update(None).unwrap();
            assert_eq!(mhe.estimate(), &before[..]);
        } else if n % 13 == 6 {
            // Never finished: the next update counts it lost.
        } else {
            mhe.finish_update(Some(&ys[n])).unwrap();
        }
    }
    let e = mhe.estimate();
    let x = xs[50];
    let pos_err = ((e[0] - x[0]).powi(2) + (e[1] - x[1]).powi(2) + (e[2] - x[2]).powi(2)).sqrt();
    assert!(pos_err < 0.05, "position error {pos_err} m");
}

/// With Huber rows the tangent takes the Huber gradient of the new
/// measurement (its residual clipped at the threshold): a 5 m range
/// outlier pulls the split update no more than the whole one.
#[test]
fn split_update_with_huber_rows_bounds_an_outlier() {
    use generated_examples::models::RelativeMhe30Robust;
    let (err, down) = error_after_outlier::<RelativeMhe30Robust>(35, 1, true);
    let (whole, _) = error_after_outlier::<RelativeMhe30Robust>(35, 1, false);
    println!("position error after the outlier: split {err:.4} m, whole update {whole:.4} m");
    assert_eq!(down, 1, "exactly the wild reading is downweighted");
    assert!(err < 0.05, "split Huber update: {err} m");
}

/// A range reading so far off that its weighted cost overflows, at step 35
/// of an exact run: both update forms refuse it with a typed error and keep
/// their estimates, the caller counts it lost, and every later update takes
/// its step, the two forms agreeing throughout (the split one by tangent
/// steps).
fn overflowing_range_is_refused_by_both_update_forms<M: OcpModel>(range: f64) {
    let (_, ys, us) = exact_run(45);
    let make = || initialized_mhe::<M>(&initial_guess(&ys[0]), 1e-3);
    let (mut whole, mut split) = (make(), make());
    let refused = |r: Result<_, SolverError>| matches!(r, Err(SolverError::NonFinite { index: 0, .. }));
    for n in 0..ys.len() {
        let u = if n > 0 { Some(&us[n - 1][..]) } else { None };
        split.prepare_update(u).unwrap();
        let (a, b) = if n == 35 {
            let wild = [range, ys[n][1], ys[n][2]];
            let (before, prepared) = (whole.estimate().to_vec(), split.estimate().to_vec());
            assert!(refused(whole.update(Some(&wild), u)), "step {n}: the whole update took the reading");
            assert!(refused(split.finish_update(Some(&wild))), "step {n}: the split update took the reading");
            assert_eq!(whole.estimate(), &before[..], "a refused reading changed the estimate");
            assert_eq!(split.estimate(), &prepared[..], "a refused reading changed the estimate");
            // The caller counts it lost.
            (whole.update(None, u).unwrap(), split.finish_update(None).unwrap())
        } else {
            (whole.update(Some(&ys[n]), u).unwrap(), split.finish_update(Some(&ys[n])).unwrap())
        };
        assert!(a.step.step_taken && b.step.step_taken, "step {n}: {a:?} {b:?}");
        assert!(!a.tangent_step && b.tangent_step == (n != 35), "step {n}: {a:?} {b:?}");
        let diff = (0..4).map(|i| (split.estimate()[i] - whole.estimate()[i]).abs()).fold(0.0, f64::max);
        assert!(diff < 1e-5, "step {n}: split {:?}, whole {:?}", split.estimate(), whole.estimate());
    }
}

/// A least-squares row's reading of 1e300 m, whose weighted square
/// overflows. Before, the whole update took it, its linearization failed at
/// every update until the reading left the window (30 samples), and the
/// split update took a finite tangent step to an estimate 1e299 m away.
#[test]
fn a_reading_whose_weighted_square_overflows_is_refused_by_both_update_forms() {
    overflowing_range_is_refused_by_both_update_forms::<RelativeMhe30>(1e300);
}

/// A Huber row's reading of 1.7e308 m (finite), whose linear cost
/// overflows. Taken, it made every update fail until it left the window.
#[test]
fn a_huber_reading_whose_cost_overflows_is_refused_by_both_update_forms() {
    overflowing_range_is_refused_by_both_update_forms::<generated_examples::models::RelativeMhe30Robust>(1.7e308);
}

#[test]
fn a_refused_prior_changes_nothing() {
    // After ten good updates, a prior whose weight is not positive
    // definite, or not symmetric, is refused, and the estimator goes on
    // as it was (it wrote the prior before checking it, and every later
    // update failed).
    let (_, ys, us) = exact_run(20);
    let mut mhe = initialized_mhe::<RelativeMhe30>(&initial_guess(&ys[0]), 1e-3);
    mhe.update(Some(&ys[0]), None).unwrap();
    for n in 1..=10 {
        mhe.update(Some(&ys[n]), Some(&us[n - 1])).unwrap();
    }
    let before = mhe.estimate().to_vec();
    let mut negative = vec![0.0; 16];
    for i in 0..4 {
        negative[i * 5] = -1.0;
    }
    assert!(matches!(mhe.initialize(&[100.0, 100.0, 100.0, 0.0], &negative), Err(SolverError::Settings(_))));
    let mut asymmetric = arrival(1.0);
    asymmetric[1] = 0.5;
    assert!(matches!(mhe.initialize(&[100.0, 100.0, 100.0, 0.0], &asymmetric), Err(SolverError::NotSymmetric { .. })));
    assert_eq!(mhe.estimate(), &before[..], "a refused prior moved the estimate");
    let r = mhe.update(Some(&ys[11]), Some(&us[10])).unwrap();
    assert!(r.step.step_taken, "{r:?}");
}

#[test]
fn mhe_settings_carry_the_qp_and_a_stop() {
    use ocp_runtime::RiccatiSettings;
    let weights = (measurement_weights(0.0167, 0.0175), input_weights());
    let bad = MheSettings { kkt_tolerance: -1.0, ..MheSettings::default() };
    assert!(Mhe::<RelativeMhe30>::new(bad, &weights.0, &weights.1).is_err());
    let bad = MheSettings { qp: RiccatiSettings::default().tolerance(0.0), ..MheSettings::default() };
    assert!(Mhe::<RelativeMhe30>::new(bad, &weights.0, &weights.1).is_err());
    // Up to 20 Gauss-Newton iterations, stopped at KKT 1e-8: on exact data
    // the estimate is the truth once the window is full.
    let settings =
        MheSettings { iterations: 20, kkt_tolerance: 1e-8, qp: RiccatiSettings::default().tolerance(1e-10), ..MheSettings::default() };
    let (xs, ys, us) = exact_run(40);
    let mut mhe = Mhe::<RelativeMhe30>::new(settings, &weights.0, &weights.1).unwrap();
    mhe.initialize(&initial_guess(&ys[0]), &arrival(1e-3)).unwrap();
    mhe.update(Some(&ys[0]), None).unwrap();
    for n in 1..=40 {
        let r = mhe.update(Some(&ys[n]), Some(&us[n - 1])).unwrap();
        assert!(r.step.step_taken && r.step.kkt < 1e-8, "update {n}: {r:?}");
    }
    let e = mhe.estimate();
    for i in 0..4 {
        assert!((e[i] - xs[40][i]).abs() < 1e-5, "state {i}: {} against {}", e[i], xs[40][i]);
    }
}

/// An odometry reading of 1e160 m/s, finite, whose weighted square
/// overflows: refused by both update forms, the estimator unchanged, and
/// the next good update taken.
#[test]
fn an_input_reading_whose_weighted_square_overflows_is_refused() {
    let (_, ys, us) = exact_run(12);
    let mut mhe = initialized_mhe::<RelativeMhe30>(&initial_guess(&ys[0]), 1e-3);
    mhe.update(Some(&ys[0]), None).unwrap();
    for n in 1..10 {
        mhe.update(Some(&ys[n]), Some(&us[n - 1])).unwrap();
    }
    let before = mhe.estimate().to_vec();
    let mut wild = us[9];
    wild[0] = 1e160;
    let whole = mhe.update(Some(&ys[10]), Some(&wild));
    assert!(matches!(whole, Err(SolverError::NonFinite { index: 0, .. })), "the whole update took the reading: {whole:?}");
    let split = mhe.prepare_update(Some(&wild));
    assert!(matches!(split, Err(SolverError::NonFinite { index: 0, .. })), "the split update took the reading: {split:?}");
    assert_eq!(mhe.estimate(), &before[..], "a refused reading changed the estimate");
    mhe.update(Some(&ys[10]), Some(&us[9])).unwrap();
}

/// The prior moves for the first time when the window slides past its
/// first sample: after `N + 1` updates the window holds samples `0..=N`
/// and the prior is still the one given to `initialize`.
#[test]
fn the_arrival_cost_moves_once_the_window_is_full() {
    let (_, ys, us) = exact_run(40);
    let guess = initial_guess(&ys[0]);
    let mut mhe = initialized_mhe::<RelativeMhe30>(&guess, 1e-3);
    let n = mhe.window();
    for k in 0..=n + 1 {
        let prior = mhe.arrival_cost().0.as_slice().to_vec();
        mhe.update(Some(&ys[k]), if k > 0 { Some(&us[k - 1][..]) } else { None }).unwrap();
        let moved = mhe.arrival_cost().0.as_slice() != &prior[..];
        assert_eq!(moved, k == n + 1, "update {k} of a window of {n}: prior moved {moved}");
    }
    assert_ne!(mhe.arrival_cost().0.as_slice(), &guess[..]);
}

/// The covariance is the inverse Hessian of the window's last state, on
/// the linearization the update stepped on: the estimate's first-order
/// response to a change `d` in reading `j` of the last sample is
/// `P H_j' w_j d`, with `H` the reading's Jacobian (by differences) and
/// `w` the measurement weights.
#[test]
fn the_covariance_gives_the_estimates_response_to_the_last_reading() {
    let (_, ys, us) = exact_run(25);
    let w = measurement_weights(0.0167, 0.0175);
    let make = || initialized_mhe::<RelativeMhe30>(&initial_guess(&ys[0]), 1e-3);
    let mut mhes: Vec<_> = (0..4).map(|_| make()).collect();
    let last = ys.len() - 1;
    for k in 0..last {
        let u = if k > 0 { Some(&us[k - 1][..]) } else { None };
        for m in mhes.iter_mut() {
            m.update(Some(&ys[k]), u).unwrap();
        }
    }
    let u = Some(&us[last - 1][..]);
    mhes[0].update(Some(&ys[last]), u).unwrap();
    let x: [f64; 4] = mhes[0].estimate().try_into().unwrap();
    let p = mhes[0].covariance().clone();
    let mut jac = [[0.0; 4]; 3];
    for c in 0..4 {
        let (mut xp, mut xm) = (x, x);
        xp[c] += 1e-6;
        xm[c] -= 1e-6;
        let (fp, fm) = (measure(&xp), measure(&xm));
        for r in 0..3 {
            jac[r][c] = (fp[r] - fm[r]) / 2e-6;
        }
    }
    let d = 1e-5;
    for j in 0..3 {
        let mut y = ys[last];
        y[j] += d;
        mhes[j + 1].update(Some(&y), u).unwrap();
        for c in 0..4 {
            let moved = (mhes[j + 1].estimate()[c] - x[c]) / d;
            let want: f64 = (0..4).map(|i| p[(c, i)] * jac[j][i] * w[j]).sum();
            let scale = (0..4).map(|i| (p[(c, i)] * jac[j][i] * w[j]).abs()).sum::<f64>();
            assert!((moved - want).abs() <= 1e-3 * scale + 1e-9, "reading {j}, state {c}: moved {moved:e}, P H' w gives {want:e}");
        }
    }
}

/// On exact readings the window's estimated inputs are the odometry
/// readings, the newest at `N_E - 1`; one interval beyond is an error.
#[test]
fn the_input_estimates_are_the_exact_readings() {
    let (_, ys, us) = exact_run(40);
    let mut mhe = initialized_mhe::<RelativeMhe30>(&initial_guess(&ys[0]), 1e-3);
    mhe.update(Some(&ys[0]), None).unwrap();
    for k in 1..ys.len() {
        mhe.update(Some(&ys[k]), Some(&us[k - 1])).unwrap();
    }
    let n = mhe.window();
    for back in 0..5 {
        let est = mhe.input_estimate(n - 1 - back).unwrap();
        let read = &us[ys.len() - 2 - back];
        let err = est.iter().zip(read).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(err < 1e-6, "interval {}: {est:?} against the reading {read:?}", n - 1 - back);
    }
    assert!(matches!(mhe.input_estimate(n), Err(SolverError::StageOutOfRange { .. })));
}

#[test]
fn state_bounds_set_at_run_time_hold_and_a_refused_set_changes_nothing() {
    let (xs, ys, us) = exact_run(100);
    let mut mhe = initialized_mhe::<RelativeMhe30>(&initial_guess(&ys[0]), 1e-3);
    mhe.update(Some(&ys[0]), None).unwrap();
    for n in 1..=65 {
        mhe.update(Some(&ys[n]), Some(&us[n - 1])).unwrap();
    }
    assert!((mhe.estimate()[0] - xs[65][0]).abs() < 1e-6, "exact readings give the true state");
    // The declaration bounds the three positions, not the orientation. A
    // bound on x below the truth: the window's states must respect it.
    let inf = f64::INFINITY;
    let cap = xs[65][0] - 0.3;
    let (lower, upper) = ([0.0, -3.0, 0.0, -inf], [cap, 3.0, 1.0, inf]);
    let refused = [
        mhe.set_state_bounds(&lower, &[inf, 3.0, 1.0, inf]),
        mhe.set_state_bounds(&lower, &[cap, 3.0, 1.0, 10.0]),
        mhe.set_state_bounds(&[0.0, -3.0, f64::NAN, -inf], &upper),
        mhe.set_state_bounds(&[cap + 1.0, -3.0, 0.0, -inf], &upper),
        mhe.set_state_bounds(&lower[..3], &upper),
    ];
    assert!(refused.iter().all(|r| matches!(r, Err(SolverError::Bound { .. } | SolverError::Dimension { .. }))), "{refused:?}");
    let r = mhe.update(Some(&ys[66]), Some(&us[65])).unwrap();
    assert!(r.step.step_taken && (mhe.estimate()[0] - xs[66][0]).abs() < 1e-6, "a refused set changed the bounds");
    mhe.set_state_bounds(&lower, &upper).unwrap();
    for n in 67..=70 {
        mhe.update(Some(&ys[n]), Some(&us[n - 1])).unwrap();
        assert!(mhe.estimate()[0] <= cap + 1e-6, "step {n}: {} above the bound {cap}", mhe.estimate()[0]);
    }
    mhe.set_state_bounds(&[0.0, -3.0, 0.0, -inf], &[6.0, 3.0, 1.0, inf]).unwrap();
    // Lifted, the estimate is back within a centimetre in five real-time
    // iterations and stays there (the arrival cost still carries some of
    // the capped window).
    for n in 71..=100 {
        mhe.update(Some(&ys[n]), Some(&us[n - 1])).unwrap();
        let e = (mhe.estimate()[0] - xs[n][0]).abs();
        assert!(n < 75 || e < 1e-2, "step {n}: {e} from the truth once the bound is lifted");
    }
}
