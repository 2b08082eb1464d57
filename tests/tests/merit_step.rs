//! One step of `Globalization::MeritLineSearch` against its documented
//! rule, on linear models where a full step keeps the defects at zero: the
//! merit is the cost plus the soft rows' penalties plus `sigma` times the
//! hard rows' violations, and the search halves the QP's step from 1 until
//! the merit falls by Armijo's fraction of its predicted decrease.
//!
//! The soft rows' test recomputes the merit and the accepted length; the
//! hard rows' tests start beyond one kind of hard row each, with a cost
//! that the row's removal raises: only a merit that sees that row's
//! violation takes the full step back inside.

use ocp_runtime::{ocp, Globalization, Hessian, OcpModel, RtiSolver, SolverSettings};

const N: usize = 6;

/// A position pushed by its control over six stages, `next(p) = p + a`,
/// toward `target`, with the rows `$rows` (written as in `ocp!`): every
/// model here is this one with its own rows.
macro_rules! pushed {
    ($(#[$doc:meta])* $name:ident, target = $target:tt, $($rows:tt)*) => {
        ocp! {
            $(#[$doc])*
            pub struct $name;
            horizon = 6;
            state p;
            control a;
            dynamics discrete { next(p) = p + a; }
            stage_residual { p - $target; 0.1 * a; }
            terminal_residual { p - $target; }
            $($rows)*
        }
    };
}

pushed! {
    /// Pushes whose price the QP does not see: both soft rows are flat at
    /// the guess `p = a = 0`, and a full step violates both.
    SoftPush, target = 4.0,
    path_constraints {
        soft(l1 = 10.0, l2 = 10.0) sq(a) <= 0.25;
        // State-only: not at stage 0, whose state is the measured one.
        soft(l1 = 3.0, l2 = 0.5) sq(p) <= 9.0;
    }
}

pushed! {
    /// `SoftPush` with one row, priced so that a penalty of another shape
    /// (another sum, product or ratio of `l1`, `l2` and `v`) moves the
    /// accepted step by one halving.
    SoftPushPriced, target = 4.0,
    path_constraints { soft(l1 = 20.0, l2 = 0.1) sq(a) <= 0.5; }
}

pushed! {
    /// A state bound that the guess crosses and the cost pulls across.
    StateBound, target = 6.0,
    bounds { -10.0 <= p <= 3.5; }
}

pushed! {
    /// A control bound that the guess crosses and the cost pulls across.
    ControlBound, target = 6.0,
    bounds { -3.0 <= a <= 3.0; }
}

pushed! {
    /// A hard path row on the state alone (not held at stage 0).
    StateRow, target = 6.0,
    path_constraints { 2.0 * p <= 7.0; }
}

pushed! {
    /// A hard terminal row.
    TerminalRow, target = 6.0,
    terminal_constraints { p <= 3.5; }
}

/// The states `p_0 = 0, p_{k+1} = p_k + u_k`.
fn simulated(u: &[f64]) -> Vec<f64> {
    let mut p = vec![0.0];
    for &a in u {
        p.push(p.last().unwrap() + a);
    }
    p
}

/// One iteration of `solve` from `p_0 = 0`, the guess `u` simulated: the
/// states and controls it ends at.
fn one_step<M: OcpModel>(globalization: Globalization, u: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let settings = SolverSettings::default().solve_hessian(Hessian::GaussNewton).globalization(globalization).max_iterations(1);
    let mut s = RtiSolver::<M>::new(settings).unwrap();
    for (k, p) in simulated(u).iter().enumerate() {
        s.set_state_guess(k, &[*p]).unwrap();
    }
    for (k, a) in u.iter().enumerate() {
        s.set_control_guess(k, &[*a]).unwrap();
    }
    s.solve(&[0.0]).unwrap();
    (s.states().iter().copied().collect(), s.controls().iter().copied().collect())
}

/// The length `alpha` with `(x, u) = old + alpha (full - old)`, checked
/// entry by entry.
fn step_length(old: (&[f64], &[f64]), full: &(Vec<f64>, Vec<f64>), searched: &(Vec<f64>, Vec<f64>)) -> f64 {
    let alpha = (searched.1[0] - old.1[0]) / (full.1[0] - old.1[0]);
    let entries = |x: &[f64], u: &[f64]| x.iter().chain(u).copied().collect::<Vec<_>>();
    let (o, f, s) = (entries(old.0, old.1), entries(&full.0, &full.1), entries(&searched.0, &searched.1));
    for i in 0..o.len() {
        let along = o[i] + alpha * (f[i] - o[i]);
        assert!((s[i] - along).abs() < 1e-9 * (1.0 + along.abs()), "entry {i}: {} is not on the step ({along})", s[i]);
    }
    alpha
}

/// A soft row `sq(z) <= c` priced `l1 v + l2 v^2` for a violation `v`.
struct SoftRow {
    on_state: bool,
    c: f64,
    l1: f64,
    l2: f64,
}

const PUSH_ROWS: [SoftRow; 2] =
    [SoftRow { on_state: false, c: 0.25, l1: 10.0, l2: 10.0 }, SoftRow { on_state: true, c: 9.0, l1: 3.0, l2: 0.5 }];
const PRICED_ROWS: [SoftRow; 1] = [SoftRow { on_state: false, c: 0.5, l1: 20.0, l2: 0.1 }];

/// The merit at `(p, a)` of a `SoftPush` with the soft rows `rows`: the
/// cost (`r' r`) and the rows' penalties; the defects are zero along the
/// step.
fn soft_push_merit(rows: &[SoftRow], p: &[f64], a: &[f64]) -> f64 {
    let mut merit = (p[N] - 4.0f64).powi(2);
    for k in 0..N {
        merit += (p[k] - 4.0f64).powi(2) + (0.1 * a[k]).powi(2);
        for row in rows {
            // A row on the state alone is not held at stage 0.
            let z = match row.on_state {
                true if k == 0 => continue,
                true => p[k],
                false => a[k],
            };
            let v = (z * z - row.c).max(0.0);
            merit += row.l1 * v + row.l2 * v * v;
        }
    }
    merit
}

/// One step on `M` (a `SoftPush` with the soft rows `rows`) from the zero
/// guess has the length the rule gives: the cost's slope along the step
/// (the penalties are flat there; zero defects, so `sigma` plays no part),
/// and the first halving that meets Armijo's test.
fn soft_rows_choose_the_step_length<M: OcpModel>(rows: &[SoftRow]) -> f64 {
    let zero = [0.0; N + 1];
    let full = one_step::<M>(Globalization::FullStep, &zero[..N]);
    let searched = one_step::<M>(Globalization::MeritLineSearch, &zero[..N]);
    let alpha = step_length((&zero, &zero[..N]), &full, &searched);
    let (dp, da) = (&full.0, &full.1);
    let slope: f64 = (0..=N).map(|k| 2.0 * (0.0 - 4.0) * dp[k]).sum();
    let merit0 = soft_push_merit(rows, &zero, &zero[..N]);
    let at = |alpha: f64| {
        let p: Vec<f64> = dp.iter().map(|d| alpha * d).collect();
        let a: Vec<f64> = da.iter().map(|d| alpha * d).collect();
        soft_push_merit(rows, &p, &a)
    };
    let mut expected = 1.0;
    while at(expected) > merit0 + 1e-4 * expected * slope {
        expected *= 0.5;
    }
    // Not a tie: the halving before is refused, this one accepted, by margins.
    let margin = |alpha: f64| (at(alpha) - merit0 - 1e-4 * alpha * slope).abs();
    assert!(margin(expected) > 1e-3 && margin(2.0 * expected) > 1e-3);
    assert_eq!(alpha, expected, "step length {alpha} against the rule's {expected}");
    alpha
}

#[test]
fn the_soft_rows_penalties_choose_the_step_length() {
    let alpha = soft_rows_choose_the_step_length::<SoftPush>(&PUSH_ROWS);
    assert!(alpha < 0.5, "the full step's pushes should cost more than they gain ({alpha})");
    assert_eq!(soft_rows_choose_the_step_length::<SoftPushPriced>(&PRICED_ROWS), 0.5);
}

/// The full step from a guess beyond a hard row is taken in full: the
/// removed violation, priced above the multipliers, outweighs the cost it
/// raises. `u` is the guess's controls.
fn takes_the_full_step_back_inside<M: OcpModel>(u: &[f64]) {
    let full = one_step::<M>(Globalization::FullStep, u);
    let searched = one_step::<M>(Globalization::MeritLineSearch, u);
    let alpha = step_length((&simulated(u), u), &full, &searched);
    assert_eq!(alpha, 1.0, "the step back inside was cut to {alpha}");
}

#[test]
fn a_state_bounds_violation_is_in_the_merit() {
    takes_the_full_step_back_inside::<StateBound>(&[5.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
}

#[test]
fn a_control_bounds_violation_is_in_the_merit() {
    takes_the_full_step_back_inside::<ControlBound>(&[5.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
}

#[test]
fn a_state_only_path_rows_violation_is_in_the_merit() {
    takes_the_full_step_back_inside::<StateRow>(&[5.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
}

#[test]
fn a_terminal_rows_violation_is_in_the_merit() {
    takes_the_full_step_back_inside::<TerminalRow>(&[6.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
}
