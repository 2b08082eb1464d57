//! Every function `ocp!` emits for S1 and S5, and every Jacobian, against
//! central finite differences at many random points; the integrators and
//! the exact unicycle map against independent hand-written versions.

use generated_examples::models::chain::{chain_line, Chain4, CHAIN_TARGET_END};
use generated_examples::models::gallery::{CartPole, Quadrotor, QUADROTOR_HOVER, QUADROTOR_X0};
use generated_examples::models::{AerialMpcS1, AerialMpcS2, UnicycleQuadratic, UnicycleQuartic};
use ocp_runtime::{ModelError, OcpModel};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// A function of (x, u) into an output vector.
type Eval<'a> = dyn Fn(&[f64], &[f64], &mut [f64]) + 'a;

/// Compares an analytic column-major Jacobian with central differences of `f`
/// in the inputs `z` (`which` = 0 for x, 1 for u). Entries outside the
/// declared sparsity must be untouched (they hold NaN on entry) and the true
/// derivative there must vanish.
#[allow(clippy::too_many_arguments, reason = "a test helper: the point, the block and its sparsity, spelled at each call")]
fn check_jacobian(label: &str, f: &Eval, x: &[f64], u: &[f64], which: usize, rows: usize, jac: &[f64], nz: &[usize]) {
    let cols = if which == 0 { x.len() } else { u.len() };
    assert_eq!(jac.len(), rows * cols);
    let mut fp = vec![0.0; rows];
    let mut fm = vec![0.0; rows];
    for j in 0..cols {
        let (mut xp, mut up) = (x.to_vec(), u.to_vec());
        let (mut xm, mut um) = (x.to_vec(), u.to_vec());
        let base = if which == 0 { x[j] } else { u[j] };
        let h = 1e-6 * (1.0 + base.abs());
        if which == 0 {
            xp[j] += h;
            xm[j] -= h;
        } else {
            up[j] += h;
            um[j] -= h;
        }
        f(&xp, &up, &mut fp);
        f(&xm, &um, &mut fm);
        for i in 0..rows {
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            let k = i + j * rows;
            let got = if nz.contains(&k) {
                assert!(jac[k].is_finite(), "{label}: declared nonzero ({i},{j}) not written");
                jac[k]
            } else {
                assert!(jac[k].is_nan(), "{label}: entry ({i},{j}) outside the sparsity pattern was written");
                0.0
            };
            let tol = 1e-6 * (1.0 + fd.abs().max(got.abs()));
            assert!(
                (got - fd).abs() <= tol,
                "{label}: d out[{i}] / d {}[{j}] = {got}, finite differences say {fd}",
                if which == 0 { "x" } else { "u" }
            );
        }
    }
}

