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
//!
//! The data layout is chosen for the iterations: the rows' coefficients are
//! gathered once per solve into one compressed-row matrix over each stage's
//! `(x_k, u_k)` (and flat entry lists for the passes over all rows), the
//! dynamics Jacobians by their nonzeros (their structural zeros are
//! skipped), and each stage's modified Hessian is assembled as dense
//! blocks `Q`, `S`, `R` in the buffers the recursion factors them in.
//! Every loop of an iteration is then over contiguous slices.
//!
//! In real-time iterations the solver starts from the previous step's
//! multipliers, shifted with the guess (see [`RiccatiSettings::warm_start`] and
//! [`IpmTuning`](crate::IpmTuning) for how it keeps a warm start robust), and
//! [`RiccatiIpm::prepare_qp`] factorizes the first Newton system before the
//! initial state arrives.

use alloc::vec::Vec;
mod factor;
#[cfg(test)]
mod interface_tests;
mod iterate;
mod row_matrix;
mod tangent;
#[cfg(test)]
mod tests;
mod warm_start;

use crate::linalg::{copy_matrix, dot, max_abs, sum_abs_products, StageMatrices, StageSparse};
use crate::model::OcpModel;
use crate::qp::step_measure::{soft_row_correction, SlackSides};
use crate::qp::{OcpQp, OcpQpSolver, QpStatus, RowKind, Rows, Tangents};
use crate::settings::RiccatiSettings;
use core::marker::PhantomData;
use nalgebra::{DMatrix, DVector};
use row_matrix::{RowLayout, RowMatrix, StageTerms};
pub(crate) use warm_start::shift_map;

/// The stage sizes a [`RiccatiIpm`] is compiled for. They are constants,
/// not fields, so that the recursion's small dense kernels (Cholesky
/// factors, triangular solves, `P - Y'Y`) unroll for them: with sizes
/// known only at run time their loop overhead dwarfs the arithmetic of
/// small stages. Every model is one.
pub trait StageDims {
    /// States per stage.
    const NX: usize;
    /// Controls per stage.
    const NU: usize;
}

impl<M: OcpModel> StageDims for M {
    const NX: usize = M::NX;
    const NU: usize = M::NU;
}

/// What [`RiccatiIpm::prepare_qp`] left for the next solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Prepared {
    /// Nothing: the solve gathers the coefficients and sets its start.
    Nothing,
    /// The coefficients gathered and the start point set for `x_0 = 0`
    /// (some row sees `x_0`, so the Newton system waits for it).
    Gathered,
    /// Also the start point's Newton system factorized. With a fixed
    /// `x_0`, `norms` are the start point's residual norms for `x_0 = 0`
    /// without the terms `x_0` enters (stationarity, dynamics, rows); and
    /// for a speculative start, `presolved`: the first Newton step's
    /// gradient (`gx`, `gu`, `slack_omega`) and its vector pass for stages
    /// `N..1` are made, none of which `x_0` enters, and the solve adds
    /// `S_0' dx0` and runs stage 0 and the forward sweep
    /// ([`RiccatiIpm::speculative_step`]).
    Factorized { norms: Option<(f64, f64, f64)>, presolved: bool },
}

/// How a solve's start point is taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Start {
    /// From the last solve, nearly as it ended: converges in a step or two
    /// where the active set stays, else gives way to [`Start::Warm`].
    Speculative,
    /// From the last solve, moved away from the boundary
    /// ([`WARM_START_FLOOR`], [`WARM_START_CENTRALITY`]).
    Warm,
    /// From all ones.
    Cold,
}

/// Which residuals [`RiccatiIpm::residuals`] computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Residuals {
    /// All of them, at the iterate.
    All,
    /// Stationarity's alone (the others are given as 0): after a full
    /// primal step, which leaves them zero up to rounding.
    Stationarity,
    /// All of them at the zero iterate (the preparation's start point,
    /// before `x_0` is known), without the products by it.
    AllAtZero,
}

