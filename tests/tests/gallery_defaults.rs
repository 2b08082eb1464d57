//! What a user gets without tuning: every gallery problem, solved by
//! `solve` with `SolverSettings::default()` (the exact Hessian, convexified,
//! and the filter line search) from its naive guess, stopped only on the
//! KKT residuals 1e-8, reaches IPOPT's optimum: the objective within 1e-6
//! relative and the trajectories within 1e-5, in fewer iterations than
//! IPOPT took (references/*.json).

use generated_examples::models::chain::{chain_line, chain_setup, Chain3, Chain4, Chain5, CHAIN_START_END};
use generated_examples::models::gallery::*;
use ocp_runtime::{OcpModel, RtiSolver, SolverError, SolverSettings, Termination};
use ocp_tests::Reference;

/// Solves `M` from `x0` after `setup` with the default settings and checks
/// it against `reference`; returns the iterations.
fn solve_by_default<M: OcpModel>(
    name: &str,
    reference: &Reference,
    x0: &[f64],
    setup: &dyn Fn(&mut RtiSolver<M>) -> Result<(), SolverError>,
) -> usize {
    let settings = SolverSettings::default().termination(Termination::residuals(1e-8));
    let mut s = RtiSolver::<M>::new(settings).unwrap();
    setup(&mut s).unwrap();
    let report = s.solve(x0).unwrap();
    let objective = s.objective().unwrap();
    let gap = reference.largest_gap(&s);
    eprintln!("{name}: {report:?}, objective {objective} (IPOPT {}), trajectories {gap:e} from IPOPT's", reference.objective);
    assert!(report.converged, "{name}: {report:?}");
    let relative = (objective - reference.objective).abs() / reference.objective.abs();
    assert!(relative < 1e-6, "{name}: objective {objective} against IPOPT's {}", reference.objective);
    assert!(gap < 1e-5, "{name}: trajectories {gap:e} from IPOPT's");
    assert!(report.iterations as u64 <= reference.iterations, "{name}: {} iterations, IPOPT {}", report.iterations, reference.iterations);
    report.iterations
}

#[test]
fn the_default_solve_reaches_ipopts_optimum_on_every_gallery_problem() {
    let r = |name: &str| ocp_tests::reference(name, None);
    solve_by_default::<Obstacle>("obstacle", &r("obstacle"), &[0.0; 3], &obstacle_setup);
    solve_by_default::<CartPole>("cart-pole", &r("cart_pole"), &CART_POLE_X0, &cart_pole_setup);
    solve_by_default::<Cstr>("reactor", &r("cstr"), &CSTR_X0, &cstr_setup);
    solve_by_default::<RaceCar>("race car", &r("race_car"), &RACE_CAR_X0, &race_car_setup);
    solve_by_default::<Quadrotor>("quadrotor", &r("quadrotor"), &QUADROTOR_X0, &quadrotor_setup);
    solve_by_default::<Crane>("crane", &r("crane"), &CRANE_X0, &crane_setup);
    let chain = |m: usize| ocp_tests::reference("chain", Some(&m.to_string()));
    solve_by_default::<Chain3>("chain of 3", &chain(3), &chain_line(3, CHAIN_START_END), &|s| chain_setup(s, 3));
    solve_by_default::<Chain4>("chain of 4", &chain(4), &chain_line(4, CHAIN_START_END), &|s| chain_setup(s, 4));
    solve_by_default::<Chain5>("chain of 5", &chain(5), &chain_line(5, CHAIN_START_END), &|s| chain_setup(s, 5));
}
