//! A quadrotor with its rigid-body dynamics (attitude quaternion, four
//! rotor thrusts) flies from hover at the origin to hover at (1, 1, 0.5),
//! from the naive guess (zero thrust: falling), against IPOPT's solution
//! of the same problem (references/quadrotor.py writes
//! references/quadrotor.json).

use generated_examples::models::gallery::{quadrotor_setup, Quadrotor, QUADROTOR_X0};
use ocp_runtime::{Globalization, Hessian, RiccatiSettings, RtiSolver, SolverSettings, Termination};

/// Solves to the KKT residuals 1e-8, checks the solution against IPOPT's
/// and returns the iterations.
fn check(label: &str, settings: SolverSettings) -> usize {
    let reference = ocp_tests::reference("quadrotor", None);
    let settings = settings.qp(RiccatiSettings::default().tolerance(1e-10)).max_iterations(300).termination(Termination::residuals(1e-8));
    let mut s = RtiSolver::<Quadrotor>::new(settings).unwrap();
    quadrotor_setup(&mut s).unwrap();
    let report = s.solve(&QUADROTOR_X0).unwrap();
    let objective = s.objective().unwrap();
    eprintln!("{label}: {report:?}, objective {objective} (IPOPT {})", reference.objective);
    assert!(report.converged, "{label}: {report:?}");
    assert!((objective - reference.objective).abs() < 1e-6 * reference.objective, "{label}: {objective} against {}", reference.objective);
    let worst = reference.largest_gap(&s);
    assert!(worst < 1e-5, "{label}: trajectories {worst:e} from IPOPT's");
    // The quaternion stays a unit one along the solution, to RK4's
    // truncation error (5e-6 at the first, fastest turn).
    for k in 0..=s.horizon() {
        let q = &s.state(k).unwrap()[6..10];
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-4, "{label}: |q_{k}| = {norm}");
    }
    report.iterations
}

#[test]
fn the_quadrotor_reaches_ipopts_optimum_from_zero_thrust() {
    // IPOPT: 19 iterations. Gauss-Newton: 28 (merit), 23 with full steps;
    // the exact Hessian 11 (full steps and the filter, the default) and 20
    // (merit).
    let gn = || SolverSettings::default().hessian(Hessian::GaussNewton);
    check("Gauss-Newton, merit", gn().globalization(Globalization::MeritLineSearch));
    check("Gauss-Newton, full steps", gn().globalization(Globalization::FullStep));
    for globalization in [Globalization::FullStep, Globalization::MeritLineSearch, Globalization::FilterLineSearch] {
        let exact = SolverSettings::default().hessian(Hessian::Exact).globalization(globalization);
        assert!(check(&format!("exact, {globalization:?}"), exact) <= 25);
    }
}
