//! The hanging chain of masses (the acados benchmark) with 3, 4 and 5
//! masses (nx 9, 15, 21), from the naive guess (every state at the start,
//! zero control), against IPOPT's solutions of the same problems
//! (references/chain.py writes references/chain.json).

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

#[test]
fn the_chains_have_the_benchmarks_sizes() {
    assert_eq!((Chain3::NX, Chain4::NX, Chain5::NX), (9, 15, 21));
    assert_eq!((Chain3::NU, Chain3::NY, Chain5::NY), (3, 12, 24));
}
