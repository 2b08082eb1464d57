//! Errors of the solvers. None allocates, so they can be returned from the
//! real-time path.

use crate::model::ModelError;

/// Why a solver call was refused. A refused call leaves the solver as it was.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// A value was NaN or infinite.
    #[error("{what} is not finite at stage {stage}, index {index}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// The stage it was given for (0 where there is none).
        stage: usize,
        /// The component.
        index: usize,
    },
    /// A slice had the wrong length.
    #[error("{what} has length {found}, expected {expected}")]
    Dimension {
        /// Which input.
        what: &'static str,
        /// The length the problem needs.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// A stage index beyond the horizon.
    #[error("stage {stage} is outside the horizon 0..={horizon}")]
    StageOutOfRange {
        /// The stage given.
        stage: usize,
        /// The horizon `N`.
        horizon: usize,
    },
    /// A bound was set where the declaration has none (the QP's rows are
    /// fixed when the solver is created), or set to an infinite or empty value.
    #[error("bound {what}[{index}] cannot be set: {reason}")]
    Bound {
        /// Which bound vector.
        what: &'static str,
        /// The component.
        index: usize,
        /// Why.
        reason: &'static str,
    },
    /// A weight matrix that is not symmetric.
    #[error("the weight matrix of stage {stage} is not symmetric")]
    NotSymmetric {
        /// The stage.
        stage: usize,
    },
    /// A weight, noise or covariance without the sign or definiteness its
    /// method needs.
    #[error("the {what} of stage {stage} {reason}")]
    NotDefinite {
        /// Which input.
        what: &'static str,
        /// The stage it was given for (0 where there is none).
        stage: usize,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A matrix the method must invert is singular (to rounding).
    #[error("the {what} cannot be inverted")]
    Singular {
        /// Which matrix.
        what: &'static str,
    },
    /// Settings that do not fit together or out of range.
    #[error("invalid settings: {0}")]
    Settings(&'static str),
    /// The QP back end could not be created.
    #[error("the QP back end could not be created")]
    QpSetup,
    /// A generated model function refused its arguments (a bug in the caller's sizes).
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// Refuses a slice of the wrong length.
pub(crate) fn check_len(what: &'static str, expected: usize, v: &[f64]) -> Result<(), SolverError> {
    if v.len() == expected {
        Ok(())
    } else {
        Err(SolverError::Dimension { what, expected, found: v.len() })
    }
}

/// Refuses a NaN or infinite value.
pub(crate) fn check_finite(what: &'static str, stage: usize, v: &[f64]) -> Result<(), SolverError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(SolverError::NonFinite { what, stage, index }),
        None => Ok(()),
    }
}

/// Refuses a negative entry (a diagonal weight, a standard deviation).
pub(crate) fn check_nonnegative(what: &'static str, stage: usize, v: &[f64]) -> Result<(), SolverError> {
    if v.iter().any(|&x| x < 0.0) {
        Err(SolverError::NotDefinite { what, stage, reason: "has a negative entry" })
    } else {
        Ok(())
    }
}

/// Refuses a column-major `n x n` matrix that is not symmetric (to a
/// relative 1e-12).
pub(crate) fn check_symmetric(stage: usize, n: usize, w: &[f64]) -> Result<(), SolverError> {
    let asymmetric = |i: usize, j: usize| {
        let (a, b) = (w[i + j * n], w[j + i * n]);
        (a - b).abs() > 1e-12 * (1.0 + a.abs().max(b.abs()))
    };
    if (0..n).any(|i| (0..i).any(|j| asymmetric(i, j))) {
        Err(SolverError::NotSymmetric { stage })
    } else {
        Ok(())
    }
}

/// Both checks, for inputs that belong to no stage.
pub(crate) fn check_input(what: &'static str, expected: usize, v: &[f64]) -> Result<(), SolverError> {
    check_len(what, expected, v)?;
    check_finite(what, 0, v)
}