/// The solver: every buffer for one problem's dimensions and rows, for
/// the stage sizes of `D`.
pub struct RiccatiIpm<D: StageDims> {
    dims: PhantomData<D>,
    n: usize,
    /// The initial state is a variable (estimation).
    free_x0: bool,
    /// Cholesky factor of `P_0` when the initial state is free, and the
    /// reciprocals of its diagonal.
    chol0: DMatrix<f64>,
    chol0_inv: DVector<f64>,
    settings: RiccatiSettings,
    /// The largest complementarity is held to the tolerance itself, not
    /// to [`IpmTuning::complementarity_floor`](crate::IpmTuning::complementarity_floor)
    /// (see [`OcpQpSolver::set_floorless`]).
    floorless: bool,
    c: RowMatrix,
    /// Per stage, the rows as the assembly adds them (see [`StageTerms`]).
    stage_terms: StageTerms,
    /// Per slack, the weight of its constraint's row in the modified
    /// Hessian (the Schur complement of the slack), from the factorization.
    slack_weight: Vec<f64>,
    /// The upper (`g - s <= hi`) and lower (`-g - s <= -lo`) rows each slack
    /// relaxes, and its own `-s <= 0` row.
    slack_upper: Vec<Option<usize>>,
    slack_lower: Vec<Option<usize>>,
    slack_row: Vec<usize>,
    /// The row whose coefficients are the constraint's `g` (times `slack_ref_sign`).
    slack_ref: Vec<usize>,
    slack_ref_sign: Vec<f64>,
    slack_l1: Vec<f64>,
    slack_l2: Vec<f64>,
    /// Per slack, its rows, for the step measure.
    slack_sides: Vec<SlackSides>,
    // Iterates: the step z = (x, u, s) with x_0 fixed, the row slacks t and multipliers lambda.
    /// The solution's state step, one column per stage.
    pub x: DMatrix<f64>,
    /// The solution's control step, one column per stage.
    pub u: DMatrix<f64>,
    /// The soft constraints' slacks.
    pub s: Vec<f64>,
    t: Vec<f64>,
    lam: Vec<f64>,
    // The LQ solution of one Newton step.
    xp: DMatrix<f64>,
    up: DMatrix<f64>,
    sp: Vec<f64>,
    // Directions of the predictor.
    dt_aff: Vec<f64>,
    dl_aff: Vec<f64>,
    dt: Vec<f64>,
    dl: Vec<f64>,
    cz: Vec<f64>,
    sigma: Vec<f64>,
    /// Per row, `1 / t`, with `sigma`.
    inv_t: Vec<f64>,
    /// Per row, the right-hand side term `(mu_t - corr) / t + sigma r_p` of the Newton step.
    w: Vec<f64>,
    /// Per row, `C z + t - b`.
    rp: Vec<f64>,
    /// Multipliers of the dynamics `A x_k + B u_k + d_k - x_{k+1} = 0`, and their step.
    nu_mult: DMatrix<f64>,
    dnu: DMatrix<f64>,
    /// Dynamics residuals.
    re: DMatrix<f64>,
    /// `H z + g + E' nu` (stationarity without the rows), per stage, and per slack.
    g0x: DMatrix<f64>,
    g0u: DMatrix<f64>,
    g0s: Vec<f64>,
    /// The dynamics Jacobians without their zeros, per stage.
    a_sp: StageSparse,
    b_sp: StageSparse,
    /// The Gauss-Newton blocks `Q_k` (`0..=N`), `S_k`, `R_k` without their
    /// zeros, for the residuals (in S1 `Q` and `R` are diagonal, `S` zero).
    q_sp: StageSparse,
    s_sp: StageSparse,
    r_sp: StageSparse,
    gx: DMatrix<f64>,
    gu: DMatrix<f64>,
    // The Riccati recursion: P_k, p_k, the Cholesky factor L_k of
    // R + B'PB, Y_k' = (S + A'PB) L_k^-T (`nx x nu`), and the last vector
    // pass's `r_k = L_k^-1 (g_u + B'h)` (the feedforward is `-L_k^-T r_k`).
    p: StageMatrices,
    pv: DMatrix<f64>,
    chol: StageMatrices,
    /// The reciprocals of each `L_k`'s diagonal, one column per stage.
    chol_inv: DMatrix<f64>,
    ylt: StageMatrices,
    kff: DMatrix<f64>,
    /// Per slack, from the factorization: `1 / D` and `(a - b) / D` of
    /// its elimination (see `factorize`), for the two passes of each solve.
    slack_inv_d: Vec<f64>,
    slack_amb_d: Vec<f64>,
    /// Per slack: `g_s = g0_s - w_u - w_l - w_s`.
    slack_omega: Vec<f64>,
    /// `P_{k+1} A_k`, `P_{k+1} B_k` and their transposes `A'P`, `B'P`.
    pa: DMatrix<f64>,
    pb: DMatrix<f64>,
    apt: DMatrix<f64>,
    bpt: DMatrix<f64>,
    h: DVector<f64>,
    ru: DVector<f64>,
    /// The hard rows other than the control bounds, with their stages,
    /// which a tangent step must meet (the controls are clipped into their
    /// bounds after it).
    checked_rows: Vec<(usize, usize)>,
    /// Per row, the row one stage later in the same place (itself where the
    /// stages differ): the warm start shifts the multipliers by it, as the
    /// RTI solver shifts its guess.
    shift_src: Vec<usize>,
    /// Some row has an entry on `x_0` (a free initial state): the start
    /// point needs `dx0`, so `prepare` cannot factorize ahead.
    rows_see_x0: bool,
    /// What `prepare` left for the next solve.
    prepared: Prepared,
    /// The norms the first iteration takes instead of computing them.
    start_norms: Option<(f64, f64, f64)>,
    /// This solve's first speculative step was made in `prepare` but for
    /// stage 0 (see [`Prepared::Factorized`]).
    presolved: bool,
    /// Stage 0's control part of the stationarity gradient at the prepared
    /// start point, for `solve` to add `S_0' dx0` to (`gu` holds the
    /// presolved step's gradient by then).
    prepared_stat_u0: DVector<f64>,
    /// The Riccati factors hold a complete factorization of this solve's
    /// Newton system (the last one the iterations made).
    factored: bool,
    /// The last shift that made a Newton system factorizable (see
    /// [`RiccatiIpm::factorize`]); decays by a third at every one that
    /// needs none.
    newton_shift: f64,
    /// How the current start point was taken.
    start: Start,
    /// The shifted multipliers a warm start began from, before its floor
    /// and centrality: for the ordinary warm start if a speculative one
    /// does not converge, and for a solve that takes the start again at
    /// its own `x_0`.
    lam_saved: Vec<f64>,
    /// The last solve's speculative start did not converge.
    speculation_failed: bool,
    /// Iterations of the last solve.
    pub iterations: u32,
    /// How the last solve ended.
    pub status: QpStatus,
}

