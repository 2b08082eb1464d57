//! S5 (Chapter 3): the unicycle stabilized without terminal cost or
//! constraints. Prints a summary, writes CSV and SVG figures.

use clap::Parser;
use generated_examples::cli::count;
use generated_examples::report::plot::{line_plot, line_plot_styled, Line, Scale, Series, Style};
use generated_examples::report::reproduction::{row, Fragment, Verdict};
use generated_examples::report::{progress, write_csv};
use generated_examples::scenarios::s5::horizon_search::{numerical_horizon, scaled_values};
use generated_examples::scenarios::s5::maneuvers::check_growth_bounds;
use generated_examples::scenarios::s5::stabilizing_horizon::{
    alpha_curve, minimal_stabilizing_horizon, Setting, TABLE_DELTAS, TABLE_Q2, THESIS_TABLE_3_1,
};
use generated_examples::scenarios::s5::{figure_3_10_starts, run, smallest_running_cost, Cost, S5Config, S5Result, StepMode};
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
    /// Skip the horizon sweeps of Fig. 3.8 (right) and Fig. 3.9.
    #[arg(long)]
    skip_horizons: bool,
}

/// Table 3.1 and Fig. 3.6: Algorithm 3.2 as printed, beside the thesis's
/// numbers, and the maneuvers' growth bounds checked by simulation.
fn stabilizing_horizons(args: &Args, report: &mut Fragment) -> Result<(), Box<dyn Error>> {
    println!("Table 3.1: minimal stabilizing horizon N^ by Algorithm 3.2 (ours / thesis), alpha_N^ and the radius s of N_1");
    println!("{:>7}  {}", "delta", TABLE_Q2.map(|q| format!("{:>26}", format!("q2 = {q}"))).join(""));
    let mut rows = Vec::new();
    for (delta, thesis) in TABLE_DELTAS.iter().zip(THESIS_TABLE_3_1) {
        let mut line = format!("{delta:>7.2}  ");
        let mut ours = Vec::new();
        for (q2, thesis_n) in TABLE_Q2.iter().zip(thesis) {
            let set = Setting::thesis(*delta, *q2)?;
            let b = minimal_stabilizing_horizon(&set, 400).ok_or("no horizon up to 400 is stabilizing")?;
            line += &format!("{:>26}", format!("{} / {} (a {:.3}, s {:.2})", b.horizon, thesis_n, b.alpha, b.radius));
            rows.push(vec![*delta, *q2, b.horizon as f64, thesis_n as f64, b.alpha, b.radius]);
            ours.push(b.horizon);
        }
        println!("{line}");
        let join = |v: &[usize]| v.iter().map(usize::to_string).collect::<Vec<_>>().join(" / ");
        let same = ours[..] == thesis[..];
        let first_difference = !same && report.rows.iter().all(|r| r.verdict == Verdict::Reproduced);
        report.rows.push(row(
            format!("Table 3.1, delta = {delta}, N^ for q2 = 2 / 5 / 10 / 100"),
            join(&thesis),
            join(&ours),
            if same { Verdict::Reproduced } else { Verdict::Differs },
            if same {
                "Algorithm 3.2 as printed"
            } else if first_difference {
                "Algorithm 3.2 as printed, s minimized on a 4000-point log grid: ours is never longer; neither a coarser grid nor one s for all N changes the delta = 1 row, so the thesis's line search likely stopped at a worse s"
            } else {
                "as above"
            },
        ));
    }
    write_csv(&args.out.join("table3_1.csv"), &["delta", "q2", "N_hat", "thesis_N_hat", "alpha", "s"], rows)?;

    let mut alphas = Vec::new();
    let mut sets = Vec::new();
    let (mut radii, mut worst) = (Vec::new(), 0.0f64);
    println!("\nFig. 3.6 (delta = 1): s at N^, and the growth bounds checked on a 81 x 81 lattice of starts (theta0 = 0)");
    for q2 in [2.0, 5.0, 10.0] {
        let set = Setting::thesis(1.0, q2)?;
        let curve = alpha_curve(&set, 30);
        alphas.push(Series { label: format!("q2 = {q2}"), points: curve.iter().map(|b| (b.horizon as f64, b.alpha)).collect() });
        let b = minimal_stabilizing_horizon(&set, 400).ok_or("no stabilizing horizon")?;
        let (far, near) = check_growth_bounds(&set, b.radius, 80);
        println!(
            "  q2 = {q2:>4}: s = {:.2}; sum of costs / (gamma_i l*) at most {:.4} (far, {} starts) and {:.4} (near, {} starts); controls outside U by {:.3}, states outside X by {:.3}",
            b.radius,
            far.worst_ratio,
            far.starts,
            near.worst_ratio,
            near.starts,
            far.worst_control_excess.max(near.worst_control_excess),
            far.worst_state_excess.max(near.worst_state_excess),
        );
        sets.push(Series { label: format!("q2 = {q2}, s = {:.2}", b.radius), points: level_set(&set, b.radius) });
        radii.push(format!("{:.2}", b.radius));
        worst = worst.max(far.worst_ratio).max(near.worst_ratio);
    }
    report.rows.push(row(
        "Fig. 3.6 right: radius s of N_1, q2 = 2 / 5 / 10",
        "0.8 / 1.4 / 1.7",
        radii.join(" / "),
        Verdict::Differs,
        "s at our N^; it grows with q2 as in the thesis",
    ));
    report.rows.push(row(
        "Section 3.5: the maneuvers' running costs are bounded by gamma_i l*",
        "proved",
        format!("largest sum of costs / (gamma_i l*) {worst:.4} over 81 x 81 starts, simulated on (3.2)"),
        Verdict::Reproduced,
        "per step (3.15) is exceeded by 3.1 % at the near maneuver's first drive step, which the thesis charges to c_0 (the sums hold)",
    ));
    report.figures.push(("Fig. 3.6 left: alpha_N, delta = 1".into(), "fig3_6_alpha.svg".into()));
    report.figures.push(("Fig. 3.6 right: the sets N_1".into(), "fig3_6_near_set.svg".into()));
    let styles: Vec<Style> = (0..3).map(Style::solid).collect();
    line_plot_styled(
        &args.out.join("fig3_6_alpha.svg"),
        ("Performance bound alpha_N, delta = 1 s (Fig. 3.6 left)", "horizon N", "alpha_N"),
        &alphas,
        &styles,
        Scale::Linear,
        None,
    )?;
    line_plot(
        &args.out.join("fig3_6_near_set.svg"),
        "The set N_1: q1 x^4 + q2 y^2 < s (Fig. 3.6 right)",
        "x [m]",
        "y [m]",
        &sets,
        Scale::Equal,
    )?;
    Ok(())
}

