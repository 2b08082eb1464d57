//! Unit tests of the kernels against nalgebra and plain loops.

use super::*;
use alloc::vec::Vec;
use nalgebra::{DMatrix, DVector};

/// A dense test matrix with some zeros (the kernels skip them).
fn test_matrix(rows: usize, cols: usize, seed: usize) -> DMatrix<f64> {
    DMatrix::from_fn(rows, cols, |i, j| {
        let h = (i * 7 + j * 13 + seed * 5) % 11;
        if h == 0 {
            0.0
        } else {
            h as f64 / 3.0 - 1.7
        }
    })
}

#[test]
fn register_kernels_match_nalgebra_on_both_paths() {
    // 12 and 16 columns in registers; 17 and 20 through memory.
    for (n, k) in [(1, 1), (4, 6), (12, 9), (16, 3), (17, 5), (20, 18)] {
        let y = test_matrix(n, k, 1);
        let p0 = test_matrix(n, n, 2);
        let mut p = p0.clone();
        syrk_sub_sized(p.as_mut_slice(), y.as_slice(), n, k, &mut vec![0.0; n * k]);
        assert!((&p - (&p0 - &y * y.transpose())).amax() < 1e-12, "syrk {n} x {k}");
        // The same rounding as k column updates by axpy, on both paths.
        let mut by_axpy = p0.clone();
        for c in 0..k {
            for j in 0..n {
                axpy(-y[(j, c)], y.column(c).as_slice(), by_axpy.column_mut(j).as_mut_slice());
            }
        }
        assert_eq!(p, by_axpy, "syrk {n} x {k}");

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
        let mut sp = StageSparse::new((k, k), 1);
        sp.gather(0, &s);
        let d = test_matrix(n, k, 7);
        let mut out = DMatrix::from_element(n, k, 9.0);
        sp.stage(0).left_mul_into(d.as_slice(), n, out.as_mut_slice());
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
        let mut sp = StageSparse::new((5, 6), 1);
        sp.gather(0, &m);
        let mut out = DMatrix::from_element(12, 6, 9.0);
        sp.stage(0).left_mul_into(d.as_slice(), 12, out.as_mut_slice());
        assert!((out - &d * &m).amax() < 1e-12);
    }
}

#[test]
fn gather_follows_values_and_patterns() {
    let d = test_matrix(3, 4, 8);
    let check = |sp: &StageSparse, m: &DMatrix<f64>| {
        let mut out = DMatrix::zeros(3, 4);
        sp.stage(0).left_mul_into(d.as_slice(), 3, out.as_mut_slice());
        assert_eq!(out, &d * m);
    };
    let mut sp = StageSparse::new((4, 4), 1);
    let mut m = DMatrix::from_fn(4, 4, |i, j| if i == j { 1.0 + i as f64 } else { 0.0 });
    sp.gather(0, &m);
    check(&sp, &m);
    // Same pattern, new values; then as many nonzeros in other places;
    // then one more, and one fewer.
    m *= -2.0;
    sp.gather(0, &m);
    check(&sp, &m);
    m[(3, 3)] = 0.0;
    m[(0, 3)] = 5.0;
    sp.gather(0, &m);
    check(&sp, &m);
    m[(2, 0)] = -1.0;
    sp.gather(0, &m);
    check(&sp, &m);
    m[(0, 0)] = 0.0;
    m[(2, 0)] = 0.0;
    sp.gather(0, &m);
    check(&sp, &m);
}

