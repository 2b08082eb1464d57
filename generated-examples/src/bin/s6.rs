//! S6 (Chapter 4): model predictive path following from the six starts of
//! Fig. 4.4 and one start against the path. Prints a summary, writes CSV and
//! SVG figures.

use clap::Parser;
use generated_examples::cli::count;
use generated_examples::models::path_following::{path_point, DELTA};
use generated_examples::report::plot::{line_plot, Scale, Series};
use generated_examples::report::{progress, write_csv};
use generated_examples::scenarios::s6::{figure_4_4_starts, run, S6Config, S6Result, AGAINST_THE_PATH};
use generated_examples::scenarios::StepMode;
use std::error::Error;
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(about = "S6: model predictive path following of the unicycle (thesis Ch. 4, Fig. 4.4-4.5)")]
struct Args {
    /// Output folder for CSV and figures.
    #[arg(long, default_value = "results/s6")]
    out: PathBuf,
    /// One real-time iteration per step instead of iterating to convergence.
    #[arg(long)]
    rti: bool,
    /// Give up a run after this many steps.
    #[arg(long, default_value_t = 400, value_parser = count(1, 1_000_000))]
    max_steps: usize,
}

fn write_run(path: &Path, r: &S6Result) -> Result<(), Box<dyn Error>> {
    let rows = (0..r.values.len()).map(|k| {
        let z = r.states[k];
        let w = r.controls.get(k).copied().unwrap_or([f64::NAN; 3]);
        vec![k as f64 * DELTA, z[0], z[1], z[2], z[3], w[0], w[1], w[2], r.values[k], r.kkt[k], r.iterations[k] as f64]
    });
    write_csv(path, &["t", "x", "y", "theta", "lambda", "v", "w", "g", "V", "kkt", "iterations"], rows)
}

/// One series per component of a run's states or controls, against time.
fn component_series(names: &[&str], values: &[Vec<f64>]) -> Vec<Series> {
    names
        .iter()
        .enumerate()
        .map(|(i, name)| Series {
            label: name.to_string(),
            points: values.iter().enumerate().map(|(k, v)| (k as f64 * DELTA, v[i])).collect(),
        })
        .collect()
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let mode = if args.rti { StepMode::Rti } else { StepMode::Converged };
    println!("S6: path following, rho = 0.6 sin(0.25 lambda), delta = 0.1, T = 7.5 (N = 75), q_hat = 20, eps = 2, no terminal cost or constraint");
    println!(
        "steps by {}; each run stops at V_T <= 1e-6 or after {} steps",
        if args.rti { "one RTI" } else { "Gauss-Newton to KKT 1e-8 (100 iterations at most)" },
        args.max_steps
    );
    println!(
        "{:<26} {:>8} {:>6} {:>10} {:>10} {:>10} {:>11} {:>11} {:>11} {:>9} {:>7}",
        "start (x, y, theta)", "lambda0", "steps", "V(0)", "V(end)", "V strict", "|z-z^r|", "path err", "GN it/step", "not conv", "QP fail"
    );
    let mut starts: Vec<([f64; 3], &str)> = figure_4_4_starts().iter().map(|&x| (x, "")).collect();
    starts.push((AGAINST_THE_PATH, " (beyond Fig. 4.4)"));
    let bar = progress(starts.len() as u64, "S6 runs");
    let (mut paths, mut values) = (
        vec![Series {
            label: "path".into(),
            points: (0..=200)
                .map(|i| {
                    let p = path_point(-20.0 + 0.1 * i as f64);
                    (p[0], p[1])
                })
                .collect(),
        }],
        Vec::new(),
    );
    let mut reached = 0;
    for (i, (x0, note)) in starts.iter().enumerate() {
        let mut c = S6Config::new(*x0);
        c.mode = mode;
        c.max_steps = args.max_steps;
        let r = run(&c)?;
        bar.inc(1);
        let figure = i < 6;
        reached += (figure && r.reached_target && r.value_strictly_decreasing()) as usize;
        #[allow(clippy::neg_cmp_op_on_partial_ord, reason = "`!(k < tol)` counts a NaN residual as not converged")]
        let not_converged = r.kkt.iter().filter(|&&k| !(k < c.kkt_tolerance)).count();
        bar.suspend(|| {
            println!(
                "{:<26} {:>8.3} {:>6} {:>10.3e} {:>10.3e} {:>10} {:>11.2e} {:>11.2e} {:>11.2} {:>9} {:>7}{note}",
                format!("({:.0}, {:.1}, {:+.2})", x0[0], x0[1], x0[2]),
                r.states[0][3],
                r.values.len(),
                r.values[0],
                r.values.last().copied().unwrap_or(f64::NAN),
                if r.value_strictly_decreasing() { "yes" } else { "no" },
                r.final_distance(),
                r.worst_path_error_near_end(),
                r.iterations.iter().sum::<usize>() as f64 / r.iterations.len().max(1) as f64,
                not_converged,
                r.qp_failures,
            )
        });
        write_run(&args.out.join(format!("start{i}.csv")), &r)?;
        let label = format!("({:.0}, {:.1}, {:+.2})", x0[0], x0[1], x0[2]);
        paths.push(Series { label: label.clone(), points: r.states.iter().map(|z| (z[0], z[1])).collect() });
        values.push(Series { label, points: r.values.iter().enumerate().map(|(k, &v)| (k as f64 * DELTA, v)).collect() });
        if i < 2 {
            let z: Vec<Vec<f64>> = r.states.iter().map(|z| z.to_vec()).collect();
            let w: Vec<Vec<f64>> = r.controls.iter().map(|w| w.to_vec()).collect();
            let title = format!("Start ({:.0}, {:.1}, {:.0}): states (Fig. 4.5)", x0[0], x0[1], x0[2]);
            line_plot(
                &args.out.join(format!("fig4_5_states_start{i}.svg")),
                &title,
                "t (s)",
                "z",
                &component_series(&["x", "y", "theta", "lambda"], &z),
                Scale::Linear,
            )?;
            let title = format!("Start ({:.0}, {:.1}, {:.0}): controls (Fig. 4.5)", x0[0], x0[1], x0[2]);
            line_plot(
                &args.out.join(format!("fig4_5_controls_start{i}.svg")),
                &title,
                "t (s)",
                "w",
                &component_series(&["v", "w", "g"], &w),
                Scale::Linear,
            )?;
        }
    }
    bar.finish_and_clear();
    println!("\n{reached}/6 Fig. 4.4 starts reach V_T <= 1e-6 with V_T strictly decreasing (the thesis: 6/6)");
    println!(
        "path err: the largest |x - p(lambda)| while lambda > -eps, where Z_eps asks for 0 (not imposed; see models/path_following.rs)"
    );
    line_plot(&args.out.join("fig4_4_trajectories.svg"), "Closed-loop trajectories (Fig. 4.4 left)", "x", "y", &paths, Scale::Linear)?;
    line_plot(
        &args.out.join("fig4_4_value_function.svg"),
        "Value function along the closed loop (Fig. 4.4 right)",
        "t (s)",
        "V_T",
        &values,
        Scale::LogY,
    )?;
    println!("CSV and SVG figures in {}", args.out.display());
    Ok(())
}