impl<D: StageDims> RiccatiIpm<D> {
    /// A solver for `n` stages of `D::NX` states and `D::NU` controls with
    /// the given row catalog and per-row sparsity (`Rows::nonzeros`).
    pub fn new(n: usize, rows: &Rows, row_nz: Vec<Vec<usize>>, settings: RiccatiSettings, free_x0: bool) -> Self {
        let (nx, nu) = (D::NX, D::NU);
        let (m, ns) = (rows.len(), rows.slacks.len());
        let RowLayout { c, stage_terms, slack_upper, slack_lower, slack_row, slack_ref, slack_ref_sign, rows_see_x0 } =
            RowLayout::new(rows, row_nz, n, (nx, nu));
        let shift_src = shift_map(rows, n);
        let checked_rows = (0..m)
            .filter_map(|r| match rows.rows[r].kind {
                _ if rows.rows[r].slack.is_some() => None,
                RowKind::State { k, .. } | RowKind::Path { k, .. } => Some((r, k)),
                RowKind::Terminal { .. } => Some((r, n)),
                RowKind::Control { .. } | RowKind::Slack { .. } => None,
            })
            .collect();
        RiccatiIpm {
            dims: PhantomData,
            n,
            free_x0,
            chol0: DMatrix::zeros(nx, nx),
            chol0_inv: DVector::zeros(nx),
            settings,
            floorless: false,
            c,
            stage_terms,
            slack_weight: vec![0.0; ns],
            slack_upper,
            slack_lower,
            slack_row,
            slack_ref,
            slack_ref_sign,
            slack_l1: rows.slacks.iter().map(|s| s.penalty.l1).collect(),
            slack_l2: rows.slacks.iter().map(|s| s.quadratic_weight()).collect(),
            slack_sides: rows.slack_sides(),
            x: DMatrix::zeros(nx, n + 1),
            u: DMatrix::zeros(nu, n),
            s: vec![0.0; ns],
            t: vec![0.0; m],
            lam: vec![0.0; m],
            xp: DMatrix::zeros(nx, n + 1),
            up: DMatrix::zeros(nu, n),
            sp: vec![0.0; ns],
            dt_aff: vec![0.0; m],
            dl_aff: vec![0.0; m],
            dt: vec![0.0; m],
            dl: vec![0.0; m],
            cz: vec![0.0; m],
            sigma: vec![0.0; m],
            inv_t: vec![0.0; m],
            w: vec![0.0; m],
            rp: vec![0.0; m],
            nu_mult: DMatrix::zeros(nx, n),
            dnu: DMatrix::zeros(nx, n),
            re: DMatrix::zeros(nx, n),
            g0x: DMatrix::zeros(nx, n + 1),
            g0u: DMatrix::zeros(nu, n),
            g0s: vec![0.0; ns],
            a_sp: StageSparse::new((nx, nx), n),
            b_sp: StageSparse::new((nx, nu), n),
            q_sp: StageSparse::new((nx, nx), n + 1),
            s_sp: StageSparse::new((nx, nu), n),
            r_sp: StageSparse::new((nu, nu), n),
            gx: DMatrix::zeros(nx, n + 1),
            gu: DMatrix::zeros(nu, n),
            p: StageMatrices::zeros((nx, nx), n + 1),
            pv: DMatrix::zeros(nx, n + 1),
            chol: StageMatrices::zeros((nu, nu), n),
            chol_inv: DMatrix::zeros(nu, n),
            ylt: StageMatrices::zeros((nx, nu), n),
            kff: DMatrix::zeros(nu, n),
            slack_inv_d: vec![0.0; ns],
            slack_amb_d: vec![0.0; ns],
            slack_omega: vec![0.0; ns],
            pa: DMatrix::zeros(nx, nx),
            pb: DMatrix::zeros(nx, nu),
            apt: DMatrix::zeros(nx, nx),
            bpt: DMatrix::zeros(nu, nx),
            h: DVector::zeros(nx),
            ru: DVector::zeros(nu),
            checked_rows,
            shift_src,
            rows_see_x0,
            prepared: Prepared::Nothing,
            start_norms: None,
            presolved: false,
            prepared_stat_u0: DVector::zeros(nu),
            factored: false,
            newton_shift: 0.0,
            start: Start::Cold,
            lam_saved: vec![0.0; m],
            speculation_failed: false,
            iterations: 0,
            status: QpStatus::Failed,
        }
    }

