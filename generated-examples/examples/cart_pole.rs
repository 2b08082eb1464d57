//! A cart-pole swing-up from the hanging position, solved by `solve` from its naive guess and compared
//! with IPOPT's solution (`references/cart_pole.json`); then the same problem
//! with each Hessian and globalization.
//!
//!     cargo run --release -p generated-examples --example cart_pole

use generated_examples::gallery::{print_header, print_rows, print_solve, print_trajectory, reference};
use generated_examples::models::gallery::{cart_pole_setup, CartPole, CART_POLE_X0};
use ocp_runtime::{RtiSolver, SolverError, SolverSettings, Termination};

fn main() -> Result<(), SolverError> {
    // The default solve (exact Hessian, filter line search), stopped on the
    // KKT residuals.
    let settings = SolverSettings::default().termination(Termination::residuals(1e-8));
    let mut solver = RtiSolver::<CartPole>::new(settings)?;
    cart_pole_setup(&mut solver)?;
    let report = solver.solve(&CART_POLE_X0)?;
    print_solve(&report, solver.objective()?, &reference("cart_pole", None));
    print_trajectory(&solver, 5);
    print_header();
    print_rows("cart_pole")
}
