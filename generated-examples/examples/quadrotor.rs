//! A quadrotor's rigid-body dynamics, flown from hover to hover, solved by `solve` from its naive guess and compared
//! with IPOPT's solution (`references/quadrotor.json`); then the same problem
//! with each Hessian and globalization.
//!
//!     cargo run --release -p generated-examples --example quadrotor

use generated_examples::gallery::{print_header, print_rows, print_solve, print_trajectory, reference};
use generated_examples::models::gallery::{quadrotor_setup, Quadrotor, QUADROTOR_X0};
use ocp_runtime::{RtiSolver, SolverError, SolverSettings, Termination};

fn main() -> Result<(), SolverError> {
    // The default solve (exact Hessian, filter line search), stopped on the
    // KKT residuals.
    let settings = SolverSettings::default().termination(Termination::residuals(1e-8));
    let mut solver = RtiSolver::<Quadrotor>::new(settings)?;
    quadrotor_setup(&mut solver)?;
    let report = solver.solve(&QUADROTOR_X0)?;
    print_solve(&report, solver.objective()?, &reference("quadrotor", None));
    print_trajectory(&solver, 5);
    print_header();
    print_rows("quadrotor")
}
