//! Per-phase timings of a solver step.

use core::time::Duration;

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

/// A monotonic clock: the time elapsed since some fixed instant. With the
/// `std` feature solvers start with one built on `std::time::Instant`;
/// without it, with none, and their [`Timings`] stay zero until one is set
/// (a hardware timer's counter, for example).
pub type Clock = fn() -> Duration;

/// The clock a solver reads its phase times from, if any.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stopwatch {
    clock: Option<Clock>,
}

impl Default for Stopwatch {
    fn default() -> Self {
        #[cfg(feature = "std")]
        let clock: Option<Clock> = Some(std_clock);
        #[cfg(not(feature = "std"))]
        let clock: Option<Clock> = None;
        Stopwatch { clock }
    }
}

impl Stopwatch {
    pub(crate) fn set(&mut self, clock: Option<Clock>) {
        self.clock = clock;
    }

    /// Now, or zero without a clock.
    pub(crate) fn now(&self) -> Duration {
        self.clock.map_or(Duration::ZERO, |c| c())
    }

    /// The time since `t0`; zero if a user's clock went backwards.
    pub(crate) fn since(&self, t0: Duration) -> Duration {
        self.now().saturating_sub(t0)
    }
}

#[cfg(feature = "std")]
fn std_clock() -> Duration {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START.get_or_init(std::time::Instant::now).elapsed()
}
