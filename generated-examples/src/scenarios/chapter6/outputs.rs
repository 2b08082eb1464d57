//! What a run prints and writes: the tables of Table 6.3's shape and the
//! accuracy table, and CSV and SVG figures of every trajectory.

use super::summary::{Sample, Summary};
use crate::report::plot::{line_plot, line_plot_3d, line_plot_styled, Line, Scale, Series, Series3, Shading, Style};
use crate::report::write_csv;
use ocp_runtime::wrap_angle;
use std::error::Error;
use std::path::Path;

fn ms(s: f64) -> f64 {
    1e3 * s
}

/// Prints the timing table in the shape of Table 6.3 and the accuracy table.
pub fn print_tables(name: &str, s: &Summary) {
    println!(
        "\nTiming per step ({name}, N_C = {}, N_E = {}, delta = {} s; this machine, not the thesis's 2.5 GHz PC):",
        s.horizon, s.window, s.delta
    );
    println!("{:<26} {:>10} {:>10}", "", "mean [ms]", "max [ms]");
    for (i, t) in s.mhe_time.iter().enumerate() {
        println!("{:<26} {:>10.3} {:>10.3}", format!("MHE robot {}", i + 1), ms(t.mean), ms(t.max));
    }
    println!("{:<26} {:>10.3} {:>10.3}", "MPC preparation", ms(s.mpc_preparation.mean), ms(s.mpc_preparation.max));
    println!("{:<26} {:>10.3} {:>10.3}", "MPC feedback", ms(s.mpc_feedback.mean), ms(s.mpc_feedback.max));
    println!("{:<26} {:>10.1} {:>10.0}", "  QP iterations", s.qp_iterations.mean, s.qp_iterations.max);
    println!("{:<26} {:>10.3} {:>10.3}", "MPC total", ms(s.mpc_total.mean), ms(s.mpc_total.max));
    println!("{:<26} {:>10.3} {:>10.3}", "total (all MHEs + MPC)", ms(s.total.mean), ms(s.total.max));
    println!(
        "  {:.2}% of the {:.0} ms period used on average, {:.1}% at worst; {} deadline overruns",
        100.0 * s.total.mean / s.delta,
        1e3 * s.delta,
        100.0 * s.total.max / s.delta,
        s.deadline_overruns
    );
    if let Some(l) = &s.measurement_to_control {
        println!("advanced-step split (from the second step):");
        for (i, t) in s.mhe_finish_time.iter().enumerate() {
            println!("{:<26} {:>10.4} {:>10.4}", format!("  measurement to estimate {}", i + 1), ms(t.mean), ms(t.max));
        }
        println!("{:<26} {:>10.4} {:>10.4}", "  measurements to control", ms(l.mean), ms(l.max));
    }
    println!("\nAccuracy (estimation after the first second; tracking over the second half):");
    println!("{:<8} {:>16} {:>16} {:>16} {:>16}", "robot", "est RMSE m|rad", "est worst m|rad", "track RMSE m|rad", "track worst m|rad");
    for i in 0..s.robots {
        println!(
            "{:<8} {:>7.3} | {:>6.3} {:>7.3} | {:>6.3} {:>7.3} | {:>6.3} {:>7.3} | {:>6.3}",
            i + 1,
            s.est_rmse[i].0,
            s.est_rmse[i].1,
            s.est_worst[i].0,
            s.est_worst[i].1,
            s.track_rmse[i].0,
            s.track_rmse[i].1,
            s.track_worst[i].0,
            s.track_worst[i].1
        );
    }
    if s.robots > 1 {
        println!("min pairwise distance      {:.3} m (limit 2 rc = {:.3} m)", s.min_pair_distance, s.pair_limit);
    }
    println!("min distance to observer   {:.3} m (limit rc + rp = {:.3} m)", s.min_observer_distance, s.observer_limit);
    println!("  (true states; the MPC keeps its estimates a margin of {:.2} m further apart)", s.margin);
    println!("worst control bound violation {:.2e}", s.worst_control_violation.max(0.0));
    println!("steps with a softened collision constraint: {}", s.softened_steps);
    if s.restarts + s.blind_robot_steps > 0 {
        println!(
            "measurement gaps longer than the MHE window: {} robot-steps driven blind on the reference's speeds, {} estimator restarts",
            s.blind_robot_steps, s.restarts
        );
    }
    if s.lost_measurements + s.lost_odometry + s.outliers > 0 {
        println!(
            "faults: {} measurements and {} odometry packets lost, {} outliers; EKF beside the MHE: RMSE {}",
            s.lost_measurements,
            s.lost_odometry,
            s.outliers,
            s.ekf_rmse.iter().map(|e| format!("{:.3} m|{:.3} rad", e.0, e.1)).collect::<Vec<_>>().join(", ")
        );
    }
    if s.qp_failures.is_empty() {
        println!("QP failures: none");
    } else {
        println!("QP failures (step, status; the loop went on with the shifted previous plan):");
        for (step, st) in &s.qp_failures {
            println!("  step {step}: {st:?}");
        }
    }
}

