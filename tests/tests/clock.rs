//! The clock a solver times its phases with: the default one, a user's, or
//! none.

use ocp_runtime::{ocp, RtiSolver, SolverSettings};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

ocp! {
    /// A point mass driven to the origin.
    pub struct Mass;
    horizon = 10;
    state p, v;
    control f;
    dynamics ode(rk4, dt = 0.1) { der(p) = v; der(v) = f; }
    stage_residual { p; v; f; }
    terminal_residual { p; v; }
    bounds { -1.0 <= f <= 1.0; }
}

static TICKS: AtomicU64 = AtomicU64::new(0);

/// A clock that moves one millisecond each time it is read.
fn ticking() -> Duration {
    Duration::from_millis(TICKS.fetch_add(1, Ordering::SeqCst))
}

static BACKWARDS: AtomicU64 = AtomicU64::new(1_000_000);

/// A clock that goes back a millisecond each time it is read.
fn backwards() -> Duration {
    Duration::from_millis(BACKWARDS.fetch_sub(1, Ordering::SeqCst))
}

fn step(mpc: &mut RtiSolver<Mass>) {
    mpc.prepare().unwrap();
    mpc.feedback(&[1.0, 0.0]).unwrap();
    mpc.shift();
}

#[test]
fn phases_are_timed_by_the_clock_set_and_not_without_one() {
    let mut mpc = RtiSolver::<Mass>::new(SolverSettings::default()).unwrap();
    step(&mut mpc);
    assert!(mpc.timings().feedback > Duration::ZERO, "the std build has a clock from the start");

    mpc.set_clock(Some(ticking));
    step(&mut mpc);
    let t = mpc.timings();
    // Each phase reads the clock at its start and end, and the QP inside
    // the feedback once more at each: whole milliseconds, the QP within the
    // feedback.
    assert_eq!(t.linearize, Duration::from_millis(1));
    assert_eq!(t.condense, Duration::from_millis(1));
    assert!(t.qp >= Duration::from_millis(1) && t.qp < t.feedback, "{t:?}");
    assert_eq!(t.feedback.subsec_micros() % 1000, 0);

    mpc.set_clock(Some(backwards));
    step(&mut mpc);
    let t = mpc.timings();
    assert_eq!((t.preparation, t.feedback), (Duration::ZERO, Duration::ZERO), "a clock going back gives zero, not a panic");

    mpc.set_clock(None);
    step(&mut mpc);
    let t = mpc.timings();
    assert_eq!((t.linearize, t.preparation, t.qp, t.feedback), (Duration::ZERO, Duration::ZERO, Duration::ZERO, Duration::ZERO));
}
