//! Kernels on column-major slices whose sizes are the stage sizes: called
//! from code generic over a model's `NX`, `NU`, they unroll for them.

use super::vector::{axpy, dot};
#[allow(unused_imports, reason = "the float methods of `libm`, used only without std")]
use crate::math::Float as _;

/// Whether the symmetric column-major `n x n` matrix `w` is positive
/// semidefinite up to rounding: a Cholesky factorization of
/// `w + 1e-12 (1 + max |w_ii|) I` succeeds, in `scratch` (at least `n * n`).
pub fn is_positive_semidefinite(w: &[f64], n: usize, scratch: &mut [f64]) -> bool {
    let s = &mut scratch[..n * n];
    s.copy_from_slice(&w[..n * n]);
    let scale = (0..n).map(|i| w[i * (n + 1)].abs()).fold(0.0, f64::max);
    for i in 0..n {
        s[i * (n + 1)] += 1e-12 * (1.0 + scale);
    }
    cholesky_sized(s, n)
}

/// `m += shift I` for the column-major `n x n` slice `m`.
#[inline]
pub fn add_to_diagonal(m: &mut [f64], n: usize, shift: f64) {
    for i in 0..n {
        m[i * (n + 1)] += shift;
    }
}

/// [`cholesky_in_place`] on a column-major `n x n` slice. Like every
/// `*_sized` kernel it takes its sizes as arguments and is always inlined:
/// where they are constants (a solver compiled for one model's stage
/// sizes), the loops unroll for them.
#[inline(always)]
pub fn cholesky_sized(a: &mut [f64], n: usize) -> bool {
    cholesky_keeping(a, n, |_, _| {})
}

/// [`cholesky_sized`], also writing the reciprocals of the factor's
/// diagonal into `inv_diag` for the triangular solves (the factorization
/// makes them anyway: one division per column).
#[inline(always)]
pub fn cholesky_inv_sized(a: &mut [f64], n: usize, inv_diag: &mut [f64]) -> bool {
    let inv_diag = &mut inv_diag[..n];
    cholesky_keeping(a, n, |j, v| inv_diag[j] = v)
}

