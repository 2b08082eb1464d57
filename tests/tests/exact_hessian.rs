//! The exact Hessian that `solve` assembles (the residuals', the general
//! cost's, the dynamics' and the active constraints' curvature, contracted
//! with the multiplier estimates) is the Lagrangian's: full Newton steps
//! converge quadratically to a point whose first-order residuals vanish.
//! Gauss-Newton, which drops all but the cost's, does not get there.

use ocp_runtime::{ocp, Globalization, Hessian, RtiSolver, SolveReport, SolverSettings};

ocp! {
    /// Nonlinear everywhere: dynamics, a residual, a general cost, and a
    /// path and a terminal constraint active at the solution (stages 0, 1
    /// and 5-7, and the terminal one).
    pub struct Bent;
    horizon = 8;
    state p, v;
    control a;
    dynamics discrete {
        next(p) = p + 0.2 * v + 0.05 * sin(2.0 * a);
        next(v) = v + 0.3 * sin(a) - 0.1 * sin(p);
    }
    stage_residual { p - 3.0; sin(2.0 * v); 0.3 * a; }
    terminal_residual { p - 3.0; v; }
    stage_cost { 0.1 * cos(p) * sq(a); }
    path_constraints { sq(a) + 0.2 * sin(p) <= 0.8; }
    terminal_constraints { sin(p) * v <= 0.05; }
}

/// `steps` full steps from rest: the controls, the states and the report.
fn solve(hessian: Hessian, steps: usize) -> (Vec<f64>, Vec<f64>, SolveReport) {
    let settings =
        SolverSettings::default().solve_hessian(hessian).globalization(Globalization::FullStep).max_iterations(steps).kkt_tolerance(1e-15);
    let mut s = RtiSolver::<Bent>::new(settings).unwrap();
    let report = s.solve(&[0.0, 0.0]).unwrap();
    (s.controls().iter().copied().collect(), s.states().iter().copied().collect(), report)
}

/// The largest control error after 1 to 14 steps.
fn errors(hessian: Hessian, star: &[f64]) -> Vec<f64> {
    (1..=14).map(|steps| solve(hessian, steps).0.iter().zip(star).map(|(u, s)| (u - s).abs()).fold(0.0, f64::max)).collect()
}

#[test]
fn newton_steps_on_the_exact_hessian_converge_quadratically() {
    let (star, x, report) = solve(Hessian::Exact, 40);
    // The constraints, evaluated here: within their bounds, the terminal
    // one active, the path one active at stage 0.
    let (p, v) = (|k: usize| x[2 * k], |k: usize| x[2 * k + 1]);
    let terminal = p(8).sin() * v(8);
    assert!((terminal - 0.05).abs() < 1e-8, "terminal constraint {terminal}");
    let path: Vec<f64> = (0..8).map(|k| star[k] * star[k] + 0.2 * p(k).sin()).collect();
    assert!(path.iter().all(|&g| g <= 0.8 + 1e-8) && (path[0] - 0.8).abs() < 1e-8, "{path:?}");
    // The limit is a first-order point (the residuals need no Hessian) with
    // a positive definite reduced Hessian; complementarity stops at the
    // interior-point method's floor.
    let r = report.residuals;
    assert!(r.stationarity < 1e-12 && r.equality < 1e-12 && r.inequality < 1e-12 && r.complementarity < 1e-8, "{r:?}");
    assert_eq!(report.second_order, Some(ocp_runtime::SecondOrder::PositiveDefinite));

    // Measured: 1.4e-2, 1.1e-4, 8.8e-9, 4.4e-16 from step 6 on, each at
    // most 0.7 times the square of the one before (less than the last:
    // rounding, allowed for by 1e-14).
    let e = errors(Hessian::Exact, &star);
    let first = e.iter().position(|&e| e < 0.05).expect("near the solution within 14 steps");
    for k in first..e.len() - 1 {
        if e[k] > 1e-10 {
            assert!(e[k + 1] <= 5.0 * e[k] * e[k] + 1e-14, "step {}: {:.2e} after {:.2e}: not quadratic ({e:.3?})", k + 2, e[k + 1], e[k]);
        }
    }
    assert!(e[11] < 1e-12, "{e:.3?}");
    let gauss_newton = errors(Hessian::GaussNewton, &star);
    assert!(gauss_newton.iter().all(|&e| e > 1e-3), "{gauss_newton:.3?}");
}

/// One RTI step from `x0` on a solver whose guess is `(x, u)` (columns by
/// stage), with `rti` as the RTI loop's Hessian.
fn rti_step_from(rti: Hessian, x: &[f64], u: &[f64], x0: &[f64]) -> Vec<f64> {
    let mut s = RtiSolver::<Bent>::new(SolverSettings::default().hessian(rti)).unwrap();
    for k in 0..=s.horizon() {
        s.set_state_guess(k, &x[2 * k..2 * k + 2]).unwrap();
    }
    for k in 0..s.horizon() {
        s.set_control_guess(k, &u[k..k + 1]).unwrap();
    }
    s.prepare().unwrap();
    s.feedback(x0).unwrap();
    s.controls().iter().copied().collect()
}

#[test]
fn after_a_solve_on_the_exact_hessian_the_rti_steps_are_gauss_newtons_again() {
    let settings = SolverSettings::default().hessian(Hessian::GaussNewton).solve_hessian(Hessian::Exact).max_iterations(40);
    let mut s = RtiSolver::<Bent>::new(settings).unwrap();
    assert!(s.solve(&[0.0, 0.0]).unwrap().converged);
    let (x, u): (Vec<f64>, Vec<f64>) = (s.states().iter().copied().collect(), s.controls().iter().copied().collect());
    // A disturbed state: the step from the solution depends on the Hessian.
    let x0 = [0.3, -0.2];
    s.prepare().unwrap();
    s.feedback(&x0).unwrap();
    let after: Vec<f64> = s.controls().iter().copied().collect();
    let gap = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let gauss_newton = rti_step_from(Hessian::GaussNewton, &x, &u, &x0);
    let exact = rti_step_from(Hessian::Exact, &x, &u, &x0);
    assert!(gap(&gauss_newton, &exact) > 1e-3, "the Hessians must give different steps: {gauss_newton:?} {exact:?}");
    assert!(gap(&after, &gauss_newton) < 1e-6, "{after:?} against Gauss-Newton's {gauss_newton:?}");
}
