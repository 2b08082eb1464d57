//! The centralized MPC of Chapter 6 (6.7)-(6.11) for three aerial robots
//! observed from one ground robot: S1 (`delta = 0.2`, `N_C = 20`) and S2
//! (`delta = 0.1`, `N_C = 30`).
//!
//! State per robot `(x, y, z, theta)` relative to the observing robot,
//! controls `(vx, vz, wz)` (the non-holonomic `vy = 0` is dropped, as
//! SCENARIOS.md allows), parameters the observing robot's speeds
//! `(vxo, vyo, vzo, wzo)` and a safety `margin` added to the collision
//! distances (for the estimation error: the MPC sees estimates, the robots
//! are where they are). Stage residual: the 12 states then the 9 controls;
//! terminal residual: the 12 states. References and the weights `Q`, `R`,
//! `P` of (6.15) are set at run time.

use ocp_macros::ocp;

/// Radius of a robot, `r_c`.
pub const RC: f64 = 0.225;
/// Radius of the observing robot, `r_p`.
pub const RP: f64 = 0.3;

macro_rules! aerial_mpc {
    ($(#[$doc:meta])* $name:ident, dt = $dt:tt, horizon = $n:tt) => {
        ocp! {
            $(#[$doc])*
            pub struct $name;
            horizon = $n;
            const delta = $dt, rc = 0.225, rp = 0.3, robots = 3;
            state x[robots], y[robots], z[robots], theta[robots];
            control vx[robots], vz[robots], wz[robots];
            param vxo, vyo, vzo, wzo, margin;
            // (6.1) with vy = 0, in Euler form (6.3).
            dynamics ode(euler, dt = delta) {
                for i in 0..robots {
                    der(x[i]) = vx[i] * cos(theta[i]) - vxo + y[i] * wzo;
                    der(y[i]) = vx[i] * sin(theta[i]) - vyo - x[i] * wzo;
                    der(z[i]) = vz[i] - vzo;
                    der(theta[i]) = wz[i] - wzo;
                }
            }
            // Rows in the order of the state and control vectors.
            stage_residual {
                for i in 0..robots { x[i]; } for i in 0..robots { y[i]; }
                for i in 0..robots { z[i]; } for i in 0..robots { theta[i]; }
                for i in 0..robots { vx[i]; } for i in 0..robots { vz[i]; } for i in 0..robots { wz[i]; }
            }
            terminal_residual {
                for i in 0..robots { x[i]; } for i in 0..robots { y[i]; }
                for i in 0..robots { z[i]; } for i in 0..robots { theta[i]; }
            }
            // (6.12): U on the controls (hard); X on the states is soft,
            // below, since the state at stage 0 is an estimate that may lie
            // outside X by more than one step can correct.
            bounds {
                for i in 0..robots {
                    -0.25 <= vx[i] <= 0.6;
                    -0.25 <= vz[i] <= 0.6;
                    -0.7 <= wz[i] <= 0.7;
                }
            }
            // (6.10) between each pair of observed robots, (6.11) to the
            // observing robot at the origin; stages 1..N. Soft, with an exact
            // penalty: estimates and references that violate them still give
            // a control, and the slack says by how much.
            path_constraints(with_terminal) {
                for i in 0..robots {
                    for j in i + 1..robots {
                        soft(l1 = 1e4, l2 = 1e3)
                            1.0 - (sq(x[i] - x[j]) + sq(y[i] - y[j]) + sq(z[i] - z[j])) / sq(2.0 * rc + margin) <= 0.0;
                    }
                }
                for i in 0..robots {
                    soft(l1 = 1e4, l2 = 1e3) 1.0 - (sq(x[i]) + sq(y[i]) + sq(z[i])) / sq(rc + rp + margin) <= 0.0;
                }
                for i in 0..robots {
                    soft(l1 = 1e4, l2 = 1e3) 0.0 <= x[i] <= 6.0;
                    soft(l1 = 1e4, l2 = 1e3) -3.0 <= y[i] <= 3.0;
                    soft(l1 = 1e4, l2 = 1e3) 0.0 <= z[i] <= 1.0;
                }
            }
        }
    };
}

aerial_mpc!(
    /// S1: `delta = 0.2`, `N_C = 20`.
    AerialMpcS1, dt = 0.2, horizon = 20
);
aerial_mpc!(
    /// S2, the 10 Hz loop: `delta = 0.1`, `N_C = 30`.
    AerialMpcS2, dt = 0.1, horizon = 30
);