/// The factorization of [`cholesky_sized`], handing each column's
/// `1 / L_jj` to `keep`.
#[inline(always)]
fn cholesky_keeping(a: &mut [f64], n: usize, mut keep: impl FnMut(usize, f64)) -> bool {
    assert!(a.len() >= n * n);
    for j in 0..n {
        let mut d = a[j + j * n];
        for k in 0..j {
            d -= a[j + k * n] * a[j + k * n];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[j + j * n] = d;
        // One division per column, not per entry.
        let inv_d = 1.0 / d;
        keep(j, inv_d);
        for i in j + 1..n {
            let mut v = a[i + j * n];
            for k in 0..j {
                v -= a[i + k * n] * a[j + k * n];
            }
            a[i + j * n] = v * inv_d;
        }
    }
    true
}

/// [`spd_inverse_in_place`] on column-major `n x n` slices (see
/// [`cholesky_sized`]): `A^-1 = L^-T L^-1` from the explicit inverse of the
/// Cholesky factor, with `n` divisions where solving `L L' x = e_j` column
/// by column took `2 n^2`, and exactly symmetric (the MHE's covariance
/// pass inverts two small blocks per stage).
#[inline(always)]
pub fn spd_inverse_sized(s: &mut [f64], work: &mut [f64], n: usize) -> bool {
    let (s, work) = (&mut s[..n * n], &mut work[..n * n]);
    work.copy_from_slice(s);
    if !cholesky_sized(work, n) {
        return false;
    }
    // M = L^-1 (lower triangle of `s`): its diagonal first (the
    // reciprocals of L's), then column by column.
    for i in 0..n {
        s[i + i * n] = 1.0 / work[i + i * n];
    }
    for j in 0..n {
        for i in j + 1..n {
            let mut acc = 0.0;
            for k in j..i {
                acc += work[i + k * n] * s[k + j * n];
            }
            s[i + j * n] = -acc * s[i + i * n];
        }
    }
    // A^-1 = M' M: its lower triangle into `work` (the factor is no longer
    // needed), then both triangles of `s`.
    for j in 0..n {
        for i in j..n {
            let mut acc = 0.0;
            for k in i..n {
                acc += s[k + i * n] * s[k + j * n];
            }
            work[i + j * n] = acc;
        }
    }
    for j in 0..n {
        for i in j..n {
            let v = work[i + j * n];
            s[i + j * n] = v;
            s[j + i * n] = v;
        }
    }
    true
}

/// `dst = src'` for a column-major `src` (`rows x cols`); `dst` is `cols x rows`.
#[inline(always)]
pub fn transpose_sized(src: &[f64], (rows, cols): (usize, usize), dst: &mut [f64]) {
    assert!(src.len() >= rows * cols && dst.len() >= rows * cols);
    for j in 0..cols {
        for i in 0..rows {
            dst[j + i * cols] = src[i + j * rows];
        }
    }
}

/// Averages `s` (column-major `n x n`) with its transpose (see
/// [`cholesky_sized`]).
#[inline(always)]
pub fn symmetrize(s: &mut [f64], n: usize) {
    for i in 0..n {
        for j in 0..i {
            let v = 0.5 * (s[i + j * n] + s[j + i * n]);
            s[i + j * n] = v;
            s[j + i * n] = v;
        }
    }
}

/// `c = a b + beta c` for column-major slices: `a` is `m x k`, `b` is
/// `k x n` (`b_t`: `n x k`, and `c = a b' + beta c`); zero entries of `b`
/// are skipped, as in [`gemm`] (see [`cholesky_sized`]).
#[inline(always)]
pub fn gemm_sized(a: &[f64], (m, k): (usize, usize), b: &[f64], n: usize, b_t: bool, beta: f64, c: &mut [f64]) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    for j in 0..n {
        let cj = &mut c[j * m..(j + 1) * m];
        if beta == 0.0 {
            cj.fill(0.0);
        } else if beta != 1.0 {
            cj.iter_mut().for_each(|v| *v *= beta);
        }
        for l in 0..k {
            let blj = if b_t { b[j + l * n] } else { b[l + j * k] };
            if blj != 0.0 {
                axpy(blj, &a[l * m..(l + 1) * m], cj);
            }
        }
    }
}

/// Columns up to this long are held in registers by the `*_sized` kernels
/// that accumulate a column (longer ones go through memory).
pub(super) const REGISTER_COLUMN: usize = 16;

/// `P -= Y Y'` for column-major `P` (`n x n`) and `Y` (`n x k`). Each
/// column of `P` is summed in registers over the `k` columns of `Y`, in the
/// order of `k` column updates by [`axpy`] (the same rounding), instead of
/// `n k` loads and stores of it (see [`cholesky_sized`]). Columns longer
/// than [`REGISTER_COLUMN`] go through [`gemm_blocked_sized`] with `-Y'`
/// in `scratch` (at least `k n`): the same products in the same order.
#[inline(always)]
pub fn syrk_sub_sized(p: &mut [f64], y: &[f64], n: usize, k: usize, scratch: &mut [f64]) {
    assert!(p.len() >= n * n && y.len() >= n * k);
    if n > REGISTER_COLUMN {
        let neg_yt = &mut scratch[..k * n];
        transpose_sized(y, (n, k), neg_yt);
        neg_yt.iter_mut().for_each(|v| *v = -*v);
        gemm_blocked_sized(y, n, neg_yt, (k, n), p, false);
        return;
    }
    for j in 0..n {
        let mut acc = [0.0; REGISTER_COLUMN];
        acc[..n].copy_from_slice(&p[j * n..(j + 1) * n]);
        for c in 0..k {
            let yc = &y[c * n..(c + 1) * n];
            axpy(-yc[j], yc, &mut acc[..n]);
        }
        p[j * n..(j + 1) * n].copy_from_slice(&acc[..n]);
    }
}

