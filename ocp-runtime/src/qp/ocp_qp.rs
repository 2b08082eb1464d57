//! The stagewise QP of one step, the object every QP back end consumes
//! (HPIPM's `ocp_qp`, acados's `ocp_qp_in`). In the step `(dx, du, s)`:
//!
//! `min sum_k 1/2 [dx_k; du_k]' [Q_k S_k; S_k' R_k] [dx_k; du_k] + [q_k; r_k]' [dx_k; du_k]`
//! `    + sum_j (l2_j s_j^2 / 2 + l1_j s_j / 2)`
//! `s.t. dx_{k+1} = A_k dx_k + B_k du_k + d_k`, `dx_0` given (or free),
//! `    C_r (dx_k, du_k) - s_j(r) <= rhs_r` for every row `r` of the [`Rows`] catalog,
//!
//! where a row's coefficients `C_r` are `+-1` on one variable (a bound) or
//! `+-` a row of `g_x, g_u` (path) or `g_n_x` (terminal), the sign from
//! [`Row::upper`](super::rows::Row). The catalog and the sparsity are fixed
//! when a solver is created; the values change at every preparation.

use super::rows::{RowKind, Rows};
use crate::linalg::all_finite;
use alloc::vec::Vec;
use nalgebra::{DMatrix, DVector};

/// The values of one stagewise QP over `N` stages.
#[derive(Clone)]
pub struct OcpQp {
    /// `A_k = dF/dx` per stage.
    pub a: Vec<DMatrix<f64>>,
    /// `B_k = dF/du` per stage.
    pub b: Vec<DMatrix<f64>>,
    /// Defects `d_k = F(x_k, u_k) - x_{k+1}`, one column per stage.
    pub d: DMatrix<f64>,
    /// `Q_k` per stage `0..=N`.
    pub q_xx: Vec<DMatrix<f64>>,
    /// `S_k` per stage.
    pub s_xu: Vec<DMatrix<f64>>,
    /// `R_k` per stage.
    pub r_uu: Vec<DMatrix<f64>>,
    /// Gradient `q_k` in x, one column per stage `0..=N`.
    pub q_x: DMatrix<f64>,
    /// Gradient `r_k` in u, one column per stage.
    pub r_u: DMatrix<f64>,
    /// Path constraint values, one column per stage.
    pub g: DMatrix<f64>,
    /// `dg/dx` of the path constraints per stage.
    pub g_x: Vec<DMatrix<f64>>,
    /// `dg/du` of the path constraints per stage.
    pub g_u: Vec<DMatrix<f64>>,
    /// Terminal constraint values.
    pub g_n: DVector<f64>,
    /// `dg_N/dx` of the terminal constraints.
    pub g_n_x: DMatrix<f64>,
    /// The right-hand side of every row of the catalog, in its order.
    pub rhs: DVector<f64>,
}

impl OcpQp {
    /// Zero values for `n` stages of the given sizes, with `rows` rows.
    pub fn new((nx, nu, ng, ngn): (usize, usize, usize, usize), n: usize, rows: &Rows) -> Self {
        let mats = |r: usize, c: usize, k: usize| (0..k).map(|_| DMatrix::zeros(r, c)).collect::<Vec<_>>();
        OcpQp {
            a: mats(nx, nx, n),
            b: mats(nx, nu, n),
            d: DMatrix::zeros(nx, n),
            q_xx: mats(nx, nx, n + 1),
            s_xu: mats(nx, nu, n),
            r_uu: mats(nu, nu, n),
            q_x: DMatrix::zeros(nx, n + 1),
            r_u: DMatrix::zeros(nu, n),
            g: DMatrix::zeros(ng, n),
            g_x: mats(ng, nx, n),
            g_u: mats(ng, nu, n),
            g_n: DVector::zeros(ngn),
            g_n_x: DMatrix::zeros(ngn, nx),
            rhs: DVector::zeros(rows.len()),
        }
    }

    /// Whether the matrices are finite (a back end that reads them whole
    /// checks this in its preparation; the Riccati IPM checks the entries it
    /// gathers instead).
    #[cfg_attr(not(feature = "std"), allow(dead_code, reason = "only the clarabel back end, a `std` one, calls it"))]
    pub fn matrices_are_finite(&self) -> bool {
        let all = |ms: &[DMatrix<f64>]| ms.iter().all(|m| all_finite(m.as_slice()));
        all(&self.a)
            && all(&self.b)
            && all(&self.q_xx)
            && all(&self.s_xu)
            && all(&self.r_uu)
            && all(&self.g_x)
            && all(&self.g_u)
            && all_finite(self.g_n_x.as_slice())
    }

