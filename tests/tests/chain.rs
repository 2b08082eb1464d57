//! The hanging chain of masses (the acados benchmark) with 3, 4 and 5
//! masses (nx 9, 15, 21), from the naive guess (every state at the start,
//! zero control), against IPOPT's solutions of the same problems
//! (references/chain.py writes references/chain.json); and with 7 masses
//! (nx 33), a declaration as large as users write, which must build, whose
//! naive guess leads to a saddle point that the exact Hessian must leave.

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

/// The largest difference between `s`'s trajectories and `reference`'s or
/// its mirror image in the plane y = 0 (the 7-mass chain's minima are a
/// mirrored pair), whichever is closer.
fn gap_to_either_image<M: OcpModel>(s: &RtiSolver<M>, reference: &ocp_tests::Reference, masses: usize) -> f64 {
    let (links, free) = (masses - 1, masses - 2);
    let flip_x = |i: usize| (links..2 * links).contains(&i) || (3 * links + free..3 * links + 2 * free).contains(&i);
    let mut mirrored = reference.clone();
    mirrored.x.iter_mut().for_each(|x| x.iter_mut().enumerate().filter(|(i, _)| flip_x(*i)).for_each(|(_, v)| *v = -*v));
    mirrored.u.iter_mut().for_each(|u| u[1] = -u[1]);
    reference.largest_gap(s).min(mirrored.largest_gap(s))
}

#[test]
fn a_chain_of_seven_masses_has_a_saddle_that_gauss_newton_stops_at_and_the_exact_hessian_leaves() {
    const { assert!(Chain7::HAS_EXACT_HESSIAN && Chain7::NX == 33) };
    let settings = |hessian: Hessian| {
        SolverSettings::default()
            .qp(RiccatiSettings::default().tolerance(1e-12))
            .hessian(hessian)
            .max_iterations(100)
            .termination(Termination::residuals(1e-8))
    };
    let start = chain_line(7, CHAIN_START_END);
    // From the naive guess, symmetric in y, Gauss-Newton and IPOPT stay in
    // the plane y = 0 and stop at the same first-order point.
    let mut gauss_newton = RtiSolver::<Chain7>::new(settings(Hessian::GaussNewton)).unwrap();
    chain_setup(&mut gauss_newton, 7).unwrap();
    let report = gauss_newton.solve(&start).unwrap();
    assert!(report.converged && report.iterations <= 25, "7 masses, Gauss-Newton: {report:?}");
    assert_eq!((report.second_order, report.saddle_escapes), (None, 0), "Gauss-Newton checks no curvature");
    // IPOPT takes 101 iterations here and ends at its acceptable level.
    let in_plane = ocp_tests::reference("chain", Some("7"));
    let saddle = gauss_newton.objective().unwrap();
    assert!((saddle - in_plane.objective).abs() < 1e-9 * in_plane.objective, "{saddle} against IPOPT's {}", in_plane.objective);
    let worst = in_plane.largest_gap(&gauss_newton);
    eprintln!("7 masses, Gauss-Newton: {report:?}, objective {saddle} (IPOPT {}), trajectories {worst:e} apart", in_plane.objective);
    assert!(worst < 1e-4, "7 masses: trajectories {worst:e} from IPOPT's");
    // That point is a saddle: the exact Hessian started there finds it
    // indefinite, steps off along its negative curvature and converges to
    // the minimum IPOPT reaches from a guess off the plane.
    let off_plane = ocp_tests::reference("chain", Some("7-off-plane"));
    assert!(off_plane.objective < saddle - 0.1, "the reference must be the lower point");
    let mut from_saddle = RtiSolver::<Chain7>::new(settings(Hessian::Exact)).unwrap();
    chain_setup(&mut from_saddle, 7).unwrap();
    for k in 0..=from_saddle.horizon() {
        from_saddle.set_state_guess(k, gauss_newton.state(k).unwrap()).unwrap();
    }
    for k in 0..from_saddle.horizon() {
        from_saddle.set_control_guess(k, gauss_newton.control_at(k).unwrap()).unwrap();
    }
    let mut from_naive = RtiSolver::<Chain7>::new(settings(Hessian::Exact)).unwrap();
    chain_setup(&mut from_naive, 7).unwrap();
    for (name, s, most) in [("from the saddle", &mut from_saddle, 20), ("from the naive guess", &mut from_naive, 30)] {
        let report = s.solve(&start).unwrap();
        let objective = s.objective().unwrap();
        let worst = gap_to_either_image(s, &off_plane, 7);
        eprintln!("7 masses, exact Hessian {name}: {report:?}, objective {objective}, trajectories {worst:e} from IPOPT's");
        assert!(report.converged && report.iterations <= most, "{name}: {report:?}");
        assert_eq!(report.second_order, Some(ocp_runtime::SecondOrder::PositiveDefinite), "{name}: {report:?}");
        assert!(report.saddle_escapes >= 1, "{name}: {report:?}");
        assert!(
            (objective - off_plane.objective).abs() < 1e-9 * off_plane.objective,
            "{name}: {objective} against IPOPT's {}",
            off_plane.objective
        );
        assert!(worst < 1e-4, "{name}: trajectories {worst:e} from IPOPT's");
    }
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
