//! Reductions and updates over the vectors of the interior-point
//! iterations, in several lanes where one running sum would wait on the
//! previous addition.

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

/// Whether every entry is finite. `v * 0` is 0 for a finite `v` and NaN
/// otherwise, so eight independent sums of it vectorize where a fold over
/// `is_finite` did not.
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
/// the last one (4 cycles), a long chain over a thousand rows. Maxima are exact, so the result is the same.
pub fn max_abs(v: &[f64]) -> f64 {
    fold_lanes(v, v, |x, _| x.abs(), f64::max)
}

/// The largest `a_i b_i` (0 for none), as [`max_abs`].
pub fn max_product(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    fold_lanes(a, b, |x, y| x * y, f64::max)
}

/// `sum |a_i b_i|`, in eight lanes as [`max_abs`] (one running sum waits
/// 4 cycles per term).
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
/// nor a division; one division per lane at the end. The result is the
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

/// `y += alpha x`.
#[inline(always)]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}
