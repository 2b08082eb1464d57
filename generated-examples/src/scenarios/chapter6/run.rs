//! The loop itself: each sample, the estimators on the new readings, the
//! MPC from their estimates, the plant moved by the first controls, and
//! the readings of the next sample drawn.

use super::config::{apply_infeasibility, scenario_data, Layout, LoopConfig, Scenario, ScenarioData};
use super::controller::Controller;
use super::estimators::{read_sensors, Estimators, FaultCounts};
use super::plant::{plant_step, Noise};
use super::summary::{summarize, Sample, Summary};
use crate::models::relative::NOISE_CASES;
use crate::models::{
    AerialMpcS1, AerialMpcS2, GroundMhe30, GroundMpcS3, RelativeMhe20, RelativeMhe20Robust, RelativeMhe30, RelativeMhe30Robust,
};
use ocp_runtime::{OcpModel, SolverError};
use rand::rngs::StdRng;
use rand::SeedableRng;

/// Runs one scenario to the end; `progress` is called after every sample.
pub fn run(cfg: &LoopConfig, progress: impl FnMut(usize, usize)) -> Result<(Vec<Sample>, Summary), SolverError> {
    match cfg.scenario {
        Scenario::S1 if cfg.robust_mhe => run_with::<AerialMpcS1, RelativeMhe20Robust>(cfg, progress),
        Scenario::S2 if cfg.robust_mhe => run_with::<AerialMpcS2, RelativeMhe30Robust>(cfg, progress),
        Scenario::S1 => run_with::<AerialMpcS1, RelativeMhe20>(cfg, progress),
        Scenario::S2 => run_with::<AerialMpcS2, RelativeMhe30>(cfg, progress),
        Scenario::S3 => run_with::<GroundMpcS3, GroundMhe30>(cfg, progress),
    }
}

/// The simulated world: the robots' true states, the speeds they were
/// commanded and their odometry, and the observer's speed reading (frozen
/// by a fault).
struct World {
    truth: Vec<[f64; 4]>,
    commanded: Vec<[f64; 3]>,
    odometry: Vec<[f64; 6]>,
    observer_reading: [f64; 4],
    frozen_observer: Option<[f64; 6]>,
}

fn run_with<Mpc: OcpModel, Est: OcpModel>(
    cfg: &LoopConfig,
    mut progress: impl FnMut(usize, usize),
) -> Result<(Vec<Sample>, Summary), SolverError> {
    let mut sc = scenario_data(cfg);
    apply_infeasibility(&mut sc, &cfg.faults);
    let lay = Layout { robots: sc.refs.len(), aerial: cfg.scenario != Scenario::S3 };
    let steps = cfg.steps.unwrap_or((sc.duration / sc.delta).round() as usize);
    let noise = Noise::new(NOISE_CASES[1].0, NOISE_CASES[1].1);
    let mut rng = StdRng::seed_from_u64(cfg.seed);
    let mut fault_rng = StdRng::seed_from_u64(cfg.faults.seed ^ 0x5eed_fa17);
    let mut counts = FaultCounts::default();
    let mut estimators = Estimators::<Est>::new(&lay, NOISE_CASES[1])?;
    let mut controller = Controller::<Mpc>::new(cfg, &lay, &sc)?;
    let mut world = World {
        truth: sc.x0.clone(),
        commanded: vec![[0.0; 3]; lay.robots],
        odometry: vec![[0.0; 6]; lay.robots],
        observer_reading: sc.observer,
        frozen_observer: None,
    };
    let mut samples = Vec::with_capacity(steps + 1);
    for step in 0..=steps {
        let t = step as f64 * sc.delta;
        let mut s = Sample { t, truth: world.truth.clone(), ..Sample::default() };
        // 1. The estimators.
        let f = &cfg.faults;
        let in_burst = f.burst.is_some_and(|(b, d)| t >= b && t < b + d);
        for i in 0..lay.robots {
            let reading = read_sensors(&world.truth[i], step, in_burst, &noise, &mut rng, (f, &mut fault_rng), &mut counts);
            estimators.update(i, step, &reading, &world.odometry[i], &world.commanded[i], cfg, lay.aerial, &mut s)?;
        }
        // 2. The MPC from the stacked estimates, with the observer's speeds
        // as the MHEs estimate them (or its raw reading).
        controller.set_initial_state(&s, &lay, cfg.true_state_feedback);
        let obs = if !cfg.raw_observer_odometry && step > 0 {
            estimators.observer_speeds(step, lay.aerial, world.observer_reading)
        } else {
            world.observer_reading
        };
        s.observer_speed_error = std::array::from_fn(|c| obs[c] - sc.observer[c]);
        controller.set_parameters(obs, cfg.margin)?;
        controller.set_references(step, t, &sc, &lay, &mut s)?;
        controller.solve(cfg, &mut s)?;
        s.collision_active = controller.collision_active(&lay, &sc, cfg.margin)?;
        // 3. The first controls applied (a robot unmeasured for longer than
        // the MHE's window driven blind); the plant moves; odometry reads them back.
        s.blind = (0..lay.robots).map(|i| estimators.stale(i, step)).collect();
        let u = controller.applied_controls(cfg, &s.blind, t, &sc, &lay)?;
        apply_controls(u, &lay, &sc, cfg, &noise, &mut rng, &mut world, &mut s);
        controller.mpc.shift();
        samples.push(s);
        progress(step, steps);
    }
    let mut summary = summarize(&samples, &lay, &sc, controller.mpc.horizon(), estimators.mhes[0].window());
    summary.margin = cfg.margin;
    (summary.lost_measurements, summary.lost_odometry, summary.outliers) =
        (counts.lost_measurements, counts.lost_odometry, counts.outliers);
    Ok((samples, summary))
}

/// Each robot's controls `u` (stacked) applied for one sample: odometry
/// read back with its noise (and the faults' bias or frozen observer), the
/// plant moved, and the observer's next speed reading drawn.
#[allow(clippy::too_many_arguments)]
fn apply_controls(
    u: &[f64],
    lay: &Layout,
    sc: &ScenarioData,
    cfg: &LoopConfig,
    noise: &Noise,
    rng: &mut StdRng,
    world: &mut World,
    s: &mut Sample,
) {
    let (m, f) = (lay.robots, &cfg.faults);
    for i in 0..m {
        let mut ui = [0.0; 3];
        for (kc, &c) in lay.control_comps().iter().enumerate() {
            ui[c] = u[kc * m + i];
        }
        s.control.push(ui);
        world.commanded[i] = ui;
        world.odometry[i] = noise.odometry(&ui, &sc.observer, rng);
        for k in [0, 1, 3, 4] {
            world.odometry[i][k] += f.odometry_bias;
        }
        if let Some(frozen) = world.frozen_observer {
            world.odometry[i][3..6].copy_from_slice(&frozen[3..6]);
        }
        plant_step(&mut world.truth[i], &ui, &sc.observer, sc.delta);
        if !lay.aerial {
            world.truth[i][2] = 0.0;
        }
    }
    let o = noise.odometry(&[0.0; 3], &sc.observer, rng);
    world.observer_reading = [o[3], 0.0, if lay.aerial { o[4] } else { 0.0 }, o[5]];
    if f.freeze_observer_at.is_some_and(|tf| s.t >= tf) {
        let frozen = *world.frozen_observer.get_or_insert(world.odometry[0]);
        world.observer_reading = [frozen[3], 0.0, frozen[4], frozen[5]];
    }
}
