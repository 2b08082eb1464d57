//! A cart-pole swing-up from the hanging position, declared from the
//! README alone, from the naive guess (every state hanging, zero force),
//! against IPOPT's solution of the same problem
//! (references/cart_pole.py writes references/cart_pole.json).

use generated_examples::models::gallery::{cart_pole_setup, CartPole, CART_POLE_X0 as X0};
use ocp_runtime::{Globalization, Hessian, Regularization, RiccatiSettings, RtiSolver, SolverSettings, Termination};

fn reference_objective() -> f64 {
    ocp_tests::reference("cart_pole", None).objective
}

fn solve(globalization: Globalization, lm: f64) -> (ocp_runtime::SolveReport, f64) {
    solve_with(SolverSettings::default().hessian(Hessian::GaussNewton).globalization(globalization).levenberg_marquardt(lm))
}

fn solve_with(settings: SolverSettings) -> (ocp_runtime::SolveReport, f64) {
    let settings = settings.qp(RiccatiSettings::default().tolerance(1e-10)).max_iterations(1000).kkt_tolerance(1e-8);
    let mut s = RtiSolver::<CartPole>::new(settings).unwrap();
    cart_pole_setup(&mut s).unwrap();
    let report = s.solve(&X0).unwrap();
    (report, s.objective().unwrap())
}

#[test]
fn full_steps_and_the_merit_line_search_swing_the_pole_up_to_ipopts_optimum() {
    // IPOPT: 66 iterations, objective 1261.77287. Gauss-Newton reaches the
    // same optimum both ways here; the merit line search takes more
    // iterations (its penalty cuts steps that full steps take).
    let ipopt = reference_objective();
    for (name, g) in [("full steps", Globalization::FullStep), ("merit", Globalization::MeritLineSearch)] {
        let (report, objective) = solve(g, 0.0);
        eprintln!("{name}: {report:?}, objective {objective} (IPOPT {ipopt})");
        assert!(report.converged, "{name}: {report:?}");
        assert!((objective - ipopt).abs() < 1e-6 * ipopt, "{name}: {objective} against IPOPT's {ipopt}");
    }
}

#[test]
fn the_exact_hessian_reaches_the_same_optimum() {
    // Convexified (the default), full steps: 31 iterations to the residuals
    // 1e-8, quadratic at the end; with the filter line search 41. With the
    // merit line search: 315, after lingering near objective 1320 (its
    // penalty weight cuts every step that raises the defects). Projecting each block instead: about
    // 210, after a crawl past a stationary region near 1381.
    let ipopt = reference_objective();
    let exact = || SolverSettings::default().hessian(Hessian::Exact).termination(Termination::residuals(1e-8));
    let projected = Regularization::Project { min_eigenvalue: 1e-4 };
    let cases = [
        ("convexified, full steps", exact().globalization(Globalization::FullStep), true),
        ("convexified, filter (the default)", exact(), true),
        ("convexified, merit", exact().globalization(Globalization::MeritLineSearch), true),
        ("projected, full steps", exact().globalization(Globalization::FullStep).regularization(projected), true),
    ];
    for (label, settings, converges) in cases {
        let (report, objective) = solve_with(settings);
        eprintln!("exact, {label}: {report:?}, objective {objective} (IPOPT {ipopt})");
        assert_eq!(report.converged, converges, "{label}: {report:?}");
        if converges {
            assert!((objective - ipopt).abs() < 1e-6 * ipopt, "{label}: {objective} against IPOPT's {ipopt}");
        }
    }
}
