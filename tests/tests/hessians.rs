//! The exact Hessians `ocp!` emits, against central differences of the
//! gradients of the Lagrangian formed from the emitted Jacobians, at random
//! points and multipliers: on the Chapter 6 model, S7's, the gallery's, and a
//! model with every function of the language and general costs.

use generated_examples::models::chain::{chain_line, Chain4, CHAIN_TARGET_END};
use generated_examples::models::gallery::{CartPole, Obstacle, Quadrotor, QUADROTOR_HOVER, QUADROTOR_X0};
use generated_examples::models::grid_robot::{stage_parameters, OTHERS};
use generated_examples::models::{AerialMpcS1, GridRobot, GridRobotRelaxed};
use ocp_runtime::{ocp, OcpModel};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

ocp! {
    /// Every function of the language in the dynamics, the residuals, the
    /// general costs and the constraints (arguments kept in their domains).
    pub struct Curved;
    horizon = 3;
    state x, y, w;
    control u;
    param a;
    dynamics ode(rk4, dt = 0.1, steps = 2) {
        der(x) = tanh(u) * cos(y) + a * x;
        der(y) = sinh(x) * cosh(u) - atan2(y, w);
        der(w) = w * exp(0.1 * u) - sqrt(w + x * x);
    }
    stage_residual { sin(x) * cos(y); tan(x + u); asin(x); acos(y * u); atan(x * y); ln(w); sabs(u, 1e-3); pow(w, y); }
    terminal_residual { ln(w) * exp(y); powi(x - y, 3); }
    stage_cost { -u * y * w; sq(x * u) / w; if x > y { x * u } else { sq(y) + u }; }
    terminal_cost { -x * y * w; powi(w, -2); }
    path_constraints { sq(x) + y * u <= 1.0; abs(x - 0.7) * w >= -5.0; }
    terminal_constraints { atan2(x, w) <= 1.0; x * y * w <= 3.0; }
}

/// The gradient in `(x, u)` (or `x` alone, `terminal`) of the Lagrangian
/// `sum_i lam_i f_i` from the emitted Jacobians, in the Hessians' order.
fn lagrangian_gradient<M: OcpModel>(terminal: bool, x: &[f64], u: &[f64], p: &[f64], lam: &[f64]) -> Vec<f64> {
    let (nx, nu) = (M::NX, M::NU);
    let nz = if terminal { nx } else { nx + nu };
    let mut grad = vec![0.0; nz];
    // Adds lam' J for a row-major-in-lam, column-major Jacobian pair.
    let mut add = |lam: &[f64], jx: &[f64], ju: &[f64]| {
        let rows = lam.len();
        for (j, g) in grad.iter_mut().enumerate() {
            let (jac, col) = if j < nx { (jx, j) } else { (ju, j - nx) };
            *g += (0..rows).map(|i| lam[i] * jac[i + col * rows]).sum::<f64>();
        }
    };
    if terminal {
        let (nyn, ngn) = (M::NYN, M::NGN);
        let (mut r, mut jx) = (vec![0.0; nyn], vec![0.0; nyn * nx]);
        M::terminal_residual_jac(x, p, &mut r, &mut jx).unwrap();
        add(&lam[..nyn], &jx, &[]);
        let (mut v, mut gx) = ([0.0], vec![0.0; nx]);
        M::terminal_cost_grad(x, p, &mut v, &mut gx).unwrap();
        add(&lam[nyn..nyn + 1], &gx, &[]);
        let (mut g, mut gjx) = (vec![0.0; ngn], vec![0.0; ngn * nx]);
        M::terminal_constraints_jac(x, p, &mut g, &mut gjx).unwrap();
        add(&lam[nyn + 1..], &gjx, &[]);
    } else {
        let (ny, ng) = (M::NY, M::NG);
        let (mut r, mut jx, mut ju) = (vec![0.0; ny], vec![0.0; ny * nx], vec![0.0; ny * nu]);
        M::stage_residual_jac(x, u, p, &mut r, &mut jx, &mut ju).unwrap();
        add(&lam[..ny], &jx, &ju);
        let (mut v, mut gx, mut gu) = ([0.0], vec![0.0; nx], vec![0.0; nu]);
        M::stage_cost_grad(x, u, p, &mut v, &mut gx, &mut gu).unwrap();
        add(&lam[ny..ny + 1], &gx, &gu);
        let (mut f, mut a, mut b) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * nu]);
        M::dynamics_jac(x, u, p, &mut f, &mut a, &mut b).unwrap();
        add(&lam[ny + 1..ny + 1 + nx], &a, &b);
        let (mut g, mut gjx, mut gju) = (vec![0.0; ng], vec![0.0; ng * nx], vec![0.0; ng * nu]);
        M::path_constraints_jac(x, u, p, &mut g, &mut gjx, &mut gju).unwrap();
        add(&lam[ny + 1 + nx..], &gjx, &gju);
    }
    grad
}

