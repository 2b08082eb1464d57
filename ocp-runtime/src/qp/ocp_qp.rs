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

use super::rows::Rows;
use crate::linalg::all_finite;
use nalgebra::{DMatrix, DVector};

/// The values of one stagewise QP over `N` stages.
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
}
