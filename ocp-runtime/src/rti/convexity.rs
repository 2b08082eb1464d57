//! Whether a stagewise QP is strictly convex on its dynamics: a Riccati
//! recursion on the Hessian blocks alone. The QP in the controls (the
//! states eliminated) is strictly convex exactly when every
//! `R_k + B_k' P_{k+1} B_k` is positive definite (and `P_0` too for a free
//! initial state); inequality rows only add positive semidefinite terms.
//! The rows the last QP found active are held as equalities, by a large
//! penalty on them in the check alone: the QP must be convex where they
//! leave it free, not along their normals (where an obstacle's multiplier
//! bends the Lagrangian concave, and the active rows keep the step out).

use crate::linalg::{
    add_to_diagonal, cholesky_in_place, col, col_mut, copy_matrix, gemm, gemm_tn, gemv_add, max_abs, symmetric_eigen_in_place,
    StageMatrices,
};
use crate::qp::{OcpQp, RowKind, Rows};
use alloc::vec::Vec;
use nalgebra::DMatrix;

/// A row counts as active where its multiplier estimate exceeds this (QP
/// units; an interior point's inactive rows end near 1e-10).
const ACTIVE_MULTIPLIER: f64 = 1e-6;
/// The penalty that holds an active row, relative to the Hessian's scale.
const ACTIVE_PENALTY: f64 = 1e6;

/// The recursion's workspace.
pub(crate) struct ReducedHessian {
    p: DMatrix<f64>,
    pa: DMatrix<f64>,
    pb: DMatrix<f64>,
    rt: DMatrix<f64>,
    m: DMatrix<f64>,
    mt: DMatrix<f64>,
    next: DMatrix<f64>,
    /// One stage's blocks with the active rows' penalty.
    q: DMatrix<f64>,
    s: DMatrix<f64>,
    r: DMatrix<f64>,
    /// For [`ReducedHessian::negative_direction`]: the feedback gains
    /// `(R~)^-1 M'` of the stages already passed, the block that failed
    /// (before its factorization) and its eigenvectors.
    gains: StageMatrices,
    failed: DMatrix<f64>,
    vectors: Vec<f64>,
    /// The last check held a soft row at its kink as a hard one, where
    /// the QP may still open the row's slack.
    held_kinks: bool,
}

/// Where the recursion ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Recursion {
    /// Every reduced block positive definite.
    Convex,
    /// Stage `k`'s `R + B'PB` (in `failed`) is not.
    Control(usize),
    /// `P_0` (in `failed`) is not, for a free initial state.
    Initial,
    /// A value that is not finite.
    NotFinite,
}

impl ReducedHessian {
    /// The workspace for `n` stages of `nx` states and `nu` controls.
    pub fn new(nx: usize, nu: usize, n: usize) -> Self {
        let wide = nx.max(nu);
        ReducedHessian {
            p: DMatrix::zeros(nx, nx),
            pa: DMatrix::zeros(nx, nx),
            pb: DMatrix::zeros(nx, nu),
            rt: DMatrix::zeros(nu, nu),
            m: DMatrix::zeros(nx, nu),
            mt: DMatrix::zeros(nu, nx),
            next: DMatrix::zeros(nx, nx),
            q: DMatrix::zeros(nx, nx),
            s: DMatrix::zeros(nx, nu),
            r: DMatrix::zeros(nu, nu),
            gains: StageMatrices::zeros((nu, nx), n),
            failed: DMatrix::zeros(wide, wide),
            vectors: vec![0.0; wide * wide],
            held_kinks: false,
        }
    }

    /// Whether `qp`'s Hessian, with `shift I` added to every block, is
    /// positive definite on the dynamics and, where `active` gives the
    /// catalog and the multiplier estimates, the rows they say are active.
    /// Allocation-free.
    pub fn is_convex(&mut self, qp: &OcpQp, active: Option<(&Rows, &[f64])>, shift: f64, free_x0: bool) -> bool {
        self.held_kinks = false;
        self.recurse(qp, active, shift, free_x0, false) == Recursion::Convex
    }

