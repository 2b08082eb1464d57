//! The kernels that index without bounds checks, each behind an assert or
//! a type's invariant that makes it sound: the triangular solves of the
//! Riccati recursion, the sparse matrix of the dynamics Jacobians, and the
//! entry lists of the rows' coefficients. No other file has `unsafe`.

use super::sized::{gemm_blocked_sized, gemv_t_add_in_order, REGISTER_COLUMN};
use super::vector::{all_finite, axpy};
use alloc::vec::Vec;
#[cfg(test)]
use nalgebra::DMatrix;

/// Solves `L x = b` in place (forward substitution), `L` the lower
/// triangle of a column-major `n x n` slice from [`cholesky_sized`] and
/// `inv_diag` the reciprocals of its diagonal ([`cholesky_inv_sized`]): they
/// multiply where a division would sit in the substitution's dependency
/// chain (14 cycles where a multiply takes 4).
#[inline(always)]
pub fn solve_lower_sized(ls: &[f64], inv_diag: &[f64], n: usize, x: &mut [f64]) {
    assert!(ls.len() >= n * n && x.len() >= n && inv_diag.len() >= n);
    for j in 0..n {
        let xj = x[j] * inv_diag[j];
        x[j] = xj;
        if xj != 0.0 {
            // Column j below the diagonal: contiguous. Unchecked, as in
            // `solve_lower_t_sized`.
            for i in j + 1..n {
                // SAFETY: j < i < n, and both lengths are asserted above.
                unsafe { *x.get_unchecked_mut(i) -= ls.get_unchecked(i + j * n) * xj };
            }
        }
    }
}

/// Solves `L' x = b` in place (back substitution), `L` and `inv_diag` as
/// in [`solve_lower_sized`].
#[inline(always)]
pub fn solve_lower_t_sized(ls: &[f64], inv_diag: &[f64], n: usize, x: &mut [f64]) {
    assert!(ls.len() >= n * n && x.len() >= n && inv_diag.len() >= n);
    for i in (0..n).rev() {
        // Column i below the diagonal against the solved tail of x, in a
        // plain unchecked loop (`dot` on subslices costs several times the
        // arithmetic at these sizes), from the far end, so that the
        // entry solved last (`x[i + 1]`) comes in last: the chain from one
        // entry to the next is then one multiply-add, not the whole sum.
        let mut acc = 0.0;
        for k in (i + 1..n).rev() {
            // SAFETY: i < k < n, and both lengths are asserted above.
            acc += unsafe { ls.get_unchecked(k + i * n) * x.get_unchecked(k) };
        }
        x[i] = (x[i] - acc) * inv_diag[i];
    }
}

/// A matrix by its nonzero entries (column by column), as [`StageSparse`]
/// gathers it from a dense one without allocating (its buffers hold every
/// entry). The Riccati recursion multiplies by the dynamics Jacobians
/// `A_k`, `B_k` through it: in S1 they are 80-90% structural zeros. Each
/// product is one flat loop over the entries: with one to three entries
/// per column, a loop per column would cost more in its set-up than in its
/// arithmetic. A matrix with more than 16 rows and at least a quarter of
/// its entries nonzero (the hanging chain's RK4 Jacobians) is also kept
/// dense, and its products by long columns go through the register-blocked
/// [`gemm_blocked_sized`].
#[derive(Clone, Copy, Debug)]
pub struct SparseCols<'a> {
    nrows: usize,
    ncols: usize,
    /// The nonzeros' rows, columns and values, all of the same length.
    row: &'a [usize],
    col: &'a [usize],
    val: &'a [f64],
    /// The whole matrix, column-major, when `dense`.
    full: &'a [f64],
    dense: bool,
}

/// One [`SparseCols`] of the same shape per stage, each stage's buffers a
/// piece of one buffer per field (room for every entry of every stage).
#[derive(Clone, Debug)]
pub struct StageSparse {
    nrows: usize,
    ncols: usize,
    row: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    /// Per stage, the entries `..nnz` of its pieces of the three above
    /// hold its nonzeros.
    nnz: Vec<usize>,
    /// Every stage's whole matrix, column-major, for those kept dense.
    full: Vec<f64>,
    dense: Vec<bool>,
}

