//! The Riccati IPM on small random stagewise QPs (bounds, soft rows with
//! both sides, redundant rows, a free initial state, infeasible rows),
//! against a dense KKT solve on the active set it finds, which is then
//! checked to satisfy every optimality condition on its own: so the
//! reference is the QP's solution whether or not the IPM found the right
//! active set.

use super::{RiccatiIpm, StageDims};
use crate::model::SoftPenalty;
use crate::qp::rows::{Row, RowsByKind, Slack};
use crate::qp::{OcpQp, OcpQpSolver, QpStatus, RowKind, Rows, Tangents};
use crate::settings::RiccatiSettings;
use alloc::vec::Vec;
use nalgebra::{DMatrix, DVector};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

pub(super) const NX: usize = 3;
pub(super) const NU: usize = 2;

pub(super) struct Dims;
impl StageDims for Dims {
    const NX: usize = NX;
    const NU: usize = NU;
}

/// The rows of a test QP.
#[derive(Clone, Debug)]
pub(super) struct Shape {
    pub(super) n: usize,
    /// Path rows per stage; `soft[i]`: row `i` is soft, with both sides.
    pub(super) soft: Vec<bool>,
    /// Terminal rows (upper sides).
    pub(super) ngn: usize,
    /// The first hard path row appears twice at every stage.
    pub(super) duplicate: bool,
    /// The initial state is a variable, with an upper bound on its first entry.
    pub(super) free_x0: bool,
}

impl Shape {
    pub(super) fn ng(&self) -> usize {
        self.soft.len()
    }
}

/// The catalog in the order `Rows::new` lays it out: per stage the control
/// bounds (both sides), an upper bound on state 0 (stages `1..=N`, and 0
/// when free), the path rows; the terminal rows at stage `N`; the slack
/// rows last.
pub(super) fn catalog(sh: &Shape) -> Rows {
    let (mut rows, mut slacks, mut stage_start) = (Vec::new(), Vec::new(), Vec::new());
    // As `Rows::new` marks them: a bound's coefficient never changes, so
    // only the first gather takes it.
    let row = |kind, upper, slack| {
        let constant_coefficients = matches!(kind, RowKind::Control { .. } | RowKind::State { .. });
        Row { kind, upper, slack, constant_coefficients }
    };
    for k in 0..=sh.n {
        stage_start.push(rows.len());
        if k < sh.n {
            for i in 0..NU {
                rows.push(row(RowKind::Control { k, i }, false, None));
                rows.push(row(RowKind::Control { k, i }, true, None));
            }
        }
        if k > 0 || sh.free_x0 {
            rows.push(row(RowKind::State { k, i: 0 }, true, None));
        }
        if k < sh.n {
            for (i, &soft) in sh.soft.iter().enumerate() {
                if soft {
                    slacks.push(Slack { penalty: SoftPenalty { l1: 2.0, l2: 5.0 } });
                    let j = Some(slacks.len() - 1);
                    rows.push(row(RowKind::Path { k, i }, false, j));
                    rows.push(row(RowKind::Path { k, i }, true, j));
                } else {
                    rows.push(row(RowKind::Path { k, i }, true, None));
                    if sh.duplicate && i == 0 {
                        rows.push(row(RowKind::Path { k, i }, true, None));
                    }
                }
            }
        } else {
            for i in 0..sh.ngn {
                rows.push(row(RowKind::Terminal { i }, true, None));
            }
        }
    }
    stage_start.push(rows.len());
    for j in 0..slacks.len() {
        rows.push(Row { kind: RowKind::Slack { j }, upper: true, slack: Some(j), constant_coefficients: true });
    }
    Rows { rows, slacks, stage_start, by_kind: RowsByKind::default() }
}

/// Each row's entries in `(x_k, u_k)`: path rows are dense.
pub(super) fn nonzeros(rows: &Rows) -> Vec<Vec<usize>> {
    let row_nz = |r: &Row| match r.kind {
        RowKind::Control { i, .. } => vec![NX + i],
        RowKind::State { i, .. } => vec![i],
        RowKind::Path { .. } => (0..NX + NU).collect(),
        RowKind::Terminal { .. } => (0..NX).collect(),
        RowKind::Slack { .. } => vec![],
    };
    rows.rows.iter().map(row_nz).collect()
}

/// The dense form of a stagewise QP in `y = (x_0..x_N, u_0..u_{N-1}, s)`:
/// `min 1/2 y'Hy + g'y  s.t.  E y = e,  C y <= b`.
pub(super) struct Dense {
    h: DMatrix<f64>,
    g: DVector<f64>,
    e_mat: DMatrix<f64>,
    e: DVector<f64>,
    c: DMatrix<f64>,
    b: DVector<f64>,
}

