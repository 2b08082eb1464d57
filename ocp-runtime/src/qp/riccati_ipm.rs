//! A structure-exploiting QP solver for the stagewise RTI QP: a primal-dual
//! interior-point method (Mehrotra predictor-corrector) whose Newton step is
//! an equality-constrained LQ problem, solved by a Riccati recursion over
//! the stages. Cost per iteration O(N (nx + nu)^3), against O((N nu)^3) for
//! a dense QP; every buffer is taken in `new`, nothing is allocated in
//! `solve`.
//!
//! With slacks `t = b - C z >= 0` and multipliers `lambda >= 0`, one Newton
//! step for the target complementarity `mu_t` and corrector `corr` gives the
//! new point `z+` as the solution of
//!
//! `min 1/2 z' (H + C' Sigma C) z + (g + C' w)' z  s.t. dynamics`,
//! `Sigma = diag(lambda / t)`, `w = lambda + (mu_t - corr) / t - Sigma b`,
//!
//! and `lambda+ = Sigma C z+ + w`. Every row touches one stage, so the
//! modified Hessian keeps the stage structure. A soft row's slack `s_j`
//! (cost `l2 s^2 / 2 + l1 s / 2` in QP units) is eliminated per stage by a
//! rank-one Schur complement before the recursion, and recovered after it.

use crate::rti::{Linearization, RowKind, Rows};
use crate::linalg::{cholesky_in_place, solve_lower_upper};
use nalgebra::{DMatrix, DVector};

/// Settings of the interior-point iterations.
#[derive(Clone, Copy, Debug)]
pub struct IpmSettings {
    /// Iteration bound.
    pub max_iterations: usize,
    /// Tolerance on residuals and on the mean complementarity.
    pub tolerance: f64,
}

impl Default for IpmSettings {
    fn default() -> Self {
        IpmSettings { max_iterations: 60, tolerance: 1e-11 }
    }
}

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IpmStatus {
    /// Converged to the tolerance.
    Solved,
    /// Converged to a reduced accuracy before rounding stopped progress.
    AlmostSolved,
    /// The iteration bound was reached first.
    MaxIterations,
    /// The multipliers diverged: the (hard) constraints have no common point.
    Infeasible,
    /// A Riccati factor was not positive definite, or a value was not finite.
    Failed,
}

/// The solver: every buffer for one problem's dimensions and rows.
pub struct RiccatiIpm {
    nx: usize,
    nu: usize,
    n: usize,
    /// The initial state is a variable (estimation).
    free_x0: bool,
    /// Cholesky factor of `P_0` when the initial state is free.
    chol0: DMatrix<f64>,
    settings: IpmSettings,
    /// Stage of each row.
    row_stage: Vec<usize>,
    /// Per row, the entries of `(x_k, u_k)` it depends on (compile-time sparsity).
    row_nz: Vec<Vec<usize>>,
    /// Rows of each stage (including slack rows of that stage's slacks).
    stage_rows: Vec<Vec<usize>>,
    /// Slacks of each stage.
    stage_slacks: Vec<Vec<usize>>,
    /// The upper (`g - s <= hi`) and lower (`-g - s <= -lo`) rows each slack
    /// relaxes, and its own `-s <= 0` row.
    slack_upper: Vec<Option<usize>>,
    slack_lower: Vec<Option<usize>>,
    slack_row: Vec<usize>,
    slack_l1: Vec<f64>,
    slack_l2: Vec<f64>,
    // Iterates: the step z = (x, u, s) with x_0 fixed, the row slacks t and multipliers lambda.
    /// The solution's state step, one column per stage.
    pub x: DMatrix<f64>,
    /// The solution's control step, one column per stage.
    pub u: DMatrix<f64>,
    /// The soft constraints' slacks.
    pub s: DVector<f64>,
    t: DVector<f64>,
    lam: DVector<f64>,
    // The LQ solution of one Newton step.
    xp: DMatrix<f64>,
    up: DMatrix<f64>,
    sp: DVector<f64>,
    // Directions of the predictor.
    dt_aff: DVector<f64>,
    dl_aff: DVector<f64>,
    dt: DVector<f64>,
    dl: DVector<f64>,
    cz: DVector<f64>,
    sigma: DVector<f64>,
    /// Per row, the right-hand side term `(mu_t - corr) / t + sigma r_p` of the Newton step.
    w: DVector<f64>,
    /// Per row, `C z + t - b`.
    rp: DVector<f64>,
    /// Multipliers of the dynamics `A x_k + B u_k + d_k - x_{k+1} = 0`, and their step.
    nu_mult: DMatrix<f64>,
    dnu: DMatrix<f64>,
    /// Dynamics residuals.
    re: DMatrix<f64>,
    /// `H z + g + E' nu` (stationarity without the rows), per stage, and per slack.
    g0x: DMatrix<f64>,
    g0u: DMatrix<f64>,
    g0s: DVector<f64>,
    // Modified blocks and the Riccati recursion.
    qt: Vec<DMatrix<f64>>,
    st: Vec<DMatrix<f64>>,
    rt: Vec<DMatrix<f64>>,
    gx: DMatrix<f64>,
    gu: DMatrix<f64>,
    p: Vec<DMatrix<f64>>,
    pv: DMatrix<f64>,
    chol: Vec<DMatrix<f64>>,
    gain: Vec<DMatrix<f64>>,
    kff: DMatrix<f64>,
    slack_d: DVector<f64>,
    /// Per slack: the constraint's coefficients `g` on `(x_k, u_k)`.
    slack_v: DMatrix<f64>,
    /// Per slack: `w_u + w_l + w_s - l1 / 2`.
    slack_omega: DVector<f64>,
    pa: DMatrix<f64>,
    pb: DMatrix<f64>,
    se: Vec<DMatrix<f64>>,
    h: DVector<f64>,
    ru: DVector<f64>,
    cvec: DVector<f64>,
    /// Iterations of the last solve.
    pub iterations: u32,
    /// The last solve's multipliers, one per row.
    pub status: IpmStatus,
}

