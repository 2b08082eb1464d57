//! The symmetric eigenproblem on small column-major slices, without
//! allocation: cyclic Jacobi rotations, which are accurate to the last
//! digits on the stage blocks (tens of rows) where they are used.

#[allow(unused_imports, reason = "the float methods of `libm`, used only without std")]
use crate::math::Float as _;
/// Sweeps of [`symmetric_eigen_in_place`] before it gives up.
const MAX_SWEEPS: usize = 60;

/// Diagonalizes the symmetric `n x n` matrix `a` in place: its diagonal
/// becomes the eigenvalues and the columns of `v` (`n x n`) the
/// eigenvectors, `a = V diag(a) V'`. False if a value is not finite or
/// the rotations did not converge.
pub fn symmetric_eigen_in_place(a: &mut [f64], v: &mut [f64], n: usize) -> bool {
    let (a, v) = (&mut a[..n * n], &mut v[..n * n]);
    if !a.iter().all(|x| x.is_finite()) {
        return false;
    }
    v.fill(0.0);
    for i in 0..n {
        v[i * (n + 1)] = 1.0;
    }
    let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if scale == 0.0 {
        return true;
    }
    for _ in 0..MAX_SWEEPS {
        let off: f64 = (0..n).flat_map(|j| (0..j).map(move |i| (i, j))).map(|(i, j)| a[i + j * n].powi(2)).sum();
        if off.sqrt() <= 1e-15 * scale {
            return true;
        }
        for q in 1..n {
            for p in 0..q {
                let apq = a[p + q * n];
                if apq.abs() <= 1e-300 {
                    continue;
                }
                let (app, aqq) = (a[p * (n + 1)], a[q * (n + 1)]);
                // The rotation that zeroes a_pq (Golub & Van Loan, 8.5.2).
                let tau = (aqq - app) / (2.0 * apq);
                let t = tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt());
                let t = if tau == 0.0 { 1.0 } else { t };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k + p * n], a[k + q * n]);
                    a[k + p * n] = c * akp - s * akq;
                    a[k + q * n] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p + k * n], a[q + k * n]);
                    a[p + k * n] = c * apk - s * aqk;
                    a[q + k * n] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k + p * n], v[k + q * n]);
                    v[k + p * n] = c * vkp - s * vkq;
                    v[k + q * n] = s * vkp + c * vkq;
                }
            }
        }
    }
    false
}

/// Replaces the symmetric `n x n` matrix `a` by `V diag(f(lambda)) V'`,
/// its eigenvalues mapped by `f`, in the scratch `v` and `w` (`n x n`
/// each). False, leaving `a` unspecified, where the eigenproblem failed.
pub fn map_eigenvalues(a: &mut [f64], v: &mut [f64], w: &mut [f64], n: usize, f: impl Fn(f64) -> f64) -> bool {
    if !symmetric_eigen_in_place(a, v, n) {
        return false;
    }
    // w = V diag(f(lambda)), then a = w V'.
    for j in 0..n {
        let l = f(a[j * (n + 1)]);
        for i in 0..n {
            w[i + j * n] = v[i + j * n] * l;
        }
    }
    for j in 0..n {
        for i in 0..n {
            a[i + j * n] = (0..n).map(|k| w[i + k * n] * v[j + k * n]).sum();
        }
    }
    true
}
