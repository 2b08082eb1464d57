//! The rows' data layout for the iterations: their coefficients gathered
//! into one compressed-row matrix over each stage's `(x_k, u_k)`, with flat
//! entry lists for the passes over all rows, and per stage the terms the
//! assembly adds to the modified Hessian.

use crate::linalg::{axpy, IndexedEntries, StageLists};
use crate::qp::{OcpQp, RowKind, Rows};
use alloc::vec::Vec;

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
pub(super) struct RowMatrix {
    /// Every entry on an `x`, then every entry on a `u`, as flat lists of
    /// (row, storage offset, value), for the passes over all rows at once.
    flat_x: Flat,
    flat_u: Flat,
    /// The rows with a slack, and the slack.
    pub(super) soft: Vec<(usize, usize)>,
    ptr: Vec<usize>,
    mid: Vec<usize>,
    col: Vec<usize>,
    pub(super) val: Vec<f64>,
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
    /// `(row, storage offset, value)` of each entry.
    entries: IndexedEntries,
    /// Index into `RowMatrix::val` of each entry, for the gather.
    entry: Vec<usize>,
    /// The places of this list whose row is a varying one.
    varying: Vec<usize>,
}

impl Flat {
    /// `out[row] += val * z[off]` over the entries.
    #[inline]
    fn mul_add(&self, z: &[f64], out: &mut [f64]) {
        self.entries.mul_add(z, out);
    }

    /// `g[off] += w[row] * val` over the entries.
    #[inline]
    fn tr_mul_add(&self, w: &[f64], g: &mut [f64]) {
        self.entries.tr_mul_add(w, g);
    }
}

impl RowMatrix {
    /// `cz = C z - s` over every row.
    pub(super) fn apply(&self, xs: &[f64], us: &[f64], s: &[f64], cz: &mut [f64]) {
        self.apply_without_slacks(xs, us, cz);
        self.subtract_slacks(s, cz);
    }

    /// `cz = C z` over every row, the slacks apart.
    pub(super) fn apply_without_slacks(&self, xs: &[f64], us: &[f64], cz: &mut [f64]) {
        assert!(cz.len() == self.sign.len() && xs.len() >= self.x_len && us.len() >= self.u_len);
        cz.fill(0.0);
        self.flat_x.mul_add(xs, cz);
        self.flat_u.mul_add(us, cz);
    }

    /// `C_r z` of row `r` alone, the row on stage `k`'s `(x_k, u_k)`.
    pub(super) fn row_product(&self, r: usize, k: usize, xs: &[f64], us: &[f64], (nx, nu): (usize, usize)) -> f64 {
        let (a, m, e) = (self.ptr[r], self.mid[r], self.ptr[r + 1]);
        let (xk, uk) = (&xs[k * nx..(k + 1) * nx], &us[(k * nu).min(us.len())..]);
        let on_x: f64 = self.col[a..m].iter().zip(&self.val[a..m]).map(|(&c, &v)| v * xk[c]).sum();
        let on_u: f64 = self.col[m..e].iter().zip(&self.val[m..e]).map(|(&c, &v)| v * uk[c - nx]).sum();
        on_x + on_u
    }

    /// `cz -= s` on the soft rows.
    pub(super) fn subtract_slacks(&self, s: &[f64], cz: &mut [f64]) {
        for &(r, j) in &self.soft {
            cz[r] -= s[j];
        }
    }

    /// `g += C' w` over every row (the slack parts apart).
    pub(super) fn apply_tr(&self, w: &[f64], gx: &mut [f64], gu: &mut [f64]) {
        assert!(w.len() == self.sign.len() && gx.len() >= self.x_len && gu.len() >= self.u_len);
        self.flat_x.tr_mul_add(w, gx);
        self.flat_u.tr_mul_add(w, gu);
    }

