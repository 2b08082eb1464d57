//! The exact Hessians `ocp!` emits, against central differences of the
//! gradients of the Lagrangian formed from the emitted Jacobians, at random
//! points and multipliers: on the Chapter 6 model, S7's and the gallery's
//! (`functions.rs` has the model with every function of the language).

use generated_examples::models::chain::{chain_line, Chain4, CHAIN_TARGET_END};
use generated_examples::models::gallery::{CartPole, Obstacle, Quadrotor, QUADROTOR_HOVER, QUADROTOR_X0};
use generated_examples::models::grid_robot::{stage_parameters, OTHERS};
use generated_examples::models::{AerialMpcS1, GridRobot, GridRobotRelaxed, PathFollowing, UnicycleQuartic};
use ocp_runtime::OcpModel;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

mod support;
use support::check_hessians;

#[test]
fn the_chapter6_and_gallery_models_have_the_right_second_derivatives() {
    let mut rng = StdRng::seed_from_u64(6);
    for _ in 0..20 {
        let x: Vec<f64> = (0..12).map(|_| rng.gen_range(-2.0..2.0)).collect();
        let u: Vec<f64> = (0..9).map(|_| rng.gen_range(-0.7..0.7)).collect();
        let p: Vec<f64> = (0..5).map(|_| rng.gen_range(-0.3..0.3)).collect();
        check_hessians::<AerialMpcS1>(&x, &u, &p, &mut rng);
        let x: Vec<f64> = (0..4).map(|_| rng.gen_range(-3.0..3.0)).collect();
        check_hessians::<CartPole>(&x, &[rng.gen_range(-20.0..20.0)], &[], &mut rng);
        let x: Vec<f64> = (0..3).map(|_| rng.gen_range(-3.0..3.0)).collect();
        check_hessians::<Obstacle>(&x, &[rng.gen_range(-1.0..1.0), rng.gen_range(-2.0..2.0)], &[], &mut rng);
        // S7's robot: the squircle rows (also at the terminal stage), with
        // the other robots' cell centres 0.5-2 m away in x and in y (closer,
        // the smoothed |.| of width 1e-3 is beyond these differences' step).
        let x: Vec<f64> = (0..3).map(|_| rng.gen_range(-3.0..3.0)).collect();
        let u = [rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)];
        let psi = rng.gen_range(2.0..4.0);
        let away = |rng: &mut StdRng| rng.gen_range(0.5..2.0) * if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        let mut centres = [[0.0; 2]; OTHERS];
        for c in 0..2 {
            for centre in centres.iter_mut() {
                centre[c] = x[c] + away(&mut rng);
            }
        }
        let p = stage_parameters(&[-4.5, 4.5, 3.1], psi, &centres);
        check_hessians::<GridRobot>(&x, &u, &p, &mut rng);
        check_hessians::<GridRobotRelaxed>(&x, &u, &p, &mut rng);
    }
    // Hessians split into several emitted functions (more than 1000
    // operations each): the quadrotor near hover, four masses near a line.
    for _ in 0..5 {
        let x: Vec<f64> = QUADROTOR_X0.iter().map(|v| v + rng.gen_range(-0.5..0.5)).collect();
        let t: Vec<f64> = (0..4).map(|_| QUADROTOR_HOVER + rng.gen_range(-1.0..1.0)).collect();
        check_hessians::<Quadrotor>(&x, &t, &[], &mut rng);
        let x: Vec<f64> = chain_line(4, CHAIN_TARGET_END).iter().map(|v| v + rng.gen_range(-0.005..0.005)).collect();
        let u: Vec<f64> = (0..3).map(|_| rng.gen_range(-0.5..0.5)).collect();
        check_hessians::<Chain4>(&x, &u, &[], &mut rng);
    }
    // Models without a general cost say so.
    const { assert!(!CartPole::HAS_STAGE_COST && !CartPole::HAS_TERMINAL_COST) };
}

#[test]
fn guarded_branches_have_finite_second_derivatives_at_their_guard() {
    // The unicycle's `if abs(w) < small`: at w = 0 the other branch
    // divides by w. Its exact Hessian was NaN there, and so every solve
    // from a guess with w = 0 (the default) failed at its first step.
    let mut rng = StdRng::seed_from_u64(8);
    for k in 0..40 {
        let w = if k % 2 == 0 { 0.0 } else { rng.gen_range(-2e-3..2e-3) };
        let x = [rng.gen_range(-2.0..2.0), rng.gen_range(-2.0..2.0), rng.gen_range(-4.0..4.0)];
        check_hessians::<UnicycleQuartic>(&x, &[rng.gen_range(-0.6..0.6), w], &[], &mut rng);
        let z = [x[0], x[1], x[2], rng.gen_range(-20.0..0.0)];
        check_hessians::<PathFollowing>(&z, &[rng.gen_range(-0.6..0.6), w, rng.gen_range(0.0..4.0)], &[], &mut rng);
    }
}
