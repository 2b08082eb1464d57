//! S7 (Chapter 5) against the thesis: four robots with their own solvers,
//! coupled only through the occupancy grids they broadcast and the hard
//! squircle rows built from them, reach their references (5.9) without
//! coming closer than d_min, and differential communication loses nothing
//! while cutting the tuples sent (Table 5.2).

use generated_examples::scenarios::s7::{run, S7Config, D_MIN, ROBOTS};

/// A coupling row counts as met within this depth (m), the QP's tolerance.
const ROW_TOLERANCE: f64 = 1e-6;

#[test]
fn three_grids_reach_the_references_on_hard_rows_without_collision() {
    // Table 5.2: 40, 47 and 51 iterations, 72.4 %, 80 % and 85 % less
    // communication. At c = 2 robots 1-3 plan to stand from n = 34 until a
    // detour guess gives one of them a cheaper plan that passes.
    for (cell, thesis_iterations, thesis_reduction) in [(0.5, 40, 72.4), (1.5, 47, 80.0), (2.0, 51, 85.0)] {
        let diff = run(&S7Config::new(cell)).unwrap();
        assert!(diff.reached, "c = {cell}: final errors {:?}", diff.final_errors());
        assert!(diff.final_errors().iter().all(|&e| e <= 0.01));
        assert!(diff.min_pair_distance() >= D_MIN, "c = {cell}: robots {} apart", diff.min_pair_distance());
        // No more than 5 steps slower than the thesis; fewer is allowed, as
        // the loop follows whichever local plans the robots find (a debug
        // build's rounding alone moves c = 1.5 from 48 steps to 41).
        assert!(diff.iterations() <= thesis_iterations + 5, "c = {cell}: n_# = {}", diff.iterations());
        // Success means feasible: every plan the hard OCP gave kept its rows.
        assert!(diff.worst_row_violation <= ROW_TOLERANCE, "c = {cell}: a hard row violated by {}", diff.worst_row_violation);
        assert!(diff.relaxed_steps <= diff.iterations(), "c = {cell}: {} relaxed robot-steps", diff.relaxed_steps);
        for u in diff.controls.iter().flatten() {
            assert!(u[0].abs() <= 1.0 + 1e-9 && u[1].abs() <= 1.0 + 1e-9, "{u:?} outside U");
        }
        for x in diff.states.iter().flatten() {
            assert!(x[0].abs() <= 6.0 + 1e-6 && x[1].abs() <= 6.0 + 1e-6, "{x:?} outside X");
        }

        let mut c = S7Config::new(cell);
        c.differential = false;
        let full = run(&c).unwrap();
        assert_eq!(diff.states, full.states, "differential updates must assemble the same predictions");
        assert_eq!(full.communication(), diff.iterations() * ROBOTS * (c.horizon + 1));
        let reduction = 100.0 * (1.0 - diff.communication() as f64 / full.communication() as f64);
        assert!((reduction - thesis_reduction).abs() <= 2.0, "c = {cell}: {reduction:.1} % less communication");
    }
}

#[test]
fn on_the_finest_grid_every_step_converges_on_the_hard_rows() {
    let r = run(&S7Config::new(0.5)).unwrap();
    assert_eq!(r.not_converged(), 0);
    // Where a solve stalls or its QP is infeasible, the hard OCP from a
    // detour guess comes before the relaxed one.
    assert_eq!(r.relaxed_steps, 0, "robot-steps on the relaxed OCP");
    assert!(r.worst_relaxed_violation <= ROW_TOLERANCE, "relaxed plans inside a squircle by {}", r.worst_relaxed_violation);
}

#[test]
fn a_cell_width_that_does_not_divide_the_region_is_an_error() {
    assert!(run(&S7Config::new(0.7)).is_err());
}

#[test]
fn faults_outside_their_ranges_are_errors() {
    let mut c = S7Config::new(0.5);
    c.restart = Some((ROBOTS, 3));
    assert!(run(&c).is_err(), "no such robot");
    let mut c = S7Config::new(0.5);
    c.faults.loss = 1.5;
    assert!(run(&c).is_err(), "a loss above 1");
}

#[test]
fn lost_and_late_messages_are_repaired_and_cost_no_collision() {
    use generated_examples::scenarios::s7::faults::Faults;
    let perfect = run(&S7Config::new(0.5)).unwrap();
    assert_eq!((perfect.stale_predictions, perfect.gaps_noticed, perfect.messages_dropped), (0, 0, 0));
    for seed in 1..=3 {
        let mut c = S7Config::new(0.5);
        c.faults = Faults { loss: 0.2, delay_probability: 0.3, delay: 1, seed };
        let r = run(&c).unwrap();
        assert!(r.reached, "seed {seed}: final errors {:?}", r.final_errors());
        assert!(r.min_pair_distance() >= D_MIN, "seed {seed}: robots {} apart", r.min_pair_distance());
        assert!(r.messages_dropped > 0 && r.messages_delayed > 0, "seed {seed}: no faults drawn");
        // Every loss is noticed by the three receivers (unless a later
        // message of the same sender was lost too or the run ended).
        assert!(r.gaps_noticed <= 3 * r.messages_dropped && r.gaps_noticed >= r.messages_dropped, "seed {seed}: {r:?}");
        assert!(r.stale_predictions > 0 && r.max_prediction_age >= 1);
        // The full predictions sent on request cost tuples.
        assert!(r.communication() > perfect.communication());
    }
}

#[test]
fn a_restarted_robot_stands_for_a_sample_then_rejoins() {
    let mut c = S7Config::new(0.5);
    c.restart = Some((2, 20));
    let r = run(&c).unwrap();
    assert!(r.reached, "final errors {:?}", r.final_errors());
    assert!(r.min_pair_distance() >= D_MIN);
    assert_eq!(r.controls[20][2], [0.0, 0.0], "the new incarnation applies u = 0 while it learns the others' plans");
    assert_ne!(r.controls[19][2], [0.0, 0.0]);
    // The others answer its request with full predictions: more tuples.
    assert!(r.communication() > run(&S7Config::new(0.5)).unwrap().communication());
    assert_eq!(r.stale_predictions, 0, "on a perfect network every prediction it used was fresh");
}
