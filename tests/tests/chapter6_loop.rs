//! A short S1 case 1 run of the Chapter 6 loop (MHE per robot + centralized
//! MPC) against the thesis's bounds: estimation accuracy, tracking after the
//! transient, no collision, controls inside (6.12), no QP failure.

use generated_examples::scenarios::chapter6::{run, LoopConfig, Scenario};

#[test]
fn short_s1_case_1_loop_tracks_and_keeps_its_distances() {
    let cfg = LoopConfig { steps: Some(100), ..LoopConfig::new(Scenario::S1) };
    let (samples, s) = run(&cfg, |_, _| {}).unwrap();
    assert_eq!(samples.len(), 101);
    assert!(s.qp_failures.is_empty(), "QP failures {:?}", s.qp_failures);
    for (i, &(pos, ang)) in s.est_rmse.iter().enumerate() {
        // Thesis, S1: estimation within ~10 cm / ~0.18 rad.
        assert!(pos < 0.12 && ang < 0.2, "robot {i}: estimation RMSE {pos} m, {ang} rad");
    }
    // No collision beyond 1e-3 m, on the true states.
    assert!(s.min_pair_distance > s.pair_limit - 1e-3, "pairwise {} < {}", s.min_pair_distance, s.pair_limit);
    assert!(s.min_observer_distance > s.observer_limit - 1e-3, "observer {} < {}", s.min_observer_distance, s.observer_limit);
    assert!(s.worst_control_violation <= 1e-9, "control bound violated by {}", s.worst_control_violation);
    // From initial errors of 1.2 to 3.2 m, every robot is near its reference
    // after the transient (second half of these 20 s).
    for (i, &(pos, _)) in s.track_rmse.iter().enumerate() {
        assert!(pos < 0.35, "robot {i}: tracking RMSE {pos} m over the second half");
    }
}

#[test]
fn short_s1_loop_survives_packet_loss_and_a_burst() {
    use generated_examples::scenarios::chapter6::Faults;
    let faults = Faults { measurement_loss: 0.3, odometry_loss: 0.3, burst: Some((8.0, 2.0)), seed: 3, ..Faults::default() };
    let cfg = LoopConfig { steps: Some(100), faults, ..LoopConfig::new(Scenario::S1) };
    let (_, s) = run(&cfg, |_, _| {}).unwrap();
    assert!(s.lost_measurements > 60 && s.lost_odometry > 60, "{} / {} lost", s.lost_measurements, s.lost_odometry);
    assert!(s.qp_failures.is_empty(), "QP failures {:?}", s.qp_failures);
    for (i, &(pos, ang)) in s.est_rmse.iter().enumerate() {
        assert!(pos < 0.2 && ang < 0.3, "robot {i}: estimation RMSE {pos} m, {ang} rad under 30% loss");
    }
    assert!(s.min_pair_distance > s.pair_limit - 1e-3 && s.min_observer_distance > s.observer_limit - 1e-3);
}

#[test]
fn huber_mhe_keeps_s1_estimates_through_outliers() {
    use generated_examples::scenarios::chapter6::Faults;
    let faults = Faults { outlier_rate: 0.1, seed: 3, ..Faults::default() };
    let plain = LoopConfig { steps: Some(100), faults: faults.clone(), ..LoopConfig::new(Scenario::S1) };
    let robust = LoopConfig { robust_mhe: true, ..plain.clone() };
    let (_, p) = run(&plain, |_, _| {}).unwrap();
    let (_, r) = run(&robust, |_, _| {}).unwrap();
    assert!(r.outliers > 10, "{} outliers", r.outliers);
    let worst = |s: &generated_examples::scenarios::chapter6::Summary| s.est_rmse.iter().map(|e| e.0).fold(0.0, f64::max);
    eprintln!("S1, 100 steps, 10% outliers: worst estimation RMSE {:.3} m (least squares) against {:.3} m (Huber)", worst(&p), worst(&r));
    assert!(worst(&r) < 0.15, "Huber MHE: worst estimation RMSE {} m under 10% outliers", worst(&r));
    assert!(worst(&r) < 0.5 * worst(&p), "Huber {} m against least squares {} m", worst(&r), worst(&p));
    assert!(r.min_pair_distance > r.pair_limit - 1e-3 && r.min_observer_distance > r.observer_limit - 1e-3);
}

