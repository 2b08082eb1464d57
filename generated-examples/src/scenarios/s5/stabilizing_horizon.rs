//! Algorithm 3.2: the minimal stabilizing horizon `N̂` of the unicycle
//! without terminal cost, from the growth bounds `gamma_i` (3.14) that the
//! two maneuvers of Section 3.5 give, and the performance index (3.9).
//!
//! Everything here is the thesis's analysis, computed as printed: the
//! coefficient sequences (3.18), (3.19), (3.21) for starts far from the
//! origin (`N_2`) and (3.29) for starts near it (`N_1`), each reordered as
//! in the paragraphs before (3.22) and (3.30), and the radius `s` of `N_1`
//! chosen for each `N` to make `max(gamma_N^{N_1}, gamma_N^{N_2})` smallest.

use std::f64::consts::PI;

/// The data Algorithm 3.2 is given: bounds, weights and sample time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    /// Sample time `delta`; `1 / delta` must be a whole number.
    pub delta: f64,
    /// Weight of `x^4`.
    pub q1: f64,
    /// Weight of `y^2`.
    pub q2: f64,
    /// Weight of `theta^4`.
    pub q3: f64,
    /// Weight of `v^4`.
    pub r1: f64,
    /// Weight of `w^4`.
    pub r2: f64,
    /// Speed bound `v_bar`.
    pub v_max: f64,
    /// Turning-rate bound `omega_bar`.
    pub w_max: f64,
    /// Half width of the box `X` in `x`.
    pub x_max: f64,
    /// Half width of the box `X` in `y`.
    pub y_max: f64,
}

impl Setting {
    /// Section 3.6.1: `U = [-0.6, 0.6] x [-pi/4, pi/4]`, `X = [-2, 2]^2 x R`,
    /// `q1 = 1`, `q3 = 0.1`, `r1 = q1 delta / 2`, `r2 = q3 delta / 2`.
    /// Refuses a `delta` whose inverse is not a whole number (the maneuvers
    /// are built from whole seconds) and a `q2` that is not positive.
    pub fn thesis(delta: f64, q2: f64) -> Result<Self, String> {
        let (q1, q3) = (1.0, 0.1);
        let s =
            Setting { delta, q1, q2, q3, r1: q1 * delta / 2.0, r2: q3 * delta / 2.0, v_max: 0.6, w_max: PI / 4.0, x_max: 2.0, y_max: 2.0 };
        s.steps_per_second().ok_or_else(|| format!("1 / delta = {} is not a whole number", 1.0 / delta))?;
        if !(q2 > 0.0 && q2.is_finite()) {
            return Err(format!("q2 = {q2} must be positive"));
        }
        Ok(s)
    }

    /// `1 / delta`, when it is a whole number.
    pub fn steps_per_second(&self) -> Option<usize> {
        let n = (1.0 / self.delta).round();
        (n >= 1.0 && (n * self.delta - 1.0).abs() < 1e-9).then_some(n as usize)
    }

    /// Steps `k*` that turn the robot by `angle` at the bound `omega_bar`.
    fn turn_steps(&self, angle: f64) -> usize {
        ceil_steps(angle / (self.w_max.min(angle) * self.delta))
    }

    /// Steps `l*` of the far maneuver: from the farthest corner of `X` to
    /// the origin at `v_bar`.
    pub fn far_drive_steps(&self) -> usize {
        ceil_steps(self.x_max.hypot(self.y_max) / (self.v_max * self.delta))
    }

    /// Steps `l*` of the near maneuver: to the `y`-axis from `|x| = (s/q1)^(1/4)`.
    pub fn near_drive_steps(&self, s: f64) -> usize {
        let reach = (s / self.q1).powf(0.25);
        ceil_steps(reach / (self.v_max.min(reach) * self.delta))
    }

    /// `k*` of the far maneuver (a quarter turn).
    pub fn far_turn_steps(&self) -> usize {
        self.turn_steps(PI / 2.0)
    }

    /// `k*` of the near maneuver (a half turn).
    pub fn near_turn_steps(&self) -> usize {
        self.turn_steps(PI)
    }

    /// `c_k^{N_2}`, `k = 0 .. 3 k* + l*`, in the order of the maneuver for
    /// `theta_0 = 0`: wait, turn (3.18), drive (3.19), turn back (3.21).
    pub fn far_coefficients(&self, s: f64) -> Vec<f64> {
        let (k, l) = (self.far_turn_steps(), self.far_drive_steps());
        let turn = self.q3 * PI.powi(4) / (16.0 * (k as f64).powi(4) * s);
        let rate = 1.0 / (2.0 * self.delta.powi(3));
        let mut c = vec![1.0; k];
        c.extend((0..k).map(|i| 1.0 + turn * ((i as f64).powi(4) + rate)));
        let drive = (self.q3 * (PI / 2.0).powi(4) + self.r1 * self.v_max.powi(4)) / s;
        c.extend((0..l).map(|i| ((l - i) as f64 / l as f64).powi(2) + drive));
        c.extend((0..k).map(|i| turn * (((k - i) as f64).powi(4) + rate)));
        c
    }

