//! An overhead crane with a hoist carries its load 2 m and lowers it,
//! the swing bound active on two arcs, from the naive guess, against
//! IPOPT's solution of the same problem (references/crane.py writes
//! references/crane.json).

use generated_examples::models::gallery::{crane_setup, Crane, CRANE_X0};
use ocp_runtime::{Globalization, Hessian, RiccatiSettings, RtiSolver, SolverSettings, Termination};

/// Solves to the KKT residuals 1e-8, checks the solution against IPOPT's
/// and returns the iterations.
fn check(label: &str, settings: SolverSettings) -> usize {
    let reference = ocp_tests::reference("crane", None);
    let settings = settings.qp(RiccatiSettings::default().tolerance(1e-10)).max_iterations(300).termination(Termination::residuals(1e-8));
    let mut s = RtiSolver::<Crane>::new(settings).unwrap();
    crane_setup(&mut s).unwrap();
    let report = s.solve(&CRANE_X0).unwrap();
    let objective = s.objective().unwrap();
    eprintln!("{label}: {report:?}, objective {objective} (IPOPT {})", reference.objective);
    assert!(report.converged, "{label}: {report:?}");
    let worst = reference.largest_gap(&s);
    let mut swing_active = 0;
    for k in 0..=s.horizon() {
        let theta = s.state(k).unwrap()[2];
        assert!(theta.abs() <= 0.1 + 1e-9, "{label}: stage {k} swings {theta}");
        swing_active += usize::from(theta.abs() > 0.1 - 1e-7);
    }
    eprintln!("{label}: trajectories {worst:e} from IPOPT's, swing bound active at {swing_active} stages");
    assert!(swing_active >= 10, "{label}: the swing bound is active at {swing_active} stages only");
    assert!((objective - reference.objective).abs() < 1e-6 * reference.objective, "{label}: {objective} against {}", reference.objective);
    assert!(worst < 1e-5, "{label}: trajectories {worst:e} from IPOPT's");
    report.iterations
}

#[test]
fn the_crane_reaches_ipopts_optimum_with_the_swing_bound_active() {
    // IPOPT: 23 iterations. Gauss-Newton: 14 (merit) and 11 (full
    // steps); the exact Hessian 6 every way (the filter is the default).
    let gn = || SolverSettings::default().hessian(Hessian::GaussNewton);
    check("Gauss-Newton, merit", gn().globalization(Globalization::MeritLineSearch));
    check("Gauss-Newton, full steps", gn().globalization(Globalization::FullStep));
    for globalization in [Globalization::FullStep, Globalization::MeritLineSearch, Globalization::FilterLineSearch] {
        let exact = SolverSettings::default().hessian(Hessian::Exact).globalization(globalization);
        assert!(check(&format!("exact, {globalization:?}"), exact) <= 8);
    }
}
