//! The right-hand sides of the QP's rows, from the guess, the bounds and
//! the constraint values of the linearization (the declared bounds of the
//! path and terminal constraints).

use super::data::ProblemData;
use crate::model::OcpModel;
use crate::qp::rows::RhsEntry;
use crate::qp::{OcpQp, Rows};

/// The right-hand side of a row that bounds `value + step` where the step
/// is `coef * z`: `value + step <= hi` gives `b = hi - value`, and
/// `value + step >= lo` gives `b = value - lo` (row negated).
#[inline]
fn rhs(upper: bool, value: f64, lo: f64, hi: f64) -> f64 {
    // hi - v or v - lo as one expression, without a branch (a branch per
    // row kept the loops below scalar): the negation of lo - v is exact, so
    // the values are those of the two differences.
    let (bound, sign) = if upper { (hi, 1.0) } else { (lo, -1.0) };
    sign * (bound - value)
}

/// The right-hand side of every catalog row, `coef' z <= rhs` for the step
/// `z = (dx, du, s)`, into `qp.rhs`.
pub fn row_rhs_into<M: OcpModel>(rows: &Rows, at: &ProblemData, qp: &mut OcpQp) {
    let OcpQp { g, g_n, rhs: b, .. } = qp;
    let b = b.as_mut_slice();
    assert_eq!(b.len(), rows.len());
    let by = &rows.by_kind;
    let mut fill = |entries: &[RhsEntry], values: &[f64], lower: &[f64], upper: &[f64]| {
        for e in entries {
            b[e.row] = rhs(e.upper, values[e.offset], lower[e.i], upper[e.i]);
        }
    };
    fill(&by.control, at.u.as_slice(), at.u_lower.as_slice(), at.u_upper.as_slice());
    fill(&by.state, at.x.as_slice(), at.x_lower.as_slice(), at.x_upper.as_slice());
    fill(&by.path, g.as_slice(), M::PATH_LOWER, M::PATH_UPPER);
    fill(&by.terminal, g_n.as_slice(), M::TERMINAL_LOWER, M::TERMINAL_UPPER);
    for &r in &by.slack {
        b[r] = 0.0;
    }
}
