//! An economic cost: a van de Vusse reactor's feed chosen to make B, solved by `solve` from its naive guess and compared
//! with IPOPT's solution (`references/cstr.json`); then the same problem
//! with each Hessian and globalization.
//!
//!     cargo run --release -p generated-examples --example cstr

use generated_examples::gallery::{print_header, print_rows, print_solve, print_trajectory, reference};
use generated_examples::models::gallery::{cstr_setup, Cstr, CSTR_X0};
use ocp_runtime::{RtiSolver, SolverError, SolverSettings, Termination};

fn main() -> Result<(), SolverError> {
    // The default solve (exact Hessian, filter line search), stopped on the
    // KKT residuals.
    let settings = SolverSettings::default().termination(Termination::residuals(1e-8));
    let mut solver = RtiSolver::<Cstr>::new(settings)?;
    cstr_setup(&mut solver)?;
    let report = solver.solve(&CSTR_X0)?;
    print_solve(&report, solver.objective()?, &reference("cstr", None));
    print_trajectory(&solver, 5);
    print_header();
    print_rows("cstr")
}
