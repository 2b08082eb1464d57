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
//! multipliers, shifted with the guess (see [`IpmSettings::warm_start`] and
//! the constants below for how it keeps a warm start robust), and
//! [`RiccatiIpm::prepare`] factorizes the first Newton system before the
//! initial state arrives.

use crate::linalg::{
    axpy, cholesky_inv_sized, copy_matrix, gemv_add, gemv_t_add, max_abs, max_product, solve_lower_sized,
    solve_lower_t_sized, solve_right_lower_t_sized, step_to_boundary, symmetrize, syrk_sub_sized, transpose_sized,
    SparseCols,
};
use crate::model::OcpModel;
use crate::rti::{Linearization, Row, RowKind, Rows};
use nalgebra::{DMatrix, DVector};
use std::marker::PhantomData;

/// The stage sizes a [`RiccatiIpm`] is compiled for. They are constants,
/// not fields, so that the recursion's small dense kernels (Cholesky
/// factors, triangular solves, `P - Y'Y`) unroll for them: the MHE's
/// 4-state stages took 10 times the instructions of their multiply-adds
/// with sizes known only at run time. Every model is one.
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

/// Settings of the interior-point iterations.
#[derive(Clone, Copy, Debug)]
pub struct IpmSettings {
    /// Iteration bound.
    pub max_iterations: usize,
    /// Tolerance on residuals and on the mean complementarity.
    pub tolerance: f64,
    /// Start from the last solve's multipliers (shifted by
    /// [`RiccatiIpm::shift_multipliers`]) instead of all ones, after a
    /// usable solve; slacks and multipliers are kept at least
    /// [`WARM_START_FLOOR`] from the boundary, and their products at least
    /// [`WARM_START_CENTRALITY`].
    pub warm_start: bool,
}

impl Default for IpmSettings {
    fn default() -> Self {
        IpmSettings { max_iterations: 60, tolerance: 1e-11, warm_start: false }
    }
}

/// How far from zero a warm start keeps every row slack and multiplier: an
/// interior point needs room to move, and a multiplier at 0 could not grow
/// back in a few iterations. Chosen on S1 (`latency`): 1e-3 took median 3
/// iterations at tolerance 1e-6, 1 took 4, a cold start 12.
pub const WARM_START_FLOOR: f64 = 1e-3;

/// The least complementarity `t_r lambda_r` of a row in a warm start: a row
/// much closer to its corner than the others blocks the first steps (S1:
/// the primal residual fell 0.18 -> 0.14 in four iterations). Chosen on S1
/// and S2 (`latency`): 1e-2 cut the iterations of a run by 15%, the 99th
/// percentile from 12 to 9 (S2: 11 to 7), and left the median at 3.
pub const WARM_START_CENTRALITY: f64 = 1e-2;

/// A warm-started solve whose steps are all shorter than
/// [`WARM_START_SHORT_STEP`] for [`WARM_START_PATIENCE`] iterations in a row
/// is abandoned for a cold start: on S1 with references through the other
/// robots a warm start crept along at 5% steps for 60 iterations (then 23
/// cold) where the cold start alone took 27. With this rule its worst step
/// took 33 and its 30 steps 287 iterations (cold: 388); the latency runs of
/// S1 and S2 are unchanged.
pub const WARM_START_PATIENCE: usize = 3;
/// See [`WARM_START_PATIENCE`].
pub const WARM_START_SHORT_STEP: f64 = 0.2;

/// A speculative start keeps the last solve's active set: its slacks and
/// multipliers go down to this floor (not to [`WARM_START_FLOOR`]), so
/// that where the active set did not move, the first Newton step lands on
/// the new solution. Chosen on S1 (`latency`, tolerance
/// 1e-6): floors 1e-12 and 1e-10 both took median 1 iteration, 1e-8
/// median 2, 1e-6 as many as the ordinary warm start.
pub const SPECULATIVE_FLOOR: f64 = 1e-10;
/// The least complementarity of a row in a speculative start: none. With
/// 1e-9 over half of S1's rows were scaled up to it, by factors near 1 (their
/// products sit near [`SPECULATIVE_TARGET`]); without, S1 took 607
/// iterations instead of 609, S2 1,155 instead of 1,170, and the start
/// point has no square root and one division per row instead of two (1e-12
/// to 1e-7 had made no difference on S1).
pub const SPECULATIVE_CENTRALITY: f64 = 0.0;
/// The complementarity a speculative start's first Newton step aims at,
/// with one solve instead of Mehrotra's two. Near the solution with the
/// active set kept, the step's products are this target plus a product of
/// a tiny and a finite change, so it lands inside at full length; the
/// affine-scaling step alone (target 0) never did on S1, its active rows'
/// slacks crossing zero. Chosen on S1 and S2 (`latency`): 1e-10 to 1e-7 took
/// 609-614 iterations on S1 (610 with Mehrotra's steps only) and 1,164-1,169
/// on S2 (1,148); the median feedback fell from 46.9 to 31.9 us on S1.
pub const SPECULATIVE_TARGET: f64 = 1e-9;
/// Newton steps a speculative start gets before the ordinary warm start
/// takes over. On S1 (before the two rules below) one converged in 308 of
/// 374 warm steps, two in 344; with two the run took 638 iterations (710
/// with one; 1,290 without the speculative start), and three added nothing.
pub const SPECULATIVE_STEPS: usize = 2;
/// A speculative step shorter than this gives way to the ordinary warm
/// start at once (once the corrections of [`SPECULATIVE_CORRECTIONS`] are
/// spent or refused). With it, and with one ordinary warm start after each
/// failed speculation, S1's run took 610 iterations instead of 638, S2's
/// 1,146 instead of 1,173, and the closed loop through the other robots of
/// `rti_reference` (its active set moves every step) 328 instead of 367,
/// against 325 without speculation.
pub const SPECULATIVE_LEAST_STEP: f64 = 0.9;
/// Primal-dual active-set corrections a speculative start gets before the
/// ordinary warm start takes over. Where a boundary cuts a speculative step
/// (the active set moved), the full step is taken instead and every row is
/// guessed anew for the next one (`guess_active_set`: active where its
/// multiplier exceeds its slack). That costs a factorization and one solve
/// per guess, against two solves for an interior-point iteration, and it
/// starts from a guess near the solution, where the ordinary warm start
/// backs away from it. The guesses stop where one sends more than twice as
/// many rows across their bounds as the fewest before it (they diverge
/// there), and the warm start takes over from the shifted multipliers.
/// Chosen on S1 and S2 (`latency`): without, S1's
/// steps took up to 12 iterations after the first (607 in all; 21 steps
/// over 300 us), S2's up to 13 (1,155; 64 steps); with 8, S1's took 7 at
/// most (474) and S2's 5 (907), the closed loops the same (6 and 12 gave
/// the same counts; 3 to 5 left some steps to the warm start after their
/// corrections). The loop through the other robots of `rti_reference`
/// took 268 iterations instead of 328, its worst step 37 instead of 34
/// (the guesses diverge there, and the warm start then stalls and starts
/// cold, as it did before).
pub const SPECULATIVE_CORRECTIONS: usize = 8;
/// A row a correction guesses active keeps its slack at
/// [`SPECULATIVE_FLOOR`] and its multiplier at least this, so that its
/// `lambda / t` makes it an equality in the next step; one guessed
/// inactive, the reverse with [`CORRECTION_SLACK`]. 1e-4 to 1e-1 for
/// either changed S1's iterations by 3% at most.
pub const CORRECTION_MULTIPLIER: f64 = 1e-3;
/// See [`CORRECTION_MULTIPLIER`].
pub const CORRECTION_SLACK: f64 = 1e-3;

