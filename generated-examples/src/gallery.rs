//! The gallery's runs: IPOPT's references (`references/*.json`, written by
//! the CasADi script of the same name) and the solve of one problem with
//! each Hessian and globalization, as the examples print it.

use ocp_runtime::{Globalization, Hessian, OcpModel, RiccatiSettings, RtiSolver, SolveReport, SolverError, SolverSettings, Termination};
use std::time::Instant;

/// An IPOPT solution of a gallery problem: its objective, iterations and
/// trajectories (`x[k]`, `u[k]`).
#[derive(Clone, Debug)]
pub struct Reference {
    /// The objective at IPOPT's solution.
    pub objective: f64,
    /// IPOPT's iterations.
    pub iterations: u64,
    /// The states, one row per stage `0..=N`.
    pub x: Vec<Vec<f64>>,
    /// The controls, one row per stage `0..N`.
    pub u: Vec<Vec<f64>>,
}

impl Reference {
    /// The largest difference between `s`'s trajectories and IPOPT's, over
    /// every state of stages `0..=N` and every control of `0..N`.
    pub fn largest_gap<M: OcpModel>(&self, s: &RtiSolver<M>) -> f64 {
        let mut worst = 0.0f64;
        for (column, row) in s.states().column_iter().zip(&self.x).chain(s.controls().column_iter().zip(&self.u)) {
            worst = column.iter().zip(row).fold(worst, |m, (a, b)| m.max((a - b).abs()));
        }
        worst
    }
}

/// Reads `references/{file}.json`, or its entry `key` where the file holds
/// several (the chains, one per number of masses). Panics with the path if
/// the file is missing or malformed: the references are part of the
/// repository.
pub fn reference(file: &str, key: Option<&str>) -> Reference {
    let path = format!("{}/../references/{file}.json", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let all: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    let v = key.map_or(&all, |k| &all[k]);
    let rows = |name: &str| -> Vec<Vec<f64>> {
        let table = v[name].as_array().unwrap_or_else(|| panic!("{path}: no `{name}`"));
        table.iter().map(|r| r.as_array().expect("a row").iter().map(|e| e.as_f64().expect("a number")).collect()).collect()
    };
    Reference {
        objective: v["objective"].as_f64().unwrap_or_else(|| panic!("{path}: no objective")),
        iterations: v["iterations"].as_u64().unwrap_or(0),
        x: rows("x"),
        u: rows("u"),
    }
}

/// The table's header, for [`solve_every_way`]'s rows.
pub fn print_header() {
    println!(
        "{:<10} {:>3} {:>2} {:>3} {:<12} {:<15} {:>4} {:<9} {:>12} {:>9} {:>9} {:>5}",
        "problem", "nx", "nu", "N", "Hessian", "globalization", "it.", "", "time", "stat.", "obj. diff", "IPOPT"
    );
}

/// Solves `M` from `x0` after `setup` (its weights, references and naive
/// guess) with each Hessian and globalization, to the KKT residuals 1e-8
/// with the QP to `qp_tolerance`, and prints a row for each: iterations,
/// time, stationarity, and the objective's relative difference from
/// IPOPT's `reference`.
pub fn solve_every_way<M: OcpModel>(
    name: &str,
    reference: &Reference,
    x0: &[f64],
    qp_tolerance: f64,
    setup: &dyn Fn(&mut RtiSolver<M>) -> Result<(), SolverError>,
) -> Result<(), SolverError> {
    for hessian in [Hessian::GaussNewton, Hessian::Exact] {
        for globalization in [Globalization::FullStep, Globalization::MeritLineSearch, Globalization::FilterLineSearch] {
            let settings = SolverSettings::default()
                .qp(RiccatiSettings::default().tolerance(qp_tolerance))
                .hessian(hessian)
                .globalization(globalization)
                .max_iterations(300)
                .termination(Termination::residuals(1e-8));
            let mut s = RtiSolver::<M>::new(settings)?;
            setup(&mut s)?;
            let t = Instant::now();
            let report = s.solve(x0)?;
            let time = t.elapsed();
            let objective = s.objective()?;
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
                (objective - reference.objective).abs() / reference.objective.abs(),
                reference.iterations,
            );
        }
    }
    Ok(())
}

