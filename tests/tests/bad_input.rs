//! Bad input to the solver: refused with a typed error, nothing changed,
//! and the next step works. An infeasible QP gives a status and the
//! fallback control, and the next feasible step works again.

use generated_examples::models::squaring::Squaring;
use ocp_macros::ocp;
use ocp_runtime::{ClarabelSettings, OcpModel, QpSettings, QpStatus, RiccatiSettings, RtiSolver, SolverError, SolverSettings};

ocp! {
    /// A double integrator with a hard bound on the position.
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

ocp! {
    /// `|p|` written as `sqrt(p^2)`: its derivative is 0 / 0 at `p = 0`,
    /// where the dynamics themselves are finite.
    pub struct Kinked;
    horizon = 5;
    state p;
    control a;
    dynamics discrete {
        next(p) = p + 0.1 * sqrt(p * p) + 0.1 * a;
    }
    stage_residual { p; a; }
    terminal_residual { p; }
    bounds { -1.0 <= a <= 1.0; }
}

ocp! {
    /// The same kink in a path constraint's Jacobian, the dynamics linear.
    pub struct KinkedConstraint;
    horizon = 5;
    state p;
    control a;
    dynamics discrete {
        next(p) = p + 0.1 * a;
    }
    stage_residual { p; a; }
    terminal_residual { p; }
    bounds { -1.0 <= a <= 1.0; }
    path_constraints { sqrt(p * p) + a <= 2.0; }
}

ocp! {
    /// A drift `sqrt(c)` a stage parameter scales: not finite where `c < 0`.
    pub struct Drift;
    horizon = 4;
    state p;
    control a;
    param c;
    dynamics discrete {
        next(p) = p + 0.1 * sqrt(c) + 0.1 * a;
    }
    stage_residual { p; a; }
    terminal_residual { p; }
}

fn paths() -> [QpSettings; 3] {
    [RiccatiSettings::default().into(), ClarabelSettings::sparse().into(), ClarabelSettings::condensed().into()]
}

#[test]
fn non_finite_and_misshapen_input_is_refused_and_changes_nothing() {
    for qp in paths() {
        let mut s = RtiSolver::<Bounded>::new(SolverSettings::default().qp(qp.clone())).unwrap();
        s.feedback(&[1.0, 0.0]).unwrap();
        let before = s.controls().clone();
        let err = s.feedback(&[f64::NAN, 0.0]).unwrap_err();
        assert_eq!(err, SolverError::NonFinite { what: "initial state", stage: 0, index: 0 });
        assert_eq!(s.feedback(&[1.0]).unwrap_err(), SolverError::Dimension { what: "initial state", expected: 2, found: 1 });
        assert!(matches!(s.set_reference(3, &[0.0, f64::INFINITY, 0.0]), Err(SolverError::NonFinite { stage: 3, index: 1, .. })));
        assert!(matches!(s.set_reference(10, &[0.0; 3]), Err(SolverError::StageOutOfRange { stage: 10, horizon: 10 })));
        assert!(matches!(s.set_weight(0, &[1.0, 2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]), Err(SolverError::NotSymmetric { .. })));
        assert!(matches!(s.set_state_bounds(&[-0.5, f64::NEG_INFINITY], &[-1.0, f64::INFINITY]), Err(SolverError::Bound { .. })));
        assert!(matches!(s.set_control_bounds(&[f64::NEG_INFINITY], &[1.0]), Err(SolverError::Bound { .. })));
        assert_eq!(s.controls(), &before, "{qp:?}: refused input changed the solution");
        // Getters take only the horizon's stages (they used to clamp).
        assert_eq!(s.state(10).unwrap(), s.states().column(10).as_slice());
        assert!(matches!(s.state(11), Err(SolverError::StageOutOfRange { stage: 11, horizon: 10 })));
        assert_eq!(s.control_at(9).unwrap(), s.controls().column(9).as_slice());
        assert!(matches!(s.control_at(10), Err(SolverError::StageOutOfRange { stage: 10, horizon: 10 })));
        assert!(matches!(s.parameters(11), Err(SolverError::StageOutOfRange { stage: 11, horizon: 10 })));
        // The next step works.
        let r = s.feedback(&[1.0, 0.0]).unwrap();
        assert!(r.step_taken && r.qp_status.is_usable(), "{r:?}");
    }
}

#[test]
fn an_infeasible_qp_reports_and_falls_back_then_recovers() {
    for qp in paths() {
        let mut s = RtiSolver::<Bounded>::new(SolverSettings::default().qp(qp.clone())).unwrap();
        s.feedback(&[1.0, 0.5]).unwrap();
        s.shift();
        let fallback = s.control().to_vec();
        // From p = -3 no admissible control brings p above -0.5 at the next stage.
        let r = s.feedback(&[-3.0, 0.0]).unwrap();
        assert!(!r.step_taken, "{qp:?}: {r:?}");
        assert!(matches!(r.qp_status, QpStatus::Infeasible | QpStatus::Failed | QpStatus::MaxIterations), "{r:?}");
        assert_eq!(s.control(), &fallback[..], "the fallback is the shifted previous plan");
        // A feasible state next: the solver works again.
        let r = s.feedback(&[1.0, 0.5]).unwrap();
        assert!(r.step_taken, "{qp:?} after the infeasible step: {r:?}");
        assert!(s.control()[0].abs() <= 1.0 + 1e-9);
    }
}

#[test]
fn a_solve_for_the_other_kind_of_initial_state_is_refused_and_changes_nothing() {
    // `solve` fixes the initial state, `solve_estimation` frees it: each
    // refuses a solver made for the other, before it touches anything.
    let mut fixed = RtiSolver::<Bounded>::new(SolverSettings::default()).unwrap();
    fixed.feedback(&[1.0, 0.0]).unwrap();
    let before = (fixed.states().clone(), fixed.controls().clone());
    assert!(matches!(fixed.solve_estimation(), Err(SolverError::Settings(_))));
    assert_eq!((fixed.states(), fixed.controls()), (&before.0, &before.1));
    assert!(fixed.solve(&[1.0, 0.0]).unwrap().converged);
    let mut free = RtiSolver::<Bounded>::new(SolverSettings::default().free_initial_state(true)).unwrap();
    let before = (free.states().clone(), free.controls().clone());
    assert!(matches!(free.solve(&[1.0, 0.0]), Err(SolverError::Settings(_))));
    assert_eq!((free.states(), free.controls()), (&before.0, &before.1));
    assert!(free.solve_estimation().unwrap().converged);
}

#[test]
fn settings_that_would_be_ignored_are_refused() {
    // Each back end's options live in its own settings: one it would ignore
    // cannot be written, and a value out of range is refused.
    let bad = SolverSettings::default().qp(RiccatiSettings::default().tolerance(-1.0));
    assert!(matches!(RtiSolver::<Bounded>::new(bad), Err(SolverError::Settings(_))));
    let bad = SolverSettings::default().qp(ClarabelSettings::condensed().tolerance(f64::NAN));
    assert!(matches!(RtiSolver::<Bounded>::new(bad), Err(SolverError::Settings(_))));
    let mut tuning = RiccatiSettings::default();
    tuning.tuning.fraction_to_boundary = 1.5;
    assert!(matches!(RtiSolver::<Bounded>::new(SolverSettings::default().qp(tuning)), Err(SolverError::Settings(_))));
    let bad = SolverSettings::default().qp(ClarabelSettings::sparse()).free_initial_state(true);
    assert!(matches!(RtiSolver::<Bounded>::new(bad), Err(SolverError::Settings(_))));
    assert!(matches!(RtiSolver::<Bounded>::new(SolverSettings::default().kkt_tolerance(f64::NAN)), Err(SolverError::Settings(_))));
    assert!(matches!(RtiSolver::<Bounded>::new(SolverSettings::default().horizon(0)), Err(SolverError::Settings(_))));
    // A horizon beyond memory is an error, not an abort; a tolerance that
    // makes every QP "solved" at its start is refused.
    assert!(matches!(RtiSolver::<Bounded>::new(SolverSettings::default().horizon(usize::MAX)), Err(SolverError::Settings(_))));
    let loose = SolverSettings::default().qp(RiccatiSettings::default().tolerance(10.0));
    assert!(matches!(RtiSolver::<Bounded>::new(loose), Err(SolverError::Settings(_))));
    // Accepted settings are the ones the solver keeps and reports.
    let good = SolverSettings::default().horizon(7).max_iterations(13).qp(RiccatiSettings::default().tolerance(1e-9));
    let s = RtiSolver::<Bounded>::new(good.clone()).unwrap();
    assert_eq!(format!("{:?}", s.settings()), format!("{good:?}"));
    assert_eq!(s.horizon(), 7);
    // The shortest horizon runs and shifts.
    let mut s = RtiSolver::<Bounded>::new(SolverSettings::default().horizon(1)).unwrap();
    for _ in 0..3 {
        assert!(s.feedback(&[0.5, 0.1]).unwrap().step_taken);
        s.shift();
    }
}

/// At `p = 0` the linearization of `M` has a NaN in a matrix alone.
fn no_step_at_the_kink<M: OcpModel>() {
    for qp in paths() {
        let name = M::NAME;
        let mut s = RtiSolver::<M>::new(SolverSettings::default().qp(qp.clone())).unwrap();
        s.initialize_by_simulation(&[1.0], &[0.0]).unwrap();
        let r = s.feedback(&[1.0]).unwrap();
        assert!(r.step_taken && r.qp_status.is_usable(), "{name} {qp:?}: {r:?}");
        let before = s.controls().clone();
        // The Riccati back end checks the matrices as it gathers them: no
        // step, nothing changed.
        s.set_state_guess(0, &[0.0]).unwrap();
        let r = s.feedback(&[0.0]).unwrap();
        assert!(!r.step_taken && r.qp_status == QpStatus::Failed, "{name} {qp:?}: {r:?}");
        assert_eq!(s.controls(), &before, "{name} {qp:?}");
        s.set_state_guess(0, &[1.0]).unwrap();
        let r = s.feedback(&[1.0]).unwrap();
        assert!(r.step_taken && r.qp_status.is_usable(), "{name} {qp:?}: {r:?}");
    }
}

#[test]
fn a_linearization_that_is_not_finite_gives_no_step_and_the_next_one_works() {
    no_step_at_the_kink::<Kinked>();
    no_step_at_the_kink::<KinkedConstraint>();
}

#[test]
fn weights_without_the_needed_sign_are_refused_and_change_nothing() {
    // Stage residual (p, v, a), terminal (p, v): a negative or indefinite
    // weight made every step fail, with nothing naming the cause.
    for qp in paths() {
        let mut s = RtiSolver::<Bounded>::new(SolverSettings::default().qp(qp.clone())).unwrap();
        s.set_weights_diagonal(&[1.0, 1.0, 0.1]).unwrap();
        s.feedback(&[1.0, 0.0]).unwrap();
        let before = s.controls().clone();
        let not_definite = |r: Result<(), SolverError>| matches!(r, Err(SolverError::NotDefinite { .. }));
        assert!(not_definite(s.set_weights_diagonal(&[1.0, -1.0, 0.1])));
        assert!(not_definite(s.set_weight_diagonal(2, &[1.0, 1.0, -0.1])));
        assert!(not_definite(s.set_terminal_weight_diagonal(&[-5.0, 1.0])));
        // Symmetric, indefinite: eigenvalues 3 and -1.
        let indefinite = [1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        assert!(not_definite(s.set_weights(&indefinite)));
        assert!(not_definite(s.set_weight(0, &indefinite)));
        assert!(not_definite(s.set_terminal_weight(&[1.0, 2.0, 2.0, 1.0])));
        // Semidefinite (a row unweighted) is a weight.
        s.set_terminal_weight(&[1.0, 0.0, 0.0, 0.0]).unwrap();
        s.set_terminal_weight_diagonal(&[1.0, 1.0]).unwrap();
        assert_eq!(s.controls(), &before, "{qp:?}: a refused weight changed the solution");
        let r = s.feedback(&[1.0, 0.0]).unwrap();
        assert!(r.step_taken, "{qp:?}: {r:?}");
    }
}

#[test]
fn an_advanced_step_to_an_infeasible_state_is_not_reported_as_solved() {
    // After prepare_advanced at [1, 0.5], the state [-3, 0] leaves every
    // stage's p below its hard bound -0.5 under the tangent step (first
    // order on this linear model): the feedback solves the QP at the actual
    // state instead, which is infeasible, and says so.
    let mut s = RtiSolver::<Bounded>::new(SolverSettings::default()).unwrap();
    s.feedback(&[1.0, 0.5]).unwrap();
    s.shift();
    let fallback = s.control().to_vec();
    s.prepare_advanced(&[1.0, 0.5]).unwrap();
    let r = s.feedback(&[-3.0, 0.0]).unwrap();
    assert!(r.resolved_at_state, "{r:?}");
    assert!(!r.step_taken && !r.qp_status.is_usable(), "{r:?}");
    assert_eq!(s.control(), &fallback[..], "the fallback is the shifted previous plan");
    // A state the tangent serves: the tangent step is taken as before.
    s.prepare_advanced(&[1.0, 0.5]).unwrap();
    let r = s.feedback(&[1.001, 0.5]).unwrap();
    assert!(r.step_taken && !r.resolved_at_state, "{r:?}");
    // A prediction whose own QP is infeasible: the feedback has no step to
    // move, says so and keeps the fallback, even at the predicted state.
    s.shift();
    let fallback = s.control().to_vec();
    s.prepare_advanced(&[-3.0, 0.0]).unwrap();
    let r = s.feedback(&[-3.0, 0.0]).unwrap();
    assert!(!r.step_taken && !r.resolved_at_state && !r.qp_status.is_usable(), "{r:?}");
    assert_eq!(s.control(), &fallback[..]);
}

#[test]
fn the_diagnostics_describe_the_problem_solved() {
    let mut s = RtiSolver::<Bounded>::new(SolverSettings::default()).unwrap();
    // N = 10 stages of (p, v; a): 11 states of 2 and 10 controls; the rows
    // are the 11 dynamics and initial-state blocks, then one row per side
    // of each bound: a at stages 0..9, p at stages 1..10 (x0 is fixed).
    let (variables, rows) = s.qp_size();
    assert_eq!(variables, 11 * 2 + 10);
    assert_eq!(rows, 11 * 2 + 2 * 10 + 2 * 10, "{rows} rows");
    for k in 0..10 {
        s.set_reference(k, &[0.3, 0.0, 0.0]).unwrap();
    }
    s.feedback(&[1.0, 0.5]).unwrap();
    s.prepare().unwrap();
    // The cost of the last linearization is that of the trajectories it
    // was taken at.
    let objective = s.objective().unwrap();
    assert!(objective > 0.0 && (s.cost() - objective).abs() <= 1e-12 * objective, "{} against {objective}", s.cost());
}

#[test]
fn a_shift_whose_last_stage_is_not_finite_keeps_the_last_state() {
    // The shift simulates the new last state from the last stage; where
    // that is not finite (from the user's stage parameters), the guess
    // keeps the old one instead of a NaN every later step would meet.
    let mut s = RtiSolver::<Drift>::new(SolverSettings::default()).unwrap();
    s.set_parameters_all(&[1.0]).unwrap();
    assert_eq!(s.last_report(), None, "a report before any feedback");
    let r = s.feedback(&[1.0]).unwrap();
    assert!(r.step_taken);
    assert_eq!(s.last_report(), Some(r));
    let last = s.state(4).unwrap().to_vec();
    // Both last stages: which one's parameters the simulation should take
    // is an open question (benches/NOTES.md), not this test's.
    for k in [3, 4] {
        s.set_parameters(k, &[-1.0]).unwrap();
    }
    s.shift();
    assert_eq!(s.state(4).unwrap(), &last[..], "a non-finite simulation replaced x_N");
    s.set_parameters_all(&[1.0]).unwrap();
    s.prepare().unwrap();
    assert!(s.feedback(&[0.9]).unwrap().step_taken);
}

/// Every state of `s`'s guess is `x`.
fn guess_is_constant(s: &RtiSolver<Squaring>, x: f64) -> bool {
    s.states().iter().all(|&v| v == x)
}

#[test]
fn a_guess_that_overflows_the_model_is_replaced_at_the_measured_state() {
    let overflowing = |s: &mut RtiSolver<Squaring>| {
        for k in 1..=5 {
            s.set_state_guess(k, &[1e200]).unwrap();
        }
    };
    for qp in paths() {
        let mut s = RtiSolver::<Squaring>::new(SolverSettings::default().qp(qp.clone())).unwrap();
        // p^2 overflows at every stage but the first.
        overflowing(&mut s);
        // One failure leaves the guess as it is (it may be the user's,
        // to correct); the second replaces it.
        let diverged = s.states().clone();
        for replaced in [false, true] {
            let r = s.feedback(&[0.1]).unwrap();
            assert!(!r.step_taken && r.qp_status == QpStatus::Failed, "{qp:?}: {r:?}");
            assert_eq!(guess_is_constant(&s, 0.1), replaced, "{qp:?}: {:?}", s.states());
            assert_eq!(s.states() == &diverged, !replaced, "{qp:?}");
        }
        // Without a shift, which would drop an overflowing stage.
        let r = s.feedback(&[0.1]).unwrap();
        assert!(r.step_taken, "{qp:?}: {r:?}");

        // Controls that overflow the cost: kept by the first replacement,
        // zero from the second.
        for k in 0..5 {
            s.set_control_guess(k, &[1e200]).unwrap();
        }
        for zero in [false, false, true] {
            assert!(!s.feedback(&[0.1]).unwrap().step_taken, "{qp:?}");
            assert_eq!(s.controls().iter().all(|&u| u == 0.0), zero, "{qp:?}: {:?}", s.controls());
        }
        assert!(s.feedback(&[0.1]).unwrap().step_taken, "{qp:?}");

        // A solve replaces such a guess at once and iterates on.
        overflowing(&mut s);
        let r = s.solve(&[0.1]).unwrap();
        assert!(r.converged && s.states().iter().all(|v| v.abs() <= 0.1), "{qp:?}: {r:?} {:?}", s.states());
    }
}
