//! A problem the project had never seen, declared from the README alone: a
//! unicycle that must pass a hard circular obstacle on its way from the
//! origin to (3, 0), from the naive guess (every state at x0, zero
//! controls). Full Gauss-Newton steps cycle on it; the merit line search
//! (`Globalization::MeritLineSearch`) solves it, to IPOPT's optimum
//! (references/obstacle.py writes references/obstacle.json), and so does
//! the exact Hessian, with full steps too. Its exact Hessian is
//! indefinite: the obstacle's multiplier bends the Lagrangian concave.

use generated_examples::models::gallery::{obstacle_setup, Obstacle};
use ocp_runtime::{
    ClarabelSettings, Globalization, Hessian, QpSettings, Regularization, RiccatiSettings, RtiSolver, SolverSettings, Termination,
};
use ocp_tests::Reference;

fn reference() -> Reference {
    ocp_tests::reference("obstacle", None)
}

fn solver(qp: QpSettings, globalization: Globalization) -> RtiSolver<Obstacle> {
    solver_with(SolverSettings::default().qp(qp).hessian(Hessian::GaussNewton).globalization(globalization))
}

fn solver_with(settings: SolverSettings) -> RtiSolver<Obstacle> {
    let settings = settings.max_iterations(300).kkt_tolerance(1e-8);
    let mut s = RtiSolver::<Obstacle>::new(settings).unwrap();
    obstacle_setup(&mut s).unwrap();
    s
}

