//! The Riccati IPM through its [`OcpQpSolver`] interface: what the
//! preparation leaves for the feedback, how the starts fall back and
//! count their iterations, and what the solver reports of a solve
//! (checked against the dense reference and the clarabel back end).

use super::tests::{catalog, check_against_dense, new_ipm, random_qp, shapes, Shape, NU, NX};
use super::{Prepared, Start};
use crate::linalg::max_product;
use crate::qp::{OcpQp, OcpQpSolver, QpStatus};
use crate::settings::RiccatiSettings;
use alloc::vec::Vec;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Prepares and solves `qp` from `dx0`, requiring a usable solution.
fn solve_usable(solver: &mut impl OcpQpSolver, qp: &OcpQp, dx0: &[f64]) {
    assert!(solver.prepare(qp));
    let status = solver.solve(qp, dx0);
    assert!(status.is_usable(), "{status:?}");
}

/// The next QP of a sequence: the last one perturbed (not shifted in time).
fn perturb(qp: &mut OcpQp, rng: &mut StdRng) {
    for v in qp.q_x.iter_mut().chain(qp.r_u.iter_mut()) {
        *v += rng.gen_range(-0.5..0.5);
    }
    for v in qp.rhs.iter_mut().filter(|v| **v > 0.0) {
        *v = (*v + rng.gen_range(-0.05..0.05)).max(0.01);
    }
}

#[test]
fn the_prepared_feedback_repeats_the_unprepared_solve() {
    // The preparation factorizes the start point's Newton system and makes
    // the speculative step's first pass before x_0 is known; the feedback
    // must then do what a solve from nothing does, iterate for iterate.
    let mut rng = StdRng::seed_from_u64(31);
    // Path rows see x_0 at stage 0 (their entries are dense): a shape
    // without them, whose start the preparation factorizes.
    let on_u0 = Shape { n: 4, soft: vec![], ngn: 2, duplicate: false, free_x0: false };
    let mut presolved_steps = 0;
    for sh in shapes().into_iter().chain([on_u0]) {
        let rows = catalog(&sh);
        let dx0: Vec<f64> = (0..NX).map(|_| rng.gen_range(-0.3..0.3)).collect();
        let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
        qp.q_x *= 20.0;
        let settings = RiccatiSettings::default().tolerance(1e-9);
        let (mut prepared, mut unprepared) = (new_ipm(&sh, &rows, settings), new_ipm(&sh, &rows, settings));
        let mut speculated = 0;
        for step in 0..6 {
            // Near the x_0 the rows were made feasible for.
            let dx0: Vec<f64> = if sh.free_x0 { vec![0.0; NX] } else { dx0.iter().map(|v| v + rng.gen_range(-0.01..0.01)).collect() };
            assert!(prepared.prepare(&qp));
            // A row on the free x_0 needs dx0 for the start point; otherwise
            // the start is factorized, and from the second step on (a usable
            // last solve) the speculative step's first pass is made too.
            if prepared.rows_see_x0 {
                assert_eq!(prepared.prepared, Prepared::Gathered, "{sh:?}, step {step}");
            } else {
                presolved_steps += usize::from(speculative_start(&prepared));
                let speculative = speculative_start(&prepared);
                let made = matches!(prepared.prepared, Prepared::Factorized { norms: Some(_), presolved } if presolved == speculative);
                assert!(made, "{sh:?}, step {step}: {:?}", prepared.prepared);
            }
            speculated += usize::from(prepared.start == Start::Speculative);
            assert_eq!(prepared.start == Start::Cold, step == 0, "{sh:?}, step {step}: {:?}", prepared.start);
            let status = prepared.solve(&qp, &dx0);
            assert_eq!(unprepared.solve(&qp, &dx0), status, "{sh:?}, step {step}");
            assert!(status.is_usable(), "{sh:?}, step {step}: {status:?}");
            assert_eq!(prepared.iterations(), unprepared.iterations(), "{sh:?}, step {step}");
            let diff = (&prepared.x - &unprepared.x).amax().max((&prepared.u - &unprepared.u).amax());
            assert!(diff < 1e-9, "{sh:?}, step {step}: prepared and unprepared differ by {diff:e}");
            prepared.shift_warm_start();
            unprepared.shift_warm_start();
            perturb(&mut qp, &mut rng);
        }
        assert!(speculated >= 2, "{sh:?}: {speculated} speculative starts");
    }
    assert!(presolved_steps >= 4, "{presolved_steps} presolved feedbacks");
}

fn speculative_start(ipm: &super::RiccatiIpm<super::tests::Dims>) -> bool {
    ipm.start == Start::Speculative
}