    /// Everything of a solve that does not need the initial state, for the
    /// RTI preparation phase: takes the coefficients of `lin`, sets the
    /// starting point (warm or cold) and factorizes its Newton system.
    /// [`RiccatiIpm::solve_qp`] (with the same `lin` and `b`) then starts from
    /// that factorization when no row depends on the initial state (the
    /// fixed `x_0` of MPC: the rows of stage 0 are on `u_0` alone);
    /// otherwise it keeps the gathered coefficients, and the start point too
    /// when its initial step is zero (an estimator's free `x_0`).
    ///
    /// Returns false, with the warm start as it was, if a coefficient it
    /// takes from `lin` (a stage block's or a row's) is not finite; a
    /// [`RiccatiIpm::solve_qp`] then needs a new `prepare`.
    fn prepare_qp(&mut self, lin: &OcpQp, b: &DVector<f64>) -> bool {
        self.prepared = Prepared::Nothing;
        if !self.gather(lin) {
            return false;
        }
        self.x.as_mut_slice().fill(0.0);
        self.start_point(b, self.first_start());
        if self.rows_see_x0 || !self.factorize(true) {
            self.prepared = Prepared::Gathered;
            return true;
        }
        let (mut norms, mut presolved) = (None, false);
        if !self.free_x0 && self.n > 0 {
            // The start point's residuals too: the feedback then adds what
            // x_0 changes in them (see `solve`) instead of computing them.
            let (nx, nu) = (D::NX, D::NU);
            let (_, _, rprim) = self.residuals(lin, b, Residuals::AllAtZero);
            let stat = max_abs(&self.gx.as_slice()[nx..]).max(max_abs(&self.gu.as_slice()[nu..])).max(max_abs(&self.sp));
            norms = Some((stat, max_abs(&self.re.as_slice()[nx..]), rprim));
            self.prepared_stat_u0.as_mut_slice().copy_from_slice(&self.gu.as_slice()[..nu]);
            if self.start == Start::Speculative && !self.t.is_empty() {
                // The speculative step's work that x_0 does not enter (its
                // gradient, the vector pass above stage 0) moves here from
                // the feedback.
                self.speculative_rhs();
                self.lq_gradient();
                self.backward_pass(1, self.n);
                presolved = true;
            }
        }
        self.prepared = Prepared::Factorized { norms, presolved };
        true
    }

