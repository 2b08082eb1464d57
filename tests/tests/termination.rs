//! The step measure (ACADO's KKT value of the last QP, the default
//! termination) on the steps it used to misjudge: the first step of a
//! solve from a guess of zero residuals, whose cost gradient, and so the
//! measure, is zero whatever the move of the initial state does; and a
//! step that closes large defects where the cost is flat at the guess.

use generated_examples::models::squaring::Squaring;
use ocp_runtime::{ocp, ClarabelSettings, Globalization, QpSettings, RiccatiSettings, RtiSolver, SolveReport, SolverSettings, Termination};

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

#[test]
fn a_step_that_leaves_defects_does_not_end_a_solve() {
    // Before, the Riccati back end's measure left out the dynamics'
    // multipliers times the defects: "converged" after two steps with
    // defects of 6.75 (20.25 on full steps), the controls 6.2 from the
    // solution; and the merit search on the condensed form, whose
    // multipliers leave out the dynamics', took a penalty too small to
    // close the defects (100 steps, defects of 8.2).
    let paths: [QpSettings; 3] =
        [RiccatiSettings::default().into(), ClarabelSettings::sparse().into(), ClarabelSettings::condensed().into()];
    for qp in paths {
        let settings = SolverSettings::default().qp(qp.clone()).max_iterations(100);
        let mut reference = RtiSolver::<Squaring>::new(settings.clone().termination(Termination::residuals(1e-9))).unwrap();
        assert!(reference.solve(&[3.0]).unwrap().converged, "{qp:?}");
        for globalization in [Globalization::FilterLineSearch, Globalization::MeritLineSearch, Globalization::FullStep] {
            let mut s = RtiSolver::<Squaring>::new(settings.clone().globalization(globalization)).unwrap();
            let report = s.solve(&[3.0]).unwrap();
            assert!(report.converged && report.residuals.equality < 1e-6, "{qp:?} {globalization:?}: {report:?}");
            let gap = (s.controls() - reference.controls()).amax();
            assert!(gap < 1e-6, "{qp:?} {globalization:?}: {gap:e} from the solution");
        }
    }
}
