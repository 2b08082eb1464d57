//! The two maneuvers of Section 3.5 as control sequences, simulated on the
//! exact model (3.2), so that the growth bounds Algorithm 3.2 is built from
//! can be checked against the running costs they claim to bound.

use super::stabilizing_horizon::{growth_bounds, Setting};

/// One step of the exact discretization (3.2) with sample time `delta`.
pub fn exact_step(x: [f64; 3], u: [f64; 2], delta: f64) -> [f64; 3] {
    let [px, py, th] = x;
    let [v, w] = u;
    let (dx, dy) = if w.abs() < 1e-12 {
        (v * delta * th.cos(), v * delta * th.sin())
    } else {
        (v / w * ((th + delta * w).sin() - th.sin()), v / w * (th.cos() - (th + delta * w).cos()))
    };
    [px + dx, py + dy, th + delta * w]
}

/// The running cost (3.5).
pub fn running_cost(set: &Setting, x: [f64; 3], u: [f64; 2]) -> f64 {
    set.q1 * x[0].powi(4) + set.q2 * x[1].powi(2) + set.q3 * x[2].powi(4) + set.r1 * u[0].powi(4) + set.r2 * u[1].powi(4)
}

/// `l*(x0)` for `theta_0 = 0`: `q1 x^4 + q2 y^2`.
pub fn smallest_cost(set: &Setting, p: [f64; 2]) -> f64 {
    set.q1 * p[0].powi(4) + set.q2 * p[1].powi(2)
}

/// Section 3.5.1 for `(x0, y0, 0)`, `x0, y0 >= 0`: wait `k*` steps, turn to
/// `phi = atan(y0 / x0)`, back straight to the origin, turn back to 0.
pub fn far_controls(set: &Setting, p: [f64; 2]) -> Vec<[f64; 2]> {
    let (k, l) = (set.far_turn_steps(), set.far_drive_steps());
    let phi = p[1].atan2(p[0]);
    let turn = phi / (k as f64 * set.delta);
    let speed = -p[0].hypot(p[1]) / (l as f64 * set.delta);
    let mut u = vec![[0.0, 0.0]; k];
    u.extend(std::iter::repeat_n([0.0, turn], k));
    u.extend(std::iter::repeat_n([speed, 0.0], l));
    u.extend(std::iter::repeat_n([0.0, -turn], k));
    u
}

/// Section 3.5.2 for `(x0, y0, 0)`, `x0, y0 >= 0` in `N_1(s)`: wait `k*`
/// steps, back to the `y`-axis in `l*` steps, then the four seconds of
/// (3.28) that halve `y` driving forward and undo it driving backward.
pub fn near_controls(set: &Setting, s: f64, p: [f64; 2]) -> Vec<[f64; 2]> {
    let (k, l) = (set.near_turn_steps(), set.near_drive_steps(s));
    let per_second = set.steps_per_second().unwrap_or(1);
    let mut u = vec![[0.0, 0.0]; k];
    u.extend(std::iter::repeat_n([-p[0] / (l as f64 * set.delta), 0.0], l));
    let y0 = p[1];
    let a = y0.sqrt().atan();
    // (3.28); its limit as y0 -> 0 is v = 0 (the 0/0 form is avoided).
    let v = if y0 > 0.0 { -y0 * a / (4.0 / (y0 + 1.0).sqrt() - 4.0) } else { 0.0 };
    for (sv, sw) in [(1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        u.extend(std::iter::repeat_n([sv * v, sw * a], per_second));
    }
    u
}

/// What a check of the growth bounds found over a set of starts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BoundCheck {
    /// Starts simulated.
    pub starts: usize,
    /// Largest `sum_{n < i} l(x_u(n), u(n)) / (gamma_i l*(x0))` over every
    /// start and `i`: at most 1 where the bounds hold. This is what
    /// Assumption 3.2 needs (`V_i <= gamma_i l*`); the thesis's per-step
    /// coefficients (3.15) hold only up to a reordering (the near
    /// maneuver's first drive step is charged to `c_0`).
    pub worst_ratio: f64,
    /// Largest distance of a maneuver's final state from the origin.
    pub worst_final_distance: f64,
    /// Largest amount by which a control leaves `U` (0 when all are inside).
    pub worst_control_excess: f64,
    /// Largest amount by which a position leaves `X` (0 when all are inside).
    pub worst_state_excess: f64,
}

/// Checks the growth bounds of the far maneuver at the starts of a
/// `grid x grid` lattice on the first quadrant of `X` with `l*(x0) >= s`,
/// and those of the near one at the lattice points with `l*(x0) < s`, all
/// with `theta_0 = 0` (Section 3.5 shows the other orientations cost less).
pub fn check_growth_bounds(set: &Setting, s: f64, grid: usize) -> (BoundCheck, BoundCheck) {
    let (far_c, near_c) = (set.far_coefficients(s), set.near_coefficients(s));
    let (far_g, near_g) = (growth_bounds(&far_c, far_c.len()), growth_bounds(&near_c, near_c.len()));
    let (mut far, mut near) = (BoundCheck::default(), BoundCheck::default());
    for i in 0..=grid {
        for j in 0..=grid {
            let p = [set.x_max * i as f64 / grid as f64, set.y_max * j as f64 / grid as f64];
            let star = smallest_cost(set, p);
            if star == 0.0 {
                continue;
            }
            let (controls, gamma, check) =
                if star >= s { (far_controls(set, p), &far_g, &mut far) } else { (near_controls(set, s, p), &near_g, &mut near) };
            record(set, p, star, &controls, gamma, check);
        }
    }
    (far, near)
}

/// Simulates `controls` from `(p, 0)` once, recording the partial sums of
/// the running costs against `gamma_i l*` and how far the maneuver leaves
/// `U` and `X`.
fn record(set: &Setting, p: [f64; 2], star: f64, controls: &[[f64; 2]], gamma: &[f64], check: &mut BoundCheck) {
    check.starts += 1;
    let (mut x, mut sum) = ([p[0], p[1], 0.0], 0.0);
    for (i, &u) in controls.iter().enumerate() {
        sum += running_cost(set, x, u);
        // gamma has one entry per coefficient and stays constant after.
        let bound = gamma.get(i + 1).or(gamma.last()).copied().unwrap_or(0.0) * star;
        check.worst_ratio = check.worst_ratio.max(if bound > 0.0 { sum / bound } else { f64::INFINITY });
        check.worst_control_excess = check.worst_control_excess.max((u[0].abs() - set.v_max).max(u[1].abs() - set.w_max));
        x = exact_step(x, u, set.delta);
        check.worst_state_excess = check.worst_state_excess.max((x[0].abs() - set.x_max).max(x[1].abs() - set.y_max));
    }
    check.worst_final_distance = check.worst_final_distance.max(x.iter().map(|e| e * e).sum::<f64>().sqrt());
}