    /// Whether the last [`ReducedHessian::is_convex`] held a soft row at
    /// its kink (multiplier below `l1`) as a hard row.
    pub fn held_kinks(&self) -> bool {
        self.held_kinks
    }

    /// Where [`ReducedHessian::is_convex`] is false: a direction `d` of
    /// negative curvature into `(dx, du)` (`nx x (N+1)`, `nu x N`), and
    /// `d' H d < 0` (QP units, the active rows held). At the first stage
    /// `k` (from the end) whose reduced block fails, `u_k` is its
    /// eigenvector of least eigenvalue, the states before it zero, and
    /// the stages after it follow the recursion's feedback, so that the
    /// curvature is that eigenvalue. `None` where the Hessian is convex or
    /// a value is not finite. Allocation-free.
    pub fn negative_direction(
        &mut self,
        (qp, active): (&OcpQp, Option<(&Rows, &[f64])>),
        shift: f64,
        free_x0: bool,
        (dx, du): (&mut DMatrix<f64>, &mut DMatrix<f64>),
    ) -> Option<f64> {
        let (failed_at, size) = match self.recurse(qp, active, shift, free_x0, true) {
            Recursion::Convex | Recursion::NotFinite => return None,
            Recursion::Control(k) => (Some(k), self.rt.nrows()),
            Recursion::Initial => (None, self.p.nrows()),
        };
        let a = &mut self.failed.as_mut_slice()[..size * size];
        if !symmetric_eigen_in_place(a, &mut self.vectors, size) {
            return None;
        }
        let least = (0..size).min_by(|&i, &j| a[i * (size + 1)].total_cmp(&a[j * (size + 1)]))?;
        let curvature = a[least * (size + 1)];
        if curvature.is_nan() || curvature >= 0.0 {
            return None;
        }
        let v = &self.vectors[least * size..(least + 1) * size];
        dx.fill(0.0);
        du.fill(0.0);
        let (nx, n) = (dx.nrows(), qp.a.len());
        let next = match failed_at {
            Some(k) => {
                col_mut(du, k).copy_from_slice(v);
                gemv_add(qp.b.slice(k), nx, v, col_mut(dx, k + 1));
                k + 1
            }
            None => {
                col_mut(dx, 0).copy_from_slice(v);
                0
            }
        };
        for j in next..n {
            let (before, after) = dx.as_mut_slice().split_at_mut((j + 1) * nx);
            let (xj, xn) = (&before[j * nx..], &mut after[..nx]);
            let uj = col_mut(du, j);
            // u_j = -K_j x_j (`du` starts zero): the gain's product, negated.
            gemv_add(self.gains.slice(j), uj.len(), xj, uj);
            uj.iter_mut().for_each(|v| *v = -*v);
            gemv_add(qp.a.slice(j), nx, xj, xn);
            gemv_add(qp.b.slice(j), nx, uj, xn);
        }
        Some(curvature)
    }