/// `Y L' = S` for `Y` in place (`S` on entry): `Y` is column-major
/// `n x k`, `L` the lower triangle of a column-major `k x k` slice and
/// `inv_diag` the reciprocals of its diagonal (as [`cholesky_inv_sized`]
/// gives them: no division here, where each was on the recursion's chain).
/// Column `c` of `Y` is summed in registers from the columns before it, in
/// the order of [`axpy`] updates (see [`syrk_sub_sized`]).
#[inline(always)]
pub fn solve_right_lower_t_sized(y: &mut [f64], l: &[f64], inv_diag: &[f64], n: usize, k: usize) {
    assert!(y.len() >= n * k && l.len() >= k * k && inv_diag.len() >= k);
    let mut acc = [0.0; REGISTER_COLUMN];
    for c in 0..k {
        let (done, rest) = y.split_at_mut(c * n);
        let yc = &mut rest[..n];
        let d = inv_diag[c];
        if n > REGISTER_COLUMN {
            for (i, yi) in done.chunks_exact(n).enumerate() {
                axpy(-l[c + i * k], yi, yc);
            }
            yc.iter_mut().for_each(|v| *v *= d);
            continue;
        }
        let acc = &mut acc[..n];
        acc.copy_from_slice(yc);
        for (i, yi) in done.chunks_exact(n).enumerate() {
            axpy(-l[c + i * k], yi, acc);
        }
        for (v, a) in yc.iter_mut().zip(acc.iter()) {
            *v = a * d;
        }
    }
}

/// `y += A x` for a column-major `A` with `rows` rows (`a.len() / rows`
/// columns) and `y` of length `rows`.
#[inline(always)]
pub fn gemv_add(a: &[f64], rows: usize, x: &[f64], y: &mut [f64]) {
    // `rows`, not `y.len()`: a compile-time stage size once inlined, so
    // the copies to and from the registers below are moves, not calls to
    // `memcpy`.
    assert_eq!(y.len(), rows);
    let m = rows;
    if m > REGISTER_COLUMN {
        // In registers by blocks of rows, in the same order of the columns
        // (a zero `x_j` adds zeros, where the loop below skips its column).
        let cols = (a.len() / rows).min(x.len());
        gemm_blocked_sized(a, rows, &x[..cols], (cols, 1), y, false);
        return;
    }
    // `y` summed in registers, in the same order (see `syrk_sub_sized`).
    let mut acc = [0.0; REGISTER_COLUMN];
    let acc = &mut acc[..m];
    acc.copy_from_slice(&y[..m]);
    for (col, &xj) in a.chunks_exact(rows).zip(x) {
        if xj != 0.0 {
            axpy(xj, col, acc);
        }
    }
    y[..m].copy_from_slice(acc);
}

/// `y += A' x` for a column-major `A` with `rows` rows.
#[inline]
pub fn gemv_t_add(a: &[f64], rows: usize, x: &[f64], y: &mut [f64]) {
    for (col, yj) in a.chunks_exact(rows).zip(y.iter_mut()) {
        *yj += dot(col, x);
    }
}

/// `out = D S` (`into`) or `out += D S` for column-major dense slices: `D`
/// is `rows x inner`, `S` is `inner x cols`, `out` is `rows x cols`.
/// Register-blocked: each block of up to 8 rows by 4 columns of `out` is
/// summed in registers over `inner`, so a column of `D` is loaded once per
/// four columns of `out` where a product column by column loads it for
/// each. Every entry is summed over `l` in ascending order, as
/// [`SparseCols`](super::SparseCols)'s products by entries sum it, so the
/// two agree exactly (up to the sign of a zero) when `S`'s zeros are skipped
/// there (see [`cholesky_sized`] for the sizes).
#[inline(always)]
pub fn gemm_blocked_sized(d: &[f64], rows: usize, s: &[f64], (inner, cols): (usize, usize), out: &mut [f64], into: bool) {
    assert!(d.len() >= rows * inner && s.len() >= inner * cols && out.len() >= rows * cols);
    let mut j = 0;
    while j + 4 <= cols {
        gemm_column_panel::<4>(d, rows, s, inner, j, out, into);
        j += 4;
    }
    while j < cols {
        gemm_column_panel::<1>(d, rows, s, inner, j, out, into);
        j += 1;
    }
}