pub(super) fn dense(sh: &Shape, rows: &Rows, qp: &OcpQp, dx0: &[f64]) -> Dense {
    let n = sh.n;
    let (uo, so) = ((n + 1) * NX, (n + 1) * NX + n * NU);
    let ny = so + rows.slacks.len();
    let (xi, ui) = (|k: usize| k * NX, |k: usize| uo + k * NU);
    let mut h = DMatrix::zeros(ny, ny);
    let mut g = DVector::zeros(ny);
    for k in 0..=n {
        h.view_mut((xi(k), xi(k)), (NX, NX)).copy_from(&qp.q_xx.view(k));
        g.rows_mut(xi(k), NX).copy_from(&qp.q_x.column(k));
    }
    for k in 0..n {
        h.view_mut((xi(k), ui(k)), (NX, NU)).copy_from(&qp.s_xu.view(k));
        h.view_mut((ui(k), xi(k)), (NU, NX)).copy_from(&qp.s_xu.view(k).transpose());
        h.view_mut((ui(k), ui(k)), (NU, NU)).copy_from(&qp.r_uu.view(k));
        g.rows_mut(ui(k), NU).copy_from(&qp.r_u.column(k));
    }
    for (j, s) in rows.slacks.iter().enumerate() {
        h[(so + j, so + j)] = s.penalty.l2;
        g[so + j] = 0.5 * s.penalty.l1;
    }
    let m_eq = n * NX + if sh.free_x0 { 0 } else { NX };
    let mut e_mat = DMatrix::zeros(m_eq, ny);
    let mut e = DVector::zeros(m_eq);
    for k in 0..n {
        let r = k * NX;
        e_mat.view_mut((r, xi(k)), (NX, NX)).copy_from(&qp.a.view(k));
        e_mat.view_mut((r, ui(k)), (NX, NU)).copy_from(&qp.b.view(k));
        for i in 0..NX {
            e_mat[(r + i, xi(k + 1) + i)] = -1.0;
        }
        e.rows_mut(r, NX).copy_from(&(-qp.d.column(k)));
    }
    if !sh.free_x0 {
        for i in 0..NX {
            e_mat[(n * NX + i, i)] = 1.0;
            e[n * NX + i] = dx0[i];
        }
    }
    let mut c = DMatrix::zeros(rows.len(), ny);
    for (r, row) in rows.rows.iter().enumerate() {
        let sign = if row.upper { 1.0 } else { -1.0 };
        match row.kind {
            RowKind::Control { k, i } => c[(r, ui(k) + i)] = sign,
            RowKind::State { k, i } => c[(r, xi(k) + i)] = sign,
            RowKind::Path { k, i } => {
                for j in 0..NX {
                    c[(r, xi(k) + j)] = sign * qp.g_x.view(k)[(i, j)];
                }
                for j in 0..NU {
                    c[(r, ui(k) + j)] = sign * qp.g_u.view(k)[(i, j)];
                }
            }
            RowKind::Terminal { i } => {
                for j in 0..NX {
                    c[(r, xi(n) + j)] = sign * qp.g_n_x[(i, j)];
                }
            }
            RowKind::Slack { .. } => {}
        }
        if let Some(j) = row.slack {
            c[(r, so + j)] = -1.0;
        }
    }
    Dense { h, g, e_mat, e, c, b: qp.rhs.clone() }
}

