//! Small dense kernels for the per-stage blocks.
//!
//! nalgebra's `gemm` hands blocks larger than 5x5 to `matrixmultiply`,
//! which allocates packing buffers on every call; the real-time path must
//! not, and its blocks are small. These kernels work in place on views,
//! and skip zero entries of the right factor, so the structural zeros of
//! the model's Jacobians (a block-diagonal `A` in S1) cost nothing.

use nalgebra::{DMatrix, Dyn, Matrix, RawStorage, RawStorageMut};

type M<S> = Matrix<f64, Dyn, Dyn, S>;

/// Column `k` of a column-major matrix as a slice.
#[inline]
pub fn col(m: &DMatrix<f64>, k: usize) -> &[f64] {
    let r = m.nrows();
    &m.as_slice()[k * r..(k + 1) * r]
}

/// Column `k` of a column-major matrix as a mutable slice.
#[inline]
pub fn col_mut(m: &mut DMatrix<f64>, k: usize) -> &mut [f64] {
    let r = m.nrows();
    &mut m.as_mut_slice()[k * r..(k + 1) * r]
}

/// `c = alpha a b + beta c`.
pub fn gemm<SA, SB, SC>(alpha: f64, a: &M<SA>, b: &M<SB>, beta: f64, c: &mut M<SC>)
where
    SA: RawStorage<f64, Dyn, Dyn>,
    SB: RawStorage<f64, Dyn, Dyn>,
    SC: RawStorageMut<f64, Dyn, Dyn>,
{
    debug_assert_eq!(a.ncols(), b.nrows());
    debug_assert_eq!((a.nrows(), b.ncols()), c.shape());
    for j in 0..b.ncols() {
        let mut cj = c.column_mut(j);
        if beta == 0.0 {
            cj.fill(0.0);
        } else if beta != 1.0 {
            cj *= beta;
        }
        for l in 0..a.ncols() {
            let blj = alpha * b[(l, j)];
            if blj != 0.0 {
                cj.axpy(blj, &a.column(l), 1.0);
            }
        }
    }
}

/// `c = alpha a' b + beta c`. Zero entries of `a` are skipped: with `a` a
/// Jacobian (`A' P A`, `B' P B` in the Riccati recursion) most of the work
/// would otherwise multiply structural zeros.
pub fn gemm_tn<SA, SB, SC>(alpha: f64, a: &M<SA>, b: &M<SB>, beta: f64, c: &mut M<SC>)
where
    SA: RawStorage<f64, Dyn, Dyn>,
    SB: RawStorage<f64, Dyn, Dyn>,
    SC: RawStorageMut<f64, Dyn, Dyn>,
{
    debug_assert_eq!(a.nrows(), b.nrows());
    debug_assert_eq!((a.ncols(), b.ncols()), c.shape());
    if beta != 1.0 {
        for j in 0..c.ncols() {
            for i in 0..c.nrows() {
                let v = &mut c[(i, j)];
                *v = if beta == 0.0 { 0.0 } else { beta * *v };
            }
        }
    }
    for i in 0..a.ncols() {
        let ai = a.column(i);
        for r in 0..a.nrows() {
            let ari = alpha * ai[r];
            if ari != 0.0 {
                // Row i of c gets ari times row r of b.
                for j in 0..b.ncols() {
                    c[(i, j)] += ari * b[(r, j)];
                }
            }
        }
    }
}

/// `c = alpha a b' + beta c`.
pub fn gemm_nt<SA, SB, SC>(alpha: f64, a: &M<SA>, b: &M<SB>, beta: f64, c: &mut M<SC>)
where
    SA: RawStorage<f64, Dyn, Dyn>,
    SB: RawStorage<f64, Dyn, Dyn>,
    SC: RawStorageMut<f64, Dyn, Dyn>,
{
    debug_assert_eq!(a.ncols(), b.ncols());
    debug_assert_eq!((a.nrows(), b.nrows()), c.shape());
    for j in 0..b.nrows() {
        let mut cj = c.column_mut(j);
        if beta == 0.0 {
            cj.fill(0.0);
        } else if beta != 1.0 {
            cj *= beta;
        }
        for l in 0..a.ncols() {
            let blj = alpha * b[(j, l)];
            if blj != 0.0 {
                cj.axpy(blj, &a.column(l), 1.0);
            }
        }
    }
}

