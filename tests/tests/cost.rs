//! The cost the solver reports (`cost` at the linearization point,
//! `objective` at the trajectories) is the declared one: weighted residuals
//! against their references, general costs, the arrival cost, written out
//! here; and the Levenberg-Marquardt term damps the step as it says.

use ocp_runtime::{ocp, Globalization, Hessian, KktTolerances, RtiSolver, SolverSettings, Termination};

ocp! {
    /// Least squares, general stage and terminal costs.
    pub struct Costly;
    horizon = 3;
    state p, v;
    control a;
    dynamics discrete {
        next(p) = p + 0.1 * v;
        next(v) = v + 0.1 * sin(a);
    }
    stage_residual { p; v * a; a; }
    terminal_residual { p + v; v; }
    stage_cost { cos(p) * sq(a); }
    terminal_cost { exp(v); }
}

const N: usize = 3;

/// The trajectories every test starts from.
fn guess() -> ([[f64; 2]; N + 1], [f64; N]) {
    ([[0.3, -0.2], [0.5, 0.1], [-0.4, 0.7], [0.2, -0.6]], [0.8, -0.3, 0.45])
}

/// `r' W r` for a column-major `W`.
fn weighted(r: &[f64], w: &[f64]) -> f64 {
    let n = r.len();
    (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).map(|(i, j)| r[i] * w[i + j * n] * r[j]).sum()
}

fn written_out(yref: [f64; 3], w: &[f64; 9], yref_n: [f64; 2], w_n: &[f64; 4], arrival: Option<([f64; 2], [f64; 4])>) -> f64 {
    let (x, u) = guess();
    let mut cost = 0.0;
    for k in 0..N {
        let [p, v] = x[k];
        let r = [p - yref[0], v * u[k] - yref[1], u[k] - yref[2]];
        cost += weighted(&r, w) + p.cos() * u[k] * u[k];
    }
    let [p, v] = x[N];
    cost += weighted(&[p + v - yref_n[0], v - yref_n[1]], w_n) + v.exp();
    if let Some((x_hat, a)) = arrival {
        cost += weighted(&[x[0][0] - x_hat[0], x[0][1] - x_hat[1]], &a);
    }
    cost
}

fn with_guess(settings: SolverSettings) -> RtiSolver<Costly> {
    let mut s = RtiSolver::<Costly>::new(settings).unwrap();
    let (x, u) = guess();
    for k in 0..=N {
        s.set_state_guess(k, &x[k]).unwrap();
        if k < N {
            s.set_control_guess(k, &[u[k]]).unwrap();
        }
    }
    s
}

#[test]
fn the_reported_cost_is_the_declared_one() {
    let (yref, yref_n) = ([0.1, -0.2, 0.05], [0.3, -0.1]);
    // Diagonal weights take one path through the linearization, full ones
    // another.
    let diagonal = ([2.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.5], [4.0, 0.0, 0.0, 1.5]);
    let full = ([2.0, 0.5, -0.2, 0.5, 3.0, 0.1, -0.2, 0.1, 0.5], [4.0, -1.0, -1.0, 1.5]);
    for (w, w_n) in [diagonal, full] {
        for arrival in [None, Some(([0.1, -0.3], [5.0, 1.0, 1.0, 2.0]))] {
            let mut s = with_guess(SolverSettings::default().free_initial_state(arrival.is_some()));
            s.set_weights(&w).unwrap();
            s.set_terminal_weight(&w_n).unwrap();
            for k in 0..N {
                s.set_reference(k, &yref).unwrap();
            }
            s.set_terminal_reference(&yref_n).unwrap();
            if let Some((x_hat, a)) = arrival {
                s.set_arrival_cost(&x_hat, &a).unwrap();
            }
            let want = written_out(yref, &w, yref_n, &w_n, arrival);
            s.prepare().unwrap();
            assert!((s.cost() - want).abs() < 1e-12 * want.abs(), "{w:?}, {arrival:?}: {} against {want}", s.cost());
            let objective = s.objective().unwrap();
            assert!((objective - want).abs() < 1e-12 * want.abs(), "{w:?}, {arrival:?}: {objective} against {want}");
        }
    }
}

#[test]
fn the_levenberg_marquardt_term_shortens_the_step() {
    // From a simulated guess (no defects to close) the step is the
    // Gauss-Newton one, shrinking as mu grows on the Hessian's diagonal, to
    // about the gradient over mu (measured: 0.41, 0.28 and 8.2e-5 at mu =
    // 0, 1 and 1e4).
    let x0 = [0.3, -0.2];
    let step = |mu: f64| {
        let mut s = RtiSolver::<Costly>::new(SolverSettings::default().levenberg_marquardt(mu)).unwrap();
        s.initialize_by_simulation(&x0, &[0.4]).unwrap();
        s.feedback(&x0).unwrap();
        (0..N).map(|k| (s.control_at(k).unwrap()[0] - 0.4).abs()).fold(0.0, f64::max)
    };
    let (plain, damped, heavy) = (step(0.0), step(1.0), step(1e4));
    assert!(damped < plain && heavy < 1e-3 && heavy > 0.0, "{plain} {damped} {heavy}");
}

