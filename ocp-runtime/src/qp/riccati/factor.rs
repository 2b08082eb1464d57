//! The Newton step's linear algebra: the modified Hessian assembled per
//! stage with the soft rows' slacks eliminated, the Riccati factorization,
//! and the vector passes (backward recursion, forward sweep) that solve the
//! step's LQ problem on it.

use super::row_matrix::StageBlocks;
use super::{RiccatiIpm, StageDims};
use crate::linalg::{
    add_to_diagonal, axpy, cholesky_inv_sized, copy_matrix, gemv_add, gemv_t_add, solve_lower_sized, solve_lower_t_sized,
    solve_right_lower_t_sized, symmetrize, syrk_sub_sized, transpose_sized, SparseCols,
};

/// The first shift [`RiccatiIpm::factorize`] tries on a Newton system
/// whose factorization fails, and the largest: past it the QP is taken to
/// be unbounded where the iterates are.
const FIRST_NEWTON_SHIFT: f64 = 1e-6;
const LARGEST_NEWTON_SHIFT: f64 = 1e10;

impl<D: StageDims> RiccatiIpm<D> {
    /// The Riccati factorization of the Newton system for the current
    /// `sigma`. Where a factor is not positive definite (an exact Hessian
    /// convex only on the active rows, at iterates not yet on them), the
    /// system's Hessian blocks are shifted by the smallest `delta I` tried,
    /// starting from a third of the last shift that worked, as IPOPT
    /// corrects the inertia of its Newton systems: the step is then damped,
    /// but the residuals, and so the solution, stay the QP's. Returns false
    /// where no shift up to [`LARGEST_NEWTON_SHIFT`] works, or where one
    /// is needed and `may_shift` is false.
    pub(super) fn factorize(&mut self, may_shift: bool) -> bool {
        if self.factorize_shifted(0.0) {
            self.newton_shift /= 3.0;
            return true;
        }
        if !may_shift {
            return false;
        }
        let mut shift = if self.newton_shift > 0.0 { self.newton_shift / 3.0 } else { FIRST_NEWTON_SHIFT };
        while shift <= LARGEST_NEWTON_SHIFT {
            if self.factorize_shifted(shift) {
                self.newton_shift = shift;
                return true;
            }
            shift *= 10.0;
        }
        false
    }

    /// The modified Hessian blocks for the current `sigma` (from the gathered
    /// stage blocks), with the slacks eliminated and `shift` added to their
    /// diagonals, then the Riccati factorization. Returns false if a factor
    /// is not positive definite.
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    fn factorize_shifted(&mut self, shift: f64) -> bool {
        let (nx, nu, n) = (D::NX, D::NU, self.n);
        for k in 0..=n {
            // The blocks straight into the recursion's buffers (no copy of
            // the stage Hessian in between), from their gathered nonzeros:
            // stores alone, where copies of the dense blocks loaded them too
            // (S1's Q and R are diagonal, its S zero).
            let q = self.p.slice_mut(k);
            self.q_sp.stage(k).scatter_sized(q, (nx, nx));
            let (s, r): (&mut [f64], &mut [f64]) = if k < n {
                let (s, r) = (self.ylt.slice_mut(k), self.chol.slice_mut(k));
                self.s_sp.stage(k).scatter_sized(s, (nx, nu));
                self.r_sp.stage(k).scatter_sized(r, (nu, nu));
                (s, r)
            } else {
                (&mut [], &mut [])
            };
            let terms = &self.stage_terms;
            // Soft rows with their slack eliminated: for the constraint row
            // `g' y` with upper multiplier ratio a and lower b, the Schur
            // complement `sum sigma c c' - v v' / D` equals
            // `((a + b)(l2 + sigma_s) + 4 a b) / D  g g'`, a form without the
            // cancellation of the former once a or b is huge.
            for &j in terms.slacks.stage(k) {
                let (a, b) = slack_pair(&self.slack_upper, &self.slack_lower, j, &self.sigma);
                let base = self.slack_l2[j] + self.sigma[self.slack_row[j]];
                let inv_d = 1.0 / (base + a + b);
                self.slack_inv_d[j] = inv_d;
                self.slack_amb_d[j] = (a - b) * inv_d;
                self.slack_weight[j] = ((a + b) * base + 4.0 * a * b) * inv_d;
            }
            let val = &self.c.val;
            for d in terms.plain_q.stage(k) {
                d.add(&self.sigma, val, q);
            }
            for d in terms.plain_r.stage(k) {
                d.add(&self.sigma, val, r);
            }
            let hs = &mut StageBlocks { q, s, r };
            for &row in terms.plain_outer.stage(k) {
                self.c.add_outer(row, self.sigma[row], hs, (nx, nu));
            }
            for &j in terms.slack_outer.stage(k) {
                self.c.add_outer(self.slack_ref[j], self.slack_weight[j], hs, (nx, nu));
            }
            for d in terms.slack_q.stage(k) {
                d.add(&self.slack_weight, val, hs.q);
            }
            for d in terms.slack_r.stage(k) {
                d.add(&self.slack_weight, val, hs.r);
            }
            if shift > 0.0 {
                add_to_diagonal(hs.q, nx, shift);
                if k < n {
                    add_to_diagonal(hs.r, nu, shift);
                }
            }
        }

        self.factored = self.riccati();
        self.factored
    }