/// A random convex QP over `rows`, feasible with a margin: its right-hand
/// sides are those of a trajectory of the dynamics plus 0.05 to 0.5.
pub(super) fn random_qp(sh: &Shape, rows: &Rows, rng: &mut StdRng, dx0: &[f64]) -> OcpQp {
    let n = sh.n;
    let mut qp = OcpQp::new((NX, NU, sh.ng(), sh.ngn), n, rows);
    let mut rand = |r: usize, c: usize, scale: f64| DMatrix::from_fn(r, c, |_, _| scale * rng.gen_range(-1.0..1.0));
    for k in 0..=n {
        // A positive definite stage Hessian [Q S; S' R], split in blocks.
        let l = rand(NX + NU, NX + NU, 1.0);
        let w = &l * l.transpose() + DMatrix::identity(NX + NU, NX + NU) * 0.2;
        qp.q_xx.view_mut(k).copy_from(&w.view((0, 0), (NX, NX)));
        qp.q_x.column_mut(k).copy_from(&rand(NX, 1, 1.0).column(0));
        if k < n {
            qp.s_xu.view_mut(k).copy_from(&w.view((0, NX), (NX, NU)));
            qp.r_uu.view_mut(k).copy_from(&w.view((NX, NX), (NU, NU)));
            qp.r_u.column_mut(k).copy_from(&rand(NU, 1, 1.0).column(0));
            qp.a.view_mut(k).copy_from(&(DMatrix::identity(NX, NX) + rand(NX, NX, 0.3)));
            qp.b.view_mut(k).copy_from(&(rand(NX, NU, 0.5)));
            qp.d.column_mut(k).copy_from(&rand(NX, 1, 0.1).column(0));
            qp.g_x.view_mut(k).copy_from(&(rand(sh.ng(), NX, 1.0)));
            qp.g_u.view_mut(k).copy_from(&(rand(sh.ng(), NU, 1.0)));
        }
    }
    qp.g_n_x = rand(sh.ngn, NX, 1.0);
    // A feasible point: a trajectory under small controls.
    let mut y = DVector::zeros((n + 1) * NX + n * NU + rows.slacks.len());
    let free_x0 = rand(NX, 1, 0.2);
    for i in 0..NX {
        y[i] = if sh.free_x0 { free_x0[i] } else { dx0[i] };
    }
    for k in 0..n {
        let u = rand(NU, 1, 0.1);
        y.rows_mut((n + 1) * NX + k * NU, NU).copy_from(&u.column(0));
        let next = qp.a.view(k) * y.rows(k * NX, NX) + qp.b.view(k) * u.column(0) + qp.d.column(k);
        y.rows_mut((k + 1) * NX, NX).copy_from(&next);
    }
    qp.rhs.fill(0.0);
    let cy = &dense(sh, rows, &qp, dx0).c * &y;
    let mut margin = || rng.gen_range(0.05..0.5);
    for (r, row) in rows.rows.iter().enumerate() {
        qp.rhs[r] = if matches!(row.kind, RowKind::Slack { .. }) { 0.0 } else { cy[r] + margin() };
    }
    qp
}

/// The solution of the equality-constrained QP with the rows `active` as
/// equalities (least squares through an SVD: redundant rows make the KKT
/// matrix singular, and the primal part stays unique), then the
/// conditions that make it the inequality QP's solution: every row
/// satisfied, every active multiplier nonnegative. Returns `y` and the
/// worst violation of those conditions.
fn dense_kkt(d: &Dense, active: &[usize]) -> (DVector<f64>, f64) {
    let (ny, me, ma) = (d.h.nrows(), d.e_mat.nrows(), active.len());
    let dim = ny + me + ma;
    let mut k = DMatrix::zeros(dim, dim);
    let mut rhs = DVector::zeros(dim);
    k.view_mut((0, 0), (ny, ny)).copy_from(&d.h);
    k.view_mut((0, ny), (ny, me)).copy_from(&d.e_mat.transpose());
    k.view_mut((ny, 0), (me, ny)).copy_from(&d.e_mat);
    rhs.rows_mut(0, ny).copy_from(&(-&d.g));
    rhs.rows_mut(ny, me).copy_from(&d.e);
    for (p, &r) in active.iter().enumerate() {
        let row = d.c.row(r);
        k.view_mut((ny + me + p, 0), (1, ny)).copy_from(&row);
        k.view_mut((0, ny + me + p), (ny, 1)).copy_from(&row.transpose());
        rhs[ny + me + p] = d.b[r];
    }
    let sol = k.svd(true, true).solve(&rhs, 1e-12).expect("SVD solve");
    let y = sol.rows(0, ny).into_owned();
    let slack = &d.b - &d.c * &y;
    let mut worst = slack.iter().fold(0.0f64, |w, &s| w.max(-s));
    for p in 0..ma {
        worst = worst.max(-sol[ny + me + p]);
    }
    (y, worst)
}

/// The IPM's solution as `y`.
pub(super) fn ipm_y(ipm: &RiccatiIpm<Dims>) -> DVector<f64> {
    let mut y: Vec<f64> = ipm.x.as_slice().to_vec();
    y.extend_from_slice(ipm.u.as_slice());
    y.extend_from_slice(&ipm.s);
    DVector::from_vec(y)
}

pub(super) fn new_ipm(sh: &Shape, rows: &Rows, settings: RiccatiSettings) -> RiccatiIpm<Dims> {
    RiccatiIpm::<Dims>::new(sh.n, rows, nonzeros(rows), settings, sh.free_x0)
}

