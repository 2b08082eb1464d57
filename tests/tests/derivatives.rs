//! Every function `ocp!` emits for S1 and S5, and every Jacobian, against
//! central finite differences at many random points; the integrators and
//! the exact unicycle map against independent hand-written versions.

use generated_examples::models::chain::{chain_line, Chain4, CHAIN_TARGET_END};
use generated_examples::models::gallery::{CartPole, Quadrotor, QUADROTOR_HOVER, QUADROTOR_X0};
use generated_examples::models::{AerialMpcS1, AerialMpcS2, UnicycleQuadratic, UnicycleQuartic};
use ocp_runtime::{ModelError, OcpModel};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

mod support;
use support::check_point;

fn random_aerial(rng: &mut StdRng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let x: Vec<f64> = (0..3)
        .flat_map(|_| [rng.gen_range(0.0..6.0), rng.gen_range(-3.0..3.0), rng.gen_range(0.0..1.0), rng.gen_range(-4.0..4.0)])
        .collect();
    // Reorder to the declared layout: x[0..3], y[0..3], z[0..3], theta[0..3].
    let x: Vec<f64> = (0..4).flat_map(|c| (0..3).map(move |r| (r, c))).map(|(r, c)| x[r * 4 + c]).collect();
    let u: Vec<f64> = (0..9).map(|_| rng.gen_range(-0.7..0.7)).collect();
    let mut p: Vec<f64> = (0..4).map(|_| rng.gen_range(-0.3..0.3)).collect();
    p.push(rng.gen_range(0.0..0.2));
    (x, u, p)
}

#[test]
fn aerial_functions_match_finite_differences() {
    let mut rng = StdRng::seed_from_u64(1);
    for _ in 0..200 {
        let (x, u, p) = random_aerial(&mut rng);
        check_point::<AerialMpcS1>(&x, &u, &p);
        check_point::<AerialMpcS2>(&x, &u, &p);
    }
}

/// Random states near `x0`: each entry moved by up to `spread`.
fn near(rng: &mut StdRng, x0: &[f64], spread: f64) -> Vec<f64> {
    x0.iter().map(|v| v + rng.gen_range(-spread..spread)).collect()
}

/// Models whose Jacobians are longer than one emitted function holds, so
/// the macro splits them into parts that pass shared values on in arrays.
#[test]
fn split_functions_match_finite_differences() {
    let mut rng = StdRng::seed_from_u64(7);
    for _ in 0..20 {
        let x = near(&mut rng, &[0.0; 4], 2.0);
        check_point::<CartPole>(&x, &[rng.gen_range(-20.0..20.0)], &[]);
        let x = near(&mut rng, &QUADROTOR_X0, 0.5);
        let t = near(&mut rng, &[QUADROTOR_HOVER; 4], 1.0);
        check_point::<Quadrotor>(&x, &t, &[]);
        // Four masses, each moved by up to 5 mm from the straight line
        // (0.34 m between masses): no spring shrinks to length zero.
        let x = near(&mut rng, &chain_line(4, CHAIN_TARGET_END), 0.005);
        check_point::<Chain4>(&x, &near(&mut rng, &[0.0; 3], 0.5), &[]);
    }
    let split = |stats: &[ocp_runtime::CodegenStats], f: &str| stats.iter().any(|s| s.function == f && s.ops > 1000);
    assert!(split(CartPole::CODEGEN_STATS, "dynamics_jac") && split(Quadrotor::CODEGEN_STATS, "dynamics_jac"));
    assert!(split(Chain4::CODEGEN_STATS, "dynamics_jac"), "the chain's Jacobian is several parts");
}

#[test]
fn aerial_sizes_and_constraints_are_as_declared() {
    assert_eq!((AerialMpcS1::NX, AerialMpcS1::NU, AerialMpcS1::NP), (12, 9, 5));
    assert_eq!((AerialMpcS1::NY, AerialMpcS1::NYN), (21, 12));
    // Three pairs, three robot-to-observer distances and the 9 soft state
    // bounds, at stages 1..N.
    assert_eq!((AerialMpcS1::NG, AerialMpcS1::NGN), (15, 15));
    assert!(AerialMpcS1::PATH_USES_CONTROL.iter().all(|&b| !b));
    // The distances are nonlinear, the soft state bounds linear.
    let constant: Vec<bool> = (0..15).map(|i| i >= 6).collect();
    assert_eq!(AerialMpcS1::PATH_JAC_CONSTANT, &constant[..]);
    assert_eq!(AerialMpcS1::TERMINAL_CONSTRAINT_JAC_CONSTANT, &constant[..]);
    assert_eq!((AerialMpcS1::HORIZON, AerialMpcS2::HORIZON), (20, 30));
    assert_eq!((AerialMpcS1::DT, AerialMpcS2::DT), (Some(0.2), Some(0.1)));
    assert_eq!(AerialMpcS1::STATE_NAMES[0], "x[0]");
    assert_eq!(AerialMpcS1::STATE_NAMES[11], "theta[2]");
    assert_eq!(AerialMpcS1::CONTROL_UPPER, &[0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.7, 0.7, 0.7]);
    // The state box is soft (path constraints), so the simple state bounds are open.
    assert_eq!(AerialMpcS1::STATE_LOWER[8], f64::NEG_INFINITY);
    assert_eq!(AerialMpcS1::STATE_UPPER[11], f64::INFINITY);
    // Pair (0, 1) at distance exactly 2 rc is on the boundary.
    let mut x = vec![0.0; 12];
    x[0] = 1.0;
    x[1] = 1.0 + 2.0 * 0.225;
    x[2] = 4.0;
    let mut g = vec![0.0; 15];
    AerialMpcS1::path_constraints(&x, &[0.0; 9], &[0.0; 5], &mut g).unwrap();
    assert!(g[0].abs() < 1e-12, "g = {g:?}");
}