fn paths() -> [(&'static str, QpSettings); 3] {
    [
        ("riccati", RiccatiSettings::default().tolerance(1e-10).into()),
        ("sparse clarabel", ClarabelSettings::sparse().into()),
        ("condensed clarabel", ClarabelSettings::condensed().into()),
    ]
}

/// Solves from the naive guess and checks the solution against IPOPT's:
/// objective, trajectories, the obstacle kept out of; returns the iterations.
fn check_against_ipopt(label: &str, mut s: RtiSolver<Obstacle>) -> usize {
    let reference = reference();
    {
        let qp = label;
        let report = s.solve(&[0.0, 0.0, 0.0]).unwrap();
        let objective = s.objective().unwrap();
        eprintln!("{qp}: {report:?}, objective {objective} (IPOPT {})", reference.objective);
        assert!(report.converged, "{qp}: {report:?}");
        assert!(
            (objective - reference.objective).abs() < 1e-6 * reference.objective,
            "{qp}: {objective} against IPOPT's {}",
            reference.objective
        );
        let mut worst = 0.0f64;
        for k in 0..=s.horizon() {
            for i in 0..3 {
                worst = worst.max((s.state(k).unwrap()[i] - reference.x[k][i]).abs());
            }
            if k < s.horizon() {
                for i in 0..2 {
                    worst = worst.max((s.control_at(k).unwrap()[i] - reference.u[k][i]).abs());
                }
            }
            if k > 0 {
                let (x, y) = (s.state(k).unwrap()[0] - 1.5, s.state(k).unwrap()[1] - 0.05);
                assert!(x * x + y * y >= 0.25 - 1e-8, "{qp}: stage {k} inside the obstacle");
            }
        }
        assert!(worst < 1e-4, "{qp}: trajectories {worst:e} from IPOPT's");
        report.iterations
    }
}

#[test]
fn the_merit_line_search_reaches_ipopts_optimum_on_every_qp_path() {
    for (qp, settings) in paths() {
        check_against_ipopt(qp, solver(settings, Globalization::MeritLineSearch));
    }
}

#[test]
fn the_exact_hessian_reaches_ipopts_optimum_in_few_iterations() {
    // Gauss-Newton with the merit line search takes 34 iterations here (by
    // the step measure; by the residuals it floors at stationarity 3.4e-7,
    // the Riccati IPM's own floor). The exact Hessian, to the residuals
    // 1e-8: Riccati 10 (full steps) and 22 (merit) iterations, clarabel on
    // the sparse QP (projected blocks) 11 and 19. (Riccati with the merit
    // took 16 while a QP whose Newton system failed was convexified whole;
    // the IPM now shifts that system instead and solves the QP as posed.) On the condensed QP the
    // reduced Hessian is indefinite along the obstacle's normal, clarabel
    // needs it semidefinite, so every QP is shifted and the convergence is
    // linear (stationarity 2.7e-6 after 300): not checked here.
    for (qp, settings) in paths().into_iter().take(2) {
        for globalization in [Globalization::FullStep, Globalization::MeritLineSearch] {
            let exact = SolverSettings::default()
                .qp(settings.clone())
                .hessian(Hessian::Exact)
                .globalization(globalization)
                .termination(Termination::residuals(1e-8));
            let iterations = check_against_ipopt(&format!("{qp}, exact, {globalization:?}"), solver_with(exact));
            assert!(iterations <= 25, "{qp} {globalization:?}: {iterations} iterations");
        }
    }
}

#[test]
fn without_regularization_the_indefinite_exact_hessian_fails_and_is_reported() {
    // The regularization is what makes the exact Hessian usable here: the
    // QP back end refuses the unregularized, indefinite blocks (a typed
    // status, no panic), and the solve says it did not converge.
    let settings = SolverSettings::default()
        .qp(RiccatiSettings::default().tolerance(1e-10))
        .hessian(Hessian::Exact)
        .regularization(Regularization::None);
    let mut s = solver_with(settings);
    let report = s.solve(&[0.0, 0.0, 0.0]).unwrap();
    assert!(!report.converged, "{report:?}");
    let regularizations =
        [Regularization::Convexify, Regularization::Project { min_eigenvalue: 1e-4 }, Regularization::Mirror { min_eigenvalue: 1e-4 }];
    for regularization in regularizations {
        let settings = SolverSettings::default().qp(RiccatiSettings::default().tolerance(1e-10)).hessian(Hessian::Exact);
        check_against_ipopt(&format!("{regularization:?}"), solver_with(settings.regularization(regularization)));
    }
}

#[test]
fn full_steps_do_not_converge_from_the_naive_guess() {
    // What a user met with the default settings: this stays the finding
    // that motivates the merit line search, until the default changes.
    let mut s = solver(RiccatiSettings::default().tolerance(1e-10).into(), Globalization::FullStep);
    let report = s.solve(&[0.0, 0.0, 0.0]).unwrap();
    eprintln!("full steps: {report:?}, objective {}", s.objective().unwrap());
    assert!(!report.converged, "{report:?}");
}

#[test]
fn a_reset_warm_start_makes_a_solve_independent_of_the_last() {
    // The guess setters keep the QP's warm start; after
    // `reset_warm_start` a re-used solver solves from a guess exactly as a
    // new one does.
    let settings = || RiccatiSettings::default().tolerance(1e-10).into();
    let mut reused = solver(settings(), Globalization::MeritLineSearch);
    reused.solve(&[0.0, 0.0, 0.0]).unwrap();
    let mut fresh = solver(settings(), Globalization::MeritLineSearch);
    for s in [&mut reused, &mut fresh] {
        for k in 0..=s.horizon() {
            s.set_state_guess(k, &[0.1 * k as f64, 0.0, 0.0]).unwrap();
        }
        for k in 0..s.horizon() {
            s.set_control_guess(k, &[0.5, 0.0]).unwrap();
        }
    }
    reused.reset_warm_start();
    let (a, b) = (reused.solve(&[0.0, 0.0, 0.0]).unwrap(), fresh.solve(&[0.0, 0.0, 0.0]).unwrap());
    assert_eq!(a, b);
    assert_eq!(reused.controls(), fresh.controls());
    assert_eq!(reused.states(), fresh.states());
}

#[test]
fn solve_estimation_solves_a_window_with_a_free_initial_state() {
    // The same problem with x_0 free under a heavy arrival cost at the
    // origin: the solution is the fixed-x_0 one to within the cost's pull.
    let settings = SolverSettings::default()
        .qp(RiccatiSettings::default().tolerance(1e-10))
        .free_initial_state(true)
        .globalization(Globalization::MeritLineSearch)
        .max_iterations(300)
        .kkt_tolerance(1e-8);
    let mut s = RtiSolver::<Obstacle>::new(settings).unwrap();
    obstacle_setup(&mut s).unwrap();
    let mut weight = vec![0.0; 9];
    for i in 0..3 {
        weight[i * 4] = 1e6;
    }
    s.set_arrival_cost(&[0.0, 0.0, 0.0], &weight).unwrap();
    assert!(matches!(s.solve(&[0.0; 3]), Err(ocp_runtime::SolverError::Settings(_))));
    let report = s.solve_estimation().unwrap();
    assert!(report.converged, "{report:?}");
    let reference = reference();
    assert!(s.state(0).unwrap().iter().all(|v| v.abs() < 1e-3), "x_0 = {:?}", s.state(0).unwrap());
    for k in 0..s.horizon() {
        for i in 0..2 {
            assert!((s.control_at(k).unwrap()[i] - reference.u[k][i]).abs() < 1e-2, "u[{k}][{i}]");
        }
    }
}

#[test]
fn the_filter_line_search_makes_gauss_newton_converge_where_its_full_steps_cycle() {
    // Gauss-Newton's full steps cycle here (the test above); along the
    // same steps the filter reaches IPOPT's optimum (in 146 iterations:
    // Gauss-Newton converges only linearly with the obstacle active).
    let settings = SolverSettings::default()
        .qp(RiccatiSettings::default())
        .hessian(Hessian::GaussNewton)
        .globalization(Globalization::FilterLineSearch)
        .termination(Termination::residuals(1e-8));
    let iterations = check_against_ipopt("Gauss-Newton, filter", solver_with(settings));
    assert!(iterations > 20, "{iterations}: the full-step default would be as good");
}
