//! Issue 8's quality bar: S1 case 1 with true-state feedback and the Euler
//! plant must close the loop no worse than acados's RTI (2615.9), with no
//! constraint violated beyond 1e-3.

use generated_examples::scenarios::latency::{run, StepSplit};
use ocp_runtime::SolverSettings;

#[test]
fn s1_case_1_closed_loop_cost_is_at_most_acados_rti() {
    let r = run(false, 1, None, SolverSettings::default(), StepSplit::Rti).unwrap();
    assert_eq!(r.failures, 0);
    assert!(r.closed_loop_cost <= 2615.9, "closed-loop cost {}", r.closed_loop_cost);
    assert!(r.min_pair_distance >= 0.45 - 1e-3, "pair distance {}", r.min_pair_distance);
    assert!(r.min_observer_distance >= 0.525 - 1e-3, "observer distance {}", r.min_observer_distance);
}

/// The advanced-step split keeps the quality: the prediction is exact here
/// (the plant is the model), so its steps are RTI's at the predicted state.
#[test]
fn advanced_step_closed_loop_cost_is_at_most_acados_rti() {
    let r = run(false, 1, None, SolverSettings::default(), StepSplit::AdvancedStep).unwrap();
    assert_eq!(r.failures, 0);
    assert!(r.closed_loop_cost <= 2615.9, "closed-loop cost {}", r.closed_loop_cost);
    assert!(r.min_pair_distance >= 0.45 - 1e-3, "pair distance {}", r.min_pair_distance);
    assert!(r.min_observer_distance >= 0.525 - 1e-3, "observer distance {}", r.min_observer_distance);
}
