//! The RTI solver against independent references: the discrete LQR for an
//! unconstrained linear-quadratic problem, and a dense full-space QP built
//! here (with clarabel called directly) when bounds are active.

use nalgebra::{DMatrix, DVector};
use ocp_macros::ocp;
use ocp_runtime::{ClarabelSettings, OcpModel, QpSettings, RiccatiSettings, RtiSolver, SolverSettings};

/// Every QP path we ship.
fn all_paths() -> [QpSettings; 3] {
    [ClarabelSettings::condensed().into(), ClarabelSettings::sparse().into(), RiccatiSettings::default().into()]
}

/// The Riccati back end at tolerance `tol`; clarabel keeps its own (1e-10).
fn with_tolerance(qp: QpSettings, tol: f64) -> QpSettings {
    match qp {
        QpSettings::Riccati(r) => r.tolerance(tol).into(),
        other => other,
    }
}

const A: [[f64; 3]; 3] = [[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [0.05, 0.0, 0.98]];
const B: [[f64; 2]; 3] = [[0.0, 0.0], [0.1, 0.0], [0.02, 0.1]];

ocp! {
    /// x+ = A x + B u, no constraints.
    pub struct Linear;
    horizon = 12;
    state x0, x1, x2;
    control u0, u1;
    dynamics discrete {
        next(x0) = x0 + 0.1 * x1;
        next(x1) = x1 + 0.1 * x2 + 0.1 * u0;
        next(x2) = 0.05 * x0 + 0.98 * x2 + 0.02 * u0 + 0.1 * u1;
    }
    stage_residual { x0; x1; x2; u0; u1; }
    terminal_residual { x0; x1; x2; }
}

ocp! {
    /// The same system with bounds that are active from `X0`.
    pub struct LinearBounded;
    horizon = 12;
    state x0, x1, x2;
    control u0, u1;
    dynamics discrete {
        next(x0) = x0 + 0.1 * x1;
        next(x1) = x1 + 0.1 * x2 + 0.1 * u0;
        next(x2) = 0.05 * x0 + 0.98 * x2 + 0.02 * u0 + 0.1 * u1;
    }
    stage_residual { x0; x1; x2; u0; u1; }
    terminal_residual { x0; x1; x2; }
    bounds {
        -0.5 <= u0 <= 0.5;
        -0.3 <= u1 <= 0.3;
        -0.4 <= x1 <= 2.0;
    }
}

const Q: [f64; 3] = [4.0, 1.0, 0.5];
const R: [f64; 2] = [0.3, 0.2];
const QF: [f64; 3] = [10.0, 5.0, 2.0];
const X0: [f64; 3] = [1.0, -0.5, 0.8];

fn mat_a() -> DMatrix<f64> {
    DMatrix::from_fn(3, 3, |i, j| A[i][j])
}
fn mat_b() -> DMatrix<f64> {
    DMatrix::from_fn(3, 2, |i, j| B[i][j])
}

fn configure<M: OcpModel>(s: &mut RtiSolver<M>) {
    let mut w = Q.to_vec();
    w.extend(R);
    s.set_weights_diagonal(&w).unwrap();
    s.set_terminal_weight_diagonal(&QF).unwrap();
}

/// Finite-horizon Riccati recursion: the optimal feedback gains.
fn lqr_controls(n: usize) -> (Vec<DVector<f64>>, Vec<DVector<f64>>) {
    let (a, b) = (mat_a(), mat_b());
    let q = DMatrix::from_diagonal(&DVector::from_column_slice(&Q));
    let r = DMatrix::from_diagonal(&DVector::from_column_slice(&R));
    let mut p = DMatrix::from_diagonal(&DVector::from_column_slice(&QF));
    let mut gains = vec![DMatrix::zeros(2, 3); n];
    for k in (0..n).rev() {
        let s = &r + b.transpose() * &p * &b;
        let k_gain = s.cholesky().unwrap().solve(&(b.transpose() * &p * &a));
        p = &q + a.transpose() * &p * (&a - &b * &k_gain);
        gains[k] = k_gain;
    }
    let mut x = DVector::from_column_slice(&X0);
    let (mut xs, mut us) = (vec![x.clone()], vec![]);
    for gain in &gains {
        let u = -gain * &x;
        x = &a * &x + &b * &u;
        us.push(u);
        xs.push(x.clone());
    }
    (xs, us)
}

#[test]
#[allow(clippy::needless_range_loop, reason = "`k` and `i` index the solver's stages and the reference's together")]
fn unconstrained_rti_equals_lqr() {
    let n = Linear::HORIZON;
    let (xs, us) = lqr_controls(n);
    for form in all_paths() {
        let mut s = RtiSolver::<Linear>::new(SolverSettings::default().qp(with_tolerance(form.clone(), 1e-11))).unwrap();
        configure(&mut s);
        // A linear-quadratic problem is solved by one Gauss-Newton step, from any guess.
        s.set_control_guess(3, &[0.7, -0.2]).unwrap();
        s.set_state_guess(5, &[1.0, 2.0, 3.0]).unwrap();
        s.prepare().unwrap();
        let rep = s.feedback(&X0).unwrap();
        assert!(rep.step_taken, "{form:?}: {rep:?}");
        for k in 0..n {
            for i in 0..2 {
                let err = (s.control_at(k).unwrap()[i] - us[k][i]).abs();
                assert!(err < 1e-9, "{form:?}: u[{k}][{i}] = {} vs LQR {} (err {err:e})", s.control_at(k).unwrap()[i], us[k][i]);
            }
        }
        for k in 0..=n {
            for i in 0..3 {
                assert!((s.state(k).unwrap()[i] - xs[k][i]).abs() < 1e-9, "{form:?}: x[{k}][{i}]");
            }
        }
        // A second iteration from the solution changes nothing: KKT ~ 0.
        let rep = s.solve(&X0).unwrap();
        assert!(rep.converged && rep.iterations == 1, "{rep:?}");
        assert!(rep.last.kkt < 1e-10, "{rep:?}");
    }
}

/// The same problem as a full-space QP in (x_0..x_N, u_0..u_{N-1}), built
/// here from A and B and solved by clarabel directly.
#[allow(clippy::needless_range_loop, reason = "`k`, `i` and `j` place stage blocks in the full-space matrix")]
fn dense_reference(n: usize) -> (Vec<f64>, Vec<f64>) {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::*;
    let (nx, nu) = (3, 2);
    let nv = (n + 1) * nx + n * nu;
    let xi = |k: usize, i: usize| k * nx + i;
    let ui = |k: usize, i: usize| (n + 1) * nx + k * nu + i;
    let mut p = DMatrix::<f64>::zeros(nv, nv);
    for k in 0..n {
        for i in 0..nx {
            p[(xi(k, i), xi(k, i))] = 2.0 * Q[i];
        }
        for i in 0..nu {
            p[(ui(k, i), ui(k, i))] = 2.0 * R[i];
        }
    }
    for i in 0..nx {
        p[(xi(n, i), xi(n, i))] = 2.0 * QF[i];
    }
    let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
    let mut eq = 0;
    for i in 0..nx {
        rows.push((vec![(xi(0, i), 1.0)], X0[i]));
        eq += 1;
    }
    for k in 0..n {
        for i in 0..nx {
            let mut r = vec![(xi(k + 1, i), 1.0)];
            for j in 0..nx {
                r.push((xi(k, j), -A[i][j]));
            }
            for j in 0..nu {
                r.push((ui(k, j), -B[i][j]));
            }
            rows.push((r, 0.0));
            eq += 1;
        }
    }
    for k in 0..n {
        for (i, lim) in [0.5, 0.3].into_iter().enumerate() {
            rows.push((vec![(ui(k, i), 1.0)], lim));
            rows.push((vec![(ui(k, i), -1.0)], lim));
        }
    }
    for k in 1..=n {
        rows.push((vec![(xi(k, 1), 1.0)], 2.0));
        rows.push((vec![(xi(k, 1), -1.0)], 0.4));
    }
    let m = rows.len();
    let mut a = DMatrix::<f64>::zeros(m, nv);
    let mut bvec = vec![0.0; m];
    for (r, (coefs, rhs)) in rows.iter().enumerate() {
        for &(c, v) in coefs {
            a[(r, c)] = v;
        }
        bvec[r] = *rhs;
    }
    let to_csc = |m: &DMatrix<f64>, upper: bool| {
        let (mut ii, mut jj, mut vv) = (vec![], vec![], vec![]);
        for j in 0..m.ncols() {
            for i in 0..m.nrows() {
                if m[(i, j)] != 0.0 && (!upper || i <= j) {
                    ii.push(i);
                    jj.push(j);
                    vv.push(m[(i, j)]);
                }
            }
        }
        CscMatrix::new_from_triplets(m.nrows(), m.ncols(), ii, jj, vv)
    };
    let settings = DefaultSettingsBuilder::default().verbose(false).tol_gap_abs(1e-12).tol_gap_rel(1e-12).tol_feas(1e-12).build().unwrap();
    let cones = [ZeroConeT(eq), NonnegativeConeT(m - eq)];
    let q = vec![0.0; nv];
    let mut solver = DefaultSolver::new(&to_csc(&p, true), &q, &to_csc(&a, false), &bvec, &cones, settings).unwrap();
    solver.solve();
    assert_eq!(solver.solution.status, SolverStatus::Solved);
    let x = solver.solution.x.clone();
    (x[..(n + 1) * nx].to_vec(), x[(n + 1) * nx..].to_vec())
}

#[test]
fn active_bounds_condensed_equals_sparse_equals_dense_reference() {
    let n = LinearBounded::HORIZON;
    let (xs_ref, us_ref) = dense_reference(n);
    let mut active = 0;
    for k in 0..n {
        if (us_ref[k * 2].abs() - 0.5).abs() < 1e-6 {
            active += 1;
        }
    }
    assert!(active >= 2, "the reference should have active control bounds, has {active}");
    let mut sols = Vec::new();
    for form in all_paths() {
        let mut s = RtiSolver::<LinearBounded>::new(SolverSettings::default().qp(with_tolerance(form.clone(), 1e-11))).unwrap();
        configure(&mut s);
        let rep = s.solve(&X0).unwrap();
        assert!(rep.last.step_taken, "{form:?}: {rep:?}");
        let mut worst: f64 = 0.0;
        for k in 0..n {
            for i in 0..2 {
                worst = worst.max((s.control_at(k).unwrap()[i] - us_ref[k * 2 + i]).abs());
            }
        }
        eprintln!("{form:?}: largest control error against the reference {worst:e}, {} QP iterations", rep.last.qp_iterations);
        for k in 0..n {
            for i in 0..2 {
                let got = s.control_at(k).unwrap()[i];
                let want = us_ref[k * 2 + i];
                assert!((got - want).abs() < 1e-6, "{form:?}: u[{k}][{i}] = {got} vs reference {want}");
            }
        }
        for k in 0..=n {
            for i in 0..3 {
                assert!((s.state(k).unwrap()[i] - xs_ref[k * 3 + i]).abs() < 1e-6, "{form:?}: x[{k}][{i}]");
            }
        }
        sols.push(s.controls().clone());
    }
    for (i, other) in sols.iter().enumerate().skip(1) {
        let diff = (&sols[0] - other).amax();
        assert!(diff < 1e-6, "path {i} differs from the condensed one by {diff:e}");
    }
}

ocp! {
    /// A unicycle past a soft keep-out disc that its straight path crosses.
    pub struct SoftObstacle;
    horizon = 25;
    const delta = 0.1;
    state x, y, theta;
    control v, w;
    param ox, oy;
    dynamics ode(rk4, dt = delta) {
        der(x) = v * cos(theta);
        der(y) = v * sin(theta);
        der(theta) = w;
    }
    stage_residual { x; y; theta; v; w; }
    terminal_residual { x; y; theta; }
    bounds { -0.6 <= v <= 0.6; -1.0 <= w <= 1.0; -1.0 <= y <= 1.0; }
    path_constraints(with_terminal) {
        soft(l1 = 50.0, l2 = 10.0) sq(x - ox) + sq(y - oy) >= 0.25;
    }
}

/// A closed loop on the condensed path; at every step the other paths get
/// the same guess and state, so each step compares them on the same QP.
fn assert_paths_agree<M: OcpModel>(x0: &[f64], p: &[f64], setup: &dyn Fn(&mut RtiSolver<M>), tol: f64) {
    let make = |form: &QpSettings| {
        let mut s = RtiSolver::<M>::new(SolverSettings::default().qp(with_tolerance(form.clone(), 1e-11))).unwrap();
        s.set_parameters_all(p).unwrap();
        setup(&mut s);
        s
    };
    let paths = all_paths();
    let mut solvers: Vec<_> = paths.iter().map(make).collect();
    solvers[0].initialize_by_simulation(x0, &vec![0.0; M::NU]).unwrap();
    let mut x = x0.to_vec();
    let mut worst = vec![0.0f64; paths.len()];
    for step in 0..8 {
        let (lead, others) = solvers.split_at_mut(1);
        let lead = &mut lead[0];
        for s in others.iter_mut() {
            for k in 0..=lead.horizon() {
                s.set_state_guess(k, lead.state(k).unwrap()).unwrap();
            }
            for k in 0..lead.horizon() {
                s.set_control_guess(k, lead.control_at(k).unwrap()).unwrap();
            }
        }
        let r = lead.feedback(&x).unwrap();
        assert!(r.step_taken, "{:?}: {r:?}", paths[0]);
        for (i, s) in others.iter_mut().enumerate() {
            let r = s.feedback(&x).unwrap();
            assert!(r.step_taken, "{:?}: {r:?}", paths[i + 1]);
            let diff = (lead.controls() - s.controls()).amax();
            worst[i + 1] = worst[i + 1].max(diff);
            assert!(diff < tol, "{}: step {step}, {:?} differs from the condensed path by {diff:e}", M::NAME, paths[i + 1]);
        }
        let mut next = vec![0.0; M::NX];
        M::dynamics(&x, lead.control(), p, &mut next).unwrap();
        x = next;
        lead.shift();
    }
    eprintln!("{}: largest control difference to the condensed path {worst:?}", M::NAME);
}

#[test]
fn paths_agree_with_soft_constraints() {
    let setup = |s: &mut RtiSolver<SoftObstacle>| {
        s.set_weights_diagonal(&[10.0, 10.0, 0.1, 1.0, 1.0]).unwrap();
        s.set_terminal_weight_diagonal(&[50.0, 50.0, 0.5]).unwrap();
        for k in 0..s.horizon() {
            s.set_reference(k, &[2.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        }
        s.set_terminal_reference(&[2.0, 0.0, 0.0]).unwrap();
    };
    assert_paths_agree::<SoftObstacle>(&[0.0, 0.05, 0.0], &[1.0, 0.0], &setup, 1e-5);
}

/// S1's weights, and a reference through the other robots' starts, which
/// forces the collision rows active.
fn s1_through_the_others(s: &mut RtiSolver<generated_examples::models::AerialMpcS1>) {
    let (w, wn) = generated_examples::scenarios::chapter6::stacked_weights(3, true);
    s.set_weights_diagonal(&w).unwrap();
    s.set_terminal_weight_diagonal(&wn).unwrap();
    let mut y = vec![1.0, 5.0, 1.0, -2.5, -1.0, 2.5, 0.5, 0.5, 0.5, 0.0, 0.0, 0.0];
    y.extend([0.0; 9]);
    for k in 0..s.horizon() {
        s.set_reference(k, &y).unwrap();
    }
    s.set_terminal_reference(&y[..12]).unwrap();
}

/// S1's initial state and parameters for the loops through the other robots.
const S1_X0: [f64; 12] = [5.0, 1.0, 1.0, -1.0, -2.5, 2.5, 0.0, 0.0, 1.0, 1.57, 0.0, -1.57];
const S1_P: [f64; 5] = [0.1, 0.0, 0.0, 0.0, 0.0];

/// An S1 solver with the reference through the others, started at
/// [`S1_X0`] by simulation.
fn s1_solver_through_the_others(settings: SolverSettings) -> RtiSolver<generated_examples::models::AerialMpcS1> {
    let mut s = RtiSolver::new(settings).unwrap();
    s1_through_the_others(&mut s);
    s.set_parameters_all(&S1_P).unwrap();
    s.initialize_by_simulation(&S1_X0, &[0.0; 9]).unwrap();
    s
}

#[test]
fn paths_agree_on_s1_with_collision_constraints() {
    use generated_examples::models::AerialMpcS1;
    let setup = s1_through_the_others;
    // The soft collision rows (exact penalty 1e4 on a cost near 1.6e4)
    // condition these QPs: clarabel's two forms alone differ by 1.3e-5.
    assert_paths_agree::<AerialMpcS1>(&S1_X0, &S1_P, &setup, 3e-5);
}

/// The defaults of the Riccati IPM (warm start from the shifted multipliers,
/// tolerance 1e-6, first factorization in the preparation) against clarabel
/// along clarabel's closed loop of 30 steps on S1 with the collision rows
/// active. Each step the IPM solvers shift (their multipliers with them) and
/// then take clarabel's guess, so all three solve the same QP: the controls
/// agree to what the tolerances allow, and the warm start does what it is
/// for, fewer iterations than a cold start, with no stalled step.
#[test]
fn warm_started_ipm_follows_the_reference_closed_loop() {
    use generated_examples::models::AerialMpcS1;
    let (x0, p) = (S1_X0, S1_P);
    let make = s1_solver_through_the_others;
    let mut lead = make(SolverSettings::default().qp(ClarabelSettings::sparse()));
    let mut warm = make(SolverSettings::default());
    let mut cold = make(SolverSettings::default().qp(RiccatiSettings::default().warm_start(false)));
    let mut x = x0.to_vec();
    let (mut worst, mut its_warm, mut its_cold, mut worst_step) = (0.0f64, 0, 0, 0);
    let mut next = vec![0.0; 12];
    for step in 0..30 {
        for s in [&mut warm, &mut cold] {
            for k in 0..=lead.horizon() {
                s.set_state_guess(k, lead.state(k).unwrap()).unwrap();
            }
            for k in 0..lead.horizon() {
                s.set_control_guess(k, lead.control_at(k).unwrap()).unwrap();
            }
        }
        let r = lead.feedback(&x).unwrap();
        assert!(r.step_taken);
        for (name, s, its) in [("warm", &mut warm, &mut its_warm), ("cold", &mut cold, &mut its_cold)] {
            let rs = s.feedback(&x).unwrap();
            assert!(rs.step_taken, "step {step}, {name}: {rs:?}");
            *its += rs.qp_iterations;
            if name == "warm" {
                worst_step = worst_step.max(rs.qp_iterations);
            }
            let diff = (lead.controls() - s.controls()).amax();
            worst = worst.max(diff);
            // clarabel's own two forms differ by 1.3e-5 on these QPs (above).
            assert!(diff < 3e-5, "step {step}, {name}: the IPM's controls differ from clarabel's by {diff:e}");
        }
        AerialMpcS1::dynamics(&x, lead.control(), &p, &mut next).unwrap();
        x.copy_from_slice(&next);
        for s in [&mut lead, &mut warm, &mut cold] {
            s.shift();
        }
    }
    eprintln!(
        "IPM at its defaults against clarabel: largest control difference {worst:e}; iterations warm {its_warm} \
         (worst step {worst_step}), cold {its_cold}"
    );
    assert!(its_warm * 5 < its_cold * 4, "the warm start saved too little: {its_warm} against {its_cold} iterations");
    assert!(worst_step < 40, "a warm-started step took {worst_step} iterations");
}

/// The speculative start (the last solve's active set kept, see
/// `ocp_runtime::qp::riccati_ipm::SPECULATIVE_FLOOR`) on the IPM's own
/// closed loop of 60 steps on S1 with the collision rows active: each step
/// clarabel takes the IPM's guess and solves the same QP. Where the
/// speculation converges (one or two Newton steps) it lands on clarabel's
/// solution; once the robots have met it does so on every step: where the
/// active set moves there (a row of the steps between 30 and 43 enters or
/// leaves), the active-set corrections of
/// `ocp_runtime::qp::riccati_ipm::SPECULATIVE_CORRECTIONS` find the new
/// one in the same step (without them, 6 of those 30 steps took 5 to 7
/// iterations).
#[test]
fn speculative_start_agrees_with_clarabel_on_its_own_loop() {
    use generated_examples::models::AerialMpcS1;
    let (x0, p) = (S1_X0, S1_P);
    let make = s1_solver_through_the_others;
    let mut ipm = make(SolverSettings::default());
    let mut reference = make(SolverSettings::default().qp(ClarabelSettings::sparse()));
    let mut x = x0.to_vec();
    let mut next = vec![0.0; 12];
    let (mut worst, mut worst_short, mut short, mut counted) = (0.0f64, 0.0f64, 0, 0);
    for step in 0..60 {
        for k in 0..=ipm.horizon() {
            reference.set_state_guess(k, ipm.state(k).unwrap()).unwrap();
        }
        for k in 0..ipm.horizon() {
            reference.set_control_guess(k, ipm.control_at(k).unwrap()).unwrap();
        }
        let r = reference.feedback(&x).unwrap();
        let ri = ipm.feedback(&x).unwrap();
        assert!(r.step_taken && ri.step_taken, "step {step}: {r:?} {ri:?}");
        let diff = (reference.controls() - ipm.controls()).amax();
        worst = worst.max(diff);
        // Step 30's QP is the worst conditioned: the ordinary warm start
        // (without speculation) is 4.05e-5 from clarabel there too.
        assert!(diff < 6e-5, "step {step}: the IPM's controls differ from clarabel's by {diff:e}");
        if ri.qp_iterations <= 2 {
            worst_short = worst_short.max(diff);
            assert!(diff < 1e-6, "step {step}: a speculative solve is {diff:e} from clarabel's");
        }
        if step >= 30 {
            counted += 1;
            short += (ri.qp_iterations <= 2) as usize;
        }
        AerialMpcS1::dynamics(&x, ipm.control(), &p, &mut next).unwrap();
        x.copy_from_slice(&next);
        ipm.shift();
        reference.shift();
    }
    eprintln!(
        "speculative start: largest control difference {worst:e} ({worst_short:e} on steps of one or two Newton \
         steps); {short} of the last {counted} steps took one or two"
    );
    assert!(short == counted, "only {short} of {counted} steps took one or two Newton steps");
}

#[test]
fn a_solve_ending_on_a_softened_row_converges_on_the_step_measure() {
    // The penalty is cheap enough that the optimum cuts through the disc,
    // so a soft row is violated where the solve ends. The step measure
    // must count that row's slack from the violation it already has:
    // counted from zero (the QP's slack is the whole violation) it stayed
    // at 12.7 on every path, and no solve converged in 200 iterations.
    let new = |qp: QpSettings| {
        let settings = SolverSettings::default().kkt_tolerance(1e-8).max_iterations(200).qp(with_tolerance(qp, 1e-10));
        let mut s = RtiSolver::<SoftObstacle>::new(settings).unwrap();
        s.set_weights_diagonal(&[10.0, 10.0, 0.1, 1.0, 1.0]).unwrap();
        s.set_terminal_weight_diagonal(&[50.0, 50.0, 0.5]).unwrap();
        for k in 0..s.horizon() {
            s.set_reference(k, &[2.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        }
        s.set_terminal_reference(&[2.0, 0.0, 0.0]).unwrap();
        s.set_parameters_all(&[1.0, 0.0]).unwrap();
        s
    };
    let x0 = [0.0, 0.05, 0.0];
    let mut riccati = new(RiccatiSettings::default().into());
    riccati.initialize_by_simulation(&x0, &[0.3, 0.0]).unwrap();
    let r = riccati.solve(&x0).unwrap();
    assert!(r.converged && r.iterations <= 30, "{r:?}");
    assert!(r.last.max_slack > 1e-2, "no row softened at the solution ({:e}), so nothing is tested", r.last.max_slack);
    assert!(
        r.residuals.stationarity < 1e-8 && r.residuals.equality < 1e-8,
        "converged by the measure, not by the residuals: {:?}",
        r.residuals
    );
    let objective = riccati.objective().unwrap();
    // Clarabel's paths, started at that solution, must say so at once.
    for qp in &all_paths()[..2] {
        let mut s = new(qp.clone());
        for k in 0..=riccati.horizon() {
            s.set_state_guess(k, riccati.state(k).unwrap()).unwrap();
        }
        for k in 0..riccati.horizon() {
            s.set_control_guess(k, riccati.control_at(k).unwrap()).unwrap();
        }
        let r = s.solve(&x0).unwrap();
        assert!(r.converged && r.iterations <= 3, "{qp:?}: {r:?}");
        let gap = (s.objective().unwrap() - objective).abs();
        assert!(gap < 1e-8 * objective, "{qp:?}: objective {gap:e} from the Riccati path's");
    }
}