impl StageSparse {
    /// Buffers for `count` matrices of `nrows x ncols`.
    pub fn new((nrows, ncols): (usize, usize), count: usize) -> Self {
        let cap = nrows * ncols * count;
        // Only a matrix with long columns can take the dense products: the
        // others need no copy (S1's blocks would hold 95 KB more).
        let full = if nrows > REGISTER_COLUMN { vec![0.0; cap] } else { Vec::new() };
        StageSparse {
            nrows,
            ncols,
            row: vec![0; cap],
            col: vec![0; cap],
            val: vec![0.0; cap],
            nnz: vec![0; count],
            full,
            dense: vec![false; count],
        }
    }

    /// Stage `k`'s matrix, as the last gather left it.
    #[inline(always)]
    pub fn stage(&self, k: usize) -> SparseCols<'_> {
        let (size, nnz, dense) = (self.nrows * self.ncols, self.nnz[k], self.dense[k]);
        let at = k * size;
        // One check where the products call this often: `k` is a stage
        // (checked above), so its piece `at..at + size` lies in every buffer
        // of `count * size` entries, and a gather leaves `nnz <= size`.
        debug_assert!(nnz <= size && self.row.len() >= at + size);
        // SAFETY: as just said; `full` is empty or of the same length.
        unsafe {
            let full = if self.full.is_empty() { &[][..] } else { self.full.get_unchecked(at..at + size) };
            SparseCols {
                nrows: self.nrows,
                ncols: self.ncols,
                row: self.row.get_unchecked(at..at + nnz),
                col: self.col.get_unchecked(at..at + nnz),
                val: self.val.get_unchecked(at..at + nnz),
                full,
                dense,
            }
        }
    }

    /// Takes the nonzeros of `m` (same shape) as stage `k`'s. Returns
    /// whether they are all finite (see [`StageSparse::gather_sized`]).
    #[cfg(test)]
    pub fn gather(&mut self, k: usize, m: &DMatrix<f64>) -> bool {
        self.gather_sized(k, m.as_slice(), m.shape())
    }

    /// [`StageSparse::gather`] from a column-major slice of `shape` (see
    /// [`cholesky_sized`]). Returns whether every entry of `m` is finite:
    /// a NaN or an infinity is not zero, so it is among the gathered
    /// values, which are checked right after they are copied (a check of
    /// the dense matrix would read all of it once more).
    #[inline(always)]
    pub fn gather_sized(&mut self, k: usize, m: &[f64], shape: (usize, usize)) -> bool {
        assert!(shape == (self.nrows, self.ncols) && m.len() == shape.0 * shape.1);
        let (rows, size) = (shape.0, m.len());
        let (at, nnz) = (k * size, self.nnz[k]);
        assert!(self.row.len() >= at + size && self.col.len() >= at + size && self.val.len() >= at + size);
        // SAFETY: the three pieces are in bounds, as just asserted.
        let (row, col, val) = unsafe {
            (
                self.row.get_unchecked_mut(at..at + size),
                self.col.get_unchecked_mut(at..at + size),
                self.val.get_unchecked_mut(at..at + size),
            )
        };
        // The pattern seldom changes from one linearization to the next:
        // where `m` has as many nonzeros as the last gather and each of its
        // places is still nonzero, the pattern is the same and only the
        // values are copied. The count vectorizes; the compaction below
        // carries its write position from entry to entry.
        let nonzeros = m.iter().fold(0usize, |c, &v| c + (v != 0.0) as usize);
        let dense = self.nrows > REGISTER_COLUMN && 4 * nonzeros >= m.len();
        self.dense[k] = dense;
        if dense {
            self.full[at..at + size].copy_from_slice(m);
        }
        if nonzeros == nnz {
            let mut same = true;
            let places = row[..nnz].iter().zip(&col[..nnz]);
            for (v, (&i, &j)) in val[..nnz].iter_mut().zip(places) {
                *v = m[i + j * rows];
                same &= *v != 0.0;
            }
            if same {
                return all_finite(&val[..nnz]);
            }
        }
        // Branch-free compaction: every entry is written at the next free
        // place, which moves on only past a nonzero (half the instructions
        // of a test and three pushes per entry).
        let mut n = 0;
        for (j, column) in m.chunks_exact(rows.max(1)).enumerate() {
            for (i, &v) in column.iter().enumerate() {
                // SAFETY: `n` is at most the index `i + j * nrows` of this
                // entry, below the pieces' length `nrows * ncols`.
                unsafe {
                    *row.get_unchecked_mut(n) = i;
                    *col.get_unchecked_mut(n) = j;
                    *val.get_unchecked_mut(n) = v;
                }
                n += (v != 0.0) as usize;
            }
        }
        self.nnz[k] = n;
        all_finite(&val[..n])
    }
}

