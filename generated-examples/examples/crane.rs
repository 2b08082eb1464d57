//! An overhead crane with a hoist, its load's swing bounded, solved by `solve` from its naive guess and compared
//! with IPOPT's solution (`references/crane.json`); then the same problem
//! with each Hessian and globalization.
//!
//!     cargo run --release -p generated-examples --example crane

use generated_examples::gallery::{print_header, print_rows, print_solve, print_trajectory, reference};
use generated_examples::models::gallery::{crane_setup, Crane, CRANE_X0};
use ocp_runtime::{RtiSolver, SolverError, SolverSettings, Termination};

fn main() -> Result<(), SolverError> {
    // The default solve (exact Hessian, filter line search), stopped on the
    // KKT residuals.
    let settings = SolverSettings::default().termination(Termination::residuals(1e-8));
    let mut solver = RtiSolver::<Crane>::new(settings)?;
    crane_setup(&mut solver)?;
    let report = solver.solve(&CRANE_X0)?;
    print_solve(&report, solver.objective()?, &reference("crane", None));
    print_trajectory(&solver, 5);
    print_header();
    print_rows("crane")
}