impl RiccatiIpm {
    /// A solver for `n` stages of `nx` states and `nu` controls with the
    /// given row catalog and per-row sparsity (`Rows::nonzeros`).
    pub fn new(
        nx: usize,
        nu: usize,
        n: usize,
        rows: &Rows,
        row_nz: Vec<Vec<usize>>,
        settings: IpmSettings,
        free_x0: bool,
    ) -> Self {
        let m = rows.len();
        let ns = rows.slacks.len();
        let mut row_stage = vec![0; m];
        let mut stage_rows = vec![Vec::new(); n + 1];
        let mut slack_stage = vec![0; ns];
        let mut slack_upper = vec![None; ns];
        let mut slack_lower = vec![None; ns];
        let mut slack_row = vec![0; ns];
        for (r, row) in rows.rows.iter().enumerate() {
            let k = match row.kind {
                RowKind::Control { k, .. } | RowKind::State { k, .. } | RowKind::Path { k, .. } => k,
                RowKind::Terminal { .. } => n,
                RowKind::Slack { .. } => continue,
            };
            row_stage[r] = k;
            stage_rows[k].push(r);
            if let Some(j) = row.slack {
                slack_stage[j] = k;
                if row.upper {
                    slack_upper[j] = Some(r);
                } else {
                    slack_lower[j] = Some(r);
                }
            }
        }
        let mut stage_slacks = vec![Vec::new(); n + 1];
        for (r, row) in rows.rows.iter().enumerate() {
            if let RowKind::Slack { j } = row.kind {
                let k = slack_stage[j];
                row_stage[r] = k;
                stage_rows[k].push(r);
                slack_row[j] = r;
                stage_slacks[k].push(j);
            }
        }
        let mats = |r: usize, c: usize, count: usize| (0..count).map(|_| DMatrix::zeros(r, c)).collect::<Vec<_>>();
        RiccatiIpm {
            nx,
            nu,
            n,
            free_x0,
            chol0: DMatrix::zeros(nx, nx),
            settings,
            row_stage,
            row_nz,
            stage_rows,
            stage_slacks,
            slack_upper,
            slack_lower,
            slack_row,
            slack_l1: rows.slacks.iter().map(|s| s.penalty.l1).collect(),
            slack_l2: rows.slacks.iter().map(|s| s.penalty.l2.max(1e-8)).collect(),
            x: DMatrix::zeros(nx, n + 1),
            u: DMatrix::zeros(nu, n),
            s: DVector::zeros(ns),
            t: DVector::zeros(m),
            lam: DVector::zeros(m),
            xp: DMatrix::zeros(nx, n + 1),
            up: DMatrix::zeros(nu, n),
            sp: DVector::zeros(ns),
            dt_aff: DVector::zeros(m),
            dl_aff: DVector::zeros(m),
            dt: DVector::zeros(m),
            dl: DVector::zeros(m),
            cz: DVector::zeros(m),
            sigma: DVector::zeros(m),
            w: DVector::zeros(m),
            rp: DVector::zeros(m),
            nu_mult: DMatrix::zeros(nx, n),
            dnu: DMatrix::zeros(nx, n),
            re: DMatrix::zeros(nx, n),
            g0x: DMatrix::zeros(nx, n + 1),
            g0u: DMatrix::zeros(nu, n),
            g0s: DVector::zeros(ns),
            qt: mats(nx, nx, n + 1),
            st: mats(nx, nu, n),
            rt: mats(nu, nu, n),
            gx: DMatrix::zeros(nx, n + 1),
            gu: DMatrix::zeros(nu, n),
            p: mats(nx, nx, n + 1),
            pv: DMatrix::zeros(nx, n + 1),
            chol: mats(nu, nu, n),
            gain: mats(nu, nx, n),
            kff: DMatrix::zeros(nu, n),
            slack_d: DVector::zeros(ns),
            slack_v: DMatrix::zeros(nx + nu, ns),
            slack_omega: DVector::zeros(ns),
            pa: DMatrix::zeros(nx, nx),
            pb: DMatrix::zeros(nx, nu),
            se: mats(nu, nx, n),
            h: DVector::zeros(nx),
            ru: DVector::zeros(nu),
            cvec: DVector::zeros(nx + nu),
            iterations: 0,
            status: IpmStatus::Failed,
        }
    }

