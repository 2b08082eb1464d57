//! The gallery: every problem solved by `solve` from its naive guess, with
//! each Hessian and globalization, to the KKT residuals 1e-8, against
//! IPOPT's solution (read from `references/*.json`): a table of sizes,
//! iterations, time per solve and objective difference.
//!
//!     cargo run --release -p generated-examples --example gallery

use generated_examples::models::chain::{chain_line, chain_setup, Chain3, Chain4, Chain5, CHAIN_START_END};
use generated_examples::models::gallery::*;
use ocp_runtime::{Globalization, Hessian, OcpModel, RiccatiSettings, RtiSolver, SolverError, SolverSettings, Termination};
use std::time::Instant;

/// IPOPT's objective and iterations for `key` of `file`'s JSON.
fn ipopt(file: &str, key: Option<&str>) -> (f64, u64) {
    let path = format!("{}/../references/{file}.json", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let v: serde_json::Value = serde_json::from_str(&text).expect("the reference is JSON");
    let r = key.map_or(&v, |k| &v[k]);
    (r["objective"].as_f64().unwrap_or(f64::NAN), r["iterations"].as_u64().unwrap_or(0))
}

/// Solves one problem every way and prints a row for each.
fn rows<M: OcpModel>(
    name: &str,
    reference: (f64, u64),
    x0: &[f64],
    qp_tol: f64,
    setup: &dyn Fn(&mut RtiSolver<M>) -> Result<(), SolverError>,
) {
    for hessian in [Hessian::GaussNewton, Hessian::Exact] {
        for globalization in [Globalization::FullStep, Globalization::MeritLineSearch] {
            let settings = SolverSettings::default()
                .qp(RiccatiSettings::default().tolerance(qp_tol))
                .hessian(hessian)
                .globalization(globalization)
                .max_iterations(300)
                .termination(Termination::residuals(1e-8));
            let mut s = RtiSolver::<M>::new(settings).expect("valid settings");
            setup(&mut s).expect("the set-up fits the model");
            let t = Instant::now();
            let report = s.solve(x0).expect("a valid initial state");
            let time = t.elapsed();
            let objective = s.objective().expect("finite trajectories");
            let (ref_obj, ref_it) = reference;
            println!(
                "{name:<10} {:>3} {:>2} {:>3} {:<12} {:<15} {:>4} {:<9} {:>9.2} ms {:>9.1e} {:>9.1e} {:>5}",
                M::NX,
                M::NU,
                s.horizon(),
                format!("{hessian:?}"),
                format!("{globalization:?}"),
                report.iterations,
                if report.converged { "converged" } else { "NOT" },
                time.as_secs_f64() * 1e3,
                report.residuals.stationarity,
                (objective - ref_obj).abs() / ref_obj.abs(),
                ref_it,
            );
        }
    }
}

fn main() {
    println!(
        "{:<10} {:>3} {:>2} {:>3} {:<12} {:<15} {:>4} {:<9} {:>12} {:>9} {:>9} {:>5}",
        "problem", "nx", "nu", "N", "Hessian", "globalization", "it.", "", "time", "stat.", "obj. diff", "IPOPT"
    );
    rows::<Obstacle>("obstacle", ipopt("obstacle", None), &[0.0, 0.0, 0.0], 1e-10, &obstacle_setup);
    rows::<CartPole>("cart-pole", ipopt("cart_pole", None), &CART_POLE_X0, 1e-10, &cart_pole_setup);
    rows::<Cstr>("reactor", ipopt("cstr", None), &CSTR_X0, 1e-10, &cstr_setup);
    rows::<RaceCar>("race car", ipopt("race_car", None), &RACE_CAR_X0, 1e-12, &race_car_setup);
    let start = |m: usize| chain_line(m, CHAIN_START_END);
    rows::<Chain3>("chain 3", ipopt("chain", Some("3")), &start(3), 1e-12, &|s| chain_setup(s, 3));
    rows::<Chain4>("chain 4", ipopt("chain", Some("4")), &start(4), 1e-12, &|s| chain_setup(s, 4));
    rows::<Chain5>("chain 5", ipopt("chain", Some("5")), &start(5), 1e-12, &|s| chain_setup(s, 5));
}
