//! S4 (Section 6.5.1): the thesis's claims for the MHE against the EKF, on
//! a short Monte-Carlo run (2 runs x 3 robots, 15 s, noise case 2) whose
//! robots start at random orientations that neither estimator knows.

use generated_examples::scenarios::s4::{run_case, MheRegion};

#[test]
fn the_multi_start_mhe_is_accurate_from_the_start_and_beats_the_ekf() {
    let r = run_case(2, 2, 150, 2016, MheRegion::Wide, || {}).unwrap();
    let a = r.averages();
    let early = r.early(50);
    let catch_up = r.ekf_catch_up();
    // Over the first 5 s: (MHE, 4 starts, EKF) position, then orientation.
    assert!(early[4] < 0.5 * early[5], "the 4-start MHE's orientation is not better early: {early:?}");
    assert!(early[1] < early[2], "nor its position: {early:?}");
    // The EKF needs longer than the thesis's 45 steps to come within 10%
    // of the 4-start MHE's orientation error.
    assert!(catch_up[3] > 45, "{catch_up:?}");
    // The multi-start MHE's position error well below the EKF's. (The
    // single-start MHE's is below it by 2-4% over the full 45 robot-runs of
    // `s4`, too thin a margin for 6.)
    assert!(a[6] < 0.6 * a[2], "{a:?}");
    assert_eq!(r.mhe_failures, 0);
}

#[test]
fn the_thesis_region_holds_the_estimates_on_its_edge() {
    // Flying open loop from random orientations the robots leave X of
    // (6.12): an MHE bounded to it is worse than one bounded to a region
    // the flights stay in.
    let thesis = run_case(2, 1, 150, 2016, MheRegion::Thesis, || {}).unwrap();
    let wide = run_case(2, 1, 150, 2016, MheRegion::Wide, || {}).unwrap();
    assert!(thesis.outside_bounds.0 > 0, "{:?}", thesis.outside_bounds);
    assert!(thesis.averages()[0] > 2.0 * wide.averages()[0], "{:?} against {:?}", thesis.averages(), wide.averages());
}