impl SparseCols<'_> {
    /// Whether the last gather kept the matrix dense as well.
    #[cfg(test)]
    pub fn is_dense(&self) -> bool {
        self.dense
    }

    #[inline]
    fn entries(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        self.row.iter().zip(self.col).zip(self.val).map(|((&i, &j), &v)| (i, j, v))
    }

    /// The dense matrix into a column-major slice of `shape` (see
    /// [`cholesky_sized`]): zeros, then the nonzeros.
    #[inline(always)]
    pub fn scatter_sized(&self, out: &mut [f64], shape: (usize, usize)) {
        assert!(shape == (self.nrows, self.ncols) && out.len() == shape.0 * shape.1);
        out.fill(0.0);
        for (i, j, v) in self.entries() {
            out[i + j * shape.0] = v;
        }
    }

    /// `out = D S` for a dense column-major `D` with `rows` rows and
    /// `self.nrows` columns; `out` has `rows` rows and `self.ncols` columns.
    #[inline(always)]
    pub fn left_mul_into(&self, d: &[f64], rows: usize, out: &mut [f64]) {
        // Without filling `out` first (a `memset` call per product): a
        // column with entries is summed from zero, one without is zeroed.
        self.left_mul_columns(d, rows, out, true);
    }

    /// `out += D S`, as [`SparseCols::left_mul_into`].
    #[inline(always)]
    pub fn left_mul_add(&self, d: &[f64], rows: usize, out: &mut [f64]) {
        self.left_mul_columns(d, rows, out, false);
    }

    /// `out = D S` (`into`) or `out += D S`. The entries come column by
    /// column (`gather`): each column of `out` is summed in registers, in
    /// the same order, and stored once.
    #[inline(always)]
    fn left_mul_columns(&self, d: &[f64], rows: usize, out: &mut [f64], into: bool) {
        assert!(d.len() >= rows * self.nrows && out.len() >= rows * self.ncols);
        if self.dense && rows > REGISTER_COLUMN {
            gemm_blocked_sized(d, rows, self.full, (self.nrows, self.ncols), out, into);
            return;
        }
        if rows > REGISTER_COLUMN {
            if into {
                out[..rows * self.ncols].fill(0.0);
            }
            for (l, j, v) in self.entries() {
                axpy(v, &d[l * rows..(l + 1) * rows], &mut out[j * rows..(j + 1) * rows]);
            }
            return;
        }
        let mut acc = [0.0; REGISTER_COLUMN];
        let acc = &mut acc[..rows];
        // Columns before `done` are stored (or, `into`, zeroed).
        let (mut col, mut done) = (None, 0);
        for (l, j, v) in self.entries() {
            if col != Some(j) {
                if let Some(c) = col {
                    out[c * rows..(c + 1) * rows].copy_from_slice(acc);
                }
                if into {
                    out[done * rows..j * rows].fill(0.0);
                    acc.fill(0.0);
                } else {
                    acc.copy_from_slice(&out[j * rows..(j + 1) * rows]);
                }
                (col, done) = (Some(j), j + 1);
            }
            axpy(v, &d[l * rows..(l + 1) * rows], acc);
        }
        if let Some(c) = col {
            out[c * rows..(c + 1) * rows].copy_from_slice(acc);
        }
        if into {
            out[done * rows..self.ncols * rows].fill(0.0);
        }
    }

    /// `y += S x`.
    #[inline]
    pub fn mul_vec_add(&self, x: &[f64], y: &mut [f64]) {
        assert!(x.len() >= self.ncols && y.len() >= self.nrows);
        // Dense with long columns: in registers, each entry summed in the
        // same order as by entries (see `left_mul_columns`).
        if self.dense {
            return dense_mul_vec_add(self.full, (self.nrows, self.ncols), x, y);
        }
        for (l, j, v) in self.entries() {
            // SAFETY: `gather` stores rows `l` below `nrows` and columns
            // `j` below `ncols`; the lengths are asserted above.
            unsafe { *y.get_unchecked_mut(l) += v * x.get_unchecked(j) };
        }
    }

    /// `y += S' x`.
    #[inline]
    pub fn tr_mul_vec_add(&self, x: &[f64], y: &mut [f64]) {
        assert!(x.len() >= self.nrows && y.len() >= self.ncols);
        if self.dense {
            return dense_tr_mul_vec_add(self.full, (self.nrows, self.ncols), x, y);
        }
        for (l, i, v) in self.entries() {
            // SAFETY: as in `mul_vec_add`.
            unsafe { *y.get_unchecked_mut(i) += v * x.get_unchecked(l) };
        }
    }
}

