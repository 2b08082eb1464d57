//! ACADO's KKT value of a QP solution, `|g' z| + sum |lambda_r b_r|`, the
//! step measure [`Termination::StepMeasure`](crate::Termination::StepMeasure)
//! tests, with the soft rows measured as a step.
//!
//! A slack is a variable of the QP alone: the NLP has none, so the QP's
//! slack is the whole violation, not a change of it. Where a soft row is
//! violated at the linearization point, the plain value keeps the slack's
//! penalty and the row's `lambda b` however converged the iterate is, and a
//! solve that ends with a softened row never converges. Measured from the
//! slack each soft row already needs there (its held slack), both parts
//! vanish once the solution stops moving; where no soft row is violated the
//! correction is zero and the value ACADO's.

use super::rows::{RowKind, Rows};

/// The rows of slack `j`: the upper and lower side it relaxes and its own
/// `-s_j <= 0` row.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SlackSides {
    pub upper: Option<usize>,
    pub lower: Option<usize>,
    pub own: usize,
}

impl Rows {
    /// Per slack, the rows it belongs to.
    pub(crate) fn slack_sides(&self) -> alloc::vec::Vec<SlackSides> {
        let mut sides = alloc::vec![SlackSides { upper: None, lower: None, own: 0 }; self.slacks.len()];
        for (r, row) in self.rows.iter().enumerate() {
            match (row.kind, row.slack) {
                (RowKind::Slack { j }, _) => sides[j].own = r,
                (_, Some(j)) if row.upper => sides[j].upper = Some(r),
                (_, Some(j)) => sides[j].lower = Some(r),
                (_, None) => {}
            }
        }
        sides
    }
}

/// What the soft rows change in the plain KKT value of a solution with
/// slacks `s` and row multipliers `lambda` (catalog order), for the rows'
/// right-hand sides `rhs` at the linearization point: `(to g'z, to the sum
/// of |lambda_r b_r|)`. A slack's part of `g'z` becomes
/// `(l1 / 2 + l2 h)(s - h)` in place of `l1 s / 2` (QP units), with `h` the
/// held slack, and its rows' `b_r` becomes `b_r + h`, their value at
/// `z = 0` with the slack held. `l2` as the back end uses it
/// (`Slack::quadratic_weight`).
pub(crate) fn soft_row_correction(
    sides: &[SlackSides],
    (l1, l2): (&[f64], &[f64]),
    (rhs, lambda): (&[f64], &[f64]),
    s: &[f64],
) -> (f64, f64) {
    let (mut to_g, mut to_rows) = (0.0, 0.0);
    for (j, side) in sides.iter().enumerate() {
        let held = [side.upper, side.lower].into_iter().flatten().map(|r| -rhs[r]).fold(0.0f64, f64::max);
        if held <= 0.0 {
            continue;
        }
        to_g += (0.5 * l1[j] + l2[j] * held) * (s[j] - held) - 0.5 * l1[j] * s[j];
        for r in [side.upper, side.lower, Some(side.own)].into_iter().flatten() {
            to_rows += (lambda[r] * (rhs[r] + held)).abs() - (lambda[r] * rhs[r]).abs();
        }
    }
    (to_g, to_rows)
}
