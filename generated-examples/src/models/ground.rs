//! S3 (Section 6.6): two ground robots observed from a stationary ground
//! robot. The planar versions of the Chapter 6 MPC and MHE: `z`, `vz`,
//! `vzo` and the elevation dropped.

use ocp_macros::{mhe, ocp};

/// Radius of a robot, `r_c`, in S3.
pub const RC: f64 = 0.5;
/// Radius of the observing robot, `r_p`.
pub const RP: f64 = 0.3;

ocp! {
    /// The centralized MPC of S3: 2 ground robots, `delta = 0.1`, `N_C = 30`.
    /// State `(x[0..2], y[0..2], theta[0..2])`, controls `(vx[0..2], wz[0..2])`,
    /// parameters the observer's speeds `(vxo, vyo, vzo, wzo)` (`vzo` unused)
    /// and the collision distances' safety `margin`.
    pub struct GroundMpcS3;
    horizon = 30;
    const delta = 0.1, rc = 0.5, rp = 0.3, robots = 2;
    state x[robots], y[robots], theta[robots];
    control vx[robots], wz[robots];
    param vxo, vyo, vzo, wzo, margin;
    dynamics ode(euler, dt = delta) {
        for i in 0..robots {
            der(x[i]) = vx[i] * cos(theta[i]) - vxo + y[i] * wzo;
            der(y[i]) = vx[i] * sin(theta[i]) - vyo - x[i] * wzo;
            der(theta[i]) = wz[i] - wzo;
        }
    }
    // Rows in the order of the state and control vectors.
    stage_residual {
        for i in 0..robots { x[i]; } for i in 0..robots { y[i]; } for i in 0..robots { theta[i]; }
        for i in 0..robots { vx[i]; } for i in 0..robots { wz[i]; }
    }
    terminal_residual { for i in 0..robots { x[i]; } for i in 0..robots { y[i]; } for i in 0..robots { theta[i]; } }
    // U hard; X soft (below), as in the aerial MPC.
    bounds {
        for i in 0..robots {
            -0.25 <= vx[i] <= 0.6;
            -0.7 <= wz[i] <= 0.7;
        }
    }
    path_constraints(with_terminal) {
        for i in 0..robots {
            for j in i + 1..robots {
                soft(l1 = 1e4, l2 = 1e3) 1.0 - (sq(x[i] - x[j]) + sq(y[i] - y[j])) / sq(2.0 * rc + margin) <= 0.0;
            }
        }
        for i in 0..robots {
            soft(l1 = 1e4, l2 = 1e3) 1.0 - (sq(x[i]) + sq(y[i])) / sq(rc + rp + margin) <= 0.0;
        }
        for i in 0..robots {
            soft(l1 = 1e4, l2 = 1e3) 0.0 <= x[i] <= 6.0;
            soft(l1 = 1e4, l2 = 1e3) -3.0 <= y[i] <= 3.0;
        }
    }
}

mhe! {
    /// The MHE of one ground robot's planar pose relative to the observer,
    /// `delta = 0.1`, `N_E = 30`; inputs `(vx, wz, vxo, wzo)`.
    pub struct GroundMhe30;
    window = 30;
    const delta = 0.1;
    state x, y, theta;
    input vx, wz, vxo, wzo;
    dynamics ode(euler, dt = delta) {
        der(x) = vx * cos(theta) - vxo + y * wzo;
        der(y) = vx * sin(theta) - x * wzo;
        der(theta) = wz - wzo;
    }
    measurement {
        sqrt(sq(x) + sq(y));
        angle atan2(y, x);
    }
    bounds {
        0.0 <= x <= 6.0;
        -3.0 <= y <= 3.0;
        -0.25 <= vx <= 0.6;
        -0.7 <= wz <= 0.7;
        -0.25 <= vxo <= 0.6;
        -0.7 <= wzo <= 0.7;
    }
}