#[test]
fn euler_dynamics_is_one_euler_step_of_the_ode() {
    let mut rng = StdRng::seed_from_u64(2);
    for _ in 0..50 {
        let (x, u, p) = random_aerial(&mut rng);
        let mut f = vec![0.0; 12];
        let mut xdot = vec![0.0; 12];
        AerialMpcS1::dynamics(&x, &u, &p, &mut f).unwrap();
        AerialMpcS1::ode(&x, &u, &p, &mut xdot).unwrap();
        // (6.1) written out by hand for robot 1.
        let (xi, yi, th) = (x[1], x[4], x[10]);
        let (vx, vz, wz) = (u[1], u[4], u[7]);
        let (vxo, vyo, vzo, wzo) = (p[0], p[1], p[2], p[3]);
        let want = [vx * th.cos() - vxo + yi * wzo, vx * th.sin() - vyo - xi * wzo, vz - vzo, wz - wzo];
        for (k, idx) in [1, 4, 7, 10].into_iter().enumerate() {
            assert!((xdot[idx] - want[k]).abs() < 1e-14);
            assert!((f[idx] - (x[idx] + 0.2 * want[k])).abs() < 1e-14);
        }
    }
}

/// (3.2) written out independently, with its straight-line limit.
fn unicycle_exact(x: &[f64], u: &[f64], delta: f64) -> [f64; 3] {
    let (px, py, th) = (x[0], x[1], x[2]);
    let (v, w) = (u[0], u[1]);
    if w == 0.0 {
        [px + v * delta * th.cos(), py + v * delta * th.sin(), th]
    } else {
        [px + v / w * ((th + delta * w).sin() - th.sin()), py + v / w * (th.cos() - (th + delta * w).cos()), th + delta * w]
    }
}

#[test]
fn unicycle_functions_match_finite_differences_and_the_exact_map() {
    let mut rng = StdRng::seed_from_u64(3);
    for k in 0..400 {
        let x = [rng.gen_range(-2.0..2.0), rng.gen_range(-2.0..2.0), rng.gen_range(-4.0..4.0)];
        // Every fourth point on the straight-line branch, and some just above it.
        let w = match k % 4 {
            0 => rng.gen_range(-1e-5..1e-5),
            1 => rng.gen_range(-2e-3..2e-3),
            _ => rng.gen_range(-0.8..0.8),
        };
        let u = [rng.gen_range(-0.6..0.6), w];
        check_point::<UnicycleQuartic>(&x, &u, &[]);
        check_point::<UnicycleQuadratic>(&x, &u, &[]);
        let mut f = [0.0; 3];
        UnicycleQuartic::dynamics(&x, &u, &[], &mut f).unwrap();
        let want = unicycle_exact(&x, &u, 0.25);
        // The reference's own rounding grows like |v / w| eps near w = 0.
        let tol = 1e-12 + 4.0 * f64::EPSILON * (u[0] / u[1]).abs();
        for i in 0..3 {
            assert!((f[i] - want[i]).abs() < tol, "k {k}: {f:?} vs {want:?}");
        }
    }
}

#[test]
fn quartic_residuals_square_to_the_running_cost() {
    let (x, u) = ([0.3, -0.2, 0.5], [0.1, -0.4]);
    let mut r = [0.0; 5];
    UnicycleQuartic::stage_residual(&x, &u, &[], &mut r).unwrap();
    let w = generated_examples::models::unicycle::s5_weights();
    let cost: f64 = r.iter().zip(w).map(|(r, w)| w * r * r).sum();
    let want = 1.0 * x[0].powi(4) + 5.0 * x[1].powi(2) + 0.1 * x[2].powi(4) + 0.125 * u[0].powi(4) + 0.0125 * u[1].powi(4);
    assert!((cost - want).abs() < 1e-15);
}

#[test]
fn wrong_lengths_are_typed_errors() {
    let mut out = [0.0; 3];
    let err = UnicycleQuartic::dynamics(&[0.0; 2], &[0.0; 2], &[], &mut out).unwrap_err();
    assert_eq!(err, ModelError::Dimension { argument: "x", expected: 3, found: 2 });
    let mut short = [0.0; 2];
    let err = UnicycleQuartic::dynamics(&[0.0; 3], &[0.0; 2], &[], &mut short).unwrap_err();
    assert_eq!(err, ModelError::Dimension { argument: "x_next", expected: 3, found: 2 });
    assert_eq!(UnicycleQuartic::ode(&[0.0; 3], &[0.0; 2], &[], &mut out), Err(ModelError::NoOde));
}
