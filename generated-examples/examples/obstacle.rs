//! A unicycle past a hard circular obstacle, solved by `solve` from its naive guess and compared
//! with IPOPT's solution (`references/obstacle.json`); then the same problem
//! with each Hessian and globalization.
//!
//!     cargo run --release -p generated-examples --example obstacle

use generated_examples::gallery::{print_header, print_rows, print_solve, print_trajectory, reference};
use generated_examples::models::gallery::{obstacle_setup, Obstacle};
use ocp_runtime::{RtiSolver, SolverError, SolverSettings, Termination};

fn main() -> Result<(), SolverError> {
    // The default solve (exact Hessian, filter line search), stopped on the
    // KKT residuals.
    let settings = SolverSettings::default().termination(Termination::residuals(1e-8));
    let mut solver = RtiSolver::<Obstacle>::new(settings)?;
    obstacle_setup(&mut solver)?;
    let report = solver.solve(&[0.0; 3])?;
    print_solve(&report, solver.objective()?, &reference("obstacle", None));
    print_trajectory(&solver, 3);
    print_header();
    print_rows("obstacle")
}