    /// Whether the vectors are finite: defects, gradients, constraint
    /// values (every preparation checks them, whatever the back end).
    pub fn vectors_are_finite(&self) -> bool {
        all_finite(self.d.as_slice())
            && all_finite(self.q_x.as_slice())
            && all_finite(self.r_u.as_slice())
            && all_finite(self.g.as_slice())
            && all_finite(self.g_n.as_slice())
    }

    /// The dynamics multipliers `nu_k` (one column per stage `0..N`, in the
    /// convention `H z + g + E' nu + C' lambda = 0` of the constraints
    /// `A_k dx_k + B_k du_k + d_k - dx_{k+1} = 0`) of the solution
    /// `(dx, du)` with row multipliers `lambda`, from its stationarity in
    /// the states, `dx_N` back to `dx_1`:
    /// `nu_{k-1} = Q_k dx_k + S_k du_k + q_k + A_k' nu_k + sum_r lambda_r C_r,x`.
    /// Every back end gives `(dx, du, lambda)`; this makes the rest.
    #[allow(clippy::needless_range_loop, reason = "`r` is a row's global index into both the rows and the multipliers")]
    pub fn dynamics_multipliers(&self, rows: &Rows, (dx, du): (&DMatrix<f64>, &DMatrix<f64>), lambda: &[f64], nu: &mut DMatrix<f64>) {
        let n = self.a.len();
        let nx = nu.nrows();
        let sign = |upper: bool| if upper { 1.0 } else { -1.0 };
        for k in (1..=n).rev() {
            let (before, after) = nu.as_mut_slice().split_at_mut(k * nx);
            let out = &mut before[(k - 1) * nx..];
            out.copy_from_slice(&self.q_x.as_slice()[k * nx..(k + 1) * nx]);
            let (q, xk) = (&self.q_xx[k], &dx.as_slice()[k * nx..(k + 1) * nx]);
            for (i, o) in out.iter_mut().enumerate() {
                *o += (0..nx).map(|j| q[(i, j)] * xk[j]).sum::<f64>();
            }
            if k < n {
                let (s, a, next) = (&self.s_xu[k], &self.a[k], &after[..nx]);
                let uk = du.column(k);
                for (i, o) in out.iter_mut().enumerate() {
                    *o += (0..uk.len()).map(|j| s[(i, j)] * uk[j]).sum::<f64>();
                    *o += (0..nx).map(|j| a[(j, i)] * next[j]).sum::<f64>();
                }
            }
            for r in rows.stage_start[k]..rows.stage_start[k + 1] {
                let (row, l) = (&rows.rows[r], sign(rows.rows[r].upper) * lambda[r]);
                match row.kind {
                    RowKind::State { i, .. } => out[i] += l,
                    RowKind::Path { i, .. } => (0..nx).for_each(|j| out[j] += l * self.g_x[k][(i, j)]),
                    RowKind::Terminal { i } => (0..nx).for_each(|j| out[j] += l * self.g_n_x[(i, j)]),
                    RowKind::Control { .. } | RowKind::Slack { .. } => {}
                }
            }
        }
    }

