//! S5 (Chapter 3): the unicycle with the exact discretization (3.2), and the
//! quartic running cost (3.5) beside the quadratic one.
//!
//! Both costs share their weights `W = diag(q1, q2, q3, r1, r2)`, set at run
//! time (see [`s5_weights`]); only the residuals differ.

use ocp_macros::ocp;

/// Sample time of Chapter 3.
pub const DELTA: f64 = 0.25;

/// `W = diag(q1, q2, q3, r1, r2)` with `q1 = 1`, `q2 = 5`, `q3 = 0.1`,
/// `r1 = q1 delta / 2`, `r2 = q3 delta / 2`.
pub fn s5_weights() -> [f64; 5] {
    let (q1, q2, q3) = (1.0, 5.0, 0.1);
    [q1, q2, q3, q1 * DELTA / 2.0, q3 * DELTA / 2.0]
}

// The exact map (3.2). Near `w = 0` its derivative in `w` cancels
// catastrophically (an error of about `v eps / w^2`), so below |w| = 1e-3 the
// map is its Taylor series to second order in `w`: truncation below 1e-13 in
// value and 1e-9 in derivative, where the exact branch's rounding is 1e-10.
macro_rules! unicycle {
    ($(#[$doc:meta])* $name:ident, residuals { $($r:tt)* }) => {
        ocp! {
            $(#[$doc])*
            pub struct $name;
            horizon = 37;
            const delta = 0.25;
            state x, y, theta;
            control v, w;
            dynamics discrete(dt = delta) {
                let small = 1e-3;
                next(x) = x + if abs(w) < small {
                    v * delta * (cos(theta) - delta * w / 2.0 * sin(theta) - sq(delta * w) / 6.0 * cos(theta))
                } else {
                    v / w * (sin(theta + delta * w) - sin(theta))
                };
                next(y) = y + if abs(w) < small {
                    v * delta * (sin(theta) + delta * w / 2.0 * cos(theta) - sq(delta * w) / 6.0 * sin(theta))
                } else {
                    v / w * (cos(theta) - cos(theta + delta * w))
                };
                next(theta) = theta + delta * w;
            }
            stage_residual { $($r)* }
            bounds {
                -2.0 <= x <= 2.0;
                -2.0 <= y <= 2.0;
                -0.6 <= v <= 0.6;
                -PI / 4.0 <= w <= PI / 4.0;
            }
        }
    };
}

unicycle!(
    /// The quartic running cost (3.5): `q1 x^4 + q2 y^2 + q3 theta^4 + r1 v^4 + r2 w^4`.
    UnicycleQuartic,
    residuals { sq(x); y; sq(theta); sq(v); sq(w); }
);

unicycle!(
    /// The quadratic running cost `x' Q x + u' R u` beside it.
    UnicycleQuadratic,
    residuals { x; y; theta; v; w; }
);
