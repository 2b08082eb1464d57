//! An economic cost: the van de Vusse reactor of the gallery, its feed
//! chosen to make product, a cost that is not least squares
//! (`stage_cost`, `terminal_cost`). Its Hessian is indefinite (the
//! bilinear `-f c_B`), so even Gauss-Newton takes the general cost's exact
//! Hessian, projected. Against IPOPT's solution of the same problem
//! (references/cstr.py writes references/cstr.json).

use generated_examples::models::gallery::{cstr_setup, Cstr, CSTR_X0};
use ocp_runtime::{ClarabelSettings, Globalization, Hessian, QpSettings, RiccatiSettings, RtiSolver, SolverSettings, Termination};
use ocp_tests::Reference;

fn reference() -> Reference {
    ocp_tests::reference("cstr", None)
}

/// Solves from the naive guess to the KKT residuals 1e-8; with
/// `converges`, checks the solution against IPOPT's and returns the
/// iterations, else checks that it did not converge.
fn check(label: &str, settings: SolverSettings, converges: bool) -> usize {
    let reference = reference();
    let mut s = RtiSolver::<Cstr>::new(settings.max_iterations(300).termination(Termination::residuals(1e-8))).unwrap();
    cstr_setup(&mut s).unwrap();
    let report = s.solve(&CSTR_X0).unwrap();
    let objective = s.objective().unwrap();
    eprintln!("{label}: {report:?}, objective {objective} (IPOPT {})", reference.objective);
    if !converges {
        assert!(!report.converged, "{label} now converges: {report:?}");
        return report.iterations;
    }
    assert!(report.converged, "{label}: {report:?}");
    let rel = (objective - reference.objective).abs() / reference.objective.abs();
    assert!(rel < 1e-9, "{label}: {objective} against {}", reference.objective);
    let mut worst = 0.0f64;
    for k in 0..=s.horizon() {
        for i in 0..2 {
            worst = worst.max((s.state(k).unwrap()[i] - reference.x[k][i]).abs());
        }
        if k < s.horizon() {
            // The feed is in the tens: relative.
            worst = worst.max((s.control_at(k).unwrap()[0] - reference.u[k][0]).abs() / 30.0);
        }
    }
    assert!(worst < 1e-5, "{label}: trajectories {worst:e} from IPOPT's");
    report.iterations
}

fn riccati() -> QpSettings {
    RiccatiSettings::default().tolerance(1e-10).into()
}

#[test]
fn the_exact_hessian_reaches_ipopts_optimum_in_a_few_newton_steps() {
    // IPOPT: 10 iterations. The reduced Hessian is convex though the stage
    // blocks are not (Regularization::Convexify keeps them exact):
    // 7 iterations with full steps and the filter, 8 with the merit line
    // search.
    for globalization in [Globalization::FullStep, Globalization::MeritLineSearch, Globalization::FilterLineSearch] {
        let s = SolverSettings::default().qp(riccati()).hessian(Hessian::Exact).globalization(globalization);
        let iterations = check(&format!("riccati, exact, {globalization:?}"), s, true);
        assert!(iterations <= 10, "{globalization:?}: {iterations}");
    }
    let condensed =
        SolverSettings::default().qp(ClarabelSettings::condensed()).hessian(Hessian::Exact).globalization(Globalization::FullStep);
    assert!(check("condensed clarabel, exact", condensed, true) <= 10);
}

#[test]
fn gauss_newton_needs_the_merit_line_search_and_the_sparse_form_the_projection() {
    // Gauss-Newton on the least-squares row with the general cost's exact
    // Hessian: full steps cycle (stationarity 3.6e-3 after 300), the merit
    // line search converges in 32. clarabel on the sparse QP takes the
    // projected blocks, and converges linearly: about 200 iterations with
    // either Hessian.
    let gn = || SolverSettings::default().qp(riccati()).hessian(Hessian::GaussNewton).globalization(Globalization::FullStep);
    check("riccati, Gauss-Newton, full steps", gn(), false);
    check("riccati, Gauss-Newton, merit", gn().globalization(Globalization::MeritLineSearch), true);
    for hessian in [Hessian::GaussNewton, Hessian::Exact] {
        let sparse = SolverSettings::default().qp(ClarabelSettings::sparse()).hessian(hessian).globalization(Globalization::FullStep);
        check(&format!("sparse clarabel, {hessian:?}"), sparse, true);
    }
}
