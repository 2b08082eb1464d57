//! The step measure (ACADO's KKT value of the last QP, the default
//! termination) on the step it used to misjudge: the first step of a
//! solve from a guess of zero residuals, whose cost gradient, and so the
//! measure, is zero whatever the move of the initial state does.

use ocp_runtime::{ocp, Globalization, RtiSolver, SolveReport, SolverSettings, Termination};

ocp! {
    /// A pendulum pushed back to rest: nonlinear, and the zero guess has
    /// zero residuals and zero defects.
    pub struct Swing;
    horizon = 20;
    state p, v;
    control a;
    dynamics discrete { next(p) = p + 0.1 * v; next(v) = v + 0.1 * (a - 5.0 * sin(p)); }
    stage_residual { p; v; 0.1 * a; }
    terminal_residual { p; v; }
}

fn swing(termination: Termination, globalization: Globalization) -> (SolveReport, Vec<f64>) {
    let settings = SolverSettings::default().max_iterations(50).termination(termination).globalization(globalization);
    let mut s = RtiSolver::<Swing>::new(settings).unwrap();
    let report = s.solve(&[2.5, 0.0]).unwrap();
    (report, s.controls().iter().copied().collect())
}

#[test]
fn the_step_that_moves_the_initial_state_does_not_end_a_solve() {
    // Before, the default settings stopped after that one step: "converged"
    // with a first control of -1.77 against -11.15, defects of 1.25.
    let (_, reference) = swing(Termination::residuals(1e-9), Globalization::FilterLineSearch);
    for globalization in [Globalization::FilterLineSearch, Globalization::MeritLineSearch, Globalization::FullStep] {
        let (report, u) = swing(Termination::StepMeasure, globalization);
        assert!(report.converged && report.iterations > 1, "{globalization:?}: {report:?}");
        let gap = u.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(gap < 1e-3, "{globalization:?}: {gap:e} from the solution");
    }
}
