//! The gallery: every problem solved by `solve` from its naive guess, with
//! each Hessian and globalization, to the KKT residuals 1e-8, against
//! IPOPT's solution (read from `references/*.json`): a table of sizes,
//! iterations, time per solve and objective difference. Each problem has
//! its own example too (`--example cart_pole`, ...).
//!
//!     cargo run --release -p generated-examples --example gallery

use generated_examples::gallery::{print_header, print_rows, PROBLEMS};

fn main() -> Result<(), ocp_runtime::SolverError> {
    print_header();
    for name in PROBLEMS {
        print_rows(name)?;
    }
    Ok(())
}
