//! S6 (Chapter 4): model predictive path following (MPFC) of the unicycle.
//!
//! The augmented state `z = (x, y, theta, lambda)` carries the path parameter
//! with the timing law (4.2) `lambda' = g`; the input is `w = (v, w, g)`. The
//! path is (4.5) with `rho(lambda) = 0.6 sin(0.25 lambda)`, the reference
//! speeds are (4.6a)-(4.6b) and the running cost is (4.9). The weights are set
//! at run time (see [`s6_weights`]) so that the objective is the rectangle
//! rule of `J_T`.

use ocp_macros::ocp;

/// Sampling period of Chapter 4 (seconds).
pub const DELTA: f64 = 0.1;
/// Prediction horizon `T = 7.5` s in samples.
pub const HORIZON: usize = 75;
/// `epsilon` of the state set `Z_eps` (4.4).
pub const EPSILON: f64 = 2.0;

/// The path (4.5): `p(lambda) = (lambda, rho, atan(rho'))`.
pub fn path_point(lambda: f64) -> [f64; 3] {
    let rho = 0.6 * (0.25 * lambda).sin();
    let drho = 0.15 * (0.25 * lambda).cos();
    [lambda, rho, drho.atan()]
}

/// `diag(q1, q2, q3, qhat, r1, r2, rhat)` of (4.9) times `delta`, in the
/// order of the residual rows: `q1 = q2 = 1e4`, `q3 = 0.01`, `qhat = 20`,
/// `r1 = 0.1`, `r2 = q3 / 2`, `rhat = 0.1`. With them the solver's objective
/// `sum_k delta l(z_k, w_k)` approximates the integral `J_T`.
pub fn s6_weights() -> [f64; 7] {
    let q3 = 0.01;
    [1e4, 1e4, q3, 20.0, 0.1, q3 / 2.0, 0.1].map(|q| q * DELTA)
}

/// Band `tau` within which the robot counts as on the path where `Z_eps`
/// asks for `x = p(lambda)` ([`PathFollowingOnPath`]; the declaration's
/// `band`, which must be a literal there).
pub const ON_PATH_BAND: f64 = 1e-3;

// One declaration, with or without the on-path rows of Z_eps.
macro_rules! path_following {
    ($(#[$doc:meta])* $name:ident, on_path { $($rows:tt)* }) => {
        ocp! {
            $(#[$doc])*
            pub struct $name;
            horizon = 75;
            const delta = 0.1, eps = 2.0, band = 1e-3, slope = 100.0;
            state x, y, theta, lambda;
            control v, w, g;
            dynamics ode(rk4, dt = delta, steps = 1) {
                der(x) = v * cos(theta);
                der(y) = v * sin(theta);
                der(theta) = w;
                der(lambda) = g;
            }
            stage_residual {
                let rho = 0.6 * sin(0.25 * lambda);
                let drho = 0.15 * cos(0.25 * lambda);
                let ddrho = -0.0375 * sin(0.25 * lambda);
                // x - p(lambda) and lambda, weighted by Q.
                x - lambda;
                y - rho;
                theta - atan(drho);
                lambda;
                // u - u_ref(lambda, g) from (4.6a)-(4.6b) and g, weighted by R.
                v - g * sqrt(1.0 + sq(drho));
                w - g * ddrho / (1.0 + sq(drho));
                g;
            }
            bounds {
                -20.0 <= x <= 0.0;
                -1.0 <= y <= 1.0;
                -20.0 <= lambda <= 0.0;
                -4.0 <= v <= 4.0;
                -PI / 2.0 <= w <= PI / 2.0;
                0.0 <= g <= 4.0;
            }
            // Z_eps (4.4) is a union: X_eps x [-20, -eps], or the path itself
            // once lambda > -eps. Its spatial hull is x <= max(-eps, lambda)
            // (continuous, with a kink at lambda = -eps): a hard row.
            path_constraints(with_terminal) {
                x - if lambda > -eps { lambda } else { -eps } <= 0.0;
                $($rows)*
            }
        }
    };
}

path_following!(
    /// MPFC (4.10) for the unicycle: RK4 on the augmented model (4.3), the
    /// running cost (4.9), `W = [-4, 4] x [-pi/2, pi/2] x [0, 4]`,
    /// `X_0 = [-20, 0] x [-1, 1] x R`, `lambda` in `[-20, 0]`, and the
    /// spatial hull of `Z_eps` (4.4). The on-path part of `Z_eps` is not
    /// imposed: with `q1 = q2 = 1e4` the robot is near the path anyway, and
    /// the loop measures how far (`S6Result::worst_path_error_near_end`).
    PathFollowing,
    on_path {}
);

path_following!(
    /// [`PathFollowing`] with the on-path part of `Z_eps` (4.4) imposed:
    /// `|x - p(lambda)| <= tau + K max(0, -eps - lambda)` per component,
    /// with `tau` = [`ON_PATH_BAND`] and `K = 100`. Exact
    /// equalities gated on `lambda` are degenerate at `lambda = -eps` and
    /// made the QPs fail (both back ends); a band of 1 mm is not, and below
    /// `lambda = -eps - 0.2` it is wider than `X_0`, so it binds only where
    /// the thesis's set does.
    PathFollowingOnPath,
    on_path {
        let widen = band + slope * if lambda > -eps { 0.0 } else { -eps - lambda };
        x - lambda - widen <= 0.0;
        lambda - x - widen <= 0.0;
        y - 0.6 * sin(0.25 * lambda) - widen <= 0.0;
        0.6 * sin(0.25 * lambda) - y - widen <= 0.0;
        theta - atan(0.15 * cos(0.25 * lambda)) - widen <= 0.0;
        atan(0.15 * cos(0.25 * lambda)) - theta - widen <= 0.0;
    }
);