    /// Takes the coefficients of `lin`; false if one it takes is not
    /// finite: a stage block's (`A`, `B`, `Q`, `S`, `R`) or a row's, which
    /// this checks for the caller (see
    /// [`OcpQp::vectors_are_finite`]).
    fn gather(&mut self, lin: &OcpQp) -> bool {
        let (nx, nu) = (D::NX, D::NU);
        let mut finite = self.c.gather(lin, nx);
        for k in 0..self.n {
            finite &= self.a_sp.gather_sized(k, lin.a.slice(k), (nx, nx));
            finite &= self.b_sp.gather_sized(k, lin.b.slice(k), (nx, nu));
            finite &= self.s_sp.gather_sized(k, lin.s_xu.slice(k), (nx, nu));
            finite &= self.r_sp.gather_sized(k, lin.r_uu.slice(k), (nu, nu));
        }
        for k in 0..=self.n {
            finite &= self.q_sp.gather_sized(k, lin.q_xx.slice(k), (nx, nx));
        }
        finite
    }

    /// Solves the QP around `lin` with right-hand sides `b` and initial step
    /// `dx0`; the solution is in `x, u, s`. After [`RiccatiIpm::prepare_qp`]
    /// with the same `lin` and `b`, its first factorization is reused.
    fn solve_qp(&mut self, lin: &OcpQp, b: &DVector<f64>, dx0: &[f64]) -> QpStatus {
        let prepared = core::mem::replace(&mut self.prepared, Prepared::Nothing);
        let mut factorized = matches!(prepared, Prepared::Factorized { .. });
        let gathered = !matches!(prepared, Prepared::Nothing);
        self.factored &= factorized;
        if !gathered && !self.gather(lin) {
            self.status = QpStatus::Failed;
            return self.status;
        }
        // Start: the linearization point (x_0 = dx0). `prepare` took the
        // start point at x_0 = 0, which holds for an estimator's free x_0.
        self.x.as_mut_slice().fill(0.0);
        self.x.column_mut(0).copy_from_slice(dx0);
        let start_is_set = factorized || (gathered && dx0.iter().all(|&v| v == 0.0));
        if !start_is_set {
            if gathered && self.start != Start::Cold {
                // `prepare` took this start at x_0 = 0 and lifted the
                // multipliers it began from: begin from them again.
                self.lam.copy_from_slice(&self.lam_saved);
            }
            self.start_point(b, self.first_start());
        }
        let (norms, presolved) = match prepared {
            Prepared::Factorized { norms, presolved } => (norms, presolved),
            _ => (None, false),
        };
        self.presolved = presolved && norms.is_some();
        self.start_norms = norms.map(|(stat, rdyn, rprim)| {
            // At the start point only stage 0 sees x_0 (u, the slacks and
            // the dynamics multipliers are zero, no row is on x_0): its
            // dynamics residual moves by A_0 dx0, its gradients by Q_0 dx0
            // and S_0' dx0; the state's is not in the stationarity norm.
            let (nx, nu) = (D::NX, D::NU);
            let dx = dx0;
            self.a_sp.stage(0).mul_vec_add(dx, &mut self.re.as_mut_slice()[..nx]);
            self.q_sp.stage(0).mul_vec_add(dx, &mut self.g0x.as_mut_slice()[..nx]);
            self.s_sp.stage(0).tr_mul_vec_add(dx, &mut self.g0u.as_mut_slice()[..nu]);
            let stat_u0 = self.prepared_stat_u0.as_mut_slice();
            self.s_sp.stage(0).tr_mul_vec_add(dx, stat_u0);
            (stat.max(max_abs(stat_u0)), rdyn.max(max_abs(&self.re.as_slice()[..nx])), rprim)
        });
        let mut done = 0;
        self.speculation_failed = false;
        if self.start == Start::Speculative {
            let status = self.iterate(lin, b, factorized, self.settings.tuning.speculative_steps + 1);
            self.presolved = false;
            if status == QpStatus::Solved {
                return status;
            }
            self.speculation_failed = true;
            // The active set moved: the ordinary warm start from the same
            // shifted multipliers.
            done = self.iterations;
            factorized = false;
            self.lam.copy_from_slice(&self.lam_saved);
            self.restart(b, dx0, Start::Warm);
        }
        let status = self.iterate(lin, b, factorized, self.settings.max_iterations);
        self.iterations += done;
        if self.start != Start::Cold && !matches!(status, QpStatus::Solved | QpStatus::AlmostSolved) {
            // A warm start can leave the iterates where they stall; the
            // cold start is the robust one. The iterations count all.
            let first = self.iterations;
            self.status = QpStatus::Failed;
            self.restart(b, dx0, Start::Cold);
            let status = self.iterate(lin, b, false, self.settings.max_iterations);
            self.iterations += first;
            return status;
        }
        status
    }

