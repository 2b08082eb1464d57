//! The uncondensed multiple-shooting QP: `z = (dx_0..dx_N, du_0..du_{N-1}, s)`
//! with the linearized dynamics as equality rows.

use super::dense::{sign, slack_objective, slack_rows, PatternBuilder, Qp, QpWithX0};
use crate::qp::{OcpQp, RowKind, Rows};
use nalgebra::DMatrix;

/// The sparse QP's matrices, and where its variables sit.
pub struct Sparse {
    /// The QP.
    pub out: QpWithX0,
    nx: usize,
    nu: usize,
    n: usize,
}

impl Sparse {
    fn u_offset(&self) -> usize {
        (self.n + 1) * self.nx
    }

    /// The QP's pattern for `n` stages and the catalog `rows`.
    pub fn new(nx: usize, nu: usize, n: usize, rows: &Rows) -> Self {
        let uo = (n + 1) * nx;
        let nv = uo + n * nu + rows.slacks.len();
        let m_eq = (n + 1) * nx;
        let m = m_eq + rows.len();
        let mut pp = PatternBuilder::new(nv, nv);
        for k in 0..=n {
            pp.block(k * nx, k * nx, nx, nx);
        }
        for k in 0..n {
            pp.block(k * nx, uo + k * nu, nx, nu);
            pp.block(uo + k * nu, uo + k * nu, nu, nu);
        }
        let so = uo + n * nu;
        for j in 0..rows.slacks.len() {
            pp.entry(so + j, so + j);
        }
        let mut ap = PatternBuilder::new(m, nv);
        ap.block(0, 0, nx, nx);
        for k in 0..n {
            let r0 = (k + 1) * nx;
            ap.block(r0, k * nx, nx, 2 * nx);
            ap.block(r0, uo + k * nu, nx, nu);
        }
        for (r, row) in rows.rows.iter().enumerate() {
            let r = m_eq + r;
            match row.kind {
                RowKind::Control { k, i } => ap.entry(r, uo + k * nu + i),
                RowKind::State { k, i } => ap.entry(r, k * nx + i),
                RowKind::Path { k, .. } => {
                    ap.block(r, k * nx, 1, nx);
                    ap.block(r, uo + k * nu, 1, nu);
                }
                RowKind::Terminal { .. } => ap.block(r, n * nx, 1, nx),
                RowKind::Slack { .. } => {}
            }
            if let Some(j) = row.slack {
                ap.entry(r, so + j);
            }
        }
        let qp = Qp::new(nv, m_eq, rows.len(), &pp, &ap);
        let mut out = QpWithX0::new(qp, nx);
        // Equality rows: dx_0 = dx0, then -A dx_k - B du_k + dx_{k+1} = d_k.
        for i in 0..nx {
            out.qp.a[(i, i)] = 1.0;
            out.gb[(i, i)] = 1.0;
        }
        slack_objective(&mut out, rows, so);
        // The catalog's rows sit below the equalities.
        slack_rows(&mut out, rows, so, m_eq);
        Sparse { out, nx, nu, n }
    }

    /// Preparation: the QP's blocks from the stagewise QP.
    pub fn build(&mut self, ocp: &OcpQp, rows: &Rows) {
        let (nx, nu, n) = (self.nx, self.nu, self.n);
        let uo = self.u_offset();
        let out = &mut self.out;
        for k in 0..=n {
            out.qp.p.view_mut((k * nx, k * nx), (nx, nx)).copy_from(&ocp.q_xx.view(k));
            out.q_c.rows_mut(k * nx, nx).copy_from(&ocp.q_x.column(k));
        }
        for k in 0..n {
            out.qp.p.view_mut((k * nx, uo + k * nu), (nx, nu)).copy_from(&ocp.s_xu.view(k));
            out.qp.p.view_mut((uo + k * nu, k * nx), (nu, nx)).tr_copy_from(&ocp.s_xu.view(k));
            out.qp.p.view_mut((uo + k * nu, uo + k * nu), (nu, nu)).copy_from(&ocp.r_uu.view(k));
            out.q_c.rows_mut(uo + k * nu, nu).copy_from(&ocp.r_u.column(k));
            let r0 = (k + 1) * nx;
            out.qp.a.view_mut((r0, k * nx), (nx, nx)).copy_from(&ocp.a.view(k));
            out.qp.a.view_mut((r0, k * nx), (nx, nx)).neg_mut();
            let mut id = out.qp.a.view_mut((r0, (k + 1) * nx), (nx, nx));
            id.fill_with_identity();
            out.qp.a.view_mut((r0, uo + k * nu), (nx, nu)).copy_from(&ocp.b.view(k));
            out.qp.a.view_mut((r0, uo + k * nu), (nx, nu)).neg_mut();
            out.b_c.rows_mut(r0, nx).copy_from(&ocp.d.column(k));
        }
        let m_eq = out.qp.m_eq;
        for (ri, row) in rows.rows.iter().enumerate() {
            let r = m_eq + ri;
            let s = sign(row.upper);
            match row.kind {
                RowKind::Control { k, i } => out.qp.a[(r, uo + k * nu + i)] = s,
                RowKind::State { k, i } => out.qp.a[(r, k * nx + i)] = s,
                RowKind::Path { k, i } => {
                    let (gx, gu) = (ocp.g_x.view(k), ocp.g_u.view(k));
                    for c in 0..nx {
                        out.qp.a[(r, k * nx + c)] = s * gx[(i, c)];
                    }
                    for c in 0..nu {
                        out.qp.a[(r, uo + k * nu + c)] = s * gu[(i, c)];
                    }
                }
                RowKind::Terminal { i } => {
                    for c in 0..nx {
                        out.qp.a[(r, n * nx + c)] = s * ocp.g_n_x[(i, c)];
                    }
                }
                RowKind::Slack { .. } => {}
            }
        }
        out.b_c.rows_mut(m_eq, rows.len()).copy_from(&ocp.rhs);
    }

    /// The step, read off the QP's solution.
    pub fn expand(&self, z: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>) {
        let uo = self.u_offset();
        dx.as_mut_slice().copy_from_slice(&z[..uo]);
        du.as_mut_slice().copy_from_slice(&z[uo..uo + self.n * self.nu]);
    }

    /// Offset of the slacks in `z`.
    pub fn slack_offset(&self) -> usize {
        self.u_offset() + self.n * self.nu
    }
}
