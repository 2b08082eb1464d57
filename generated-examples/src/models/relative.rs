//! The MHE of one observed robot's pose relative to the observing robot,
//! (6.5)-(6.6): the relative motion model (6.1) in Euler form (6.3), and the
//! range/azimuth/elevation measurement (6.4).
//!
//! The non-holonomic `vy = 0` and `vyo = 0` are dropped from the estimated
//! inputs (SCENARIOS.md allows it): 6 inputs `(vx, vz, wz, vxo, vzo, wzo)`
//! instead of 8.

use ocp_macros::mhe;

/// `B = diag(sigma_r, sigma_phi, sigma_alpha)^-1` for a noise case of Table 6.1.
pub fn measurement_weights(sigma_r: f64, sigma_angle: f64) -> [f64; 3] {
    [1.0 / sigma_r, 1.0 / sigma_angle, 1.0 / sigma_angle]
}

/// Odometry standard deviations (6.13) of the inputs `(vx, vz, wz, vxo, vzo, wzo)`.
pub const INPUT_STD: [f64; 6] = [0.01, 0.01, 0.0873, 0.01, 0.01, 0.0873];

/// `C = diag(sigma of the odometry channels)^-1`.
pub fn input_weights() -> [f64; 6] {
    INPUT_STD.map(|s| 1.0 / s)
}

/// Table 6.1: `(sigma_r, sigma_phi = sigma_alpha)` of noise cases 1, 2, 3.
pub const NOISE_CASES: [(f64, f64); 3] = [(0.0068, 0.0036), (0.0167, 0.0175), (0.1466, 0.1)];

macro_rules! relative_mhe {
    ($(#[$doc:meta])* $name:ident, dt = $dt:tt, window = $n:tt $(, huber = [$kr:tt, $ka:tt])?) => {
        mhe! {
            $(#[$doc])*
            pub struct $name;
            window = $n;
            const delta = $dt;
            state x, y, z, theta;
            input vx, vz, wz, vxo, vzo, wzo;
            dynamics ode(euler, dt = delta) {
                der(x) = vx * cos(theta) - vxo + y * wzo;
                der(y) = vx * sin(theta) - x * wzo;
                der(z) = vz - vzo;
                der(theta) = wz - wzo;
            }
            measurement {
                $(huber($kr))? sqrt(sq(x) + sq(y) + sq(z));
                $(huber($ka))? angle atan2(y, x);
                $(huber($ka))? angle atan2(z, sqrt(sq(x) + sq(y)));
            }
            // (6.12): X on the states, U and W on the inputs.
            bounds {
                0.0 <= x <= 6.0;
                -3.0 <= y <= 3.0;
                0.0 <= z <= 1.0;
                -0.25 <= vx <= 0.6;
                -0.25 <= vz <= 0.6;
                -0.7 <= wz <= 0.7;
                -0.25 <= vxo <= 0.6;
                -0.25 <= vzo <= 0.6;
                -0.7 <= wzo <= 0.7;
            }
        }
    };
}

relative_mhe!(
    /// S1: `delta = 0.2`, `N_E = 20`.
    RelativeMhe20, dt = 0.2, window = 20
);
relative_mhe!(
    /// S2, S3, S4: `delta = 0.1`, `N_E = 30`.
    RelativeMhe30, dt = 0.1, window = 30
);
relative_mhe!(
    /// S1 with Huber measurement rows: thresholds of 3 sigma of the
    /// Chapter 6 loop's noise (Table 6.1 case 2) by default; set others with
    /// `Mhe::set_huber_thresholds`.
    RelativeMhe20Robust, dt = 0.2, window = 20, huber = [0.05, 0.0525]
);
relative_mhe!(
    /// S2 with Huber measurement rows: thresholds of 3 sigma of the
    /// Chapter 6 loop's noise (Table 6.1 case 2) by default; set others with
    /// `Mhe::set_huber_thresholds`.
    RelativeMhe30Robust, dt = 0.1, window = 30, huber = [0.05, 0.0525]
);

/// Huber thresholds of `k` standard deviations for a noise case of Table 6.1.
pub fn huber_thresholds(sigma_r: f64, sigma_angle: f64, k: f64) -> [f64; 3] {
    [k * sigma_r, k * sigma_angle, k * sigma_angle]
}

/// The initial guess (6.14) from the first measurement `(r, phi, alpha)`:
/// position in spherical coordinates, orientation 0.
pub fn initial_guess(y: &[f64]) -> [f64; 4] {
    let (r, phi, alpha) = (y[0], y[1], y[2]);
    [r * alpha.cos() * phi.cos(), r * alpha.cos() * phi.sin(), r * alpha.sin(), 0.0]
}