    /// The residuals of the first-order conditions at the linearization
    /// point (the step zero) with the multipliers `nu` (dynamics, as
    /// [`OcpQp::dynamics_multipliers`]) and `lambda` (rows), in QP units:
    /// stationarity `max |g + E' nu + C' lambda|` over the controls and the
    /// states (but a fixed `x_0`), equality `max |d|`, inequality the largest
    /// violation of a hard row (`max -rhs`), complementarity
    /// `max |lambda_r rhs_r|` over the hard rows. A soft row's violation is
    /// its slack's business, priced in the cost, so it enters neither.
    /// `scratch` holds at least `nx + nu` values.
    #[allow(clippy::needless_range_loop, reason = "`r` is a row's global index into both the rows and the multipliers")]
    pub fn kkt_residuals(&self, rows: &Rows, (nu, lambda): (&DMatrix<f64>, &[f64]), free_x0: bool, scratch: &mut [f64]) -> [f64; 4] {
        let n = self.a.len();
        let (nx, nu_) = (self.q_x.nrows(), self.r_u.nrows());
        let mut stationarity = 0.0f64;
        let (gx, gu) = scratch[..nx + nu_].split_at_mut(nx);
        for k in 0..=n {
            gx.copy_from_slice(&self.q_x.as_slice()[k * nx..(k + 1) * nx]);
            gu.fill(0.0);
            if k < n {
                gu.copy_from_slice(&self.r_u.as_slice()[k * nu_..(k + 1) * nu_]);
                let (a, b, next) = (&self.a[k], &self.b[k], nu.column(k));
                for (i, g) in gx.iter_mut().enumerate() {
                    *g += (0..nx).map(|j| a[(j, i)] * next[j]).sum::<f64>();
                }
                for (i, g) in gu.iter_mut().enumerate() {
                    *g += (0..nx).map(|j| b[(j, i)] * next[j]).sum::<f64>();
                }
            }
            if k > 0 {
                gx.iter_mut().zip(nu.column(k - 1).iter()).for_each(|(g, v)| *g -= v);
            }
            for r in rows.stage_start[k]..rows.stage_start[k + 1] {
                let row = &rows.rows[r];
                let l = if row.upper { lambda[r] } else { -lambda[r] };
                match row.kind {
                    RowKind::Control { i, .. } => gu[i] += l,
                    RowKind::State { i, .. } => gx[i] += l,
                    RowKind::Path { i, .. } => {
                        (0..nx).for_each(|j| gx[j] += l * self.g_x[k][(i, j)]);
                        (0..nu_).for_each(|j| gu[j] += l * self.g_u[k][(i, j)]);
                    }
                    RowKind::Terminal { i } => (0..nx).for_each(|j| gx[j] += l * self.g_n_x[(i, j)]),
                    RowKind::Slack { .. } => {}
                }
            }
            let x_counts = k > 0 || free_x0;
            let worst_x = if x_counts { gx.iter().fold(0.0f64, |m, v| m.max(v.abs())) } else { 0.0 };
            stationarity = stationarity.max(worst_x).max(gu.iter().fold(0.0f64, |m, v| m.max(v.abs())));
        }
        let equality = self.d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let (mut inequality, mut complementarity) = (0.0f64, 0.0f64);
        for (r, row) in rows.rows.iter().enumerate() {
            if row.slack.is_some() {
                continue;
            }
            inequality = inequality.max(-self.rhs[r]);
            complementarity = complementarity.max((lambda[r] * self.rhs[r]).abs());
        }
        [stationarity, equality, inequality, complementarity]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::rows::RowsByKind;

    fn empty_rows() -> Rows {
        Rows { rows: Vec::new(), slacks: Vec::new(), stage_start: Vec::from([0, 0, 0, 0]), by_kind: RowsByKind::default() }
    }

    #[test]
    fn one_non_finite_entry_anywhere_is_found() {
        let qp = OcpQp::new((2, 1, 1, 1), 2, &empty_rows());
        assert!(qp.matrices_are_finite() && qp.vectors_are_finite());
        let matrices: [fn(&mut OcpQp) -> &mut [f64]; 8] = [
            |qp| qp.a[1].as_mut_slice(),
            |qp| qp.b[1].as_mut_slice(),
            |qp| qp.q_xx[2].as_mut_slice(),
            |qp| qp.s_xu[1].as_mut_slice(),
            |qp| qp.r_uu[1].as_mut_slice(),
            |qp| qp.g_x[1].as_mut_slice(),
            |qp| qp.g_u[1].as_mut_slice(),
            |qp| qp.g_n_x.as_mut_slice(),
        ];
        for (i, entry) in matrices.iter().enumerate() {
            let mut bad = qp.clone();
            *entry(&mut bad).last_mut().unwrap() = f64::NAN;
            assert!(!bad.matrices_are_finite() && bad.vectors_are_finite(), "matrix {i}");
        }
        let vectors: [fn(&mut OcpQp) -> &mut [f64]; 5] = [
            |qp| qp.d.as_mut_slice(),
            |qp| qp.q_x.as_mut_slice(),
            |qp| qp.r_u.as_mut_slice(),
            |qp| qp.g.as_mut_slice(),
            |qp| qp.g_n.as_mut_slice(),
        ];
        for (i, entry) in vectors.iter().enumerate() {
            let mut bad = qp.clone();
            *entry(&mut bad).last_mut().unwrap() = f64::INFINITY;
            assert!(bad.matrices_are_finite() && !bad.vectors_are_finite(), "vector {i}");
        }
    }
}
