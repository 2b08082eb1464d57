//! Issue 8's quality bar: S1 case 1 with true-state feedback and the Euler
//! plant must close the loop no worse than acados's RTI (2615.9), with no
//! constraint violated beyond 1e-3.

use generated_examples::scenarios::latency::{run, StepSplit};
use ocp_runtime::SolverSettings;

#[test]
fn s1_case_1_closed_loop_cost_is_at_most_acados_rti() {
    let r = run(false, 1, None, SolverSettings::default(), StepSplit::Rti, false).unwrap();
    assert_eq!(r.failures, 0);
    assert!(r.closed_loop_cost <= 2615.9, "closed-loop cost {}", r.closed_loop_cost);
    assert!(r.min_pair_distance >= 0.45 - 1e-3, "pair distance {}", r.min_pair_distance);
    assert!(r.min_observer_distance >= 0.525 - 1e-3, "observer distance {}", r.min_observer_distance);
}

/// The advanced-step split keeps the quality: the prediction is exact here
/// (the plant is the model), so its steps are RTI's at the predicted state.
#[test]
fn advanced_step_closed_loop_cost_is_at_most_acados_rti() {
    let r = run(false, 1, None, SolverSettings::default(), StepSplit::AdvancedStep, false).unwrap();
    assert_eq!(r.failures, 0);
    assert!(r.closed_loop_cost <= 2615.9, "closed-loop cost {}", r.closed_loop_cost);
    assert!(r.min_pair_distance >= 0.45 - 1e-3, "pair distance {}", r.min_pair_distance);
    assert!(r.min_observer_distance >= 0.525 - 1e-3, "observer distance {}", r.min_observer_distance);
}

/// With a warm-up before the loop (`RtiSolver::solve` at the initial state)
/// the first step's QP starts warm, and with the speculative start and its
/// active-set corrections no step of the loop needs many interior-point
/// iterations: 5 at most here (a cold first step takes 13; before the
/// corrections, steps where the active set moved took up to 12). The bound
/// leaves room for rounding on another CPU.
#[test]
fn with_a_warm_up_every_step_is_a_warm_one() {
    let r = run(false, 1, None, SolverSettings::default(), StepSplit::Rti, true).unwrap();
    assert_eq!(r.failures, 0);
    let (_, sqp_iterations) = r.warm_up.expect("a warm-up ran");
    assert!(sqp_iterations > 0);
    assert!(r.qp_iterations[0] <= 3, "the first step took {} QP iterations", r.qp_iterations[0]);
    let worst = r.qp_iterations.iter().max().copied().unwrap_or(0);
    assert!(worst <= 8, "a step took {worst} QP iterations");
    assert!(r.closed_loop_cost <= 2615.9, "closed-loop cost {}", r.closed_loop_cost);
    assert!(r.min_pair_distance >= 0.45 - 1e-3, "pair distance {}", r.min_pair_distance);
    assert!(r.min_observer_distance >= 0.525 - 1e-3, "observer distance {}", r.min_observer_distance);
}
