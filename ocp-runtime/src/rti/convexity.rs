//! Whether a stagewise QP is strictly convex on its dynamics: a Riccati
//! recursion on the Hessian blocks alone. The QP in the controls (the
//! states eliminated) is strictly convex exactly when every
//! `R_k + B_k' P_{k+1} B_k` is positive definite (and `P_0` too for a free
//! initial state); inequality rows only add positive semidefinite terms.
//! The rows the last QP found active are held as equalities, by a large
//! penalty on them in the check alone: the QP must be convex where they
//! leave it free, not along their normals (where an obstacle's multiplier
//! bends the Lagrangian concave, and the active rows keep the step out).

use crate::linalg::{cholesky_in_place, copy_matrix, gemm, gemm_tn};
use crate::qp::{OcpQp, RowKind, Rows};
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
}

impl ReducedHessian {
    /// The workspace for `nx` states and `nu` controls.
    pub fn new(nx: usize, nu: usize) -> Self {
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
        }
    }

    /// Whether `qp`'s Hessian, with `shift I` added to every block, is
    /// positive definite on the dynamics and, where `active` gives the
    /// catalog and the multiplier estimates, the rows they say are active.
    /// Allocation-free.
    pub fn is_convex(&mut self, qp: &OcpQp, active: Option<(&Rows, &[f64])>, shift: f64, free_x0: bool) -> bool {
        let n = qp.a.len();
        let scale = 1.0 + qp.q_xx.iter().chain(&qp.r_uu).fold(0.0f64, |m, b| m.max(b.amax()));
        let penalty = ACTIVE_PENALTY * scale;
        self.stage_blocks(qp, active, n, penalty);
        copy_matrix(&mut self.p, &self.q);
        add_diagonal(&mut self.p, shift);
        for k in (0..n).rev() {
            self.stage_blocks(qp, active, k, penalty);
            let (a, b) = (&qp.a[k], &qp.b[k]);
            gemm(1.0, &self.p, b, 0.0, &mut self.pb);
            gemm(1.0, &self.p, a, 0.0, &mut self.pa);
            copy_matrix(&mut self.rt, &self.r);
            add_diagonal(&mut self.rt, shift);
            gemm_tn(1.0, b, &self.pb, 1.0, &mut self.rt);
            if !cholesky_in_place(&mut self.rt) {
                return false;
            }
            // P_k = Q + A'PA - M (R~)^-1 M' with M = S + A'PB = M L^-T L^-1 M'.
            copy_matrix(&mut self.m, &self.s);
            gemm_tn(1.0, a, &self.pb, 1.0, &mut self.m);
            self.mt.tr_copy_from(&self.m);
            if !self.rt.solve_lower_triangular_mut(&mut self.mt) {
                return false;
            }
            copy_matrix(&mut self.next, &self.q);
            add_diagonal(&mut self.next, shift);
            gemm_tn(1.0, a, &self.pa, 1.0, &mut self.next);
            gemm_tn(-1.0, &self.mt, &self.mt, 1.0, &mut self.next);
            core::mem::swap(&mut self.p, &mut self.next);
            if !self.p.iter().all(|v| v.is_finite()) {
                return false;
            }
        }
        !free_x0 || cholesky_in_place(&mut self.p)
    }
}

impl ReducedHessian {
    /// Stage `k`'s blocks into `q`, `s`, `r` (`s`, `r` zero at stage `N`),
    /// with `penalty c c'` for each active row `c`.
    #[allow(clippy::needless_range_loop, reason = "`r` is a row's global index into both the rows and the multipliers")]
    fn stage_blocks(&mut self, qp: &OcpQp, active: Option<(&Rows, &[f64])>, k: usize, penalty: f64) {
        let n = qp.a.len();
        copy_matrix(&mut self.q, &qp.q_xx[k]);
        if k < n {
            copy_matrix(&mut self.s, &qp.s_xu[k]);
            copy_matrix(&mut self.r, &qp.r_uu[k]);
        } else {
            self.s.fill(0.0);
            self.r.fill(0.0);
        }
        let Some((rows, lambda)) = active else { return };
        for r in rows.stage_start[k]..rows.stage_start[k + 1] {
            if lambda[r] <= ACTIVE_MULTIPLIER || rows.rows[r].slack.is_some() {
                continue;
            }
            match rows.rows[r].kind {
                RowKind::Control { i, .. } => self.r[(i, i)] += penalty,
                RowKind::State { i, .. } => self.q[(i, i)] += penalty,
                RowKind::Path { i, .. } => {
                    let (gx, gu) = (qp.g_x[k].row(i), qp.g_u[k].row(i));
                    self.q.ger(penalty, &gx.transpose(), &gx.transpose(), 1.0);
                    self.s.ger(penalty, &gx.transpose(), &gu.transpose(), 1.0);
                    self.r.ger(penalty, &gu.transpose(), &gu.transpose(), 1.0);
                }
                RowKind::Terminal { i } => {
                    let gx = qp.g_n_x.row(i);
                    self.q.ger(penalty, &gx.transpose(), &gx.transpose(), 1.0);
                }
                RowKind::Slack { .. } => {}
            }
        }
    }
}

fn add_diagonal(m: &mut DMatrix<f64>, shift: f64) {
    for i in 0..m.nrows().min(m.ncols()) {
        m[(i, i)] += shift;
    }
}
