//! The Chapter 6 loop (Algorithm 6.1): MHE per observed robot and a
//! centralized MPC, on S1, S2 or S3. Prints timing in the shape of Table 6.3
//! and an accuracy table; writes CSV of every trajectory and figures in the
//! manner of Fig. 6.3-6.9.

use clap::{Parser, ValueEnum};
use generated_examples::cli::{nonnegative, probability};
use generated_examples::report::progress;
use generated_examples::scenarios::chapter6::{print_tables, report, run, write_outputs, Faults, LoopConfig, Scenario};
use std::error::Error;
use std::path::PathBuf;

#[derive(Clone, Copy, ValueEnum)]
enum ScenarioArg {
    S1,
    S2,
    S3,
}

/// The MPC's default safety margin (m), beyond the thesis's distances.
const DEFAULT_MARGIN: f64 = 0.1;

#[derive(Parser)]
#[command(about = "Chapter 6: MHE + centralized MPC for relative localization and tracking (thesis Alg. 6.1)")]
struct Args {
    /// S1: 3 aerial robots at 5 Hz; S2: the same at 10 Hz; S3: 2 ground robots at 10 Hz.
    #[arg(long, value_enum, default_value = "s2")]
    scenario: ScenarioArg,
    /// S1/S2 case: 1 (vxo = 0.1) or 2 (also wzo = -0.05).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    case: u8,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 6)]
    seed: u64,
    /// Samples to run, at least 1 (default: the scenario's duration).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    steps: Option<u64>,
    /// Safety margin added to the collision distances in the MPC [m].
    #[arg(long, default_value_t = DEFAULT_MARGIN, value_parser = nonnegative)]
    margin: f64,
    /// MPC iterations per sample (1: real-time iteration; the thesis
    /// iterated to a KKT value of 1e-4, at most 10).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=1000))]
    mpc_iterations: u16,
    /// The MPC's advanced-step split: its QP solved in the preparation at
    /// the state its model predicts, the feedback a tangent step.
    #[arg(long)]
    advanced_step: bool,
    /// Feed the MPC the true states (the MHEs still run and are reported).
    #[arg(long)]
    true_state: bool,
    /// Give the MPC the observer's raw odometry as parameters (the thesis's
    /// choice) instead of the MHEs' estimate of the observer's speeds.
    #[arg(long)]
    raw_observer_odometry: bool,
    /// Fault: probability that a range/bearing reading is lost.
    #[arg(long, default_value_t = 0.0, value_parser = probability)]
    measurement_loss: f64,
    /// Fault: probability that an odometry packet is lost.
    #[arg(long, default_value_t = 0.0, value_parser = probability)]
    odometry_loss: f64,
    /// Fault: every packet lost for `START:SECONDS`.
    #[arg(long)]
    burst: Option<String>,
    /// Fault: probability that a reading is replaced by a wrong one.
    #[arg(long, default_value_t = 0.0, value_parser = probability)]
    outliers: f64,
    /// Fault: bias on every linear-speed odometry channel [m/s].
    #[arg(long, default_value_t = 0.0)]
    odometry_bias: f64,
    /// Fault: the observer's speed reading frozen from this time [s].
    #[arg(long)]
    freeze_observer_at: Option<f64>,
    /// Fault: estimators start far from the truth.
    #[arg(long)]
    far_initial: bool,
    /// Infeasible start: robot 2 inside 2 rc of robot 1, robot 3 inside rc + rp of the observer.
    #[arg(long)]
    colliding_start: bool,
    /// Robot 2 gets robot 1's reference: the references force them through each other.
    #[arg(long)]
    crossing_references: bool,
    /// Seed of the fault draws.
    #[arg(long, default_value_t = 7)]
    fault_seed: u64,
    /// Huber measurement rows in the MHEs (3 sigma thresholds), against outliers (S1, S2).
    #[arg(long)]
    robust_mhe: bool,
    /// Run the fault table instead: the fault-free run and each fault in turn.
    #[arg(long)]
    fault_table: bool,
    /// Output folder [default: results/chapter6/<scenario>, with -case<N> for S1 and S2],
    /// so that runs of different scenarios and cases keep their own figures.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn parse_burst(s: &str) -> Result<(f64, f64), Box<dyn Error>> {
    let (a, b) = s.split_once(':').ok_or("--burst takes START:SECONDS")?;
    Ok((a.trim().parse()?, b.trim().parse()?))
}