    /// The Riccati recursion of the Hessian with `shift I`, the gains
    /// kept where `keep` says; the failing block left in `failed`.
    fn recurse(&mut self, qp: &OcpQp, active: Option<(&Rows, &[f64])>, shift: f64, free_x0: bool, keep: bool) -> Recursion {
        let n = qp.a.len();
        let scale = 1.0 + max_abs(qp.q_xx.as_slice()).max(max_abs(qp.r_uu.as_slice()));
        let penalty = ACTIVE_PENALTY * scale;
        let (nx, nu) = (self.q.nrows(), self.r.nrows());
        self.stage_blocks(qp, active, n, penalty);
        copy_matrix(&mut self.p, &self.q);
        add_to_diagonal(self.p.as_mut_slice(), nx, shift);
        for k in (0..n).rev() {
            self.stage_blocks(qp, active, k, penalty);
            let (a, b) = (&qp.a.view(k), &qp.b.view(k));
            gemm(1.0, &self.p, b, 0.0, &mut self.pb);
            gemm(1.0, &self.p, a, 0.0, &mut self.pa);
            copy_matrix(&mut self.rt, &self.r);
            add_to_diagonal(self.rt.as_mut_slice(), nu, shift);
            gemm_tn(1.0, b, &self.pb, 1.0, &mut self.rt);
            if keep {
                keep_block(&mut self.failed, &self.rt);
            }
            if !cholesky_in_place(&mut self.rt) {
                return if self.rt.iter().all(|v| v.is_finite()) { Recursion::Control(k) } else { Recursion::NotFinite };
            }
            // P_k = Q + A'PA - M (R~)^-1 M' with M = S + A'PB = M L^-T L^-1 M'.
            copy_matrix(&mut self.m, &self.s);
            gemm_tn(1.0, a, &self.pb, 1.0, &mut self.m);
            self.mt.tr_copy_from(&self.m);
            if !self.rt.solve_lower_triangular_mut(&mut self.mt) {
                return Recursion::NotFinite;
            }
            if keep {
                self.gains.slice_mut(k).copy_from_slice(self.mt.as_slice());
                if !self.rt.tr_solve_lower_triangular_mut(&mut self.gains.view_mut(k)) {
                    return Recursion::NotFinite;
                }
            }
            copy_matrix(&mut self.next, &self.q);
            add_to_diagonal(self.next.as_mut_slice(), nx, shift);
            gemm_tn(1.0, a, &self.pa, 1.0, &mut self.next);
            gemm_tn(-1.0, &self.mt, &self.mt, 1.0, &mut self.next);
            core::mem::swap(&mut self.p, &mut self.next);
            if !self.p.iter().all(|v| v.is_finite()) {
                return Recursion::NotFinite;
            }
        }
        if !free_x0 {
            return Recursion::Convex;
        }
        if keep {
            keep_block(&mut self.failed, &self.p);
        }
        if cholesky_in_place(&mut self.p) {
            Recursion::Convex
        } else {
            Recursion::Initial
        }
    }
}

impl ReducedHessian {
    /// Stage `k`'s blocks into `q`, `s`, `r` (`s`, `r` zero at stage `N`),
    /// with `penalty c c'` for each active row `c`.
    #[allow(clippy::needless_range_loop, reason = "`r` is a row's global index into both the rows and the multipliers")]
    fn stage_blocks(&mut self, qp: &OcpQp, active: Option<(&Rows, &[f64])>, k: usize, penalty: f64) {
        let n = qp.a.len();
        self.q.as_mut_slice().copy_from_slice(qp.q_xx.slice(k));
        if k < n {
            self.s.as_mut_slice().copy_from_slice(qp.s_xu.slice(k));
            self.r.as_mut_slice().copy_from_slice(qp.r_uu.slice(k));
        } else {
            self.s.fill(0.0);
            self.r.fill(0.0);
        }
        let Some((rows, lambda)) = active else { return };
        for r in rows.stage_start[k]..rows.stage_start[k + 1] {
            if lambda[r] <= ACTIVE_MULTIPLIER {
                continue;
            }
            // A soft row's multiplier is `l1 + 2 l2 s` where its slack `s` is
            // positive: the slack then moves with the row, which bends only
            // by the slack's curvature. Below `l1` the slack is at zero and
            // the row holds as a hard one, though the QP may open it.
            let penalty = match rows.rows[r].slack.and_then(|j| rows.slacks.get(j)) {
                Some(slack) if lambda[r] > slack.penalty.l1 => 2.0 * slack.penalty.l2,
                Some(_) => {
                    self.held_kinks = true;
                    penalty
                }
                None => penalty,
            };
            match rows.rows[r].kind {
                RowKind::Control { i, .. } => self.r[(i, i)] += penalty,
                RowKind::State { i, .. } => self.q[(i, i)] += penalty,
                // The outer products as `gx' gx` of one-row views: a row's
                // `transpose()` would allocate.
                RowKind::Path { i, .. } => {
                    let (gxk, guk) = (qp.g_x.view(k), qp.g_u.view(k));
                    let (gx, gu) = (gxk.rows(i, 1), guk.rows(i, 1));
                    gemm_tn(penalty, &gx, &gx, 1.0, &mut self.q);
                    gemm_tn(penalty, &gx, &gu, 1.0, &mut self.s);
                    gemm_tn(penalty, &gu, &gu, 1.0, &mut self.r);
                }
                RowKind::Terminal { i } => {
                    let gx = qp.g_n_x.rows(i, 1);
                    gemm_tn(penalty, &gx, &gx, 1.0, &mut self.q);
                }
                RowKind::Slack { .. } => {}
            }
        }
    }
}

