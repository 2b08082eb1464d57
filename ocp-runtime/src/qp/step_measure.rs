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

#[cfg(test)]
mod tests {
    //! The correction on hand-worked values, and the catalog of a slack's rows.

    use super::*;
    use crate::model::SoftPenalty;
    use crate::qp::rows::{Row, RowsByKind, Slack};
    use alloc::vec::Vec;

    /// Slack 0 softens an upper row (catalog row 0) and a lower row (row 1);
    /// row 2 is its own `-s_0 <= 0`.
    const SIDES: [SlackSides; 1] = [SlackSides { upper: Some(0), lower: Some(1), own: 2 }];

    #[test]
    fn a_slack_knows_its_upper_its_lower_and_its_own_row() {
        let row = |kind, upper, slack| Row { kind, upper, slack, constant_coefficients: true };
        let rows = Rows {
            rows: Vec::from([
                row(RowKind::Control { k: 0, i: 0 }, true, None),
                row(RowKind::Path { k: 0, i: 0 }, false, Some(1)),
                row(RowKind::Path { k: 0, i: 1 }, true, Some(0)),
                row(RowKind::Slack { j: 0 }, true, None),
                row(RowKind::Path { k: 0, i: 1 }, false, Some(0)),
                row(RowKind::Slack { j: 1 }, true, None),
            ]),
            slacks: Vec::from([Slack { penalty: SoftPenalty { l1: 1.0, l2: 0.0 } }; 2]),
            stage_start: Vec::from([0, 6, 6]),
            by_kind: RowsByKind::default(),
        };
        let sides = rows.slack_sides();
        let got: Vec<_> = sides.iter().map(|s| (s.upper, s.lower, s.own)).collect();
        assert_eq!(got, [(Some(2), Some(4), 3), (None, Some(1), 5)]);
    }

    #[test]
    fn a_violated_side_is_measured_from_its_held_slack() {
        // Upper row violated by 0.3 at z = 0 (rhs -0.3), lower row 0.1 inside:
        // the held slack is 0.3. g'z: (l1/2 + l2 h)(s - h) - l1 s / 2 =
        // (1 + 1.2)(0.5 - 0.3) - 0.5 = -0.06. Rows: |1.5 (-0.3 + 0.3)| - 0.45,
        // |0 (0.1 + 0.3)| - 0 and |0.25 (0 + 0.3)| - 0: -0.375.
        let (to_g, to_rows) = soft_row_correction(&SIDES, (&[2.0], &[4.0]), (&[-0.3, 0.1, 0.0], &[1.5, 0.0, 0.25]), &[0.5]);
        assert!((to_g + 0.06).abs() < 1e-15 && (to_rows + 0.375).abs() < 1e-15, "{to_g} {to_rows}");
    }

    #[test]
    fn the_held_slack_is_the_larger_violation_of_either_side() {
        // The lower row violated by 0.2, the upper by 0.05: h = 0.2.
        // g'z: (0.5 + 0.2)(0.2 - 0.2) - 0.5 * 0.2 = -0.1. Rows: |2 (-0.05 + 0.2)|
        // - 0.1, |-1 (-0.2 + 0.2)| - 0.2 and |3 (0 + 0.2)| - 0: 0.6.
        let (to_g, to_rows) = soft_row_correction(&SIDES, (&[1.0], &[1.0]), (&[-0.05, -0.2, 0.0], &[2.0, -1.0, 3.0]), &[0.2]);
        assert!((to_g + 0.1).abs() < 1e-15 && (to_rows - 0.6).abs() < 1e-15, "{to_g} {to_rows}");
    }

    #[test]
    fn no_violated_side_no_correction() {
        let got = soft_row_correction(&SIDES, (&[2.0], &[4.0]), (&[0.0, 0.1, 0.0], &[1.5, 2.0, 0.25]), &[0.5]);
        assert_eq!(got, (0.0, 0.0));
    }
}
