//! Full condensing: the states are eliminated through
//! `dx_k = G_k dx0 + Gamma_k dU + c_k`, leaving a dense QP in the controls
//! `dU` (and the slacks). The Hessian is built column block by column block
//! with a backward recursion, O(N^2) block products, as ACADO does.

use super::dense::{sign, slack_objective, slack_rows, PatternBuilder, Qp, QpWithX0};
use crate::linalg::{gemm, gemm_tn};
use crate::qp::{OcpQp, RowKind, Rows};
use nalgebra::{DMatrix, DVector};

/// The condensed QP's matrices and the condensing's workspace.
pub struct Condensed {
    /// The QP.
    pub out: QpWithX0,
    nx: usize,
    nu: usize,
    n: usize,
    /// `Gamma`, block row `k` (stages `0..=N`), block column `j`.
    gamma: DMatrix<f64>,
    /// `G_k`, block row `k`.
    g: DMatrix<f64>,
    /// `c_k`, one column per stage.
    c: DMatrix<f64>,
    v: DMatrix<f64>,
    v2: DMatrix<f64>,
    h_block: DMatrix<f64>,
    w: DVector<f64>,
    w2: DVector<f64>,
    mx: DMatrix<f64>,
    mx2: DMatrix<f64>,
    /// Per stage: `Gx_k Gamma_k`, `Gx_k G_k`, `Gx_k c_k`.
    lg: DMatrix<f64>,
    gg: DMatrix<f64>,
    gc: DVector<f64>,
    lg_n: DMatrix<f64>,
    gg_n: DMatrix<f64>,
    gc_n: DVector<f64>,
}

impl Condensed {
    /// The QP's pattern for `n` stages and the catalog `rows`.
    pub fn new(nx: usize, nu: usize, ng: usize, ngn: usize, n: usize, rows: &Rows) -> Self {
        let nv = n * nu + rows.slacks.len();
        let m = rows.len();
        let mut pp = PatternBuilder::new(nv, nv);
        pp.block(0, 0, n * nu, n * nu);
        for j in 0..rows.slacks.len() {
            pp.entry(n * nu + j, n * nu + j);
        }
        let mut ap = PatternBuilder::new(m, nv);
        for (r, row) in rows.rows.iter().enumerate() {
            match row.kind {
                RowKind::Control { k, i } => ap.entry(r, k * nu + i),
                RowKind::State { k, .. } => ap.block(r, 0, 1, k * nu),
                RowKind::Path { k, .. } => ap.block(r, 0, 1, (k + 1) * nu),
                RowKind::Terminal { .. } => ap.block(r, 0, 1, n * nu),
                RowKind::Slack { .. } => {}
            }
            if let Some(j) = row.slack {
                ap.entry(r, n * nu + j);
            }
        }
        let qp = Qp::new(nv, 0, m, &pp, &ap);
        let mut out = QpWithX0::new(qp, nx);
        slack_objective(&mut out, rows, n * nu);
        slack_rows(&mut out, rows, n * nu, 0);
        Condensed {
            out,
            nx,
            nu,
            n,
            gamma: DMatrix::zeros((n + 1) * nx, n * nu),
            g: DMatrix::zeros((n + 1) * nx, nx),
            c: DMatrix::zeros(nx, n + 1),
            v: DMatrix::zeros(nx, nu),
            v2: DMatrix::zeros(nx, nu),
            h_block: DMatrix::zeros(nu, nu),
            w: DVector::zeros(nx),
            w2: DVector::zeros(nx),
            mx: DMatrix::zeros(nx, nx),
            mx2: DMatrix::zeros(nx, nx),
            lg: DMatrix::zeros(ng, n * nu),
            gg: DMatrix::zeros(ng, nx),
            gc: DVector::zeros(ng),
            lg_n: DMatrix::zeros(ngn, n * nu),
            gg_n: DMatrix::zeros(ngn, nx),
            gc_n: DVector::zeros(ngn),
        }
    }