/// How a solve's start point is taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Start {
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
enum Residuals {
    /// All of them, at the iterate.
    All,
    /// Stationarity's alone (the others are given as 0): after a full
    /// primal step, which leaves them zero up to rounding.
    Stationarity,
    /// All of them at the zero iterate (the preparation's start point,
    /// before `x_0` is known), without the products by it.
    AllAtZero,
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

/// Where a row's coefficients come from.
#[derive(Clone, Copy, Debug)]
enum Source {
    /// A bound: coefficient 1 on one variable.
    Unit,
    /// Path constraint `i` of stage `k`.
    Path { k: usize, i: usize },
    /// Terminal constraint `i`.
    Terminal { i: usize },
    /// A slack's own row `-s <= 0`: no stage variable.
    Nothing,
}

/// Stage sizes up to which [`RowMatrix::add_outer`] expands a row into
/// dense vectors in registers.
const DENSE_ROW: usize = 16;

/// The rows `C` over the stage variables, in compressed rows. Row `r` has
/// its entries `ptr[r]..ptr[r + 1]`, those on `x_k` first (up to `mid[r]`),
/// each with its column in `(x_k, u_k)` and its value, the row's sign (`-1`
/// for a lower side) included; the flat lists hold each entry's offset into
/// the column-major storage of `x` (`nx x (N + 1)`) or `u` (`nu x N`). A
/// row's slack enters as `-s_j` (`soft`).
struct RowMatrix {
    /// Every entry on an `x`, then every entry on a `u`, as flat lists of
    /// (row, storage offset, value), for the passes over all rows at once.
    flat_x: Flat,
    flat_u: Flat,
    /// The rows with a slack, and the slack.
    soft: Vec<(usize, usize)>,
    ptr: Vec<usize>,
    mid: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    sign: Vec<f64>,
    source: Vec<Source>,
    /// The rows whose coefficients change with the linearization (path and
    /// terminal constraints, except those the macro found linear with
    /// constant coefficients); a bound's or a slack's never change, so after
    /// the first gather only these are taken (most of S1's rows are bounds).
    varying_rows: Vec<usize>,
    gathered_once: bool,
    /// Storage lengths of `x` and `u`, which the offsets index.
    x_len: usize,
    u_len: usize,
}

/// Entries of the rows as flat lists (see [`RowMatrix`]).
#[derive(Default)]
struct Flat {
    row: Vec<usize>,
    off: Vec<usize>,
    /// Index into `RowMatrix::val`, for the gather.
    entry: Vec<usize>,
    /// The places of this list whose row is a varying one.
    varying: Vec<usize>,
    val: Vec<f64>,
}

impl Flat {
    /// `out[row] += val * z[off]` over the entries.
    #[inline]
    fn mul_add(&self, z: &[f64], out: &mut [f64]) {
        for ((&r, &o), &v) in self.row.iter().zip(&self.off).zip(&self.val) {
            // SAFETY: `RiccatiIpm::new` checks rows below the row count (the
            // length of every per-row buffer) and offsets below the storage
            // length of `x` or `u`, the only slices passed here.
            unsafe { *out.get_unchecked_mut(r) += v * z.get_unchecked(o) };
        }
    }

    /// `g[off] += w[row] * val` over the entries.
    #[inline]
    fn tr_mul_add(&self, w: &[f64], g: &mut [f64]) {
        for ((&r, &o), &v) in self.row.iter().zip(&self.off).zip(&self.val) {
            // SAFETY: as in `mul_add`.
            unsafe { *g.get_unchecked_mut(o) += v * w.get_unchecked(r) };
        }
    }
}

impl RowMatrix {
    /// `cz = C z - s` over every row.
    fn apply(&self, xs: &[f64], us: &[f64], s: &[f64], cz: &mut [f64]) {
        self.apply_without_slacks(xs, us, cz);
        self.subtract_slacks(s, cz);
    }

    /// `cz = C z` over every row, the slacks apart.
    fn apply_without_slacks(&self, xs: &[f64], us: &[f64], cz: &mut [f64]) {
        assert!(cz.len() == self.sign.len() && xs.len() >= self.x_len && us.len() >= self.u_len);
        cz.fill(0.0);
        self.flat_x.mul_add(xs, cz);
        self.flat_u.mul_add(us, cz);
    }

    /// `cz -= s` on the soft rows.
    fn subtract_slacks(&self, s: &[f64], cz: &mut [f64]) {
        for &(r, j) in &self.soft {
            cz[r] -= s[j];
        }
    }

    /// `g += C' w` over every row (the slack parts apart).
    fn apply_tr(&self, w: &[f64], gx: &mut [f64], gu: &mut [f64]) {
        assert!(w.len() == self.sign.len() && gx.len() >= self.x_len && gu.len() >= self.u_len);
        self.flat_x.tr_mul_add(w, gx);
        self.flat_u.tr_mul_add(w, gu);
    }

    /// `H += alpha C_r' C_r` on a stage's blocks `Q`, `S`, `R` (the block
    /// below `S` is not kept: the Riccati recursion does not read it).
    #[inline(always)]
    fn add_outer(&self, r: usize, alpha: f64, h: &mut StageBlocks, (nx, nu): (usize, usize)) {
        let (a, m, e) = (self.ptr[r], self.mid[r], self.ptr[r + 1]);
        let (cx, vx) = (&self.col[a..m], &self.val[a..m]);
        let (cu, vu) = (&self.col[m..e], &self.val[m..e]);
        if nx <= DENSE_ROW && nu <= DENSE_ROW {
            // The row's parts as dense vectors: each column of a block
            // gains a multiple of one, a vector operation, where entry by
            // entry it took a checked scalar update per pair (S1's distance
            // rows have 6 entries: 36 of them per row, a quarter of the
            // assembly). The zeros add nothing, so the sums are the same.
            let (mut gx, mut gu) = ([0.0; DENSE_ROW], [0.0; DENSE_ROW]);
            let (gx, gu) = (&mut gx[..nx], &mut gu[..nu]);
            for (&c, &v) in cx.iter().zip(vx) {
                gx[c] = v;
            }
            for (&c, &v) in cu.iter().zip(vu) {
                gu[c - nx] = v;
            }
            for (&c1, &v1) in cx.iter().zip(vx) {
                axpy(alpha * v1, gx, &mut h.q[c1 * nx..(c1 + 1) * nx]);
            }
            for (&c1, &v1) in cu.iter().zip(vu) {
                let (v1, c1) = (alpha * v1, c1 - nx);
                axpy(v1, gx, &mut h.s[c1 * nx..(c1 + 1) * nx]);
                axpy(v1, gu, &mut h.r[c1 * nu..(c1 + 1) * nu]);
            }
            return;
        }
        for (&c1, &v1) in cx.iter().zip(vx) {
            let v1 = alpha * v1;
            let qc = &mut h.q[c1 * nx..(c1 + 1) * nx];
            for (&c2, &v2) in cx.iter().zip(vx) {
                qc[c2] += v1 * v2;
            }
        }
        for (&c1, &v1) in cu.iter().zip(vu) {
            let (v1, c1) = (alpha * v1, c1 - nx);
            let sc = &mut h.s[c1 * nx..(c1 + 1) * nx];
            for (&c2, &v2) in cx.iter().zip(vx) {
                sc[c2] += v1 * v2;
            }
            let rc = &mut h.r[c1 * nu..(c1 + 1) * nu];
            for (&c2, &v2) in cu.iter().zip(vu) {
                rc[c2 - nx] += v1 * v2;
            }
        }
    }

    /// Takes the coefficients of the linearization.
    /// Returns whether the coefficients taken are finite (those kept from
    /// an earlier gather are).
    fn gather(&mut self, lin: &Linearization, nx: usize) -> bool {
        let mut finite = true;
        if !self.gathered_once {
            self.gathered_once = true;
            for r in 0..self.sign.len() {
                finite &= self.gather_row(lin, nx, r);
            }
            for flat in [&mut self.flat_x, &mut self.flat_u] {
                for (v, &e) in flat.val.iter_mut().zip(&flat.entry) {
                    *v = self.val[e];
                }
            }
            return finite;
        }
        for p in 0..self.varying_rows.len() {
            finite &= self.gather_row(lin, nx, self.varying_rows[p]);
        }
        for flat in [&mut self.flat_x, &mut self.flat_u] {
            for &p in &flat.varying {
                flat.val[p] = self.val[flat.entry[p]];
            }
        }
        finite
    }