/// In-place Cholesky `A = L L'` (the lower triangle holds `L`); false if
/// `A` is not positive definite.
pub fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    cholesky_sized(a.as_mut_slice(), n)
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

/// Inverts a symmetric positive definite `a` in place, with `work` (same
/// size) as scratch; false (and `a` unspecified) if it is not positive definite.
pub fn spd_inverse_in_place(a: &mut DMatrix<f64>, work: &mut DMatrix<f64>) -> bool {
    assert_eq!(a.shape(), work.shape());
    let n = a.nrows();
    spd_inverse_sized(a.as_mut_slice(), work.as_mut_slice(), n)
}

/// [`spd_inverse_in_place`] on column-major `n x n` slices (see
/// [`cholesky_sized`]): `A^-1 = L^-T L^-1` from the explicit inverse of the
/// Cholesky factor, with `n` divisions where solving `L L' x = e_j` column
/// by column took `2 n^2`, and exactly symmetric (the MHE's covariance
/// pass, two 4 x 4 inverses per stage: -11% instructions, -2 to 3% of an
/// update's time).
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

/// Householder QR in place: `a` (m x n, m >= n) becomes `R` in its upper
/// triangle (below it: garbage), and `b` becomes `Q' b`.
pub fn householder_qr_in_place<S>(a: &mut DMatrix<f64>, b: &mut Matrix<f64, Dyn, nalgebra::U1, S>)
where
    S: RawStorageMut<f64, Dyn, nalgebra::U1>,
{
    let (m, n) = a.shape();
    for j in 0..n.min(m) {
        let mut norm = 0.0;
        for i in j..m {
            norm += a[(i, j)] * a[(i, j)];
        }
        let norm = norm.sqrt();
        if norm == 0.0 {
            continue;
        }
        let alpha = if a[(j, j)] > 0.0 { -norm } else { norm };
        // v = x - alpha e1, stored in place below the diagonal; v_j separately.
        let vj = a[(j, j)] - alpha;
        let mut vnorm2 = vj * vj;
        for i in j + 1..m {
            vnorm2 += a[(i, j)] * a[(i, j)];
        }
        if vnorm2 == 0.0 {
            continue;
        }
        // Apply H = I - 2 v v' / (v' v) to the remaining columns and to b.
        for c in j + 1..n {
            let mut dot = vj * a[(j, c)];
            for i in j + 1..m {
                dot += a[(i, j)] * a[(i, c)];
            }
            let f = 2.0 * dot / vnorm2;
            a[(j, c)] -= f * vj;
            for i in j + 1..m {
                let aij = a[(i, j)];
                a[(i, c)] -= f * aij;
            }
        }
        let mut dot = vj * b[j];
        for i in j + 1..m {
            dot += a[(i, j)] * b[i];
        }
        let f = 2.0 * dot / vnorm2;
        b[j] -= f * vj;
        for i in j + 1..m {
            let aij = a[(i, j)];
            b[i] -= f * aij;
        }
        a[(j, j)] = alpha;
        for i in j + 1..m {
            a[(i, j)] = 0.0;
        }
    }
}

/// Solves `L x = b` in place (forward substitution), `L` the lower
/// triangle of a column-major `n x n` slice from [`cholesky_sized`] and
/// `inv_diag` the reciprocals of its diagonal ([`cholesky_inv_sized`]): they
/// multiply where a division would sit in the substitution's dependency
/// chain (14 cycles where a multiply takes 4; S1's vector pass solves 18
/// per stage).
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
        // plain unchecked loop (with `dot` on subslices the MHE's 4 x 4
        // solves cost 350 instructions each), from the far end, so that the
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