#[test]
fn a_solve_without_a_preparation_takes_the_new_coefficients() {
    let mut rng = StdRng::seed_from_u64(33);
    let sh = shapes()[1].clone();
    let rows = catalog(&sh);
    let dx0 = vec![0.1, -0.2, 0.05];
    let qp = random_qp(&sh, &rows, &mut rng, &dx0);
    let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-10));
    check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
    // Another QP, solved without a `prepare`: nothing of the first stays.
    let other = random_qp(&sh, &rows, &mut rng, &dx0);
    assert!(ipm.solve(&other, &dx0).is_usable());
    let y = super::tests::ipm_y(&ipm);
    assert!(ipm.prepare(&other));
    check_against_dense(&sh, &rows, &mut ipm, &other, &dx0);
    let diff = (super::tests::ipm_y(&ipm) - y).amax();
    assert!(diff < 1e-6, "the unprepared solve of the new QP is {diff:e} from its solution");
}

#[test]
fn a_forgotten_warm_start_solves_cold() {
    let mut rng = StdRng::seed_from_u64(35);
    let sh = shapes()[2].clone();
    let rows = catalog(&sh);
    let dx0 = vec![0.0; NX];
    let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
    qp.q_x *= 10.0;
    let settings = RiccatiSettings::default().tolerance(1e-10);
    let mut ipm = new_ipm(&sh, &rows, settings);
    check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
    assert!(ipm.prepare(&qp));
    assert_eq!(ipm.start, Start::Speculative, "a usable solve is followed by a warm start");
    ipm.forget_warm_start();
    assert!(ipm.prepare(&qp));
    assert_eq!(ipm.start, Start::Cold);
    assert!(ipm.solve(&qp, &dx0).is_usable());
    let mut fresh = new_ipm(&sh, &rows, settings);
    solve_usable(&mut fresh, &qp, &dx0);
    assert_eq!(ipm.iterations(), fresh.iterations(), "a forgotten warm start is a cold one");
}

#[test]
fn the_warm_start_shift_moves_each_multiplier_to_its_twin() {
    let mut rng = StdRng::seed_from_u64(37);
    let sh = shapes()[2].clone();
    let rows = catalog(&sh);
    let dx0 = vec![0.2, 0.0, -0.2];
    let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
    qp.q_x *= 10.0;
    let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-9));
    check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
    let before = ipm.row_multipliers().to_vec();
    ipm.shift_warm_start();
    let moved = ipm.shift_src.iter().enumerate().filter(|&(r, &src)| src != r).count();
    assert!(moved > 0);
    for (r, &src) in ipm.shift_src.iter().enumerate() {
        assert_eq!(ipm.row_multipliers()[r], before[src], "row {r}");
    }
    assert_ne!(ipm.row_multipliers(), &before[..], "the shift moved nothing");
}

/// Two solvers with one history: the first solves `far` through its
/// starts' fallbacks, the second makes the same starts one by one; the
/// first's count must be the sum of the second's.
#[test]
fn every_start_that_fails_counts_its_iterations() {
    let mut rng = StdRng::seed_from_u64(39);
    let sh = shapes()[1].clone();
    let rows = catalog(&sh);
    let dx0 = vec![0.0; NX];
    let qp = random_qp(&sh, &rows, &mut rng, &dx0);
    // Far from the last solution, with too few iterations for any start.
    let mut far = random_qp(&sh, &rows, &mut rng, &dx0);
    far.q_x *= 50.0;
    far.r_u *= 50.0;
    let settings = RiccatiSettings::default().tolerance(1e-10);
    let (mut whole, mut by_hand) = (new_ipm(&sh, &rows, settings), new_ipm(&sh, &rows, settings));
    for ipm in [&mut whole, &mut by_hand] {
        check_against_dense(&sh, &rows, ipm, &qp, &dx0);
        ipm.settings.max_iterations = 3;
        assert!(ipm.prepare(&far));
        assert_eq!(ipm.start, Start::Speculative);
    }
    assert_eq!(whole.solve(&far, &dx0), QpStatus::MaxIterations);
    let limit = by_hand.settings.tuning.speculative_steps + 1;
    assert_ne!(by_hand.iterate(&far, &far.rhs, false, limit), QpStatus::Solved);
    let speculative = by_hand.iterations;
    by_hand.lam.copy_from_slice(&by_hand.lam_saved);
    by_hand.restart(&far.rhs, &dx0, Start::Warm);
    assert_eq!(by_hand.iterate(&far, &far.rhs, false, 3), QpStatus::MaxIterations);
    let warm = by_hand.iterations;
    by_hand.restart(&far.rhs, &dx0, Start::Cold);
    assert_eq!(by_hand.iterate(&far, &far.rhs, false, 3), QpStatus::MaxIterations);
    let cold = by_hand.iterations;
    assert!(speculative >= 1 && warm >= 1 && cold >= 1, "{speculative}, {warm}, {cold}");
    assert_eq!(whole.iterations(), speculative + warm + cold, "speculative, warm and cold");
    assert_eq!(whole.iterations(), whole.iterations);
    // The last solve failed: the next start is cold, and alone.
    assert!(whole.prepare(&far));
    assert_eq!(whole.start, Start::Cold);
    assert_eq!(whole.solve(&far, &dx0), QpStatus::MaxIterations);
    assert_eq!(whole.iterations(), cold, "a failed cold start is not repeated");
}

