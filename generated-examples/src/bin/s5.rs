//! S5 (Chapter 3): the unicycle stabilized without terminal cost or
//! constraints. Prints a summary, writes CSV and SVG figures.

use clap::Parser;
use generated_examples::cli::count;
use generated_examples::report::plot::{line_plot, Scale, Series};
use generated_examples::report::{progress, write_csv};
use generated_examples::scenarios::s5::{figure_3_10_starts, run, Cost, S5Config, S5Result, StepMode};
use std::error::Error;
use std::path::PathBuf;

#[derive(Parser)]
#[command(about = "S5: point stabilization of the unicycle with quartic vs quadratic running costs (thesis Ch. 3)")]
struct Args {
    /// Closed-loop steps of the Fig. 3.7 runs.
    #[arg(long, default_value_t = 120, value_parser = count(1, 1_000_000))]
    steps: usize,
    /// Output folder for CSV and figures.
    #[arg(long, default_value = "results/s5")]
    out: PathBuf,
    /// Skip the 13 runs of Fig. 3.10.
    #[arg(long)]
    skip_circles: bool,
}

fn write_run(args: &Args, name: &str, r: &S5Result) -> Result<(), Box<dyn Error>> {
    let rows = (0..r.controls.len()).map(|k| {
        let (x, u) = (r.states[k], r.controls[k]);
        vec![k as f64, x[0], x[1], x[2], u[0], u[1], r.values[k], r.kkt[k], r.iterations[k] as f64]
    });
    write_csv(&args.out.join(format!("{name}.csv")), &["n", "x", "y", "theta", "v", "w", "V", "kkt", "iterations"], rows)
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    println!("S5: unicycle, exact discretization (3.2), delta = 0.25, x0 = (0, 0.1, 0), N = 37, no terminal cost");
    println!(
        "{:<10} {:<10} {:>6} {:>11} {:>11} {:>12} {:>11} {:>10}",
        "cost", "steps by", "N", "V(0)", "V(end)", "V decreases", "|x(end)|", "GN it/step"
    );
    let mut value_series = Vec::new();
    let mut path_series = Vec::new();
    let bar = progress(4, "S5 Fig. 3.7 runs");
    for cost in [Cost::Quartic, Cost::Quadratic] {
        for mode in [StepMode::Converged, StepMode::Rti] {
            let mut c = S5Config::figure_3_7(cost);
            c.steps = args.steps;
            c.mode = mode;
            let r = run(&c)?;
            bar.inc(1);
            let name = format!("{cost:?}_{mode:?}").to_lowercase();
            bar.suspend(|| {
                println!(
                    "{:<10} {:<10} {:>6} {:>11.3e} {:>11.3e} {:>12} {:>11.3e} {:>10.2}",
                    format!("{cost:?}"),
                    if mode == StepMode::Converged { "KKT 1e-8" } else { "RTI" },
                    c.horizon,
                    r.values[0],
                    r.values.last().copied().unwrap_or(f64::NAN),
                    if r.value_decreasing(1e-9) { "yes" } else { "no" },
                    r.final_distance(),
                    r.iterations.iter().sum::<usize>() as f64 / r.iterations.len().max(1) as f64,
                )
            });
            write_run(&args, &name, &r)?;
            let label = format!("{cost:?}, {}", if mode == StepMode::Converged { "converged" } else { "RTI" });
            value_series.push(Series { label: label.clone(), points: r.values.iter().enumerate().map(|(k, &v)| (k as f64, v)).collect() });
            path_series.push(Series { label, points: r.states.iter().map(|x| (x[0], x[1])).collect() });
        }
    }
    bar.finish_and_clear();
    line_plot(
        &args.out.join("fig3_8_value_function.svg"),
        "Value function along the closed loop (Fig. 3.8)",
        "n",
        "V_N(x(n))",
        &value_series,
        Scale::LogY,
    )?;
    line_plot(
        &args.out.join("fig3_7_trajectories.svg"),
        "Closed-loop trajectories from (0, 0.1, 0) (Fig. 3.7)",
        "x",
        "y",
        &path_series,
        Scale::Equal,
    )?;

    if !args.skip_circles {
        let starts = figure_3_10_starts();
        let bar = progress(starts.len() as u64, "S5 Fig. 3.10 runs");
        let mut paths = Vec::new();
        let mut reached = 0;
        let mut lines = Vec::new();
        for (i, (c, target)) in starts.iter().enumerate() {
            let r = run(c)?;
            bar.inc(1);
            let v_min = r.values.iter().cloned().fold(f64::INFINITY, f64::min);
            let ok = v_min <= *target && r.value_decreasing(1e-9);
            reached += ok as usize;
            lines.push(format!(
                "  start ({:+.3}, {:+.3}, {:+.3}), N = {:>2}: V from {:.2e} to {:.2e} (target {:.0e}), decreasing {}",
                c.x0[0],
                c.x0[1],
                c.x0[2],
                c.horizon,
                r.values[0],
                v_min,
                target,
                if r.value_decreasing(1e-9) { "yes" } else { "no" }
            ));
            write_run(&args, &format!("fig3_10_start{i}"), &r)?;
            paths.push(Series { label: format!("start {i}"), points: r.states.iter().map(|x| (x[0], x[1])).collect() });
        }
        bar.finish_and_clear();
        println!("\nFig. 3.10: quartic cost, 8 starts on radius 1.9 (N = 7), 5 on radius 0.1 (N = 15)");
        for l in lines {
            println!("{l}");
        }
        println!("  {reached}/{} starts reach their V target with V decreasing", starts.len());
        let (big, small) = paths.split_at(8);
        line_plot(&args.out.join("fig3_10_large_circle.svg"), "Starts on radius 1.9, N = 7 (Fig. 3.10 left)", "x", "y", big, Scale::Equal)?;
        line_plot(
            &args.out.join("fig3_10_small_circle.svg"),
            "Starts on radius 0.1, N = 15 (Fig. 3.10 right)",
            "x",
            "y",
            small,
            Scale::Equal,
        )?;
    }
    println!("\nCSV and SVG figures in {}", args.out.display());
    Ok(())
}