    /// Preparation: condense the linearization into the dense QP.
    pub fn build(&mut self, ocp: &OcpQp, rows: &Rows) {
        let (nx, nu, n) = (self.nx, self.nu, self.n);
        self.propagate(ocp);

        // Hessian, one block column j at a time: V_{i+1} carries
        // sum_{l > i} Phi(l, i+1)' Q_l Gamma_{l,j} backwards.
        let p = &mut self.out.qp.p;
        for j in 0..n {
            gemm(1.0, &ocp.q_xx.view(n), &self.gamma.view((n * nx, j * nu), (nx, nu)), 0.0, &mut self.v);
            for i in (j..n).rev() {
                gemm_tn(1.0, &ocp.b.view(i), &self.v, 0.0, &mut self.h_block);
                if i > j {
                    gemm_tn(1.0, &ocp.s_xu.view(i), &self.gamma.view((i * nx, j * nu), (nx, nu)), 1.0, &mut self.h_block);
                } else {
                    self.h_block += &ocp.r_uu.view(j);
                }
                p.view_mut((i * nu, j * nu), (nu, nu)).copy_from(&self.h_block);
                p.view_mut((j * nu, i * nu), (nu, nu)).tr_copy_from(&self.h_block);
                if i > j {
                    gemm(1.0, &ocp.q_xx.view(i), &self.gamma.view((i * nx, j * nu), (nx, nu)), 0.0, &mut self.v2);
                    gemm_tn(1.0, &ocp.a.view(i), &self.v, 1.0, &mut self.v2);
                    core::mem::swap(&mut self.v, &mut self.v2);
                }
            }
        }

        // Gradient and its dependence on dx0, by the same recursion.
        self.w.copy_from(&ocp.q_x.column(n));
        self.w.gemv(1.0, &ocp.q_xx.view(n), &self.c.column(n), 1.0);
        gemm(1.0, &ocp.q_xx.view(n), &self.g.view((n * nx, 0), (nx, nx)), 0.0, &mut self.mx);
        for i in (0..n).rev() {
            let mut gi = self.out.q_c.rows_mut(i * nu, nu);
            gi.copy_from(&ocp.r_u.column(i));
            gi.gemv_tr(1.0, &ocp.s_xu.view(i), &self.c.column(i), 1.0);
            gi.gemv_tr(1.0, &ocp.b.view(i), &self.w, 1.0);
            let mut gqi = self.out.gq.view_mut((i * nu, 0), (nu, nx));
            gemm_tn(1.0, &ocp.s_xu.view(i), &self.g.view((i * nx, 0), (nx, nx)), 0.0, &mut gqi);
            gemm_tn(1.0, &ocp.b.view(i), &self.mx, 1.0, &mut gqi);
            if i > 0 {
                self.w2.copy_from(&ocp.q_x.column(i));
                self.w2.gemv(1.0, &ocp.q_xx.view(i), &self.c.column(i), 1.0);
                self.w2.gemv_tr(1.0, &ocp.a.view(i), &self.w, 1.0);
                core::mem::swap(&mut self.w, &mut self.w2);
                gemm(1.0, &ocp.q_xx.view(i), &self.g.view((i * nx, 0), (nx, nx)), 0.0, &mut self.mx2);
                gemm_tn(1.0, &ocp.a.view(i), &self.mx, 1.0, &mut self.mx2);
                core::mem::swap(&mut self.mx, &mut self.mx2);
            }
        }

        self.constraint_rows(ocp, rows);
    }

    /// `Gamma`, `G` and `c` forward through the linearized dynamics.
    fn propagate(&mut self, ocp: &OcpQp) {
        let (nx, nu, n) = (self.nx, self.nu, self.n);
        self.g.view_mut((0, 0), (nx, nx)).fill_with_identity();
        self.c.column_mut(0).fill(0.0);
        for k in 0..n {
            let (prev, next) = self.gamma.rows_range_pair_mut(k * nx..(k + 1) * nx, (k + 1) * nx..(k + 2) * nx);
            let mut next = next;
            gemm(1.0, &ocp.a.view(k), &prev.columns(0, k * nu), 0.0, &mut next.columns_mut(0, k * nu));
            next.columns_mut(k * nu, nu).copy_from(&ocp.b.view(k));
            let (gp, gn) = self.g.rows_range_pair_mut(k * nx..(k + 1) * nx, (k + 1) * nx..(k + 2) * nx);
            let mut gn = gn;
            gemm(1.0, &ocp.a.view(k), &gp, 0.0, &mut gn);
            let (cp, cn) = self.c.columns_range_pair_mut(k, k + 1);
            let mut cn = cn;
            cn.copy_from(&ocp.d.column(k));
            cn.gemv(1.0, &ocp.a.view(k), &cp, 1.0);
        }
    }