    /// Takes the coefficients of row `r` from the linearization; whether
    /// they are finite.
    fn gather_row(&mut self, lin: &Linearization, nx: usize, r: usize) -> bool {
        let sg = self.sign[r];
        let entries = self.ptr[r]..self.ptr[r + 1];
        let (cols, vals) = (&self.col[entries.clone()], &mut self.val[entries]);
        // One match per row, not per entry (a path row has up to nx + nu).
        match self.source[r] {
            Source::Unit => vals.fill(sg),
            Source::Path { k, i } => {
                for (v, &j) in vals.iter_mut().zip(cols) {
                    *v = sg * if j < nx { lin.g_x[k][(i, j)] } else { lin.g_u[k][(i, j - nx)] };
                }
            }
            Source::Terminal { i } => {
                for (v, &j) in vals.iter_mut().zip(cols) {
                    *v = sg * lin.g_n_x[(i, j)];
                }
            }
            Source::Nothing => vals.fill(0.0),
        }
        crate::linalg::all_finite(vals)
    }
}

/// A stage's rows as [`RiccatiIpm::factorize`] adds them to its blocks:
/// a row with one entry (a bound, a bound written as a constraint) as one
/// term on the diagonal of `Q` or `R`, any other row as an outer product.
/// Each soft row enters once, with its slack eliminated. Most of S1's rows
/// have one entry, and an outer product's set-up per row (its entries'
/// ranges, checked) cost more than its one product.
#[derive(Clone, Default)]
struct StageTerms {
    /// Rows without a slack: one-entry rows onto `Q`, onto `R`, the others.
    plain_q: Vec<DiagonalTerm>,
    plain_r: Vec<DiagonalTerm>,
    plain_outer: Vec<usize>,
    /// The stage's slacks; their rows as above.
    slacks: Vec<usize>,
    slack_q: Vec<DiagonalTerm>,
    slack_r: Vec<DiagonalTerm>,
    slack_outer: Vec<usize>,
}

/// `block[offset] += w v^2`, with the weight `w` of row or slack `weight`
/// and `v` the row's entry `entry` (in [`RowMatrix::val`]).
#[derive(Clone, Copy)]
struct DiagonalTerm {
    weight: usize,
    entry: usize,
    offset: usize,
}

impl DiagonalTerm {
    #[inline(always)]
    fn add(&self, weights: &[f64], val: &[f64], block: &mut [f64]) {
        let v = val[self.entry];
        // As `RowMatrix::add_outer` rounds it: (w v) v.
        block[self.offset] += weights[self.weight] * v * v;
    }
}

/// A stage's blocks of the modified Hessian, each assembled in the buffer
/// the recursion then works on: `Q` in `P_k`, `S` in `Y_k'`, `R` in `L_k`
/// (the terminal stage has no `S`, `R`).
struct StageBlocks<'a> {
    q: &'a mut [f64],
    s: &'a mut [f64],
    r: &'a mut [f64],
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
    settings: IpmSettings,
    c: RowMatrix,
    /// Per stage, the rows as the assembly adds them (see [`StageTerms`]).
    stage_terms: Vec<StageTerms>,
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
    a_sp: Vec<SparseCols>,
    b_sp: Vec<SparseCols>,
    /// The Gauss-Newton blocks `Q_k` (`0..=N`), `S_k`, `R_k` without their
    /// zeros, for the residuals (in S1 `Q` and `R` are diagonal, `S` zero).
    q_sp: Vec<SparseCols>,
    s_sp: Vec<SparseCols>,
    r_sp: Vec<SparseCols>,
    gx: DMatrix<f64>,
    gu: DMatrix<f64>,
    // The Riccati recursion: P_k, p_k, the Cholesky factor L_k of
    // R + B'PB, Y_k' = (S + A'PB) L_k^-T (`nx x nu`), and the last vector
    // pass's `r_k = L_k^-1 (g_u + B'h)` (the feedforward is `-L_k^-T r_k`).
    p: Vec<DMatrix<f64>>,
    pv: DMatrix<f64>,
    chol: Vec<DMatrix<f64>>,
    /// The reciprocals of each `L_k`'s diagonal, one column per stage.
    chol_inv: DMatrix<f64>,
    ylt: Vec<DMatrix<f64>>,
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
    /// Per row, the row one stage later in the same place (itself where the
    /// stages differ): the warm start shifts the multipliers by it, as the
    /// RTI solver shifts its guess.
    shift_src: Vec<usize>,
    /// Some row has an entry on `x_0` (a free initial state): the start
    /// point needs `dx0`, so `prepare` cannot factorize ahead.
    rows_see_x0: bool,
    /// `prepare` left the factorization of the next solve's first iteration.
    prefactored: bool,
    /// With it, for a fixed `x_0`: the residual norms at the start point
    /// for `x_0 = 0` without the terms `x_0` enters (stage 0's dynamics
    /// residual and control gradient): stationarity, dynamics, rows.
    prepared_norms: Option<(f64, f64, f64)>,
    /// The norms the first iteration takes instead of computing them.
    start_norms: Option<(f64, f64, f64)>,
    /// With `prepared_norms`, for a speculative start: `prepare` made the
    /// first Newton step's gradient (`gx`, `gu`, `slack_omega`) and its
    /// vector pass for stages `N..1`, none of which `x_0` enters. The
    /// feedback adds `S_0' dx0` to `gu_0` and runs stage 0 and the forward
    /// sweep (see [`RiccatiIpm::speculative_step`]).
    presolved: bool,
    /// Stage 0's control part of the stationarity gradient at the prepared
    /// start point, for `solve` to add `S_0' dx0` to (`gu` holds the
    /// presolved step's gradient by then).
    prepared_stat_u0: DVector<f64>,
    /// `prepare` gathered the coefficients and set the start point for
    /// `x_0 = 0`.
    gathered: bool,
    /// The Riccati factors hold a complete factorization of this solve's
    /// Newton system (the last one the iterations made).
    factored: bool,
    /// How the current start point was taken.
    start: Start,
    /// The shifted multipliers a speculative start began from, for the
    /// ordinary warm start if it does not converge.
    lam_saved: Vec<f64>,
    /// The last solve's speculative start did not converge.
    speculation_failed: bool,
    /// Iterations of the last solve.
    pub iterations: u32,
    /// How the last solve ended.
    pub status: IpmStatus,
}