/// Checks all emitted functions of `M` at one point.
fn check_point<M: OcpModel>(x: &[f64], u: &[f64], p: &[f64]) {
    let (nx, nu) = (M::NX, M::NU);
    let name = M::NAME;
    // Dynamics: the value from `dynamics_jac` equals `dynamics`.
    let mut f = vec![0.0; nx];
    M::dynamics(x, u, p, &mut f).unwrap();
    let mut f2 = vec![0.0; nx];
    let mut a = vec![f64::NAN; nx * nx];
    let mut b = vec![f64::NAN; nx * nu];
    M::dynamics_jac(x, u, p, &mut f2, &mut a, &mut b).unwrap();
    assert_eq!(f, f2, "{name}: dynamics and dynamics_jac disagree");
    let dynf = |x: &[f64], u: &[f64], out: &mut [f64]| M::dynamics(x, u, p, out).unwrap();
    check_jacobian(&format!("{name} dF/dx"), &dynf, x, u, 0, nx, &a, M::DYNAMICS_JAC_X_NZ);
    check_jacobian(&format!("{name} dF/du"), &dynf, x, u, 1, nx, &b, M::DYNAMICS_JAC_U_NZ);

    // Stage residual.
    let ny = M::NY;
    let mut r = vec![0.0; ny];
    M::stage_residual(x, u, p, &mut r).unwrap();
    let mut r2 = vec![0.0; ny];
    let mut jx = vec![f64::NAN; ny * nx];
    let mut ju = vec![f64::NAN; ny * nu];
    M::stage_residual_jac(x, u, p, &mut r2, &mut jx, &mut ju).unwrap();
    assert_eq!(r, r2);
    let res = |x: &[f64], u: &[f64], out: &mut [f64]| M::stage_residual(x, u, p, out).unwrap();
    check_jacobian(&format!("{name} dr/dx"), &res, x, u, 0, ny, &jx, M::STAGE_JAC_X_NZ);
    check_jacobian(&format!("{name} dr/du"), &res, x, u, 1, ny, &ju, M::STAGE_JAC_U_NZ);

    // Terminal residual.
    let nyn = M::NYN;
    let mut rn = vec![0.0; nyn];
    let mut jxn = vec![f64::NAN; nyn * nx];
    M::terminal_residual_jac(x, p, &mut rn, &mut jxn).unwrap();
    let tres = |x: &[f64], _u: &[f64], out: &mut [f64]| M::terminal_residual(x, p, out).unwrap();
    check_jacobian(&format!("{name} drN/dx"), &tres, x, u, 0, nyn, &jxn, M::TERMINAL_JAC_X_NZ);

    // Path constraints.
    let ng = M::NG;
    let mut g = vec![0.0; ng];
    let mut gx = vec![f64::NAN; ng * nx];
    let mut gu = vec![f64::NAN; ng * nu];
    M::path_constraints_jac(x, u, p, &mut g, &mut gx, &mut gu).unwrap();
    let pc = |x: &[f64], u: &[f64], out: &mut [f64]| M::path_constraints(x, u, p, out).unwrap();
    check_jacobian(&format!("{name} dg/dx"), &pc, x, u, 0, ng, &gx, M::PATH_JAC_X_NZ);
    check_jacobian(&format!("{name} dg/du"), &pc, x, u, 1, ng, &gu, M::PATH_JAC_U_NZ);

    // Terminal constraints.
    let ngn = M::NGN;
    let mut gn = vec![0.0; ngn];
    let mut gxn = vec![f64::NAN; ngn * nx];
    M::terminal_constraints_jac(x, p, &mut gn, &mut gxn).unwrap();
    let tc = |x: &[f64], _u: &[f64], out: &mut [f64]| M::terminal_constraints(x, p, out).unwrap();
    check_jacobian(&format!("{name} dgN/dx"), &tc, x, u, 0, ngn, &gxn, M::TERMINAL_CONSTRAINT_JAC_X_NZ);

    // Rows the macro found to have constant coefficients (the QP takes
    // them once): the same Jacobian at another point.
    let shift = |v: &[f64], by: f64| v.iter().map(|a| a + by).collect::<Vec<_>>();
    let (x2, u2, p2) = (shift(x, 1.3), shift(u, -0.4), shift(p, 0.2));
    let (mut gx2, mut gu2, mut gxn2) = (vec![f64::NAN; ng * nx], vec![f64::NAN; ng * nu], vec![f64::NAN; ngn * nx]);
    M::path_constraints_jac(&x2, &u2, &p2, &mut g, &mut gx2, &mut gu2).unwrap();
    M::terminal_constraints_jac(&x2, &p2, &mut gn, &mut gxn2).unwrap();
    // Bits: the entries outside the structure stay at their NaN fill.
    let row = |m: &[f64], rows: usize, i: usize| m.iter().skip(i).step_by(rows.max(1)).map(|v| v.to_bits()).collect::<Vec<_>>();
    for (i, _) in M::PATH_JAC_CONSTANT.iter().enumerate().filter(|(_, &c)| c) {
        assert_eq!(row(&gx, ng, i), row(&gx2, ng, i), "{name}: path row {i} is flagged constant");
        assert_eq!(row(&gu, ng, i), row(&gu2, ng, i), "{name}: path row {i} is flagged constant");
    }
    for (i, _) in M::TERMINAL_CONSTRAINT_JAC_CONSTANT.iter().enumerate().filter(|(_, &c)| c) {
        assert_eq!(row(&gxn, ngn, i), row(&gxn2, ngn, i), "{name}: terminal row {i} is flagged constant");
    }
}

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

ocp_macros::ocp! {
    /// Every function of the language in emitted code: one residual row
    /// each (arguments kept inside their domains at the test's points:
    /// |x|, |u| < 0.5, w > 0.5), a path row with `if` and a terminal row.
    pub struct AllFunctions;
    horizon = 3;
    state x, y, w;
    control u;
    dynamics discrete {
        next(x) = x + 0.1 * tanh(u);
        next(y) = y + 0.1 * sinh(x) * cosh(u);
        next(w) = w * exp(0.01 * u);
    }
    stage_residual {
        sin(x) * cos(y); tan(x + u); asin(x); acos(y * u); atan(x * y);
        atan2(y, w); sinh(u); cosh(x); tanh(x * u); exp(x - u); ln(w);
        sqrt(w + x * x); abs(x - 0.7); sabs(u, 1e-3); sq(x + u);
        pow(w, y); powi(x + u, 3); powi(w, -2);
    }
    terminal_residual { ln(w) * exp(y); sqrt(w); }
    path_constraints { if x > y { x * u } else { sq(y) + u } <= 1.0; }
    terminal_constraints { atan2(x, w) <= 1.0; }
}

#[test]
fn every_function_of_the_language_is_emitted_right() {
    let mut rng = StdRng::seed_from_u64(11);
    for _ in 0..200 {
        let (x, y, w, u): (f64, f64, f64, f64) =
            (rng.gen_range(-0.45..0.45), rng.gen_range(-0.45..0.45), rng.gen_range(0.6..2.0), rng.gen_range(-0.45..0.45));
        // The values, against the same formulas in Rust.
        let want = [
            x.sin() * y.cos(),
            (x + u).tan(),
            x.asin(),
            (y * u).acos(),
            (x * y).atan(),
            y.atan2(w),
            u.sinh(),
            x.cosh(),
            (x * u).tanh(),
            (x - u).exp(),
            w.ln(),
            (w + x * x).sqrt(),
            (x - 0.7).abs(),
            (u * u + 1e-3).sqrt(),
            (x + u).powi(2),
            w.powf(y),
            (x + u).powi(3),
            w.powi(-2),
        ];
        let mut r = [0.0; 18];
        AllFunctions::stage_residual(&[x, y, w], &[u], &[], &mut r).unwrap();
        for (i, (got, want)) in r.iter().zip(want).enumerate() {
            assert!((got - want).abs() <= 1e-14 * (1.0 + want.abs()), "row {i}: {got} against {want}");
        }
        // The derivatives, against finite differences of the values.
        check_point::<AllFunctions>(&[x, y, w], &[u], &[]);
    }
}