/// Writes every trajectory as CSV and the figures in the manner of Fig. 6.3-6.9 into `out`.
pub fn write_outputs(out: &Path, samples: &[Sample], s: &Summary, aerial: bool) -> Result<(), Box<dyn Error>> {
    let m = s.robots;
    let mut header = vec!["t".to_string()];
    for i in 1..=m {
        for what in ["true", "est", "std", "ref"] {
            for c in ["x", "y", "z", "theta"] {
                header.push(format!("r{i}_{what}_{c}"));
            }
        }
        for c in ["vx", "vz", "wz"] {
            header.push(format!("r{i}_{c}"));
        }
        header.push(format!("r{i}_mhe_s"));
    }
    header.extend(["mpc_preparation_s", "mpc_feedback_s", "max_slack"].map(String::from));
    let rows = samples.iter().map(|smp| {
        let mut r = vec![smp.t];
        for i in 0..m {
            for v in [&smp.truth[i], &smp.estimate[i], &smp.estimate_std[i], &smp.reference[i]] {
                r.extend_from_slice(v);
            }
            r.extend_from_slice(&smp.control[i]);
            r.push(smp.mhe_seconds[i]);
        }
        r.extend([smp.mpc_preparation, smp.mpc_feedback, smp.max_slack]);
        r
    });
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    write_csv(&out.join("trajectories.csv"), &h, rows)?;

    let series = |label: String, f: &dyn Fn(&Sample) -> (f64, f64)| Series { label, points: samples.iter().map(f).collect() };
    // Each robot in its own colour: the truth solid, the estimate thin, the
    // reference dashed; the observer, at the origin of the relative frame,
    // a mark in the next colour.
    let style = |colour: usize, line: Line| Style { colour, line };
    let mut top = Vec::new();
    let mut top_styles = Vec::new();
    for i in 0..m {
        top.push(series(format!("robot {} true", i + 1), &|s| (s.truth[i][0], s.truth[i][1])));
        top.push(series(format!("robot {} estimate", i + 1), &|s| (s.estimate[i][0], s.estimate[i][1])));
        top.push(series(format!("robot {} reference", i + 1), &|s| (s.reference[i][0], s.reference[i][1])));
        top_styles.extend([style(i, Line::Solid), style(i, Line::Thin), style(i, Line::Dashed)]);
    }
    top.push(Series { label: "observer".into(), points: vec![(0.0, 0.0)] });
    top_styles.push(style(m, Line::Points));
    let labels = ("Relative trajectories, top view (Fig. 6.3 / 6.7)", "x [m]", "y [m]");
    line_plot_styled(&out.join("trajectories_top.svg"), labels, &top, &top_styles, Scale::Equal, None)?;
    if aerial {
        let mut space = Vec::new();
        let mut space_styles = Vec::new();
        let path = |label: String, f: &dyn Fn(&Sample) -> [f64; 4]| Series3 {
            label,
            points: samples.iter().map(f).map(|p| (p[0], p[1], p[2])).collect(),
        };
        for i in 0..m {
            space.push(path(format!("robot {} true", i + 1), &|s| s.truth[i]));
            space.push(path(format!("robot {} reference", i + 1), &|s| s.reference[i]));
            space_styles.extend([style(i, Line::Solid), style(i, Line::Dashed)]);
        }
        space.push(Series3 { label: "observer".into(), points: vec![(0.0, 0.0, 0.0)] });
        space_styles.push(style(m, Line::Points));
        line_plot_3d(&out.join("trajectories_3d.svg"), "Relative trajectories in space (Fig. 6.3)", &space, &space_styles)?;
        let mut side = Vec::new();
        let mut side_styles = Vec::new();
        for i in 0..m {
            side.push(series(format!("robot {} true z", i + 1), &|s| (s.t, s.truth[i][2])));
            side.push(series(format!("robot {} reference z", i + 1), &|s| (s.t, s.reference[i][2])));
            side_styles.extend([style(i, Line::Solid), style(i, Line::Dashed)]);
        }
        let labels = ("Altitude against time (side view)", "t [s]", "z [m]");
        line_plot_styled(&out.join("trajectories_side.svg"), labels, &side, &side_styles, Scale::Linear, None)?;
    }
    // Estimation errors of robot 1 with 3-sigma bounds (Fig. 6.5).
    let comps: &[(usize, &str, &str)] = if aerial {
        &[(0, "x", "m"), (1, "y", "m"), (2, "z", "m"), (3, "theta", "rad")]
    } else {
        &[(0, "x", "m"), (1, "y", "m"), (3, "theta", "rad")]
    };
    for &(c, name, unit) in comps {
        let err = series(format!("error in {name}"), &|s| (s.t, s.estimate[0][c] - s.truth[0][c]));
        let up = series("+3 sigma".into(), &|s| (s.t, 3.0 * s.estimate_std[0][c]));
        let down = series("-3 sigma".into(), &|s| (s.t, -3.0 * s.estimate_std[0][c]));
        line_plot(
            &out.join(format!("estimation_error_robot1_{name}.svg")),
            &format!("Robot 1: estimation error in {name} and its 3-sigma bounds (Fig. 6.5)"),
            "t [s]",
            &format!("error in {name} [{unit}]"),
            &[err, up, down],
            Scale::Linear,
        )?;
    }
    // Tracking errors, position and orientation (Fig. 6.4 / 6.8).
    let mut track = Vec::new();
    let mut track_theta = Vec::new();
    for i in 0..m {
        track.push(series(format!("robot {}", i + 1), &|s| {
            let d = (0..3).map(|k| (s.truth[i][k] - s.reference[i][k]).powi(2)).sum::<f64>().sqrt();
            (s.t, d)
        }));
        track_theta.push(series(format!("robot {}", i + 1), &|s| (s.t, wrap_angle(s.truth[i][3] - s.reference[i][3]))));
    }
    let acting = collision_periods(samples);
    let robots: Vec<Style> = (0..m).map(Style::solid).collect();
    for (file, what, curves) in [
        ("tracking_error.svg", ("Position tracking error", "t [s]", "||p - p_ref|| [m]"), &track),
        ("tracking_error_orientation.svg", ("Orientation tracking error", "t [s]", "theta - theta_ref [rad]"), &track_theta),
    ] {
        let shading = Some(Shading { label: "collision avoidance acting", intervals: &acting });
        line_plot_styled(&out.join(file), what, curves, &robots, Scale::Linear, shading)?;
    }
    // Controls with their references and limits (Fig. 6.6 / 6.9).
    let controls: &[(usize, &str, &str, f64, f64)] = if aerial {
        &[(0, "vx", "m/s", -0.25, 0.6), (1, "vz", "m/s", -0.25, 0.6), (2, "wz", "rad/s", -0.7, 0.7)]
    } else {
        &[(0, "vx", "m/s", -0.25, 0.6), (2, "wz", "rad/s", -0.7, 0.7)]
    };
    for &(c, name, unit, lo, hi) in controls {
        let (mut v, mut styles) = (Vec::new(), Vec::new());
        for i in 0..m {
            v.push(series(format!("robot {}", i + 1), &|s| (s.t, s.control[i][c])));
            v.push(series(format!("robot {} reference", i + 1), &|s| (s.t, s.reference_speeds[i][c])));
            styles.extend([style(i, Line::Solid), style(i, Line::Dashed)]);
        }
        v.push(series("lower limit".into(), &|s| (s.t, lo)));
        v.push(series("upper limit".into(), &|s| (s.t, hi)));
        styles.extend([style(m, Line::Thin), style(m, Line::Thin)]);
        let title = format!("Control {name}, its reference and its limits");
        line_plot_styled(
            &out.join(format!("control_{name}.svg")),
            (&title, "t [s]", &format!("{name} [{unit}]")),
            &v,
            &styles,
            Scale::Linear,
            None,
        )?;
    }
    Ok(())
}

/// The periods, from sample to next sample, in which collision avoidance
/// was acting: a collision row of the plan at its bound, or softened.
fn collision_periods(samples: &[Sample]) -> Vec<(f64, f64)> {
    let mut periods: Vec<(f64, f64)> = Vec::new();
    for (k, s) in samples.iter().enumerate().filter(|(_, s)| s.collision_active || s.max_slack > 1e-6) {
        let end = samples.get(k + 1).map_or(s.t, |next| next.t);
        match periods.last_mut() {
            Some(last) if last.1 >= s.t => last.1 = end,
            _ => periods.push((s.t, end)),
        }
    }
    periods
}
