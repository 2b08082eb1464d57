//! The interior-point iterations: Mehrotra's predictor-corrector, and the
//! speculative steps with their active-set corrections, on the Newton
//! steps of `factor`.

use super::{Residuals, RiccatiIpm, StageDims, Start};
use crate::linalg::{copy_matrix, max_abs, max_product, step_to_boundary};
#[allow(unused_imports, reason = "the float methods of `libm`, used only without std")]
use crate::math::Float as _;
use crate::qp::{OcpQp, QpStatus};
use nalgebra::DVector;

impl<D: StageDims> RiccatiIpm<D> {
    /// The residuals at the current point: `g0 = H z + g + E' nu` (into
    /// `g0x, g0u, g0s`), the dynamics residuals `re`, the row residuals `rp`.
    /// Returns the infinity norms of stationarity (with `C' lambda`), of the
    /// dynamics and of the rows (see [`Residuals`] for `which`).
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    pub(super) fn residuals(&mut self, lin: &OcpQp, b: &DVector<f64>, which: Residuals) -> (f64, f64, f64) {
        let nx = D::NX;
        let primal = which != Residuals::Stationarity;
        if which == Residuals::AllAtZero {
            // The products by the (zero) iterate left out: the same values.
            self.re.as_mut_slice().copy_from_slice(lin.d.as_slice());
            self.g0x.as_mut_slice().copy_from_slice(lin.q_x.as_slice());
            self.g0u.as_mut_slice().copy_from_slice(lin.r_u.as_slice());
            self.cz.fill(0.0);
        } else {
            self.stage_residuals(lin, primal);
        }
        for j in 0..self.g0s.len() {
            self.g0s[j] = self.slack_l2[j] * self.s[j] + 0.5 * self.slack_l1[j];
        }
        let rp = if primal {
            if which == Residuals::All {
                self.apply_c();
            }
            for r in 0..self.rp.len() {
                self.rp[r] = self.cz[r] + self.t[r] - b[r];
            }
            max_abs(&self.rp)
        } else {
            0.0
        };
        // Stationarity with the rows: g0 + C' lambda (x_0 is not a variable).
        copy_matrix(&mut self.gx, &self.g0x);
        copy_matrix(&mut self.gu, &self.g0u);
        self.sp.copy_from_slice(&self.g0s);
        let (gx, gu) = (self.gx.as_mut_slice(), self.gu.as_mut_slice());
        for &(r, j) in &self.c.soft {
            self.sp[j] -= self.lam[r];
        }
        self.c.apply_tr(&self.lam, gx, gu);
        let first = if self.free_x0 { 0 } else { 1 };
        let stat = max_abs(&gx[first * nx..]).max(max_abs(gu)).max(max_abs(&self.sp));
        (stat, if primal { max_abs(self.re.as_slice()) } else { 0.0 }, rp)
    }

    /// The stage parts of the residuals at the iterate: `g0x`, `g0u` and,
    /// with `primal`, the dynamics residuals `re`.
    pub(super) fn stage_residuals(&mut self, lin: &OcpQp, primal: bool) {
        let (nx, nu, n) = (D::NX, D::NU, self.n);
        let (xs, us, nus) = (self.x.as_slice(), self.u.as_slice(), self.nu_mult.as_slice());
        for k in 0..n * primal as usize {
            let re = &mut self.re.as_mut_slice()[k * nx..(k + 1) * nx];
            let xk = &xs[k * nx..(k + 1) * nx];
            for ((r, d), xn) in re.iter_mut().zip(&lin.d.as_slice()[k * nx..(k + 1) * nx]).zip(&xs[(k + 1) * nx..(k + 2) * nx]) {
                *r = d - xn;
            }
            self.a_sp.stage(k).mul_vec_add(xk, re);
            self.b_sp.stage(k).mul_vec_add(&us[k * nu..(k + 1) * nu], re);
        }
        for k in 0..=n {
            let xk = &xs[k * nx..(k + 1) * nx];
            let gx = &mut self.g0x.as_mut_slice()[k * nx..(k + 1) * nx];
            gx.copy_from_slice(&lin.q_x.as_slice()[k * nx..(k + 1) * nx]);
            self.q_sp.stage(k).mul_vec_add(xk, gx);
            if k < n {
                let uk = &us[k * nu..(k + 1) * nu];
                let nuk = &nus[k * nx..(k + 1) * nx];
                self.s_sp.stage(k).mul_vec_add(uk, gx);
                self.a_sp.stage(k).tr_mul_vec_add(nuk, gx);
                let gu = &mut self.g0u.as_mut_slice()[k * nu..(k + 1) * nu];
                gu.copy_from_slice(&lin.r_u.as_slice()[k * nu..(k + 1) * nu]);
                self.r_sp.stage(k).mul_vec_add(uk, gu);
                self.s_sp.stage(k).tr_mul_vec_add(xk, gu);
                self.b_sp.stage(k).tr_mul_vec_add(nuk, gu);
            }
            if k > 0 {
                for (g, v) in gx.iter_mut().zip(&nus[(k - 1) * nx..k * nx]) {
                    *g -= v;
                }
            }
        }
    }

