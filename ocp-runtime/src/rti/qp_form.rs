//! What both QP forms share: the QP with its initial-state dependence kept
//! apart, so that feedback only inserts `dx0`:
//! `q = q_c + Gq dx0`, `b = b_c + Gb dx0`.

use super::linearize::Linearization;
use super::rows::{RhsEntry, RowKind, Rows};
use crate::qp::Qp;
use nalgebra::{DMatrix, DVector};

/// The guess and bounds the QP is built around.
pub struct Around<'a> {
    pub x: &'a DMatrix<f64>,
    pub u: &'a DMatrix<f64>,
    pub x_lower: &'a DVector<f64>,
    pub x_upper: &'a DVector<f64>,
    pub u_lower: &'a DVector<f64>,
    pub u_upper: &'a DVector<f64>,
    pub path_lower: &'a [f64],
    pub path_upper: &'a [f64],
    pub terminal_lower: &'a [f64],
    pub terminal_upper: &'a [f64],
}

pub struct QpWithX0 {
    pub qp: Qp,
    pub q_c: DVector<f64>,
    pub gq: DMatrix<f64>,
    pub b_c: DVector<f64>,
    pub gb: DMatrix<f64>,
}

impl QpWithX0 {
    pub fn new(qp: Qp, nx: usize) -> Self {
        let (n, m) = (qp.n, qp.m());
        QpWithX0 { qp, q_c: DVector::zeros(n), gq: DMatrix::zeros(n, nx), b_c: DVector::zeros(m), gb: DMatrix::zeros(m, nx) }
    }

    /// Feedback: `q` and `b` for the initial-state step `dx0`.
    pub fn insert_x0(&mut self, dx0: &DVector<f64>) {
        self.qp.q.copy_from(&self.q_c);
        self.qp.q.gemv(1.0, &self.gq, dx0, 1.0);
        self.qp.b.copy_from(&self.b_c);
        self.qp.b.gemv(1.0, &self.gb, dx0, 1.0);
    }
}

/// The penalty parts of the objective: `P_ss = l2`, `q_s = l1 / 2` (the QP
/// minimizes half the cost), and the slack rows `-s <= 0`.
pub fn slack_objective(out: &mut QpWithX0, rows: &Rows, slack_offset: usize) {
    for (j, s) in rows.slacks.iter().enumerate() {
        let c = slack_offset + j;
        out.qp.p[(c, c)] = s.penalty.l2.max(1e-8);
        out.q_c[c] = 0.5 * s.penalty.l1;
    }
}

/// The right-hand side `b_c` of a row that bounds `value + step` where the
/// step is `coef * z`: `value + step <= hi` gives `b = hi - value`, and
/// `value + step >= lo` gives `b = value - lo` (row negated).
#[inline]
pub fn rhs(upper: bool, value: f64, lo: f64, hi: f64) -> f64 {
    // hi - v or v - lo as one expression, without a branch (a branch per
    // row kept `row_rhs_into`'s loops scalar): the negation of lo - v is
    // exact, so the values are those of the two differences.
    let (bound, sign) = if upper { (hi, 1.0) } else { (lo, -1.0) };
    sign * (bound - value)
}

/// The bounds `(lo, hi)` of a row, and the current value of its expression
/// for a control or state row.
pub fn simple_bound(kind: RowKind, at: &Around) -> (f64, f64, f64) {
    match kind {
        RowKind::Control { k, i } => (at.u_lower[i], at.u_upper[i], at.u[(i, k)]),
        RowKind::State { k, i } => (at.x_lower[i], at.x_upper[i], at.x[(i, k)]),
        _ => (0.0, 0.0, 0.0),
    }
}

/// Sign of a row's coefficients.
#[inline]
pub fn sign(upper: bool) -> f64 {
    if upper {
        1.0
    } else {
        -1.0
    }
}

/// Writes the slack coefficient `-1` of every soft row and slack row; the
/// catalog's rows start at `row_offset` of the QP (below any equalities).
pub fn slack_rows(out: &mut QpWithX0, rows: &Rows, slack_offset: usize, row_offset: usize) {
    for (r, row) in rows.rows.iter().enumerate() {
        if let Some(j) = row.slack {
            out.qp.a[(row_offset + r, slack_offset + j)] = -1.0;
        }
    }
}

/// The right-hand side of every catalog row for the step `z = (dx, du, s)`
/// of the uncondensed form: `coef' z <= b`.
pub fn row_rhs_into(rows: &Rows, lin: &Linearization, at: &Around, b: &mut [f64]) {
    assert_eq!(b.len(), rows.len());
    let by = &rows.by_kind;
    let mut fill = |entries: &[RhsEntry], values: &[f64], lower: &[f64], upper: &[f64]| {
        for e in entries {
            b[e.row] = rhs(e.upper, values[e.offset], lower[e.i], upper[e.i]);
        }
    };
    fill(&by.control, at.u.as_slice(), at.u_lower.as_slice(), at.u_upper.as_slice());
    fill(&by.state, at.x.as_slice(), at.x_lower.as_slice(), at.x_upper.as_slice());
    fill(&by.path, lin.g.as_slice(), at.path_lower, at.path_upper);
    fill(&by.terminal, lin.g_n.as_slice(), at.terminal_lower, at.terminal_upper);
    for &r in &by.slack {
        b[r] = 0.0;
    }
}