    /// The Riccati factorization of the modified blocks (in `p`, `ylt`,
    /// `chol`, see [`StageBlocks`]); false if a factor is not positive definite.
    #[inline(never)]
    pub(super) fn riccati(&mut self) -> bool {
        let (nx, nu, n) = (D::NX, D::NU, self.n);
        // Riccati: P_N = Q_N; for k = N-1..0: L L' = R + B'PB,
        // Y' = (S + A'PB) L^-T, P_k = Q + A'PA - Y'Y. The gain
        // K = -L^-T Y is never formed: the forward sweep applies it.
        // The products by A' and B' from the left go through the
        // transposes A'P = (PA)', B'P = (PB)': then every product is a
        // dense matrix times A or B, column by column in registers, where
        // a sparse transpose times a dense matrix strides through both (a
        // quarter of the recursion's time).
        for k in (0..n).rev() {
            let (pk, pn) = self.p.stage_and_next_mut(k);
            let (a, b) = (self.a_sp.stage(k), self.b_sp.stage(k));
            b.left_mul_into(pn, nx, self.pb.as_mut_slice());
            a.left_mul_into(pn, nx, self.pa.as_mut_slice());
            transpose_sized(self.pb.as_slice(), (nx, nu), self.bpt.as_mut_slice());
            transpose_sized(self.pa.as_slice(), (nx, nx), self.apt.as_mut_slice());
            let re = self.chol.slice_mut(k);
            b.left_mul_add(self.bpt.as_slice(), nu, re);
            let inv_diag = &mut self.chol_inv.as_mut_slice()[k * nu..(k + 1) * nu];
            if !cholesky_inv_sized(re, nu, inv_diag) {
                return false;
            }
            let yt = self.ylt.slice_mut(k);
            b.left_mul_add(self.apt.as_slice(), nx, yt);
            // Y' L' = Se': column c of Y' from the columns before it.
            solve_right_lower_t_sized(yt, re, inv_diag, nx, nu);
            if k > 0 || self.free_x0 {
                a.left_mul_add(self.apt.as_slice(), nx, pk);
                // `bpt` is free again: scratch for the long-column path.
                syrk_sub_sized(pk, yt, nx, nu, self.bpt.as_mut_slice());
                // A'PA is symmetric only up to rounding: average the pairs.
                symmetrize(pk, nx);
            }
        }
        if self.free_x0 {
            self.chol0.as_mut_slice().copy_from_slice(self.p.slice(0));
            if !cholesky_inv_sized(self.chol0.as_mut_slice(), nx, self.chol0_inv.as_mut_slice()) {
                return false;
            }
        }
        true
    }

    /// The Newton step as an LQ problem in `(dx, du)`: gradient
    /// `g0 + C' w` with the slacks eliminated, Riccati vector pass with the
    /// dynamics residuals as defects, forward sweep from `dx_0 = 0`. The step
    /// goes into `xp, up, sp`, the multiplier step into `dnu`.
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    pub(super) fn solve_lq(&mut self) {
        self.lq_gradient();
        self.vector_pass();
    }

