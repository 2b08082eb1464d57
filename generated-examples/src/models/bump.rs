//! A point mass in the plane past a bump in its cost: a problem with a
//! saddle point. From a guess on the line through the bump (the naive
//! one), every Newton-type iterate stays on it, since the problem is
//! symmetric about that line; the best path on it goes over the bump's
//! top, where the cost curves down sideways. The minima go round the bump,
//! one on either side.

use ocp_runtime::{ocp, RtiSolver, SolverError};

ocp! {
    /// The point mass (`px`, `py`, `vx`, `vy`) pushed by `(ax, ay)`, from
    /// [`BUMP_X0`] to rest at `(1, 0)`, past the bump `exp(-4 |p|^2)` at the
    /// origin.
    pub struct Bump;
    horizon = 20;
    state px, py, vx, vy;
    control ax, ay;
    dynamics ode(rk4, dt = 0.1) {
        der(px) = vx;
        der(py) = vy;
        der(vx) = ax;
        der(vy) = ay;
    }
    stage_residual { px; py; vx; vy; ax; ay; }
    terminal_residual { px; py; vx; vy; }
    stage_cost { 2.0 * exp(-4.0 * (sq(px) + sq(py))); }
    bounds { -4.0 <= ax <= 4.0; -4.0 <= ay <= 4.0; }
}

/// The start, at rest left of the bump.
pub const BUMP_X0: [f64; 4] = [-1.0, 0.0, 0.0, 0.0];

/// Weights and references towards rest at `(1, 0)` (the stage's light, the
/// end's heavy), and the naive guess: every state at the start.
pub fn bump_setup(s: &mut RtiSolver<Bump>) -> Result<(), SolverError> {
    s.set_weights_diagonal(&[0.1, 0.1, 0.01, 0.01, 0.01, 0.01])?;
    s.set_terminal_weight_diagonal(&[100.0, 100.0, 10.0, 10.0])?;
    for k in 0..s.horizon() {
        s.set_reference(k, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0])?;
    }
    s.set_terminal_reference(&[1.0, 0.0, 0.0, 0.0])?;
    for k in 0..=s.horizon() {
        s.set_state_guess(k, &BUMP_X0)?;
    }
    Ok(())
}
