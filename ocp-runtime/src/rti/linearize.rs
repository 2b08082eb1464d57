//! Multiple-shooting linearization around the current guess, and the
//! Gauss-Newton blocks of the cost.

use super::curvature::Curvature;
use super::data::ProblemData;
use super::multipliers::Multipliers;
use crate::linalg::{add_to_diagonal, col, col_mut, gemm, gemm_tn, StageMatrices};
use crate::model::{wrap_angle, ModelError, OcpModel};
use crate::qp::{OcpQp, Rows};
use alloc::vec::Vec;
use nalgebra::{DMatrix, DVector};

/// The linearization around the guess: the stagewise QP it makes (per
/// stage `k` the dynamics `dx_{k+1} = A_k dx_k + B_k du_k + d_k`, the
/// Gauss-Newton cost blocks, the constraint linearizations
/// `g + Gx dx + Gu du`), the cost, and the buffers the model's functions
/// write into.
pub struct Linearization {
    /// The stagewise QP: dynamics, Gauss-Newton blocks and gradients,
    /// constraint values and Jacobians, the rows' right-hand sides.
    pub qp: OcpQp,
    /// The cost at the linearization point.
    pub cost: f64,
    /// `dr_N/dx` of the terminal residual at the linearization point (an
    /// estimator's newest measurement). Like the per-stage Jacobian buffers
    /// below, written only at its structural nonzeros.
    pub jac_x_n: DMatrix<f64>,
    // Jacobian buffers, one per stage: the generated functions write only
    // their structural nonzeros, so each buffer keeps its zeros for good.
    jac_x: StageMatrices,
    jac_u: StageMatrices,
    res: DVector<f64>,
    res_n: DVector<f64>,
    w_jx: DMatrix<f64>,
    w_ju: DMatrix<f64>,
    w_res: DVector<f64>,
    w_jx_n: DMatrix<f64>,
    w_res_n: DVector<f64>,
    f: DVector<f64>,
    /// A general cost's value and gradients.
    cost_value: [f64; 1],
    cost_gx: DVector<f64>,
    cost_gu: DVector<f64>,
    /// The structural nonzeros of `dr/dx` and `dr/du` (stage) and `dr_N/dx`
    /// (terminal, without `u`), from the model's patterns.
    stage_pattern: ResidualPattern,
    terminal_pattern: ResidualPattern,
    /// Empty stand-ins for the terminal stage's missing `u` blocks.
    no_u: DMatrix<f64>,
    no_s: DMatrix<f64>,
    no_uu: DMatrix<f64>,
}

impl Linearization {
    /// Buffers for `n` stages of `M`.
    pub fn new<M: OcpModel>(n: usize, rows: &Rows) -> Self {
        let (nx, nu, ny, nyn, ng, ngn) = (M::NX, M::NU, M::NY, M::NYN, M::NG, M::NGN);
        Linearization {
            qp: OcpQp::new((nx, nu, ng, ngn), n, rows),
            cost: 0.0,
            jac_x: StageMatrices::zeros((ny, nx), n),
            jac_u: StageMatrices::zeros((ny, nu), n),
            jac_x_n: DMatrix::zeros(nyn, nx),
            res: DVector::zeros(ny),
            res_n: DVector::zeros(nyn),
            w_jx: DMatrix::zeros(ny, nx),
            w_ju: DMatrix::zeros(ny, nu),
            w_res: DVector::zeros(ny),
            w_jx_n: DMatrix::zeros(nyn, nx),
            w_res_n: DVector::zeros(nyn),
            f: DVector::zeros(nx),
            cost_value: [0.0],
            cost_gx: DVector::zeros(nx),
            cost_gu: DVector::zeros(nu),
            stage_pattern: ResidualPattern::new(ny, M::STAGE_JAC_X_NZ, M::STAGE_JAC_U_NZ),
            terminal_pattern: ResidualPattern::new(nyn, M::TERMINAL_JAC_X_NZ, &[]),
            no_u: DMatrix::zeros(nyn, 0),
            no_s: DMatrix::zeros(nx, 0),
            no_uu: DMatrix::zeros(0, 0),
        }
    }

