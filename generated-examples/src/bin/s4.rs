//! S4 (Section 6.5.1): MHE against EKF over Table 6.1's noise cases.
//! Prints the averages next to the thesis's findings, writes CSV and the
//! figures of Fig. 6.2.

use clap::Parser;
use generated_examples::cli::{count, positive_up_to};
use generated_examples::report::plot::{bar_chart, line_plot, Scale, Series};
use generated_examples::report::reproduction::{row, Fragment, Verdict};
use generated_examples::report::{progress, write_csv};
use generated_examples::scenarios::s4::{run_case, CaseResult, MheRegion};
use std::error::Error;
use std::path::PathBuf;

#[derive(Parser)]
#[command(about = "S4: MHE vs EKF for relative localization (thesis Sec. 6.5.1, Fig. 6.2)")]
struct Args {
    /// Monte-Carlo runs per noise case (3 robots each).
    #[arg(long, default_value_t = 15, value_parser = count(1, 10_000))]
    runs: usize,
    /// Seconds per run (at 10 Hz).
    #[arg(long, default_value_t = 60.0, value_parser = positive_up_to(1e6))]
    seconds: f64,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 2016)]
    seed: u64,
    /// Bound the MHE's states to X of (6.12), which the robots leave,
    /// instead of a region they stay in.
    #[arg(long)]
    thesis_bounds: bool,
    /// Output folder.
    #[arg(long, default_value = "results/s4")]
    out: PathBuf,
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let steps = (args.seconds / 0.1).round() as usize;
    let region = if args.thesis_bounds { MheRegion::Thesis } else { MheRegion::Wide };
    println!(
        "S4: {} runs x 3 robots per noise case, {} s at 10 Hz, N_E = 30, seed {}; MHE estimates 6 inputs (vy, vyo dropped)",
        args.runs, args.seconds, args.seed
    );
    println!("Robots start at S1's true positions, each run at random orientations; the MHE takes up to 10 Gauss-Newton");
    println!(
        "iterations (KKT 1e-4), its states bounded to {}.",
        match region {
            MheRegion::Thesis => "X of (6.12) (--thesis-bounds)",
            MheRegion::Wide => "x, y in [-50, 50] (X of (6.12) with --thesis-bounds: the flights leave it)",
        }
    );
    let bar = progress((3 * args.runs) as u64, "S4 Monte-Carlo runs");
    let mut results = Vec::new();
    for case in 1..=3 {
        results.push(run_case(case, args.runs, steps, args.seed, region, || bar.inc(1))?);
    }
    bar.finish_and_clear();
    println!("\nRMSE averaged over the run. EKF: tuned as the MHE (the thesis's comparison); in brackets with the true variances.");
    println!("4 starts: the MHE started from four orientations, the best kept once its window is full (MultiStart).");
    println!(
        "{:<5} {:>9} {:>9} {:>20} {:>10} {:>10} {:>22} {:>16} {:>8}",
        "case", "MHE pos", "4 starts", "EKF pos", "MHE ang", "4 starts", "EKF ang", "MHE ms mean/max", "QP fail"
    );
    for r in &results {
        let a = r.averages();
        println!(
            "{:<5} {:>7.4} m {:>7.4} m {:>8.4} m ({:.4} m) {:>6.4} rad {:>6.4} rad {:>7.4} rad ({:.4} rad) {:>8.3}/{:>7.3} {:>8}",
            r.case,
            a[0],
            a[6],
            a[2],
            a[4],
            a[1],
            a[7],
            a[3],
            a[5],
            1e3 * r.mhe_time_mean,
            1e3 * r.mhe_time_max,
            r.mhe_failures
        );
    }
    println!("\nThe start-up: RMSE over the first 5 s, MHE / 4 starts / EKF; and the first step from which the EKF's RMSE");
    println!("(10-step mean) stays within 10% of the MHE's, and of the 4-start MHE's (thesis: ~30 for position, ~45 for orientation).");
    println!(
        "{:<5} {:>24} {:>24} {:>18} {:>22}",
        "case", "first 5 s pos [m]", "first 5 s ang [rad]", "EKF at: pos, ang", "vs 4 starts: pos, ang"
    );
    for r in &results {
        let (e, c) = (r.early(50), r.ekf_catch_up());
        println!(
            "{:<5} {:>8.3} /{:.3} /{:.3} {:>8.3} /{:.3} /{:.3} {:>12}, {:>3} {:>16}, {:>3}",
            r.case, e[0], e[1], e[2], e[3], e[4], e[5], c[0], c[1], c[2], c[3]
        );
    }
    for r in &results {
        let rows = (0..r.mhe_position.len()).map(|k| {
            vec![
                k as f64 * 0.1,
                r.mhe_position[k],
                r.ekf_position[k],
                r.ekf_true_position[k],
                r.mhe_orientation[k],
                r.ekf_orientation[k],
                r.ekf_true_orientation[k],
                r.multi_start_position[k],
                r.multi_start_orientation[k],
            ]
        });
        write_csv(
            &args.out.join(format!("rmse_case{}.csv", r.case)),
            &[
                "t",
                "mhe_position",
                "ekf_position",
                "ekf_true_position",
                "mhe_orientation",
                "ekf_orientation",
                "ekf_true_orientation",
                "multi_start_position",
                "multi_start_orientation",
            ],
            rows,
        )?;
        let curve = |v: &[f64]| v.iter().enumerate().map(|(k, &e)| (k as f64 * 0.1, e)).collect::<Vec<_>>();
        line_plot(
            &args.out.join(format!("fig6_2_position_case{}.svg", r.case)),
            &format!("Relative position RMSE, noise case {} (Fig. 6.2 top)", r.case),
            "t [s]",
            "RMSE [m]",
            &[
                Series { label: "MHE".into(), points: curve(&r.mhe_position) },
                Series { label: "MHE, 4 starts".into(), points: curve(&r.multi_start_position) },
                Series { label: "EKF (tuned as the MHE)".into(), points: curve(&r.ekf_position) },
                Series { label: "EKF (true variances)".into(), points: curve(&r.ekf_true_position) },
            ],
            Scale::LogY,
        )?;
        line_plot(
            &args.out.join(format!("fig6_2_orientation_case{}.svg", r.case)),
            &format!("Relative orientation RMSE, noise case {} (Fig. 6.2 top)", r.case),
            "t [s]",
            "RMSE [rad]",
            &[
                Series { label: "MHE".into(), points: curve(&r.mhe_orientation) },
                Series { label: "MHE, 4 starts".into(), points: curve(&r.multi_start_orientation) },
                Series { label: "EKF (tuned as the MHE)".into(), points: curve(&r.ekf_orientation) },
                Series { label: "EKF (true variances)".into(), points: curve(&r.ekf_true_orientation) },
            ],
            Scale::LogY,
        )?;
    }
    // Fig. 6.2 bottom: one group of bars per noise case.
    let avg = |i: usize| results.iter().map(|r| (r.case as f64, r.averages()[i])).collect::<Vec<_>>();
    let cases = ["case 1", "case 2", "case 3"];
    for (what, unit, mhe, ekf, multi) in [("position", "m", 0, 2, 6), ("orientation", "rad", 1, 3, 7)] {
        bar_chart(
            &args.out.join(format!("fig6_2_averages_{what}.svg")),
            &format!("Average relative {what} RMSE per noise case (Fig. 6.2 bottom)"),
            &format!("RMSE [{unit}]"),
            &cases,
            &[
                Series { label: "MHE".into(), points: avg(mhe) },
                Series { label: "MHE, 4 starts".into(), points: avg(multi) },
                Series { label: "EKF (tuned as the MHE)".into(), points: avg(ekf) },
            ],
        )?;
    }
    for r in &results {
        let (out, all) = r.outside_bounds;
        println!(
            "case {}: the true state is outside X of (6.12) in {out} of {all} robot-samples ({:.0}%)",
            r.case,
            100.0 * out as f64 / all as f64
        );
    }
    let lower = |mhe: usize| results.iter().all(|r| r.averages()[mhe] < r.averages()[2]);
    let yes = |b: bool| if b { "yes" } else { "no" };
    println!("\nThesis: MHE accurate from its first step; EKF needs ~30 (position) and ~45 (orientation) steps; MHE's position error lower in every case.");
    println!("Here: position RMSE lower than the EKF's in every case: MHE {}, 4 starts {}", yes(lower(0)), yes(lower(6)));
    report(&args, &results, lower(0), lower(6))?;
    println!("CSV and SVG figures, and REPORT.md, in {}", args.out.display());
    Ok(())
}