    /// Writes row `r`'s coefficients on `(x_k, u_k)` into `c` at the row's
    /// nonzeros (`row_nz[r]`), apart from its slack; the other entries of `c`
    /// are left as they are, and every reader reads only those nonzeros.
    /// Returns false for slack rows.
    #[inline]
    fn coef(&self, r: usize, rows: &Rows, lin: &Linearization, c: &mut DVector<f64>) -> bool {
        let nx = self.nx;
        let row = rows.rows[r];
        let sg = if row.upper { 1.0 } else { -1.0 };
        match row.kind {
            RowKind::Control { i, .. } => c[nx + i] = sg,
            RowKind::State { i, .. } => c[i] = sg,
            RowKind::Path { k, i } => {
                for &j in &self.row_nz[r] {
                    c[j] = sg * if j < nx { lin.g_x[k][(i, j)] } else { lin.g_u[k][(i, j - nx)] };
                }
            }
            RowKind::Terminal { i } => {
                for &j in &self.row_nz[r] {
                    c[j] = sg * lin.g_n_x[(i, j)];
                }
            }
            RowKind::Slack { .. } => return false,
        }
        true
    }

    /// `C z` for the iterate `(x, u, s)` given as arguments.
    fn apply_c(&mut self, rows: &Rows, lin: &Linearization, which_plus: bool) {
        let (nx, n) = (self.nx, self.n);
        for r in 0..rows.len() {
            let row = rows.rows[r];
            let sg = if row.upper { 1.0 } else { -1.0 };
            let (x, u, s) = if which_plus { (&self.xp, &self.up, &self.sp) } else { (&self.x, &self.u, &self.s) };
            let mut v = match row.kind {
                RowKind::Control { k, i } => sg * u[(i, k)],
                RowKind::State { k, i } => sg * x[(i, k)],
                RowKind::Path { k, i } => {
                    let mut acc = 0.0;
                    for &j in &self.row_nz[r] {
                        acc += if j < nx { lin.g_x[k][(i, j)] * x[(j, k)] } else { lin.g_u[k][(i, j - nx)] * u[(j - nx, k)] };
                    }
                    sg * acc
                }
                RowKind::Terminal { i } => {
                    let mut acc = 0.0;
                    for &j in &self.row_nz[r] {
                        acc += lin.g_n_x[(i, j)] * x[(j, n)];
                    }
                    sg * acc
                }
                RowKind::Slack { .. } => 0.0,
            };
            if let Some(j) = row.slack {
                v -= s[j];
            }
            self.cz[r] = v;
        }
    }

