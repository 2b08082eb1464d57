//! Chapter 4's horizon against the thesis: `T^` from Theorem 4.4's growth
//! bound and Theorem 4.2's index (Fig. 4.3), and the closed loop at a
//! horizon shorter than both.

use generated_examples::scenarios::s6::growth_bound::{stabilizing_horizon, MpfcSetting, Reading, THESIS_HORIZON};
use generated_examples::scenarios::s6::{run, S6Config};

fn horizon(qhat: f64, eps: f64, reading: Reading) -> f64 {
    stabilizing_horizon(&MpfcSetting::thesis(qhat, eps), reading, 60.0).unwrap()
}

#[test]
fn the_growth_bound_gives_a_longer_horizon_than_the_thesis_uses() {
    // (4.15) as printed: 11.0 s; with the proof's maneuver: 9.3 s; the
    // thesis simulates with 7.5 s.
    let (printed, maneuver) = (horizon(20.0, 2.0, Reading::Printed), horizon(20.0, 2.0, Reading::Maneuver));
    assert!((printed - 11.0).abs() < 0.05 && (maneuver - 9.3).abs() < 0.05, "{printed} {maneuver}");
    assert!(maneuver > THESIS_HORIZON);
}

#[test]
fn the_horizon_shrinks_with_qhat_and_epsilon_as_fig_4_3_shows() {
    for reading in [Reading::Printed, Reading::Maneuver] {
        let by_qhat: Vec<f64> = [0.1, 0.2, 20.0, 100.0].iter().map(|&q| horizon(q, 2.0, reading)).collect();
        assert!(by_qhat.windows(2).all(|w| w[1] <= w[0]), "{by_qhat:?}");
        // "setting q_hat above 20 does not make a noticeable improvement"
        assert!(by_qhat[2] - by_qhat[3] <= 0.5, "{by_qhat:?}");
        let by_eps: Vec<f64> = [0.5, 1.0, 2.0, 4.0].iter().map(|&e| horizon(20.0, e, reading)).collect();
        assert!(by_eps.windows(2).all(|w| w[1] < w[0]), "{by_eps:?}");
    }
}

#[test]
fn a_horizon_of_2_3_s_already_stabilizes_the_thesis_starts() {
    // `s6 --horizon-search`: 2.3 s is the shortest horizon for all six
    // starts of Fig. 4.4; here the two the thesis gives.
    for x0 in [[-20.0, 0.0, 0.0], [-4.0, -0.7, 0.0]] {
        let r = run(&S6Config { horizon: 23, ..S6Config::new(x0) }).unwrap();
        assert!(r.reached_target && r.value_strictly_decreasing(), "{x0:?}: {} steps", r.values.len());
        assert!(r.lambda_monotone());
    }
}