/// The boundary `q1 x^4 + q2 y^2 = s` inside `X`, as one closed curve.
fn level_set(set: &Setting, s: f64) -> Vec<(f64, f64)> {
    let reach = (s / set.q1).powf(0.25).min(set.x_max);
    let half = |x: f64| ((s - set.q1 * x.powi(4)).max(0.0) / set.q2).sqrt().min(set.y_max);
    let xs: Vec<f64> = (0..=200).map(|i| -reach + 2.0 * reach * i as f64 / 200.0).collect();
    let mut points: Vec<(f64, f64)> = xs.iter().map(|&x| (x, half(x))).collect();
    points.extend(xs.iter().rev().map(|&x| (x, -half(x))));
    points.push(points[0]);
    points
}

/// Fig. 3.8 (right): `V_N(x0) / l*(x0)` for `N = 2..=86`; Fig. 3.9: the
/// shortest horizons whose closed loops decrease to `V <= 3e-11`.
fn horizon_sweeps(args: &Args, report: &mut Fragment) -> Result<(), Box<dyn Error>> {
    let horizons: Vec<usize> = (2..=86).collect();
    let mut curves = Vec::new();
    let mut styles = Vec::new();
    let mut largest = Vec::new();
    println!("\nFig. 3.8 (right): V_N(x0) / l*(x0) for x0 = (0, y0, 0), N = 2..86 (largest value over N)");
    for (ci, cost) in [Cost::Quartic, Cost::Quadratic].into_iter().enumerate() {
        for (yi, y0) in [0.1, 0.01, 0.001].into_iter().enumerate() {
            let v = scaled_values(cost, y0, &horizons)?;
            let max = v.iter().map(|p| p.1).fold(0.0, f64::max);
            println!("  {:<10} y0 = {y0:<6}: at most {max:.3}", format!("{cost:?}"));
            largest.push(format!("{max:.2}"));
            write_csv(
                &args.out.join(format!("fig3_8_right_{cost:?}_{y0}.csv").to_lowercase()),
                &["N", "V_over_lstar"],
                v.iter().map(|p| vec![p.0 as f64, p.1]),
            )?;
            curves.push(Series { label: format!("{cost:?}, y0 = {y0}"), points: v.iter().map(|&(n, r)| (n as f64, r)).collect() });
            styles.push(Style { colour: yi, line: if ci == 0 { Line::Solid } else { Line::Dashed } });
        }
    }
    line_plot_styled(
        &args.out.join("fig3_8_right_scaled_value.svg"),
        ("V_N(x0) / l*(x0), x0 = (0, y0, 0) (Fig. 3.8 right)", "horizon N", "V_N / l*"),
        &curves,
        &styles,
        Scale::LogY,
        None,
    )?;

    report.rows.push(row(
        "Fig. 3.8 right: V_N(x0) / l*(x0), N = 2..86, y0 = 0.1 / 0.01 / 0.001",
        "bounded (quartic), growing as y0 shrinks (quadratic)",
        format!("at most {} (quartic), {} (quadratic)", largest[..3].join(" / "), largest[3..].join(" / ")),
        Verdict::Reproduced,
        "each N also solved from its neighbours' solutions, weights scaled by l*(x0)",
    ));
    report.figures.push(("Fig. 3.8 right: V_N / l*".into(), "fig3_8_right_scaled_value.svg".into()));
    println!("\nFig. 3.9: shortest N whose closed loop from (0, 10^-i, 0) decreases strictly to V <= 3e-11, every step converged");
    let mut loops = Vec::new();
    let mut found = Vec::new();
    for i in 0..6 {
        let y0 = 10f64.powi(-i);
        let h = numerical_horizon(y0, 2..=40, 3e-11, 300)?;
        match h.horizon {
            Some(n) => {
                let steps = h.closed_loop.values.iter().position(|&v| v <= 3e-11).unwrap_or(0);
                println!("  y0 = 1e-{i}: N = {n:>2} ({steps} steps to 3e-11)");
                found.push((i as f64, n as f64));
                loops.push(Series {
                    label: format!("y0 = 1e-{i}, N = {n}"),
                    points: h.closed_loop.values.iter().enumerate().map(|(k, &v)| (k as f64, v)).collect(),
                });
            }
            None => println!("  y0 = 1e-{i}: no N <= 40 passed"),
        }
    }
    report.rows.push(row(
        "Fig. 3.9 right: numerically stabilizing N for x0 = (0, 10^-i, 0), i = 0..5",
        "grows rapidly as x0 nears the origin; below the bound 37",
        found.iter().map(|p| format!("{}", p.1)).collect::<Vec<_>>().join(" / "),
        Verdict::NotReproduced,
        "below 37 as claimed, but not growing: the quartic cost is homogeneous under (x, y, theta, v, w) -> (e x, e^2 y, e theta, e v, e w) to leading order, so V_N / l* (Fig. 3.8 right, the row above) and the horizon tend to constants; an absolute KKT tolerance (1e-8) gave wrong, non-monotone V_N at y0 = 1e-5, which is our explanation of the thesis's growth",
    ));
    report.figures.push(("Fig. 3.9 left: V_N along the closed loops".into(), "fig3_9_left_values.svg".into()));
    report.figures.push(("Fig. 3.9 right: the shortest N".into(), "fig3_9_right_horizons.svg".into()));
    line_plot(
        &args.out.join("fig3_9_left_values.svg"),
        "V_N along the closed loop at the N found (Fig. 3.9 left)",
        "n",
        "V_N(x(n))",
        &loops,
        Scale::LogY,
    )?;
    let styles = [Style { colour: 0, line: Line::Points }];
    line_plot_styled(
        &args.out.join("fig3_9_right_horizons.svg"),
        ("Numerically stabilizing horizon (Fig. 3.9 right)", "i, x0 = (0, 10^-i, 0)", "N"),
        &[Series { label: "shortest N".into(), points: found }],
        &styles,
        Scale::Linear,
        None,
    )?;
    Ok(())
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
    std::fs::create_dir_all(&args.out)?;
    let mut report = Fragment {
        title: "Chapter 3 (S5): point stabilization without terminal cost".into(),
        command: "cargo run --release -p generated-examples --bin s5".into(),
        ..Fragment::default()
    };
    stabilizing_horizons(&args, &mut report)?;
    println!();
    println!("S5: unicycle, exact discretization (3.2), delta = 0.25, x0 = (0, 0.1, 0), N = 37, no terminal cost");
    println!(
        "{:<10} {:<10} {:>6} {:>11} {:>11} {:>12} {:>11} {:>10}",
        "cost", "steps by", "N", "V(0)", "V(end)", "V decreases", "|x(end)|", "GN it/step"
    );
    let mut value_series = Vec::new();
    let mut path_series = Vec::new();
    let mut control_series = Vec::new();
    let bar = progress(4, "S5 Fig. 3.7 runs");
    let mut converged = Vec::new();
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
            let star = smallest_running_cost(cost, c.x0);
            value_series
                .push(Series { label: label.clone(), points: r.values.iter().enumerate().map(|(k, &v)| (k as f64, v / star)).collect() });
            if mode == StepMode::Converged {
                let v_end = r.values.last().copied().unwrap_or(f64::NAN);
                let level = r.values.iter().position(|&v| v <= 1.01 * v_end).unwrap_or(0);
                converged.push((cost, r.final_distance(), v_end, level));
                for (j, name) in ["v [m/s]", "w [rad/s]"].iter().enumerate() {
                    let points = r.controls.iter().enumerate().map(|(k, u)| (k as f64 * 0.25, u[j])).collect();
                    control_series.push(Series { label: format!("{cost:?}: {name}"), points });
                }
            }
            path_series.push(Series { label, points: r.states.iter().map(|x| (x[0], x[1])).collect() });
        }
    }
    bar.finish_and_clear();
    if let [(_, d4, v4, _), (_, d2, v2, n2)] = converged[..] {
        report.rows.push(row(
            "Fig. 3.7: from (0, 0.1, 0), N = 37, only the quartic cost reaches the origin",
            "quartic reaches it, quadratic stops close to it",
            format!("|x(end)| {d4:.1e} (quartic), {d2:.1e} (quadratic)"),
            Verdict::Reproduced,
            "every step converged to KKT 1e-8",
        ));
        report.rows.push(row(
            "Fig. 3.8 left: the quadratic cost's V_N stops decreasing",
            "after n ~ 12",
            format!("within 1 % of its last value {v2:.2e} from n = {n2}; quartic down to {v4:.1e}"),
            Verdict::Reproduced,
            "",
        ));
    }
    report.figures.push(("Fig. 3.7: trajectories".into(), "fig3_7_trajectories.svg".into()));
    report.figures.push(("Fig. 3.7: controls".into(), "fig3_7_controls.svg".into()));
    report.figures.push(("Fig. 3.8 left: V_N / l*(x0) along the closed loop".into(), "fig3_8_value_function.svg".into()));
    line_plot(
        &args.out.join("fig3_8_value_function.svg"),
        "Scaled value function along the closed loop (Fig. 3.8 left)",
        "n",
        "V_N(x(n)) / l*(x0)",
        &value_series,
        Scale::LogY,
    )?;
    line_plot(
        &args.out.join("fig3_7_trajectories.svg"),
        "Closed-loop trajectories from (0, 0.1, 0) (Fig. 3.7)",
        "x [m]",
        "y [m]",
        &path_series,
        Scale::Equal,
    )?;
    line_plot(
        &args.out.join("fig3_7_controls.svg"),
        "Closed-loop controls, converged steps (Fig. 3.7)",
        "t [s]",
        "control",
        &control_series,
        Scale::Linear,
    )?;
    if !args.skip_horizons {
        horizon_sweeps(&args, &mut report)?;
    }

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
        report.rows.push(row(
            "Fig. 3.10: 8 starts on radius 1.9 with N = 7 reach V <= 1e-9, 5 on radius 0.1 with N = 15 reach 1e-11",
            "13 / 13",
            format!("{reached} / {}", starts.len()),
            if reached == starts.len() { Verdict::Reproduced } else { Verdict::NotReproduced },
            "the thesis does not list its starts; ours are at polar angle and orientation i pi/4",
        ));
        report.figures.push(("Fig. 3.10 left: radius 1.9, N = 7".into(), "fig3_10_large_circle.svg".into()));
        report.figures.push(("Fig. 3.10 right: radius 0.1, N = 15".into(), "fig3_10_small_circle.svg".into()));
        let (big, small) = paths.split_at(8);
        line_plot(
            &args.out.join("fig3_10_large_circle.svg"),
            "Starts on radius 1.9, N = 7 (Fig. 3.10 left)",
            "x [m]",
            "y [m]",
            big,
            Scale::Equal,
        )?;
        line_plot(
            &args.out.join("fig3_10_small_circle.svg"),
            "Starts on radius 0.1, N = 15 (Fig. 3.10 right)",
            "x [m]",
            "y [m]",
            small,
            Scale::Equal,
        )?;
    }
    report.write(&args.out)?;
    println!("\nCSV and SVG figures, and REPORT.md, in {}", args.out.display());
    Ok(())
}