/// Solves `qp` with `ipm` from `dx0` and checks it against the dense
/// reference on the active set it found; returns the largest difference.
pub(super) fn check_against_dense(sh: &Shape, rows: &Rows, ipm: &mut RiccatiIpm<Dims>, qp: &OcpQp, dx0: &[f64]) -> f64 {
    assert!(ipm.prepare(qp));
    let status = ipm.solve(qp, dx0);
    assert_eq!(status, QpStatus::Solved, "{} iterations", ipm.iterations);
    let d = dense(sh, rows, qp, dx0);
    let active: Vec<usize> = (0..rows.len()).filter(|&r| ipm.lam[r] > ipm.t[r]).collect();
    let (y_ref, violation) = dense_kkt(&d, &active);
    assert!(violation < 1e-8, "the dense reference on the IPM's active set is not optimal: {violation:e}");
    let diff = (ipm_y(ipm) - &y_ref).amax();
    assert!(diff < 1e-6, "IPM against the dense KKT solve: {diff:e} (active rows {})", active.len());
    diff
}

pub(super) fn shapes() -> Vec<Shape> {
    vec![
        Shape { n: 1, soft: vec![], ngn: 0, duplicate: false, free_x0: false },
        Shape { n: 4, soft: vec![false, true], ngn: 1, duplicate: false, free_x0: false },
        Shape { n: 6, soft: vec![false, false, true], ngn: 2, duplicate: true, free_x0: false },
        Shape { n: 5, soft: vec![true, false], ngn: 1, duplicate: false, free_x0: true },
    ]
}

#[test]
fn random_qps_match_a_dense_kkt_solve() {
    let mut rng = StdRng::seed_from_u64(7);
    for sh in shapes() {
        let rows = catalog(&sh);
        for trial in 0..6 {
            let dx0: Vec<f64> = (0..NX).map(|_| rng.gen_range(-0.5..0.5)).collect();
            let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
            // Pull the unconstrained optimum far out, so that rows are active.
            qp.q_x *= 5.0 * (1 + trial) as f64;
            qp.r_u *= 5.0 * (1 + trial) as f64;
            let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-10).warm_start(false));
            let dx0 = if sh.free_x0 { vec![0.0; NX] } else { dx0 };
            check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
            // Exact Newton steps take these QPs in 7-11 iterations from the
            // cold start; a wrong search direction still ends at the
            // solution, but slowly.
            assert!(ipm.iterations <= 16, "{sh:?}, trial {trial}: {} iterations", ipm.iterations);
        }
    }
}

#[test]
fn warm_starts_from_the_shifted_multipliers_reach_the_same_solution() {
    // A sequence of QPs as RTI makes them: each the last one shifted and
    // perturbed, solved from the last multipliers (speculative start,
    // active-set corrections, then the ordinary warm start).
    let mut rng = StdRng::seed_from_u64(11);
    for sh in shapes().into_iter().filter(|s| !s.free_x0) {
        let rows = catalog(&sh);
        let dx0 = vec![0.1; NX];
        let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
        qp.q_x *= 20.0;
        let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-10));
        for _ in 0..8 {
            check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
            ipm.shift_warm_start();
            for v in qp.q_x.iter_mut().chain(qp.r_u.iter_mut()) {
                *v += rng.gen_range(-0.5..0.5);
            }
            for v in qp.rhs.iter_mut().filter(|v| **v > 0.0) {
                *v = (*v + rng.gen_range(-0.05..0.05)).max(0.01);
            }
        }
    }
}

#[cfg(feature = "std")]
#[test]
fn every_back_end_solves_the_same_stagewise_qp() {
    use crate::qp::matrix::MatrixSolver;
    use crate::settings::ClarabelSettings;
    let mut rng = StdRng::seed_from_u64(3);
    let sh = Shape { n: 5, soft: vec![false, true], ngn: 1, duplicate: false, free_x0: false };
    let rows = catalog(&sh);
    let dx0 = vec![0.2, -0.1, 0.3];
    let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
    qp.q_x *= 10.0;
    let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-10));
    check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
    let (mut dx, mut du) = (DMatrix::zeros(NX, sh.n + 1), DMatrix::zeros(NU, sh.n));
    let (mut dx_ref, mut du_ref) = (dx.clone(), du.clone());
    ipm.step_into(&qp, &dx0, &mut dx_ref, &mut du_ref);
    for settings in [ClarabelSettings::sparse(), ClarabelSettings::condensed()] {
        let dims = (NX, NU, sh.ng(), sh.ngn);
        let mut solver = MatrixSolver::clarabel(dims, sh.n, rows.clone(), &settings).unwrap();
        assert!(solver.prepare(&qp));
        assert!(solver.solve(&qp, &dx0).is_usable());
        solver.step_into(&qp, &dx0, &mut dx, &mut du);
        let diff = (&dx - &dx_ref).amax().max((&du - &du_ref).amax());
        assert!(diff < 1e-6, "{:?}: {diff:e}", settings.form);
    }
}

