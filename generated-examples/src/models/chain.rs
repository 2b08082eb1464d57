//! The hanging chain of masses, the acados benchmark: `n` masses joined by
//! springs, the first fixed at the origin, the last moved by its velocity
//! (the control), the others free under the springs and gravity. The
//! states are the positions of masses `1..n` and the velocities of the free
//! ones (`nx = 6 n - 9`); the cost a least-squares pull of every state
//! towards a reference and on the control. Three sizes are declared, the
//! same declaration stamped by [`hanging_chain!`](crate::hanging_chain),
//! which other crates use for larger chains (the benches' 7 and 9 masses).

use ocp_runtime::{RtiSolver, SolverError};

/// Declares the chain of `n` masses as the model `name` (an `ocp!`
/// declaration: the calling crate depends on `ocp-runtime`).
#[macro_export]
macro_rules! hanging_chain {
    ($(#[$doc:meta])* $name:ident, $n:literal) => {
        ocp_runtime::ocp! {
            $(#[$doc])*
            pub struct $name;
            horizon = 40;
            const n = $n, rest = 0.033, stiff = 1.0, mass = 0.033, g = 9.81;
            state px[n - 1], py[n - 1], pz[n - 1], vx[n - 2], vy[n - 2], vz[n - 2];
            control ux, uy, uz;
            dynamics ode(rk4, dt = 0.05, steps = 2) {
                // Mass 1 (index 0) hangs from the origin.
                let d0 = sqrt(sq(px[0]) + sq(py[0]) + sq(pz[0]));
                let c0 = stiff * (1.0 - rest / d0);
                let d1 = sqrt(sq(px[1] - px[0]) + sq(py[1] - py[0]) + sq(pz[1] - pz[0]));
                let c1 = stiff * (1.0 - rest / d1);
                der(px[0]) = vx[0];
                der(py[0]) = vy[0];
                der(pz[0]) = vz[0];
                der(vx[0]) = (c1 * (px[1] - px[0]) - c0 * px[0]) / mass;
                der(vy[0]) = (c1 * (py[1] - py[0]) - c0 * py[0]) / mass;
                der(vz[0]) = (c1 * (pz[1] - pz[0]) - c0 * pz[0]) / mass - g;
                for i in 1..n - 2 {
                    let da = sqrt(sq(px[i] - px[i - 1]) + sq(py[i] - py[i - 1]) + sq(pz[i] - pz[i - 1]));
                    let ca = stiff * (1.0 - rest / da);
                    let db = sqrt(sq(px[i + 1] - px[i]) + sq(py[i + 1] - py[i]) + sq(pz[i + 1] - pz[i]));
                    let cb = stiff * (1.0 - rest / db);
                    der(px[i]) = vx[i];
                    der(py[i]) = vy[i];
                    der(pz[i]) = vz[i];
                    der(vx[i]) = (cb * (px[i + 1] - px[i]) - ca * (px[i] - px[i - 1])) / mass;
                    der(vy[i]) = (cb * (py[i + 1] - py[i]) - ca * (py[i] - py[i - 1])) / mass;
                    der(vz[i]) = (cb * (pz[i + 1] - pz[i]) - ca * (pz[i] - pz[i - 1])) / mass - g;
                }
                // The last mass moves at the commanded velocity.
                der(px[n - 2]) = ux;
                der(py[n - 2]) = uy;
                der(pz[n - 2]) = uz;
            }
            // The residuals in the states' order: every state, then the control.
            stage_residual {
                for i in 0..n - 1 { px[i]; } for i in 0..n - 1 { py[i]; } for i in 0..n - 1 { pz[i]; }
                for i in 0..n - 2 { vx[i]; } for i in 0..n - 2 { vy[i]; } for i in 0..n - 2 { vz[i]; }
                ux; uy; uz;
            }
            terminal_residual {
                for i in 0..n - 1 { px[i]; } for i in 0..n - 1 { py[i]; } for i in 0..n - 1 { pz[i]; }
                for i in 0..n - 2 { vx[i]; } for i in 0..n - 2 { vy[i]; } for i in 0..n - 2 { vz[i]; }
            }
            bounds { -1.0 <= ux <= 1.0; -1.0 <= uy <= 1.0; -1.0 <= uz <= 1.0; }
        }
    };
}

hanging_chain!(
    /// The chain of 3 masses (`nx = 9`, `nu = 3`).
    Chain3,
    3
);
hanging_chain!(
    /// The chain of 4 masses (`nx = 15`).
    Chain4,
    4
);
hanging_chain!(
    /// The chain of 5 masses (`nx = 21`).
    Chain5,
    5
);

/// The end of the chain's start and target.
pub const CHAIN_START_END: [f64; 3] = [0.5, 0.0, 0.0];
/// Where the end must go.
pub const CHAIN_TARGET_END: [f64; 3] = [1.0, 0.0, 0.2];

/// Positions of masses `1..n` evenly on the segment from the origin to
/// `end`, in the state layout (`px[..]`, `py[..]`, `pz[..]`), and zero
/// velocities: the chain's start (`end` = [`CHAIN_START_END`]) and its
/// reference (`end` = [`CHAIN_TARGET_END`]).
pub fn chain_line(masses: usize, end: [f64; 3]) -> Vec<f64> {
    let links = masses - 1;
    let mut x = vec![0.0; 6 * masses - 9];
    for c in 0..3 {
        for j in 0..links {
            x[c * links + j] = end[c] * (j + 1) as f64 / links as f64;
        }
    }
    x
}

/// Weights and references of a chain of `masses` masses: positions 25,
/// velocities 1, the control 0.01 (the terminal weights ten times the
/// stage's), towards [`chain_line`] to [`CHAIN_TARGET_END`]; the guess
/// every state at the start, the control zero.
pub fn chain_setup<M: ocp_runtime::OcpModel>(s: &mut RtiSolver<M>, masses: usize) -> Result<(), SolverError> {
    let (np, nv) = (3 * (masses - 1), 3 * (masses - 2));
    let mut w: Vec<f64> = [vec![25.0; np], vec![1.0; nv], vec![0.01; 3]].concat();
    s.set_weights_diagonal(&w)?;
    w.truncate(np + nv);
    w.iter_mut().for_each(|v| *v *= 10.0);
    s.set_terminal_weight_diagonal(&w)?;
    let target = chain_line(masses, CHAIN_TARGET_END);
    let stage_ref: Vec<f64> = [target.clone(), vec![0.0; 3]].concat();
    for k in 0..s.horizon() {
        s.set_reference(k, &stage_ref)?;
    }
    s.set_terminal_reference(&target)?;
    let start = chain_line(masses, CHAIN_START_END);
    for k in 0..=s.horizon() {
        s.set_state_guess(k, &start)?;
    }
    Ok(())
}