ocp! {
    /// Linear least squares over two stages: the damped step has a closed form.
    pub struct Damped;
    horizon = 2;
    state p;
    control a;
    dynamics discrete { next(p) = p + a; }
    stage_residual { p - 1.0; a; }
    terminal_residual { p - 1.0; }
}

#[test]
fn the_levenberg_marquardt_term_damps_every_block() {
    // From zero, with p_1 = a_0 and p_2 = a_0 + a_1, the QP minimizes
    // (c/2)(a_0^2 + a_1^2 + p_1^2 + p_2^2) - p_1 - p_2 with c = 1 + mu on
    // every block, the states' and the terminal one's included:
    // a_0 = 3 / (5c), a_1 = 1 / (5c).
    for mu in [0.0, 0.5, 4.0] {
        let mut s = RtiSolver::<Damped>::new(SolverSettings::default().levenberg_marquardt(mu)).unwrap();
        assert!(s.feedback(&[0.0]).unwrap().step_taken);
        let c = 1.0 + mu;
        let (a0, a1) = (s.control_at(0).unwrap()[0], s.control_at(1).unwrap()[0]);
        assert!((a0 - 3.0 / (5.0 * c)).abs() < 1e-9 && (a1 - 1.0 / (5.0 * c)).abs() < 1e-9, "mu {mu}: {a0} {a1}");
    }
}

ocp! {
    /// The control's only curvature is a general stage cost (no terminal
    /// one): the Gauss-Newton QP must take the cost's Hessian from it.
    pub struct StageCostOnly;
    horizon = 4;
    state p;
    control a;
    dynamics discrete { next(p) = p + 0.1 * a; }
    stage_residual { p - 1.0; }
    terminal_residual { p - 1.0; }
    stage_cost { 0.01 * sq(a) + 0.001 * sq(sq(a)); }
}

/// Gauss-Newton full steps until every KKT residual is within `tol`.
fn gauss_newton_to_residuals(tol: f64) -> SolverSettings {
    SolverSettings::default()
        .solve_hessian(Hessian::GaussNewton)
        .globalization(Globalization::FullStep)
        .termination(Termination::Residuals(KktTolerances::all(tol)))
}

#[test]
fn a_general_stage_cost_alone_shapes_the_gauss_newton_step() {
    let settings = gauss_newton_to_residuals(1e-10);
    let mut s = RtiSolver::<StageCostOnly>::new(settings).unwrap();
    let report = s.solve(&[0.0]).unwrap();
    let r = report.residuals;
    assert!(report.converged && r.stationarity < 1e-8, "{report:?}");
    // Pushing towards p = 1, less at each stage.
    let u: Vec<f64> = s.controls().iter().copied().collect();
    assert!(u.windows(2).all(|w| w[0] > w[1] && w[1] > 0.0), "{u:?}");
}

ocp! {
    /// Linear dynamics, quadratic costs, the terminal one general: the QP
    /// is the problem, so one step with the cost's Hessian solves it.
    pub struct TerminalCostOnly;
    horizon = 4;
    state p, v;
    control a;
    dynamics discrete {
        next(p) = p + 0.1 * v;
        next(v) = v + 0.1 * a;
    }
    stage_residual { a; }
    terminal_residual { v; }
    terminal_cost { 10.0 * sq(p - 1.0); }
}

#[test]
fn a_quadratic_terminal_cost_is_solved_in_one_step() {
    let settings = gauss_newton_to_residuals(1e-9);
    let mut s = RtiSolver::<TerminalCostOnly>::new(settings).unwrap();
    let report = s.solve(&[0.0, 0.0]).unwrap();
    // One step, then the test at the point it reached.
    assert!(report.converged && report.iterations == 1, "{report:?}");
}

#[test]
fn diagonal_weights_take_a_shortcut_to_the_same_step() {
    // A weight with a 1e-300 off the diagonal is not diagonal: its blocks
    // take the dense products, the diagonal one the structural pairs (the
    // residual v a couples a state and the control).
    let diagonal = [2.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.5];
    let mut nearly = diagonal;
    (nearly[1], nearly[3]) = (1e-300, 1e-300);
    let plans: Vec<Vec<f64>> = [diagonal, nearly]
        .iter()
        .map(|w| {
            let mut s = with_guess(SolverSettings::default());
            s.set_weights(w).unwrap();
            s.set_terminal_weight(&[4.0, 0.0, 0.0, 1.5]).unwrap();
            s.feedback(&guess().0[0]).unwrap();
            s.controls().iter().chain(s.states().iter()).copied().collect()
        })
        .collect();
    let apart = plans[0].iter().zip(&plans[1]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(apart < 1e-12, "{apart:e}");
}
