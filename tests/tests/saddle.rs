//! A solve that reaches a saddle point leaves it: the point mass past a
//! bump (`generated_examples::models::bump`), from the naive guess on the
//! bump's line, where the iterates stay by symmetry and the best path
//! goes over the bump's top; against IPOPT's solutions from that guess
//! and from one off the line (references/bump.py writes
//! references/bump.json).

use generated_examples::models::bump::{bump_setup, Bump, BUMP_X0};
use ocp_runtime::{Hessian, Regularization, RiccatiSettings, RtiSolver, SecondOrder, SolveReport, SolverSettings, Termination};

/// Solves from the naive guess with the exact Hessian, regularized so.
fn solve(regularization: Regularization) -> (RtiSolver<Bump>, SolveReport, f64) {
    solve_until(regularization, Termination::residuals(1e-8))
}

/// [`solve`] with the termination test `termination`.
fn solve_until(regularization: Regularization, termination: Termination) -> (RtiSolver<Bump>, SolveReport, f64) {
    let settings = SolverSettings::default()
        .regularization(regularization)
        .qp(RiccatiSettings::default().tolerance(1e-12))
        .hessian(Hessian::Exact)
        .max_iterations(100)
        .kkt_tolerance(1e-10)
        .termination(termination);
    let mut s = RtiSolver::<Bump>::new(settings).unwrap();
    bump_setup(&mut s).unwrap();
    let report = s.solve(&BUMP_X0).unwrap();
    let objective = s.objective().unwrap();
    eprintln!("{regularization:?}: {report:?}, objective {objective}, widest |py| {}", widest(&s));
    (s, report, objective)
}

/// The largest distance from the bump's line along the path.
fn widest(s: &RtiSolver<Bump>) -> f64 {
    (0..=s.horizon()).map(|k| s.state(k).unwrap()[1].abs()).fold(0.0, f64::max)
}

#[test]
fn the_exact_hessian_leaves_the_saddle_on_the_bumps_line_and_goes_round_it() {
    // Mirrored blocks, which no check of the reduced Hessian sees, keep the
    // guess's symmetry and stop on the line (objective 12.70, 59 iterations).
    let (on_line, report, line_objective) = solve(Regularization::Mirror { min_eigenvalue: 1e-6 });
    assert!(report.converged && report.second_order.is_none(), "{report:?}");
    assert_eq!(widest(&on_line), 0.0, "the iterates keep the guess's symmetry");
    // IPOPT from the same guess creeps too: 221 iterations to its
    // acceptable level, on the line (objectives 8e-9 apart, trajectories 1.8e-4).
    let line = ocp_tests::reference("bump", Some("line"));
    assert!((line_objective - line.objective).abs() < 1e-7 * line.objective, "{line_objective} against IPOPT's {}", line.objective);
    assert!(line.largest_gap(&on_line) < 1e-3, "{:e} from IPOPT's", line.largest_gap(&on_line));
    // Convexify finds the Hessian indefinite there, steps off the line and
    // converges round the bump (8.15, 21 iterations). Before, it crept on
    // the line (stationarity 0.045 after 100 iterations).
    let (round, report, objective) = solve(Regularization::Convexify);
    assert!(report.converged, "{report:?}");
    assert_eq!(report.second_order, Some(SecondOrder::PositiveDefinite), "{report:?}");
    assert!(report.saddle_escapes >= 1, "{report:?}");
    assert!(widest(&round) > 0.1, "the path must go round the bump: {}", widest(&round));
    assert!(objective < line_objective - 1.0, "{objective} against the line's {line_objective}");
    // IPOPT from a guess with a sideways control: 14 iterations, the same
    // minimum or its mirror image.
    let off = ocp_tests::reference("bump", Some("round"));
    assert!((objective - off.objective).abs() < 1e-9 * off.objective, "{objective} against IPOPT's {}", off.objective);
    let mut mirrored = off.clone();
    mirrored.x.iter_mut().for_each(|x| [1, 3].iter().for_each(|&i| x[i] = -x[i]));
    mirrored.u.iter_mut().for_each(|u| u[1] = -u[1]);
    let gap = off.largest_gap(&round).min(mirrored.largest_gap(&round));
    assert!(gap < 1e-5, "trajectories {gap:e} from IPOPT's");
}

#[test]
fn the_step_measure_termination_leaves_the_saddle_too() {
    // ACADO's test, a small step, holds at a saddle as at a minimum: the
    // search off it starts where the step measure is near its tolerance.
    let (round, report, objective) = solve_until(Regularization::Convexify, Termination::StepMeasure);
    assert!(report.converged && report.saddle_escapes >= 1, "{report:?}");
    assert!(widest(&round) > 0.1, "the path must go round the bump: {}", widest(&round));
    let off = ocp_tests::reference("bump", Some("round"));
    assert!((objective - off.objective).abs() < 1e-8 * off.objective, "{objective} against IPOPT's {}", off.objective);
}