/// Columns `j0..j0 + NC` of [`gemm_blocked_sized`], in row blocks of 8, then
/// 4, 2 and 1 for the rest (all fixed once `rows` is).
#[inline(always)]
fn gemm_column_panel<const NC: usize>(d: &[f64], rows: usize, s: &[f64], inner: usize, j0: usize, out: &mut [f64], into: bool) {
    let mut i = 0;
    while i + 8 <= rows {
        gemm_block::<8, NC>(d, rows, s, inner, (i, j0), out, into);
        i += 8;
    }
    if i + 4 <= rows {
        gemm_block::<4, NC>(d, rows, s, inner, (i, j0), out, into);
        i += 4;
    }
    if i + 2 <= rows {
        gemm_block::<2, NC>(d, rows, s, inner, (i, j0), out, into);
        i += 2;
    }
    if i < rows {
        gemm_block::<1, NC>(d, rows, s, inner, (i, j0), out, into);
    }
}

/// Rows `i0..i0 + MR`, columns `j0..j0 + NC` of [`gemm_blocked_sized`].
#[inline(always)]
fn gemm_block<const MR: usize, const NC: usize>(
    d: &[f64],
    rows: usize,
    s: &[f64],
    inner: usize,
    (i0, j0): (usize, usize),
    out: &mut [f64],
    into: bool,
) {
    let mut acc = [[0.0; MR]; NC];
    let s_cols: [&[f64]; NC] = core::array::from_fn(|c| &s[(j0 + c) * inner..(j0 + c + 1) * inner]);
    if !into {
        for (c, a) in acc.iter_mut().enumerate() {
            a.copy_from_slice(&out[(j0 + c) * rows + i0..(j0 + c) * rows + i0 + MR]);
        }
    }
    for (l, dl) in d[..rows * inner].chunks_exact(rows).enumerate() {
        let dl = &dl[i0..i0 + MR];
        for (a, sc) in acc.iter_mut().zip(&s_cols) {
            let v = sc[l];
            for (x, &y) in a.iter_mut().zip(dl) {
                *x += y * v;
            }
        }
    }
    for (c, a) in acc.iter().enumerate() {
        out[(j0 + c) * rows + i0..(j0 + c) * rows + i0 + MR].copy_from_slice(a);
    }
}

/// `y += A' x` for a column-major `A` with `rows` rows and `y.len()`
/// columns, each entry of `y` summed over the rows in ascending order (as
/// [`SparseCols::tr_mul_vec_add`](super::SparseCols::tr_mul_vec_add) sums
/// it by entries), four columns at a time: four independent sums in
/// registers, where the sum by entries waits on a store and a load of
/// `y_j` for each term.
#[inline(always)]
pub fn gemv_t_add_in_order(a: &[f64], rows: usize, x: &[f64], y: &mut [f64]) {
    let cols = y.len();
    assert!(a.len() >= rows * cols && x.len() >= rows);
    let x = &x[..rows];
    let mut j = 0;
    while j + 4 <= cols {
        let mut acc = [y[j], y[j + 1], y[j + 2], y[j + 3]];
        let c: [&[f64]; 4] = core::array::from_fn(|c| &a[(j + c) * rows..(j + c + 1) * rows]);
        for (i, &xi) in x.iter().enumerate() {
            for (s, col) in acc.iter_mut().zip(&c) {
                *s += col[i] * xi;
            }
        }
        y[j..j + 4].copy_from_slice(&acc);
        j += 4;
    }
    for (jj, yj) in y.iter_mut().enumerate().skip(j) {
        let mut s = *yj;
        for (&v, &xi) in a[jj * rows..(jj + 1) * rows].iter().zip(x) {
            s += v * xi;
        }
        *yj = s;
    }
}