    /// Back to the linearization point (`x_0 = dx0`) with a new start.
    fn restart(&mut self, b: &DVector<f64>, dx0: &[f64], start: Start) {
        self.x.as_mut_slice().fill(0.0);
        self.x.column_mut(0).copy_from_slice(dx0);
        self.start_point(b, start);
    }
}

impl<D: StageDims> OcpQpSolver for RiccatiIpm<D> {
    fn prepare(&mut self, qp: &OcpQp) -> bool {
        self.prepare_qp(qp, &qp.rhs)
    }

    fn solve(&mut self, qp: &OcpQp, dx0: &[f64]) -> QpStatus {
        let status = self.solve_qp(qp, &qp.rhs, dx0);
        let finite = self.x.iter().chain(self.u.iter()).all(|v| v.is_finite());
        if status.is_usable() && !finite {
            QpStatus::Failed
        } else {
            status
        }
    }

    fn iterations(&self) -> u32 {
        self.iterations
    }

    fn step_into(&self, _qp: &OcpQp, _dx0: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>) {
        copy_matrix(dx, &self.x);
        copy_matrix(du, &self.u);
    }

    fn kkt_and_slack(&self, qp: &OcpQp) -> (f64, f64) {
        // On slices: nalgebra's matrix `dot` and iterators go entry by entry.
        let mut g = dot(qp.q_x.as_slice(), self.x.as_slice()) + dot(qp.r_u.as_slice(), self.u.as_slice());
        for (j, l1) in self.slack_l1.iter().enumerate() {
            g += 0.5 * l1 * self.s[j];
        }
        let rhs = qp.rhs.as_slice();
        let (to_g, to_rows) = soft_row_correction(&self.slack_sides, (&self.slack_l1, &self.slack_l2), (rhs, &self.lam), &self.s);
        // The dynamics' rows too, as the sparse matrix form counts them
        // (`|nu_k' d_k|`): a step that closes large defects is not small
        // where the cost is flat at the guess.
        let defects = sum_abs_products(self.nu_mult.as_slice(), qp.d.as_slice());
        let kkt = (g + to_g).abs() + sum_abs_products(&self.lam, rhs) + defects + to_rows;
        (kkt, self.s.iter().fold(0.0f64, |m, &s| m.max(s)))
    }

    fn row_multipliers(&self) -> &[f64] {
        &self.lam
    }

    fn multiplier_bound(&self) -> f64 {
        max_abs(&self.lam).max(max_abs(self.nu_mult.as_slice()))
    }

    fn tolerance(&self) -> f64 {
        self.settings.tolerance
    }

    fn set_tolerance(&mut self, tol: f64) {
        self.settings.tolerance = tol;
    }

    fn set_floorless(&mut self, floorless: bool) {
        self.floorless = floorless;
    }

    fn shift_warm_start(&mut self) {
        self.shift_multipliers();
    }

    fn forget_warm_start(&mut self) {
        // A start follows the last solve only where it was usable.
        self.status = QpStatus::Failed;
    }

    fn size(&self) -> (usize, usize) {
        let (nx, nu, n) = (D::NX, D::NU, self.n);
        ((n + 1) * nx + n * nu + self.s.len(), (n + 1) * nx + self.t.len())
    }

    fn tangents(&mut self) -> Option<&mut dyn Tangents> {
        Some(self)
    }
}
