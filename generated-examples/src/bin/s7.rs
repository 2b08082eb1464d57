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
/// Table 5.2: iterations and communication reduction in percent.
const THESIS_TABLE_5_2: [(usize, f64); 4] = [(40, 72.4), (40, 80.0), (47, 80.0), (51, 85.0)];
/// Table 5.3: the smallest horizon meeting (5.9).
const THESIS_TABLE_5_3: [usize; 4] = [7, 7, 9, 9];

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
    println!("each robot: its own GridRobot solver, Gauss-Newton to KKT 1e-8 ({} iterations at most), squircle rows on the others' cells as stage parameters", args.max_iterations);
    println!(
        "\n{:>5} {:>5} {:>8} {:>8} {:>8} {:>8} {:>10} {:>10} {:>9} {:>11} {:>8} {:>8}",
        "c", "n_#", "(thesis)", "K diff", "K full", "less %", "(thesis %)", "M", "min dist", "in squircle", "QP fail", "not conv"
    );
    let bar = progress(CELLS.len() as u64 * 2, "S7 runs");
    let (mut k_diff, mut k_full, mut m_series, mut mp_series) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut all_ok = true;
    let mut c2 = None;
    let mut report = Fragment {
        title: "Chapter 5 (S7): occupancy-grid distributed MPC".into(),
        command: "cargo run --release -p generated-examples --bin s7 -- --horizon-table".into(),
        ..Fragment::default()
    };
    let (mut worst_inside, mut failures, mut not_converged, mut rises) = (0.0f64, 0, 0, Vec::new());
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
        all_ok &= diff.reached && diff.min_pair_distance() >= D_MIN;
        bar.suspend(|| {
            println!(
                "{:>5} {:>5} {:>8} {:>8} {:>8} {:>8.1} {:>10.1} {:>10.4e} {:>9.3} {:>11.3} {:>8} {:>8}{}",
                cell,
                diff.iterations(),
                thesis_n,
                diff.communication(),
                full.communication(),
                reduction,
                thesis_red,
                diff.accumulated_cost(),
                diff.min_pair_distance(),
                diff.worst_squircle_violation(cell),
                diff.qp_failures,
                diff.not_converged,
                if diff.reached { "" } else { "  (5.9) not met" }
            )
        });
        let same = diff.iterations() == thesis_n && (reduction - thesis_red).abs() <= 1.0;
        report.rows.push(row(
            format!("Table 5.2, c = {cell}: iterations n_#, communication saved by differential updates"),
            format!("{thesis_n}, {thesis_red} %"),
            format!("{}, {reduction:.1} %", diff.iterations()),
            if same { Verdict::Reproduced } else { Verdict::Differs },
            if same {
                String::new()
            } else {
                format!(
                    "n_# off by {}, the saving by {:.1} points; our coupling rows are soft where the thesis's are hard (next rows)",
                    diff.iterations().abs_diff(thesis_n),
                    (reduction - thesis_red).abs()
                )
            },
        ));
        worst_inside = worst_inside.max(diff.worst_squircle_violation(cell));
        failures += diff.qp_failures;
        not_converged += diff.not_converged;
        let summed = diff.summed_stage_costs();
        if let Some(n) = summed.windows(2).position(|w| w[1] > w[0] * (1.0 + 1e-9)) {
            rises.push(format!("c = {cell} at n = {}", n + 1));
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
    println!(
        "in squircle: how far (m) a robot came inside the squircle around another's occupied cell at the same step (soft rows; 0 = never)"
    );
    println!(
        "{}",
        if all_ok {
            "every run: all robots within 0.01 of their references, no pair closer than d_min"
        } else {
            "NOT every run met (5.9) without collision"
        }
    );

    report.rows.push(row(
        "hard squircle coupling constraints: no robot enters the squircle around another's cell",
        "hard constraints, feasible",
        format!("soft rows: inside by up to {worst_inside:.3} m; {failures} QP failures and {not_converged} robot-steps not converged over the four widths; closest pair at least d_min: {}", if all_ok { "yes" } else { "no" }),
        Verdict::NotReproduced,
        "our squircle rows are soft (an exact penalty); hard rows with a counted feasible fallback, as the thesis has them, are not built yet",
    ));
    report.rows.push(row(
        "Fig. 5.6 left: the summed cost M_P(n) decreases along the loop",
        "decreasing for every c",
        if rises.is_empty() { "decreasing for every c".to_string() } else { format!("first rise: {}", rises.join(", ")) },
        if rises.is_empty() { Verdict::Reproduced } else { Verdict::NotReproduced },
        if rises.is_empty() {
            ""
        } else {
            "not analysed yet; the soft coupling rows, which let a robot trade a penalty for progress, are the first suspect"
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
    if let Some(r) = &c2 {
        let per_robot: Vec<Series> = (0..ROBOTS)
            .map(|i| Series {
                label: format!("robot {}", i + 1),
                points: r.stage_costs.iter().enumerate().map(|(n, c)| (n as f64, c[i])).collect(),
            })
            .collect();
        line_plot(
            &args.out.join("fig5_6_robot_costs_c2.svg"),
            "l_i(n) per robot, c = 2 (Fig. 5.6 right)",
            "n",
            "l_i",
            &per_robot,
            Scale::LogY,
        )?;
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
                pattern.push_str(&format!(" N={horizon}:{}", if r.reached { r.iterations().to_string() } else { "-".into() }));
            }
            let (n, it) = smallest.map_or(("none".to_string(), "-".to_string()), |(n, it)| (n.to_string(), it.to_string()));
            ours.push(n.clone());
            thesis.push(THESIS_TABLE_5_3[ci].to_string());
            lines.push(format!("  c = {cell}: N = {n} ({}), n_# = {it};  n_# by N:{pattern}", THESIS_TABLE_5_3[ci]));
        }
        bar.finish_and_clear();
        for l in lines {
            println!("{l}");
        }
        let same = ours == thesis;
        report.rows.push(row(
            "Table 5.3: smallest N meeting (5.9), c = 0.5 / 1 / 1.5 / 2",
            thesis.join(" / "),
            ours.join(" / "),
            if same { Verdict::Reproduced } else { Verdict::NotReproduced },
            if same { "" } else { "the smallest N that reaches every target within 200 steps, with our soft coupling rows; success is not monotone in N (c = 1.5 succeeds at N = 3 and fails at N = 4, see the s7 printout), and the soft rows are the first suspect" },
        ));
    }
    report.write(&args.out)?;
    println!("\nCSV and SVG figures in {}", args.out.display());
    Ok(())
}