/// Checks both emitted Hessians of `M` at one point: symmetric, written
/// exactly at their declared nonzeros, and equal to central differences of
/// the Lagrangian's gradient.
fn check_point<M: OcpModel>(x: &[f64], u: &[f64], p: &[f64], rng: &mut StdRng) {
    assert!(M::HAS_EXACT_HESSIAN, "{}", M::NAME);
    for terminal in [false, true] {
        let nz = if terminal { M::NX } else { M::NX + M::NU };
        let nlam = if terminal { M::TERMINAL_MULTIPLIERS } else { M::STAGE_MULTIPLIERS };
        let lam: Vec<f64> = (0..nlam).map(|_| rng.gen_range(-2.0..2.0)).collect();
        let mut hess = vec![f64::NAN; nz * nz];
        let pattern = if terminal {
            M::terminal_hessian(x, p, &lam, &mut hess).unwrap();
            M::TERMINAL_HESSIAN_NZ
        } else {
            M::stage_hessian(x, u, p, &lam, &mut hess).unwrap();
            M::STAGE_HESSIAN_NZ
        };
        let label = format!("{} {}", M::NAME, if terminal { "terminal" } else { "stage" });
        for j in 0..nz {
            let h = 1e-5;
            let (mut zp, mut zm) = ([x, u].concat(), [x, u].concat());
            zp[j] += h;
            zm[j] -= h;
            let (xp, up) = zp.split_at(M::NX);
            let (xm, um) = zm.split_at(M::NX);
            let gp = lagrangian_gradient::<M>(terminal, xp, up, p, &lam);
            let gm = lagrangian_gradient::<M>(terminal, xm, um, p, &lam);
            for i in 0..nz {
                let fd = (gp[i] - gm[i]) / (2.0 * h);
                let e = i + j * nz;
                let got = if pattern.contains(&e) {
                    assert_eq!(hess[e].to_bits(), hess[j + i * nz].to_bits(), "{label}: ({i}, {j}) not symmetric");
                    hess[e]
                } else {
                    assert!(hess[e].is_nan(), "{label}: ({i}, {j}) outside the pattern was written");
                    0.0
                };
                assert!((got - fd).abs() <= 1e-5 * (1.0 + fd.abs()), "{label}: H({i}, {j}) = {got}, differences say {fd}");
            }
        }
    }
}

#[test]
fn every_function_of_the_language_has_the_right_second_derivatives() {
    let mut rng = StdRng::seed_from_u64(5);
    for _ in 0..100 {
        let x = [rng.gen_range(-0.45..0.45), rng.gen_range(-0.45..0.45), rng.gen_range(0.6..2.0)];
        let u = [rng.gen_range(-0.45..0.45)];
        let p = [rng.gen_range(-1.0..1.0)];
        check_point::<Curved>(&x, &u, &p, &mut rng);
    }
    const { assert!(Curved::HAS_STAGE_COST && Curved::HAS_TERMINAL_COST) };
    // The costs are the sums of their rows.
    let (x, u) = ([0.3, -0.2, 1.5], [0.4]);
    let mut v = [0.0];
    Curved::stage_cost(&x, &u, &[0.0], &mut v).unwrap();
    let want = -0.4 * -0.2 * 1.5 + (0.3f64 * 0.4).powi(2) / 1.5 + 0.3 * 0.4;
    assert!((v[0] - want).abs() < 1e-14, "{} against {want}", v[0]);
}

#[test]
fn the_chapter6_and_gallery_models_have_the_right_second_derivatives() {
    let mut rng = StdRng::seed_from_u64(6);
    for _ in 0..20 {
        let x: Vec<f64> = (0..12).map(|_| rng.gen_range(-2.0..2.0)).collect();
        let u: Vec<f64> = (0..9).map(|_| rng.gen_range(-0.7..0.7)).collect();
        let p: Vec<f64> = (0..5).map(|_| rng.gen_range(-0.3..0.3)).collect();
        check_point::<AerialMpcS1>(&x, &u, &p, &mut rng);
        let x: Vec<f64> = (0..4).map(|_| rng.gen_range(-3.0..3.0)).collect();
        check_point::<CartPole>(&x, &[rng.gen_range(-20.0..20.0)], &[], &mut rng);
        let x: Vec<f64> = (0..3).map(|_| rng.gen_range(-3.0..3.0)).collect();
        check_point::<Obstacle>(&x, &[rng.gen_range(-1.0..1.0), rng.gen_range(-2.0..2.0)], &[], &mut rng);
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
        check_point::<GridRobot>(&x, &u, &p, &mut rng);
        check_point::<GridRobotRelaxed>(&x, &u, &p, &mut rng);
    }
    // Hessians split into several emitted functions (more than 1000
    // operations each): the quadrotor near hover, four masses near a line.
    for _ in 0..5 {
        let x: Vec<f64> = QUADROTOR_X0.iter().map(|v| v + rng.gen_range(-0.5..0.5)).collect();
        let t: Vec<f64> = (0..4).map(|_| QUADROTOR_HOVER + rng.gen_range(-1.0..1.0)).collect();
        check_point::<Quadrotor>(&x, &t, &[], &mut rng);
        let x: Vec<f64> = chain_line(4, CHAIN_TARGET_END).iter().map(|v| v + rng.gen_range(-0.005..0.005)).collect();
        let u: Vec<f64> = (0..3).map(|_| rng.gen_range(-0.5..0.5)).collect();
        check_point::<Chain4>(&x, &u, &[], &mut rng);
    }
    // Models without a general cost say so.
    const { assert!(!CartPole::HAS_STAGE_COST && !CartPole::HAS_TERMINAL_COST) };
}
