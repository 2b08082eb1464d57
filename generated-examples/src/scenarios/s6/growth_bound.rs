//! Section 4.5-4.6: the growth bound `B` of Theorem 4.4, the stability
//! index `alpha_{T,delta}` of Theorem 4.2 and the stabilizing horizon
//! `T^ = min {T = N delta : alpha_{T,delta} > 0}` (Fig. 4.3).
//!
//! The printed `c(t)` (4.15) and the maneuver it is derived from disagree:
//! the proof turns for `3 t_r` in Part III and ends Part IV at
//! `4 t_r + t_l + t_g`, while (4.15) gives Part III the interval
//! `[t_r + t_l, 2 t_r + t_l)` and Part IV `[2 t_r + t_l, 2 t_r + t_l + t_g)`
//! with the numerator of the longer maneuver. [`Reading`] computes both.

use std::f64::consts::PI;

/// The data of Section 4.6: weights of (4.9), `epsilon`, `W`, `X_0`, `delta`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MpfcSetting {
    /// Weight of the orientation error.
    pub q3: f64,
    /// Weight of `lambda`.
    pub qhat: f64,
    /// Weight of `v - v_ref`.
    pub r1: f64,
    /// Weight of `w - w_ref`.
    pub r2: f64,
    /// Weight of `g`.
    pub rhat: f64,
    /// `epsilon` of `Z_eps` (4.4).
    pub epsilon: f64,
    /// Speed bound `v_bar` (`u_bar_1`).
    pub v_max: f64,
    /// Turning-rate bound `omega_bar`.
    pub w_max: f64,
    /// Timing-law bound `g_bar`.
    pub g_max: f64,
    /// Half width `y_bar` of `X_0` in `y`.
    pub y_max: f64,
    /// The path's start `lambda_bar` (negative).
    pub lambda_min: f64,
    /// Sampling period `delta`.
    pub delta: f64,
}

impl MpfcSetting {
    /// Section 4.6 with the given `qhat` and `epsilon`: `q3 = 0.01`,
    /// `r1 = 0.1`, `r2 = q3 / 2`, `rhat = 0.1`, `W = [-4, 4] x [-pi/2,
    /// pi/2] x [0, 4]`, `X_0 = [-20, 0] x [-1, 1] x R`, `delta = 0.1`.
    pub fn thesis(qhat: f64, epsilon: f64) -> Self {
        let q3 = 0.01;
        MpfcSetting {
            q3,
            qhat,
            r1: 0.1,
            r2: q3 / 2.0,
            rhat: 0.1,
            epsilon,
            v_max: 4.0,
            w_max: PI / 2.0,
            g_max: 4.0,
            y_max: 1.0,
            lambda_min: -20.0,
            delta: 0.1,
        }
    }

    /// `g^` (4.7) for `rho = 0.6 sin(0.25 lambda)`: the largest `g` in
    /// `[0, g_bar]` whose reference speeds (4.6) stay in `U` along the
    /// whole path, on a grid of 20,001 values of `lambda`.
    pub fn largest_timing_speed(&self) -> f64 {
        let points = 20_000;
        (0..=points).fold(self.g_max, |g, i| {
            let lambda = self.lambda_min * i as f64 / points as f64;
            let (d1, d2) = (0.15 * (0.25 * lambda).cos(), -0.0375 * (0.25 * lambda).sin());
            let by_speed = self.v_max / (1.0 + d1 * d1).sqrt();
            let by_turn = if d2 == 0.0 { f64::INFINITY } else { self.w_max * (1.0 + d1 * d1) / d2.abs() };
            g.min(by_speed).min(by_turn)
        })
    }

    /// `(t_r, t_l, t_g)` of Theorem 4.4: a quarter turn, the box's
    /// diagonal, the whole path at `g^`.
    pub fn maneuver_times(&self) -> (f64, f64, f64) {
        let t_r = (PI / 2.0) / self.w_max;
        let t_l = (4.0 * self.y_max.powi(2) + (self.lambda_min + self.epsilon).powi(2)).sqrt() / self.v_max;
        (t_r, t_l, self.lambda_min.abs() / self.largest_timing_speed())
    }
}

/// Which `c(t)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reading {
    /// (4.15) as printed.
    Printed,
    /// (4.15) with the intervals of the maneuver in the proof: Part III
    /// turns 270 degrees at most in `3 t_r`, Part IV follows it.
    Maneuver,
}