    /// The modified Hessian blocks for the current `sigma`, with the slacks
    /// eliminated, then the Riccati factorization. Returns false if a
    /// factor is not positive definite.
    fn factorize(&mut self, rows: &Rows, lin: &Linearization) -> bool {
        let (nx, _nu, n) = (self.nx, self.nu, self.n);
        let mut c = std::mem::replace(&mut self.cvec, DVector::zeros(0));
        for k in 0..=n {
            self.qt[k].copy_from(&lin.q_xx[k]);
            if k < n {
                self.st[k].copy_from(&lin.s_xu[k]);
                self.rt[k].copy_from(&lin.r_uu[k]);
            }
            for idx in 0..self.stage_rows[k].len() {
                let r = self.stage_rows[k][idx];
                let sr = self.sigma[r];
                if rows.rows[r].slack.is_some() {
                    continue; // soft rows and slack rows: with their slack below
                }
                match rows.rows[r].kind {
                    // Unit rows add to the diagonal.
                    RowKind::Control { i, .. } if rows.rows[r].slack.is_none() => self.rt[k][(i, i)] += sr,
                    RowKind::State { i, .. } if rows.rows[r].slack.is_none() => self.qt[k][(i, i)] += sr,
                    RowKind::Slack { .. } => {}
                    _ => {
                        self.coef(r, rows, lin, &mut c);
                        self.add_outer(k, r, &c, sr);
                    }
                }
            }
            // Soft rows with their slack eliminated: for the constraint row
            // `g' y` with upper multiplier ratio a and lower b, the Schur
            // complement `sum sigma c c' - v v' / D` equals
            // `((a + b)(l2 + sigma_s) + 4 a b) / D  g g'`, a form without the
            // cancellation of the former once a or b is huge.
            for idx in 0..self.stage_slacks[k].len() {
                let j = self.stage_slacks[k][idx];
                let (a, b) = self.slack_sigmas(j);
                let base = self.slack_l2[j] + self.sigma[self.slack_row[j]];
                let d = base + a + b;
                self.slack_d[j] = d;
                self.slack_g(j, rows, lin, &mut c);
                self.slack_v.column_mut(j).copy_from(&c);
                let r = self.slack_any_row(j);
                self.add_outer(k, r, &c, ((a + b) * base + 4.0 * a * b) / d);
            }
        }
        self.cvec = c;

        // Riccati: P_N = Q_N; for k = N-1..0: Re = R + B'PB, Se = S' + B'PA,
        // K = -Re^-1 Se, P_k = Q + A'PA + Se'K.
        self.p[n].copy_from(&self.qt[n]);
        for k in (0..n).rev() {
            let (head, tail) = self.p.split_at_mut(k + 1);
            let pn = &tail[0];
            crate::linalg::gemm(1.0, pn, &lin.b[k], 0.0, &mut self.pb);
            crate::linalg::gemm(1.0, pn, &lin.a[k], 0.0, &mut self.pa);
            let re = &mut self.chol[k];
            re.copy_from(&self.rt[k]);
            crate::linalg::gemm_tn(1.0, &lin.b[k], &self.pb, 1.0, re);
            let se = &mut self.se[k];
            se.tr_copy_from(&self.st[k]);
            crate::linalg::gemm_tn(1.0, &lin.b[k], &self.pa, 1.0, se);
            if !cholesky_in_place(re) {
                return false;
            }
            let g = &mut self.gain[k];
            g.copy_from(&self.se[k]);
            cholesky_solve_in_place(re, g);
            g.neg_mut();
            if k > 0 || self.free_x0 {
                let pk = &mut head[k];
                pk.copy_from(&self.qt[k]);
                crate::linalg::gemm_tn(1.0, &lin.a[k], &self.pa, 1.0, pk);
                crate::linalg::gemm_tn(1.0, &self.se[k], g, 1.0, pk);
                // Keep it exactly symmetric.
                for i in 0..nx {
                    for j in 0..i {
                        let v = 0.5 * (pk[(i, j)] + pk[(j, i)]);
                        pk[(i, j)] = v;
                        pk[(j, i)] = v;
                    }
                }
            }
        }
        if self.free_x0 {
            self.chol0.copy_from(&self.p[0]);
            if !cholesky_in_place(&mut self.chol0) {
                return false;
            }
        }
        true
    }