    /// `c_k^{N_1}`, `k = 0 .. k* + l* + 4 / delta`, in the order of the
    /// maneuver for `theta_0 = 0`: wait (with the first drive step's excess
    /// carried by `c_0`), drive to the `y`-axis, then the four seconds of
    /// (3.28), each second's first step and the rest by (3.29).
    pub fn near_coefficients(&self, s: f64) -> Vec<f64> {
        let (k, l) = (self.near_turn_steps(), self.near_drive_steps(s));
        let per_second = self.steps_per_second().unwrap_or(1);
        let (q1, q2, q3, r1, r2) = (self.q1, self.q2, self.q3, self.r1, self.r2);
        let mut c = vec![1.0 + 1.0 / (2.0 * l as f64 * (l as f64 * self.delta).powi(3))];
        c.extend(std::iter::repeat_n(1.0, k - 1 + l));
        let a = ((s / q2).sqrt() + 1.5).powi(4) / 64.0;
        let first = [
            1.0 + (a * r1 + r2) / q2,
            9.0 / 16.0 + (q3 + r2 + (q1 + r1) * a) / q2,
            0.25 + (r2 + (16.0 * q1 + r1) * a) / q2,
            1.0 / 16.0 + (q3 + r2 + (q1 + r1) * a) / q2,
        ];
        let within = [(q1 * a + q3) / q2, 15.0 * q1 * a / q2, q3 / q2, 0.0];
        for n in 0..4 {
            c.push(first[n]);
            c.extend(std::iter::repeat_n(first[n] + within[n], per_second - 1));
        }
        c
    }

    /// The largest `l*(x0) = q1 x^4 + q2 y^2` on `X`: beyond it `N_2` is empty.
    pub fn largest_radius(&self) -> f64 {
        self.q1 * self.x_max.powi(4) + self.q2 * self.y_max.powi(2)
    }
}

fn ceil_steps(x: f64) -> usize {
    // A ratio that is whole up to rounding (pi / (pi / 4)) is that whole number.
    (x - 1e-9).ceil().max(1.0) as usize
}

/// `gamma_i = sum_{n < i} c̄_n` for `i = 0 ..= n_max`, where `c̄_0 = c_0`
/// and `c̄_1, c̄_2, ...` are the other coefficients in descending order,
/// then zeros.
pub fn growth_bounds(coefficients: &[f64], n_max: usize) -> Vec<f64> {
    let mut sorted = coefficients.get(1..).unwrap_or_default().to_vec();
    sorted.sort_by(|a, b| b.total_cmp(a));
    let first = coefficients.first().copied().unwrap_or(0.0);
    let mut gamma = Vec::with_capacity(n_max + 1);
    let mut sum = 0.0;
    gamma.push(sum);
    for n in 0..n_max {
        sum += if n == 0 { first } else { sorted.get(n - 1).copied().unwrap_or(0.0) };
        gamma.push(sum);
    }
    gamma
}

/// The performance index (3.9) of horizon `N` from `gamma_2 ..= gamma_N`
/// (`gamma[0]` is `gamma_2`). Computed as `1 - (gamma_N - 1) / (prod
/// gamma_k / (gamma_k - 1) - 1)`, which is (3.9) divided through by
/// `prod (gamma_k - 1)` and does not overflow; a `gamma_k <= 1` makes the
/// product vanish and `alpha = 1`.
pub fn performance_index(gamma: &[f64]) -> f64 {
    let Some(&last) = gamma.last() else { return f64::NAN };
    if gamma.iter().any(|&g| g <= 1.0) {
        return 1.0;
    }
    let ratio: f64 = gamma.iter().map(|&g| g / (g - 1.0)).product();
    1.0 - (last - 1.0) / (ratio - 1.0)
}

/// Algorithm 3.2's quantities at one horizon `N`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bound {
    /// Horizon `N`.
    pub horizon: usize,
    /// `gamma_N = min(N, min_s max(gamma_N^{N_1}, gamma_N^{N_2}))` (step 4).
    pub gamma: f64,
    /// The radius `s` of `N_1` that attains it.
    pub radius: f64,
    /// `alpha_N` (step 5).
    pub alpha: f64,
}

