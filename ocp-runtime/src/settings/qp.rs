//! Settings of each QP back end: an option exists only where a back end
//! reads it.

use crate::error::SolverError;

/// The loosest QP tolerance accepted: beyond it a QP reports `Solved` at
/// its start point and the step is meaningless.
const MAX_QP_TOLERANCE: f64 = 0.1;

/// How a general QP solver sees the stagewise QP.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpForm {
    /// Full condensing: the states are eliminated, leaving a dense QP in the
    /// controls (and slacks), built by an O(N^2) algorithm as ACADO does.
    Condensed,
    /// The uncondensed multiple-shooting QP, states and controls of every stage.
    Sparse,
}

/// Which QP back end solves each step's QP, with its settings.
#[derive(Clone, Debug, PartialEq)]
pub enum QpSettings {
    /// Our structure-exploiting interior-point method: a Riccati recursion
    /// over the stages (HPIPM's approach); allocation-free, warm-started,
    /// with the tangent steps of the advanced-step split.
    Riccati(RiccatiSettings),
    /// `clarabel`, the general interior-point reference, on the sparse or
    /// the condensed QP.
    Clarabel(ClarabelSettings),
}

impl Default for QpSettings {
    fn default() -> Self {
        QpSettings::Riccati(RiccatiSettings::default())
    }
}

impl From<RiccatiSettings> for QpSettings {
    fn from(s: RiccatiSettings) -> Self {
        QpSettings::Riccati(s)
    }
}

impl From<ClarabelSettings> for QpSettings {
    fn from(s: ClarabelSettings) -> Self {
        QpSettings::Clarabel(s)
    }
}

impl QpSettings {
    /// Checks the back end's settings.
    pub fn validate(&self) -> Result<(), SolverError> {
        match self {
            QpSettings::Riccati(s) => s.validate(),
            QpSettings::Clarabel(s) => s.validate(),
        }
    }
}

/// Settings of the Riccati interior-point method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RiccatiSettings {
    /// Tolerance on the residuals and the complementarity (the mean below
    /// it, the largest below the larger of it and
    /// [`IpmTuning::complementarity_floor`]). An RTI step needs no more than
    /// the accuracy of its linearization; tighten it to compare back ends.
    pub tolerance: f64,
    /// Warm start from the previous step's multipliers, shifted with the
    /// guess: first speculatively, with the last active set kept (one or
    /// two Newton steps where it has not moved), then, if that does not
    /// converge, moved away from the boundary ([`IpmTuning`]).
    pub warm_start: bool,
    /// Iteration bound of one start (a failed warm start is followed by a
    /// cold one, which gets as many).
    pub max_iterations: usize,
    /// The method's tuning, each with the default it was chosen at.
    pub tuning: IpmTuning,
}

impl Default for RiccatiSettings {
    fn default() -> Self {
        RiccatiSettings { tolerance: 1e-6, warm_start: true, max_iterations: 60, tuning: IpmTuning::default() }
    }
}

impl RiccatiSettings {
    /// Sets the tolerance.
    pub fn tolerance(mut self, tol: f64) -> Self {
        self.tolerance = tol;
        self
    }

    /// Turns the warm start on or off.
    pub fn warm_start(mut self, on: bool) -> Self {
        self.warm_start = on;
        self
    }

    /// Sets the iteration bound.
    pub fn max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = n;
        self
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SolverError> {
        if !(self.tolerance > 0.0 && self.tolerance <= MAX_QP_TOLERANCE) {
            return Err(SolverError::Settings("the Riccati QP tolerance must be in (0, 0.1]"));
        }
        if self.max_iterations == 0 {
            return Err(SolverError::Settings("the Riccati QP's max_iterations must be at least 1"));
        }
        self.tuning.validate()
    }
}