#[test]
fn floorless_holds_the_complementarity_to_the_tolerance_itself() {
    // A degenerate row (on its bound at the solution, with a zero
    // multiplier) keeps its product large while the mean falls: the
    // floor lets the solve end there, floorless it goes on.
    let mut rng = StdRng::seed_from_u64(41);
    let sh = shapes()[1].clone();
    let rows = catalog(&sh);
    let dx0 = vec![0.0; NX];
    let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
    qp.q_x *= 10.0;
    let settings = RiccatiSettings::default().tolerance(1e-11).warm_start(false);
    let mut ipm = new_ipm(&sh, &rows, settings);
    check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
    let inactive = (0..rows.len()).filter(|&r| ipm.t[r] > 0.05 && ipm.lam[r] < 1e-9).collect::<Vec<_>>();
    assert!(!inactive.is_empty());
    for &r in &inactive {
        qp.rhs[r] -= ipm.t[r];
    }
    let mut floored = new_ipm(&sh, &rows, settings);
    solve_usable(&mut floored, &qp, &dx0);
    let mut floorless = new_ipm(&sh, &rows, settings);
    floorless.set_floorless(true);
    solve_usable(&mut floorless, &qp, &dx0);
    let (with_floor, without) = (max_product(&floored.t, &floored.lam), max_product(&floorless.t, &floorless.lam));
    assert!(with_floor > 1e-11, "with the floor: largest product {with_floor:e}");
    assert!(without <= 1e-11, "floorless: largest product {without:e}");
    assert!(floorless.iterations() > floored.iterations());
}

#[test]
fn the_solver_reports_its_tolerance_size_and_tangents() {
    let sh = Shape { n: 4, soft: vec![false, true], ngn: 1, duplicate: false, free_x0: false };
    let rows = catalog(&sh);
    let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-7));
    assert_eq!(ipm.tolerance(), 1e-7);
    ipm.set_tolerance(3e-9);
    assert_eq!(ipm.tolerance(), 3e-9);
    // Variables: the states of stages 0..=4, the controls of 0..4 and one
    // slack per stage; rows: the dynamics and x_0, then the catalog.
    let (nv, nr) = (5 * NX + 4 * NU + 4, 5 * NX + rows.len());
    assert_eq!(ipm.size(), (nv, nr));
    assert!(ipm.tangents().is_some());
}

/// What the solver reports of a solve: the step measure's terms, the row
/// multipliers and their bound, against the clarabel back end's on the
/// same QP (its sparse form keeps the dynamics' multipliers too).
#[cfg(feature = "std")]
#[test]
fn the_solvers_report_agrees_with_clarabels() {
    use crate::linalg::max_abs;
    use crate::qp::matrix::MatrixSolver;
    use crate::settings::ClarabelSettings;
    let mut rng = StdRng::seed_from_u64(43);
    let sh = Shape { n: 5, soft: vec![false, true], ngn: 1, duplicate: false, free_x0: false };
    let rows = catalog(&sh);
    // Where the linearization is consistent (no defects, x_0 where the
    // guess has it), as an SQP's converging steps make it: the sparse
    // form's value also counts |nu' d| and |nu_0' dx0| of its equalities.
    let dx0 = vec![0.0; NX];
    let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
    qp.d.fill(0.0);
    qp.q_x *= 30.0;
    // Soft rows violated at the linearization point, whose slacks the step
    // measure counts from their held value.
    for (r, row) in rows.rows.iter().enumerate() {
        if row.slack.is_some() && row.upper && !matches!(row.kind, crate::qp::RowKind::Slack { .. }) {
            qp.rhs[r] = -0.3;
        }
    }
    let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-10));
    check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
    let dims = (NX, NU, sh.ng(), sh.ngn);
    let mut reference = MatrixSolver::clarabel(dims, sh.n, rows.clone(), &ClarabelSettings::sparse()).unwrap();
    solve_usable(&mut reference, &qp, &dx0);
    assert_eq!(ipm.size(), reference.size());
    let (kkt, slack) = ipm.kkt_and_slack(&qp);
    let (kkt_ref, slack_ref) = reference.kkt_and_slack(&qp);
    let sides = (&ipm.slack_l1[..], &ipm.slack_l2[..]);
    let (to_g, to_rows) = crate::qp::step_measure::soft_row_correction(&ipm.slack_sides, sides, (qp.rhs.as_slice(), &ipm.lam), &ipm.s);
    assert!(to_g.abs() > 1e-2 && to_rows.abs() > 1e-2, "the held slacks change little: {to_g:e}, {to_rows:e}");
    assert!(slack_ref > 1e-3, "no soft row is violated, so the slacks' terms are not tested ({slack_ref:e})");
    assert!((slack - slack_ref).abs() < 1e-6, "largest slack {slack} against {slack_ref}");
    assert!((kkt - kkt_ref).abs() < 1e-6 * kkt_ref.abs().max(1.0), "step measure {kkt} against {kkt_ref}");
    let lam_diff = ipm.row_multipliers().iter().zip(reference.row_multipliers()).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(lam_diff < 1e-5, "row multipliers differ by {lam_diff:e}");
    // The sparse form's bound also counts x_0's equality, which the IPM
    // eliminates: it bounds the IPM's from above.
    let (bound, bound_ref) = (ipm.multiplier_bound(), reference.multiplier_bound());
    let own = max_abs(&ipm.lam).max(max_abs(ipm.nu_mult.as_slice()));
    assert_eq!(bound, own);
    assert!(own > 1.0 && bound <= bound_ref * (1.0 + 1e-6), "multiplier bound {bound} against {bound_ref}");
}