    /// The gradient of the Newton step's LQ problem, `g0 + C' w` with the
    /// slacks eliminated, into `gx, gu` (and `slack_omega`). Consumes `w`
    /// (every solve sets it anew).
    pub(super) fn lq_gradient(&mut self) {
        // Slacks: g_s = g0_s - w_u - w_l - w_s; the y gradient gains
        // (a - b) g g_s / D, which is C' w with that added to the
        // multiplier of the slack's defining row (its coefficients are
        // sign * g): one pass over the rows instead of a second one over
        // each soft row's entries.
        for j in 0..self.slack_omega.len() {
            let (wu, wl) = slack_pair(&self.slack_upper, &self.slack_lower, j, &self.w);
            let gs = self.g0s[j] - wu - wl - self.w[self.slack_row[j]];
            self.slack_omega[j] = gs;
            self.w[self.slack_ref[j]] += self.slack_amb_d[j] * gs * self.slack_ref_sign[j];
        }
        copy_matrix(&mut self.gx, &self.g0x);
        copy_matrix(&mut self.gu, &self.g0u);
        let (gx, gu) = (self.gx.as_mut_slice(), self.gu.as_mut_slice());
        self.c.apply_tr(&self.w, gx, gu);
    }

    /// The Riccati vector pass and forward sweep for the gradient in
    /// `gx, gu` and the slack data of `solve_lq`.
    #[inline(never)]
    pub(super) fn vector_pass(&mut self) {
        self.backward_pass(0, self.n);
        self.forward_pass();
    }

    /// The vector pass over stages `from - 1` down to `to` (`from = N`: from
    /// the terminal stage; else `p_from` is in place from an earlier pass).
    pub(super) fn backward_pass(&mut self, to: usize, from: usize) {
        let (nx, nu, n) = (D::NX, D::NU, self.n);
        // Vector pass: h = p_{k+1} + P_{k+1} d_k, r = L^-1 (g_u + B'h)
        // (kept in `kff`: the feedforward is -L^-T r), p_k = g_x + A'h - Y'r.
        if from == n {
            self.pv.column_mut(n).copy_from(&self.gx.column(n));
        }
        for k in (to..from).rev() {
            // `P d` first, then `p`: the recursion's chain (from `p_{k+1}`)
            // is then one addition here, not the whole product.
            let h = &mut self.h.as_mut_slice()[..nx];
            h.fill(0.0);
            gemv_add(self.p.slice(k + 1), nx, &self.re.as_slice()[k * nx..(k + 1) * nx], h);
            axpy(1.0, &self.pv.as_slice()[(k + 1) * nx..(k + 2) * nx], h);
            let ru = self.ru.as_mut_slice();
            ru.copy_from_slice(&self.gu.as_slice()[k * nu..(k + 1) * nu]);
            self.b_sp.stage(k).tr_mul_vec_add(h, ru);
            solve_lower_sized(self.chol.slice(k), &self.chol_inv.as_slice()[k * nu..(k + 1) * nu], nu, ru);
            self.kff.as_mut_slice()[k * nu..(k + 1) * nu].copy_from_slice(ru);
            if k > 0 || self.free_x0 {
                let pvk = &mut self.pv.as_mut_slice()[k * nx..(k + 1) * nx];
                pvk.copy_from_slice(&self.gx.as_slice()[k * nx..(k + 1) * nx]);
                self.a_sp.stage(k).tr_mul_vec_add(h, pvk);
                // -Y'r: r is no longer needed after it, so it is negated in place.
                for v in ru.iter_mut() {
                    *v = -*v;
                }
                gemv_add(self.ylt.slice(k), nx, ru, pvk);
            }
        }
    }

