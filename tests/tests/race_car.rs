//! A kinematic bicycle on a winding track, in its curvilinear coordinates,
//! kept within 0.3 m of the centre line (a path constraint that becomes
//! active), from the naive guess, against IPOPT's solution of the same
//! problem (references/race_car.py writes references/race_car.json).

use generated_examples::models::gallery::{race_car_setup, RaceCar, RACE_CAR_X0};
use ocp_runtime::{Globalization, Hessian, RiccatiSettings, RtiSolver, SolverSettings, Termination};

/// Solves to the KKT residuals 1e-8; with `converges`, checks the solution
/// against IPOPT's and returns the iterations.
fn check(label: &str, settings: SolverSettings, converges: bool) -> usize {
    let reference = ocp_tests::reference("race_car", None);
    // The QP to 1e-12: at 1e-10 the Riccati IPM's relaxed stationarity test
    // floors the residuals at 3e-8 (exact) and 9e-8 (Gauss-Newton).
    let settings = settings.qp(RiccatiSettings::default().tolerance(1e-12)).max_iterations(300).termination(Termination::residuals(1e-8));
    let mut s = RtiSolver::<RaceCar>::new(settings).unwrap();
    race_car_setup(&mut s).unwrap();
    let report = s.solve(&RACE_CAR_X0).unwrap();
    let objective = s.objective().unwrap();
    eprintln!("{label}: {report:?}, objective {objective} (IPOPT {})", reference.objective);
    assert_eq!(report.converged, converges, "{label}: {report:?}");
    if !converges {
        return report.iterations;
    }
    assert!((objective - reference.objective).abs() < 1e-7 * reference.objective, "{label}: {objective} against {}", reference.objective);
    let worst = reference.largest_gap(&s);
    for k in 0..=s.horizon() {
        assert!(s.state(k).unwrap()[1].abs() <= 0.3 + 1e-8, "{label}: stage {k} off the track");
    }
    assert!(worst < 1e-5, "{label}: trajectories {worst:e} from IPOPT's");
    report.iterations
}

#[test]
fn the_race_car_reaches_ipopts_optimum_at_the_track_edge() {
    // IPOPT: 20 iterations. Exact Hessian: 5 every way; Gauss-Newton with
    // the merit line search 30; full Gauss-Newton steps cycle.
    for globalization in [Globalization::FullStep, Globalization::MeritLineSearch, Globalization::FilterLineSearch] {
        let exact = SolverSettings::default().hessian(Hessian::Exact).globalization(globalization);
        assert!(check(&format!("exact, {globalization:?}"), exact, true) <= 8);
    }
    let gn = || SolverSettings::default().hessian(Hessian::GaussNewton);
    check("Gauss-Newton, merit", gn().globalization(Globalization::MeritLineSearch), true);
    check("Gauss-Newton, full steps", gn().globalization(Globalization::FullStep), false);
}