#[test]
fn infeasible_starts_and_crossing_references_keep_the_loop_running() {
    use generated_examples::scenarios::chapter6::Faults;
    // Robot 2 starts 0.25 m from robot 1 (limit 0.45 m), robot 3 0.4 m from
    // the observer (limit 0.525 m): the first QPs are infeasible as hard
    // problems; softened, they give controls that separate the robots.
    let faults = Faults { colliding_start: true, seed: 3, ..Faults::default() };
    let cfg = LoopConfig { steps: Some(60), faults, ..LoopConfig::new(Scenario::S1) };
    let (samples, s) = run(&cfg, |_, _| {}).unwrap();
    assert!(s.qp_failures.is_empty(), "QP failures {:?}", s.qp_failures);
    assert!(s.softened_steps > 0, "the status must say that constraints were softened");
    assert!(samples[0].max_slack > 0.0, "the first step is softened");
    assert!(s.min_pair_distance > 0.25 - 1e-3, "robots 1 and 2 came closer than they started: {} m", s.min_pair_distance);
    let last = samples.last().unwrap();
    let d12 = (0..3).map(|c| (last.truth[0][c] - last.truth[1][c]).powi(2)).sum::<f64>().sqrt();
    assert!(d12 > s.pair_limit, "still {d12} m apart at the end");

    // Robot 2 asked to fly robot 1's circle: the two stay apart all along.
    let faults = Faults { crossing_references: true, seed: 3, ..Faults::default() };
    let cfg = LoopConfig { steps: Some(100), faults, ..LoopConfig::new(Scenario::S2) };
    let (_, s) = run(&cfg, |_, _| {}).unwrap();
    assert!(s.qp_failures.is_empty(), "QP failures {:?}", s.qp_failures);
    assert!(s.min_pair_distance > s.pair_limit - 0.05, "crossing references: {} m", s.min_pair_distance);
}

/// The advanced-step split with estimates in the loop: each MHE's update in
/// two halves (the measurement a tangent step), and the MPC's tangent step
/// from the state its model predicted to the MHEs' estimate (they differ by
/// the estimation's innovation). It still estimates and tracks as the whole
/// updates do, inside the control bounds and the distances.
#[test]
fn advanced_step_loop_tracks_as_rti_does() {
    let rti = LoopConfig { steps: Some(100), ..LoopConfig::new(Scenario::S1) };
    let advanced = LoopConfig { advanced_step: true, ..rti.clone() };
    let (_, r) = run(&rti, |_, _| {}).unwrap();
    let (_, a) = run(&advanced, |_, _| {}).unwrap();
    assert!(a.qp_failures.is_empty(), "QP failures {:?}", a.qp_failures);
    assert!(a.worst_control_violation <= 1e-9, "control bound violated by {}", a.worst_control_violation);
    assert!(a.min_pair_distance > a.pair_limit - 1e-3, "pairwise {} < {}", a.min_pair_distance, a.pair_limit);
    assert!(a.min_observer_distance > a.observer_limit - 1e-3, "observer {}", a.min_observer_distance);
    for (i, (&(ea, _), &(er, _))) in a.est_rmse.iter().zip(&r.est_rmse).enumerate() {
        assert!(ea < 1.05 * er + 0.002, "robot {i}: estimation RMSE {ea} m split against {er} m whole");
    }
    assert!(a.measurement_to_control.is_some() && a.mhe_finish_time.len() == 3);
    for (i, (&(pa, _), &(pr, _))) in a.track_rmse.iter().zip(&r.track_rmse).enumerate() {
        println!("robot {i}: tracking RMSE {pa:.4} m advanced, {pr:.4} m RTI");
        assert!(pa < 1.05 * pr + 0.005, "robot {i}: tracking RMSE {pa} m advanced against {pr} m RTI");
    }
}

/// S2 with 10% outliers and a least-squares MHE (the fault table's row):
/// the estimates are wrong by half a metre and the MPC's QPs are badly
/// conditioned (soft collision rows near their corners). At step 212 a
/// solve's stationarity stalled at its rounding floor near 3e-3 while the
/// complementarity fell to 1e-21, until a Riccati factor broke down and the
/// step failed; the IPM now stops there with `AlmostSolved`.
#[test]
fn outliers_with_a_least_squares_mhe_fail_no_qp() {
    use generated_examples::scenarios::chapter6::Faults;
    let faults = Faults { outlier_rate: 0.1, seed: 7, ..Faults::default() };
    let cfg = LoopConfig { steps: Some(230), faults, ..LoopConfig::new(Scenario::S2) };
    let (_, s) = run(&cfg, |_, _| {}).unwrap();
    assert!(s.outliers > 50, "{} outliers", s.outliers);
    assert!(s.qp_failures.is_empty(), "QP failures {:?}", s.qp_failures);
}