#[test]
fn lane_maxima_match_a_running_maximum() {
    for len in [0, 1, 7, 8, 9, 23, 64, 1140] {
        let a: Vec<f64> = (0..len).map(|i| ((i * 37 % 101) as f64 - 50.0) * 1.5f64.powi(i % 7)).collect();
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
        let v: Vec<f64> = (0..len).map(|i| 1e-3 + (i * 37 % 101) as f64 * 1.5f64.powi(i % 7)).collect();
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
    let mut sp = StageSparse::new((6, 4), 1);
    sp.gather(0, &s);
    let d = DMatrix::from_fn(5, 6, |i, j| (i * 2 + j) as f64 * 0.3 - 1.0);
    let mut out = DMatrix::zeros(5, 4);
    sp.stage(0).left_mul_into(d.as_slice(), 5, out.as_mut_slice());
    assert!((&out - &d * &s).amax() < 1e-12);
    let mut acc = DMatrix::from_element(5, 4, 1.0);
    sp.stage(0).left_mul_add(d.as_slice(), 5, acc.as_mut_slice());
    assert!((&acc - (&d * &s + DMatrix::from_element(5, 4, 1.0))).amax() < 1e-12);
    let mut dt = DMatrix::zeros(6, 5);
    transpose_sized(d.as_slice(), (5, 6), dt.as_mut_slice());
    assert_eq!(dt, d.transpose());
    let x = nalgebra::DVector::from_fn(4, |i, _| i as f64 - 1.0);
    let mut y = nalgebra::DVector::from_element(6, 0.5);
    sp.stage(0).mul_vec_add(x.as_slice(), y.as_mut_slice());
    assert!((&y - (&s * &x + nalgebra::DVector::from_element(6, 0.5))).amax() < 1e-12);
    let mut z = nalgebra::DVector::zeros(4);
    sp.stage(0).tr_mul_vec_add(y.as_slice(), z.as_mut_slice());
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

#[test]
fn jacobi_eigenvalues_match_nalgebra_and_mapping_rebuilds_the_matrix() {
    for (n, seed) in [(1, 3), (2, 5), (5, 7), (9, 11), (14, 13)] {
        let b = test_matrix(n, n, seed);
        let a = &b + b.transpose() - DMatrix::identity(n, n) * 2.0;
        let mut work = a.clone();
        let mut v = vec![0.0; n * n];
        assert!(symmetric_eigen_in_place(work.as_mut_slice(), &mut v, n));
        let mut ours: Vec<f64> = (0..n).map(|i| work[(i, i)]).collect();
        let mut theirs: Vec<f64> = a.clone().symmetric_eigen().eigenvalues.iter().copied().collect();
        ours.sort_by(f64::total_cmp);
        theirs.sort_by(f64::total_cmp);
        for (o, t) in ours.iter().zip(&theirs) {
            assert!((o - t).abs() < 1e-12 * (1.0 + t.abs()), "n {n}: {o} against {t}");
        }
        // The identity map gives the matrix back; |.| gives a positive definite one.
        let mut w = vec![0.0; n * n];
        let mut same = a.clone();
        assert!(map_eigenvalues(same.as_mut_slice(), &mut v, &mut w, n, |l| l));
        assert!((&same - &a).amax() < 1e-12 * (1.0 + a.amax()));
        let mut mirrored = a.clone();
        assert!(map_eigenvalues(mirrored.as_mut_slice(), &mut v, &mut w, n, |l| l.abs().max(1e-4)));
        let min = mirrored.symmetric_eigen().eigenvalues.min();
        assert!(min > 1e-4 * 0.999, "n {n}: smallest eigenvalue {min}");
    }
    let mut bad = [f64::NAN, 0.0, 0.0, 1.0];
    let mut v = [0.0; 4];
    assert!(!symmetric_eigen_in_place(&mut bad, &mut v, 2));
}

/// A test matrix nearly full (marked `true`) and with only every eighth
/// entry kept (under a quarter nonzero: `false`).
fn dense_and_sparse(rows: usize, cols: usize, seed: usize) -> [(DMatrix<f64>, bool); 2] {
    let dense = test_matrix(rows, cols, seed);
    let mut sparse = dense.clone();
    sparse.iter_mut().enumerate().for_each(|(i, v)| *v *= (i % 8 == 0) as u8 as f64);
    [(dense, true), (sparse, false)]
}

/// `m` gathered into a `StageSparse` of its shape, one stage.
fn gathered(m: &DMatrix<f64>) -> StageSparse {
    let mut sp = StageSparse::new((m.nrows(), m.ncols()), 1);
    sp.gather(0, m);
    sp
}

#[test]
fn dense_factors_take_the_blocked_product_and_agree_exactly() {
    // Rows through every block height (8, 4, 2, 1) and columns through
    // both panel widths; the factor nearly full (dense) and sparser.
    for (rows, inner, cols) in [(18, 17, 6), (21, 21, 21), (33, 33, 3), (45, 17, 9), (19, 18, 2)] {
        let d = test_matrix(rows, inner, 12);
        for (s, blocked) in dense_and_sparse(inner, cols, 13) {
            let sp = gathered(&s);
            // Only a factor with more than 16 rows is kept dense.
            assert_eq!(sp.stage(0).is_dense(), blocked && inner > 16, "{rows} x {inner} x {cols}");
            let s = &s;
            let want = &d * s;
            let mut out = DMatrix::from_element(rows, cols, 9.0);
            sp.stage(0).left_mul_into(d.as_slice(), rows, out.as_mut_slice());
            assert!((&out - &want).amax() < 1e-12, "D S, {rows} x {inner} x {cols}");
            let before = out.clone();
            sp.stage(0).left_mul_add(d.as_slice(), rows, out.as_mut_slice());
            assert!((&out - (&before + &want)).amax() < 1e-12, "D S added, {rows} x {inner} x {cols}");
            // The sum of the entries' products in the same order: equal to
            // the last bit, zeros skipped or not.
            let mut by_entries = DMatrix::from_element(rows, cols, 9.0);
            for j in 0..cols {
                for l in 0..inner {
                    if s[(l, j)] != 0.0 {
                        for i in 0..rows {
                            by_entries[(i, j)] += d[(i, l)] * s[(l, j)];
                        }
                    }
                }
            }
            let mut added = DMatrix::from_element(rows, cols, 9.0);
            sp.stage(0).left_mul_add(d.as_slice(), rows, added.as_mut_slice());
            assert_eq!(added, by_entries, "{rows} x {inner} x {cols}");
        }
        // Products with vectors, S with `rows` rows (dense: through the
        // blocked kernels above 16 rows), exactly as summed by entries.
        for (s, blocked) in dense_and_sparse(rows, inner, 14) {
            let sp = gathered(&s);
            assert_eq!(sp.stage(0).is_dense(), blocked, "{rows} x {inner}");
            let s = &s;
            let x: Vec<f64> = (0..inner).map(|i| 0.3 * i as f64 - 1.1).collect();
            let xt: Vec<f64> = (0..rows).map(|i| 0.7 - 0.2 * i as f64).collect();
            let (mut y, mut yt) = (vec![0.5; rows + 2], vec![-0.25; inner + 1]);
            sp.stage(0).mul_vec_add(&x, &mut y);
            sp.stage(0).tr_mul_vec_add(&xt, &mut yt);
            let (mut want, mut want_t) = (vec![0.5; rows + 2], vec![-0.25; inner + 1]);
            for j in 0..inner {
                for i in 0..rows {
                    if s[(i, j)] != 0.0 {
                        want[i] += s[(i, j)] * x[j];
                        want_t[j] += s[(i, j)] * xt[i];
                    }
                }
            }
            assert_eq!((y, yt), (want, want_t), "{rows} x {inner}");
        }
    }
}