/// `x' y` of two equal-length slices, summed in four lanes: a single
/// running sum waits 4 cycles per term, and the forward sweep's `Y' x`
/// (nine 12-term dots per stage) is on its dependency chain.
#[inline(always)]
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (cx, cy) = (x.chunks_exact(4), y.chunks_exact(4));
    let (rx, ry) = (cx.remainder(), cy.remainder());
    for (a, b) in cx.zip(cy) {
        for l in 0..4 {
            acc[l] += a[l] * b[l];
        }
    }
    let tail: f64 = rx.iter().zip(ry).map(|(a, b)| a * b).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `dst = src` for matrices of the same shape, as one slice copy
/// (nalgebra's `copy_from` goes entry by entry).
#[inline]
pub fn copy_matrix(dst: &mut DMatrix<f64>, src: &DMatrix<f64>) {
    assert_eq!(dst.shape(), src.shape());
    dst.as_mut_slice().copy_from_slice(src.as_slice());
}

/// Whether every entry is finite. `v * 0` is 0 for a finite `v` and NaN
/// otherwise, so eight independent sums of it vectorize where a fold over
/// `is_finite` did not (S1's linearization check: 86k -> 42k instructions per preparation).
pub fn all_finite(v: &[f64]) -> bool {
    let mut acc = [0.0f64; 8];
    let chunks = v.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a += x * 0.0;
        }
    }
    let mut total: f64 = acc.iter().sum();
    for x in rest {
        total += x * 0.0;
    }
    total == 0.0
}

/// The largest `|v_i|` (0 for none; NaN entries are passed over, as by
/// `f64::max`). Eight running maxima instead of one: each `max` waits for
/// the last one (4 cycles), and over S1's 1,140 rows that chain was a third
/// of the residuals' time. Maxima are exact, so the result is the same.
pub fn max_abs(v: &[f64]) -> f64 {
    fold_lanes(v, v, |x, _| x.abs(), f64::max)
}

/// The largest `a_i b_i` (0 for none), as [`max_abs`].
pub fn max_product(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    fold_lanes(a, b, |x, y| x * y, f64::max)
}

/// `sum |a_i b_i|`, in eight lanes as [`max_abs`] (one running sum waits
/// 4 cycles per term: over S1's 1,140 rows, 2 us of every feedback's KKT
/// value).
pub fn sum_abs_products(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    fold_lanes(a, b, |x, y| (x * y).abs(), |s, v| s + v)
}