/// Whether the step `(dx, du)` of `qp` has negative curvature under its
/// Hessian beyond rounding: `d'Hd < -1e-9 |d|^2`. Allocation-free.
pub fn bends_down(qp: &OcpQp, dx: &DMatrix<f64>, du: &DMatrix<f64>) -> bool {
    below_rounding(step_curvature(qp, dx, du), dx, du)
}

/// `curvature < -1e-9 |d|^2`, `d` the step `(dx, du)`.
fn below_rounding(curvature: f64, dx: &DMatrix<f64>, du: &DMatrix<f64>) -> bool {
    let size = dx.norm_squared() + du.norm_squared();
    curvature < -1e-9 * size
}

/// `d' H d` of the step `(dx, du)` over the stage blocks of `qp`'s
/// Hessian (the slacks' curvature left out). Allocation-free.
fn step_curvature(qp: &OcpQp, dx: &DMatrix<f64>, du: &DMatrix<f64>) -> f64 {
    // `a' M b` of the column-major `M` with `a.len()` rows.
    let form = |m: &[f64], a: &[f64], b: &[f64]| -> f64 {
        let mut sum = 0.0;
        for (j, &bj) in b.iter().enumerate() {
            sum += bj * crate::linalg::dot(a, &m[j * a.len()..(j + 1) * a.len()]);
        }
        sum
    };
    let mut c = 0.0;
    for k in 0..qp.q_xx.len() {
        let x = col(dx, k);
        c += form(qp.q_xx.slice(k), x, x);
        if k < qp.r_uu.len() {
            let u = col(du, k);
            c += 2.0 * form(qp.s_xu.slice(k), x, u) + form(qp.r_uu.slice(k), u, u);
        }
    }
    c
}