impl<D: StageDims> RiccatiIpm<D> {
    /// A solver for `n` stages of `D::NX` states and `D::NU` controls with
    /// the given row catalog and per-row sparsity (`Rows::nonzeros`).
    pub fn new(
        n: usize,
        rows: &Rows,
        row_nz: Vec<Vec<usize>>,
        settings: IpmSettings,
        free_x0: bool,
    ) -> Self {
        let (nx, nu) = (D::NX, D::NU);
        let m = rows.len();
        let ns = rows.slacks.len();
        let mut row_stage = vec![0; m];
        let mut slack_stage = vec![0; ns];
        let mut slack_upper = vec![None; ns];
        let mut slack_lower = vec![None; ns];
        let mut slack_row = vec![0; ns];
        let mut stage_plain_rows = vec![Vec::new(); n + 1];
        let mut stage_slacks: Vec<Vec<usize>> = vec![Vec::new(); n + 1];
        let mut source = vec![Source::Nothing; m];
        for (r, row) in rows.rows.iter().enumerate() {
            let k = match row.kind {
                RowKind::Control { k, .. } | RowKind::State { k, .. } => {
                    source[r] = Source::Unit;
                    k
                }
                RowKind::Path { k, i } => {
                    source[r] = Source::Path { k, i };
                    k
                }
                RowKind::Terminal { i } => {
                    source[r] = Source::Terminal { i };
                    n
                }
                RowKind::Slack { .. } => continue,
            };
            row_stage[r] = k;
            match row.slack {
                Some(j) => {
                    slack_stage[j] = k;
                    if row.upper {
                        slack_upper[j] = Some(r);
                    } else {
                        slack_lower[j] = Some(r);
                    }
                }
                None => stage_plain_rows[k].push(r),
            }
        }
        for (r, row) in rows.rows.iter().enumerate() {
            if let RowKind::Slack { j } = row.kind {
                row_stage[r] = slack_stage[j];
                slack_row[j] = r;
                stage_slacks[slack_stage[j]].push(j);
            }
        }
        // Compressed rows; a slack's defining row is its upper one if it has both.
        let (mut ptr, mut mid, mut col, mut off) = (vec![0], Vec::with_capacity(m), Vec::new(), Vec::new());
        for (r, nzs) in row_nz.iter().enumerate() {
            let k = row_stage[r];
            let mut sorted = nzs.clone();
            sorted.sort_unstable();
            let mut first_u = None;
            for &j in &sorted {
                if j >= nx && first_u.is_none() {
                    first_u = Some(col.len());
                }
                col.push(j);
                off.push(if j < nx { j + k * nx } else { j - nx + k * nu });
            }
            mid.push(first_u.unwrap_or(col.len()));
            ptr.push(col.len());
        }
        let slack_ref: Vec<usize> = (0..ns).map(|j| slack_upper[j].or(slack_lower[j]).unwrap_or(slack_row[j])).collect();
        // Row `r`'s term on the diagonal of Q (true) or R, if it has one entry.
        let diagonal = |r: usize, weight: usize| -> Option<(bool, DiagonalTerm)> {
            (ptr[r + 1] - ptr[r] == 1).then(|| {
                let (entry, c) = (ptr[r], col[ptr[r]]);
                let on_q = c < nx;
                let offset = if on_q { c + c * nx } else { (c - nx) * (nu + 1) };
                (on_q, DiagonalTerm { weight, entry, offset })
            })
        };
        let stage_terms = (0..=n)
            .map(|k| {
                let mut t = StageTerms { slacks: stage_slacks[k].clone(), ..StageTerms::default() };
                for &r in &stage_plain_rows[k] {
                    match diagonal(r, r) {
                        Some((true, d)) => t.plain_q.push(d),
                        Some((false, d)) => t.plain_r.push(d),
                        None => t.plain_outer.push(r),
                    }
                }
                for &j in &stage_slacks[k] {
                    match diagonal(slack_ref[j], j) {
                        Some((true, d)) => t.slack_q.push(d),
                        Some((false, d)) => t.slack_r.push(d),
                        None => t.slack_outer.push(j),
                    }
                }
                t
            })
            .collect();
        let slack_ref_sign = (0..ns).map(|j| if slack_upper[j].is_some() { 1.0 } else { -1.0 }).collect();
        // What the flat lists' products rely on to index without checks.
        for r in 0..m {
            assert!(mid[r] >= ptr[r] && mid[r] <= ptr[r + 1]);
            assert!(off[ptr[r]..mid[r]].iter().all(|&o| o < nx * (n + 1)));
            assert!(off[mid[r]..ptr[r + 1]].iter().all(|&o| o < nu * n));
        }
        let shift_src = shift_map(rows, n);
        let rows_see_x0 = (0..m).any(|r| off[ptr[r]..mid[r]].iter().any(|&o| o < nx));
        let nnz = col.len();
        // S1's soft bounds on the states are path constraints, but with
        // constant coefficients: 360 of its 480 path rows per preparation.
        let varies = |r: usize| !rows.rows[r].constant_coefficients;
        let varying_rows: Vec<usize> = (0..m).filter(|&r| varies(r)).collect();
        let (mut flat_x, mut flat_u) = (Flat::default(), Flat::default());
        for r in 0..m {
            for e in ptr[r]..ptr[r + 1] {
                let flat = if e < mid[r] { &mut flat_x } else { &mut flat_u };
                if varies(r) {
                    flat.varying.push(flat.row.len());
                }
                flat.row.push(r);
                flat.off.push(off[e]);
                flat.entry.push(e);
                flat.val.push(0.0);
            }
        }
        let soft = rows.rows.iter().enumerate().filter_map(|(r, row)| row.slack.map(|j| (r, j))).collect();
        let c = RowMatrix {
            flat_x,
            flat_u,
            soft,
            x_len: nx * (n + 1),
            u_len: nu * n,
            ptr,
            mid,
            col,
            val: vec![0.0; nnz],
            sign: rows.rows.iter().map(|row| if row.upper { 1.0 } else { -1.0 }).collect(),
            varying_rows,
            gathered_once: false,
            source,
        };
        let mats = |r: usize, c: usize, count: usize| (0..count).map(|_| DMatrix::zeros(r, c)).collect::<Vec<_>>();
        RiccatiIpm {
            dims: PhantomData,
            n,
            free_x0,
            chol0: DMatrix::zeros(nx, nx),
            chol0_inv: DVector::zeros(nx),
            settings,
            c,
            stage_terms,
            slack_weight: vec![0.0; ns],
            slack_upper,
            slack_lower,
            slack_row,
            slack_ref,
            slack_ref_sign,
            slack_l1: rows.slacks.iter().map(|s| s.penalty.l1).collect(),
            slack_l2: rows.slacks.iter().map(|s| s.penalty.l2.max(1e-8)).collect(),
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
            a_sp: (0..n).map(|_| SparseCols::new(nx, nx)).collect(),
            b_sp: (0..n).map(|_| SparseCols::new(nx, nu)).collect(),
            q_sp: (0..=n).map(|_| SparseCols::new(nx, nx)).collect(),
            s_sp: (0..n).map(|_| SparseCols::new(nx, nu)).collect(),
            r_sp: (0..n).map(|_| SparseCols::new(nu, nu)).collect(),
            gx: DMatrix::zeros(nx, n + 1),
            gu: DMatrix::zeros(nu, n),
            p: mats(nx, nx, n + 1),
            pv: DMatrix::zeros(nx, n + 1),
            chol: mats(nu, nu, n),
            chol_inv: DMatrix::zeros(nu, n),
            ylt: mats(nx, nu, n),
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
            shift_src,
            rows_see_x0,
            prefactored: false,
            prepared_norms: None,
            start_norms: None,
            presolved: false,
            prepared_stat_u0: DVector::zeros(nu),
            gathered: false,
            factored: false,
            start: Start::Cold,
            lam_saved: vec![0.0; m],
            speculation_failed: false,
            iterations: 0,
            status: IpmStatus::Failed,
        }
    }

    /// `C z - s` for the iterate, into `cz`.
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    fn apply_c(&mut self) {
        self.c.apply(self.x.as_slice(), self.u.as_slice(), &self.s, &mut self.cz);
    }

    /// The rest of the Newton step after the forward sweep: the slacks'
    /// steps `ds = ((a - b) g' dy - g_s) / D` into `sp`, and the rows'
    /// `C dz - ds` into `cz`. `g' dy` is the product of the slack's
    /// defining row (coefficients `sign * g`), so both come from one pass
    /// over the rows (a dot per slack was a sixth of the forward sweep).
    #[inline(never)]
    fn apply_c_step(&mut self) {
        self.c.apply_without_slacks(self.xp.as_slice(), self.up.as_slice(), &mut self.cz);
        for j in 0..self.sp.len() {
            let gy = self.slack_ref_sign[j] * self.cz[self.slack_ref[j]];
            self.sp[j] = self.slack_amb_d[j] * gy - self.slack_omega[j] * self.slack_inv_d[j];
        }
        self.c.subtract_slacks(&self.sp, &mut self.cz);
    }