/// `c(t)` of Theorem 4.4 under `reading`.
pub fn coefficient(set: &MpfcSetting, reading: Reading, times: (f64, f64, f64), t: f64) -> f64 {
    let (t_r, t_l, t_g) = times;
    let floor = set.qhat * set.epsilon.powi(2);
    let turn_start = 1.0 + set.q3 * PI.powi(2) * (t * t + 6.0 * t_r * t + 0.5) / (4.0 * t_r * t_r * floor);
    let drive = 1.0 + (set.q3 * (1.5 * PI).powi(2) + set.r1 * set.v_max.powi(2)) / floor;
    let along = |end: f64| ((end - t).powi(2) + set.rhat / set.qhat) / (t_g * t_g);
    match reading {
        Reading::Printed if t < t_r => turn_start,
        Reading::Printed if t < t_r + t_l => drive,
        Reading::Printed if t < 2.0 * t_r + t_l => {
            1.0 + set.q3 * PI.powi(2) * ((4.0 * t_r + t_l - t).powi(2) + 0.5) / (4.0 * t_r * t_r * floor)
        }
        Reading::Printed if t < 2.0 * t_r + t_l + t_g => along(4.0 * t_r + t_l + t_g),
        Reading::Maneuver if t < t_r => turn_start,
        Reading::Maneuver if t < t_r + t_l => drive,
        Reading::Maneuver if t < 4.0 * t_r + t_l => {
            let rate = 1.5 * PI / (3.0 * t_r);
            1.0 + (set.q3 * (rate * (4.0 * t_r + t_l - t)).powi(2) + set.r2 * rate * rate) / floor
        }
        Reading::Maneuver if t < 4.0 * t_r + t_l + t_g => along(4.0 * t_r + t_l + t_g),
        _ => 0.0,
    }
}

/// `alpha_{T,delta}` of Theorem 4.2 for `T = N delta`, `N = 2 ..`, up to
/// `t_max`: Fig. 4.3's curves. `B(t) = min(t, int_0^t c)` is integrated
/// on a grid of `h = 1e-4` s (midpoint rule); where `B(t) = t` the integral
/// of `1 / B` is the exact logarithm.
pub fn alpha_curve(set: &MpfcSetting, reading: Reading, t_max: f64) -> Vec<(f64, f64)> {
    let h = 1e-4;
    let n = (t_max / h).ceil() as usize;
    let times = set.maneuver_times();
    let mut bound = Vec::with_capacity(n + 1);
    let mut integral = 0.0;
    bound.push(0.0);
    for i in 0..n {
        integral += coefficient(set, reading, times, (i as f64 + 0.5) * h) * h;
        bound.push(((i + 1) as f64 * h).min(integral));
    }
    // inverse[i] = int_h^{i h} 1 / B.
    let mut inverse = vec![0.0; n + 1];
    for i in 1..n {
        let linear = bound[i] == i as f64 * h && bound[i + 1] == (i + 1) as f64 * h;
        let step = if linear { ((i + 1) as f64 / i as f64).ln() } else { 0.5 * (1.0 / bound[i] + 1.0 / bound[i + 1]) * h };
        inverse[i + 1] = inverse[i] + step;
    }
    let at = |t: f64| inverse[((t / h).round() as usize).min(n)];
    (2..)
        .map(|k| k as f64 * set.delta)
        .take_while(|&t| t <= t_max)
        .map(|t| {
            let long = (-(at(t) - at(set.delta))).exp();
            let last = (-(at(t) - at(t - set.delta))).exp();
            (t, 1.0 - long * last / ((1.0 - long) * (1.0 - last)))
        })
        .collect()
}

/// With `B(t) = t` on the whole horizon `alpha_{T,delta}` is exactly 0, and
/// its floating-point value is ~1e-15: this is the level taken as positive.
const ALPHA_FLOOR: f64 = 1e-9;

/// `T^`: the first `T = N delta <= t_max` with `alpha_{T,delta} > 0`.
pub fn stabilizing_horizon(set: &MpfcSetting, reading: Reading, t_max: f64) -> Option<f64> {
    alpha_curve(set, reading, t_max).into_iter().find(|&(_, a)| a > ALPHA_FLOOR).map(|(t, _)| t)
}

/// The thesis's `T^` (Section 4.6), used for its closed loops.
pub const THESIS_HORIZON: f64 = 7.5;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_speed_is_set_by_the_speed_bound() {
        // |rho'| <= 0.15: g^ = 4 / sqrt(1.0225); the turn bound is far away.
        let g = MpfcSetting::thesis(20.0, 2.0).largest_timing_speed();
        assert!((g - 4.0 / 1.0225f64.sqrt()).abs() < 1e-9, "{g}");
    }

    #[test]
    fn the_identity_bound_certifies_nothing() {
        // c(t) >= 1 for the first seconds, so B(t) = t there and alpha is 0.
        let set = MpfcSetting::thesis(20.0, 2.0);
        let curve = alpha_curve(&set, Reading::Printed, 3.0);
        assert!(curve.iter().all(|&(_, a)| a.abs() < ALPHA_FLOOR), "{:?}", &curve[..5]);
    }
}
