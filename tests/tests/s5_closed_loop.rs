//! S5 (Chapter 3) against the thesis: iterated to convergence, the quartic
//! cost (3.5) stabilizes the unicycle at the origin with a decreasing value
//! function, while the quadratic cost stalls short of it (Fig. 3.7, 3.8).

use generated_examples::scenarios::s5::{run, Cost, S5Config, StepMode};

#[test]
fn first_solve_reaches_kkt_below_1e_8() {
    let mut c = S5Config::figure_3_7(Cost::Quartic);
    c.steps = 1;
    let r = run(&c).unwrap();
    assert!(r.kkt[0] < 1e-8, "KKT {:e} after {} iterations", r.kkt[0], r.iterations[0]);
    // The optimal value from (0, 0.1, 0) with N = 37 (our converged solve).
    assert!((r.values[0] - 0.168467).abs() < 1e-5, "V = {}", r.values[0]);
}

#[test]
fn quartic_reaches_the_origin_and_quadratic_stalls() {
    let mut quartic = S5Config::figure_3_7(Cost::Quartic);
    quartic.steps = 80;
    let q4 = run(&quartic).unwrap();
    assert!(q4.value_decreasing(1e-9), "V must decrease along the closed loop: {:?}", &q4.values[..10]);
    assert!(*q4.values.last().unwrap() < 1e-15, "V(end) = {:e}", q4.values.last().unwrap());
    assert!(q4.final_distance() < 1e-3, "|x(end)| = {:e}", q4.final_distance());
    assert!(q4.kkt.iter().all(|&k| k < 1e-8), "every step converged");

    let mut quadratic = S5Config::figure_3_7(Cost::Quadratic);
    quadratic.steps = 80;
    let q2 = run(&quadratic).unwrap();
    let v_end = *q2.values.last().unwrap();
    assert!(v_end > 1e-3, "the quadratic cost stalls: V(end) = {v_end:e}");
    assert!(q2.final_distance() > 3e-3, "|x(end)| = {:e}", q2.final_distance());
}

#[test]
fn rti_alone_also_reaches_the_origin() {
    let mut c = S5Config::figure_3_7(Cost::Quartic);
    c.mode = StepMode::Rti;
    c.steps = 80;
    let r = run(&c).unwrap();
    assert!(r.final_distance() < 1e-3, "|x(end)| = {:e}", r.final_distance());
}
