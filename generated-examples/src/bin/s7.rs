//! S7 (Chapter 5): occupancy-grid distributed MPC of four robots with
//! differential communication. Prints Tables 5.2 (and with
//! `--horizon-table` 5.3), writes CSV and the figures of Fig. 5.4-5.6.

use clap::Parser;
use generated_examples::cli::count;
use generated_examples::report::plot::{line_plot, Scale, Series};
use generated_examples::report::reproduction::{row, Fragment, Verdict};
use generated_examples::report::{progress, write_csv};
use generated_examples::scenarios::s7::{run, S7Config, S7Result, D_MIN, ROBOTS};
use std::error::Error;
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(about = "S7: occupancy-grid distributed MPC with differential communication (thesis Ch. 5, Tables 5.2-5.3, Fig. 5.4-5.6)")]
struct Args {
    /// Output folder for CSV and figures.
    #[arg(long, default_value = "results/s7")]
    out: PathBuf,
    /// Horizon `N`.
    #[arg(long, default_value_t = 9, value_parser = count(1, 1000))]
    horizon: usize,
    /// Gauss-Newton iterations per robot and step, at most.
    #[arg(long, default_value_t = 100, value_parser = count(1, 10_000))]
    max_iterations: usize,
    /// Also search the smallest horizon that meets (5.9) for each cell width (Table 5.3).
    #[arg(long)]
    horizon_table: bool,
}

const CELLS: [f64; 4] = [0.5, 1.0, 1.5, 2.0];
/// A coupling row counts as met within this depth (m): the QP's tolerance.
const ROW_TOLERANCE: f64 = 1e-6;
/// Table 5.2: iterations and communication reduction in percent.
const THESIS_TABLE_5_2: [(usize, f64); 4] = [(40, 72.4), (40, 80.0), (47, 80.0), (51, 85.0)];
/// Table 5.3: the smallest horizon meeting (5.9).
const THESIS_TABLE_5_3: [usize; 4] = [7, 7, 9, 9];

/// What a run that did not meet (5.9) ended in, for the printout.
fn outcome(r: &S7Result, tolerance: f64) -> String {
    match (r.reached, r.deadlocked_at) {
        (true, _) => String::new(),
        (false, Some(n)) => format!("  deadlock: robots {} stand still from n = {n}", far_robots(r, tolerance)),
        (false, None) => "  (5.9) not met".into(),
    }
}

/// The robots (numbered from 1) not within `tolerance` of their references at the end.
fn far_robots(r: &S7Result, tolerance: f64) -> String {
    let far: Vec<String> = r.final_errors().iter().enumerate().filter(|(_, &e)| e > tolerance).map(|(i, _)| (i + 1).to_string()).collect();
    far.join(", ")
}

/// `l_i(n)` of each robot (Fig. 5.6 right).
fn per_robot_costs(r: &S7Result) -> Vec<Series> {
    (0..ROBOTS)
        .map(|i| Series {
            label: format!("robot {}", i + 1),
            points: r.stage_costs.iter().enumerate().map(|(n, c)| (n as f64, c[i])).collect(),
        })
        .collect()
}

fn write_run(path: &Path, r: &S7Result) -> Result<(), Box<dyn Error>> {
    let mut header = vec!["n".to_string()];
    for i in 1..=ROBOTS {
        for v in ["x", "y", "theta", "v", "w", "l"] {
            header.push(format!("{v}{i}"));
        }
    }
    header.push("tuples".into());
    let rows = (0..r.states.len()).map(|n| {
        let mut row = vec![n as f64];
        for i in 0..ROBOTS {
            row.extend_from_slice(&r.states[n][i]);
            row.extend_from_slice(r.controls.get(n).map(|u| &u[i][..]).unwrap_or(&[f64::NAN; 2]));
            row.push(r.stage_costs.get(n).map_or(f64::NAN, |c| c[i]));
        }
        row.push(r.tuples_per_step.get(n).map_or(f64::NAN, |&t| t as f64));
        row
    });
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    write_csv(path, &header, rows)
}