/// `src` into the leading `len` entries of `dst`, in `src`'s layout.
fn keep_block(dst: &mut DMatrix<f64>, src: &DMatrix<f64>) {
    let len = src.len();
    dst.as_mut_slice()[..len].copy_from_slice(src.as_slice());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::SoftPenalty;
    use crate::qp::rows::{RowsByKind, Slack};
    use crate::qp::RowKind;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    const NX: usize = 3;
    const NU: usize = 2;
    const N: usize = 6;

    #[test]
    fn a_step_bends_down_below_a_billionth_of_its_squared_length() {
        // |d|^2 = 3^2 + 4^2 = 25: the threshold is -2.5e-8.
        let (dx, du) = (DMatrix::from_element(1, 1, 3.0), DMatrix::from_element(1, 1, 4.0));
        let tie = -1e-9 * 25.0;
        assert!(below_rounding(-2.6e-8, &dx, &du));
        assert!(!below_rounding(tie, &dx, &du));
        assert!(!below_rounding(-2.4e-8, &dx, &du) && !below_rounding(0.0, &dx, &du));
    }

    /// A QP without rows whose stage blocks are `W W' - lower I`, random.
    fn qp(seed: u64, lower: f64) -> (OcpQp, Rows) {
        let rows = Rows { rows: Vec::new(), slacks: Vec::new(), stage_start: vec![0; N + 2], by_kind: RowsByKind::default() };
        let mut qp = OcpQp::new((NX, NU, 0, 0), N, &rows);
        let mut rng = StdRng::seed_from_u64(seed);
        let mut rand = |r: usize, c: usize, scale: f64| DMatrix::from_fn(r, c, |_, _| scale * rng.gen_range(-1.0..1.0));
        for k in 0..=N {
            let l = rand(NX + NU, NX + NU, 1.0);
            let w = &l * l.transpose() - DMatrix::identity(NX + NU, NX + NU) * lower;
            qp.q_xx.view_mut(k).copy_from(&w.view((0, 0), (NX, NX)));
            if k < N {
                qp.s_xu.view_mut(k).copy_from(&w.view((0, NX), (NX, NU)));
                qp.r_uu.view_mut(k).copy_from(&w.view((NX, NX), (NU, NU)));
                qp.a.view_mut(k).copy_from(&(DMatrix::identity(NX, NX) + rand(NX, NX, 0.3)));
                qp.b.view_mut(k).copy_from(&(rand(NX, NU, 0.5)));
            }
        }
        (qp, rows)
    }

    /// The largest defect of `(dx, du)` in the homogeneous dynamics.
    fn defect(qp: &OcpQp, dx: &DMatrix<f64>, du: &DMatrix<f64>) -> f64 {
        (0..N).map(|k| (qp.a.view(k) * dx.column(k) + qp.b.view(k) * du.column(k) - dx.column(k + 1)).amax()).fold(0.0, f64::max)
    }

    #[test]
    fn the_direction_of_an_indefinite_qp_keeps_the_dynamics_and_has_the_curvature_it_reports() {
        let mut found = 0;
        for seed in 0..40 {
            for free_x0 in [false, true] {
                let (qp, _) = qp(seed, 0.8);
                let mut reduced = ReducedHessian::new(NX, NU, N);
                let (mut dx, mut du) = (DMatrix::zeros(NX, N + 1), DMatrix::zeros(NU, N));
                let convex = reduced.is_convex(&qp, None, 0.0, free_x0);
                let direction = reduced.negative_direction((&qp, None), 0.0, free_x0, (&mut dx, &mut du));
                assert_eq!(convex, direction.is_none(), "seed {seed}: {direction:?}");
                let Some(c) = direction else { continue };
                found += 1;
                assert!(c < 0.0);
                if !free_x0 {
                    assert_eq!(dx.column(0).amax(), 0.0, "seed {seed}: a fixed initial state moves");
                }
                assert!(defect(&qp, &dx, &du) < 1e-12, "seed {seed}: {}", defect(&qp, &dx, &du));
                let direct = step_curvature(&qp, &dx, &du);
                assert!((direct - c).abs() < 1e-9 * (1.0 + c.abs()), "seed {seed}, free {free_x0}: {direct} against {c}");
                // With a shift that makes it convex, none.
                assert!(reduced.negative_direction((&qp, None), 1e3, free_x0, (&mut dx, &mut du)).is_none());
            }
        }
        assert!(found > 40, "only {found} of 80 QPs were indefinite");
    }

    #[test]
    fn a_free_initial_state_can_carry_the_negative_curvature() {
        // Convex in the controls, concave in the initial state.
        let (mut qp, _) = qp(7, 0.0);
        {
            let mut m = qp.q_xx.view_mut(0);
            m -= DMatrix::identity(NX, NX) * 100.0;
        }
        let mut reduced = ReducedHessian::new(NX, NU, N);
        assert!(reduced.is_convex(&qp, None, 1e-3, false));
        let (mut dx, mut du) = (DMatrix::zeros(NX, N + 1), DMatrix::zeros(NU, N));
        let c = reduced.negative_direction((&qp, None), 1e-3, true, (&mut dx, &mut du)).expect("P_0 is indefinite");
        assert!(dx.column(0).amax() > 0.1);
        assert!(defect(&qp, &dx, &du) < 1e-12);
        let shifted_curvature = step_curvature(&qp, &dx, &du) + 1e-3 * (dx.norm_squared() + du.norm_squared());
        assert!((shifted_curvature - c).abs() < 1e-9 * c.abs(), "{shifted_curvature} against {c}");
    }

    /// A QP whose blocks are the identity but for stage `N - 1`'s `R`,
    /// with `A = I` and `B` the first `NU` columns of the identity.
    fn plain_qp(r_last: DMatrix<f64>) -> (OcpQp, Rows) {
        let (mut qp, rows) = qp(0, 0.0);
        for k in 0..=N {
            qp.q_xx.view_mut(k).copy_from(&(DMatrix::identity(NX, NX)));
            if k < N {
                qp.s_xu.view_mut(k).fill(0.0);
                qp.r_uu.view_mut(k).copy_from(&(DMatrix::identity(NU, NU)));
                qp.a.view_mut(k).copy_from(&(DMatrix::identity(NX, NX)));
                qp.b.view_mut(k).copy_from(&(DMatrix::identity(NX, NU)));
            }
        }
        qp.r_uu.view_mut(N - 1).copy_from(&(r_last));
        (qp, rows)
    }

    #[test]
    fn the_direction_takes_the_least_eigenvalue_and_none_where_the_block_is_only_singular() {
        // R_{N-1} + B'B with eigenvalues -1 and -5, rotated.
        let (c, s) = (0.6, 0.8);
        let rot = DMatrix::from_row_slice(2, 2, &[c, -s, s, c]);
        let r = &rot * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-2.0, -6.0])) * rot.transpose();
        let (qp, _) = plain_qp(r);
        let mut reduced = ReducedHessian::new(NX, NU, N);
        let (mut dx, mut du) = (DMatrix::zeros(NX, N + 1), DMatrix::zeros(NU, N));
        let curvature = reduced.negative_direction((&qp, None), 0.0, false, (&mut dx, &mut du)).unwrap();
        assert!((curvature + 5.0).abs() < 1e-12, "{curvature}");
        assert!((curvature - step_curvature(&qp, &dx, &du)).abs() < 1e-12);
        // R_{N-1} + B'B = diag(1, 0): not positive definite, yet no negative curvature.
        let (qp, _) = plain_qp(DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.0, -1.0])));
        assert!(!reduced.is_convex(&qp, None, 0.0, false));
        assert_eq!(reduced.negative_direction((&qp, None), 0.0, false, (&mut dx, &mut du)), None);
    }

    #[test]
    fn of_three_negative_eigenvalues_the_direction_takes_the_least_in_any_order() {
        // Three controls, A = B = I, identity blocks but R_{N-1} + B'B diagonal.
        let rows = Rows { rows: Vec::new(), slacks: Vec::new(), stage_start: vec![0; N + 2], by_kind: RowsByKind::default() };
        let mut qp = OcpQp::new((3, 3, 0, 0), N, &rows);
        for k in 0..=N {
            qp.q_xx.view_mut(k).copy_from(&(DMatrix::identity(3, 3)));
            if k < N {
                qp.r_uu.view_mut(k).copy_from(&(DMatrix::identity(3, 3)));
                qp.a.view_mut(k).copy_from(&(DMatrix::identity(3, 3)));
                qp.b.view_mut(k).copy_from(&(DMatrix::identity(3, 3)));
            }
        }
        let mut reduced = ReducedHessian::new(3, 3, N);
        let (mut dx, mut du) = (DMatrix::zeros(3, N + 1), DMatrix::zeros(3, N));
        for order in
            [[-1.0, -6.0, -3.0], [-6.0, -1.0, -3.0], [-3.0, -1.0, -6.0], [-1.0, -3.0, -6.0], [-6.0, -3.0, -1.0], [-3.0, -6.0, -1.0]]
        {
            // R = diag(order) - I, so that R + B'Q_N B = diag(order).
            qp.r_uu
                .view_mut(N - 1)
                .copy_from(&(DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(3, order.iter().map(|v| v - 1.0)))));
            let c = reduced.negative_direction((&qp, None), 0.0, false, (&mut dx, &mut du)).unwrap();
            assert_eq!(c, -6.0, "{order:?}");
        }
    }

    /// Rows on control 0 at every stage and on state 0 at stage `N`, with
    /// `slack` on the state's.
    fn held_rows(slack: Option<usize>) -> Rows {
        let row = |kind, slack| crate::qp::rows::Row { kind, upper: true, slack, constant_coefficients: true };
        let mut rows = Vec::new();
        let mut stage_start = Vec::new();
        for k in 0..=N {
            stage_start.push(rows.len());
            if k < N {
                rows.push(row(RowKind::Control { k, i: 0 }, None));
            } else {
                rows.push(row(RowKind::State { k, i: 0 }, slack));
            }
        }
        stage_start.push(rows.len());
        Rows { rows, slacks: Vec::new(), stage_start, by_kind: RowsByKind::default() }
    }

    #[test]
    fn active_rows_hold_their_directions_and_soft_ones_by_their_slack() {
        // Concave along control 0 at stage N - 1, and along state 0 at the end.
        let (mut qp, _) = plain_qp(DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-4.0, 1.0])));
        let mut reduced = ReducedHessian::new(NX, NU, N);
        let rows = held_rows(None);
        let (mut active, mut inactive) = (vec![1.0; rows.len()], vec![1e-9; rows.len()]);
        assert!(!reduced.is_convex(&qp, Some((&rows, &inactive)), 0.0, false));
        assert!(reduced.is_convex(&qp, Some((&rows, &active)), 0.0, false), "held control rows");
        // A multiplier at the threshold does not hold its row.
        inactive.fill(ACTIVE_MULTIPLIER);
        assert!(!reduced.is_convex(&qp, Some((&rows, &inactive)), 0.0, false));
        // Now concave along state 0 at stage N, which control 0 of stage N - 1 moves.
        qp.r_uu.view_mut(N - 1).copy_from(&(DMatrix::identity(NU, NU)));
        qp.q_xx.view_mut(N)[(0, 0)] = -4.0;
        let (k, i) = (rows.len() - 1, 0);
        active.fill(0.0);
        assert!(!reduced.is_convex(&qp, Some((&rows, &active)), 0.0, false));
        active[k] = 1.0;
        assert!(reduced.is_convex(&qp, Some((&rows, &active)), 0.0, false), "held state row {i}");
        // A soft row with its slack positive (multiplier above l1) bends by
        // the slack's curvature 2 l2 alone; at its kink (below l1) it holds.
        let mut soft = held_rows(Some(0));
        soft.slacks.push(Slack { penalty: SoftPenalty { l1: 10.0, l2: 1.0 } });
        active[k] = 11.0;
        assert!(!reduced.is_convex(&qp, Some((&soft, &active)), 0.0, false), "2 l2 = 2 < 4");
        soft.slacks[0].penalty.l2 = 3.0;
        assert!(reduced.is_convex(&qp, Some((&soft, &active)), 0.0, false), "2 l2 = 6 > 4");
        assert!(!reduced.held_kinks());
        soft.slacks[0].penalty.l2 = 1.0;
        active[k] = 9.0;
        assert!(reduced.is_convex(&qp, Some((&soft, &active)), 0.0, false), "a soft row at its kink");
        assert!(reduced.held_kinks());
        // The direction with the rows free moves state 0 at the end.
        let (mut dx, mut du) = (DMatrix::zeros(NX, N + 1), DMatrix::zeros(NU, N));
        active.fill(0.0);
        let c = reduced.negative_direction((&qp, Some((&rows, &active))), 0.0, false, (&mut dx, &mut du)).unwrap();
        assert!(c < 0.0 && dx[(0, N)].abs() > 0.1, "{c}, {dx}");
    }
}
