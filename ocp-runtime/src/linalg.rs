//! Small dense kernels for the per-stage blocks.
//!
//! nalgebra's `gemm` hands blocks larger than 5x5 to `matrixmultiply`,
//! which allocates packing buffers on every call; the real-time path must
//! not, and its blocks are small. These kernels work in place on views,
//! and skip zero entries of the right factor, so the structural zeros of
//! the model's Jacobians (a block-diagonal `A` in S1) cost nothing.

use nalgebra::{Dyn, Matrix, RawStorage, RawStorageMut};

type M<S> = Matrix<f64, Dyn, Dyn, S>;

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

/// `c = alpha a' b + beta c`.
pub fn gemm_tn<SA, SB, SC>(alpha: f64, a: &M<SA>, b: &M<SB>, beta: f64, c: &mut M<SC>)
where
    SA: RawStorage<f64, Dyn, Dyn>,
    SB: RawStorage<f64, Dyn, Dyn>,
    SC: RawStorageMut<f64, Dyn, Dyn>,
{
    debug_assert_eq!(a.nrows(), b.nrows());
    debug_assert_eq!((a.ncols(), b.ncols()), c.shape());
    for j in 0..b.ncols() {
        let bj = b.column(j);
        for i in 0..a.ncols() {
            let d = alpha * a.column(i).dot(&bj);
            let cij = &mut c[(i, j)];
            *cij = if beta == 0.0 { d } else { d + beta * *cij };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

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
}