#[test]
fn a_solve_refused_for_its_coefficients_leaves_no_tangent() {
    // The factors are the last QP's: a tangent from them would move the
    // solution of a QP the solver never solved.
    let mut rng = StdRng::seed_from_u64(45);
    let sh = shapes()[1].clone();
    let rows = catalog(&sh);
    let dx0 = vec![0.1, 0.0, -0.1];
    let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
    let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-10));
    check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
    assert!(ipm.tangent_ready());
    qp.b.view_mut(1)[(0, 0)] = f64::NAN;
    assert_eq!(ipm.solve(&qp, &dx0), QpStatus::Failed);
    assert!(!ipm.tangent_ready(), "a tangent on the factors of the QP before");
}

/// The iterations a fixed set of solves takes: cold at a tight and at
/// RTI's tolerance, a tolerance below rounding, a degenerate row with and
/// without the complementarity floor, and an RTI sequence of perturbed QPs
/// from the shifted multipliers (speculative, warm and cold starts). The
/// solutions are checked elsewhere; these counts are the method's speed,
/// which a change of its tuning or its exits moves: such a change updates
/// them in its commit, with its measurements.
#[test]
fn the_iteration_counts_of_a_fixed_set_of_solves_are_pinned() {
    let mut counts = Vec::new();
    for (seed, sh) in shapes().into_iter().enumerate() {
        let mut rng = StdRng::seed_from_u64(100 + seed as u64);
        let rows = catalog(&sh);
        let dx0 = if sh.free_x0 { vec![0.0; NX] } else { vec![0.1, -0.1, 0.05] };
        let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
        qp.q_x *= 20.0;
        for tol in [1e-10, 1e-6, 1e-17] {
            let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(tol).warm_start(false));
            assert!(ipm.prepare(&qp));
            let status = ipm.solve(&qp, &dx0);
            counts.push((status, ipm.iterations()));
        }
        let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-6));
        for _ in 0..8 {
            assert!(ipm.prepare(&qp));
            let status = ipm.solve(&qp, &dx0);
            counts.push((status, ipm.iterations()));
            ipm.shift_warm_start();
            perturb(&mut qp, &mut rng);
        }
    }
    let solved = |n: &[u32]| n.iter().map(|&k| (QpStatus::Solved, k)).collect::<Vec<_>>();
    let expected: Vec<Vec<(QpStatus, u32)>> = vec![
        // one stage, bounds alone: cold at 1e-10, 1e-6, 1e-17; the sequence
        vec![(QpStatus::Solved, 6), (QpStatus::Solved, 5), (QpStatus::AlmostSolved, 12)],
        solved(&[5, 2, 2, 2, 2, 2, 2, 2]),
        // soft rows: cold at 1e-10, 1e-6, 1e-17; the sequence
        vec![(QpStatus::Solved, 8), (QpStatus::Solved, 6), (QpStatus::AlmostSolved, 13)],
        solved(&[6, 13, 8, 20, 11, 15, 8, 13]),
        // duplicate rows: cold at 1e-10, 1e-6, 1e-17; the sequence
        vec![(QpStatus::Solved, 10), (QpStatus::Solved, 9), (QpStatus::AlmostSolved, 11)],
        solved(&[9, 17, 12, 16, 12, 20, 10, 23]),
        // free x_0: cold at 1e-10, 1e-6, 1e-17; the sequence
        vec![(QpStatus::Solved, 8), (QpStatus::Solved, 7), (QpStatus::AlmostSolved, 10)],
        solved(&[7, 21, 12, 8, 16, 11, 21, 10]),
    ];
    assert_eq!(counts, expected.concat());
}
