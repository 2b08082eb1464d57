//! The hanging chain of masses (the acados benchmark) with 3, 4 and 5
//! masses (nx 9, 15, 21), from the naive guess (every state at the start,
//! zero control), against IPOPT's solutions of the same problems
//! (references/chain.py writes references/chain.json); and with 7 masses
//! (nx 33), a declaration as large as users write, which must build, against
//! IPOPT's objective.

use generated_examples::models::chain::chain_line;
use generated_examples::models::chain::{chain_setup, Chain3, Chain4, Chain5, CHAIN_START_END};
use ocp_runtime::{Hessian, OcpModel, RiccatiSettings, RtiSolver, SolverSettings, Termination};

/// Solves the chain of `masses` with `hessian` to the residuals 1e-8 and
/// checks it against IPOPT's; returns the iterations.
fn check<M: OcpModel>(masses: usize, hessian: Hessian) -> usize {
    let reference = ocp_tests::reference("chain", Some(&masses.to_string()));
    let objective_ref = reference.objective;
    let settings = SolverSettings::default()
        .qp(RiccatiSettings::default().tolerance(1e-12))
        .hessian(hessian)
        .max_iterations(100)
        .termination(Termination::residuals(1e-8));
    let mut s = RtiSolver::<M>::new(settings).unwrap();
    chain_setup(&mut s, masses).unwrap();
    let report = s.solve(&chain_line(masses, CHAIN_START_END)).unwrap();
    let objective = s.objective().unwrap();
    eprintln!("{masses} masses, {hessian:?}: {report:?}, objective {objective} (IPOPT {objective_ref})");
    assert!(report.converged, "{masses} masses, {hessian:?}: {report:?}");
    assert!((objective - objective_ref).abs() < 1e-8 * objective_ref, "{masses}: {objective} against {objective_ref}");
    let worst = reference.largest_gap(&s);
    assert!(worst < 1e-6, "{masses} masses, {hessian:?}: trajectories {worst:e} from IPOPT's");
    report.iterations
}

#[test]
fn chains_of_three_four_and_five_masses_reach_ipopts_optimum_with_either_hessian() {
    // IPOPT: 14, 16, 21 iterations.
    for hessian in [Hessian::GaussNewton, Hessian::Exact] {
        check::<Chain3>(3, hessian);
        check::<Chain4>(4, hessian);
        check::<Chain5>(5, hessian);
    }
}

generated_examples::hanging_chain!(
    /// The chain of 7 masses (nx 33): its RK4 Jacobian and exact Hessian
    /// are emitted in many parts, and this crate must still build in every
    /// profile with rustc's default stack.
    Chain7,
    7
);

#[test]
fn a_chain_of_seven_masses_converges_and_its_exact_hessian_confirms_the_optimum() {
    const { assert!(Chain7::HAS_EXACT_HESSIAN && Chain7::NX == 33) };
    let settings = |hessian: Hessian| {
        SolverSettings::default()
            .qp(RiccatiSettings::default().tolerance(1e-12))
            .hessian(hessian)
            .max_iterations(100)
            .termination(Termination::residuals(1e-8))
    };
    let start = chain_line(7, CHAIN_START_END);
    let mut gauss_newton = RtiSolver::<Chain7>::new(settings(Hessian::GaussNewton)).unwrap();
    chain_setup(&mut gauss_newton, 7).unwrap();
    let report = gauss_newton.solve(&start).unwrap();
    assert!(report.converged && report.iterations <= 20, "7 masses, Gauss-Newton: {report:?}");
    // IPOPT takes 101 iterations here and ends at its acceptable level.
    let reference = ocp_tests::reference("chain", Some("7"));
    let objective = gauss_newton.objective().unwrap();
    assert!((objective - reference.objective).abs() < 1e-9 * reference.objective, "{objective} against IPOPT's {}", reference.objective);
    let worst = reference.largest_gap(&gauss_newton);
    eprintln!("7 masses, Gauss-Newton: {report:?}, objective {objective} (IPOPT {}), trajectories {worst:e} apart", reference.objective);
    assert!(worst < 1e-4, "7 masses: trajectories {worst:e} from IPOPT's");
    // Started at that optimum, the exact Hessian's solve must stay there,
    // converged at once. (Its first QP has no multiplier estimates yet, so
    // this checks the point, not the second-order conditions.)
    let mut exact = RtiSolver::<Chain7>::new(settings(Hessian::Exact)).unwrap();
    chain_setup(&mut exact, 7).unwrap();
    for k in 0..=exact.horizon() {
        exact.set_state_guess(k, gauss_newton.state(k).unwrap()).unwrap();
    }
    for k in 0..exact.horizon() {
        exact.set_control_guess(k, gauss_newton.control_at(k).unwrap()).unwrap();
    }
    let report = exact.solve(&start).unwrap();
    assert!(report.converged && report.iterations <= 2, "7 masses, exact Hessian from the optimum: {report:?}");
    let at_once = exact.objective().unwrap();
    assert!((objective - at_once).abs() < 1e-10 * objective, "{objective} against {at_once}");
}

#[test]
fn the_chains_have_the_benchmarks_sizes() {
    assert_eq!((Chain3::NX, Chain4::NX, Chain5::NX), (9, 15, 21));
    assert_eq!((Chain3::NU, Chain3::NY, Chain5::NY), (3, 12, 24));
}

#[test]
fn the_riccati_ipm_solves_the_chains_qp_to_the_tolerance_asked() {
    // The first QP of the 5-mass chain (nx 21) at tolerance 1e-10, against
    // the same QP solved to 1e-14: with the largest complementarity held
    // to the tolerance (as `solve` does on the KKT residuals) the controls
    // agree to about the tolerance; with the default floor (1e-8), to
    // about 4e-8.
    use ocp_runtime::IpmTuning;
    let first_controls = |tol: f64, complementarity_floor: f64| {
        let tuning = IpmTuning { complementarity_floor, ..IpmTuning::default() };
        let settings = SolverSettings::default().qp(RiccatiSettings { tuning, ..RiccatiSettings::default().tolerance(tol) });
        let mut s = RtiSolver::<Chain5>::new(settings).unwrap();
        chain_setup(&mut s, 5).unwrap();
        s.prepare().unwrap();
        let report = s.feedback(&chain_line(5, CHAIN_START_END)).unwrap();
        assert_eq!(report.qp_status, ocp_runtime::QpStatus::Solved, "tolerance {tol}: {report:?}");
        s.controls().clone_owned()
    };
    let exact = first_controls(1e-14, 1e-14);
    let gap = |u: nalgebra::DMatrix<f64>| (u - &exact).abs().max();
    let to_the_tolerance = gap(first_controls(1e-10, 1e-10));
    let floored = gap(first_controls(1e-10, IpmTuning::default().complementarity_floor));
    eprintln!("controls from the exact QP solution: {to_the_tolerance:e} (floor at the tolerance), {floored:e} (default floor)");
    assert!(to_the_tolerance < 1e-9, "{to_the_tolerance:e}");
    assert!(floored > to_the_tolerance);
}