/// The tuning of the Riccati interior-point method. The defaults were
/// chosen on the latency loops of S1 and S2 (`latency`) and the closed
/// loops of `rti_reference`; `benches/NOTES.md` has what each was chosen
/// against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IpmTuning {
    /// How far from zero a warm start keeps every row slack and multiplier:
    /// an interior point needs room to move, and a multiplier at 0 cannot
    /// grow back in a few iterations.
    pub warm_start_floor: f64,
    /// The least complementarity `t lambda` of a row in a warm start: a row
    /// much closer to its corner than the others blocks the first steps.
    pub warm_start_centrality: f64,
    /// A warm start whose steps are all shorter than
    /// [`IpmTuning::warm_start_short_step`] this many iterations in a row
    /// is abandoned for a cold start (it can creep along at 5% steps).
    pub warm_start_patience: usize,
    /// See [`IpmTuning::warm_start_patience`].
    pub warm_start_short_step: f64,
    /// A speculative start keeps the last solve's active set: its slacks
    /// and multipliers go down to this floor, so that where the active set
    /// did not move, the first Newton step lands on the new solution.
    pub speculative_floor: f64,
    /// The least complementarity of a row in a speculative start (0: none).
    pub speculative_centrality: f64,
    /// The complementarity a speculative start's Newton step aims at, with
    /// one solve instead of Mehrotra's two: near the solution it lands
    /// inside at full length, where the affine step alone (target 0) lets
    /// the active rows' slacks cross zero.
    pub speculative_target: f64,
    /// Newton steps a speculative start gets before the ordinary warm
    /// start takes over.
    pub speculative_steps: usize,
    /// A speculative step shorter than this gives way to the ordinary warm
    /// start at once (once the corrections are spent or refused).
    pub speculative_least_step: f64,
    /// Primal-dual active-set corrections a speculative start gets: where a
    /// boundary cuts its step (the active set moved), the full step is
    /// taken and every row guessed anew (active where its multiplier
    /// exceeds its slack), while no guess sends more than twice as many
    /// rows across their bounds as the fewest before it.
    pub speculative_corrections: usize,
    /// A row a correction guesses active keeps its slack at
    /// [`IpmTuning::speculative_floor`] and its multiplier at least this.
    pub correction_multiplier: f64,
    /// A row a correction guesses inactive keeps its slack at least this
    /// and its multiplier at [`IpmTuning::speculative_floor`].
    pub correction_slack: f64,
    /// A speculative start's steps go this near the boundary at most: the
    /// fraction to the boundary is `1 - min(mu, this)` (its rows at the
    /// floor would cut every step at 0.995).
    pub speculative_boundary_gap: f64,
    /// The fraction to the boundary of the other starts.
    pub fraction_to_boundary: f64,
    /// The largest step length a ratio test considers (a row whose
    /// direction is nearly zero must not make it infinite).
    pub step_cap: f64,
    /// Stationarity's tolerance is `min(relaxation tol, max(tol, floor))`
    /// times the gradient's scale: its rounding floor is about
    /// `eps max(sigma) |C|`, so tight tolerances ask it for less.
    pub stationarity_relaxation: f64,
    /// See [`IpmTuning::stationarity_relaxation`].
    pub stationarity_floor: f64,
    /// The largest complementarity must be below `max(tol, this)`, not
    /// only the mean: single rows near their corner can keep the controls
    /// far from the solution. Below the floor it is not asked for, so at
    /// tolerances under it the solution is about as close as the floor
    /// allows, not the tolerance: real-time steps need no more, and S7's
    /// nearly active soft rows fail more QPs without it (`benches/NOTES.md`).
    /// `solve` stopping on the KKT residuals holds it to the tolerance
    /// itself; set it to the tolerance to have that in the RTI loop too.
    pub complementarity_floor: f64,
    /// Residuals within this factor of the tolerances make a stop
    /// [`QpStatus::AlmostSolved`](crate::QpStatus::AlmostSolved).
    pub almost_factor: f64,
    /// Complementarity below this fraction of the tolerance with the
    /// residuals still above it: they are at their rounding floor, and the
    /// solve stops (almost solved) before the factors become singular.
    pub stall_ratio: f64,
    /// Multipliers beyond this mean the hard rows have no common point.
    pub divergence: f64,
}

