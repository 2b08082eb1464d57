//! Chapter 3's horizons against the thesis: Algorithm 3.2 and Table 3.1,
//! the growth bounds of Section 3.5 checked by simulating the maneuvers,
//! the scaled value function of Fig. 3.8 (right) and the numerically
//! stabilizing horizon of Section 3.6.3.

use generated_examples::scenarios::s5::horizon_search::{decreases_to, numerical_horizon, scaled_values};
use generated_examples::scenarios::s5::maneuvers::check_growth_bounds;
use generated_examples::scenarios::s5::stabilizing_horizon::{
    minimal_stabilizing_horizon, Setting, TABLE_DELTAS, TABLE_Q2, THESIS_TABLE_3_1,
};
use generated_examples::scenarios::s5::Cost;

#[test]
fn algorithm_3_2_gives_table_3_1_or_a_shorter_horizon() {
    // The rows delta = 1 and 0.5 of our Table 3.1; the others run in the
    // `s5` binary. Every cell of ours is at most the thesis's and within
    // 10% of it: the thesis's line search over s found a larger gamma_N in
    // the cells that differ (by 1 horizon here).
    let ours = [[12, 9, 8, 8], [24, 19, 15, 15]];
    for (row, delta) in TABLE_DELTAS[..2].iter().enumerate() {
        for (col, q2) in TABLE_Q2.iter().enumerate() {
            let b = minimal_stabilizing_horizon(&Setting::thesis(*delta, *q2).unwrap(), 200).unwrap();
            let thesis = THESIS_TABLE_3_1[row][col];
            assert_eq!(b.horizon, ours[row][col], "delta {delta}, q2 {q2}");
            assert!(b.horizon <= thesis && (thesis - b.horizon) as f64 <= 0.1 * thesis as f64, "delta {delta}, q2 {q2}");
            assert!(b.alpha > 0.0 && b.alpha < 1.0);
        }
    }
    // Fig. 3.6 (right): the radius of N_1 grows with q2 (thesis: 0.8, 1.4, 1.7).
    let s: Vec<f64> =
        [2.0, 5.0, 10.0].iter().map(|&q2| minimal_stabilizing_horizon(&Setting::thesis(1.0, q2).unwrap(), 50).unwrap().radius).collect();
    assert!(s.windows(2).all(|w| w[0] < w[1]) && (s[0] - 0.8).abs() < 0.1, "{s:?}");
}

#[test]
fn the_maneuvers_cost_no_more_than_their_growth_bounds() {
    for delta in [1.0, 0.25] {
        let set = Setting::thesis(delta, 5.0).unwrap();
        let s = minimal_stabilizing_horizon(&set, 60).unwrap().radius;
        let (far, near) = check_growth_bounds(&set, s, 40);
        for (name, c) in [("far", far), ("near", near)] {
            assert!(c.starts > 100, "{name}: {} starts", c.starts);
            assert!(c.worst_ratio <= 1.0 + 1e-12, "{name}, delta {delta}: {}", c.worst_ratio);
            assert!(c.worst_final_distance < 1e-12, "{name}: the maneuver ends at the origin");
            assert!(c.worst_control_excess <= 0.0 && c.worst_state_excess <= 0.0, "{name}: inside U and X");
        }
    }
}

#[test]
fn the_quartic_scaled_value_is_bounded_and_the_quadratic_grows() {
    // Fig. 3.8 (right): V_N / l* stays near 3.3 for the quartic cost
    // whatever y0, but reaches N (standing still) for the quadratic one as
    // y0 shrinks.
    let horizons = [5, 10, 20];
    for y0 in [0.1, 0.001] {
        let q4 = scaled_values(Cost::Quartic, y0, &horizons).unwrap();
        assert!(q4.iter().all(|&(_, v)| v > 2.5 && v < 3.5), "quartic y0 = {y0}: {q4:?}");
        assert!(q4.windows(2).all(|w| w[0].1 <= w[1].1 + 1e-9), "V_N grows with N: {q4:?}");
    }
    let q2 = scaled_values(Cost::Quadratic, 0.001, &horizons).unwrap();
    assert!(q2.iter().all(|&(n, v)| (v - n as f64).abs() < 1e-3), "quadratic y0 = 0.001: {q2:?}");
    let q2_far = scaled_values(Cost::Quadratic, 0.1, &[20]).unwrap();
    assert!(q2_far[0].1 < 10.0, "{q2_far:?}");
}

#[test]
fn a_short_horizon_stabilizes_starts_near_the_origin() {
    // Section 3.6.3 with the thesis's tolerance 3e-11: far below the
    // theoretical N^ = 37, and not longer for the smaller start.
    let (a, b) = (numerical_horizon(1e-2, 2..=16, 3e-11, 200).unwrap(), numerical_horizon(1e-4, 2..=16, 3e-11, 200).unwrap());
    let (na, nb) = (a.horizon.unwrap(), b.horizon.unwrap());
    assert!(na <= 12 && nb <= na, "N = {na} (y0 = 1e-2), {nb} (y0 = 1e-4)");
    assert!(decreases_to(&a.closed_loop, 3e-11));
}