    /// Linearizes around the guess of `d`, adding `lm I` to every Hessian
    /// block and, where it is active, the curvature of `curv` (general
    /// costs, the exact Hessian with the estimates `est`) with its
    /// regularization. Allocation-free.
    pub fn compute<M: OcpModel>(
        &mut self,
        d: &ProblemData,
        lm: f64,
        (curv, est): (&mut Curvature, &Multipliers),
    ) -> Result<(), ModelError> {
        let curved = curv.active::<M>();
        let (nx, nu) = (M::NX, M::NU);
        let (x, u, p, yref, w_n) = (&d.x, &d.u, &d.p, &d.yref, &d.w_n);
        let n = self.qp.a.len();
        let mut cost = 0.0;
        for k in 0..n {
            let (xk, uk, pk) = (col(x, k), col(u, k), col(p, k));
            M::dynamics_jac(xk, uk, pk, self.f.as_mut_slice(), self.qp.a.slice_mut(k), self.qp.b.slice_mut(k))?;
            let next = col(x, k + 1);
            for (i, di) in col_mut(&mut self.qp.d, k).iter_mut().enumerate() {
                *di = self.f[i] - next[i];
            }

            M::stage_residual_jac(xk, uk, pk, self.res.as_mut_slice(), self.jac_x.slice_mut(k), self.jac_u.slice_mut(k))?;
            residual_minus_reference(self.res.as_mut_slice(), col(yref, k), M::STAGE_RESIDUAL_ANGLES);
            let w = d.w.view(k);
            if d.w_diagonal[k] {
                diagonal_mul(d.w.slice(k), &self.res, &mut self.w_res);
            } else {
                self.w_res.gemv(1.0, &w, &self.res, 0.0);
            }
            cost += self.res.dot(&self.w_res);
            if d.w_diagonal[k] {
                let blocks = (self.qp.q_xx.slice_mut(k), self.qp.s_xu.slice_mut(k), self.qp.r_uu.slice_mut(k));
                gauss_newton_diagonal(d.w.slice(k), (self.jac_x.slice(k), self.jac_u.slice(k)), blocks, &self.stage_pattern);
                // The gradients `J' W r` over the Jacobians' structural nonzeros.
                sparse_tr_mul(self.jac_x.slice(k), &self.stage_pattern.x, &self.w_res, col_mut(&mut self.qp.q_x, k));
                sparse_tr_mul(self.jac_u.slice(k), &self.stage_pattern.u, &self.w_res, col_mut(&mut self.qp.r_u, k));
            } else {
                gemm(1.0, &w, &self.jac_x.view(k), 0.0, &mut self.w_jx);
                gemm(1.0, &w, &self.jac_u.view(k), 0.0, &mut self.w_ju);
                gemm_tn(1.0, &self.jac_x.view(k), &self.w_jx, 0.0, &mut self.qp.q_xx.view_mut(k));
                gemm_tn(1.0, &self.jac_x.view(k), &self.w_ju, 0.0, &mut self.qp.s_xu.view_mut(k));
                gemm_tn(1.0, &self.jac_u.view(k), &self.w_ju, 0.0, &mut self.qp.r_uu.view_mut(k));
                self.qp.q_x.column_mut(k).gemv_tr(1.0, &self.jac_x.view(k), &self.w_res, 0.0);
                self.qp.r_u.column_mut(k).gemv_tr(1.0, &self.jac_u.view(k), &self.w_res, 0.0);
            }
            if lm > 0.0 {
                add_to_diagonal(self.qp.q_xx.slice_mut(k), nx, lm);
                add_to_diagonal(self.qp.r_uu.slice_mut(k), nu, lm);
            }
            if curved {
                if M::HAS_STAGE_COST {
                    M::stage_cost_grad(xk, uk, pk, &mut self.cost_value, self.cost_gx.as_mut_slice(), self.cost_gu.as_mut_slice())?;
                    cost += self.cost_value[0];
                    // QP units: half the cost.
                    self.qp.q_x.column_mut(k).axpy(0.5, &self.cost_gx, 1.0);
                    self.qp.r_u.column_mut(k).axpy(0.5, &self.cost_gu, 1.0);
                }
                curv.add_stage::<M>((k, est), (xk, uk, pk), self.w_res.as_slice(), self.qp.hessian_blocks_mut(k))?;
                curv.regularize(self.qp.hessian_blocks_mut(k));
            }

            if M::NG > 0 {
                M::path_constraints_jac(xk, uk, pk, col_mut(&mut self.qp.g, k), self.qp.g_x.slice_mut(k), self.qp.g_u.slice_mut(k))?;
            }
        }
        let (xn, pn) = (col(x, n), col(p, n));
        M::terminal_residual_jac(xn, pn, self.res_n.as_mut_slice(), self.jac_x_n.as_mut_slice())?;
        residual_minus_reference(self.res_n.as_mut_slice(), d.yref_n.as_slice(), M::TERMINAL_RESIDUAL_ANGLES);
        if d.w_n_diagonal {
            diagonal_mul(w_n.as_slice(), &self.res_n, &mut self.w_res_n);
        } else {
            self.w_res_n.gemv(1.0, w_n, &self.res_n, 0.0);
        }
        cost += self.res_n.dot(&self.w_res_n);
        if d.w_n_diagonal {
            let blocks = (self.qp.q_xx.slice_mut(n), self.no_s.as_mut_slice(), self.no_uu.as_mut_slice());
            gauss_newton_diagonal(w_n.as_slice(), (self.jac_x_n.as_slice(), self.no_u.as_slice()), blocks, &self.terminal_pattern);
            sparse_tr_mul(self.jac_x_n.as_slice(), &self.terminal_pattern.x, &self.w_res_n, col_mut(&mut self.qp.q_x, n));
        } else {
            gemm(1.0, w_n, &self.jac_x_n, 0.0, &mut self.w_jx_n);
            gemm_tn(1.0, &self.jac_x_n, &self.w_jx_n, 0.0, &mut self.qp.q_xx.view_mut(n));
            self.qp.q_x.column_mut(n).gemv_tr(1.0, &self.jac_x_n, &self.w_res_n, 0.0);
        }
        add_to_diagonal(self.qp.q_xx.slice_mut(n), nx, lm);
        if curved {
            if M::HAS_TERMINAL_COST {
                M::terminal_cost_grad(xn, pn, &mut self.cost_value, self.cost_gx.as_mut_slice())?;
                cost += self.cost_value[0];
                self.qp.q_x.column_mut(n).axpy(0.5, &self.cost_gx, 1.0);
            }
            curv.add_terminal::<M>(est, (xn, pn), self.w_res_n.as_slice(), self.qp.q_xx.slice_mut(n))?;
            let no_u = (self.no_s.view_mut((0, 0), (nx, 0)), self.no_uu.view_mut((0, 0), (0, 0)));
            curv.regularize((self.qp.q_xx.view_mut(n), no_u.0, no_u.1));
        }
        if M::NGN > 0 {
            M::terminal_constraints_jac(xn, pn, self.qp.g_n.as_mut_slice(), self.qp.g_n_x.as_mut_slice())?;
        }
        if let Some(arr) = d.arrival() {
            // ||x_0 - x_hat||^2_A: Hessian A, gradient A (x_0 - x_hat) (QP units: half the cost).
            for i in 0..self.f.len() {
                self.f[i] = x[(i, 0)] - arr.x_hat[i];
            }
            let mut q0 = self.qp.q_xx.view_mut(0);
            q0 += arr.weight;
            self.qp.q_x.column_mut(0).gemv(1.0, arr.weight, &self.f, 1.0);
            for j in 0..self.f.len() {
                for i in 0..self.f.len() {
                    cost += self.f[i] * arr.weight[(i, j)] * self.f[j];
                }
            }
        }
        self.cost = cost;
        Ok(())
    }