    /// The row parts of a Newton direction from `CΔz`: `dt = -r_p - C dz`,
    /// `dl = sigma (C dz + r_p) - lambda + (mu_t - corr) / t`.
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    pub(super) fn row_directions(&mut self, mu_t: f64, with_corr: bool, predictor: bool) {
        for r in 0..self.t.len() {
            let corr = if with_corr { self.dt_aff[r] * self.dl_aff[r] } else { 0.0 };
            let dt = -self.rp[r] - self.cz[r];
            let centring = if predictor { 0.0 } else { (mu_t - corr) * self.inv_t[r] };
            let dl = self.sigma[r] * (self.cz[r] + self.rp[r]) - self.lam[r] + centring;
            if predictor {
                self.dt_aff[r] = dt;
                self.dl_aff[r] = dl;
            } else {
                self.dt[r] = dt;
                self.dl[r] = dl;
            }
        }
    }

    /// The interior-point iterations from the start point in place
    /// (`factorized`: its Newton system is factorized already), at most
    /// `limit` of them, and one more per active-set correction of a
    /// speculative start.
    pub(super) fn iterate(&mut self, lin: &OcpQp, b: &DVector<f64>, mut factorized: bool, mut limit: usize) -> QpStatus {
        let m = self.t.len();
        let tol = self.settings.tolerance;
        self.status = QpStatus::MaxIterations;
        let mut short_steps = 0;
        let mut full_primal_step = false;
        let tuning = self.settings.tuning;
        let mut corrections = if self.start == Start::Speculative { tuning.speculative_corrections } else { 0 };
        let mut fewest_crossing = usize::MAX / 2;
        let comp_max_tol = if self.floorless { tol } else { tol.max(tuning.complementarity_floor) };
        // The scale of stationarity's tolerance, for this QP.
        let scale = 1.0 + max_abs(lin.q_x.as_slice()).max(max_abs(lin.r_u.as_slice()));
        // `limit` grows with the corrections.
        for it in 0.. {
            if it >= limit {
                break;
            }
            self.iterations = it as u32;
            // After a full primal step the rows' and the dynamics' residuals
            // are zero up to rounding (the Newton step satisfies both, and
            // its row slacks and states are built from them): only
            // stationarity is computed for the test, and all of them if it
            // fails and the iterations go on.
            let partial = self.start_norms.is_none() && full_primal_step;
            let (mut stat, mut rdyn, mut rprim) = match self.start_norms.take() {
                Some(norms) => norms,
                None if partial => self.residuals(lin, b, Residuals::Stationarity),
                None => self.residuals(lin, b, Residuals::All),
            };
            let mut mu = if m > 0 { crate::linalg::dot(&self.t, &self.lam) / m as f64 } else { 0.0 };
            // Stationarity has a rounding floor of about eps * max(sigma) * |C|:
            // at tight tolerances ask it for less than the rest, but never
            // for less than `stationarity_floor` relative.
            let stat_tol = (tuning.stationarity_relaxation * tol).min(tol.max(tuning.stationarity_floor)) * scale;
            // The largest complementarity too, not only the mean: single rows
            // near their corner can keep the solution far from the QP's.
            let mu_max = max_product(&self.t, &self.lam);
            let comp_ok = mu < tol && mu_max < comp_max_tol;
            let solved = |stat: f64, rdyn: f64, rprim: f64| stat < stat_tol && rdyn < tol && rprim < tol && comp_ok;
            if partial && !solved(stat, rdyn, rprim) {
                (stat, rdyn, rprim) = self.residuals(lin, b, Residuals::All);
            }
            if solved(stat, rdyn, rprim) {
                if !self.factored {
                    // Converged at the start point (an estimator's window
                    // whose data the last solution fits): the tangents of
                    // `tangent_into` and `gradient_tangent_into` still need
                    // this solve's factorization (without it the split MHE
                    // dropped its measurement).
                    self.factorize(true);
                }
                self.status = QpStatus::Solved;
                return self.status;
            }
            if corrections > 0 && full_primal_step && mu_max >= comp_max_tol {
                // A speculative step landed but left rows with both slack
                // and multiplier away from zero (a row near its corner,
                // whose products then fall slowly): guess them from where
                // they are, and take every residual anew.
                corrections -= 1;
                limit += 1;
                self.guess_active_set();
                (stat, rdyn, rprim) = self.residuals(lin, b, Residuals::All);
                mu = crate::linalg::dot(&self.t, &self.lam) / m.max(1) as f64;
            }
            let af = tuning.almost_factor;
            let almost = stat < af * stat_tol && rdyn < af * tol && rprim < af * tol && mu < af * tol;
            if it + 1 == limit || (almost && mu < tuning.stall_ratio * tol) {
                // Complementarity far below the tolerance with the residuals
                // still above it: they are at their rounding floor, and
                // further steps only drive the factors toward singularity.
                self.status = if almost { QpStatus::AlmostSolved } else { QpStatus::MaxIterations };
                return self.status;
            }
            if !(stat.is_finite() && rdyn.is_finite() && rprim.is_finite()) {
                self.status = QpStatus::Failed;
                return self.status;
            }
            if m > 0 && max_abs(&self.lam) > tuning.divergence {
                self.status = QpStatus::Infeasible;
                return self.status;
            }
            // Almost converged, a factor that fails is rounding's (the
            // products at their floor): a shift would only prolong that.
            if !factorized && !self.refactorize(!almost) {
                self.status = if almost { QpStatus::AlmostSolved } else { QpStatus::Failed };
                return self.status;
            }
            factorized = false;
            if self.start == Start::Speculative && m > 0 {
                if let Some(full) = self.speculative_iteration(mu, &mut corrections, &mut limit, &mut fewest_crossing) {
                    full_primal_step = full;
                    continue;
                }
            }
            let (alpha_p, alpha_d) = self.mehrotra_step(mu);
            full_primal_step = alpha_p == 1.0;
            if self.start == Start::Speculative && alpha_p.min(alpha_d) < tuning.speculative_least_step {
                // A boundary cut the step: the active set moved.
                self.iterations = it as u32 + 1;
                self.status = QpStatus::MaxIterations;
                return self.status;
            }
            short_steps = if alpha_p.min(alpha_d) < tuning.warm_start_short_step { short_steps + 1 } else { 0 };
            if self.start != Start::Cold && short_steps >= tuning.warm_start_patience {
                // Stalled: `solve` starts over cold.
                self.iterations = it as u32 + 1;
                self.status = QpStatus::MaxIterations;
                return self.status;
            }
        }
        self.iterations = limit as u32;
        self.status
    }