    /// `H += alpha c c'` on stage `k`'s `(x, u)` block, `c` the coefficients
    /// of row `r` (nonzero only at its compile-time sparsity).
    fn add_outer(&mut self, k: usize, r: usize, c: &DVector<f64>, alpha: f64) {
        let nx = self.nx;
        let nz = std::mem::take(&mut self.row_nz[r]);
        for &j in &nz {
            let cj = alpha * c[j];
            for &i in &nz {
                let v = c[i] * cj;
                match (i < nx, j < nx) {
                    (true, true) => self.qt[k][(i, j)] += v,
                    (true, false) if k < self.n => self.st[k][(i, j - nx)] += v,
                    (false, false) if k < self.n => self.rt[k][(i - nx, j - nx)] += v,
                    _ => {} // (false, true) is the transpose of (true, false)
                }
            }
        }
        self.row_nz[r] = nz;
    }

    /// A soft row of slack `j` (its upper one if it has both).
    fn slack_any_row(&self, j: usize) -> usize {
        self.slack_upper[j].or(self.slack_lower[j]).unwrap_or(self.slack_row[j])
    }

    /// `g[:, k] += w c` over row `r`'s nonzeros.
    fn add_row_gradient(&mut self, r: usize, k: usize, c: &DVector<f64>, w: f64) {
        let nx = self.nx;
        for idx in 0..self.row_nz[r].len() {
            let i = self.row_nz[r][idx];
            if i < nx {
                self.gx[(i, k)] += c[i] * w;
            } else if k < self.n {
                self.gu[(i - nx, k)] += c[i] * w;
            }
        }
    }

    /// The Newton step as an LQ problem in `(dx, du)`: gradient
    /// `g0 + C' w` with the slacks eliminated, Riccati vector pass with the
    /// dynamics residuals as defects, forward sweep from `dx_0 = 0`. The step
    /// goes into `xp, up, sp`, the multiplier step into `dnu`.
    fn solve_lq(&mut self, rows: &Rows, lin: &Linearization) {
        let (nx, _nu, n) = (self.nx, self.nu, self.n);
        let mut c = std::mem::replace(&mut self.cvec, DVector::zeros(0));
        self.gx.copy_from(&self.g0x);
        self.gu.copy_from(&self.g0u);
        for r in 0..rows.len() {
            let k = self.row_stage[r];
            let wr = self.w[r];
            if wr == 0.0 || !self.coef(r, rows, lin, &mut c) {
                continue;
            }
            self.add_row_gradient(r, k, &c, wr);
        }
        self.cvec = c;
        // Slacks: g_s = g0_s - w_u - w_l - w_s; the y gradient gains (a - b) g g_s / D.
        for j in 0..self.slack_d.len() {
            let k = self.stage_of_slack(j);
            let (a, b) = self.slack_sigmas(j);
            let (wu, wl) = self.slack_ws(j);
            let gs = self.g0s[j] - wu - wl - self.w[self.slack_row[j]];
            self.slack_omega[j] = gs;
            let f = (a - b) * gs / self.slack_d[j];
            let r = self.slack_any_row(j);
            for idx in 0..self.row_nz[r].len() {
                let i = self.row_nz[r][idx];
                if i < nx {
                    self.gx[(i, k)] += self.slack_v[(i, j)] * f;
                } else if k < n {
                    self.gu[(i - nx, k)] += self.slack_v[(i, j)] * f;
                }
            }
        }

        // Vector pass.
        self.pv.column_mut(n).copy_from(&self.gx.column(n));
        for k in (0..n).rev() {
            self.h.copy_from(&self.pv.column(k + 1));
            self.h.gemv(1.0, &self.p[k + 1], &self.re.column(k), 1.0);
            self.ru.copy_from(&self.gu.column(k));
            self.ru.gemv_tr(1.0, &lin.b[k], &self.h, 1.0);
            cholesky_solve_vec_in_place(&self.chol[k], &mut self.ru);
            self.kff.column_mut(k).copy_from(&self.ru);
            self.kff.column_mut(k).neg_mut();
            if k > 0 || self.free_x0 {
                let mut col = self.pv.column_mut(k);
                col.copy_from(&self.gx.column(k));
                col.gemv_tr(1.0, &lin.a[k], &self.h, 1.0);
                col.gemv_tr(1.0, &self.se[k], &self.kff.column(k), 1.0);
            }
        }
        // Forward sweep, and the multiplier step dnu_k = P_{k+1} dx_{k+1} + p_{k+1}.
        if self.free_x0 {
            // The free initial state minimizes 1/2 dx' P_0 dx + p_0' dx.
            let mut x0 = self.xp.column_mut(0);
            x0.copy_from(&self.pv.column(0));
            x0.neg_mut();
            solve_lower_upper(&self.chol0, x0.as_mut_slice());
        } else {
            self.xp.column_mut(0).fill(0.0);
        }
        for k in 0..n {
            let (xk, mut xn) = self.xp.columns_range_pair_mut(k, k + 1);
            let mut uk = self.up.column_mut(k);
            uk.copy_from(&self.kff.column(k));
            uk.gemv(1.0, &self.gain[k], &xk, 1.0);
            xn.copy_from(&self.re.column(k));
            xn.gemv(1.0, &lin.a[k], &xk, 1.0);
            xn.gemv(1.0, &lin.b[k], &uk, 1.0);
        }
        for k in 0..n {
            let mut dn = self.dnu.column_mut(k);
            dn.copy_from(&self.pv.column(k + 1));
            dn.gemv(1.0, &self.p[k + 1], &self.xp.column(k + 1), 1.0);
        }
        // Slacks: ds = ((a - b) g' dy - g_s) / D.
        for j in 0..self.slack_d.len() {
            let k = self.stage_of_slack(j);
            let (a, b) = self.slack_sigmas(j);
            let mut gy = 0.0;
            let r = self.slack_any_row(j);
            for &i in &self.row_nz[r] {
                gy += self.slack_v[(i, j)] * if i < nx { self.xp[(i, k)] } else { self.up[(i - nx, k)] };
            }
            self.sp[j] = ((a - b) * gy - self.slack_omega[j]) / self.slack_d[j];
        }
    }

