//! What the guess, bound and warm-start setters change, seen through the
//! getters and the next step, on a double integrator with a hard bound.

use ocp_runtime::{ocp, RtiSolver, SolverError, SolverSettings};

ocp! {
    /// A double integrator; its position bounded, its speed not.
    pub struct Bounded;
    horizon = 10;
    state p, v;
    control a;
    dynamics discrete {
        next(p) = p + 0.1 * v;
        next(v) = v + 0.1 * a;
    }
    stage_residual { p; v; a; }
    terminal_residual { p; v; }
    bounds { -1.0 <= a <= 1.0; -0.5 <= p <= 2.0; }
}

const INF: f64 = f64::INFINITY;

fn solver() -> RtiSolver<Bounded> {
    RtiSolver::new(SolverSettings::default()).unwrap()
}

#[test]
fn bounds_may_meet_but_not_cross_and_are_finite_where_declared() {
    let mut s = solver();
    let bound = |r: Result<(), SolverError>| match r {
        Err(SolverError::Bound { index, reason, .. }) => Some((index, reason.contains("exceeds"))),
        Err(e) => panic!("{e:?}"),
        Ok(()) => None,
    };
    assert_eq!(bound(s.set_state_bounds(&[-0.5, -INF], &[-0.5, INF])), None, "meeting bounds fix the component");
    assert_eq!(bound(s.set_state_bounds(&[0.0, -INF], &[-0.1, INF])), Some((0, true)));
    assert_eq!(bound(s.set_state_bounds(&[-0.5, -INF], &[2.0, 5.0])), Some((1, false)), "finite where declared infinite");
    assert_eq!(bound(s.set_state_bounds(&[-0.5, -INF], &[f64::NAN, INF])), Some((0, false)));
    assert_eq!(bound(s.set_state_bounds(&[f64::NAN, -INF], &[2.0, INF])), Some((0, false)));
    // NaN where the declaration leaves the state unbounded, too.
    assert_eq!(bound(s.set_state_bounds(&[-0.5, f64::NAN], &[2.0, INF])), Some((1, false)));
    assert_eq!(bound(s.set_state_bounds(&[-0.5, -INF], &[2.0, f64::NAN])), Some((1, false)));
    assert_eq!(bound(s.set_control_bounds(&[0.3], &[0.2])), Some((0, true)));
    // New bounds act on the next step: the plan from p = 1 wants to brake
    // at -1; it may only brake at -0.2 now.
    s.set_state_bounds(&[-0.5, -INF], &[2.0, INF]).unwrap();
    s.set_control_bounds(&[-0.2], &[0.3]).unwrap();
    s.feedback(&[1.0, 0.0]).unwrap();
    assert!(s.controls().iter().all(|&a| (-0.2 - 1e-7..=0.3 + 1e-7).contains(&a)), "{:?}", s.controls());
    assert!(s.control()[0] < -0.19, "{:?}", s.control());
}

#[test]
fn guesses_are_the_trajectory_until_the_next_step() {
    let mut s = solver();
    s.set_control_guess(3, &[0.25]).unwrap();
    s.set_state_guess(4, &[1.0, 2.0]).unwrap();
    assert_eq!(s.control_at(3).unwrap(), [0.25]);
    assert_eq!(s.state(4).unwrap(), [1.0, 2.0]);
    s.set_control_guess(0, &[-0.75]).unwrap();
    assert_eq!(s.control(), [-0.75]);
    assert_eq!(s.control(), s.control_at(0).unwrap());
}

/// A solver after three closed-loop steps.
fn with_history() -> RtiSolver<Bounded> {
    let mut s = solver();
    for x in [[1.5, 0.0], [1.2, -0.4], [0.9, -0.5]] {
        s.feedback(&x).unwrap();
        s.shift();
    }
    s
}

#[test]
fn after_reset_warm_start_a_step_is_a_new_solvers() {
    let (mut warm, mut reset, mut fresh) = (with_history(), with_history(), solver());
    reset.reset_warm_start();
    for k in 0..=10 {
        fresh.set_state_guess(k, reset.state(k).unwrap()).unwrap();
        if k < 10 {
            fresh.set_control_guess(k, reset.control_at(k).unwrap()).unwrap();
        }
    }
    let x = [0.6, -0.45];
    let (a, b) = (reset.feedback(&x).unwrap(), fresh.feedback(&x).unwrap());
    assert_eq!((a.qp_iterations, reset.controls()), (b.qp_iterations, fresh.controls()));
    // The warm start must matter for this to mean anything.
    let w = warm.feedback(&x).unwrap();
    assert_ne!((w.qp_iterations, warm.controls()), (a.qp_iterations, reset.controls()));
}
