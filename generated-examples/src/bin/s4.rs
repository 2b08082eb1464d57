//! S4 (Section 6.5.1): MHE against EKF over Table 6.1's noise cases.
//! Prints the averages next to the thesis's findings, writes CSV and the
//! figures of Fig. 6.2.

use clap::Parser;
use generated_examples::cli::{count, positive_up_to};
use generated_examples::report::plot::{line_plot, Scale, Series};
use generated_examples::report::{progress, write_csv};
use generated_examples::scenarios::s4::run_case;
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
    /// Output folder.
    #[arg(long, default_value = "results/s4")]
    out: PathBuf,
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let steps = (args.seconds / 0.1).round() as usize;
    println!(
        "S4: {} runs x 3 robots per noise case, {} s at 10 Hz, N_E = 30, seed {}; MHE estimates 6 inputs (vy, vyo dropped)",
        args.runs, args.seconds, args.seed
    );
    let bar = progress((3 * args.runs) as u64, "S4 Monte-Carlo runs");
    let mut results = Vec::new();
    for case in 1..=3 {
        results.push(run_case(case, args.runs, steps, args.seed, || bar.inc(1))?);
    }
    bar.finish_and_clear();
    println!("\nRMSE averaged over the run; EKF tuned as the MHE (the thesis's comparison), and in brackets with the true variances;");
    println!("'EKF at': first step from which the tuned-alike EKF's RMSE (10-step mean) stays within 10% of the MHE's;");
    println!("'first 5 s': the averages over the start-up, MHE / EKF.");
    println!(
        "{:<5} {:>10} {:>20} {:>11} {:>21} {:>10} {:>10} {:>22} {:>16} {:>8}",
        "case", "MHE pos", "EKF pos", "MHE ang", "EKF ang", "EKF pos at", "EKF ang at", "first 5 s pos | ang", "MHE ms mean/max", "QP fail"
    );
    for r in &results {
        let a = r.averages();
        let (p, o) = r.ekf_catch_up();
        let e = r.early(50);
        println!(
            "{:<5} {:>8.4} m {:>8.4} m ({:.4} m) {:>7.4} rad {:>7.4} rad ({:.4} rad) {:>10} {:>10} {:>5.3}/{:.3} | {:.3}/{:.3} {:>8.3}/{:>7.3} {:>8}",
            r.case,
            a[0],
            a[2],
            a[4],
            a[1],
            a[3],
            a[5],
            p,
            o,
            e[0],
            e[2],
            e[1],
            e[3],
            1e3 * r.mhe_time_mean,
            1e3 * r.mhe_time_max,
            r.mhe_failures
        );
        let rows = (0..r.mhe_position.len()).map(|k| {
            vec![
                k as f64 * 0.1,
                r.mhe_position[k],
                r.ekf_position[k],
                r.ekf_true_position[k],
                r.mhe_orientation[k],
                r.ekf_orientation[k],
                r.ekf_true_orientation[k],
            ]
        });
        write_csv(
            &args.out.join(format!("rmse_case{}.csv", r.case)),
            &["t", "mhe_position", "ekf_position", "ekf_true_position", "mhe_orientation", "ekf_orientation", "ekf_true_orientation"],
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
                Series { label: "EKF (tuned as the MHE)".into(), points: curve(&r.ekf_orientation) },
                Series { label: "EKF (true variances)".into(), points: curve(&r.ekf_true_orientation) },
            ],
            Scale::LogY,
        )?;
    }
    let avg = |i: usize| results.iter().map(|r| (r.case as f64, r.averages()[i])).collect::<Vec<_>>();
    line_plot(
        &args.out.join("fig6_2_averages.svg"),
        "Average RMSE per noise case (Fig. 6.2 bottom)",
        "noise case",
        "RMSE",
        &[
            Series { label: "MHE position [m]".into(), points: avg(0) },
            Series { label: "EKF position [m]".into(), points: avg(2) },
            Series { label: "MHE orientation [rad]".into(), points: avg(1) },
            Series { label: "EKF orientation [rad]".into(), points: avg(3) },
        ],
        Scale::LogY,
    )?;
    let lower = results.iter().all(|r| r.averages()[0] < r.averages()[2]);
    println!("\nThesis: MHE accurate from its first step; EKF needs ~30 (position) and ~45 (orientation) steps; MHE's position error lower in every case.");
    println!("Here: MHE's position RMSE lower in every case: {}", if lower { "yes" } else { "no" });
    println!("CSV and SVG figures in {}", args.out.display());
    Ok(())
}