    /// The modified Hessian blocks for the current `sigma` (from the gathered
    /// stage blocks), with the slacks eliminated, then the Riccati
    /// factorization. Returns false if a factor is not positive definite.
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    fn factorize(&mut self) -> bool {
        let (nx, nu, n) = (D::NX, D::NU, self.n);
        for k in 0..=n {
            // The blocks straight into the recursion's buffers (no copy of
            // the stage Hessian in between), from their gathered nonzeros:
            // stores alone, where copies of the dense blocks loaded them too
            // (S1's Q and R are diagonal, its S zero).
            let q = self.p[k].as_mut_slice();
            self.q_sp[k].scatter_sized(q, (nx, nx));
            let (s, r): (&mut [f64], &mut [f64]) = if k < n {
                let (s, r) = (self.ylt[k].as_mut_slice(), self.chol[k].as_mut_slice());
                self.s_sp[k].scatter_sized(s, (nx, nu));
                self.r_sp[k].scatter_sized(r, (nu, nu));
                (s, r)
            } else {
                (&mut [], &mut [])
            };
            let terms = &self.stage_terms[k];
            // Soft rows with their slack eliminated: for the constraint row
            // `g' y` with upper multiplier ratio a and lower b, the Schur
            // complement `sum sigma c c' - v v' / D` equals
            // `((a + b)(l2 + sigma_s) + 4 a b) / D  g g'`, a form without the
            // cancellation of the former once a or b is huge.
            for &j in &terms.slacks {
                let (a, b) = slack_pair(&self.slack_upper, &self.slack_lower, j, &self.sigma);
                let base = self.slack_l2[j] + self.sigma[self.slack_row[j]];
                let inv_d = 1.0 / (base + a + b);
                self.slack_inv_d[j] = inv_d;
                self.slack_amb_d[j] = (a - b) * inv_d;
                self.slack_weight[j] = ((a + b) * base + 4.0 * a * b) * inv_d;
            }
            let val = &self.c.val;
            for d in &terms.plain_q {
                d.add(&self.sigma, val, q);
            }
            for d in &terms.plain_r {
                d.add(&self.sigma, val, r);
            }
            let hs = &mut StageBlocks { q, s, r };
            for &row in &terms.plain_outer {
                self.c.add_outer(row, self.sigma[row], hs, (nx, nu));
            }
            for &j in &terms.slack_outer {
                self.c.add_outer(self.slack_ref[j], self.slack_weight[j], hs, (nx, nu));
            }
            for d in &terms.slack_q {
                d.add(&self.slack_weight, val, hs.q);
            }
            for d in &terms.slack_r {
                d.add(&self.slack_weight, val, hs.r);
            }
        }

        self.factored = self.riccati();
        self.factored
    }

    /// The Riccati factorization of the modified blocks (in `p`, `ylt`,
    /// `chol`, see [`StageBlocks`]); false if a factor is not positive definite.
    #[inline(never)]
    fn riccati(&mut self) -> bool {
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
            let (head, tail) = self.p.split_at_mut(k + 1);
            let pn = tail[0].as_slice();
            self.b_sp[k].left_mul_into(pn, nx, self.pb.as_mut_slice());
            self.a_sp[k].left_mul_into(pn, nx, self.pa.as_mut_slice());
            transpose_sized(self.pb.as_slice(), (nx, nu), self.bpt.as_mut_slice());
            transpose_sized(self.pa.as_slice(), (nx, nx), self.apt.as_mut_slice());
            let re = &mut self.chol[k];
            self.b_sp[k].left_mul_add(self.bpt.as_slice(), nu, re.as_mut_slice());
            let inv_diag = &mut self.chol_inv.as_mut_slice()[k * nu..(k + 1) * nu];
            if !cholesky_inv_sized(re.as_mut_slice(), nu, inv_diag) {
                return false;
            }
            let yt = &mut self.ylt[k];
            self.b_sp[k].left_mul_add(self.apt.as_slice(), nx, yt.as_mut_slice());
            // Y' L' = Se': column c of Y' from the columns before it.
            solve_right_lower_t_sized(yt.as_mut_slice(), re.as_slice(), inv_diag, nx, nu);
            if k > 0 || self.free_x0 {
                let pk = &mut head[k];
                self.a_sp[k].left_mul_add(self.apt.as_slice(), nx, pk.as_mut_slice());
                let ps = pk.as_mut_slice();
                syrk_sub_sized(ps, yt.as_slice(), nx, nu);
                // A'PA is symmetric only up to rounding: average the pairs.
                symmetrize(ps, nx);
            }
        }
        if self.free_x0 {
            copy_matrix(&mut self.chol0, &self.p[0]);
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
    fn solve_lq(&mut self) {
        self.lq_gradient();
        self.vector_pass();
    }

    /// The gradient of the Newton step's LQ problem, `g0 + C' w` with the
    /// slacks eliminated, into `gx, gu` (and `slack_omega`). Consumes `w`
    /// (every solve sets it anew).
    fn lq_gradient(&mut self) {
        // Slacks: g_s = g0_s - w_u - w_l - w_s; the y gradient gains
        // (a - b) g g_s / D, which is C' w with that added to the
        // multiplier of the slack's defining row (its coefficients are
        // sign * g): one pass over the rows instead of a second one over
        // each soft row's entries (a third of this function's time on S1).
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

    /// The right-hand side `w` of a speculative start's Newton step toward
    /// complementarity [`SPECULATIVE_TARGET`].
    fn speculative_rhs(&mut self) {
        for (((w, sg), rp), it) in self.w.iter_mut().zip(&self.sigma).zip(&self.rp).zip(&self.inv_t) {
            *w = SPECULATIVE_TARGET * it + sg * rp;
        }
    }

    /// The speculative start's Newton step into `xp, up, sp, dnu`: from
    /// what `prepare` made of it when it did (`presolved`), else whole.
    fn speculative_step(&mut self) {
        if std::mem::take(&mut self.presolved) {
            // x_0 enters the gradient only through S_0' dx0 (Q_0 dx0 is on
            // the state gradient of stage 0, which a fixed x_0 does not
            // use), and the defect of stage 0 (A_0 dx0, added by `solve`).
            let nu = D::NU;
            let dx0 = &self.x.as_slice()[..D::NX];
            self.s_sp[0].tr_mul_vec_add(dx0, &mut self.gu.as_mut_slice()[..nu]);
            self.backward_pass(0, 1);
            self.forward_pass();
        } else {
            self.speculative_rhs();
            self.solve_lq();
        }
    }

    /// The Riccati vector pass and forward sweep for the gradient in
    /// `gx, gu` and the slack data of `solve_lq`.
    #[inline(never)]
    fn vector_pass(&mut self) {
        self.backward_pass(0, self.n);
        self.forward_pass();
    }

    /// The vector pass over stages `from - 1` down to `to` (`from = N`: from
    /// the terminal stage; else `p_from` is in place from an earlier pass).
    fn backward_pass(&mut self, to: usize, from: usize) {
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
            gemv_add(self.p[k + 1].as_slice(), nx, &self.re.as_slice()[k * nx..(k + 1) * nx], h);
            axpy(1.0, &self.pv.as_slice()[(k + 1) * nx..(k + 2) * nx], h);
            let ru = self.ru.as_mut_slice();
            ru.copy_from_slice(&self.gu.as_slice()[k * nu..(k + 1) * nu]);
            self.b_sp[k].tr_mul_vec_add(h, ru);
            solve_lower_sized(self.chol[k].as_slice(), &self.chol_inv.as_slice()[k * nu..(k + 1) * nu], nu, ru);
            self.kff.as_mut_slice()[k * nu..(k + 1) * nu].copy_from_slice(ru);
            if k > 0 || self.free_x0 {
                let pvk = &mut self.pv.as_mut_slice()[k * nx..(k + 1) * nx];
                pvk.copy_from_slice(&self.gx.as_slice()[k * nx..(k + 1) * nx]);
                self.a_sp[k].tr_mul_vec_add(h, pvk);
                // -Y'r: r is no longer needed after it, so it is negated in place.
                for v in ru.iter_mut() {
                    *v = -*v;
                }
                gemv_add(self.ylt[k].as_slice(), nx, ru, pvk);
            }
        }
    }

    /// The forward sweep after a whole vector pass, and the multiplier
    /// steps (the slacks' steps come with the rows' products, in
    /// [`RiccatiIpm::apply_c_step`]).
    fn forward_pass(&mut self) {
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
            let stage = SweepStage { chol: &self.chol[k], chol_inv: &self.chol_inv.as_slice()[k * nu..(k + 1) * nu], ylt: &self.ylt[k], a: &self.a_sp[k], b: &self.b_sp[k] };
            let (r, d) = (&self.kff.as_slice()[k * nu..(k + 1) * nu], &self.re.as_slice()[k * nx..(k + 1) * nx]);
            stage.step((nx, nu), xk, Some((r, d)), uk, xn);
            let dn = &mut self.dnu.as_mut_slice()[k * nx..(k + 1) * nx];
            dn.copy_from_slice(&self.pv.as_slice()[(k + 1) * nx..(k + 2) * nx]);
            gemv_add(self.p[k + 1].as_slice(), nx, xn, dn);
        }
    }