/// The thesis's three claims of Section 6.5.1, per noise case.
fn report(args: &Args, results: &[CaseResult], single_lower: bool, multi_lower: bool) -> Result<(), Box<dyn Error>> {
    let per_case = |f: &dyn Fn(&CaseResult) -> String| results.iter().map(f).collect::<Vec<_>>().join(" / ");
    let mut report = Fragment {
        title: "Section 6.5.1 (S4): MHE against EKF".into(),
        command: "cargo run --release -p generated-examples --bin s4".into(),
        ..Fragment::default()
    };
    report.rows.push(row(
        "MHE's position RMSE lower than the EKF's in every noise case (cases 1 / 2 / 3)",
        "yes",
        format!(
            "MHE {} m, 4 starts {} m, EKF {} m",
            per_case(&|r| format!("{:.3}", r.averages()[0])),
            per_case(&|r| format!("{:.3}", r.averages()[6])),
            per_case(&|r| format!("{:.3}", r.averages()[2]))
        ),
        if multi_lower { Verdict::Reproduced } else { Verdict::NotReproduced },
        format!(
            "lower in every case: single-start MHE {}, 4-start MHE {}",
            if single_lower { "yes" } else { "no" },
            if multi_lower { "yes" } else { "no" }
        ),
    ));
    report.rows.push(row(
        "MHE accurate from its first step: orientation RMSE over the first 5 s",
        "accurate from the first step",
        format!(
            "MHE {}, 4 starts {}, EKF {} rad",
            per_case(&|r| format!("{:.2}", r.early(50)[3])),
            per_case(&|r| format!("{:.2}", r.early(50)[4])),
            per_case(&|r| format!("{:.2}", r.early(50)[5]))
        ),
        Verdict::Differs,
        "with random initial headings, unknown to both, one MHE start guessed near pi off takes 10-30 s like the EKF; started from four headings (MultiStart) the MHE is accurate within its first second",
    ));
    report.rows.push(row(
        "Steps until the EKF's RMSE reaches the (4-start) MHE's: position, orientation",
        "~30, ~45",
        per_case(&|r| {
            let steps = r.mhe_position.len();
            let at = |k: usize| if k >= steps { "never".to_string() } else { k.to_string() };
            let c = r.ekf_catch_up();
            format!("{}, {}", at(c[2]), at(c[3]))
        }),
        Verdict::Differs,
        "first step from which the EKF's 10-step mean RMSE stays within 10 % of the 4-start MHE's (never: not within the 60 s run); the EKF, started from the same wrong headings, takes far longer than the thesis's, whose initial headings are not given",
    ));
    for (caption, file) in [
        ("Fig. 6.2 bottom: position RMSE per noise case", "fig6_2_averages_position.svg"),
        ("Fig. 6.2 bottom: orientation RMSE per noise case", "fig6_2_averages_orientation.svg"),
        ("Fig. 6.2 top: position RMSE, case 1", "fig6_2_position_case1.svg"),
        ("Fig. 6.2 top: orientation RMSE, case 1", "fig6_2_orientation_case1.svg"),
    ] {
        report.figures.push((caption.into(), file.into()));
    }
    report.write(&args.out)
}