#[test]
fn contradicting_hard_rows_are_reported_infeasible() {
    let mut rng = StdRng::seed_from_u64(5);
    let sh = Shape { n: 3, soft: vec![false], ngn: 0, duplicate: false, free_x0: false };
    let rows = catalog(&sh);
    let dx0 = vec![0.0; NX];
    let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
    // u_0,0 <= -1 and u_0,0 >= 1.
    qp.rhs[0] = -1.0;
    qp.rhs[1] = -1.0;
    let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default());
    assert!(ipm.prepare(&qp));
    let status = ipm.solve(&qp, &dx0);
    // Named as such: the multipliers diverge (not a failed factorization
    // or a run out of iterations).
    assert_eq!(status, QpStatus::Infeasible);
    // The next, feasible QP is solved: nothing of the failure stays.
    let qp = random_qp(&sh, &rows, &mut rng, &dx0);
    check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
}

#[test]
fn a_non_finite_coefficient_is_refused_in_the_preparation() {
    let mut rng = StdRng::seed_from_u64(9);
    let sh = Shape { n: 3, soft: vec![true], ngn: 0, duplicate: false, free_x0: false };
    let rows = catalog(&sh);
    let dx0 = vec![0.0; NX];
    let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
    let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default());
    qp.g_u.view_mut(1)[(0, 1)] = f64::NAN;
    assert!(!ipm.prepare(&qp));
    qp.g_u.view_mut(1)[(0, 1)] = 0.3;
    qp.a.view_mut(2)[(1, 1)] = f64::INFINITY;
    assert!(!ipm.prepare(&qp));
    qp.a.view_mut(2)[(1, 1)] = 1.0;
    check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
    // After a gather, only the varying rows are taken again: a NaN there
    // must still be seen.
    qp.g_x.view_mut(2)[(0, 2)] = f64::NAN;
    assert!(!ipm.prepare(&qp));
}

#[test]
fn the_tangent_step_is_the_first_order_move_of_the_solution() {
    let mut rng = StdRng::seed_from_u64(13);
    let sh = Shape { n: 6, soft: vec![false, true], ngn: 1, duplicate: false, free_x0: false };
    let rows = catalog(&sh);
    let dx0 = vec![0.1, 0.0, -0.1];
    let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
    qp.q_x *= 10.0;
    let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-10));
    check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
    let delta = [1e-4, -2e-4, 1e-4];
    let (mut dx, mut du) = (DMatrix::zeros(NX, sh.n + 1), DMatrix::zeros(NU, sh.n));
    assert!(ipm.tangent_ready());
    ipm.tangent_into(&delta, &mut dx, &mut du);
    let moved: Vec<f64> = dx0.iter().zip(delta).map(|(a, b)| a + b).collect();
    let mut again = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-10).warm_start(false));
    check_against_dense(&sh, &rows, &mut again, &qp, &moved);
    let diff = (&dx - &again.x).amax().max((&du - &again.u).amax());
    // First order in |delta| = 2e-4: the error is of its square (and the
    // tolerance), against a move of the size of delta itself.
    assert!(diff < 1e-6, "tangent against the QP solved at the moved state: {diff:e}");
    let moved_by = (&again.x - &ipm.x).amax();
    assert!(moved_by > 1e-5, "the move itself is {moved_by:e}");
}

#[test]
fn dynamics_multipliers_from_stationarity_are_the_ipms_own() {
    // The exact Hessian contracts the dynamics with multipliers that every
    // back end must give; they are rebuilt from (dx, du, lambda) alone.
    let mut rng = StdRng::seed_from_u64(29);
    for sh in shapes() {
        let rows = catalog(&sh);
        let dx0: Vec<f64> = if sh.free_x0 { vec![0.0; NX] } else { (0..NX).map(|_| rng.gen_range(-0.5..0.5)).collect() };
        let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
        qp.q_x *= 10.0;
        let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-12).warm_start(false));
        assert!(ipm.prepare(&qp));
        assert_eq!(ipm.solve(&qp, &dx0), QpStatus::Solved);
        let (mut dx, mut du) = (DMatrix::zeros(NX, sh.n + 1), DMatrix::zeros(NU, sh.n));
        ipm.step_into(&qp, &dx0, &mut dx, &mut du);
        let mut nu = DMatrix::zeros(NX, sh.n);
        qp.dynamics_multipliers(&rows, (&dx, &du), ipm.row_multipliers(), &mut nu);
        let diff = (&nu - &ipm.nu_mult).amax();
        assert!(diff < 1e-7 * (1.0 + ipm.nu_mult.amax()), "n {}: {diff:e} from the IPM's {}", sh.n, ipm.nu_mult);
    }
}

