//! A solve that starts on a stationary point which is no minimum leaves
//! it: the first step is zero and the termination test holds at once, so
//! only the search along negative curvature, made where a point is near
//! its tolerances, can tell. (`saddle.rs` has a solve that creeps towards
//! a saddle and stalls.)

use ocp_runtime::{ocp, Hessian, Regularization, RtiSolver, SecondOrder, SolveReport, SolverSettings, Termination};

ocp! {
    /// A double well in the control: at `a = 0` (and `p = 0`) every
    /// gradient vanishes and the cost is a maximum in each control.
    pub struct DoubleWell;
    horizon = 4;
    state p;
    control a;
    dynamics discrete { next(p) = p + 0.1 * a; }
    stage_cost { sq(sq(a) - 1.0) + sq(p); }
    terminal_cost { sq(p); }
}

fn solve(termination: Termination) -> (SolveReport, Vec<f64>) {
    let settings = SolverSettings::default()
        .solve_hessian(Hessian::Exact)
        .regularization(Regularization::Convexify)
        .max_iterations(50)
        .kkt_tolerance(1e-10)
        .termination(termination);
    let mut s = RtiSolver::<DoubleWell>::new(settings).unwrap();
    let report = s.solve(&[0.0]).unwrap();
    (report, s.controls().iter().copied().collect())
}

#[test]
fn a_solve_started_on_a_maximum_leaves_it_for_a_minimum() {
    for termination in [Termination::StepMeasure, Termination::residuals(1e-9)] {
        let (report, u) = solve(termination);
        assert!(report.converged && report.saddle_escapes >= 1, "{termination:?}: {report:?}");
        assert_eq!(report.second_order, Some(SecondOrder::PositiveDefinite), "{termination:?}: {report:?}");
        // Each control near a well's bottom (the state's cost pulls it in a little).
        assert!(u.iter().all(|a| (a.abs() - 1.0).abs() < 0.05), "{termination:?}: {u:?}");
    }
}