/// `alpha_N` at rounding level is not positive: with `gamma_k = k` for
/// every `k`, (3.9) is exactly 0 but its floating-point value is ~1e-16.
const ALPHA_FLOOR: f64 = 1e-9;

/// Candidate radii `s` for step 3's minimization: `points` log-spaced in
/// `[1e-3, largest_radius]` (the bounds are discontinuous in `s` where
/// `l*(s)` jumps, so a grid, not a local search).
fn radius_grid(setting: &Setting, points: usize) -> Vec<f64> {
    let (lo, hi) = (1e-3_f64.ln(), setting.largest_radius().ln());
    (0..points).map(|i| (lo + (hi - lo) * i as f64 / (points - 1).max(1) as f64).exp()).collect()
}

/// Steps 1-5 of Algorithm 3.2 for every `N = 2 ..= n_max`: the curve of
/// Fig. 3.6 (left). Its first entry with `alpha > 0` is `N̂`.
pub fn alpha_curve(setting: &Setting, n_max: usize) -> Vec<Bound> {
    let radii = radius_grid(setting, 4000);
    let bounds: Vec<(Vec<f64>, Vec<f64>)> = radii
        .iter()
        .map(|&s| (growth_bounds(&setting.near_coefficients(s), n_max), growth_bounds(&setting.far_coefficients(s), n_max)))
        .collect();
    let mut gammas = Vec::new();
    let mut out = Vec::new();
    for n in 2..=n_max {
        let (best, radius) = bounds
            .iter()
            .zip(&radii)
            .map(|((near, far), &s)| (near[n].max(far[n]), s))
            .fold((f64::INFINITY, f64::NAN), |a, b| if b.0 < a.0 { b } else { a });
        let gamma = best.min(n as f64);
        gammas.push(gamma);
        out.push(Bound { horizon: n, gamma, radius, alpha: performance_index(&gammas) });
    }
    out
}

/// `N̂` and its `alpha`, or `None` if no `N <= n_max` has `alpha_N > 0`.
pub fn minimal_stabilizing_horizon(setting: &Setting, n_max: usize) -> Option<Bound> {
    alpha_curve(setting, n_max).into_iter().find(|b| b.alpha > ALPHA_FLOOR)
}

/// Table 3.1 as the thesis prints it: `N̂` for `delta` in [`TABLE_DELTAS`]
/// (rows) and `q2` in [`TABLE_Q2`] (columns).
pub const THESIS_TABLE_3_1: [[usize; 4]; 4] = [[12, 10, 8, 8], [25, 19, 16, 15], [48, 37, 32, 29], [122, 93, 79, 70]];
/// The rows of Table 3.1.
pub const TABLE_DELTAS: [f64; 4] = [1.0, 0.5, 0.25, 0.1];
/// The columns of Table 3.1.
pub const TABLE_Q2: [f64; 4] = [2.0, 5.0, 10.0, 100.0];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn example_3_5_gives_the_printed_alpha_2() {
        // c_n = C sigma^n with C = 1 + lambda kappa^2, sigma = (1 - kappa)^2,
        // lambda = 0.1, kappa = rho = 0.5: alpha_2 = 0.9209.
        let (c, sigma) = (1.0 + 0.1 * 0.25, 0.25);
        let gamma = growth_bounds(&[c, c * sigma, c * sigma * sigma], 2);
        assert!((performance_index(&gamma[2..=2]) - 0.9209).abs() < 5e-5);
    }

    #[test]
    fn growth_bounds_keep_the_first_coefficient_and_sort_the_rest() {
        assert_eq!(growth_bounds(&[1.0, 0.5, 3.0, 2.0], 5), vec![0.0, 1.0, 4.0, 6.0, 6.5, 6.5]);
    }

    #[test]
    fn the_linear_bound_gives_alpha_zero() {
        // gamma_k = k (the zero control) never certifies stability.
        let gamma: Vec<f64> = (2..=40).map(|k| k as f64).collect();
        assert!(performance_index(&gamma).abs() < ALPHA_FLOOR);
    }

    #[test]
    fn step_counts_follow_the_bounds() {
        let s = Setting::thesis(1.0, 5.0).unwrap();
        assert_eq!((s.far_turn_steps(), s.far_drive_steps(), s.near_turn_steps()), (2, 5, 4));
        // (s / q1)^(1/4) = 1.09 at s = 1.4: 2 steps at 0.6 m/s.
        assert_eq!(s.near_drive_steps(1.4), 2);
        assert_eq!(s.near_coefficients(1.4).len(), 4 + 2 + 4);
        assert_eq!(s.far_coefficients(1.4).len(), 3 * 2 + 5);
        assert!(Setting::thesis(0.3, 5.0).is_err());
    }
}