#[test]
fn the_initial_state_tangent_needs_a_factorization_and_a_fixed_initial_state() {
    // Before any solve there are no factors to step on; with a free
    // initial state (an estimation window) x_0 is not the tangent's input.
    let mut rng = StdRng::seed_from_u64(17);
    for free_x0 in [false, true] {
        let sh = Shape { n: 5, soft: vec![true, false], ngn: 1, duplicate: false, free_x0 };
        let rows = catalog(&sh);
        let dx0 = vec![0.1, 0.0, -0.1];
        let qp = random_qp(&sh, &rows, &mut rng, &dx0);
        let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-10));
        assert!(!ipm.tangent_ready(), "free_x0 {free_x0}: ready before any solve");
        check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
        assert_eq!(ipm.tangent_ready(), !free_x0, "free_x0 {free_x0}: after a solve");
    }
}

#[test]
fn a_tangent_may_exceed_a_hard_row_by_the_scaled_tolerance_only() {
    // The allowance is 1e2 * tolerance * (1 + |rhs|): with rhs = 2, a state
    // 2.5 * 1e2 * tolerance past its bound passes and 3.5 times does not.
    let mut rng = StdRng::seed_from_u64(23);
    let sh = Shape { n: 4, soft: vec![true], ngn: 0, duplicate: false, free_x0: false };
    let rows = catalog(&sh);
    let dx0 = vec![0.1, 0.0, -0.1];
    let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
    let state_rows: Vec<(usize, usize)> = (0..rows.len())
        .filter_map(|r| match rows.rows[r].kind {
            RowKind::State { k, i: 0 } => Some((r, k)),
            _ => None,
        })
        .collect();
    assert_eq!(state_rows.len(), sh.n, "one upper state bound per stage after the first");
    for &(r, _) in &state_rows {
        qp.rhs[r] = 2.0;
    }
    let tolerance = 1e-8;
    let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(tolerance));
    check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
    let unit = 1e2 * tolerance;
    let (dx, du) = (DMatrix::zeros(NX, sh.n + 1), DMatrix::zeros(NU, sh.n));
    assert!(ipm.tangent_satisfies_hard_rows(&qp, &dx, &du), "zero step");
    for &(_, k) in &state_rows {
        for (units, passes) in [(2.5, true), (3.5, false)] {
            let mut past = dx.clone();
            past[(0, k)] = 2.0 + units * unit;
            assert_eq!(ipm.tangent_satisfies_hard_rows(&qp, &past, &du), passes, "stage {k}, {units} units past");
        }
    }
}

#[test]
fn a_warm_start_lifts_small_products_to_the_centrality_keeping_their_ratio() {
    use super::Start;
    let sh = shapes()[1].clone();
    let rows = catalog(&sh);
    let settings = RiccatiSettings::default();
    let (floor, centrality) = (settings.tuning.warm_start_floor, settings.tuning.warm_start_centrality);
    let mut ipm = new_ipm(&sh, &rows, settings);
    let m = ipm.t.len();
    // Per row, in turn: a product below the centrality, one above it, and
    // a slack below the floor (then a product below the centrality too).
    let (slacks, multipliers) = ([0.05, 2.0, 1e-5], [0.02, 1.0, 3.0]);
    let b = DVector::from_fn(m, |i, _| slacks[i % 3]);
    for (i, l) in ipm.lam.iter_mut().enumerate() {
        *l = multipliers[i % 3];
    }
    ipm.start_point(&b, Start::Warm);
    for i in 0..m {
        let (t0, l0) = (slacks[i % 3].max(floor), multipliers[i % 3].max(floor));
        let (t, l) = (ipm.t[i], ipm.lam[i]);
        if t0 * l0 < centrality {
            assert!((t * l - centrality).abs() < 1e-14, "row {i}: product {} not lifted to {centrality}", t * l);
            assert!((t / l - t0 / l0).abs() < 1e-12 * (t0 / l0), "row {i}: the ratio moved");
        } else {
            assert_eq!((t, l), (t0, l0), "row {i}: a product above the centrality was moved");
        }
        assert_eq!(ipm.sigma[i], l * (1.0 / t));
    }
    // Cold: slacks at least one, multipliers one.
    ipm.start_point(&b, Start::Cold);
    for i in 0..m {
        assert_eq!((ipm.t[i], ipm.lam[i]), (slacks[i % 3].max(1.0), 1.0), "row {i}");
    }
}