    /// `H += alpha C_r' C_r` on a stage's blocks `Q`, `S`, `R` (the block
    /// below `S` is not kept: the Riccati recursion does not read it).
    #[inline(always)]
    pub(super) fn add_outer(&self, r: usize, alpha: f64, h: &mut StageBlocks, (nx, nu): (usize, usize)) {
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
    pub(super) fn gather(&mut self, lin: &OcpQp, nx: usize) -> bool {
        let mut finite = true;
        if !self.gathered_once {
            self.gathered_once = true;
            for r in 0..self.sign.len() {
                finite &= self.gather_row(lin, nx, r);
            }
            for flat in [&mut self.flat_x, &mut self.flat_u] {
                for (v, &e) in flat.entries.values_mut().iter_mut().zip(&flat.entry) {
                    *v = self.val[e];
                }
            }
            return finite;
        }
        for p in 0..self.varying_rows.len() {
            finite &= self.gather_row(lin, nx, self.varying_rows[p]);
        }
        for flat in [&mut self.flat_x, &mut self.flat_u] {
            let vals = flat.entries.values_mut();
            for &p in &flat.varying {
                vals[p] = self.val[flat.entry[p]];
            }
        }
        finite
    }

    /// Takes the coefficients of row `r` from the linearization; whether
    /// they are finite.
    fn gather_row(&mut self, lin: &OcpQp, nx: usize, r: usize) -> bool {
        let sg = self.sign[r];
        let entries = self.ptr[r]..self.ptr[r + 1];
        let (cols, vals) = (&self.col[entries.clone()], &mut self.val[entries]);
        // One match per row, not per entry (a path row has up to nx + nu).
        match self.source[r] {
            Source::Unit => vals.fill(sg),
            Source::Path { k, i } => {
                let (gx, gu) = (lin.g_x.view(k), lin.g_u.view(k));
                for (v, &j) in vals.iter_mut().zip(cols) {
                    *v = sg * if j < nx { gx[(i, j)] } else { gu[(i, j - nx)] };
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

/// Each stage's rows as [`RiccatiIpm::factorize`] adds them to its blocks
/// (every list holds all stages', `stage(k)` stage `k`'s): a row with one
/// entry (a bound, a bound written as a constraint) as one term on the
/// diagonal of `Q` or `R`, any other row as an outer product. Each soft
/// row enters once, with its slack eliminated. Most of S1's rows have one
/// entry, and an outer product's set-up per row (its entries' ranges,
/// checked) cost more than its one product.
#[derive(Clone, Default)]
pub(super) struct StageTerms {
    /// Rows without a slack: one-entry rows onto `Q`, onto `R`, the others.
    pub(super) plain_q: StageLists<DiagonalTerm>,
    pub(super) plain_r: StageLists<DiagonalTerm>,
    pub(super) plain_outer: StageLists<usize>,
    /// The stage's slacks; their rows as above.
    pub(super) slacks: StageLists<usize>,
    pub(super) slack_q: StageLists<DiagonalTerm>,
    pub(super) slack_r: StageLists<DiagonalTerm>,
    pub(super) slack_outer: StageLists<usize>,
}

impl StageTerms {
    /// Ends the stage being built in every list.
    fn end_stage(&mut self) {
        self.plain_q.end_stage();
        self.plain_r.end_stage();
        self.plain_outer.end_stage();
        self.slacks.end_stage();
        self.slack_q.end_stage();
        self.slack_r.end_stage();
        self.slack_outer.end_stage();
    }
}

/// `block[offset] += w v^2`, with the weight `w` of row or slack `weight`
/// and `v` the row's entry `entry` (in [`RowMatrix::val`]).
#[derive(Clone, Copy)]
pub(super) struct DiagonalTerm {
    pub(super) weight: usize,
    pub(super) entry: usize,
    pub(super) offset: usize,
}

impl DiagonalTerm {
    #[inline(always)]
    pub(super) fn add(&self, weights: &[f64], val: &[f64], block: &mut [f64]) {
        let v = val[self.entry];
        // As `RowMatrix::add_outer` rounds it: (w v) v.
        block[self.offset] += weights[self.weight] * v * v;
    }
}

/// A stage's blocks of the modified Hessian, each assembled in the buffer
/// the recursion then works on: `Q` in `P_k`, `S` in `Y_k'`, `R` in `L_k`
/// (the terminal stage has no `S`, `R`).
pub(super) struct StageBlocks<'a> {
    pub(super) q: &'a mut [f64],
    pub(super) s: &'a mut [f64],
    pub(super) r: &'a mut [f64],
}

/// The catalog's rows laid out for the iterations, built once.
pub(super) struct RowLayout {
    pub(super) c: RowMatrix,
    pub(super) stage_terms: StageTerms,
    pub(super) slack_upper: Vec<Option<usize>>,
    pub(super) slack_lower: Vec<Option<usize>>,
    pub(super) slack_row: Vec<usize>,
    pub(super) slack_ref: Vec<usize>,
    pub(super) slack_ref_sign: Vec<f64>,
    pub(super) rows_see_x0: bool,
}

impl RowLayout {
    /// The layout of `rows` over `n` stages of `(nx, nu)`, with each row's
    /// structural nonzeros in `(x_k, u_k)` (`Rows::nonzeros`).
    #[allow(
        clippy::needless_range_loop,
        reason = "`e` is an entry's index into the compressed rows' offsets and into the recorded entry list"
    )]
    pub(super) fn new(rows: &Rows, row_nz: Vec<Vec<usize>>, n: usize, (nx, nu): (usize, usize)) -> Self {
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
        let mut t = StageTerms::default();
        for k in 0..=n {
            for &r in &stage_plain_rows[k] {
                match diagonal(r, r) {
                    Some((true, d)) => t.plain_q.push(d),
                    Some((false, d)) => t.plain_r.push(d),
                    None => t.plain_outer.push(r),
                }
            }
            for &j in &stage_slacks[k] {
                t.slacks.push(j);
                match diagonal(slack_ref[j], j) {
                    Some((true, d)) => t.slack_q.push(d),
                    Some((false, d)) => t.slack_r.push(d),
                    None => t.slack_outer.push(j),
                }
            }
            t.end_stage();
        }
        let stage_terms = t;
        let slack_ref_sign = (0..ns).map(|j| if slack_upper[j].is_some() { 1.0 } else { -1.0 }).collect();
        for r in 0..m {
            assert!(mid[r] >= ptr[r] && mid[r] <= ptr[r + 1]);
        }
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
                    flat.varying.push(flat.entries.len());
                }
                flat.entries.push(r, off[e]);
                flat.entry.push(e);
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
        RowLayout { c, stage_terms, slack_upper, slack_lower, slack_row, slack_ref, slack_ref_sign, rows_see_x0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// One row over a stage of `(nx, nu)` with the given columns of
    /// `(x_k, u_k)`, sorted, and random values.
    fn one_row(cols: &[usize], nx: usize, rng: &mut StdRng) -> RowMatrix {
        let mid = cols.iter().filter(|&&c| c < nx).count();
        RowMatrix {
            flat_x: Flat::default(),
            flat_u: Flat::default(),
            soft: Vec::new(),
            ptr: vec![0, cols.len()],
            mid: vec![mid],
            col: cols.to_vec(),
            val: cols.iter().map(|_| rng.gen_range(-2.0..2.0)).collect(),
            sign: vec![1.0],
            source: vec![Source::Path { k: 0, i: 0 }],
            varying_rows: vec![0],
            gathered_once: true,
            x_len: nx,
            u_len: 0,
        }
    }

    /// `add_outer` against the outer product written out, in both of its
    /// branches: stages up to `DENSE_ROW` wide take the dense vectors,
    /// wider ones the entry pairs. The blocks start from random values,
    /// which must be added to, and every entry the row does not touch must
    /// keep its value.
    #[test]
    fn add_outer_adds_the_rows_outer_product_in_both_branches() {
        let mut rng = StdRng::seed_from_u64(7);
        for (nx, nu) in [(3, 2), (DENSE_ROW, DENSE_ROW), (DENSE_ROW + 5, 3), (4, DENSE_ROW + 2), (20, 19)] {
            for _ in 0..5 {
                let mut cols: Vec<usize> = (0..nx + nu).filter(|_| rng.gen_bool(0.4)).collect();
                if cols.is_empty() {
                    cols.push(nx + nu - 1);
                }
                let row = one_row(&cols, nx, &mut rng);
                let mut dense = vec![0.0; nx + nu];
                for (&c, &v) in row.col.iter().zip(&row.val) {
                    dense[c] = v;
                }
                let start = |len: usize, rng: &mut StdRng| -> Vec<f64> { (0..len).map(|_| rng.gen_range(-1.0..1.0)).collect() };
                let (q0, s0, r0) = (start(nx * nx, &mut rng), start(nx * nu, &mut rng), start(nu * nu, &mut rng));
                let (mut q, mut s, mut r) = (q0.clone(), s0.clone(), r0.clone());
                let alpha = rng.gen_range(0.1..3.0);
                row.add_outer(0, alpha, &mut StageBlocks { q: &mut q, s: &mut s, r: &mut r }, (nx, nu));
                let expect = |i: usize, j: usize| alpha * dense[i] * dense[j];
                for j in 0..nx {
                    for i in 0..nx {
                        let want = q0[j * nx + i] + expect(j, i);
                        assert!((q[j * nx + i] - want).abs() <= 1e-14, "Q[{i},{j}] of ({nx}, {nu}): {} against {want}", q[j * nx + i]);
                    }
                }
                for j in 0..nu {
                    for i in 0..nx {
                        let want = s0[j * nx + i] + expect(nx + j, i);
                        assert!((s[j * nx + i] - want).abs() <= 1e-14, "S[{i},{j}] of ({nx}, {nu})");
                    }
                    for i in 0..nu {
                        let want = r0[j * nu + i] + expect(nx + j, nx + i);
                        assert!((r[j * nu + i] - want).abs() <= 1e-14, "R[{i},{j}] of ({nx}, {nu})");
                    }
                }
            }
        }
    }

    /// A one-entry row's diagonal term is `w v^2`, for a coefficient other
    /// than the bounds' +-1 too.
    #[test]
    fn a_diagonal_term_adds_the_weight_times_the_squared_coefficient() {
        let d = DiagonalTerm { weight: 1, entry: 2, offset: 3 };
        let mut block = [1.0, 1.0, 1.0, 1.0];
        d.add(&[0.0, 2.0], &[0.0, 0.0, -3.0], &mut block);
        assert_eq!(block, [1.0, 1.0, 1.0, 19.0]);
    }

    /// `row_product` against the dot product written out, on a middle
    /// stage, so that a wrong stage offset reads other values.
    #[test]
    fn row_product_is_the_rows_dot_product_at_its_stage() {
        let mut rng = StdRng::seed_from_u64(11);
        let (nx, nu, k) = (5, 3, 2);
        let xs: Vec<f64> = (0..nx * 4).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let us: Vec<f64> = (0..nu * 3).map(|_| rng.gen_range(-1.0..1.0)).collect();
        for cols in [vec![0, 4], vec![1, 5, 7], vec![6], vec![0, 1, 2, 3, 4, 5, 6, 7]] {
            let row = one_row(&cols, nx, &mut rng);
            let want: f64 =
                row.col.iter().zip(&row.val).map(|(&c, &v)| v * if c < nx { xs[k * nx + c] } else { us[k * nu + c - nx] }).sum();
            let got = row.row_product(0, k, &xs, &us, (nx, nu));
            assert!((got - want).abs() <= 1e-14, "columns {cols:?}: {got} against {want}");
        }
    }
}