    /// The forward sweep after a whole vector pass, and the multiplier
    /// steps (the slacks' steps come with the rows' products, in
    /// [`RiccatiIpm::apply_c_step`]).
    pub(super) fn forward_pass(&mut self) {
        let (nx, nu, n) = (D::NX, D::NU, self.n);
        // Forward sweep, and the multiplier step dnu_k = P_{k+1} dx_{k+1} + p_{k+1}.
        {
            let x0 = &mut self.xp.as_mut_slice()[..nx];
            if self.free_x0 {
                // The free initial state minimizes 1/2 dx' P_0 dx + p_0' dx.
                for (v, p) in x0.iter_mut().zip(&self.pv.as_slice()[..nx]) {
                    *v = -p;
                }
                solve_lower_sized(self.chol0.as_slice(), self.chol0_inv.as_slice(), nx, x0);
                solve_lower_t_sized(self.chol0.as_slice(), self.chol0_inv.as_slice(), nx, x0);
            } else {
                x0.fill(0.0);
            }
        }
        for k in 0..n {
            let (xs, us) = (self.xp.as_mut_slice(), self.up.as_mut_slice());
            let (before, after) = xs.split_at_mut((k + 1) * nx);
            let xk = &before[k * nx..];
            let xn = &mut after[..nx];
            let uk = &mut us[k * nu..(k + 1) * nu];
            let stage = SweepStage {
                chol: self.chol.slice(k),
                chol_inv: &self.chol_inv.as_slice()[k * nu..(k + 1) * nu],
                ylt: self.ylt.slice(k),
                a: self.a_sp.stage(k),
                b: self.b_sp.stage(k),
            };
            let (r, d) = (&self.kff.as_slice()[k * nu..(k + 1) * nu], &self.re.as_slice()[k * nx..(k + 1) * nx]);
            stage.step((nx, nu), xk, Some((r, d)), uk, xn);
            let dn = &mut self.dnu.as_mut_slice()[k * nx..(k + 1) * nx];
            dn.copy_from_slice(&self.pv.as_slice()[(k + 1) * nx..(k + 2) * nx]);
            gemv_add(self.p.slice(k + 1), nx, xn, dn);
        }
    }

    /// `C z - s` for the iterate, into `cz`.
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    pub(super) fn apply_c(&mut self) {
        self.c.apply(self.x.as_slice(), self.u.as_slice(), &self.s, &mut self.cz);
    }

    /// The rest of the Newton step after the forward sweep: the slacks'
    /// steps `ds = ((a - b) g' dy - g_s) / D` into `sp`, and the rows'
    /// `C dz - ds` into `cz`. `g' dy` is the product of the slack's
    /// defining row (coefficients `sign * g`), so both come from one pass
    /// over the rows (a dot per slack was a sixth of the forward sweep).
    #[inline(never)]
    pub(super) fn apply_c_step(&mut self) {
        self.c.apply_without_slacks(self.xp.as_slice(), self.up.as_slice(), &mut self.cz);
        for j in 0..self.sp.len() {
            let gy = self.slack_ref_sign[j] * self.cz[self.slack_ref[j]];
            self.sp[j] = self.slack_amb_d[j] * gy - self.slack_omega[j] * self.slack_inv_d[j];
        }
        self.c.subtract_slacks(&self.sp, &mut self.cz);
    }
}

/// One stage of the Riccati recursion's factors, for a forward sweep.
pub(super) struct SweepStage<'a> {
    pub(super) chol: &'a [f64],
    pub(super) chol_inv: &'a [f64],
    pub(super) ylt: &'a [f64],
    pub(super) a: SparseCols<'a>,
    pub(super) b: SparseCols<'a>,
}

impl SweepStage<'_> {
    /// `u_k = -L^-T (r_k + Y x_k)` (the feedforward and the gain in one back
    /// substitution) and `x_{k+1} = d_k + A x_k + B u_k`, with `(r_k, d_k)`
    /// zero for `None` (a tangent: no gradient, no defect). Inlined, for
    /// the solver's constant sizes `(nx, nu)`.
    #[inline(always)]
    pub(super) fn step(&self, (nx, nu): (usize, usize), xk: &[f64], feedforward: Option<(&[f64], &[f64])>, uk: &mut [f64], xn: &mut [f64]) {
        match feedforward {
            Some((r, d)) => {
                uk.copy_from_slice(r);
                xn.copy_from_slice(d);
            }
            None => {
                uk.fill(0.0);
                xn.fill(0.0);
            }
        }
        gemv_t_add(self.ylt, nx, xk, uk);
        solve_lower_t_sized(self.chol, self.chol_inv, nu, uk);
        uk.iter_mut().for_each(|v| *v = -*v);
        self.a.mul_vec_add(xk, xn);
        self.b.mul_vec_add(uk, xn);
    }
}

/// The values of `v` at the upper and lower soft rows of slack `j` (0 where absent).
#[inline]
pub(super) fn slack_pair(upper: &[Option<usize>], lower: &[Option<usize>], j: usize, v: &[f64]) -> (f64, f64) {
    (upper[j].map_or(0.0, |r| v[r]), lower[j].map_or(0.0, |r| v[r]))
}
