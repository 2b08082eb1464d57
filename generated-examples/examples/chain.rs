//! The hanging chain of masses (acados' chain benchmark): the free end
//! moved to its target and the chain brought to rest, for 3, 4 and 5
//! masses, solved by `solve` from the chain at rest in its first position
//! and compared with IPOPT's solutions (`references/chain.json`); then
//! each with every Hessian and globalization.
//!
//!     cargo run --release -p generated-examples --example chain

use generated_examples::gallery::{print_header, print_rows, print_solve, reference};
use generated_examples::models::chain::{chain_line, chain_setup, Chain5, CHAIN_START_END};
use ocp_runtime::{RtiSolver, SolverError, SolverSettings, Termination};

fn main() -> Result<(), SolverError> {
    // The default solve (exact Hessian, filter line search), stopped on the
    // KKT residuals.
    let settings = SolverSettings::default().termination(Termination::residuals(1e-8));
    let mut solver = RtiSolver::<Chain5>::new(settings)?;
    chain_setup(&mut solver, 5)?;
    let report = solver.solve(&chain_line(5, CHAIN_START_END))?;
    println!("5 masses:");
    print_solve(&report, solver.objective()?, &reference("chain", Some("5")));
    print_header();
    for name in ["chain3", "chain4", "chain5"] {
        print_rows(name)?;
    }
    Ok(())
}
