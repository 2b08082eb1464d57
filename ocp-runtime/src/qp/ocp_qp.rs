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
use crate::linalg::{all_finite, BlockMut, StageMatrices};
use nalgebra::{DMatrix, DVector};

/// The values of one stagewise QP over `N` stages.
#[derive(Clone)]
pub struct OcpQp {
    /// `A_k = dF/dx` per stage.
    pub a: StageMatrices,
    /// `B_k = dF/du` per stage.
    pub b: StageMatrices,
    /// Defects `d_k = F(x_k, u_k) - x_{k+1}`, one column per stage.
    pub d: DMatrix<f64>,
    /// `Q_k` per stage `0..=N`.
    pub q_xx: StageMatrices,
    /// `S_k` per stage.
    pub s_xu: StageMatrices,
    /// `R_k` per stage.
    pub r_uu: StageMatrices,
    /// Gradient `q_k` in x, one column per stage `0..=N`.
    pub q_x: DMatrix<f64>,
    /// Gradient `r_k` in u, one column per stage.
    pub r_u: DMatrix<f64>,
    /// Path constraint values, one column per stage.
    pub g: DMatrix<f64>,
    /// `dg/dx` of the path constraints per stage.
    pub g_x: StageMatrices,
    /// `dg/du` of the path constraints per stage.
    pub g_u: StageMatrices,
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
        let mats = |r: usize, c: usize, k: usize| StageMatrices::zeros((r, c), k);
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

    /// Stage `k`'s Hessian blocks `(Q_k, S_k, R_k)`, `k < N`, to write.
    pub fn hessian_blocks_mut(&mut self, k: usize) -> (BlockMut<'_>, BlockMut<'_>, BlockMut<'_>) {
        (self.q_xx.view_mut(k), self.s_xu.view_mut(k), self.r_uu.view_mut(k))
    }

