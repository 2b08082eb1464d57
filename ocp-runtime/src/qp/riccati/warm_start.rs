//! Warm starts: the start point (cold, warm from the shifted multipliers,
//! or speculative with the last active set kept), the speculative Newton
//! step, the active-set guesses of its corrections, and the shift of the
//! multipliers along with the guess.

use super::{RiccatiIpm, StageDims, Start};
#[allow(unused_imports, reason = "the float methods of `libm`, used only without std")]
use crate::math::Float as _;
use crate::qp::rows::Row;
use crate::qp::{QpStatus, RowKind, Rows};
use alloc::vec::Vec;
use nalgebra::DVector;

impl<D: StageDims> RiccatiIpm<D> {
    /// The start the next solve tries first: speculative after a usable
    /// solve with warm starts on, else cold.
    pub(super) fn first_start(&self) -> Start {
        let warm = self.settings.warm_start && matches!(self.status, QpStatus::Solved | QpStatus::AlmostSolved);
        // After a speculation that failed, the active set is likely moving
        // still: one ordinary warm start before the next speculation.
        if warm && !self.speculation_failed {
            Start::Speculative
        } else if warm {
            Start::Warm
        } else {
            Start::Cold
        }
    }

    /// The starting point for the primal point in `x` (`u`, `s` and the
    /// dynamics multipliers zero): row slacks `t = b - C z` and multipliers
    /// as the last usable solve left them (shifted by the caller), both at
    /// least the start's floor and with products at least its centrality
    /// ([`Start`]); or, cold, `t = max(b - C z, 1)` and `lambda = 1`. Sets
    /// `sigma` for them.
    pub(super) fn start_point(&mut self, b: &DVector<f64>, start: Start) {
        self.u.as_mut_slice().fill(0.0);
        self.s.fill(0.0);
        self.nu_mult.as_mut_slice().fill(0.0);
        // Every caller has set the states after x_0 to zero: `C z` is on
        // x_0 alone, and zero when no row sees it (MPC).
        debug_assert!(self.x.as_slice()[D::NX..].iter().all(|&v| v == 0.0));
        if self.rows_see_x0 {
            self.apply_c();
        } else {
            self.cz.fill(0.0);
        }
        self.start = start;
        if start != Start::Cold {
            self.lam_saved.copy_from_slice(&self.lam);
        }
        let (floor, centrality) = match start {
            Start::Speculative => (self.settings.tuning.speculative_floor, self.settings.tuning.speculative_centrality),
            Start::Warm => (self.settings.tuning.warm_start_floor, self.settings.tuning.warm_start_centrality),
            Start::Cold => (1.0, 0.0),
        };
        let cold = start == Start::Cold;
        let scaled = centrality > 0.0;
        let rows = self.t.iter_mut().zip(&mut self.lam).zip(&mut self.inv_t).zip(&mut self.sigma);
        for ((((t, l), it), sg), (b, cz)) in rows.zip(b.as_slice().iter().zip(&self.cz)) {
            let t0 = (b - cz).max(floor);
            let l0 = if cold { 1.0 } else { l.max(floor) };
            // Both scaled by the same factor where their product is below
            // the centrality: their ratio, which the previous solve's active
            // set shows in, is kept. `max(1)` makes the factor exactly 1
            // elsewhere, so the loop has no branch per row (which
            // mispredicted where many rows were scaled, and kept the loop
            // scalar); `scaled` is the same for every row.
            let f = if scaled { (centrality / (t0 * l0)).max(1.0).sqrt() } else { 1.0 };
            *t = t0 * f;
            *l = l0 * f;
            *it = 1.0 / *t;
            *sg = *l * *it;
        }
    }

    /// The right-hand side `w` of a speculative start's Newton step toward
    /// complementarity [`SPECULATIVE_TARGET`].
    pub(super) fn speculative_rhs(&mut self) {
        let target = self.settings.tuning.speculative_target;
        for (((w, sg), rp), it) in self.w.iter_mut().zip(&self.sigma).zip(&self.rp).zip(&self.inv_t) {
            *w = target * it + sg * rp;
        }
    }