    /// The rows in the controls: coefficients through `Gamma`, right-hand
    /// sides those of the stagewise QP less the rows' values at the
    /// condensed states' constant part `c`, and their dependence on `dx0`.
    fn constraint_rows(&mut self, ocp: &OcpQp, rows: &Rows) {
        let (nx, nu, n) = (self.nx, self.nu, self.n);
        let qp = &mut self.out.qp;
        for k in 0..=n {
            let range = rows.stage_start[k]..rows.stage_start[k + 1];
            let stage_has_path = rows.rows[range.clone()].iter().any(|r| matches!(r.kind, RowKind::Path { .. } | RowKind::Terminal { .. }));
            if stage_has_path {
                let gamma_k = self.gamma.view((k * nx, 0), (nx, n * nu));
                let g_k = self.g.view((k * nx, 0), (nx, nx));
                if k < n {
                    gemm(1.0, &ocp.g_x.view(k), &gamma_k, 0.0, &mut self.lg);
                    self.lg.columns_mut(k * nu, nu).copy_from(&ocp.g_u.view(k));
                    gemm(1.0, &ocp.g_x.view(k), &g_k, 0.0, &mut self.gg);
                    self.gc.gemv(1.0, &ocp.g_x.view(k), &self.c.column(k), 0.0);
                } else {
                    gemm(1.0, &ocp.g_n_x, &gamma_k, 0.0, &mut self.lg_n);
                    gemm(1.0, &ocp.g_n_x, &g_k, 0.0, &mut self.gg_n);
                    self.gc_n.gemv(1.0, &ocp.g_n_x, &self.c.column(n), 0.0);
                }
            }
            for r in range {
                let row = rows.rows[r];
                let (s, b) = (sign(row.upper), ocp.rhs[r]);
                match row.kind {
                    RowKind::Control { k, i } => {
                        qp.a[(r, k * nu + i)] = s;
                        self.out.b_c[r] = b;
                    }
                    RowKind::State { k, i } => {
                        for c in 0..k * nu {
                            qp.a[(r, c)] = s * self.gamma[(k * nx + i, c)];
                        }
                        self.out.b_c[r] = b - s * self.c[(i, k)];
                        for c in 0..nx {
                            self.out.gb[(r, c)] = -s * self.g[(k * nx + i, c)];
                        }
                    }
                    RowKind::Path { k, i } => {
                        for c in 0..(k + 1) * nu {
                            qp.a[(r, c)] = s * self.lg[(i, c)];
                        }
                        self.out.b_c[r] = b - s * self.gc[i];
                        for c in 0..nx {
                            self.out.gb[(r, c)] = -s * self.gg[(i, c)];
                        }
                    }
                    RowKind::Terminal { i } => {
                        for c in 0..n * nu {
                            qp.a[(r, c)] = s * self.lg_n[(i, c)];
                        }
                        self.out.b_c[r] = b - s * self.gc_n[i];
                        for c in 0..nx {
                            self.out.gb[(r, c)] = -s * self.gg_n[(i, c)];
                        }
                    }
                    RowKind::Slack { .. } => {}
                }
            }
        }
    }

    /// The full step from the QP's solution: `du` from `z`, `dx` forward
    /// through the linearized dynamics from `dx0`.
    pub fn expand(&self, z: &[f64], ocp: &OcpQp, dx0: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>) {
        let (nu, n) = (self.nu, self.n);
        du.as_mut_slice().copy_from_slice(&z[..n * nu]);
        dx.column_mut(0).copy_from_slice(dx0);
        for k in 0..n {
            let (prev, next) = dx.columns_range_pair_mut(k, k + 1);
            let mut next = next;
            next.copy_from(&ocp.d.column(k));
            next.gemv(1.0, &ocp.a.view(k), &prev, 1.0);
            next.gemv(1.0, &ocp.b.view(k), &du.column(k), 1.0);
        }
    }

    /// Offset of the slacks in `z`.
    pub fn slack_offset(&self) -> usize {
        self.n * self.nu
    }
}
