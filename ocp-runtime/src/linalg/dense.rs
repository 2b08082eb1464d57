//! Kernels on nalgebra matrices and views, for the condensing, the
//! linearization and the estimators: nalgebra's `gemm` hands blocks larger
//! than 5x5 to `matrixmultiply`, which allocates packing buffers on every
//! call; the real-time path must not, and its blocks are small. These work
//! in place and skip zero entries of the right factor, so the structural
//! zeros of the model's Jacobians cost nothing.

use super::sized::{cholesky_sized, spd_inverse_sized};
#[allow(unused_imports, reason = "the float methods of `libm`, used only without std")]
use crate::math::Float as _;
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

/// Inverts a symmetric positive definite `a` in place, with `work` (same
/// size) as scratch; false (and `a` unspecified) if it is not positive definite.
pub fn spd_inverse_in_place(a: &mut DMatrix<f64>, work: &mut DMatrix<f64>) -> bool {
    assert_eq!(a.shape(), work.shape());
    let n = a.nrows();
    spd_inverse_sized(a.as_mut_slice(), work.as_mut_slice(), n)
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

/// `dst = src` for matrices of the same shape, as one slice copy
/// (nalgebra's `copy_from` goes entry by entry).
#[inline]
pub fn copy_matrix(dst: &mut DMatrix<f64>, src: &DMatrix<f64>) {
    assert_eq!(dst.shape(), src.shape());
    dst.as_mut_slice().copy_from_slice(src.as_slice());
}