    /// The speculative start's Newton step into `xp, up, sp, dnu`: from
    /// what `prepare` made of it when it did (`presolved`), else whole.
    pub(super) fn speculative_step(&mut self) {
        if core::mem::take(&mut self.presolved) {
            // x_0 enters the gradient only through S_0' dx0 (Q_0 dx0 is on
            // the state gradient of stage 0, which a fixed x_0 does not
            // use), and the defect of stage 0 (A_0 dx0, added by `solve`).
            let nu = D::NU;
            let dx0 = &self.x.as_slice()[..D::NX];
            self.s_sp.stage(0).tr_mul_vec_add(dx0, &mut self.gu.as_mut_slice()[..nu]);
            self.backward_pass(0, 1);
            self.forward_pass();
        } else {
            self.speculative_rhs();
            self.solve_lq();
        }
    }

    /// The rows whose slack or multiplier the full step along `dt, dl`
    /// takes below zero.
    pub(super) fn rows_crossing(&self) -> usize {
        let rows = self.t.iter().zip(&self.dt).zip(self.lam.iter().zip(&self.dl));
        rows.filter(|((t, dt), (l, dl))| (*t + *dt < 0.0) | (*l + *dl < 0.0)).count()
    }

    /// A primal-dual active-set guess from the rows' slacks and multipliers
    /// as they are (either may be negative after a full step): a row is
    /// active where its multiplier exceeds its slack (slack to
    /// [`SPECULATIVE_FLOOR`], multiplier at least [`CORRECTION_MULTIPLIER`]),
    /// else inactive (the reverse, [`CORRECTION_SLACK`]). The next
    /// speculative step solves the QP with that active set as equalities;
    /// where the guess holds it lands on the solution.
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    pub(super) fn guess_active_set(&mut self) {
        let tuning = self.settings.tuning;
        let floor = tuning.speculative_floor;
        let rows = self.t.iter_mut().zip(&mut self.lam).zip(&mut self.inv_t).zip(&mut self.sigma);
        for (((t, l), it), sg) in rows {
            let active = *l > *t;
            *t = if active { floor } else { t.max(tuning.correction_slack) };
            *l = if active { l.max(tuning.correction_multiplier) } else { floor };
            *it = 1.0 / *t;
            *sg = *l * *it;
        }
    }

    /// Moves the multipliers one stage forward, as the RTI solver's shift
    /// moves its guess, for the next warm start.
    pub(super) fn shift_multipliers(&mut self) {
        self.dl.copy_from_slice(&self.lam);
        for (l, &src) in self.lam.iter_mut().zip(&self.shift_src) {
            *l = self.dl[src];
        }
    }
}

/// Per row, the same row one stage later where stages `k` and `k + 1` have
/// the same rows (as every stage between the first and the last does);
/// slack rows follow their constraint's row. Other rows map to themselves.
#[allow(clippy::needless_range_loop, reason = "`r` indexes both the rows and the source map")]
pub(crate) fn shift_map(rows: &Rows, n: usize) -> Vec<usize> {
    let m = rows.len();
    let mut src: Vec<usize> = (0..m).collect();
    let same = |a: &Row, b: &Row| {
        let kind = |r: &Row| match r.kind {
            RowKind::Control { i, .. } => (0, i),
            RowKind::State { i, .. } => (1, i),
            RowKind::Path { i, .. } => (2, i),
            RowKind::Terminal { i } => (3, i),
            RowKind::Slack { .. } => (4, 0),
        };
        kind(a) == kind(b) && a.upper == b.upper && a.slack.is_some() == b.slack.is_some()
    };
    let mut slack_src: Vec<usize> = (0..rows.slacks.len()).collect();
    for k in 0..n {
        let (a0, a1) = (rows.stage_start[k], rows.stage_start[k + 1]);
        let (b0, b1) = (rows.stage_start[k + 1], rows.stage_start[k + 2]);
        if a1 - a0 != b1 - b0 || (0..a1 - a0).any(|p| !same(&rows.rows[a0 + p], &rows.rows[b0 + p])) {
            continue;
        }
        for p in 0..a1 - a0 {
            src[a0 + p] = b0 + p;
            if let (Some(j), Some(jn)) = (rows.rows[a0 + p].slack, rows.rows[b0 + p].slack) {
                slack_src[j] = jn;
            }
        }
    }
    for r in 0..m {
        if let RowKind::Slack { j } = rows.rows[r].kind {
            let jn = slack_src[j];
            if let Some(rn) = rows.rows.iter().position(|row| matches!(row.kind, RowKind::Slack { j } if j == jn)) {
                src[r] = rn;
            }
        }
    }
    src
}