/// Prints one row per fault: the loop's figures next to the fault-free run.
fn fault_table(base: &LoopConfig, seed: u64) -> Result<(), Box<dyn Error>> {
    let outliers = |rate| Faults { outlier_rate: rate, ..Faults::default() };
    // (name, faults, Huber MHE)
    let cases: Vec<(&str, Faults, bool)> = vec![
        ("none", Faults::default(), false),
        ("10% loss", Faults { measurement_loss: 0.1, odometry_loss: 0.1, ..Faults::default() }, false),
        ("30% loss", Faults { measurement_loss: 0.3, odometry_loss: 0.3, ..Faults::default() }, false),
        ("50% loss", Faults { measurement_loss: 0.5, odometry_loss: 0.5, ..Faults::default() }, false),
        ("5% outliers", outliers(0.05), false),
        ("10% outliers", outliers(0.1), false),
        ("2 s burst at 30 s", Faults { burst: Some((30.0, 2.0)), ..Faults::default() }, false),
        ("odometry bias 0.02", Faults { odometry_bias: 0.02, ..Faults::default() }, false),
        ("observer frozen at 20 s", Faults { freeze_observer_at: Some(20.0), ..Faults::default() }, false),
        ("far initial estimate", Faults { far_initial_estimate: true, ..Faults::default() }, false),
        ("colliding start", Faults { colliding_start: true, ..Faults::default() }, false),
        ("crossing references", Faults { crossing_references: true, ..Faults::default() }, false),
        ("none, Huber MHE", Faults::default(), true),
        ("5% outliers, Huber MHE", outliers(0.05), true),
        ("10% outliers, Huber MHE", outliers(0.1), true),
        ("30% loss, Huber MHE", Faults { measurement_loss: 0.3, odometry_loss: 0.3, ..Faults::default() }, true),
    ];
    println!(
        "\n{:<24} {:>15} {:>15} {:>11} {:>9} {:>9} {:>8} {:>8} {:>7} {:>10}",
        "fault", "MHE est m|rad", "EKF est m|rad", "track m", "min pair", "min obs", "softened", "overruns", "QP fail", "worst viol"
    );
    for (name, f, robust_mhe) in cases {
        let cfg = LoopConfig { faults: Faults { seed, ..f }, robust_mhe, ..base.clone() };
        let (_, s) = run(&cfg, |_, _| {})?;
        let mean = |v: &[(f64, f64)]| {
            let n = v.len().max(1) as f64;
            (v.iter().map(|e| e.0).sum::<f64>() / n, v.iter().map(|e| e.1).sum::<f64>() / n)
        };
        let (ep, ea) = mean(&s.est_rmse);
        let (kp, ka) = mean(&s.ekf_rmse);
        let (tp, _) = mean(&s.track_rmse);
        println!(
            "{:<24} {:>6.3} | {:>6.3} {:>6.3} | {:>6.3} {:>11.3} {:>9.3} {:>9.3} {:>8} {:>8} {:>7} {:>10.3}",
            name,
            ep,
            ea,
            kp,
            ka,
            tp,
            s.min_pair_distance,
            s.min_observer_distance,
            s.softened_steps,
            s.deadline_overruns,
            s.qp_failures.len(),
            (s.pair_limit - s.min_pair_distance).max(s.observer_limit - s.min_observer_distance).max(0.0)
        );
    }
    println!("(estimation RMSE mean over robots after the first second; EKF tuned as the MHE, on the same readings, not used by the MPC;");
    println!(" Huber MHE: measurement rows penalized linearly beyond 3 sigma, --robust-mhe;");
    println!(" worst viol: how far the true distances came inside 2 rc or rc + rp, in m; softened: MPC steps whose solution had a positive collision slack)");
    Ok(())
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let scenario = match args.scenario {
        ScenarioArg::S1 => Scenario::S1,
        ScenarioArg::S2 => Scenario::S2,
        ScenarioArg::S3 => Scenario::S3,
    };
    let name = format!("{scenario:?}{}", if scenario == Scenario::S3 { String::new() } else { format!(" case {}", args.case) });
    println!(
        "Chapter 6 loop, {name}, seed {}: MHE per robot (6 estimated inputs, vy and vyo dropped) + centralized MPC (RTI, Riccati IPM)",
        args.seed
    );
    println!(
        "MPC parameters: the observer's speeds {}",
        if args.raw_observer_odometry {
            "from its raw odometry reading"
        } else {
            "as estimated by the MHEs (mean over the window and the robots)"
        }
    );
    let faults = Faults {
        measurement_loss: args.measurement_loss,
        odometry_loss: args.odometry_loss,
        burst: args.burst.as_deref().map(parse_burst).transpose()?,
        outlier_rate: args.outliers,
        odometry_bias: args.odometry_bias,
        freeze_observer_at: args.freeze_observer_at,
        far_initial_estimate: args.far_initial,
        colliding_start: args.colliding_start,
        crossing_references: args.crossing_references,
        seed: args.fault_seed,
    };
    let cfg = LoopConfig {
        scenario,
        case: usize::from(args.case),
        seed: args.seed,
        steps: args.steps.map(|s| s as usize),
        margin: args.margin,
        mpc_iterations: usize::from(args.mpc_iterations),
        true_state_feedback: args.true_state,
        raw_observer_odometry: args.raw_observer_odometry,
        robust_mhe: args.robust_mhe,
        advanced_step: args.advanced_step,
        faults,
    };
    if args.fault_table {
        println!("Fault table for {name}, seed {}, fault seed {}", args.seed, args.fault_seed);
        return fault_table(&cfg, args.fault_seed);
    }
    let bar = progress(1, &name);
    let (samples, summary) = run(&cfg, |step, steps| {
        bar.set_length(steps as u64 + 1);
        bar.set_position(step as u64 + 1);
    })?;
    bar.finish_and_clear();
    print_tables(&name, &summary);
    let out = args.out.unwrap_or_else(|| {
        let case = if scenario == Scenario::S3 { String::new() } else { format!("-case{}", args.case) };
        let scenario = format!("{scenario:?}").to_lowercase();
        PathBuf::from("results/chapter6").join(scenario + &case)
    });
    write_outputs(&out, &samples, &summary, scenario != Scenario::S3)?;
    let command =
        format!("cargo run --release -p generated-examples --bin chapter6 -- {}", std::env::args().skip(1).collect::<Vec<_>>().join(" "));
    let mut variant = name.clone();
    if cfg.margin != DEFAULT_MARGIN {
        variant += &format!(", margin {} m", cfg.margin);
    }
    if cfg.true_state_feedback {
        variant += ", true-state feedback";
    }
    if cfg.raw_observer_odometry {
        variant += ", raw observer odometry";
    }
    if let Some(fragment) = report::fragment(&variant, command.trim_end(), &cfg, &summary, &out) {
        fragment.write(&out)?;
    }
    println!("\nCSV and SVG figures in {}", out.display());
    Ok(())
}
