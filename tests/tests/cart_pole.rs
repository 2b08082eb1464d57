//! A cart-pole swing-up from the hanging position, declared from the
//! README alone, from the naive guess (every state hanging, zero force),
//! against IPOPT's solution of the same problem
//! (references/cart_pole.py writes references/cart_pole.json).

use generated_examples::models::gallery::{cart_pole_setup, CartPole, CART_POLE_X0 as X0};
use ocp_runtime::{Globalization, Hessian, Regularization, RiccatiSettings, RtiSolver, SolverSettings};

fn reference_objective() -> f64 {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../references/cart_pole.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["objective"].as_f64().unwrap()
}

fn solve(globalization: Globalization, lm: f64) -> (ocp_runtime::SolveReport, f64) {
    solve_with(SolverSettings::default().globalization(globalization).levenberg_marquardt(lm))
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
fn the_exact_hessian_reaches_the_same_optimum_after_a_long_crawl() {
    // The exact Hessian, projected, converges quadratically at the end
    // (KKT 0.7, 6e-3, 7e-5, 4e-7, 5e-9 in its last iterations) but first
    // crawls for about 100 iterations past a stationary region near
    // objective 1381; mirroring the eigenvalues instead stays there.
    let ipopt = reference_objective();
    for globalization in [Globalization::FullStep, Globalization::MeritLineSearch] {
        let settings = SolverSettings::default().hessian(Hessian::Exact).globalization(globalization);
        let (report, objective) = solve_with(settings.regularization(Regularization::Project { min_eigenvalue: 1e-4 }));
        eprintln!("exact, {globalization:?}: {report:?}, objective {objective} (IPOPT {ipopt})");
        assert!(report.converged, "{globalization:?}: {report:?}");
        assert!((objective - ipopt).abs() < 1e-6 * ipopt, "{globalization:?}: {objective} against IPOPT's {ipopt}");
    }
}