    /// The cost `sum ||r_k - yref_k||^2_W + ||r_N - yref_N||^2_WN` (and the
    /// general costs) at `(x, u)`,
    /// without derivatives. Allocation-free.
    /// The trajectories `(x, u)` may be other than the guess (a line search's trial).
    pub fn cost_at<M: OcpModel>(&mut self, x: &DMatrix<f64>, u: &DMatrix<f64>, d: &ProblemData) -> Result<f64, ModelError> {
        let (p, yref, w_n) = (&d.p, &d.yref, &d.w_n);
        let n = self.qp.a.len();
        let mut cost = 0.0;
        for k in 0..n {
            M::stage_residual(col(x, k), col(u, k), col(p, k), self.res.as_mut_slice())?;
            residual_minus_reference(self.res.as_mut_slice(), col(yref, k), M::STAGE_RESIDUAL_ANGLES);
            self.w_res.gemv(1.0, &d.w.view(k), &self.res, 0.0);
            cost += self.res.dot(&self.w_res);
            if M::HAS_STAGE_COST {
                M::stage_cost(col(x, k), col(u, k), col(p, k), &mut self.cost_value)?;
                cost += self.cost_value[0];
            }
        }
        M::terminal_residual(col(x, n), col(p, n), self.res_n.as_mut_slice())?;
        residual_minus_reference(self.res_n.as_mut_slice(), d.yref_n.as_slice(), M::TERMINAL_RESIDUAL_ANGLES);
        self.w_res_n.gemv(1.0, w_n, &self.res_n, 0.0);
        cost += self.res_n.dot(&self.w_res_n);
        if M::HAS_TERMINAL_COST {
            M::terminal_cost(col(x, n), col(p, n), &mut self.cost_value)?;
            cost += self.cost_value[0];
        }
        if let Some(arr) = d.arrival() {
            for i in 0..self.f.len() {
                self.f[i] = x[(i, 0)] - arr.x_hat[i];
            }
            let mut acc = 0.0;
            for j in 0..self.f.len() {
                for i in 0..self.f.len() {
                    acc += self.f[i] * arr.weight[(i, j)] * self.f[j];
                }
            }
            cost += acc;
        }
        Ok(cost)
    }