    /// The residuals at the current point: `g0 = H z + g + E' nu` (into
    /// `g0x, g0u, g0s`), the dynamics residuals `re`, the row residuals `rp`.
    /// Returns the infinity norms of stationarity (with `C' lambda`), of the
    /// dynamics and of the rows.
    fn residuals(&mut self, rows: &Rows, lin: &Linearization, b: &DVector<f64>) -> (f64, f64, f64) {
        let n = self.n;
        for k in 0..n {
            let mut re = self.re.column_mut(k);
            re.copy_from(&lin.d.column(k));
            re.gemv(1.0, &lin.a[k], &self.x.column(k), 1.0);
            re.gemv(1.0, &lin.b[k], &self.u.column(k), 1.0);
            re -= &self.x.column(k + 1);
        }
        for k in 0..=n {
            let mut gx = self.g0x.column_mut(k);
            gx.copy_from(&lin.q_x.column(k));
            gx.gemv(1.0, &lin.q_xx[k], &self.x.column(k), 1.0);
            if k < n {
                gx.gemv(1.0, &lin.s_xu[k], &self.u.column(k), 1.0);
                gx.gemv_tr(1.0, &lin.a[k], &self.nu_mult.column(k), 1.0);
            }
            if k > 0 {
                gx -= &self.nu_mult.column(k - 1);
            }
            if k < n {
                let mut gu = self.g0u.column_mut(k);
                gu.copy_from(&lin.r_u.column(k));
                gu.gemv(1.0, &lin.r_uu[k], &self.u.column(k), 1.0);
                gu.gemv_tr(1.0, &lin.s_xu[k], &self.x.column(k), 1.0);
                gu.gemv_tr(1.0, &lin.b[k], &self.nu_mult.column(k), 1.0);
            }
        }
        for j in 0..self.g0s.len() {
            self.g0s[j] = self.slack_l2[j] * self.s[j] + 0.5 * self.slack_l1[j];
        }
        self.apply_c(rows, lin, false);
        let mut rp: f64 = 0.0;
        for r in 0..rows.len() {
            self.rp[r] = self.cz[r] + self.t[r] - b[r];
            rp = rp.max(self.rp[r].abs());
        }
        // Stationarity with the rows: g0 + C' lambda (x_0 is not a variable).
        let mut c = std::mem::replace(&mut self.cvec, DVector::zeros(0));
        self.gx.copy_from(&self.g0x);
        self.gu.copy_from(&self.g0u);
        self.sp.copy_from(&self.g0s);
        for r in 0..rows.len() {
            let k = self.row_stage[r];
            let l = self.lam[r];
            if let Some(j) = rows.rows[r].slack {
                self.sp[j] -= l;
            }
            if l == 0.0 || !self.coef(r, rows, lin, &mut c) {
                continue;
            }
            self.add_row_gradient(r, k, &c, l);
        }
        self.cvec = c;
        let first = if self.free_x0 { 0 } else { 1 };
        let stat = self
            .gx
            .columns(first, n + 1 - first)
            .amax()
            .max(self.gu.amax())
            .max(if self.sp.is_empty() { 0.0 } else { self.sp.amax() });
        (stat, self.re.amax(), rp)
    }