    /// Whether the matrices are finite (a back end that reads them whole
    /// checks this in its preparation; the Riccati IPM checks the entries it
    /// gathers instead).
    #[cfg_attr(not(feature = "std"), allow(dead_code, reason = "only the clarabel back end, a `std` one, calls it"))]
    pub fn matrices_are_finite(&self) -> bool {
        let all = |ms: &StageMatrices| all_finite(ms.as_slice());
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
            let (q, xk) = (&self.q_xx.view(k), &dx.as_slice()[k * nx..(k + 1) * nx]);
            for (i, o) in out.iter_mut().enumerate() {
                *o += (0..nx).map(|j| q[(i, j)] * xk[j]).sum::<f64>();
            }
            if k < n {
                let (s, a, next) = (&self.s_xu.view(k), &self.a.view(k), &after[..nx]);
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
                    RowKind::Path { i, .. } => {
                        let gx = self.g_x.view(k);
                        (0..nx).for_each(|j| out[j] += l * gx[(i, j)]);
                    }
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
                let (a, b, next) = (&self.a.view(k), &self.b.view(k), nu.column(k));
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
                        let (g_x, g_u) = (self.g_x.view(k), self.g_u.view(k));
                        (0..nx).for_each(|j| gx[j] += l * g_x[(i, j)]);
                        (0..nu_).for_each(|j| gu[j] += l * g_u[(i, j)]);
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
    use crate::model::SoftPenalty;
    use crate::qp::rows::{Row, RowsByKind, Slack};
    use alloc::vec::Vec;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    const N: usize = 3;
    const SIZES: (usize, usize, usize, usize) = (3, 2, 1, 1);

    /// Every kind of row: a control bound, a state bound's two sides, a path
    /// constraint's two sides (the lower one soft) at stages 0 to 2, a
    /// terminal constraint, and the slack's own row.
    fn catalog() -> Rows {
        let row = |kind, upper, slack| Row { kind, upper, slack, constant_coefficients: false };
        let (mut rows, mut stage_start) = (Vec::new(), Vec::new());
        for k in 0..=N {
            stage_start.push(rows.len());
            if k < N {
                rows.push(row(RowKind::Control { k, i: 0 }, true, None));
            }
            if k > 0 {
                rows.push(row(RowKind::State { k, i: 1 }, true, None));
                rows.push(row(RowKind::State { k, i: 0 }, false, None));
            }
            if k < N {
                rows.push(row(RowKind::Path { k, i: 0 }, true, None));
                rows.push(row(RowKind::Path { k, i: 0 }, false, (k == 1).then_some(0)));
            } else {
                rows.push(row(RowKind::Terminal { i: 0 }, false, None));
            }
        }
        stage_start.push(rows.len());
        rows.push(row(RowKind::Slack { j: 0 }, true, None));
        stage_start.push(rows.len());
        Rows { rows, slacks: Vec::from([Slack { penalty: SoftPenalty { l1: 1.0, l2: 1.0 } }]), stage_start, by_kind: RowsByKind::default() }
    }

    fn random_qp(rows: &Rows, rng: &mut StdRng) -> OcpQp {
        let mut qp = OcpQp::new(SIZES, N, rows);
        let mut fill = |m: &mut [f64]| m.iter_mut().for_each(|v| *v = rng.gen_range(-1.0..1.0));
        for m in [&mut qp.a, &mut qp.b, &mut qp.q_xx, &mut qp.s_xu, &mut qp.r_uu, &mut qp.g_x, &mut qp.g_u] {
            fill(m.as_mut_slice());
        }
        for m in [&mut qp.d, &mut qp.q_x, &mut qp.r_u, &mut qp.g, &mut qp.g_n_x] {
            fill(m.as_mut_slice());
        }
        fill(qp.g_n.as_mut_slice());
        fill(qp.rhs.as_mut_slice());
        qp
    }

    /// The QP written out over `z = (x_0, u_0, .., x_N)`: the offsets of
    /// `x_k` and `u_k`, the Hessian, the gradient, the dynamics' Jacobian
    /// `E` (`A_k x_k + B_k u_k - x_{k+1}`) and the rows' `C`.
    struct Dense {
        x: Vec<usize>,
        u: Vec<usize>,
        h: DMatrix<f64>,
        g: DVector<f64>,
        e: DMatrix<f64>,
        c: DMatrix<f64>,
    }

    fn dense(qp: &OcpQp, rows: &Rows) -> Dense {
        let (nx, nu, _, _) = SIZES;
        let nz = (N + 1) * nx + N * nu;
        let x: Vec<usize> = (0..=N).map(|k| k * (nx + nu)).collect();
        let u: Vec<usize> = (0..N).map(|k| k * (nx + nu) + nx).collect();
        let (mut h, mut g) = (DMatrix::zeros(nz, nz), DVector::zeros(nz));
        let (mut e, mut c) = (DMatrix::zeros(N * nx, nz), DMatrix::zeros(rows.len(), nz));
        for k in 0..=N {
            h.view_mut((x[k], x[k]), (nx, nx)).copy_from(&qp.q_xx.view(k));
            g.rows_mut(x[k], nx).copy_from(&qp.q_x.column(k));
            if k < N {
                h.view_mut((x[k], u[k]), (nx, nu)).copy_from(&qp.s_xu.view(k));
                h.view_mut((u[k], x[k]), (nu, nx)).copy_from(&qp.s_xu.view(k).transpose());
                h.view_mut((u[k], u[k]), (nu, nu)).copy_from(&qp.r_uu.view(k));
                g.rows_mut(u[k], nu).copy_from(&qp.r_u.column(k));
                e.view_mut((k * nx, x[k]), (nx, nx)).copy_from(&qp.a.view(k));
                e.view_mut((k * nx, u[k]), (nx, nu)).copy_from(&qp.b.view(k));
                e.view_mut((k * nx, x[k + 1]), (nx, nx)).copy_from(&(-DMatrix::<f64>::identity(nx, nx)));
            }
        }
        for (r, row) in rows.rows.iter().enumerate() {
            let sign = if row.upper { 1.0 } else { -1.0 };
            let mut put = |col: usize, v: f64| c[(r, col)] += sign * v;
            match row.kind {
                RowKind::Control { k, i } => put(u[k] + i, 1.0),
                RowKind::State { k, i } => put(x[k] + i, 1.0),
                RowKind::Path { k, i } => {
                    (0..nx).for_each(|j| put(x[k] + j, qp.g_x.view(k)[(i, j)]));
                    (0..nu).for_each(|j| put(u[k] + j, qp.g_u.view(k)[(i, j)]));
                }
                RowKind::Terminal { i } => (0..nx).for_each(|j| put(x[N] + j, qp.g_n_x[(i, j)])),
                RowKind::Slack { .. } => {}
            }
        }
        Dense { x, u, h, g, e, c }
    }

    #[test]
    fn the_dynamics_multipliers_make_the_states_stationary() {
        let (nx, nu, _, _) = SIZES;
        let rows = catalog();
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..5 {
            let qp = random_qp(&rows, &mut rng);
            let dx = DMatrix::from_fn(nx, N + 1, |_, _| rng.gen_range(-1.0..1.0));
            let du = DMatrix::from_fn(nu, N, |_, _| rng.gen_range(-1.0..1.0));
            let lambda: Vec<f64> = (0..rows.len()).map(|_| rng.gen_range(0.0..2.0)).collect();
            let mut nu_ = DMatrix::zeros(nx, N);
            qp.dynamics_multipliers(&rows, (&dx, &du), &lambda, &mut nu_);
            let d = dense(&qp, &rows);
            let mut z = DVector::zeros(d.g.len());
            for k in 0..=N {
                z.rows_mut(d.x[k], nx).copy_from(&dx.column(k));
                if k < N {
                    z.rows_mut(d.u[k], nu).copy_from(&du.column(k));
                }
            }
            let nu_flat = DVector::from_column_slice(nu_.as_slice());
            let grad = &d.h * &z + &d.g + d.e.transpose() * nu_flat + d.c.transpose() * DVector::from_column_slice(&lambda);
            for k in 1..=N {
                let worst = grad.rows(d.x[k], nx).amax();
                assert!(worst < 1e-12, "stage {k}: {worst}");
            }
        }
    }

    #[test]
    fn the_kkt_residuals_are_those_of_the_qp_written_out() {
        let (nx, _, _, _) = SIZES;
        let rows = catalog();
        let mut rng = StdRng::seed_from_u64(4);
        for free_x0 in [false, true] {
            let qp = random_qp(&rows, &mut rng);
            let nu_ = DMatrix::from_fn(nx, N, |_, _| rng.gen_range(-1.0..1.0));
            let lambda: Vec<f64> = (0..rows.len()).map(|_| rng.gen_range(0.0..2.0)).collect();
            let mut scratch = [0.0; 5];
            let got = qp.kkt_residuals(&rows, (&nu_, &lambda), free_x0, &mut scratch);
            let d = dense(&qp, &rows);
            let grad =
                &d.g + d.e.transpose() * DVector::from_column_slice(nu_.as_slice()) + d.c.transpose() * DVector::from_column_slice(&lambda);
            let from = if free_x0 { 0 } else { nx };
            let stationarity = grad.rows(from, grad.len() - from).amax();
            let hard = || rows.rows.iter().enumerate().filter(|(_, row)| row.slack.is_none()).map(|(r, _)| r);
            let inequality = hard().map(|r| -qp.rhs[r]).fold(0.0, f64::max);
            let complementarity = hard().map(|r| (lambda[r] * qp.rhs[r]).abs()).fold(0.0, f64::max);
            let want = [stationarity, qp.d.amax(), inequality, complementarity];
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() < 1e-12, "free x0 {free_x0}: {got:?} against {want:?}");
            }
            // The soft row's violation is its slack's: not an inequality residual.
            let soft = rows.rows.iter().position(|r| r.slack.is_some()).unwrap();
            let mut violated = qp.clone();
            violated.rhs[soft] = -100.0;
            assert_eq!(violated.kkt_residuals(&rows, (&nu_, &lambda), free_x0, &mut scratch)[2], got[2]);
        }
    }

    fn empty_rows() -> Rows {
        Rows { rows: Vec::new(), slacks: Vec::new(), stage_start: Vec::from([0, 0, 0, 0]), by_kind: RowsByKind::default() }
    }

    #[test]
    fn one_non_finite_entry_anywhere_is_found() {
        let qp = OcpQp::new((2, 1, 1, 1), 2, &empty_rows());
        assert!(qp.matrices_are_finite() && qp.vectors_are_finite());
        let matrices: [fn(&mut OcpQp) -> &mut [f64]; 8] = [
            |qp| qp.a.slice_mut(1),
            |qp| qp.b.slice_mut(1),
            |qp| qp.q_xx.slice_mut(2),
            |qp| qp.s_xu.slice_mut(1),
            |qp| qp.r_uu.slice_mut(1),
            |qp| qp.g_x.slice_mut(1),
            |qp| qp.g_u.slice_mut(1),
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