impl Default for IpmTuning {
    fn default() -> Self {
        IpmTuning {
            warm_start_floor: 1e-3,
            warm_start_centrality: 1e-2,
            warm_start_patience: 3,
            warm_start_short_step: 0.2,
            speculative_floor: 1e-10,
            speculative_centrality: 0.0,
            speculative_target: 1e-9,
            speculative_steps: 2,
            speculative_least_step: 0.9,
            speculative_corrections: 8,
            correction_multiplier: 1e-3,
            correction_slack: 1e-3,
            speculative_boundary_gap: 5e-3,
            fraction_to_boundary: 0.995,
            step_cap: 1e12,
            stationarity_relaxation: 1e3,
            stationarity_floor: 1e-6,
            complementarity_floor: 1e-8,
            almost_factor: 1e3,
            stall_ratio: 1e-6,
            divergence: 1e14,
        }
    }
}

impl IpmTuning {
    /// Checks that every value is in its range.
    pub fn validate(&self) -> Result<(), SolverError> {
        let positive = [
            self.warm_start_floor,
            self.speculative_floor,
            self.speculative_target,
            self.correction_multiplier,
            self.correction_slack,
            self.step_cap,
            self.stationarity_relaxation,
            self.stationarity_floor,
            self.complementarity_floor,
            self.almost_factor,
            self.stall_ratio,
            self.divergence,
        ];
        let nonnegative = [self.warm_start_centrality, self.speculative_centrality, self.speculative_boundary_gap];
        let fractions = [self.warm_start_short_step, self.speculative_least_step, self.fraction_to_boundary];
        if !positive.iter().all(|v| v.is_finite() && *v > 0.0) || !nonnegative.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Err(SolverError::Settings("an IpmTuning value is negative, zero or not finite where it must be positive"));
        }
        if !fractions.iter().all(|v| *v > 0.0 && *v <= 1.0) || self.speculative_boundary_gap >= 1.0 {
            return Err(SolverError::Settings("an IpmTuning step fraction is outside (0, 1]"));
        }
        if self.warm_start_patience == 0 || self.speculative_steps == 0 {
            return Err(SolverError::Settings("IpmTuning's warm_start_patience and speculative_steps must be at least 1"));
        }
        Ok(())
    }
}

/// Settings of the clarabel back end.
#[derive(Clone, Debug, PartialEq)]
pub struct ClarabelSettings {
    /// The QP clarabel is given.
    pub form: QpForm,
    /// clarabel's tolerances on the duality gap (absolute and relative) and
    /// on feasibility; tighter than its defaults (1e-8), as it is the
    /// reference the other back ends are tested against.
    pub tolerance: f64,
    /// clarabel's iteration bound.
    pub max_iterations: u32,
}

impl Default for ClarabelSettings {
    fn default() -> Self {
        ClarabelSettings { form: QpForm::Sparse, tolerance: 1e-10, max_iterations: 100 }
    }
}

impl ClarabelSettings {
    /// clarabel on the sparse QP.
    pub fn sparse() -> Self {
        ClarabelSettings::default()
    }

    /// clarabel on the condensed QP.
    pub fn condensed() -> Self {
        ClarabelSettings { form: QpForm::Condensed, ..ClarabelSettings::default() }
    }

    /// Sets the tolerance.
    pub fn tolerance(mut self, tol: f64) -> Self {
        self.tolerance = tol;
        self
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SolverError> {
        if !(self.tolerance > 0.0 && self.tolerance <= MAX_QP_TOLERANCE) {
            return Err(SolverError::Settings("the clarabel tolerance must be in (0, 0.1]"));
        }
        if self.max_iterations == 0 {
            return Err(SolverError::Settings("clarabel's max_iterations must be at least 1"));
        }
        Ok(())
    }
}