    /// `sigma = lambda / t` and `1 / t` for the iterate, then the
    /// factorization of its Newton system (shifted where `may_shift` and
    /// needed, see [`RiccatiIpm::factorize`]); false if it failed.
    fn refactorize(&mut self, may_shift: bool) -> bool {
        // One division per row per iteration: the other row loops
        // multiply by 1 / t.
        for (((sg, it), l), t) in self.sigma.iter_mut().zip(&mut self.inv_t).zip(&self.lam).zip(&self.t) {
            *it = 1.0 / t;
            *sg = l * *it;
        }
        self.factorize(may_shift)
    }

    /// A speculative start's iteration: one Newton step toward the
    /// complementarity the start was made at, without a predictor. Where
    /// the active set stayed it lands inside and is taken (`Some(true)`:
    /// a full primal step). Where a boundary cuts it (the active set
    /// moved), the full step is taken all the same and the rows guessed
    /// anew from where it ends (`Some(false)`), while corrections are left
    /// and no step sends more than twice as many rows across their bounds
    /// as the fewest one did; else nothing is taken (`None`) and the
    /// predictor-corrector starts from the same point (one solve lost).
    fn speculative_iteration(&mut self, mu: f64, corrections: &mut usize, limit: &mut usize, fewest_crossing: &mut usize) -> Option<bool> {
        let tuning = self.settings.tuning;
        self.speculative_step();
        self.apply_c_step();
        self.row_directions(tuning.speculative_target, false, false);
        let tau = 1.0 - mu.min(tuning.speculative_boundary_gap);
        let alpha = tau * step_to_boundary(&self.t, &self.dt, tuning.step_cap).min(step_to_boundary(&self.lam, &self.dl, tuning.step_cap));
        if alpha >= 1.0 {
            self.take(1.0, 1.0);
            return Some(true);
        }
        // Guesses that diverge flip ever more rows; those that converge flip
        // fewer, or a few more at most (benches/NOTES.md).
        let crossing = if *corrections > 0 { self.rows_crossing() } else { usize::MAX };
        if crossing <= 2 * *fewest_crossing {
            *corrections -= 1;
            *limit += 1;
            *fewest_crossing = (*fewest_crossing).min(crossing);
            self.take(1.0, 1.0);
            self.guess_active_set();
            // Not a full step for the residuals' test: the guess moved the
            // slacks of the rows that crossed.
            return Some(false);
        }
        *corrections = 0;
        None
    }