    /// Whether the cost and the QP's vectors (defects, gradients,
    /// constraint values) are finite; each back end checks the matrices
    /// it reads in its own preparation.
    pub fn vectors_are_finite(&self) -> bool {
        self.cost.is_finite() && self.qp.vectors_are_finite()
    }
}

/// The structural nonzeros of a residual's Jacobians `dr/dx` and `dr/du`
/// (from column-major patterns such as [`OcpModel::STAGE_JAC_X_NZ`]) as flat
/// lists in row order, and the pairs of them within one row that the
/// Gauss-Newton blocks sum over. Every product is then one flat loop: with
/// S1's 21 residual rows of one entry each, loops per row cost more in
/// their set-up than in their arithmetic.
struct ResidualPattern {
    /// The residual's length.
    rows: usize,
    /// `(row, column)` of each entry of `dr/dx`, of `dr/du`, row by row
    /// (columns ascending within a row).
    x: Vec<(usize, usize)>,
    u: Vec<(usize, usize)>,
    /// `(row, a, b)` for the entries `a`, `b` of one row: both of `dr/dx`
    /// (for `Q`), of `dr/dx` and `dr/du` (`S`), both of `dr/du` (`R`).
    xx: Vec<(usize, usize, usize)>,
    xu: Vec<(usize, usize, usize)>,
    uu: Vec<(usize, usize, usize)>,
}

impl ResidualPattern {
    fn new(rows: usize, x_nz: &[usize], u_nz: &[usize]) -> Self {
        let by_row = |nz: &[usize]| {
            let mut e: Vec<(usize, usize)> = nz.iter().map(|&e| (e % rows, e / rows)).collect();
            e.sort_unstable();
            e
        };
        let (x, u) = (by_row(x_nz), by_row(u_nz));
        let pairs = |p: &[(usize, usize)], q: &[(usize, usize)]| {
            let mut out = Vec::new();
            for &(i, a) in p {
                out.extend(q.iter().filter(|&&(i2, _)| i2 == i).map(|&(_, b)| (i, a, b)));
            }
            out
        };
        ResidualPattern { rows, xx: pairs(&x, &x), xu: pairs(&x, &u), uu: pairs(&u, &u), x, u }
    }
}

/// The Gauss-Newton blocks `Jx' W Jx`, `Jx' W Ju`, `Ju' W Ju` of a diagonal
/// `W`, over the pairs of structural nonzeros in each row (row by row, as
/// a dense product sums them).
fn gauss_newton_diagonal(
    w: &[f64],
    (jx, ju): (&[f64], &[f64]),
    (q, s, r): (&mut [f64], &mut [f64], &mut [f64]),
    pattern: &ResidualPattern,
) {
    // On slices: nalgebra's `fill` and `(i, j)` indexing went element by
    // element with bounds checks.
    let ny = pattern.rows;
    let (nx, nu) = (jx.len() / ny.max(1), ju.len() / ny.max(1));
    q.fill(0.0);
    s.fill(0.0);
    r.fill(0.0);
    for &(i, a, b) in &pattern.xx {
        q[a + b * nx] += jx[i + a * ny] * (w[i + i * ny] * jx[i + b * ny]);
    }
    for &(i, a, b) in &pattern.xu {
        s[a + b * nx] += jx[i + a * ny] * (w[i + i * ny] * ju[i + b * ny]);
    }
    for &(i, a, b) in &pattern.uu {
        r[a + b * nu] += ju[i + a * ny] * (w[i + i * ny] * ju[i + b * ny]);
    }
}

/// `out = W r` for a diagonal `W`.
fn diagonal_mul(w: &[f64], r: &DVector<f64>, out: &mut DVector<f64>) {
    let n = r.len();
    for (i, (o, v)) in out.iter_mut().zip(r.iter()).enumerate() {
        *o = w[i + i * n] * v;
    }
}

/// `out = J' v` over `J`'s structural nonzeros (`entries`, row by row),
/// in the order of a dense product's sums (the zeros skipped).
fn sparse_tr_mul(js: &[f64], entries: &[(usize, usize)], v: &DVector<f64>, out: &mut [f64]) {
    let (ny, v) = (v.len(), v.as_slice());
    out.fill(0.0);
    for &(i, a) in entries {
        out[a] += js[i + a * ny] * v[i];
    }
}

/// `r - yref`, wrapped into `(-pi, pi]` on the rows declared as angles.
fn residual_minus_reference(r: &mut [f64], yref: &[f64], angles: &[bool]) {
    for i in 0..r.len() {
        r[i] -= yref[i];
        if angles.get(i).copied().unwrap_or(false) {
            r[i] = wrap_angle(r[i]);
        }
    }
}