/// The gallery's problems, by the names the examples and [`print_rows`] take.
pub const PROBLEMS: [&str; 9] = ["obstacle", "cart_pole", "cstr", "race_car", "quadrotor", "crane", "chain3", "chain4", "chain5"];

/// [`solve_every_way`] for the gallery problem `name` (one of
/// [`PROBLEMS`]), with the QP tolerance its test uses.
pub fn print_rows(name: &str) -> Result<(), SolverError> {
    use crate::models::chain::{chain_line, chain_setup, Chain3, Chain4, Chain5, CHAIN_START_END};
    use crate::models::gallery::*;
    let chain = |m: usize| chain_line(m, CHAIN_START_END);
    let masses = |m: usize| m.to_string();
    match name {
        "obstacle" => solve_every_way::<Obstacle>(name, &reference(name, None), &[0.0; 3], 1e-10, &obstacle_setup),
        "cart_pole" => solve_every_way::<CartPole>(name, &reference(name, None), &CART_POLE_X0, 1e-10, &cart_pole_setup),
        "cstr" => solve_every_way::<Cstr>(name, &reference(name, None), &CSTR_X0, 1e-10, &cstr_setup),
        "race_car" => solve_every_way::<RaceCar>(name, &reference(name, None), &RACE_CAR_X0, 1e-12, &race_car_setup),
        "quadrotor" => solve_every_way::<Quadrotor>(name, &reference(name, None), &QUADROTOR_X0, 1e-10, &quadrotor_setup),
        "crane" => solve_every_way::<Crane>(name, &reference(name, None), &CRANE_X0, 1e-10, &crane_setup),
        "chain3" => solve_every_way::<Chain3>(name, &reference("chain", Some(&masses(3))), &chain(3), 1e-12, &|s| chain_setup(s, 3)),
        "chain4" => solve_every_way::<Chain4>(name, &reference("chain", Some(&masses(4))), &chain(4), 1e-12, &|s| chain_setup(s, 4)),
        "chain5" => solve_every_way::<Chain5>(name, &reference("chain", Some(&masses(5))), &chain(5), 1e-12, &|s| chain_setup(s, 5)),
        _ => Err(SolverError::Settings("not a gallery problem: see gallery::PROBLEMS")),
    }
}

/// Prints what one `solve` reported: iterations, the KKT residuals, and
/// the objective against IPOPT's.
pub fn print_solve(report: &SolveReport, objective: f64, reference: &Reference) {
    let r = &report.residuals;
    println!(
        "{} after {} iterations: stationarity {:.1e}, defects {:.1e}, inequalities {:.1e}, complementarity {:.1e}",
        if report.converged { "converged" } else { "NOT converged" },
        report.iterations,
        r.stationarity,
        r.equality,
        r.inequality,
        r.complementarity
    );
    println!(
        "objective {objective:.9} (IPOPT {:.9} in {} iterations, relative difference {:.1e})\n",
        reference.objective,
        reference.iterations,
        (objective - reference.objective).abs() / reference.objective.abs()
    );
}

/// Prints the solution's states and controls at every `every`-th stage.
pub fn print_trajectory<M: OcpModel>(s: &RtiSolver<M>, every: usize) {
    let row = |v: &[f64]| v.iter().map(|e| format!("{e:>9.4}")).collect::<Vec<_>>().join(" ");
    for k in (0..=s.horizon()).step_by(every.max(1)) {
        let u = if k < s.horizon() { row(s.controls().column(k).as_slice()) } else { String::new() };
        println!("k {k:>3}  x {}  u {u}", row(s.states().column(k).as_slice()));
    }
    println!();
}
