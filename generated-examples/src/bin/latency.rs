//! Closed-loop latency of the S1/S2 MPC in the anchors' setting (true-state
//! feedback, Euler plant): per phase median, p99 and maximum, with the
//! machine it ran on, and the closed-loop cost.

use clap::Parser;
use generated_examples::cli::{count, positive_up_to};
use generated_examples::scenarios::latency::{keep_fastest, mean, percentiles, run, StepSplit};
use ocp_runtime::{ClarabelSettings, Globalization, Hessian, QpSettings, RiccatiSettings, SolverSettings};

#[derive(Parser)]
#[command(about = "RTI latency of the S1/S2 MPC, true-state feedback and Euler plant (issue 8's setting)")]
struct Args {
    /// S2 instead of S1.
    #[arg(long)]
    s2: bool,
    /// Case 1 or 2.
    #[arg(long, default_value_t = 1, value_parser = count(1, 2))]
    case: usize,
    /// Steps (default 375 for S1, 750 for S2).
    #[arg(long, value_parser = count(1, 10_000_000))]
    steps: Option<usize>,
    /// Use clarabel (the reference back end) instead of the Riccati IPM.
    #[arg(long)]
    clarabel: bool,
    /// Run the (deterministic) closed loop this many times and keep each
    /// step's fastest time per phase, as the OpEn peer reports: what is
    /// left is the solver's own time, less the machine's noise.
    #[arg(long, default_value_t = 1, value_parser = count(1, 1000))]
    repeats: usize,
    /// Advanced step: the QP is solved in the preparation at the predicted
    /// state, the feedback is its tangent step to the measured one.
    #[arg(long)]
    advanced_step: bool,
    /// The QP tolerance (`RiccatiSettings::tolerance`, default 1e-6, or
    /// `ClarabelSettings::tolerance`, default 1e-10).
    #[arg(long, value_parser = positive_up_to(0.1))]
    qp_tolerance: Option<f64>,
    /// Before the loop, solve the first step's problem at the initial state
    /// (`RtiSolver::solve`), as a controller does before its first deadline:
    /// the first step's QP then starts warm, not cold. Its time is printed
    /// apart.
    #[arg(long)]
    warm_up: bool,
    /// Also write every step's times and QP iterations to this CSV file.
    #[arg(long)]
    csv: Option<std::path::PathBuf>,
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string()))
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0);
    format!("{cpu}, {cores} cores")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a = Args::parse();
    let split = if a.advanced_step { StepSplit::AdvancedStep } else { StepSplit::Rti };
    let qp = match (a.clarabel, a.qp_tolerance) {
        (false, None) => QpSettings::from(RiccatiSettings::default()),
        (false, Some(tol)) => RiccatiSettings::default().tolerance(tol).into(),
        (true, None) => ClarabelSettings::sparse().into(),
        (true, Some(tol)) => ClarabelSettings::sparse().tolerance(tol).into(),
    };
    let (solver, tolerance) = match &qp {
        QpSettings::Riccati(r) => ("Riccati IPM", r.tolerance),
        QpSettings::Clarabel(c) => ("clarabel, sparse", c.tolerance),
    };
    // The warm-up's `solve` takes full steps, as the loop does, at most the
    // thesis's 10 of them.
    let settings = SolverSettings::default().qp(qp).hessian(Hessian::GaussNewton).globalization(Globalization::FullStep).max_iterations(10);
    settings.validate()?;
    let mut r = run(a.s2, a.case, a.steps, settings.clone(), split, a.warm_up)?;
    for _ in 1..a.repeats.max(1) {
        let again = run(a.s2, a.case, a.steps, settings.clone(), split, a.warm_up)?;
        for (mine, other) in [
            (&mut r.preparation, &again.preparation),
            (&mut r.feedback, &again.feedback),
            (&mut r.step, &again.step),
            (&mut r.linearize, &again.linearize),
            (&mut r.qp, &again.qp),
            (&mut r.shift, &again.shift),
        ] {
            keep_fastest(mine, other);
        }
    }
    println!(
        "{} case {}, {} steps, {} (QP tolerance {:e}){} on {}{}",
        if a.s2 { "S2" } else { "S1" },
        a.case,
        r.step.len(),
        solver,
        tolerance,
        if a.advanced_step { ", advanced step (QP in the preparation)" } else { "" },
        machine(),
        if a.repeats > 1 { format!("; per-step min over {} repeats", a.repeats) } else { String::new() }
    );
    println!("{:<16} {:>12} {:>12} {:>12} {:>12}", "phase", "median [us]", "mean [us]", "p99 [us]", "max [us]");
    for (name, v) in [
        ("preparation", &r.preparation),
        ("  linearization", &r.linearize),
        ("feedback", &r.feedback),
        (if a.advanced_step { "  QP (in prep.)" } else { "  QP solve" }, &r.qp),
        ("whole step", &r.step),
        ("shift", &r.shift),
    ] {
        let (m, p, x) = percentiles(v);
        println!("{:<16} {:>12.1} {:>12.1} {:>12.1} {:>12.1}", name, 1e6 * m, 1e6 * mean(v), 1e6 * p, 1e6 * x);
    }
    if let Some(path) = &a.csv {
        let mut w = csv::Writer::from_path(path)?;
        w.write_record(["step", "preparation_us", "feedback_us", "whole_step_us", "qp_us", "qp_iterations"])?;
        for k in 0..r.step.len() {
            let us = |v: &[f64]| format!("{:.2}", 1e6 * v[k]);
            w.write_record([k.to_string(), us(&r.preparation), us(&r.feedback), us(&r.step), us(&r.qp), r.qp_iterations[k].to_string()])?;
        }
        w.flush()?;
    }
    let its: Vec<f64> = r.qp_iterations.iter().map(|&i| i as f64).collect();
    let (m, _, x) = percentiles(&its);
    let (_, p99, _) = percentiles(&its);
    println!("QP iterations: median {m}, p99 {p99}, max {x}, total {}; failed steps {}", r.qp_iterations.iter().sum::<u32>(), r.failures);
    // Without a warm-up the first step's QP starts cold (nothing to
    // warm-start from): its time apart from the worst of the steps after it.
    if let Some((k, t)) = r.step.iter().enumerate().skip(1).max_by(|a, b| a.1.total_cmp(b.1)) {
        println!(
            "worst whole step: the first ({}, {} QP iterations) {:.1} us; after it, step {k} ({} QP iterations) {:.1} us",
            if a.warm_up { "after the warm-up" } else { "cold start" },
            r.qp_iterations[0],
            1e6 * r.step[0],
            r.qp_iterations[k],
            1e6 * t
        );
    }
    if let Some((t, its)) = r.warm_up {
        println!("warm-up before the loop: {:.1} us, {its} SQP iterations", 1e6 * t);
    }
    println!(
        "closed-loop cost {:.1}; min pairwise distance {:.4} (>= 0.45), min distance to the observer {:.4} (>= 0.525)",
        r.closed_loop_cost, r.min_pair_distance, r.min_observer_distance
    );
    Ok(())
}
