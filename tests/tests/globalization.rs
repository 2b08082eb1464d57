//! `Globalization::SimulatedCost` on a model whose linearization promises
//! far more than it gives: the full Gauss-Newton step raises the cost of
//! the simulated trajectory, the backtracking halves it until the cost
//! falls, and every iterate is a simulated trajectory.

use generated_examples::models::squaring::Squaring;
use ocp_runtime::{ocp, Globalization, Hessian, RtiSolver, SolverSettings};

ocp! {
    /// A position pushed by the sine of its control: at `a = 0` the
    /// linearization says `p` moves by `a`, but it never moves more than 1.
    pub struct Saturating;
    horizon = 6;
    state p;
    control a;
    dynamics discrete { next(p) = p + sin(a); }
    stage_residual { p - 4.0; 0.1 * a; }
    terminal_residual { p - 4.0; }
}

const N: usize = 6;

fn settings(globalization: Globalization, iterations: usize) -> SolverSettings {
    SolverSettings::default().solve_hessian(Hessian::GaussNewton).globalization(globalization).max_iterations(iterations)
}

/// The cost of the trajectory `u` simulates from `p = 0` (the residuals'
/// squares; the solver's cost may scale them, never reorder them), and the
/// states it passes through.
fn simulated(u: &[f64]) -> (f64, Vec<f64>) {
    let mut p = vec![0.0];
    let mut cost = 0.0;
    for &a in u {
        let pk = *p.last().unwrap();
        cost += (pk - 4.0f64).powi(2) + (0.1 * a).powi(2);
        p.push(pk + a.sin());
    }
    cost += (p[N] - 4.0f64).powi(2);
    (cost, p)
}

#[test]
fn the_simulated_cost_backtracks_a_full_step_that_raises_it() {
    let start = simulated(&[0.0; N]).0;
    let mut full = RtiSolver::<Saturating>::new(settings(Globalization::FullStep, 1)).unwrap();
    full.solve(&[0.0]).unwrap();
    let u_full: Vec<f64> = full.controls().iter().copied().collect();
    assert!(simulated(&u_full).0 > start, "the full step must raise the simulated cost for this test to mean anything: {u_full:?}");

    let mut searched = RtiSolver::<Saturating>::new(settings(Globalization::SimulatedCost, 1)).unwrap();
    searched.solve(&[0.0]).unwrap();
    let u: Vec<f64> = searched.controls().iter().copied().collect();
    // From u = 0 the step shortened to alpha is alpha times the full one,
    // alpha a power of one half.
    let alpha = u[0] / u_full[0];
    assert!((1..=6).any(|e| (alpha - 0.5f64.powi(e)).abs() < 1e-12), "alpha {alpha}");
    for (a, f) in u.iter().zip(&u_full) {
        assert!((a - alpha * f).abs() < 1e-12, "{u:?} against {alpha} x {u_full:?}");
    }
    assert!(simulated(&u).0 <= start);
}

#[test]
fn every_iterate_is_a_simulated_trajectory_of_falling_cost() {
    let mut last = simulated(&[0.0; N]).0;
    for iterations in 1..=8 {
        let mut s = RtiSolver::<Saturating>::new(settings(Globalization::SimulatedCost, iterations)).unwrap();
        s.solve(&[0.0]).unwrap();
        let u: Vec<f64> = s.controls().iter().copied().collect();
        let (cost, p) = simulated(&u);
        for (k, pk) in p.iter().enumerate() {
            assert!((s.states()[(0, k)] - pk).abs() < 1e-12, "after {iterations}: stage {k} is not the simulation");
        }
        assert!(cost <= last + 1e-12, "after {iterations}: {cost} > {last}");
        last = cost;
    }
    // And it gets somewhere: from 112 (16 a stage) to 47.3 in eight
    // steps; the best, pushing by the sine's largest 1 a stage, is about 30.
    assert!(last < 0.5 * simulated(&[0.0; N]).0, "{last}");
}