/// `combine` over the `term(a_i, b_i)`, starting from 0, in eight
/// independent lanes that are combined at the end.
#[inline(always)]
fn fold_lanes(a: &[f64], b: &[f64], term: impl Fn(f64, f64) -> f64, combine: impl Fn(f64, f64) -> f64) -> f64 {
    let mut acc = [0.0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (xa, xb) in ca.zip(cb) {
        for ((m, &x), &y) in acc.iter_mut().zip(xa).zip(xb) {
            *m = combine(*m, term(x, y));
        }
    }
    let mut m = acc.iter().fold(0.0f64, |m, &x| combine(m, x));
    for (&x, &y) in ra.iter().zip(rb) {
        m = combine(m, term(x, y));
    }
    m
}

/// The largest `a` in `(0, cap]` with `v + a dv >= 0` for `v >= 0` (an
/// interior point's step to the boundary): the least `v_i / -dv_i` over the
/// falling entries, or `cap`. Eight lanes each keep their least ratio as a
/// fraction and compare cross-multiplied, so the loop has neither a branch
/// nor a division (a running minimum dividing where an entry falls took
/// 2.6% of S1's time); one division per lane at the end. The result is the
/// least ratio up to its rounding; NaN entries are passed over.
pub fn step_to_boundary(v: &[f64], dv: &[f64], cap: f64) -> f64 {
    assert_eq!(v.len(), dv.len());
    let (mut num, mut den) = ([cap; 8], [1.0f64; 8]);
    // `-d > 0`: the entry falls, and `x / -d < num / den` replaces the
    // lane's fraction. `&`, not `&&`: both sides are evaluated, and the
    // lanes become one vector select instead of two branches each.
    #[inline(always)]
    fn lane(num: &mut f64, den: &mut f64, x: f64, d: f64) {
        let fall = -d;
        let take = (fall > 0.0) & (x * *den < *num * fall);
        *num = if take { x } else { *num };
        *den = if take { fall } else { *den };
    }
    let (cv, cd) = (v.chunks_exact(8), dv.chunks_exact(8));
    let (rv, rd) = (cv.remainder(), cd.remainder());
    for (xv, xd) in cv.zip(cd) {
        for l in 0..8 {
            lane(&mut num[l], &mut den[l], xv[l], xd[l]);
        }
    }
    for (&x, &d) in rv.iter().zip(rd) {
        lane(&mut num[0], &mut den[0], x, d);
    }
    num.iter().zip(&den).fold(cap, |a, (n, d)| a.min(n / d))
}

/// Columns up to this long are held in registers by the `*_sized` kernels
/// that accumulate a column (longer ones go through memory).
const REGISTER_COLUMN: usize = 16;

/// `P -= Y Y'` for column-major `P` (`n x n`) and `Y` (`n x k`). Each
/// column of `P` is summed in registers over the `k` columns of `Y`, in the
/// order of `k` column updates by [`axpy`] (the same rounding), instead of
/// `n k` loads and stores of it (see [`cholesky_sized`]).
#[inline(always)]
pub fn syrk_sub_sized(p: &mut [f64], y: &[f64], n: usize, k: usize) {
    assert!(p.len() >= n * n && y.len() >= n * k);
    if n > REGISTER_COLUMN {
        for yc in y[..n * k].chunks_exact(n) {
            for (j, pj) in p[..n * n].chunks_exact_mut(n).enumerate() {
                axpy(-yc[j], yc, pj);
            }
        }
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

/// `y += alpha x`.
#[inline(always)]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// `y += A x` for a column-major `A` with `rows` rows (`a.len() / rows`
/// columns) and `y` of length `rows`.
#[inline(always)]
pub fn gemv_add(a: &[f64], rows: usize, x: &[f64], y: &mut [f64]) {
    // `rows`, not `y.len()`: a compile-time stage size once inlined, so
    // the copies to and from the registers below are moves, not calls to
    // `memcpy` (1% of S2's step).
    assert_eq!(y.len(), rows);
    let m = rows;
    if m > REGISTER_COLUMN {
        for (col, &xj) in a.chunks_exact(rows).zip(x) {
            if xj != 0.0 {
                axpy(xj, col, y);
            }
        }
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

/// A matrix by its nonzero entries (column by column), rebuilt from a dense
/// one without allocating (the buffers hold every entry). The Riccati
/// recursion multiplies by the dynamics Jacobians `A_k`, `B_k` through it:
/// in S1 they are 80-90% structural zeros. Each product is one flat loop
/// over the entries: with one to three entries per column, a loop per
/// column would cost more in its set-up than in its arithmetic.
#[derive(Clone, Debug)]
pub struct SparseCols {
    nrows: usize,
    ncols: usize,
    /// Entries `..nnz` of these hold the nonzeros.
    row: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    nnz: usize,
}

impl SparseCols {
    /// Buffers for an `nrows x ncols` matrix.
    pub fn new(nrows: usize, ncols: usize) -> Self {
        let cap = nrows * ncols;
        SparseCols { nrows, ncols, row: vec![0; cap], col: vec![0; cap], val: vec![0.0; cap], nnz: 0 }
    }

    /// Takes the nonzeros of `m` (same shape). Returns whether they are
    /// all finite (see [`SparseCols::gather_sized`]).
    #[cfg(test)]
    pub fn gather(&mut self, m: &DMatrix<f64>) -> bool {
        self.gather_sized(m.as_slice(), m.shape())
    }

    /// [`SparseCols::gather`] from a column-major slice of `shape` (see
    /// [`cholesky_sized`]). Returns whether every entry of `m` is finite:
    /// a NaN or an infinity is not zero, so it is among the gathered
    /// values, which are checked right after they are copied (a check of
    /// the dense matrix would read all of it once more).
    #[inline(always)]
    pub fn gather_sized(&mut self, m: &[f64], shape: (usize, usize)) -> bool {
        assert!(shape == (self.nrows, self.ncols) && m.len() == shape.0 * shape.1);
        let rows = shape.0;
        // The pattern seldom changes from one linearization to the next:
        // where `m` has as many nonzeros as the last gather and each of its
        // places is still nonzero, the pattern is the same and only the
        // values are copied. The count vectorizes; the compaction below
        // carries its write position from entry to entry.
        let nonzeros = m.iter().fold(0usize, |c, &v| c + (v != 0.0) as usize);
        if nonzeros == self.nnz {
            let mut same = true;
            let places = self.row[..self.nnz].iter().zip(&self.col[..self.nnz]);
            for (v, (&i, &j)) in self.val[..self.nnz].iter_mut().zip(places) {
                *v = m[i + j * rows];
                same &= *v != 0.0;
            }
            if same {
                return all_finite(&self.val[..self.nnz]);
            }
        }
        // Branch-free compaction: every entry is written at the next free
        // place, which moves on only past a nonzero (half the instructions
        // of a test and three pushes per entry).
        let mut n = 0;
        for (j, col) in m.chunks_exact(rows.max(1)).enumerate() {
            for (i, &v) in col.iter().enumerate() {
                // SAFETY: `n` is at most the index `i + j * nrows` of this
                // entry, below the buffers' length `nrows * ncols`.
                unsafe {
                    *self.row.get_unchecked_mut(n) = i;
                    *self.col.get_unchecked_mut(n) = j;
                    *self.val.get_unchecked_mut(n) = v;
                }
                n += (v != 0.0) as usize;
            }
        }
        self.nnz = n;
        all_finite(&self.val[..n])
    }

    #[inline]
    fn entries(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        let n = self.nnz;
        self.row[..n].iter().zip(&self.col[..n]).zip(&self.val[..n]).map(|((&i, &j), &v)| (i, j, v))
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
        for (l, i, v) in self.entries() {
            // SAFETY: as in `mul_vec_add`.
            unsafe { *y.get_unchecked_mut(i) += v * x.get_unchecked(l) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    /// A dense test matrix with some zeros (the kernels skip them).
    fn test_matrix(rows: usize, cols: usize, seed: usize) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |i, j| {
            let h = (i * 7 + j * 13 + seed * 5) % 11;
            if h == 0 { 0.0 } else { h as f64 / 3.0 - 1.7 }
        })
    }

    #[test]
    fn register_kernels_match_nalgebra_on_both_paths() {
        // 12 and 16 columns in registers; 17 and 20 through memory.
        for (n, k) in [(1, 1), (4, 6), (12, 9), (16, 3), (17, 5), (20, 18)] {
            let y = test_matrix(n, k, 1);
            let p0 = test_matrix(n, n, 2);
            let mut p = p0.clone();
            syrk_sub_sized(p.as_mut_slice(), y.as_slice(), n, k);
            assert!((&p - (&p0 - &y * y.transpose())).amax() < 1e-12, "syrk {n} x {k}");

            let l = test_matrix(k, k, 3).lower_triangle() + DMatrix::identity(k, k) * 4.0;
            let s0 = test_matrix(n, k, 4);
            let mut sol = s0.clone();
            let inv_diag: Vec<f64> = (0..k).map(|c| 1.0 / l[(c, c)]).collect();
            solve_right_lower_t_sized(sol.as_mut_slice(), l.as_slice(), &inv_diag, n, k);
            assert!((&sol * l.transpose() - &s0).amax() < 1e-12, "Y L' = S, {n} x {k}");

            let a = test_matrix(n, k, 5);
            let x = DVector::from_fn(k, |i, _| if i % 3 == 1 { 0.0 } else { i as f64 - 1.5 });
            let mut yv = DVector::from_fn(n, |i, _| i as f64 * 0.25);
            let want = &yv + &a * &x;
            gemv_add(a.as_slice(), n, x.as_slice(), yv.as_mut_slice());
            assert!((yv - want).amax() < 1e-12, "gemv {n} x {k}");

            // A sparse factor with an empty column between full ones.
            let mut s = test_matrix(k, k, 6);
            s.column_mut(k / 2).fill(0.0);
            let mut sp = SparseCols::new(k, k);
            sp.gather(&s);
            let d = test_matrix(n, k, 7);
            let mut out = DMatrix::from_element(n, k, 9.0);
            sp.left_mul_into(d.as_slice(), n, out.as_mut_slice());
            assert!((out - &d * &s).amax() < 1e-12, "D S, {n} x {k}");
        }
    }

    #[test]
    fn left_mul_into_zeroes_the_columns_without_entries() {
        // Empty first and last columns, and a matrix without entries, into
        // an output full of other values, with its columns in registers.
        let d = test_matrix(12, 5, 10);
        let mut s = test_matrix(5, 6, 11);
        s.column_mut(0).fill(0.0);
        s.column_mut(5).fill(0.0);
        for m in [s, DMatrix::zeros(5, 6)] {
            let mut sp = SparseCols::new(5, 6);
            sp.gather(&m);
            let mut out = DMatrix::from_element(12, 6, 9.0);
            sp.left_mul_into(d.as_slice(), 12, out.as_mut_slice());
            assert!((out - &d * &m).amax() < 1e-12);
        }
    }

    #[test]
    fn gather_follows_values_and_patterns() {
        let d = test_matrix(3, 4, 8);
        let check = |sp: &SparseCols, m: &DMatrix<f64>| {
            let mut out = DMatrix::zeros(3, 4);
            sp.left_mul_into(d.as_slice(), 3, out.as_mut_slice());
            assert_eq!(out, &d * m);
        };
        let mut sp = SparseCols::new(4, 4);
        let mut m = DMatrix::from_fn(4, 4, |i, j| if i == j { 1.0 + i as f64 } else { 0.0 });
        sp.gather(&m);
        check(&sp, &m);
        // Same pattern, new values; then as many nonzeros in other places;
        // then one more, and one fewer.
        m *= -2.0;
        sp.gather(&m);
        check(&sp, &m);
        m[(3, 3)] = 0.0;
        m[(0, 3)] = 5.0;
        sp.gather(&m);
        check(&sp, &m);
        m[(2, 0)] = -1.0;
        sp.gather(&m);
        check(&sp, &m);
        m[(0, 0)] = 0.0;
        m[(2, 0)] = 0.0;
        sp.gather(&m);
        check(&sp, &m);
    }

    #[test]
    fn lane_maxima_match_a_running_maximum() {
        for len in [0, 1, 7, 8, 9, 23, 64, 1140] {
            let a: Vec<f64> = (0..len).map(|i| ((i * 37 % 101) as f64 - 50.0) * 1.5f64.powi((i % 7) as i32)).collect();
            let b: Vec<f64> = (0..len).map(|i| (i % 13) as f64 - 4.0).collect();
            assert_eq!(max_abs(&a), a.iter().fold(0.0f64, |m, x| m.max(x.abs())), "{len}");
            let want = a.iter().zip(&b).fold(0.0f64, |m, (x, y)| m.max(x * y));
            assert_eq!(max_product(&a, &b), want, "{len}");
            let sum: f64 = a.iter().zip(&b).map(|(x, y)| (x * y).abs()).sum();
            assert!((sum_abs_products(&a, &b) - sum).abs() <= 1e-13 * sum.max(1.0), "{len}");
        }
        // NaN entries are passed over, as by f64::max.
        assert_eq!(max_abs(&[1.0, f64::NAN, -3.0, 2.0, 0.0, 0.0, 0.0, 0.0, f64::NAN]), 3.0);
    }

    #[test]
    fn step_to_boundary_is_the_least_ratio() {
        for len in [0, 1, 7, 8, 9, 23, 64, 1140] {
            let v: Vec<f64> = (0..len).map(|i| 1e-3 + (i * 37 % 101) as f64 * 1.5f64.powi((i % 7) as i32)).collect();
            let dv: Vec<f64> = (0..len).map(|i| ((i * 53 % 29) as f64 - 20.0) * 0.7).collect();
            let want = v.iter().zip(&dv).filter(|(_, &d)| d < 0.0).fold(1e12f64, |a, (x, d)| a.min(-x / d));
            let got = step_to_boundary(&v, &dv, 1e12);
            assert!((got - want).abs() <= 1e-15 * want, "{len}: {got} against {want}");
            // The step it gives keeps every entry non-negative (to rounding).
            assert!(v.iter().zip(&dv).all(|(x, d)| x + got * d >= -1e-12 * x.abs()), "{len}");
        }
        // Nothing falls: the cap; NaN entries are passed over.
        assert_eq!(step_to_boundary(&[1.0, 2.0], &[0.0, 3.0], 7.0), 7.0);
        let (v, dv) = ([1.0, f64::NAN, 4.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0], [f64::NAN, -1.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0, -4.0]);
        assert_eq!(step_to_boundary(&v, &dv, 1e12), 0.5);
    }

    #[test]
    fn all_finite_finds_every_non_finite_entry() {
        assert!(all_finite(&[]));
        let ok: Vec<f64> = (0..19).map(|i| [1e308, -1e308, 5e-324, 0.0, -3.5][i % 5]).collect();
        assert!(all_finite(&ok));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for at in 0..ok.len() {
                let mut v = ok.clone();
                v[at] = bad;
                assert!(!all_finite(&v), "{bad} at {at}");
            }
        }
    }

    #[test]
    fn factorizations_match_nalgebra() {
        let b = DMatrix::from_fn(5, 3, |i, j| ((i * 7 + j * 3) % 5) as f64 - 1.5 + if i == j { 3.0 } else { 0.0 });
        let spd = b.transpose() * &b + DMatrix::identity(3, 3);
        let mut inv = spd.clone();
        let mut work = DMatrix::zeros(3, 3);
        assert!(spd_inverse_in_place(&mut inv, &mut work));
        assert!((&inv * &spd - DMatrix::<f64>::identity(3, 3)).amax() < 1e-12);
        let mut a = b.clone();
        let mut rhs = nalgebra::DVector::from_fn(5, |i, _| i as f64 - 2.0);
        let want_rhs = rhs.clone();
        householder_qr_in_place(&mut a, &mut rhs);
        let r = a.rows(0, 3).upper_triangle();
        // R'R = B'B, and the least-squares solution agrees.
        assert!((r.transpose() * &r - b.transpose() * &b).amax() < 1e-12);
        let x = r.solve_upper_triangular(&rhs.rows(0, 3).into_owned()).unwrap();
        let x_ref = (b.transpose() * &b).cholesky().unwrap().solve(&(b.transpose() * want_rhs));
        assert!((x - x_ref).amax() < 1e-10);
    }

    #[test]
    fn spd_inverse_on_both_paths() {
        for n in [1, 4, 9, 16, 17, 20] {
            let b = test_matrix(n + 2, n, 9);
            let spd = b.transpose() * &b + DMatrix::identity(n, n);
            let mut inv = spd.clone();
            let mut work = DMatrix::zeros(n, n);
            assert!(spd_inverse_in_place(&mut inv, &mut work));
            assert!((&inv * &spd - DMatrix::<f64>::identity(n, n)).amax() < 1e-10, "{n}");
            assert_eq!(inv, inv.transpose(), "{n}");
            let mut indefinite = spd.clone();
            indefinite[(n - 1, n - 1)] = -1.0;
            assert!(!spd_inverse_in_place(&mut indefinite, &mut work), "{n}");
        }
    }

    #[test]
    fn kernels_match_nalgebra() {
        let a = DMatrix::from_fn(7, 9, |i, j| ((i * 3 + j * 5) % 7) as f64 - 3.0);
        let b = DMatrix::from_fn(9, 6, |i, j| if (i + j) % 3 == 0 { 0.0 } else { (i as f64) * 0.5 - j as f64 });
        let mut c = DMatrix::from_element(7, 6, 1.0);
        gemm(2.0, &a, &b, 0.5, &mut c);
        let want = 2.0 * &a * &b + DMatrix::from_element(7, 6, 0.5);
        assert!((c - want).amax() < 1e-12);
        let b2 = DMatrix::from_fn(7, 4, |i, j| (i * j) as f64 - 2.0);
        let mut c2 = DMatrix::from_element(9, 4, 2.0);
        gemm_tn(-1.0, &a, &b2, 1.0, &mut c2);
        let want2 = -a.transpose() * &b2 + DMatrix::from_element(9, 4, 2.0);
        assert!((c2 - want2).amax() < 1e-12);
    }

    #[test]
    fn sparse_and_triangular_kernels_match_nalgebra() {
        let s = DMatrix::from_fn(6, 4, |i, j| if (i + 2 * j) % 3 == 0 { (i + j) as f64 - 2.5 } else { 0.0 });
        let mut sp = SparseCols::new(6, 4);
        sp.gather(&s);
        let d = DMatrix::from_fn(5, 6, |i, j| (i * 2 + j) as f64 * 0.3 - 1.0);
        let mut out = DMatrix::zeros(5, 4);
        sp.left_mul_into(d.as_slice(), 5, out.as_mut_slice());
        assert!((&out - &d * &s).amax() < 1e-12);
        let mut acc = DMatrix::from_element(5, 4, 1.0);
        sp.left_mul_add(d.as_slice(), 5, acc.as_mut_slice());
        assert!((&acc - (&d * &s + DMatrix::from_element(5, 4, 1.0))).amax() < 1e-12);
        let mut dt = DMatrix::zeros(6, 5);
        transpose_sized(d.as_slice(), (5, 6), dt.as_mut_slice());
        assert_eq!(dt, d.transpose());
        let x = nalgebra::DVector::from_fn(4, |i, _| i as f64 - 1.0);
        let mut y = nalgebra::DVector::from_element(6, 0.5);
        sp.mul_vec_add(x.as_slice(), y.as_mut_slice());
        assert!((&y - (&s * &x + nalgebra::DVector::from_element(6, 0.5))).amax() < 1e-12);
        let mut z = nalgebra::DVector::zeros(4);
        sp.tr_mul_vec_add(y.as_slice(), z.as_mut_slice());
        assert!((&z - s.transpose() * &y).amax() < 1e-12);
        let b = DMatrix::from_fn(4, 4, |i, j| ((i * 5 + j * 3) % 4) as f64 + if i == j { 4.0 } else { 0.0 });
        let spd = b.transpose() * &b;
        let mut l = spd.clone();
        let mut inv = [0.0; 4];
        assert!(cholesky_inv_sized(l.as_mut_slice(), 4, &mut inv));
        let mut check = spd.clone();
        assert!(cholesky_in_place(&mut check));
        assert_eq!(l, check, "the same factor with or without its reciprocals");
        assert!((0..4).all(|i| inv[i] == 1.0 / l[(i, i)]));
        let rhs = [1.0, -2.0, 0.5, 3.0];
        let mut v = rhs;
        solve_lower_sized(l.as_slice(), &inv, 4, &mut v);
        solve_lower_t_sized(l.as_slice(), &inv, 4, &mut v);
        let want = spd.clone().cholesky().unwrap().solve(&nalgebra::DVector::from_column_slice(&rhs));
        assert!((nalgebra::DVector::from_column_slice(&v) - want).amax() < 1e-12);
        let mut g = nalgebra::DVector::zeros(6);
        gemv_add(d.transpose().as_slice(), 6, &[1.0, 0.0, 2.0, -1.0, 0.5], g.as_mut_slice());
        let want_g = d.transpose() * nalgebra::DVector::from_column_slice(&[1.0, 0.0, 2.0, -1.0, 0.5]);
        assert!((&g - want_g).amax() < 1e-12);
        let mut h = nalgebra::DVector::zeros(5);
        gemv_t_add(d.transpose().as_slice(), 6, g.as_slice(), h.as_mut_slice());
        assert!((&h - &d * &g).amax() < 1e-12);
    }
}
