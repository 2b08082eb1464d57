//! S7 (Chapter 5): one robot of the occupancy-grid distributed MPC.
//!
//! Every robot holds its own solver of this declaration. Its target and the
//! other robots' occupied cells are online parameters, so one generated
//! solver serves every robot and every cell width `c`.

use ocp_macros::ocp;

/// Sampling period of Chapter 5 (seconds).
pub const DELTA: f64 = 0.5;
/// The number of other robots whose cells each robot avoids (`P - 1`).
pub const OTHERS: usize = 3;

/// `diag(q1, q2, q3, r1, r2)` of (5.4): `q = (1, 25, 1)`, `r = (0.2, 0.2)`.
pub const S7_WEIGHTS: [f64; 5] = [1.0, 25.0, 1.0, 0.2, 0.2];

/// Parameter vector of one stage: the target `(xr, yr, thr)`, the inflated
/// cell side `psi`, then the centres of the other robots' cells at that
/// stage's time, `x` coordinates first.
pub fn stage_parameters(target: &[f64; 3], psi: f64, centres: &[[f64; 2]; OTHERS]) -> [f64; 4 + 2 * OTHERS] {
    let mut p = [0.0; 4 + 2 * OTHERS];
    p[..3].copy_from_slice(target);
    p[3] = psi;
    for (j, c) in centres.iter().enumerate() {
        p[4 + j] = c[0];
        p[4 + OTHERS + j] = c[1];
    }
    p
}

/// Declares one robot's OCP; `$($soft)*` is empty for the hard coupling
/// rows and a `soft(..)` qualifier for their relaxation, so that the two
/// cannot drift apart.
macro_rules! grid_robot {
    ($(#[$doc:meta])* $name:ident, $($soft:tt)*) => {
        ocp! {
            $(#[$doc])*
            pub struct $name;
            horizon = 9;
            const delta = 0.5, others = 3, eps = 1e-6;
            state x, y, theta;
            control v, w;
            param xr, yr, thr, psi, cx[others], cy[others];
            dynamics ode(euler, dt = delta) {
                der(x) = v * cos(theta);
                der(y) = v * sin(theta);
                der(theta) = w;
            }
            stage_residual {
                sq(x - xr);
                y - yr;
                sq(theta - thr);
                sq(v);
                sq(w);
            }
            bounds {
                -6.0 <= x <= 6.0;
                -6.0 <= y <= 6.0;
                -1.0 <= v <= 1.0;
                -1.0 <= w <= 1.0;
            }
            // The squircle of side psi around the cell centre c: with beta the
            // direction from c, |(x, y) - c| >= psi sqrt(|cos beta| + |sin beta|) / 2^(3/4).
            // |cos beta| = |dx| / r and |sin beta| = |dy| / r, which is the thesis's
            // atan form without its singularity at dx = 0; |e| is sqrt(e^2 + eps).
            path_constraints(with_terminal) {
                for j in 0..others {
                    let dx = x - cx[j];
                    let dy = y - cy[j];
                    let r = sqrt(sq(dx) + sq(dy) + eps);
                    $($soft)* psi * sqrt((sabs(dx, eps) + sabs(dy, eps)) / r) / pow(2.0, 0.75) - r <= 0.0;
                }
            }
        }
    };
}

grid_robot! {
    /// OCP (5.5) of one robot: the Euler model (5.1), the quartic running
    /// cost (5.4) without terminal cost, `X = [-6, 6]^2 x R`,
    /// `U = [-1, 1]^2`, and a hard squircle row around each other robot's
    /// occupied cell at stages `1..=N`, as the thesis has them.
    GridRobot,
}

grid_robot! {
    /// [`GridRobot`] with its squircle rows relaxed by an exact penalty: the
    /// fallback where the hard problem has no solution the solver finds
    /// (a robot's own position can lie inside another's inflated cell after
    /// quantization). Where the hard problem is feasible near the guess, the
    /// penalty is large enough to give its solution.
    GridRobotRelaxed, soft(l1 = 1e4, l2 = 1e2)
}