ocp! {
    /// `Saturating` with a hard bound on the push: at `a = 0` the row's
    /// linearization is flat, so the QP does not see it, and a full step
    /// that pushes hard violates it.
    pub struct Limited;
    horizon = 6;
    state p;
    control a;
    dynamics discrete { next(p) = p + sin(a); }
    stage_residual { p - 4.0; 0.1 * a; }
    terminal_residual { p - 4.0; }
    path_constraints { sq(a) <= 1.0; }
}

/// `solve` on `Limited` to convergence (at most 60 steps): the report and
/// the controls.
fn limited(globalization: Globalization) -> (ocp_runtime::SolveReport, Vec<f64>) {
    let mut s = RtiSolver::<Limited>::new(settings(globalization, 60)).unwrap();
    let report = s.solve(&[0.0]).unwrap();
    (report, s.controls().iter().copied().collect())
}

/// The largest difference between two trajectories' entries.
fn largest_gap<'a>(a: impl IntoIterator<Item = &'a f64>, b: impl IntoIterator<Item = &'a f64>) -> f64 {
    a.into_iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
}

#[test]
fn the_merit_line_search_reaches_the_constrained_solution() {
    // The first full step pushes at 3.96 (its row violated by 14.7) and is
    // taken: the penalty starts at the multipliers' size, small there.
    // Then the merit's infeasibility part pulls the pushes back to 1.
    let (filter, reference) = limited(Globalization::FilterLineSearch);
    let (merit, u) = limited(Globalization::MeritLineSearch);
    assert!(filter.converged && merit.converged, "{filter:?} {merit:?}");
    assert!(u.iter().all(|a| a * a <= 1.0 + 1e-8), "{u:?}");
    assert!(largest_gap(&u, &reference) < 1e-6, "{u:?} against the filter's {reference:?}");
    // Pinned (full steps 33): another count means the search changed;
    // update it where that was meant.
    assert_eq!(merit.iterations, 15);
    assert_eq!(filter.iterations, 21);
}

#[test]
fn each_solve_starts_its_filter_afresh() {
    // A second solve from another state, on a solver whose filter holds the
    // first solve's pairs, is the solve of a fresh solver from the same
    // guess: the old pairs, of a lower cost, would refuse its steps.
    let settings = || settings(Globalization::FilterLineSearch, 60);
    let mut again = RtiSolver::<Limited>::new(settings()).unwrap();
    assert!(again.solve(&[0.0]).unwrap().converged);
    let mut fresh = RtiSolver::<Limited>::new(settings()).unwrap();
    for k in 0..=N {
        fresh.set_state_guess(k, again.state(k).unwrap()).unwrap();
    }
    for k in 0..N {
        fresh.set_control_guess(k, again.control_at(k).unwrap()).unwrap();
    }
    let (second, reference) = (again.solve(&[-3.0]).unwrap(), fresh.solve(&[-3.0]).unwrap());
    assert!(second.converged && reference.converged, "{second:?} {reference:?}");
    assert_eq!(second.iterations, reference.iterations);
    let gap = largest_gap(again.controls().iter(), fresh.controls().iter());
    assert!(gap < 1e-9, "{gap:e}");
}

#[test]
fn the_simulated_cost_sees_the_path_constraints() {
    // The full step's push violates the row; a search that saw only the
    // cost would take it and wander (it did: after 60 steps the largest
    // push was 1.026, the row violated by 0.053).
    let (report, u) = limited(Globalization::SimulatedCost);
    let (_, reference) = limited(Globalization::FilterLineSearch);
    assert!(report.converged, "{report:?}");
    assert!(largest_gap(&u, &reference) < 1e-6, "{u:?} against the filter's {reference:?}");
}

#[test]
fn a_simulation_that_overflows_ends_the_solve_and_loses_nothing() {
    let mut s = RtiSolver::<Squaring>::new(settings(Globalization::SimulatedCost, 20).horizon(12)).unwrap();
    // Not finite at any step length: the search gives up, keeps the
    // iterate from before the step and says so.
    let report = s.solve(&[10.0]).unwrap();
    assert!(!report.converged && !report.last.step_taken, "{report:?}");
    assert!(s.states().iter().chain(s.controls().iter()).all(|v| v.is_finite()));
    // The solver still works: from a state the simulation survives.
    let report = s.solve(&[0.1]).unwrap();
    assert!(report.converged, "{report:?}");
}
