//! Emitted functions against central finite differences, shared by the
//! test files that check emitted code (each declares `mod support;`: a
//! module, not a crate, so that a file needs no more than `ocp-runtime`).

#![allow(dead_code, reason = "each test file uses a part: Jacobians, Hessians or both")]

use ocp_runtime::OcpModel;
use rand::rngs::StdRng;
use rand::Rng;

/// A function of (x, u) into an output vector.
type Eval<'a> = dyn Fn(&[f64], &[f64], &mut [f64]) + 'a;

/// Compares an analytic column-major Jacobian with central differences of `f`
/// in the inputs `z` (`which` = 0 for x, 1 for u). Entries outside the
/// declared sparsity must be untouched (they hold NaN on entry) and the true
/// derivative there must vanish.
#[allow(clippy::too_many_arguments, reason = "a test helper: the point, the block and its sparsity, spelled at each call")]
pub fn check_jacobian(label: &str, f: &Eval, x: &[f64], u: &[f64], which: usize, rows: usize, jac: &[f64], nz: &[usize]) {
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
pub fn check_point<M: OcpModel>(x: &[f64], u: &[f64], p: &[f64]) {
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

/// The gradient in `(x, u)` (or `x` alone, `terminal`) of the Lagrangian
/// `sum_i lam_i f_i` from the emitted Jacobians, in the Hessians' order.
pub fn lagrangian_gradient<M: OcpModel>(terminal: bool, x: &[f64], u: &[f64], p: &[f64], lam: &[f64]) -> Vec<f64> {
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
pub fn check_hessians<M: OcpModel>(x: &[f64], u: &[f64], p: &[f64], rng: &mut StdRng) {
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
