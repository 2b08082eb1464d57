//! What the Chapter 6 scenarios share: reference trajectories and the
//! speeds that follow them exactly (flatness, SCENARIOS.md), the simulated
//! plant (the continuous model (6.1) by RK4, 10 sub-steps, zero-order hold)
//! and the noisy odometry and range/bearing readings.

use crate::models::RelativeMhe30;
use ocp_runtime::wrap_angle;
use ocp_runtime::OcpModel;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::PI;

/// A circle `x = cx + a sin(w t)`, `y = cy + a cos(w t)`, `z = zr`.
#[derive(Clone, Copy, Debug)]
pub struct Circle {
    /// Centre x.
    pub cx: f64,
    /// Centre y.
    pub cy: f64,
    /// Radius.
    pub a: f64,
    /// Angular rate [rad/s].
    pub w: f64,
    /// Altitude.
    pub z: f64,
}

/// The observing robot's speeds `(vxo, vyo, vzo, wzo)`.
pub type Observer = [f64; 4];

impl Circle {
    /// `(x, y, z)` and their time derivatives at `t`.
    pub fn position(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let (s, c) = (self.w * t).sin_cos();
        ([self.cx + self.a * s, self.cy + self.a * c, self.z], [self.a * self.w * c, -self.a * self.w * s, 0.0])
    }

    /// The heading that follows the circle, before unwrapping.
    fn heading(&self, t: f64, o: &Observer) -> f64 {
        let ([x, y, _], [xd, yd, _]) = self.position(t);
        (yd + x * o[3]).atan2(xd + o[0] - y * o[3])
    }

    /// The reference state `(x, y, z, theta)` at `t`, `theta` unwrapped to
    /// lie within pi of `theta_prev`.
    pub fn state(&self, t: f64, o: &Observer, theta_prev: f64) -> [f64; 4] {
        let ([x, y, z], _) = self.position(t);
        let raw = self.heading(t, o);
        let theta = raw + 2.0 * PI * ((theta_prev - raw) / (2.0 * PI)).round();
        [x, y, z, theta]
    }

    /// The speeds `(vx, vz, wz)` that follow the reference exactly at `t`
    /// (`vy = 0`): `theta_r'` by a central difference with step 1e-4 s.
    pub fn speeds(&self, t: f64, o: &Observer) -> [f64; 3] {
        let ([x, y, _], [xd, yd, zd]) = self.position(t);
        let vx = (xd + o[0] - y * o[3]).hypot(yd + x * o[3]);
        let h = 1e-4;
        let dtheta = wrap_angle(self.heading(t + h, o) - self.heading(t - h, o)) / (2.0 * h);
        [vx, zd + o[2], dtheta + o[3]]
    }
}

/// S1's references for case 1 or 2 (SCENARIOS.md).
pub fn s1_references(case: usize) -> [Circle; 3] {
    let w = if case == 2 { [0.2, 0.1, 0.12] } else { [0.22, 0.13, 0.14] };
    [
        Circle { cx: 4.0, cy: 0.0, a: 1.5, w: w[0], z: 0.5 },
        Circle { cx: 2.0, cy: -1.0, a: 1.5, w: w[1], z: 0.5 },
        Circle { cx: 2.0, cy: 0.5, a: 1.5, w: w[2], z: 0.5 },
    ]
}

/// S1's observing robot: case 1 `vxo = 0.1`, case 2 also `wzo = -0.05`.
pub fn s1_observer(case: usize) -> Observer {
    if case == 2 {
        [0.1, 0.0, 0.0, -0.05]
    } else {
        [0.1, 0.0, 0.0, 0.0]
    }
}

/// The true relative state through one sample: the continuous model (6.1)
/// with `vy = vyo = 0` by RK4, 10 sub-steps, inputs held. `u` is the
/// observed robot's `(vx, vz, wz)`, `o` the observer's speeds.
pub fn plant_step(x: &mut [f64; 4], u: &[f64; 3], o: &Observer, delta: f64) {
    let inputs = [u[0], u[1], u[2], o[0], o[2], o[3]];
    let f = |x: &[f64; 4]| {
        let mut d = [0.0; 4];
        // The MHE model's ODE is (6.1) with vy = vyo = 0; vyo enters (6.1) as -vyo in ydot.
        RelativeMhe30::ode(x, &inputs, &[], &mut d).expect("sizes are fixed");
        d[1] -= o[1];
        d
    };
    let h = delta / 10.0;
    for _ in 0..10 {
        let k1 = f(x);
        let x2 = std::array::from_fn(|i| x[i] + h / 2.0 * k1[i]);
        let k2 = f(&x2);
        let x3 = std::array::from_fn(|i| x[i] + h / 2.0 * k2[i]);
        let k3 = f(&x3);
        let x4 = std::array::from_fn(|i| x[i] + h * k3[i]);
        let k4 = f(&x4);
        for i in 0..4 {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

/// The measurement (6.4) of a relative state: range, azimuth, elevation.
pub fn measure(x: &[f64; 4]) -> [f64; 3] {
    let rho = x[0].hypot(x[1]);
    [(rho * rho + x[2] * x[2]).sqrt(), x[1].atan2(x[0]), x[2].atan2(rho)]
}

/// Gaussian noise for the readings.
pub struct Noise {
    odometry_v: Normal<f64>,
    odometry_w: Normal<f64>,
    range: Normal<f64>,
    angle: Normal<f64>,
}

impl Noise {
    /// Odometry (6.13) and measurement noise of Table 6.1's case.
    pub fn new(sigma_r: f64, sigma_angle: f64) -> Self {
        Noise {
            odometry_v: Normal::new(0.0, 0.01).expect("positive"),
            odometry_w: Normal::new(0.0, 0.0873).expect("positive"),
            range: Normal::new(0.0, sigma_r).expect("positive"),
            angle: Normal::new(0.0, sigma_angle).expect("positive"),
        }
    }

    /// A noisy measurement, angles wrapped.
    pub fn measurement(&self, x: &[f64; 4], rng: &mut StdRng) -> [f64; 3] {
        let y = measure(x);
        [y[0] + self.range.sample(rng), wrap_angle(y[1] + self.angle.sample(rng)), wrap_angle(y[2] + self.angle.sample(rng))]
    }

    /// The odometry reading `(vx, vz, wz, vxo, vzo, wzo)` of commanded speeds.
    pub fn odometry(&self, u: &[f64; 3], o: &Observer, rng: &mut StdRng) -> [f64; 6] {
        [
            u[0] + self.odometry_v.sample(rng),
            u[1] + self.odometry_v.sample(rng),
            u[2] + self.odometry_w.sample(rng),
            o[0] + self.odometry_v.sample(rng),
            o[2] + self.odometry_v.sample(rng),
            o[3] + self.odometry_w.sample(rng),
        ]
    }
}
