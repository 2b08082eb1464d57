//! The scenarios of SCENARIOS.md, as library code the binaries and tests share.

pub mod chapter6;
pub mod latency;
pub mod s4;
pub mod s5;
pub mod s6;
pub mod s7;

use ocp_runtime::{Globalization, Hessian, RiccatiSettings, SolverSettings};

/// How each closed-loop MPC step is solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepMode {
    /// Gauss-Newton iterated to the KKT tolerance (at most `max_iterations`).
    Converged,
    /// One real-time iteration per step.
    Rti,
}

impl StepMode {
    /// The settings of the Chapter 3-5 closed loops: Gauss-Newton, every QP
    /// solved tightly from a cold start (as the results in the closing
    /// notes of issue 6 were), and the simulated-cost line search when the
    /// step is iterated to `kkt_tolerance`.
    pub fn settings(self, horizon: usize, kkt_tolerance: f64, max_iterations: usize) -> SolverSettings {
        SolverSettings::default()
            .hessian(Hessian::GaussNewton)
            .qp(RiccatiSettings::default().tolerance(1e-11).warm_start(false))
            .horizon(horizon)
            .kkt_tolerance(kkt_tolerance)
            .max_iterations(max_iterations)
            .levenberg_marquardt(1e-9)
            .globalization(if self == StepMode::Converged { Globalization::SimulatedCost } else { Globalization::FullStep })
    }
}