// Out of line, so that the products by entries stay small enough to
// inline where they are called (S1's feedback took 0.9% more instructions
// with these inlined beside them, unused). They take the view's fields,
// not the view: a view passed by reference would be stored first.
#[inline(never)]
fn dense_mul_vec_add(full: &[f64], (nrows, ncols): (usize, usize), x: &[f64], y: &mut [f64]) {
    gemm_blocked_sized(full, nrows, &x[..ncols], (ncols, 1), &mut y[..nrows], false);
}

#[inline(never)]
fn dense_tr_mul_vec_add(full: &[f64], (nrows, ncols): (usize, usize), x: &[f64], y: &mut [f64]) {
    gemv_t_add_in_order(full, nrows, x, &mut y[..ncols]);
}

/// Entries `(row, offset, value)` for products over many rows at once
/// (the rows' coefficients in the Riccati IPM): `out[row] += value *
/// z[offset]`. The largest row and offset are kept as entries are pushed,
/// so a product checks the two lengths once instead of each entry.
#[derive(Clone, Debug, Default)]
pub struct IndexedEntries {
    row: Vec<usize>,
    off: Vec<usize>,
    val: Vec<f64>,
    /// One past the largest row and offset (0 when empty).
    row_end: usize,
    off_end: usize,
}

impl IndexedEntries {
    /// Appends an entry of value 0.
    pub fn push(&mut self, row: usize, off: usize) {
        self.row.push(row);
        self.off.push(off);
        self.val.push(0.0);
        self.row_end = self.row_end.max(row + 1);
        self.off_end = self.off_end.max(off + 1);
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.val.len()
    }

    /// The values, in the order pushed.
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.val
    }

    /// `out[row] += val * z[off]` over the entries.
    #[inline]
    pub fn mul_add(&self, z: &[f64], out: &mut [f64]) {
        assert!(out.len() >= self.row_end && z.len() >= self.off_end);
        for ((&r, &o), &v) in self.row.iter().zip(&self.off).zip(&self.val) {
            // SAFETY: every row is below `row_end` and every offset below
            // `off_end` (kept by `push`, the only writer of either), and
            // the lengths are asserted above.
            unsafe { *out.get_unchecked_mut(r) += v * z.get_unchecked(o) };
        }
    }

    /// `g[off] += w[row] * val` over the entries.
    #[inline]
    pub fn tr_mul_add(&self, w: &[f64], g: &mut [f64]) {
        assert!(w.len() >= self.row_end && g.len() >= self.off_end);
        for ((&r, &o), &v) in self.row.iter().zip(&self.off).zip(&self.val) {
            // SAFETY: as in `mul_add`.
            unsafe { *g.get_unchecked_mut(o) += v * w.get_unchecked(r) };
        }
    }
}
