//! `s7-fleet`: Chapter 5's distributed MPC (S7) with every robot in a
//! process of its own and a simulator process that owns the plant, over
//! zenoh on loopback; faults of the network (loss, delay) and a robot's
//! restart on demand. `s7-fleet` alone prints Table 5.2 over processes, a
//! fault table, bytes on the wire and publish-to-receipt latency; `once`
//! runs one configuration and prints one summary line.

mod protocol;
mod robot_process;
mod simulator;
mod zenoh_net;

use clap::{Args, Parser, Subcommand};
use generated_examples::cli::{count, probability};
use generated_examples::scenarios::s7::faults::Faults;
use generated_examples::scenarios::s7::{run, S7Config, S7Result, D_MIN, ROBOTS};
use simulator::{run_fleet, FleetResult};
use std::error::Error;

#[derive(Parser)]
#[command(about = "S7 (thesis Ch. 5) with one process per robot over zenoh: Table 5.2, faults, bytes and latency")]
struct Cli {
    #[command(subcommand)]
    command: Option<Mode>,
}

#[derive(Subcommand)]
enum Mode {
    /// Table 5.2 over processes, then the fault table (the default).
    Tables {
        /// Cell width of the fault table.
        #[arg(long, default_value_t = 0.5)]
        fault_cell: f64,
        /// Seed of the network's faults.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// One run over processes, beside the same run in one process.
    Once(RunArgs),
    /// One robot's process (started by the simulator).
    #[command(hide = true)]
    Robot {
        #[arg(long)]
        id: usize,
        #[arg(long)]
        epoch: u32,
        #[arg(long)]
        endpoint: String,
        #[command(flatten)]
        run: RunArgs,
    },
}

/// One run's configuration.
#[derive(Args, Clone)]
struct RunArgs {
    /// Cell width `c` (it must divide 12).
    #[arg(long, default_value_t = 0.5)]
    cell: f64,
    /// Horizon `N`.
    #[arg(long, default_value_t = 9, value_parser = count(1, 1000))]
    horizon: usize,
    /// SQP iterations per robot and step, at most.
    #[arg(long, default_value_t = 100, value_parser = count(1, 10_000))]
    max_iterations: usize,
    /// Closed-loop steps, at most.
    #[arg(long, default_value_t = 200, value_parser = count(1, 100_000))]
    max_steps: usize,
    /// Broadcast full predictions instead of differential updates.
    #[arg(long)]
    full: bool,
    /// Fraction of messages lost.
    #[arg(long, default_value_t = 0.0, value_parser = probability)]
    loss: f64,
    /// Fraction of the other messages delivered late.
    #[arg(long, default_value_t = 0.0, value_parser = probability)]
    delay_probability: f64,
    /// Samples by which a late message is late.
    #[arg(long, default_value_t = 1, value_parser = count(0, 100))]
    delay: usize,
    /// Seed of the faults.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Kill robot R's process before sample S and start a new one: `R:S`, R from 1.
    #[arg(long, value_parser = restart)]
    restart: Option<(usize, u32)>,
}

fn restart(s: &str) -> Result<(usize, u32), String> {
    let (r, at) = s.split_once(':').ok_or("give ROBOT:SAMPLE, e.g. 3:20")?;
    let r: usize = r.trim().parse().map_err(|e| format!("robot: {e}"))?;
    let at: u32 = at.trim().parse().map_err(|e| format!("sample: {e}"))?;
    if !(1..=ROBOTS).contains(&r) || at == 0 {
        return Err(format!("robot {r} of 1..={ROBOTS}, sample {at} after 0"));
    }
    Ok((r - 1, at))
}

impl RunArgs {
    fn config(&self) -> S7Config {
        let mut c = S7Config::new(self.cell);
        c.horizon = self.horizon;
        c.max_iterations = self.max_iterations;
        c.max_steps = self.max_steps;
        c.differential = !self.full;
        c.faults = Faults { loss: self.loss, delay_probability: self.delay_probability, delay: self.delay as u32, seed: self.seed };
        c.restart = self.restart;
        c
    }
}

/// The largest difference of states and controls between two records, and
/// whether they have the same length.
fn difference(a: &S7Result, b: &S7Result) -> f64 {
    if a.states.len() != b.states.len() {
        return f64::INFINITY;
    }
    let states = a.states.iter().flatten().flatten().zip(b.states.iter().flatten().flatten());
    let controls = a.controls.iter().flatten().flatten().zip(b.controls.iter().flatten().flatten());
    states.chain(controls).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// The robots (from 1) not at their references, and why, or "all".
fn arrivals(r: &S7Result, c: &S7Config) -> String {
    let far: Vec<String> =
        r.final_errors().iter().enumerate().filter(|(_, &e)| e > c.tolerance).map(|(i, _)| (i + 1).to_string()).collect();
    match (far.is_empty(), r.deadlocked_at) {
        (true, _) => "all".into(),
        (false, Some(n)) => format!("not {}: deadlock from n = {n}", far.join(", ")),
        (false, None) => format!("not {}: {} steps run out", far.join(", "), r.iterations()),
    }
}

/// A row of the fault table: its name, the network, a restart `(robot, n)`.
type FaultCase = (&'static str, Faults, Option<(usize, u32)>);

/// `(median, p99, max)` in microseconds.
fn latency(ns: &[u64]) -> (f64, f64, f64) {
    if ns.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let at = |q: f64| ns[((ns.len() - 1) as f64 * q).round() as usize] as f64 / 1e3;
    (at(0.5), at(0.99), at(1.0))
}

/// Bytes per message on the socket beyond the payload.
fn framing(f: &FleetResult) -> f64 {
    let (written, payload, messages) = f.socket;
    (written as f64 - payload as f64) / messages.max(1) as f64
}

/// Prediction messages and payload bytes per sample.
fn per_sample(f: &FleetResult) -> (f64, f64) {
    let (messages, bytes) = f.wire_per_step.iter().fold((0, 0), |a, w| (a.0 + w.0, a.1 + w.1));
    let samples = f.wire_per_step.len().max(1) as f64;
    (messages as f64 / samples, bytes as f64 / samples)
}

/// Prediction bytes per sample on the socket: payload and framing.
fn wire_per_sample(f: &FleetResult) -> f64 {
    let (messages, bytes) = per_sample(f);
    bytes + framing(f) * messages
}

fn total_bytes(f: &FleetResult) -> usize {
    f.wire_initial.1 + f.wire_per_step.iter().map(|w| w.1).sum::<usize>()
}

/// Runs `c` over processes and in one process.
fn both(c: &S7Config) -> Result<(FleetResult, S7Result), Box<dyn Error>> {
    let fleet = run_fleet(std::env::current_exe()?, c)?;
    let local = run(c)?;
    Ok((fleet, local))
}

fn once(a: &RunArgs) -> Result<(), Box<dyn Error>> {
    let c = a.config();
    let (f, local) = both(&c)?;
    let r = &f.result;
    let (median, p99, max) = latency(&f.latencies);
    println!(
        "summary steps={} reached={} min_distance={} stale={} max_age={} dropped={} delayed={} gaps={} missing={} processes={} tuples={} bytes={} framing={:.1} latency_us={median:.0},{p99:.0},{max:.0} difference={:e} arrivals={:?}",
        r.iterations(),
        r.reached,
        r.min_pair_distance(),
        r.stale_predictions,
        r.max_prediction_age,
        r.messages_dropped,
        r.messages_delayed,
        r.gaps_noticed,
        f.missing,
        f.processes_started,
        r.initial_tuples + r.communication(),
        total_bytes(&f),
        framing(&f),
        difference(r, &local),
        arrivals(r, &c),
    );
    Ok(())
}

fn tables(fault_cell: f64, seed: u64) -> Result<(), Box<dyn Error>> {
    println!("S7 over zenoh on loopback: a simulator process (plant, sample clock, zenoh router) and one process per robot");
    println!("\nTable 5.2 over processes. Bytes of the predictions per sample: payload (B/smp), and on the robots' TCP sockets");
    println!("with zenoh's framing (wire). 'same': the largest |difference| of states and controls from the run in one process.");
    println!(
        "{:>5} {:>5} {:>8} {:>8} {:>7} {:>11} {:>11} {:>11} {:>11} {:>9} {:>9}",
        "c", "n_#", "K diff", "K full", "less %", "B/smp diff", "B/smp full", "wire diff", "wire full", "min dist", "same"
    );
    for cell in [0.5, 1.0, 1.5, 2.0] {
        let mut c = S7Config::new(cell);
        let (diff, diff_local) = both(&c)?;
        c.differential = false;
        let (full, full_local) = both(&c)?;
        let (d, fl) = (&diff.result, &full.result);
        println!(
            "{:>5} {:>5} {:>8} {:>8} {:>7.1} {:>11.1} {:>11.1} {:>11.1} {:>11.1} {:>9.3} {:>9.1e}{}",
            cell,
            d.iterations(),
            d.communication(),
            fl.communication(),
            100.0 * (1.0 - d.communication() as f64 / fl.communication() as f64),
            per_sample(&diff).1,
            per_sample(&full).1,
            wire_per_sample(&diff),
            wire_per_sample(&full),
            d.min_pair_distance(),
            difference(d, &diff_local).max(difference(fl, &full_local)),
            if d.reached { String::new() } else { format!("  {}", arrivals(d, &c)) }
        );
    }
    println!("\nFaults at c = {fault_cell} (seed {seed}; d_min = {D_MIN}; stale: robot-samples x robots whose prediction was old, missing or broken by a loss)");
    println!(
        "{:<34} {:>8} {:>6} {:>5} {:>5} {:>6} {:>5} {:>6} {:>7} {:>22} {:>9}  arrivals",
        "network", "min dist", "stale", "age", "lost", "late", "gaps", "K", "bytes", "latency us med/p99/max", "same"
    );
    let faults = |loss, delay_probability| Faults { loss, delay_probability, delay: 1, seed };
    let cases: [FaultCase; 6] = [
        ("perfect", Faults::NONE, None),
        ("20% lost", faults(0.2, 0.0), None),
        ("30% one sample late", faults(0.0, 0.3), None),
        ("20% lost, 30% late", faults(0.2, 0.3), None),
        ("robot 3 restarted at n = 20", Faults::NONE, Some((2, 20))),
        ("20% lost, 30% late, restart", faults(0.2, 0.3), Some((2, 20))),
    ];
    for (name, f, restart) in cases {
        let mut c = S7Config::new(fault_cell);
        c.faults = f;
        c.restart = restart;
        let (fleet, local) = both(&c)?;
        let r = &fleet.result;
        let (median, p99, max) = latency(&fleet.latencies);
        println!(
            "{:<34} {:>8.3} {:>6} {:>5} {:>5} {:>6} {:>5} {:>6} {:>7} {:>22} {:>9.1e}  {}",
            name,
            r.min_pair_distance(),
            r.stale_predictions,
            r.max_prediction_age,
            r.messages_dropped,
            r.messages_delayed,
            r.gaps_noticed,
            r.initial_tuples + r.communication(),
            total_bytes(&fleet),
            format!("{median:.0}/{p99:.0}/{max:.0}"),
            difference(r, &local),
            arrivals(r, &c)
        );
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn Error>> {
    match Cli::parse().command {
        None => tables(0.5, 1),
        Some(Mode::Tables { fault_cell, seed }) => tables(fault_cell, seed),
        Some(Mode::Once(a)) => once(&a),
        Some(Mode::Robot { id, epoch, endpoint, run }) => robot_process::serve(id, epoch, &endpoint, &run.config()),
    }
}
