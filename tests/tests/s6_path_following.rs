//! S6 (Chapter 4) against the thesis: from its two named starts, MPFC
//! without terminal ingredients brings the robot to the path's end with the
//! value function strictly decreasing, `lambda` never decreasing and the
//! constraints `W` and `X_0` met (Fig. 4.4, 4.5), and on the path within
//! 1 mm wherever `Z_eps` (4.4) asks for it.

use generated_examples::models::path_following::{path_point, EPSILON, ON_PATH_BAND};
use generated_examples::scenarios::s6::{initial_path_parameter, run, S6Config};

#[test]
fn initial_path_parameter_minimizes_the_distance() {
    let x0 = [-4.0, -0.7, 0.0];
    let l0 = initial_path_parameter(&x0);
    let d = |l: f64| (0..3).map(|i| (x0[i] - path_point(l)[i]).powi(2)).sum::<f64>();
    for k in 0..=1800 {
        let l = -20.0 + 0.01 * k as f64;
        assert!(d(l0) <= d(l) + 1e-12, "lambda0 = {l0} but lambda = {l} is closer");
    }
    assert!((-20.0..=-2.0).contains(&l0));
}

#[test]
fn thesis_starts_reach_the_path_end_with_decreasing_value() {
    for x0 in [[-20.0, 0.0, 0.0], [-4.0, -0.7, 0.0]] {
        let r = run(&S6Config::new(x0)).unwrap();
        assert!(r.reached_target, "{x0:?}: V only reached {:e} in {} steps", r.values.last().unwrap(), r.values.len());
        assert!(
            r.value_strictly_decreasing(),
            "{x0:?}: V must decrease strictly (worst relative decrease {:e})",
            r.worst_relative_decrease()
        );
        assert!(r.final_distance() < 1e-2, "{x0:?}: |z - z^r| = {:e}", r.final_distance());
        assert!(r.lambda_monotone(), "{x0:?}: lambda must not decrease");
        assert_eq!(r.qp_failures, 0);
        for w in &r.controls {
            assert!(w[0].abs() <= 4.0 + 1e-9 && w[1].abs() <= std::f64::consts::FRAC_PI_2 + 1e-9, "{w:?} outside U");
            assert!((-1e-9..=4.0 + 1e-9).contains(&w[2]), "g = {} outside G", w[2]);
        }
        for z in &r.states {
            assert!((-20.0 - 1e-6..=1e-6).contains(&z[0]) && z[1].abs() <= 1.0 + 1e-6, "{z:?} outside X_0");
        }
        let near_end: Vec<_> = r.states.iter().filter(|z| z[3] > -EPSILON).collect();
        assert!(near_end.len() > 5, "{x0:?}: the loop must pass lambda = -eps");
        for z in near_end {
            let p = path_point(z[3]);
            assert!((0..3).all(|i| (z[i] - p[i]).abs() <= ON_PATH_BAND + 1e-7), "{z:?} off the path p = {p:?}");
        }
    }
}

#[test]
fn without_the_on_path_rows_the_robot_is_off_the_path_near_its_end() {
    // The spatial hull of Z_eps alone: the weights keep the robot near
    // the path, but not within the band (3.5 mm from (-20, 0, 0)).
    let r = run(&S6Config { on_path: false, ..S6Config::new([-20.0, 0.0, 0.0]) }).unwrap();
    assert!(r.reached_target && r.value_strictly_decreasing());
    assert!(r.worst_path_error_near_end() > 2.0 * ON_PATH_BAND, "{:e}", r.worst_path_error_near_end());
}
