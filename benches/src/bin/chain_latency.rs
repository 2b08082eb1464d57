//! RTI latency on the hanging chain (acados' chain benchmark), the setting
//! of `benches/compare_acados.sh`: the chain of `--masses` masses, its free
//! end pulled from its start to the target (`chain_setup`), Gauss-Newton
//! RTI with the Riccati IPM, true-state feedback, and the model's own RK4
//! as the plant. Prints the per-phase medians (of each step's fastest time
//! over `--repeats` runs of the deterministic loop) and can write the
//! closed-loop controls for the comparison with acados.

use clap::Parser;
use generated_examples::cli::count;
use generated_examples::models::chain::{chain_line, chain_setup, Chain5, CHAIN_START_END};
use generated_examples::scenarios::latency::{keep_fastest, percentiles};
use ocp_runtime::{Hessian, OcpModel, RtiSolver, SolverError, SolverSettings};
use std::io::Write;
use std::time::Instant;

// Behind a feature: their emitted Jacobians make a release build of this
// binary take about 37 minutes, nearly all of it in LLVM's register
// allocator (benches/NOTES.md, "The hanging chain against acados").
#[cfg(feature = "large-chains")]
generated_examples::hanging_chain!(
    /// The chain of 7 masses (`nx = 33`).
    Chain7,
    7
);
#[cfg(feature = "large-chains")]
generated_examples::hanging_chain!(
    /// The chain of 9 masses (`nx = 45`).
    Chain9,
    9
);

#[derive(Parser)]
#[command(about = "RTI latency on the hanging chain, per phase (the setting of benches/compare_acados.sh)")]
struct Args {
    /// Masses, the first fixed and the last driven: 5, or 7 and 9 with the
    /// feature `large-chains` (nx = 6 masses - 9).
    #[arg(long, default_value_t = 5, value_parser = count(5, 9))]
    masses: usize,
    /// Stages of the horizon (0.05 s each).
    #[arg(long, default_value_t = 20, value_parser = count(2, 400))]
    horizon: usize,
    /// Closed-loop steps.
    #[arg(long, default_value_t = 100, value_parser = count(1, 100_000))]
    steps: usize,
    /// Runs of the (deterministic) loop; each step keeps its fastest time per phase.
    #[arg(long, default_value_t = 3, value_parser = count(1, 1000))]
    repeats: usize,
    /// Write the closed-loop controls, one step per line, to this file.
    #[arg(long)]
    controls: Option<std::path::PathBuf>,
}

/// Each step's times [s] and the controls applied.
#[derive(Default)]
struct ChainRun {
    preparation: Vec<f64>,
    linearize: Vec<f64>,
    feedback: Vec<f64>,
    qp_iterations: Vec<u32>,
    controls: Vec<[f64; 3]>,
    failures: usize,
}

fn run<M: OcpModel>(masses: usize, horizon: usize, steps: usize) -> Result<ChainRun, SolverError> {
    let settings = SolverSettings::default().horizon(horizon).hessian(Hessian::GaussNewton);
    let mut mpc = RtiSolver::<M>::new(settings)?;
    chain_setup(&mut mpc, masses)?;
    let mut x = chain_line(masses, CHAIN_START_END);
    let mut next = vec![0.0; M::NX];
    let mut r = ChainRun::default();
    for _ in 0..steps {
        let t0 = Instant::now();
        mpc.prepare()?;
        let t1 = Instant::now();
        let report = mpc.feedback(&x)?;
        let t2 = Instant::now();
        r.preparation.push((t1 - t0).as_secs_f64());
        r.feedback.push((t2 - t1).as_secs_f64());
        r.linearize.push(mpc.timings().linearize.as_secs_f64());
        r.qp_iterations.push(report.qp_iterations);
        r.failures += (!report.step_taken) as usize;
        let u = mpc.control();
        r.controls.push([u[0], u[1], u[2]]);
        M::dynamics(&x, u, &[], &mut next)?;
        x.copy_from_slice(&next);
        mpc.shift();
    }
    Ok(r)
}

fn run_masses(masses: usize, horizon: usize, steps: usize) -> Result<ChainRun, SolverError> {
    match masses {
        5 => run::<Chain5>(5, horizon, steps),
        #[cfg(feature = "large-chains")]
        7 => run::<Chain7>(7, horizon, steps),
        #[cfg(feature = "large-chains")]
        9 => run::<Chain9>(9, horizon, steps),
        _ => Err(SolverError::Dimension { what: "masses (5; 7 or 9 with the feature `large-chains`)", expected: 5, found: masses }),
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a = Args::parse();
    let mut best = run_masses(a.masses, a.horizon, a.steps)?;
    for _ in 1..a.repeats {
        let r = run_masses(a.masses, a.horizon, a.steps)?;
        for (b, v) in [(&mut best.preparation, &r.preparation), (&mut best.linearize, &r.linearize), (&mut best.feedback, &r.feedback)] {
            keep_fastest(b, v);
        }
    }
    let whole: Vec<f64> = best.preparation.iter().zip(&best.feedback).map(|(p, f)| p + f).collect();
    let us = |v: &[f64]| percentiles(v).0 * 1e6;
    let nx = 6 * a.masses - 9;
    println!("chain of {} masses (nx {nx}, nu 3), N {}, {} steps, per-step min over {} runs", a.masses, a.horizon, a.steps, a.repeats);
    println!("whole step median {:.1} us, worst {:.1} us", us(&whole), percentiles(&whole).2 * 1e6);
    println!("preparation median {:.1} us (linearization {:.1} us)", us(&best.preparation), us(&best.linearize));
    println!("feedback median {:.1} us", us(&best.feedback));
    let its: Vec<f64> = best.qp_iterations.iter().map(|&i| i as f64).collect();
    println!("qp iterations median {:.0}, first step {}, failures {}", percentiles(&its).0, best.qp_iterations[0], best.failures);
    if let Some(path) = a.controls {
        let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
        for u in &best.controls {
            writeln!(f, "{:.12e},{:.12e},{:.12e}", u[0], u[1], u[2])?;
        }
    }
    Ok(())
}
