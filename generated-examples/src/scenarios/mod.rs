//! The scenarios of SCENARIOS.md, as library code the binaries and tests share.

pub mod chapter6;
pub mod latency;
pub mod s4;
pub mod s5;
pub mod s6;
pub mod s7;

/// How each closed-loop MPC step is solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepMode {
    /// Gauss-Newton iterated to the KKT tolerance (at most `max_iterations`).
    Converged,
    /// One real-time iteration per step.
    Rti,
}
