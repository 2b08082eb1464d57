//! A kinematic bicycle race car on a winding track, within its width, solved by `solve` from its naive guess and compared
//! with IPOPT's solution (`references/race_car.json`); then the same problem
//! with each Hessian and globalization.
//!
//!     cargo run --release -p generated-examples --example race_car

use generated_examples::gallery::{print_header, print_rows, print_solve, print_trajectory, reference};
use generated_examples::models::gallery::{race_car_setup, RaceCar, RACE_CAR_X0};
use ocp_runtime::{RtiSolver, SolverError, SolverSettings, Termination};

fn main() -> Result<(), SolverError> {
    // The default solve (exact Hessian, filter line search), stopped on the
    // KKT residuals.
    let settings = SolverSettings::default().termination(Termination::residuals(1e-8));
    let mut solver = RtiSolver::<RaceCar>::new(settings)?;
    race_car_setup(&mut solver)?;
    let report = solver.solve(&RACE_CAR_X0)?;
    print_solve(&report, solver.objective()?, &reference("race_car", None));
    print_trajectory(&solver, 5);
    print_header();
    print_rows("race_car")
}