#[test]
fn the_shift_maps_each_row_to_its_twin_one_stage_later() {
    use super::shift_map;
    // With 7 terminal rows the last stage has as many rows as the one
    // before it, in another layout: the map must not take one for the other.
    let equal_counts = Shape { n: 4, soft: vec![false, true], ngn: 7, duplicate: false, free_x0: false };
    for sh in shapes().into_iter().chain([equal_counts]) {
        let rows = catalog(&sh);
        let src = shift_map(&rows, sh.n);
        assert_eq!(src.len(), rows.len());
        let stage = |r: usize| rows.stage_start.iter().rposition(|&s| s <= r).unwrap();
        let same = |a: &Row, b: &Row| {
            core::mem::discriminant(&a.kind) == core::mem::discriminant(&b.kind)
                && a.upper == b.upper
                && a.slack.is_some() == b.slack.is_some()
        };
        let slack_row = |j: usize| rows.rows.iter().position(|row| matches!(row.kind, RowKind::Slack { j: i } if i == j)).unwrap();
        let mut moved = 0;
        for (r, &s) in src.iter().enumerate() {
            let (a, b) = (&rows.rows[r], &rows.rows[s]);
            if matches!(a.kind, RowKind::Slack { .. }) {
                continue;
            }
            if let (Some(j), true) = (a.slack, s != r) {
                // A soft row's slack row follows it.
                let jn = b.slack.unwrap();
                assert_eq!(src[slack_row(j)], slack_row(jn), "{sh:?}: the slack row of row {r} does not follow it");
            }
            if s == r {
                continue;
            }
            moved += 1;
            assert!(same(a, b), "{sh:?}: row {r} mapped to a row of another kind");
            assert_eq!(stage(s), stage(r) + 1, "{sh:?}: row {r} mapped to a row not one stage later");
            assert_eq!(s - rows.stage_start[stage(s)], r - rows.stage_start[stage(r)], "{sh:?}: row {r} to another position");
        }
        // Every stage with the next one's layout moves: from 1 to N - 2 at
        // least (stage 0 has no state rows, stage N none of the controls).
        let interior: usize = (1..sh.n.saturating_sub(1)).map(|k| rows.stage_start[k + 1] - rows.stage_start[k]).sum();
        assert!(moved >= interior, "{sh:?}: {moved} rows moved, {interior} expected at least");
    }
}

/// A tolerance below the residuals' rounding floor: the iterations stop
/// once complementarity is far below it with the residuals still above
/// (`IpmTuning::stall_ratio`), as `AlmostSolved`, well before the iteration
/// limit, at the QP's solution.
#[test]
fn a_tolerance_below_rounding_ends_almost_solved_at_the_solution() {
    let mut rng = StdRng::seed_from_u64(3);
    for sh in shapes() {
        let rows = catalog(&sh);
        let dx0 = vec![0.0; NX];
        let qp = random_qp(&sh, &rows, &mut rng, &dx0);
        let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-17).warm_start(false));
        assert!(ipm.prepare(&qp));
        let status = ipm.solve(&qp, &dx0);
        // Measured: 10-12 iterations; the limit is 60.
        assert_eq!(status, QpStatus::AlmostSolved, "{sh:?}: after {} iterations", ipm.iterations);
        assert!(ipm.iterations <= 16, "{sh:?}: {} iterations", ipm.iterations);
        let d = dense(&sh, &rows, &qp, &dx0);
        let active: Vec<usize> = (0..rows.len()).filter(|&r| ipm.lam[r] > ipm.t[r]).collect();
        let (y_ref, violation) = dense_kkt(&d, &active);
        assert!(violation < 1e-8, "the dense reference on the IPM's active set is not optimal: {violation:e}");
        let diff = (ipm_y(&ipm) - &y_ref).amax();
        assert!(diff < 1e-8, "{sh:?}: {diff:e} from the dense KKT solve");
    }
}

/// The same QP moved to its solution `z*`: gradient `g + H z*`, defects
/// and row bounds less what `z*` uses of them, so that its solution is
/// the zero step with `z*`'s multipliers (the QP an SQP step sees once it
/// has converged).
pub(super) fn moved_to(sh: &Shape, rows: &Rows, qp: &OcpQp, dx0: &[f64], y: &DVector<f64>) -> OcpQp {
    let (n, uo) = (sh.n, (sh.n + 1) * NX);
    let d = dense(sh, rows, qp, dx0);
    let gradient = &d.h * y + &d.g;
    // The first `n NX` rows of `E y - e` are `A x + B u + d - x_next`.
    let defects = &d.e_mat * y - &d.e;
    let mut moved = qp.clone();
    for k in 0..=n {
        moved.q_x.column_mut(k).copy_from(&gradient.rows(k * NX, NX));
    }
    for k in 0..n {
        moved.r_u.column_mut(k).copy_from(&gradient.rows(uo + k * NU, NU));
        moved.d.column_mut(k).copy_from(&defects.rows(k * NX, NX));
    }
    moved.rhs = &qp.rhs - &d.c * y;
    moved
}

