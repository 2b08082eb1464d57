//! Shared set-up of the RTI benchmarks: solvers for the thesis's problems,
//! configured as in their scenarios and warmed up along a closed loop.

use generated_examples::models::chain::{chain_line, chain_setup, Chain5, CHAIN_START_END};
use generated_examples::models::gallery::{
    cart_pole_setup, crane_setup, cstr_setup, obstacle_setup, quadrotor_setup, race_car_setup, CartPole, Crane, Cstr, Obstacle, Quadrotor,
    RaceCar, CART_POLE_X0, CRANE_X0, CSTR_X0, QUADROTOR_X0, RACE_CAR_X0,
};
use generated_examples::models::relative::{input_weights, measurement_weights, NOISE_CASES};
use generated_examples::models::unicycle::s5_weights;
use generated_examples::models::{AerialMpcS1, AerialMpcS2, GroundMpcS3, UnicycleQuartic};
use generated_examples::scenarios::chapter6::stacked_weights;
use ocp_runtime::{ClarabelSettings, Hessian, Mhe, MheSettings, OcpModel, QpSettings, RiccatiSettings, RtiSolver, SolverSettings};
use std::f64::consts::FRAC_PI_2;

/// The QP paths: (label, back end).
pub fn paths() -> [(&'static str, QpSettings); 3] {
    [
        ("condensed-clarabel", ClarabelSettings::condensed().into()),
        ("sparse-clarabel", ClarabelSettings::sparse().into()),
        ("sparse-riccati", RiccatiSettings::default().into()),
    ]
}

/// S1/S2 initial state (x[0..3], y[0..3], z[0..3], theta[0..3]).
pub const S1_X0: [f64; 12] = [5.0, 1.0, 1.0, -1.0, -2.5, 2.5, 0.0, 0.0, 1.0, FRAC_PI_2, 0.0, -FRAC_PI_2];
/// The observing robot's speeds in S1 case 1.
pub const S1_P: [f64; 5] = [0.1, 0.0, 0.0, 0.0, 0.0];

fn aerial_weights<M: OcpModel>(s: &mut RtiSolver<M>) {
    let (w, wn) = stacked_weights(3, true);
    s.set_weights_diagonal(&w).unwrap();
    s.set_terminal_weight_diagonal(&wn).unwrap();
    // A reference near the S1 circles' centres.
    let mut y = vec![4.0, 2.0, 2.0, 1.5, 0.5, 2.0, 0.5, 0.5, 0.5, 0.0, 0.0, 0.0];
    y.extend([0.0; 9]);
    for k in 0..s.horizon() {
        s.set_reference(k, &y).unwrap();
    }
    s.set_terminal_reference(&y[..12]).unwrap();
}

/// A solver for `M` on the given path, warmed up by `warm` closed-loop
/// steps; returns it with the current plant state.
fn warmed<M: OcpModel>(
    qp: QpSettings,
    x0: &[f64],
    p: &[f64],
    configure: impl Fn(&mut RtiSolver<M>),
    warm: usize,
) -> (RtiSolver<M>, Vec<f64>) {
    warmed_with(SolverSettings::default().qp(qp), x0, p, configure, warm)
}

/// [`warmed`] with all the settings given.
fn warmed_with<M: OcpModel>(
    settings: SolverSettings,
    x0: &[f64],
    p: &[f64],
    configure: impl Fn(&mut RtiSolver<M>),
    warm: usize,
) -> (RtiSolver<M>, Vec<f64>) {
    let mut s = RtiSolver::<M>::new(settings).unwrap();
    s.set_parameters_all(p).unwrap();
    configure(&mut s);
    s.initialize_by_simulation(x0, &vec![0.0; M::NU]).unwrap();
    let mut x = x0.to_vec();
    let mut next = vec![0.0; M::NX];
    for _ in 0..warm {
        s.prepare().unwrap();
        s.feedback(&x).unwrap();
        M::dynamics(&x, s.control(), p, &mut next).unwrap();
        x.copy_from_slice(&next);
        s.shift();
    }
    (s, x)
}

/// The gallery's obstacle problem (N = 30) after 10 closed-loop steps.
pub fn obstacle(qp: QpSettings) -> (RtiSolver<Obstacle>, Vec<f64>) {
    warmed::<Obstacle>(qp, &[0.0, 0.0, 0.0], &[], |s| obstacle_setup(s).unwrap(), 10)
}

/// The gallery's cart-pole (N = 40) after 10 closed-loop steps from hanging.
pub fn cart_pole(qp: QpSettings) -> (RtiSolver<CartPole>, Vec<f64>) {
    warmed::<CartPole>(qp, &CART_POLE_X0, &[], |s| cart_pole_setup(s).unwrap(), 10)
}

/// The obstacle problem with the exact Hessian (convexified).
pub fn obstacle_exact(qp: QpSettings) -> (RtiSolver<Obstacle>, Vec<f64>) {
    let settings = SolverSettings::default().qp(qp).hessian(Hessian::Exact);
    warmed_with::<Obstacle>(settings, &[0.0, 0.0, 0.0], &[], |s| obstacle_setup(s).unwrap(), 10)
}

/// The gallery's economic reactor (N = 40; Gauss-Newton on its
/// least-squares row, the general cost's exact Hessian) after 10 steps.
pub fn cstr(qp: QpSettings) -> (RtiSolver<Cstr>, Vec<f64>) {
    warmed::<Cstr>(qp, &CSTR_X0, &[], |s| cstr_setup(s).unwrap(), 10)
}

/// The gallery's race car (N = 40) after 10 closed-loop steps.
pub fn race_car(qp: QpSettings) -> (RtiSolver<RaceCar>, Vec<f64>) {
    warmed::<RaceCar>(qp, &RACE_CAR_X0, &[], |s| race_car_setup(s).unwrap(), 10)
}

/// The gallery's quadrotor (nx 13, N = 40) after 10 closed-loop steps.
pub fn quadrotor(qp: QpSettings) -> (RtiSolver<Quadrotor>, Vec<f64>) {
    warmed::<Quadrotor>(qp, &QUADROTOR_X0, &[], |s| quadrotor_setup(s).unwrap(), 10)
}

/// The gallery's crane (N = 40) after 10 closed-loop steps.
pub fn crane(qp: QpSettings) -> (RtiSolver<Crane>, Vec<f64>) {
    warmed::<Crane>(qp, &CRANE_X0, &[], |s| crane_setup(s).unwrap(), 10)
}

/// The chain of 5 masses (nx 21, N = 40) after 10 closed-loop steps.
pub fn chain5(qp: QpSettings) -> (RtiSolver<Chain5>, Vec<f64>) {
    warmed::<Chain5>(qp, &chain_line(5, CHAIN_START_END), &[], |s| chain_setup(s, 5).unwrap(), 10)
}

/// S1's MPC (N = 20) after 10 closed-loop steps.
pub fn s1(qp: QpSettings) -> (RtiSolver<AerialMpcS1>, Vec<f64>) {
    warmed::<AerialMpcS1>(qp, &S1_X0, &S1_P, aerial_weights, 10)
}

/// S2's MPC (N = 30) after 10 closed-loop steps.
pub fn s2(qp: QpSettings) -> (RtiSolver<AerialMpcS2>, Vec<f64>) {
    warmed::<AerialMpcS2>(qp, &S1_X0, &S1_P, aerial_weights, 10)
}

/// S3 initial state (x[0..2], y[0..2], theta[0..2]) of the two ground robots.
pub const S3_X0: [f64; 6] = [2.0, 2.0, 1.5, -1.5, 0.0, 0.0];

fn ground_weights(s: &mut RtiSolver<GroundMpcS3>) {
    let (w, wn) = stacked_weights(2, false);
    s.set_weights_diagonal(&w).unwrap();
    s.set_terminal_weight_diagonal(&wn).unwrap();
    let mut y = vec![4.0, 4.0, 1.0, -1.0, 0.0, 0.0];
    y.extend([0.0; 4]);
    for k in 0..s.horizon() {
        s.set_reference(k, &y).unwrap();
    }
    s.set_terminal_reference(&y[..6]).unwrap();
}

/// S3's MPC (two ground robots, N = 30) after 10 closed-loop steps.
pub fn s3(qp: QpSettings) -> (RtiSolver<GroundMpcS3>, Vec<f64>) {
    warmed::<GroundMpcS3>(qp, &S3_X0, &S1_P, ground_weights, 10)
}

/// The range, bearing and elevation of a relative position.
pub fn relative_reading(x: &[f64]) -> [f64; 3] {
    let rho = (x[0] * x[0] + x[1] * x[1]).sqrt();
    [(rho * rho + x[2] * x[2]).sqrt(), x[1].atan2(x[0]), x[2].atan2(rho)]
}

/// A relative-localization MHE (`mhe!` model `M` with the Chapter 6
/// weights of noise case 2) after `warm` updates on a robot hovering at
/// (3, 0.5, 0.5) before a resting observer; returns it with the reading and
/// odometry of one more update.
pub fn mhe<M: OcpModel>(warm: usize) -> (Mhe<M>, [f64; 3], [f64; 6]) {
    let (sr, sa) = NOISE_CASES[1];
    let mut m = Mhe::<M>::new(MheSettings::default(), &measurement_weights(sr, sa), &input_weights()).unwrap();
    let x = [3.0, 0.5, 0.5, 0.0];
    let mut a0 = [0.0; 16];
    for i in 0..4 {
        a0[i * 5] = 1.0;
    }
    m.initialize(&[2.8, 0.6, 0.4, 0.1], &a0).unwrap();
    let (y, u) = (relative_reading(&x), [0.0; 6]);
    for _ in 0..warm {
        m.update(Some(&y), Some(&u)).unwrap();
    }
    (m, y, u)
}

/// S5's quartic MPC (N = 37) after 10 closed-loop steps from (0, 0.1, 0).
pub fn s5(qp: QpSettings) -> (RtiSolver<UnicycleQuartic>, Vec<f64>) {
    warmed::<UnicycleQuartic>(
        qp,
        &[0.0, 0.1, 0.0],
        &[],
        |s| {
            s.set_weights_diagonal(&s5_weights()).unwrap();
            s.initialize_by_simulation(&[0.0, 0.1, 0.0], &[0.01, 0.01]).unwrap();
        },
        10,
    )
}