/// The control applied is inside its hard bounds exactly, not only to the
/// QP's tolerance: S2 case 2 applied one 3.8e-9 beyond its bound (after an
/// active-set correction of the Riccati IPM) before the RTI step clipped
/// the QP's solution into the bounds.
#[test]
fn s2_case_2_loop_applies_controls_exactly_inside_their_bounds() {
    let cfg = LoopConfig { case: 2, ..LoopConfig::new(Scenario::S2) };
    let (_, s) = run(&cfg, |_, _| {}).unwrap();
    assert!(s.qp_failures.is_empty(), "QP failures {:?}", s.qp_failures);
    assert!(s.worst_control_violation <= 0.0, "control bound violated by {:e}", s.worst_control_violation);
}

/// A 20 s blackout of every packet (S2, from 20 s to 40 s): each robot
/// unmeasured for longer than the MHE's window is driven on its
/// reference's speeds, its estimators restart from the first reading after
/// it (keeping the heading dead-reckoned on the commanded speeds), and ten
/// seconds later every estimate and every robot is back. (Before, the MPC
/// steered on estimates that drifted on held odometry, the robots left the
/// MHE's region X, and the estimates stayed 2-3 m off.)
#[test]
fn s2_estimates_and_tracking_recover_after_a_long_blackout() {
    use generated_examples::scenarios::chapter6::Faults;
    let faults = Faults { burst: Some((20.0, 20.0)), ..Faults::default() };
    let cfg = LoopConfig { steps: Some(600), faults, ..LoopConfig::new(Scenario::S2) };
    let (samples, s) = run(&cfg, |_, _| {}).unwrap();
    assert!(s.qp_failures.is_empty(), "QP failures {:?}", s.qp_failures);
    assert_eq!(s.restarts, 3, "one restart per robot");
    assert!(s.blind_robot_steps > 3 * 150, "{} robot-steps blind", s.blind_robot_steps);
    let dist = |a: &[f64; 4], b: &[f64; 4]| (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>().sqrt();
    let after: Vec<_> = samples.iter().filter(|x| x.t >= 50.0).collect();
    for i in 0..3 {
        let est = after.iter().map(|x| dist(&x.estimate[i], &x.truth[i])).fold(0.0, f64::max);
        let track = after.iter().map(|x| dist(&x.truth[i], &x.reference[i])).fold(0.0, f64::max);
        eprintln!("robot {i}, from 10 s after the blackout: worst estimation error {est:.3} m, worst tracking error {track:.3} m");
        assert!(est < 0.25, "robot {i}: estimate still {est} m off");
        assert!(track < 0.5, "robot {i}: still {track} m from its reference");
    }
}

#[test]
fn collision_avoidance_acts_in_periods_as_fig_6_6_shades_them() {
    // S1 case 1 over its first 30 s: the robots' references pass close
    // near t = 10-20 s, where the plan's collision rows reach their bound.
    let cfg = LoopConfig { steps: Some(150), ..LoopConfig::new(Scenario::S1) };
    let (samples, _) = run(&cfg, |_, _| {}).unwrap();
    let acting: Vec<f64> = samples.iter().filter(|s| s.collision_active).map(|s| s.t).collect();
    assert!(!acting.is_empty() && acting.len() < samples.len() / 2, "{} of {} samples", acting.len(), samples.len());
    assert!(acting.iter().all(|&t| t > 5.0), "acting at {acting:?}");
}

/// The observer's yaw rate the MPC takes as a parameter: its raw reading
/// carries the odometry's noise (sigma 0.0873 rad/s, `INPUT_STD`), the
/// MHEs' windowed estimate much less. This is the error the report's
/// tracking row quotes for each run.
#[test]
fn the_mpc_takes_a_steadier_observer_yaw_rate_from_the_mhes_than_from_its_reading() {
    use generated_examples::models::relative::INPUT_STD;
    let estimated = LoopConfig { steps: Some(60), ..LoopConfig::new(Scenario::S1) };
    let raw = LoopConfig { raw_observer_odometry: true, ..estimated.clone() };
    let (_, est) = run(&estimated, |_, _| {}).unwrap();
    let (_, raw) = run(&raw, |_, _| {}).unwrap();
    let sigma = INPUT_STD[5];
    // 61 draws of the reading: its RMS within 25% of sigma.
    assert!((raw.observer_yaw_rate_error / sigma - 1.0).abs() < 0.25, "raw reading off by {} rad/s RMS", raw.observer_yaw_rate_error);
    assert!(
        est.observer_yaw_rate_error < 0.5 * raw.observer_yaw_rate_error,
        "estimated {} against raw {} rad/s RMS",
        est.observer_yaw_rate_error,
        raw.observer_yaw_rate_error
    );
    assert!(est.mean_range > 1.0 && est.mean_range < 10.0, "mean range {} m", est.mean_range);
}