    /// The row parts of a Newton direction from `CΔz`: `dt = -r_p - C dz`,
    /// `dl = sigma (C dz + r_p) - lambda + (mu_t - corr) / t`.
    fn row_directions(&mut self, mu_t: f64, with_corr: bool, predictor: bool) {
        for r in 0..self.t.len() {
            let corr = if with_corr { self.dt_aff[r] * self.dl_aff[r] } else { 0.0 };
            let dt = -self.rp[r] - self.cz[r];
            let dl = self.sigma[r] * (self.cz[r] + self.rp[r]) - self.lam[r] + (mu_t - corr) / self.t[r];
            if predictor {
                self.dt_aff[r] = dt;
                self.dl_aff[r] = dl;
            } else {
                self.dt[r] = dt;
                self.dl[r] = dl;
            }
        }
    }

    /// `sigma` of the upper and lower soft rows of slack `j` (0 where absent).
    fn slack_sigmas(&self, j: usize) -> (f64, f64) {
        (self.slack_upper[j].map_or(0.0, |r| self.sigma[r]), self.slack_lower[j].map_or(0.0, |r| self.sigma[r]))
    }

    /// `w` of the upper and lower soft rows of slack `j`.
    fn slack_ws(&self, j: usize) -> (f64, f64) {
        (self.slack_upper[j].map_or(0.0, |r| self.w[r]), self.slack_lower[j].map_or(0.0, |r| self.w[r]))
    }

    /// The constraint's coefficients `g` (those of the upper row; the lower row has `-g`).
    fn slack_g(&self, j: usize, rows: &Rows, lin: &Linearization, c: &mut DVector<f64>) {
        match (self.slack_upper[j], self.slack_lower[j]) {
            (Some(r), _) => {
                self.coef(r, rows, lin, c);
            }
            (None, Some(r)) => {
                self.coef(r, rows, lin, c);
                c.neg_mut();
            }
            (None, None) => c.fill(0.0),
        }
    }

    fn stage_of_slack(&self, j: usize) -> usize {
        self.row_stage[self.slack_row[j]]
    }