/// Fig. 5.5: the trajectories up to step `n` and the predictions made at `n`.
fn snapshot(path: &Path, r: &S7Result, n: usize, cell: f64) -> Result<(), Box<dyn Error>> {
    let n = n.min(r.predictions.len().saturating_sub(1));
    let mut series = Vec::new();
    for i in 0..ROBOTS {
        series.push(Series { label: format!("robot {}", i + 1), points: r.states[..=n].iter().map(|x| (x[i][0], x[i][1])).collect() });
    }
    for i in 0..ROBOTS {
        let pred = r.predictions.get(n).map(|p| p[i].iter().map(|q| (q[0], q[1])).collect()).unwrap_or_default();
        series.push(Series { label: format!("prediction {}", i + 1), points: pred });
    }
    line_plot(path, &format!("c = {cell}, n = {n} (Fig. 5.5)"), "x", "y", &series, Scale::Equal)
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    println!(
        "S7: P = 4 unicycles, Euler model (5.1), delta = 0.5, N = {}, quartic cost (5.4), d_min = {D_MIN}, fixed priority order 1-2-3-4",
        args.horizon
    );
    println!("each robot: its own GridRobot solver (hard squircle rows on the others' cells, as stage parameters), SQP on the exact Hessian (convexified where needed) with a filter line search to KKT 1e-8 ({} iterations at most); where it fails, the same OCP with the rows relaxed by an exact penalty; a converged plan that stands far from the target is compared with the OCP solved from 4 detour guesses, and the cheapest is applied", args.max_iterations);
    println!(
        "\n{:>5} {:>5} {:>8} {:>8} {:>8} {:>8} {:>10} {:>10} {:>9} {:>9} {:>8} {:>8} {:>8} {:>8}",
        "c",
        "n_#",
        "(thesis)",
        "K diff",
        "K full",
        "less %",
        "(thesis %)",
        "M",
        "min dist",
        "row viol",
        "relaxed",
        "infeas",
        "not conv",
        "detours"
    );
    let bar = progress(CELLS.len() as u64 * 2, "S7 runs");
    let (mut k_diff, mut k_full, mut m_series, mut mp_series) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut all_ok, mut collision_free) = (true, true);
    let mut c2 = None;
    let mut report = Fragment {
        title: "Chapter 5 (S7): occupancy-grid distributed MPC".into(),
        command: "cargo run --release -p generated-examples --bin s7 -- --horizon-table".into(),
        ..Fragment::default()
    };
    let (mut worst_row, mut worst_inside, mut relaxed, mut infeasible, mut not_converged, mut rises) =
        (0.0f64, 0.0f64, 0, 0, 0, Vec::new());
    let mut robot_steps = 0;
    let (mut worst_relaxed, mut per_robot_figures) = (0.0f64, Vec::new());
    let mut rises_before_deadlock = false;
    for (ci, &cell) in CELLS.iter().enumerate() {
        let mut c = S7Config::new(cell);
        c.horizon = args.horizon;
        c.max_iterations = args.max_iterations;
        let diff = run(&c)?;
        bar.inc(1);
        c.differential = false;
        let full = run(&c)?;
        bar.inc(1);
        // Differential updates are lossless: both schemes must give the same loop.
        if diff.states != full.states {
            return Err(format!("c = {cell}: the differential and full schemes gave different closed loops").into());
        }
        let reduction = 100.0 * (1.0 - diff.communication() as f64 / full.communication() as f64);
        let (thesis_n, thesis_red) = THESIS_TABLE_5_2[ci];
        collision_free &= diff.min_pair_distance() >= D_MIN;
        all_ok &= diff.reached && collision_free;
        bar.suspend(|| {
            println!(
                "{:>5} {:>5} {:>8} {:>8} {:>8} {:>8.1} {:>10.1} {:>10.4e} {:>9.3} {:>9.1e} {:>8} {:>8} {:>8} {:>8}{}",
                cell,
                diff.iterations(),
                thesis_n,
                diff.communication(),
                full.communication(),
                reduction,
                thesis_red,
                diff.accumulated_cost(),
                diff.min_pair_distance(),
                diff.worst_row_violation,
                diff.relaxed_steps,
                diff.infeasible_steps,
                diff.not_converged(),
                diff.detour_steps,
                outcome(&diff, c.tolerance)
            )
        });
        let same = diff.reached && diff.iterations() == thesis_n && (reduction - thesis_red).abs() <= 1.0;
        let why = match diff.deadlocked_at {
            _ if same => String::new(),
            Some(n) => {
                let stalled: usize = diff.not_converged_at[n..].iter().sum();
                let standing = diff.not_converged_at.len() - n;
                let solver = if stalled == 0 {
                    "every one converged: each standing plan is a KKT point of its robot's OCP".to_string()
                } else {
                    format!("{stalled} of them ended short of KKT 1e-8 after {} SQP iterations", args.max_iterations)
                };
                format!(
                    "deadlock: robots {} stand still from n = {n} (the run stops there), against the hard rows around the others' cells; of the {} robot-steps from there, {solver}, so no robot finds its way around within N = {}; robot-steps on the relaxed OCP: {}",
                    far_robots(&diff, c.tolerance),
                    standing * ROBOTS,
                    args.horizon,
                    diff.relaxed_steps
                )
            }
            None => format!(
                "n_# off by {}, the saving by {:.1} points; the loop follows the local solutions our SQP finds ({} robot-steps on the relaxed OCP)",
                diff.iterations().abs_diff(thesis_n),
                (reduction - thesis_red).abs(),
                diff.relaxed_steps
            ),
        };
        report.rows.push(row(
            format!("Table 5.2, c = {cell}: iterations n_#, communication saved by differential updates"),
            format!("{thesis_n}, {thesis_red} %"),
            if diff.reached {
                format!("{}, {reduction:.1} %", diff.iterations())
            } else {
                format!("not reached ({reduction:.1} % until the stop)")
            },
            if same {
                Verdict::Reproduced
            } else if diff.reached {
                Verdict::Differs
            } else {
                Verdict::NotReproduced
            },
            why,
        ));
        worst_row = worst_row.max(diff.worst_row_violation);
        worst_relaxed = worst_relaxed.max(diff.worst_relaxed_violation);
        per_robot_figures.push((cell, per_robot_costs(&diff)));
        robot_steps += diff.iterations() * ROBOTS;
        worst_inside = worst_inside.max(diff.worst_squircle_violation(cell));
        relaxed += diff.relaxed_steps;
        infeasible += diff.infeasible_steps;
        not_converged += diff.not_converged();
        let summed = diff.summed_stage_costs();
        if let Some(n) = summed.windows(2).position(|w| w[1] > w[0] * (1.0 + 1e-9)) {
            // The robot whose own cost rose most there.
            let (robot, up) = (0..ROBOTS)
                .map(|i| (i, diff.stage_costs[n + 1][i] - diff.stage_costs[n][i]))
                .fold((0, f64::NEG_INFINITY), |best, c| if c.1 > best.1 { c } else { best });
            let when = match diff.deadlocked_at {
                Some(d) if n + 1 >= d => format!(", after the deadlock began at n = {d}"),
                _ => {
                    rises_before_deadlock = true;
                    String::new()
                }
            };
            rises.push(format!("c = {cell} at n = {} (robot {}'s l_i up by {up:.1e}{when})", n + 1, robot + 1));
        }
        write_run(&args.out.join(format!("c{cell}.csv")), &diff)?;
        k_diff.push((cell, diff.communication() as f64));
        k_full.push((cell, full.communication() as f64));
        m_series.push((cell, diff.accumulated_cost()));
        mp_series.push(Series {
            label: format!("c = {cell}"),
            points: diff.summed_stage_costs().iter().enumerate().map(|(n, &v)| (n as f64, v)).collect(),
        });
        if cell == 2.0 {
            c2 = Some(diff);
        }
    }
    bar.finish_and_clear();
    println!("\nK: tuples broadcast in the loop (5.10), without the initial broadcast (4 x (N+1)); min dist: closest pair of robots (d_min = {D_MIN})");
    println!("row viol: how far (m) a robot came inside a squircle it was given, at the state it reached (0 = never); relaxed: robot-steps that applied the relaxed OCP's plan, of them infeas: the hard QP was infeasible; not conv: applied plans short of the tolerance; detours: robot-steps that applied a plan solved from a detour guess");
    println!(
        "{}",
        if all_ok {
            "every run: all robots within 0.01 of their references, no pair closer than d_min"
        } else {
            "NOT every run met (5.9) without collision"
        }
    );

    let held = collision_free && worst_row <= ROW_TOLERANCE && relaxed == 0 && not_converged == 0;
    report.rows.push(row(
        "hard squircle coupling constraints: each robot stays outside the squircles around the cells it received, every step converged",
        "hard constraints, feasible",
        format!(
            "hard rows met by every plan of the hard OCP (worst {worst_row:.1e} m); {relaxed} of {robot_steps} robot-steps fell back to the relaxed OCP ({infeasible} with an infeasible hard QP), inside by up to {worst_relaxed:.3} m; {not_converged} applied plans short of KKT 1e-8; closest pair at least d_min: {}",
            if collision_free { "yes" } else { "no" }
        ),
        if held { Verdict::Reproduced } else { Verdict::Differs },
        if held {
            String::new()
        } else {
            format!(
                "a robot deep inside a squircle around another's newer cell cannot leave it in one step (0.5 m), so its hard OCP has no solution and the relaxed one stands in{}; the squircle around another robot's actual cell at the same step, which the scheme does not promise for a robot that solved before it, was entered by up to {worst_inside:.3} m",
                if not_converged > 0 {
                    "; a plan short of the tolerance is always the relaxed OCP's (the hard OCP's plan is taken only converged), whose exact penalty (1e4) on a row with concave curvature leaves its SQP with strongly indefinite Hessians where a robot is inside a squircle"
                } else {
                    ""
                }
            )
        },
    ));
    report.rows.push(row(
        "Fig. 5.6 left: the summed cost M_P(n) decreases along the loop",
        "decreasing for every c",
        if rises.is_empty() { "decreasing for every c".to_string() } else { format!("first rise: {}", rises.join(", ")) },
        if rises.is_empty() { Verdict::Reproduced } else { Verdict::Differs },
        if rises.is_empty() {
            ""
        } else if !rises_before_deadlock {
            "M_P decreases in every run while the robots move; the only rises come after a deadlock began, where the stalled robots' plans creep by amounts near the solver's tolerance"
        } else {
            "a robot that turns or detours around another's cell raises its own l_i more than the others' fall; nothing in the scheme makes M_P monotone (the thesis leaves stability of the distributed loop open, Section 5.3), so the rise is a property of the local solutions taken, not an error"
        },
    ));
    for (caption, file) in [
        ("Fig. 5.4 left: communication against cell width", "fig5_4_communication.svg"),
        ("Fig. 5.4 right: accumulated cost against cell width", "fig5_4_cost.svg"),
        ("Fig. 5.6 left: M_P(n)", "fig5_6_summed_costs.svg"),
        ("Fig. 5.5: the grid at n = 10, c = 2", "fig5_5_snapshot_n10.svg"),
    ] {
        report.figures.push((caption.into(), file.into()));
    }
    for &cell in &CELLS {
        report.figures.push((format!("Fig. 5.6 right: l_i(n) per robot, c = {cell}"), format!("fig5_6_robot_costs_c{cell}.svg")));
    }
    line_plot(
        &args.out.join("fig5_4_communication.svg"),
        "Communication K against cell width (Fig. 5.4 left)",
        "c",
        "K",
        &[Series { label: "differential".into(), points: k_diff }, Series { label: "full".into(), points: k_full }],
        Scale::Linear,
    )?;
    line_plot(
        &args.out.join("fig5_4_cost.svg"),
        "Accumulated cost M against cell width (Fig. 5.4 right)",
        "c",
        "M",
        &[Series { label: "M".into(), points: m_series }],
        Scale::Linear,
    )?;
    line_plot(
        &args.out.join("fig5_6_summed_costs.svg"),
        "M_P(n) for each cell width (Fig. 5.6 left)",
        "n",
        "M_P",
        &mp_series,
        Scale::LogY,
    )?;
    for (cell, series) in &per_robot_figures {
        line_plot(
            &args.out.join(format!("fig5_6_robot_costs_c{cell}.svg")),
            &format!("l_i(n) per robot, c = {cell} (Fig. 5.6 right)"),
            "n",
            "l_i",
            series,
            Scale::LogY,
        )?;
    }
    if let Some(r) = &c2 {
        for n in [1, 10, 20, r.iterations()] {
            snapshot(&args.out.join(format!("fig5_5_snapshot_n{n}.svg")), r, n, 2.0)?;
        }
    }

    if args.horizon_table {
        println!(
            "\nTable 5.3: the smallest N in 3..=12 meeting (5.9) within 200 steps (thesis in brackets); runs with N up to 12 are listed"
        );
        let bar = progress(CELLS.len() as u64 * 10, "S7 horizon search");
        let mut lines = Vec::new();
        let (mut ours, mut thesis) = (Vec::new(), Vec::new());
        // Whether every horizon from the smallest that reaches up to 12 reaches too.
        let mut monotone = true;
        for (ci, &cell) in CELLS.iter().enumerate() {
            let mut pattern = String::new();
            let mut smallest = None;
            for horizon in 3..=12 {
                let mut c = S7Config::new(cell);
                c.horizon = horizon;
                c.max_iterations = args.max_iterations;
                let r = run(&c)?;
                bar.inc(1);
                if r.reached && smallest.is_none() {
                    smallest = Some((horizon, r.iterations()));
                }
                monotone &= r.reached || smallest.is_none();
                pattern.push_str(&format!(
                    " N={horizon}:{}",
                    if r.reached {
                        r.iterations().to_string()
                    } else if r.deadlocked_at.is_some() {
                        "d".into()
                    } else {
                        "-".into()
                    }
                ));
            }
            let (n, it) = smallest.map_or(("none".to_string(), "-".to_string()), |(n, it)| (n.to_string(), it.to_string()));
            ours.push(n.clone());
            thesis.push(THESIS_TABLE_5_3[ci].to_string());
            lines.push(format!("  c = {cell}: N = {n} ({}), n_# = {it};  n_# by N:{pattern}", THESIS_TABLE_5_3[ci]));
        }
        bar.finish_and_clear();
        for l in &lines {
            println!("{l}");
        }
        let same = ours == thesis;
        let patterns: Vec<String> = lines.iter().map(|l| l.trim().to_string()).collect();
        report.rows.push(row(
            "Table 5.3: smallest N meeting (5.9), c = 0.5 / 1 / 1.5 / 2",
            thesis.join(" / "),
            ours.join(" / "),
            if same { Verdict::Reproduced } else { Verdict::NotReproduced },
            if same {
                String::new()
            } else {
                format!(
                    "the smallest N in 3..=12 whose run meets (5.9) within 200 steps, the thesis's method; {}; the failures are deadlocks (d) or runs out of steps (-): {}",
                    if monotone {
                        "every longer horizon reaches too: at horizons shorter than the thesis's our robots find passing plans (a robot whose plan stands also tries detour guesses), which the thesis's runs evidently did not"
                    } else {
                        "success is not monotone in N"
                    },
                    patterns.join("; ")
                )
            },
        ));
    }
    report.write(&args.out)?;
    println!("\nCSV and SVG figures in {}", args.out.display());
    Ok(())
}