    /// One Mehrotra predictor-corrector step, taken with separate primal
    /// and dual step lengths, which it returns (the residuals are
    /// recomputed from the iterate, so nothing assumes a common one).
    fn mehrotra_step(&mut self, mu: f64) -> (f64, f64) {
        let tuning = self.settings.tuning;
        let m = self.t.len();
        // Predictor (affine scaling): mu_t = 0.
        for ((w, sg), rp) in self.w.iter_mut().zip(&self.sigma).zip(&self.rp) {
            *w = sg * rp;
        }
        self.solve_lq();
        if m == 0 {
            self.take(1.0, 1.0);
            return (1.0, 1.0);
        }
        self.apply_c_step();
        self.row_directions(0.0, false, true);
        let a_aff = step_to_boundary(&self.t, &self.dt_aff, tuning.step_cap)
            .min(step_to_boundary(&self.lam, &self.dl_aff, tuning.step_cap))
            .min(1.0);
        let mu_aff = complementarity_after(&self.t, &self.dt_aff, &self.lam, &self.dl_aff, a_aff) / m as f64;
        let mu_t = (mu_aff / mu).powi(3).min(1.0) * mu;
        // Corrector.
        for r in 0..m {
            let corr = self.dt_aff[r] * self.dl_aff[r];
            self.w[r] = (mu_t - corr) * self.inv_t[r] + self.sigma[r] * self.rp[r];
        }
        self.solve_lq();
        self.apply_c_step();
        self.row_directions(mu_t, true, false);
        // Fraction to the boundary: 0.995 as usual; a speculative start goes
        // nearer (1 - mu), or its rows at the floor would cut every step to
        // 0.995 and no step would land on the solution.
        let tau =
            if self.start == Start::Speculative { 1.0 - mu.min(tuning.speculative_boundary_gap) } else { tuning.fraction_to_boundary };
        let alpha_p = (tau * step_to_boundary(&self.t, &self.dt, tuning.step_cap)).min(1.0);
        let alpha_d = (tau * step_to_boundary(&self.lam, &self.dl, tuning.step_cap)).min(1.0);
        self.take(alpha_p, alpha_d);
        (alpha_p, alpha_d)
    }

    /// Takes the primal step `ap` along `(xp, up, sp, dt)` and the dual
    /// step `ad` along `(dnu, dl)`.
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    pub(super) fn take(&mut self, ap: f64, ad: f64) {
        crate::linalg::axpy(ap, self.xp.as_slice(), self.x.as_mut_slice());
        crate::linalg::axpy(ap, self.up.as_slice(), self.u.as_mut_slice());
        crate::linalg::axpy(ap, &self.sp, &mut self.s);
        crate::linalg::axpy(ap, &self.dt, &mut self.t);
        crate::linalg::axpy(ad, self.dnu.as_slice(), self.nu_mult.as_mut_slice());
        crate::linalg::axpy(ad, &self.dl, &mut self.lam);
    }
}

/// `sum (t + a dt)(l + a dl)`, in eight lanes (a single running sum waits
/// 4 cycles per row).
fn complementarity_after(t: &[f64], dt: &[f64], l: &[f64], dl: &[f64], a: f64) -> f64 {
    let m = t.len();
    assert!(dt.len() == m && l.len() == m && dl.len() == m);
    let after = |r: usize| (t[r] + a * dt[r]) * (l[r] + a * dl[r]);
    let mut acc = [0.0f64; 8];
    let whole = m - m % 8;
    for c in (0..whole).step_by(8) {
        for (j, v) in acc.iter_mut().enumerate() {
            *v += after(c + j);
        }
    }
    acc.iter().sum::<f64>() + (whole..m).map(after).sum::<f64>()
}