    /// Solves the QP around `lin` with right-hand sides `b` and initial step
    /// `dx0`; the solution is in `x, u, s`.
    pub fn solve(&mut self, rows: &Rows, lin: &Linearization, b: &DVector<f64>, dx0: &DVector<f64>) -> IpmStatus {
        let m = rows.len();
        let tol = self.settings.tolerance;
        // Start: the linearization point (x_0 = dx0), t = max(b - C z, 1), lambda = 1.
        self.x.fill(0.0);
        self.x.column_mut(0).copy_from(dx0);
        self.u.fill(0.0);
        self.s.fill(0.0);
        self.nu_mult.fill(0.0);
        self.apply_c(rows, lin, false);
        for r in 0..m {
            self.t[r] = (b[r] - self.cz[r]).max(1.0);
            self.lam[r] = 1.0;
        }
        self.status = IpmStatus::MaxIterations;
        for it in 0..self.settings.max_iterations {
            self.iterations = it as u32;
            let (stat, rdyn, rprim) = self.residuals(rows, lin, b);
            let mu = if m > 0 { self.t.dot(&self.lam) / m as f64 } else { 0.0 };
            let scale = 1.0 + lin.q_x.amax().max(lin.r_u.amax());
            // Stationarity has a rounding floor of about eps * max(sigma) * |C|:
            // ask it for less than the complementarity.
            if stat < 1e3 * tol * scale && rdyn < tol && rprim < tol && mu < tol {
                self.status = IpmStatus::Solved;
                return self.status;
            }
            let almost = stat < 1e6 * tol * scale && rdyn < 1e3 * tol && rprim < 1e3 * tol && mu < 1e3 * tol;
            if it + 1 == self.settings.max_iterations {
                self.status = if almost { IpmStatus::AlmostSolved } else { IpmStatus::MaxIterations };
                return self.status;
            }
            if !(stat.is_finite() && rdyn.is_finite() && rprim.is_finite()) {
                self.status = IpmStatus::Failed;
                return self.status;
            }
            if m > 0 && self.lam.amax() > 1e14 {
                self.status = IpmStatus::Infeasible;
                return self.status;
            }
            for r in 0..m {
                self.sigma[r] = self.lam[r] / self.t[r];
            }
            if !self.factorize(rows, lin) {
                self.status = if almost { IpmStatus::AlmostSolved } else { IpmStatus::Failed };
                return self.status;
            }
            // Predictor (affine scaling): mu_t = 0.
            for r in 0..m {
                self.w[r] = self.sigma[r] * self.rp[r];
            }
            self.solve_lq(rows, lin);
            if m == 0 {
                self.take(1.0, 1.0);
                continue;
            }
            self.apply_c(rows, lin, true);
            self.row_directions(0.0, false, true);
            let a_aff = max_step(&self.t, &self.dt_aff).min(max_step(&self.lam, &self.dl_aff)).min(1.0);
            let mut mu_aff = 0.0;
            for r in 0..m {
                mu_aff += (self.t[r] + a_aff * self.dt_aff[r]) * (self.lam[r] + a_aff * self.dl_aff[r]);
            }
            mu_aff /= m as f64;
            let mu_t = (mu_aff / mu).powi(3).min(1.0) * mu;
            // Corrector.
            for r in 0..m {
                let corr = self.dt_aff[r] * self.dl_aff[r];
                self.w[r] = (mu_t - corr) / self.t[r] + self.sigma[r] * self.rp[r];
            }
            self.solve_lq(rows, lin);
            self.apply_c(rows, lin, true);
            self.row_directions(mu_t, true, false);
            // Separate primal and dual step lengths: the residuals are
            // recomputed from the iterate, so nothing assumes a common one.
            let alpha_p = (0.995 * max_step(&self.t, &self.dt)).min(1.0);
            let alpha_d = (0.995 * max_step(&self.lam, &self.dl)).min(1.0);
            self.take(alpha_p, alpha_d);
        }
        self.iterations = self.settings.max_iterations as u32;
        self.status
    }

    /// Takes the primal step `ap` along `(xp, up, sp, dt)` and the dual
    /// step `ad` along `(dnu, dl)`.
    fn take(&mut self, ap: f64, ad: f64) {
        self.x.zip_apply(&self.xp, |v, d| *v += ap * d);
        self.u.zip_apply(&self.up, |v, d| *v += ap * d);
        self.s.axpy(ap, &self.sp, 1.0);
        self.t.axpy(ap, &self.dt, 1.0);
        self.nu_mult.zip_apply(&self.dnu, |v, d| *v += ad * d);
        self.lam.axpy(ad, &self.dl, 1.0);
    }

    /// The multipliers of the rows.
    pub fn multipliers(&self) -> &DVector<f64> {
        &self.lam
    }
}

/// Largest `a` in (0, 1e12] with `v + a dv >= 0`.
fn max_step(v: &DVector<f64>, dv: &DVector<f64>) -> f64 {
    let mut a = 1e12f64;
    for (x, d) in v.iter().zip(dv.iter()) {
        if *d < 0.0 {
            a = a.min(-x / d);
        }
    }
    a
}

/// Solves `L L' X = B` in place for every column of `b`.
fn cholesky_solve_in_place(l: &DMatrix<f64>, b: &mut DMatrix<f64>) {
    for c in 0..b.ncols() {
        let mut col = b.column_mut(c);
        solve_lower_upper(l, col.as_mut_slice());
    }
}

fn cholesky_solve_vec_in_place(l: &DMatrix<f64>, b: &mut DVector<f64>) {
    solve_lower_upper(l, b.as_mut_slice());
}