    /// The residuals at the current point: `g0 = H z + g + E' nu` (into
    /// `g0x, g0u, g0s`), the dynamics residuals `re`, the row residuals `rp`.
    /// Returns the infinity norms of stationarity (with `C' lambda`), of the
    /// dynamics and of the rows (see [`Residuals`] for `which`).
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    fn residuals(&mut self, lin: &Linearization, b: &DVector<f64>, which: Residuals) -> (f64, f64, f64) {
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
    fn stage_residuals(&mut self, lin: &Linearization, primal: bool) {
        let (nx, nu, n) = (D::NX, D::NU, self.n);
        let (xs, us, nus) = (self.x.as_slice(), self.u.as_slice(), self.nu_mult.as_slice());
        for k in 0..n * primal as usize {
            let re = &mut self.re.as_mut_slice()[k * nx..(k + 1) * nx];
            let xk = &xs[k * nx..(k + 1) * nx];
            for ((r, d), xn) in re.iter_mut().zip(&lin.d.as_slice()[k * nx..(k + 1) * nx]).zip(&xs[(k + 1) * nx..(k + 2) * nx]) {
                *r = d - xn;
            }
            self.a_sp[k].mul_vec_add(xk, re);
            self.b_sp[k].mul_vec_add(&us[k * nu..(k + 1) * nu], re);
        }
        for k in 0..=n {
            let xk = &xs[k * nx..(k + 1) * nx];
            let gx = &mut self.g0x.as_mut_slice()[k * nx..(k + 1) * nx];
            gx.copy_from_slice(&lin.q_x.as_slice()[k * nx..(k + 1) * nx]);
            self.q_sp[k].mul_vec_add(xk, gx);
            if k < n {
                let uk = &us[k * nu..(k + 1) * nu];
                let nuk = &nus[k * nx..(k + 1) * nx];
                self.s_sp[k].mul_vec_add(uk, gx);
                self.a_sp[k].tr_mul_vec_add(nuk, gx);
                let gu = &mut self.g0u.as_mut_slice()[k * nu..(k + 1) * nu];
                gu.copy_from_slice(&lin.r_u.as_slice()[k * nu..(k + 1) * nu]);
                self.r_sp[k].mul_vec_add(uk, gu);
                self.s_sp[k].tr_mul_vec_add(xk, gu);
                self.b_sp[k].tr_mul_vec_add(nuk, gu);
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
    fn row_directions(&mut self, mu_t: f64, with_corr: bool, predictor: bool) {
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

    /// Everything of a solve that does not need the initial state, for the
    /// RTI preparation phase: takes the coefficients of `lin`, sets the
    /// starting point (warm or cold) and factorizes its Newton system.
    /// [`RiccatiIpm::solve`] (with the same `lin` and `b`) then starts from
    /// that factorization when no row depends on the initial state (the
    /// fixed `x_0` of MPC: the rows of stage 0 are on `u_0` alone);
    /// otherwise it keeps the gathered coefficients, and the start point too
    /// when its initial step is zero (an estimator's free `x_0`).
    ///
    /// Returns false, with the warm start as it was, if a coefficient it
    /// takes from `lin` (a stage block's or a row's) is not finite; a
    /// [`RiccatiIpm::solve`] then needs a new `prepare`.
    pub fn prepare(&mut self, lin: &Linearization, b: &DVector<f64>) -> bool {
        self.prefactored = false;
        self.prepared_norms = None;
        self.presolved = false;
        self.gathered = false;
        if !self.gather(lin) {
            return false;
        }
        self.x.as_mut_slice().fill(0.0);
        self.start_point(b, self.first_start());
        self.prefactored = !self.rows_see_x0 && self.factorize();
        self.gathered = true;
        if self.prefactored && !self.free_x0 && self.n > 0 {
            // The start point's residuals too: the feedback then adds what
            // x_0 changes in them (see `solve`) instead of computing them.
            let (nx, nu) = (D::NX, D::NU);
            let (_, _, rprim) = self.residuals(lin, b, Residuals::AllAtZero);
            let stat = max_abs(&self.gx.as_slice()[nx..]).max(max_abs(&self.gu.as_slice()[nu..])).max(max_abs(&self.sp));
            self.prepared_norms = Some((stat, max_abs(&self.re.as_slice()[nx..]), rprim));
            self.prepared_stat_u0.as_mut_slice().copy_from_slice(&self.gu.as_slice()[..nu]);
            if self.start == Start::Speculative && !self.t.is_empty() {
                // The speculative step's work that x_0 does not enter (its
                // gradient, the vector pass above stage 0) moves here from
                // the feedback.
                self.speculative_rhs();
                self.lq_gradient();
                self.backward_pass(1, self.n);
                self.presolved = true;
            }
        }
        true
    }

    /// Takes the coefficients of `lin`; false if one it takes is not
    /// finite: a stage block's (`A`, `B`, `Q`, `S`, `R`) or a row's, which
    /// this checks for the caller (see
    /// [`Linearization::vectors_are_finite`]).
    fn gather(&mut self, lin: &Linearization) -> bool {
        let (nx, nu) = (D::NX, D::NU);
        let mut finite = self.c.gather(lin, nx);
        for k in 0..self.n {
            finite &= self.a_sp[k].gather_sized(lin.a[k].as_slice(), (nx, nx));
            finite &= self.b_sp[k].gather_sized(lin.b[k].as_slice(), (nx, nu));
            finite &= self.s_sp[k].gather_sized(lin.s_xu[k].as_slice(), (nx, nu));
            finite &= self.r_sp[k].gather_sized(lin.r_uu[k].as_slice(), (nu, nu));
        }
        for k in 0..=self.n {
            finite &= self.q_sp[k].gather_sized(lin.q_xx[k].as_slice(), (nx, nx));
        }
        finite
    }

    /// The start the next solve tries first: speculative after a usable
    /// solve with warm starts on, else cold.
    fn first_start(&self) -> Start {
        let warm = self.settings.warm_start && matches!(self.status, IpmStatus::Solved | IpmStatus::AlmostSolved);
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
    fn start_point(&mut self, b: &DVector<f64>, start: Start) {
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
        let (floor, centrality) = match start {
            Start::Speculative => {
                self.lam_saved.copy_from_slice(&self.lam);
                (SPECULATIVE_FLOOR, SPECULATIVE_CENTRALITY)
            }
            Start::Warm => (WARM_START_FLOOR, WARM_START_CENTRALITY),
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

    /// Solves the QP around `lin` with right-hand sides `b` and initial step
    /// `dx0`; the solution is in `x, u, s`. After [`RiccatiIpm::prepare`]
    /// with the same `lin` and `b`, its first factorization is reused.
    pub fn solve(&mut self, lin: &Linearization, b: &DVector<f64>, dx0: &DVector<f64>) -> IpmStatus {
        let mut factorized = std::mem::take(&mut self.prefactored);
        let gathered = std::mem::take(&mut self.gathered);
        self.factored &= factorized;
        if !gathered && !self.gather(lin) {
            self.status = IpmStatus::Failed;
            return self.status;
        }
        // Start: the linearization point (x_0 = dx0). `prepare` took the
        // start point at x_0 = 0, which holds for an estimator's free x_0.
        self.x.as_mut_slice().fill(0.0);
        self.x.column_mut(0).copy_from(dx0);
        let start_is_set = factorized || (gathered && dx0.iter().all(|&v| v == 0.0));
        if !start_is_set {
            self.start_point(b, self.first_start());
        }
        let prepared = self.prepared_norms.take().filter(|_| factorized);
        self.presolved &= prepared.is_some();
        self.start_norms = prepared.map(|(stat, rdyn, rprim)| {
            // At the start point only stage 0 sees x_0 (u, the slacks and
            // the dynamics multipliers are zero, no row is on x_0): its
            // dynamics residual moves by A_0 dx0, its gradients by Q_0 dx0
            // and S_0' dx0; the state's is not in the stationarity norm.
            let (nx, nu) = (D::NX, D::NU);
            let dx = dx0.as_slice();
            self.a_sp[0].mul_vec_add(dx, &mut self.re.as_mut_slice()[..nx]);
            self.q_sp[0].mul_vec_add(dx, &mut self.g0x.as_mut_slice()[..nx]);
            self.s_sp[0].tr_mul_vec_add(dx, &mut self.g0u.as_mut_slice()[..nu]);
            let stat_u0 = self.prepared_stat_u0.as_mut_slice();
            self.s_sp[0].tr_mul_vec_add(dx, stat_u0);
            (stat.max(max_abs(stat_u0)), rdyn.max(max_abs(&self.re.as_slice()[..nx])), rprim)
        });
        let mut done = 0;
        self.speculation_failed = false;
        if self.start == Start::Speculative {
            let status = self.iterate(lin, b, factorized, SPECULATIVE_STEPS + 1);
            self.presolved = false;
            if status == IpmStatus::Solved {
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
        if self.start != Start::Cold && !matches!(status, IpmStatus::Solved | IpmStatus::AlmostSolved) {
            // A warm start can leave the iterates where they stall; the
            // cold start is the robust one. The iterations count all.
            let first = self.iterations;
            self.status = IpmStatus::Failed;
            self.restart(b, dx0, Start::Cold);
            let status = self.iterate(lin, b, false, self.settings.max_iterations);
            self.iterations += first;
            return status;
        }
        status
    }

    /// Back to the linearization point (`x_0 = dx0`) with a new start.
    fn restart(&mut self, b: &DVector<f64>, dx0: &DVector<f64>, start: Start) {
        self.x.as_mut_slice().fill(0.0);
        self.x.column_mut(0).copy_from(dx0);
        self.start_point(b, start);
    }

    /// The interior-point iterations from the start point in place
    /// (`factorized`: its Newton system is factorized already), at most
    /// `limit` of them, and one more per active-set correction of a
    /// speculative start.
    fn iterate(&mut self, lin: &Linearization, b: &DVector<f64>, mut factorized: bool, mut limit: usize) -> IpmStatus {
        let m = self.t.len();
        let tol = self.settings.tolerance;
        self.status = IpmStatus::MaxIterations;
        let mut short_steps = 0;
        let mut full_primal_step = false;
        let mut corrections = if self.start == Start::Speculative { SPECULATIVE_CORRECTIONS } else { 0 };
        let mut fewest_crossing = usize::MAX / 2;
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
            // for less than 1e-6 relative (at 1e-6 a looser stationarity
            // left S1's controls 2e-3 from clarabel's).
            let stat_tol = (1e3 * tol).min(tol.max(1e-6)) * scale;
            // The largest complementarity too, not only the mean: over S1's
            // 1,140 rows a mean below 1e-6 let single rows near their corner
            // keep the controls 2e-3 from clarabel's; the largest below 1e-6
            // brings them within 1.3e-5 for 4% more iterations. At tight
            // tolerances the mean bounds it already (below 1e-8 for up to
            // 1,000 rows at 1e-11), and the results of S5-S7 stand as they were.
            let mu_max = max_product(&self.t, &self.lam);
            let comp_ok = mu < tol && mu_max < tol.max(1e-8);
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
                    self.factorize();
                }
                self.status = IpmStatus::Solved;
                return self.status;
            }
            if corrections > 0 && full_primal_step && mu_max >= tol.max(1e-8) {
                // A speculative step landed but left rows with both slack
                // and multiplier away from zero (S2: a row near its corner,
                // whose products then fell fourfold per step): guess them
                // from where they are, and take every residual anew.
                corrections -= 1;
                limit += 1;
                self.guess_active_set();
                (stat, rdyn, rprim) = self.residuals(lin, b, Residuals::All);
                mu = crate::linalg::dot(&self.t, &self.lam) / m.max(1) as f64;
            }
            let almost = stat < 1e3 * stat_tol && rdyn < 1e3 * tol && rprim < 1e3 * tol && mu < 1e3 * tol;
            if it + 1 == limit || (almost && mu < 1e-6 * tol) {
                // Complementarity a millionth of the tolerance with the
                // residuals still above it: they are at their rounding floor,
                // and further steps only drive the factors toward
                // singularity (Chapter 6 with 10% outliers: stationarity
                // stalled near 3e-3 while mu fell to 1e-21, then a factor
                // broke down and the step failed). At 1e-4 of the tolerance
                // the rule also cut S1's ordinary solves short (12 more
                // iterations in a run); at 1e-6 it changes none of them.
                self.status = if almost { IpmStatus::AlmostSolved } else { IpmStatus::MaxIterations };
                return self.status;
            }
            if !(stat.is_finite() && rdyn.is_finite() && rprim.is_finite()) {
                self.status = IpmStatus::Failed;
                return self.status;
            }
            if m > 0 && max_abs(&self.lam) > 1e14 {
                self.status = IpmStatus::Infeasible;
                return self.status;
            }
            if !factorized {
                // One division per row per iteration: the other row loops
                // multiply by 1 / t (divisions were a tenth of S1's time).
                for (((sg, it), l), t) in self.sigma.iter_mut().zip(&mut self.inv_t).zip(&self.lam).zip(&self.t) {
                    *it = 1.0 / t;
                    *sg = l * *it;
                }
                if !self.factorize() {
                    self.status = if almost { IpmStatus::AlmostSolved } else { IpmStatus::Failed };
                    return self.status;
                }
            }
            factorized = false;
            let speculative = self.start == Start::Speculative;
            if speculative && m > 0 {
                // One Newton step toward the complementarity the start was
                // made at, without a predictor: where the active set stayed
                // it lands inside, and the step is taken; where a boundary
                // cuts it, nothing is taken and the predictor-corrector
                // below starts from the same point (one solve lost).
                self.speculative_step();
                self.apply_c_step();
                self.row_directions(SPECULATIVE_TARGET, false, false);
                let tau = 1.0 - mu.min(5e-3);
                let alpha = tau * step_to_boundary(&self.t, &self.dt, 1e12).min(step_to_boundary(&self.lam, &self.dl, 1e12));
                if alpha >= 1.0 {
                    self.take(1.0, 1.0);
                    full_primal_step = true;
                    continue;
                }
                // The active set moved: the full step all the same, and the
                // rows guessed from where it ends, while no step sends more
                // than twice as many rows across their bounds as the fewest
                // one did (on the hardest QP of `rti_reference` the guesses
                // flipped 62, 93, 145, then hundreds of rows, and diverged;
                // those that converge on S1 and S2 fell, or rose by a
                // quarter at most, as from 40 to 49).
                let crossing = if corrections > 0 { self.rows_crossing() } else { usize::MAX };
                if crossing <= 2 * fewest_crossing {
                    corrections -= 1;
                    limit += 1;
                    fewest_crossing = fewest_crossing.min(crossing);
                    self.take(1.0, 1.0);
                    self.guess_active_set();
                    // Not a full step for the residuals' test: the guess
                    // moved the slacks of the rows that crossed.
                    full_primal_step = false;
                    continue;
                }
                corrections = 0;
            }
            // Predictor (affine scaling): mu_t = 0.
            for ((w, sg), rp) in self.w.iter_mut().zip(&self.sigma).zip(&self.rp) {
                *w = sg * rp;
            }
            self.solve_lq();
            if m == 0 {
                self.take(1.0, 1.0);
                full_primal_step = true;
                continue;
            }
            self.apply_c_step();
            self.row_directions(0.0, false, true);
            let a_aff = step_to_boundary(&self.t, &self.dt_aff, 1e12).min(step_to_boundary(&self.lam, &self.dl_aff, 1e12)).min(1.0);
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
            // Separate primal and dual step lengths: the residuals are
            // recomputed from the iterate, so nothing assumes a common one.
            // Fraction to the boundary: 0.995 as usual; a speculative start
            // goes nearer (1 - mu), or its rows at 1e-10 would cut every
            // step to 0.995 and no step would land on the solution.
            let tau = if self.start == Start::Speculative { 1.0 - mu.min(5e-3) } else { 0.995 };
            let alpha_p = (tau * step_to_boundary(&self.t, &self.dt, 1e12)).min(1.0);
            let alpha_d = (tau * step_to_boundary(&self.lam, &self.dl, 1e12)).min(1.0);
            self.take(alpha_p, alpha_d);
            full_primal_step = alpha_p == 1.0;
            if self.start == Start::Speculative && alpha_p.min(alpha_d) < SPECULATIVE_LEAST_STEP {
                // A boundary cut the step: the active set moved.
                self.iterations = it as u32 + 1;
                self.status = IpmStatus::MaxIterations;
                return self.status;
            }
            short_steps = if alpha_p.min(alpha_d) < WARM_START_SHORT_STEP { short_steps + 1 } else { 0 };
            if self.start != Start::Cold && short_steps >= WARM_START_PATIENCE {
                // Stalled: `solve` starts over cold.
                self.iterations = it as u32 + 1;
                self.status = IpmStatus::MaxIterations;
                return self.status;
            }
        }
        self.iterations = limit as u32;
        self.status
    }

    /// The rows whose slack or multiplier the full step along `dt, dl`
    /// takes below zero.
    fn rows_crossing(&self) -> usize {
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
    fn guess_active_set(&mut self) {
        let rows = self.t.iter_mut().zip(&mut self.lam).zip(&mut self.inv_t).zip(&mut self.sigma);
        for (((t, l), it), sg) in rows {
            let active = *l > *t;
            *t = if active { SPECULATIVE_FLOOR } else { t.max(CORRECTION_SLACK) };
            *l = if active { l.max(CORRECTION_MULTIPLIER) } else { SPECULATIVE_FLOOR };
            *it = 1.0 / *t;
            *sg = *l * *it;
        }
    }

    /// Takes the primal step `ap` along `(xp, up, sp, dt)` and the dual
    /// step `ad` along `(dnu, dl)`.
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    fn take(&mut self, ap: f64, ad: f64) {
        crate::linalg::axpy(ap, self.xp.as_slice(), self.x.as_mut_slice());
        crate::linalg::axpy(ap, self.up.as_slice(), self.u.as_mut_slice());
        crate::linalg::axpy(ap, &self.sp, &mut self.s);
        crate::linalg::axpy(ap, &self.dt, &mut self.t);
        crate::linalg::axpy(ad, self.dnu.as_slice(), self.nu_mult.as_mut_slice());
        crate::linalg::axpy(ad, &self.dl, &mut self.lam);
    }

    /// Whether [`RiccatiIpm::tangent_into`] can run: the last solve left a
    /// complete factorization, that of its last iteration (its Newton system
    /// one step before the solution). On S1 at the default tolerance 1e-6
    /// that one serves as well as a factorization at the solution (the
    /// tangent step within 2.4e-8 of the QP solved at a state 1e-3 away,
    /// against 2.7e-7) and costs nothing, where the solution's own would add
    /// 30 us to each step. (At the solution, an active row's `lambda / t`
    /// reaches 1e12 and the recursion's rounding moved S1's tangent by 3%
    /// unless capped.)
    pub fn tangent_ready(&self) -> bool {
        self.has_factorization() && !self.free_x0
    }

    /// The change of the last solution, to first order, when the gradient
    /// of stage `k`'s state moves by `dq` (for an estimator: a measurement
    /// that differs from the one the QP was solved with), into `dx`
    /// (`nx x (N + 1)`) and `du` (`nu x N`): one Riccati vector pass and
    /// forward sweep on the last factorization ([`RiccatiIpm::has_factorization`]).
    /// Uses the iterations' scratch buffers, which a solve sets anew.
    pub fn gradient_tangent_into(&mut self, k: usize, dq: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>) {
        let (nx, n) = (D::NX, self.n);
        assert!(self.factored && k <= n && dq.len() == nx && dx.shape() == self.xp.shape() && du.shape() == self.up.shape());
        self.prepared_norms = None;
        self.presolved = false;
        self.gx.as_mut_slice().fill(0.0);
        self.gu.as_mut_slice().fill(0.0);
        self.re.as_mut_slice().fill(0.0);
        self.slack_omega.fill(0.0);
        self.gx.as_mut_slice()[k * nx..(k + 1) * nx].copy_from_slice(dq);
        self.vector_pass();
        copy_matrix(dx, &self.xp);
        copy_matrix(du, &self.up);
    }

    /// Whether the factors hold a complete factorization of the last
    /// solve's Newton system (that of its last iteration).
    pub fn has_factorization(&self) -> bool {
        self.factored
    }

    /// The last solution moved to first order to the initial step
    /// `dx0 + delta` (MPC: `x_0` fixed), into `dx` (`nx x (N + 1)`) and `du`
    /// (`nu x N`): `x, u` plus their tangent along `delta`, from the
    /// factorization [`RiccatiIpm::tangent_ready`] tells of. The tangent is
    /// that of the interior point's own central path near the solution, so
    /// a row active there stays (almost exactly) active and an inactive one
    /// does not pull: a forward sweep `u_k = -L_k^-T Y_k x_k`,
    /// `x_{k+1} = A_k x_k + B_k u_k` from `x_0 = delta`, O(N nx nu).
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    pub fn tangent_into(&self, delta: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>) {
        let (nx, nu, n) = (D::NX, D::NU, self.n);
        assert!(self.tangent_ready() && delta.len() == nx && dx.shape() == (nx, n + 1) && du.shape() == (nu, n));
        let (xs, us) = (dx.as_mut_slice(), du.as_mut_slice());
        xs[..nx].copy_from_slice(delta);
        for k in 0..n {
            let (before, after) = xs.split_at_mut((k + 1) * nx);
            let xk = &before[k * nx..];
            let xn = &mut after[..nx];
            let uk = &mut us[k * nu..(k + 1) * nu];
            let stage = SweepStage { chol: &self.chol[k], chol_inv: &self.chol_inv.as_slice()[k * nu..(k + 1) * nu], ylt: &self.ylt[k], a: &self.a_sp[k], b: &self.b_sp[k] };
            stage.step((nx, nu), xk, None, uk, xn);
        }
        axpy(1.0, self.x.as_slice(), xs);
        axpy(1.0, self.u.as_slice(), us);
    }

    /// The last solve's multipliers, one per row.
    pub fn multipliers(&self) -> &[f64] {
        &self.lam
    }

    /// Moves the multipliers one stage forward, as the RTI solver's shift
    /// moves its guess, for the next warm start.
    pub fn shift_multipliers(&mut self) {
        self.dl.copy_from_slice(&self.lam);
        for (l, &src) in self.lam.iter_mut().zip(&self.shift_src) {
            *l = self.dl[src];
        }
    }

    /// The next solve starts cold (after the guess was replaced).
    pub fn forget_warm_start(&mut self) {
        self.status = IpmStatus::Failed;
    }
}

/// One stage of the Riccati recursion's factors, for a forward sweep.
struct SweepStage<'a> {
    chol: &'a DMatrix<f64>,
    chol_inv: &'a [f64],
    ylt: &'a DMatrix<f64>,
    a: &'a SparseCols,
    b: &'a SparseCols,
}

impl SweepStage<'_> {
    /// `u_k = -L^-T (r_k + Y x_k)` (the feedforward and the gain in one back
    /// substitution) and `x_{k+1} = d_k + A x_k + B u_k`, with `(r_k, d_k)`
    /// zero for `None` (a tangent: no gradient, no defect). Inlined, for
    /// the solver's constant sizes `(nx, nu)`.
    #[inline(always)]
    fn step(&self, (nx, nu): (usize, usize), xk: &[f64], feedforward: Option<(&[f64], &[f64])>, uk: &mut [f64], xn: &mut [f64]) {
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
        gemv_t_add(self.ylt.as_slice(), nx, xk, uk);
        solve_lower_t_sized(self.chol.as_slice(), self.chol_inv, nu, uk);
        uk.iter_mut().for_each(|v| *v = -*v);
        self.a.mul_vec_add(xk, xn);
        self.b.mul_vec_add(uk, xn);
    }
}

/// Per row, the same row one stage later where stages `k` and `k + 1` have
/// the same rows (as every stage between the first and the last does);
/// slack rows follow their constraint's row. Other rows map to themselves.
fn shift_map(rows: &Rows, n: usize) -> Vec<usize> {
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

/// The values of `v` at the upper and lower soft rows of slack `j` (0 where absent).
#[inline]
fn slack_pair(upper: &[Option<usize>], lower: &[Option<usize>], j: usize, v: &[f64]) -> (f64, f64) {
    (upper[j].map_or(0.0, |r| v[r]), lower[j].map_or(0.0, |r| v[r]))
}