/// RTI's common case: the QP after a converged step has the zero step as
/// its solution with the last active set. The speculative start (Newton
/// steps from the last multipliers toward their complementarity) takes it
/// in one iteration (measured: 1 on all four; cold 6-9).
#[test]
fn the_speculative_start_takes_a_converged_steps_qp_in_one_iteration() {
    let mut rng = StdRng::seed_from_u64(21);
    let sh = Shape { n: 5, soft: vec![false, false], ngn: 1, duplicate: false, free_x0: false };
    let rows = catalog(&sh);
    for trial in 0..4 {
        let dx0: Vec<f64> = (0..NX).map(|_| rng.gen_range(-0.5..0.5)).collect();
        let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
        qp.q_x *= 10.0;
        qp.r_u *= 10.0;
        let settings = RiccatiSettings::default().tolerance(1e-9);
        let mut ipm = new_ipm(&sh, &rows, settings);
        check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
        let active = (0..rows.len()).filter(|&r| ipm.lam[r] > ipm.t[r]).count();
        let moved = moved_to(&sh, &rows, &qp, &dx0, &ipm_y(&ipm));
        let zero = vec![0.0; NX];
        // RTI's QP tolerance.
        ipm.set_tolerance(1e-6);
        assert!(ipm.prepare(&moved));
        assert_eq!(ipm.solve(&moved, &zero), QpStatus::Solved);
        let speculative = ipm.iterations;
        let step = ipm_y(&ipm).amax();
        assert!(step < 1e-7, "trial {trial}: a step of {step:e} where zero is the solution");
        let mut cold = new_ipm(&sh, &rows, settings.tolerance(1e-6).warm_start(false));
        assert!(cold.prepare(&moved));
        assert_eq!(cold.solve(&moved, &zero), QpStatus::Solved);
        assert!(
            speculative <= 1 && cold.iterations >= 5,
            "trial {trial} ({active} rows active): speculative {speculative}, cold {} iterations",
            cold.iterations
        );
    }
}

/// The smallest eigenvalue of `d`'s Hessian on the null space of the
/// dynamics and the rows `active` (the curvature that decides whether a
/// KKT point is a local minimum).
fn least_reduced_eigenvalue(d: &Dense, active: &[usize]) -> f64 {
    let ny = d.h.nrows();
    let mut a = DMatrix::zeros(d.e_mat.nrows() + active.len(), ny);
    a.view_mut((0, 0), (d.e_mat.nrows(), ny)).copy_from(&d.e_mat);
    for (p, &r) in active.iter().enumerate() {
        a.row_mut(d.e_mat.nrows() + p).copy_from(&d.c.row(r));
    }
    // The eigenvectors of A'A with eigenvalue zero span the null space.
    let eig = (a.transpose() * &a).symmetric_eigen();
    let basis: Vec<DVector<f64>> =
        (0..ny).filter(|&i| eig.eigenvalues[i].abs() < 1e-9).map(|i| eig.eigenvectors.column(i).into_owned()).collect();
    if basis.is_empty() {
        return f64::INFINITY;
    }
    let z = DMatrix::from_columns(&basis);
    (z.transpose() * &d.h * &z).symmetric_eigen().eigenvalues.min()
}

#[test]
fn a_newton_system_not_factorizable_off_the_active_set_is_shifted() {
    // An exact Hessian as SQP makes them: indefinite in u_0 at every
    // stage, but convex once the upper bound the gradient drives u_0 to
    // is active. At the cold start no bound is, the Newton system has no
    // Cholesky factor, and the IPM must shift it to get on; the solution
    // must still be the QP's, not the shifted one's.
    let mut rng = StdRng::seed_from_u64(5);
    for sh in shapes().into_iter().filter(|s| s.n > 1) {
        let rows = catalog(&sh);
        let dx0 = vec![0.0; NX];
        let mut qp = random_qp(&sh, &rows, &mut rng, &dx0);
        for k in 0..sh.n {
            qp.r_uu.view_mut(k)[(0, 0)] -= 12.0;
            qp.r_u[(0, k)] = -20.0;
        }
        let mut ipm = new_ipm(&sh, &rows, RiccatiSettings::default().tolerance(1e-10).warm_start(false));
        check_against_dense(&sh, &rows, &mut ipm, &qp, &dx0);
        assert!(ipm.newton_shift > 0.0, "{sh:?}: solved without a shift, so the test does not test it");
        let d = dense(&sh, &rows, &qp, &dx0);
        let active: Vec<usize> = (0..rows.len()).filter(|&r| ipm.lam[r] > ipm.t[r]).collect();
        let least = least_reduced_eigenvalue(&d, &active);
        assert!(least.is_finite() && least > 0.0, "{sh:?}: a KKT point, but not a minimum (reduced curvature {least:e})");
        assert!(d.h.clone().symmetric_eigen().eigenvalues.min() < 0.0, "{sh:?}: the Hessian is convex after all");
    }
}
