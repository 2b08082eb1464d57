//! Per-phase timings of a solver step.

use std::time::Duration;

/// Wall-clock time of each phase of the last step.
#[derive(Clone, Copy, Debug, Default)]
pub struct Timings {
    /// Model evaluations and Jacobians over the horizon.
    pub linearize: Duration,
    /// Condensing, or assembling the sparse QP.
    pub condense: Duration,
    /// The whole preparation phase.
    pub preparation: Duration,
    /// The QP solve inside feedback.
    pub qp: Duration,
    /// The whole feedback phase.
    pub feedback: Duration,
}
