//! The QP of one step as matrices, for general QP solvers:
//!
//! `min 1/2 z' P z + q' z  s.t.  A_eq z = b_eq,  A_in z <= b_in`
//!
//! with the rows of `A` stacked (equalities first). Values live in dense
//! scratch matrices that the condensing or the sparse builder writes; the
//! sparsity pattern is fixed when the QP is created, and only entries inside
//! it are ever written, so every update keeps the pattern.

use crate::qp::rows::Rows;
use crate::qp::QpStatus;
use alloc::vec::Vec;
use nalgebra::{DMatrix, DVector, DVectorView};

/// A QP with fixed dimensions and sparsity pattern.
pub struct Qp {
    /// Number of variables.
    pub n: usize,
    /// Number of equality rows (the first rows of `a`).
    pub m_eq: usize,
    /// Hessian, `n x n`; the upper triangle is what back ends read.
    pub p: DMatrix<f64>,
    /// Gradient.
    pub q: DVector<f64>,
    /// Constraint matrix, `m x n`.
    pub a: DMatrix<f64>,
    /// Right-hand sides.
    pub b: DVector<f64>,
    /// Column-major `(row, col)` of the upper triangle of `p` inside the pattern.
    pub p_pattern: Vec<(usize, usize)>,
    /// Column-major `(row, col)` of `a` inside the pattern.
    pub a_pattern: Vec<(usize, usize)>,
}

/// Builds a pattern from rectangular blocks.
pub struct PatternBuilder {
    rows: usize,
    cols: usize,
    mask: Vec<bool>,
}

impl PatternBuilder {
    /// An empty `rows x cols` pattern.
    pub fn new(rows: usize, cols: usize) -> Self {
        PatternBuilder { rows, cols, mask: vec![false; rows * cols] }
    }

    /// Marks the block at `(r0, c0)` of size `nr x nc`.
    pub fn block(&mut self, r0: usize, c0: usize, nr: usize, nc: usize) {
        for c in c0..c0 + nc {
            for r in r0..r0 + nr {
                self.mask[r + c * self.rows] = true;
            }
        }
    }

    /// Marks one entry.
    pub fn entry(&mut self, r: usize, c: usize) {
        self.mask[r + c * self.rows] = true;
    }

    /// The marked entries in column-major order; `upper` keeps `row <= col` only.
    pub fn entries(&self, upper: bool) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for c in 0..self.cols {
            for r in 0..self.rows {
                if self.mask[r + c * self.rows] && (!upper || r <= c) {
                    out.push((r, c));
                }
            }
        }
        out
    }
}

impl Qp {
    /// A QP of `n` variables, `m_eq` equality and `m_in` inequality rows,
    /// with the given patterns (a `PatternBuilder` each).
    pub fn new(n: usize, m_eq: usize, m_in: usize, p: &PatternBuilder, a: &PatternBuilder) -> Self {
        let m = m_eq + m_in;
        Qp {
            n,
            m_eq,
            p: DMatrix::zeros(n, n),
            q: DVector::zeros(n),
            a: DMatrix::zeros(m, n),
            b: DVector::zeros(m),
            p_pattern: p.entries(true),
            a_pattern: a.entries(false),
        }
    }

    /// Total number of rows.
    pub fn m(&self) -> usize {
        self.a.nrows()
    }
}

/// A QP solver that is created once for a QP's dimensions and pattern, then
/// called every step.
pub trait QpBackend {
    /// Takes the new values of `P` and `A` (preparation).
    fn update_matrices(&mut self, qp: &Qp);
    /// Takes `q` and `b` and solves (feedback).
    fn solve(&mut self, qp: &Qp) -> QpStatus;
    /// The primal solution.
    fn primal(&self) -> &[f64];
    /// The multipliers of the rows (nonnegative on inequality rows).
    fn dual(&self) -> &[f64];
    /// Iterations of the last solve.
    fn iterations(&self) -> u32;
    /// The tolerance of its gap and feasibility tests.
    fn tolerance(&self) -> f64;
    /// Sets that tolerance for the next solves.
    fn set_tolerance(&mut self, tol: f64);
}

/// The QP with its initial-state dependence kept apart, so that the
/// feedback only inserts `dx0`: `q = q_c + Gq dx0`, `b = b_c + Gb dx0`.
pub struct QpWithX0 {
    /// The QP as the back end reads it.
    pub qp: Qp,
    /// `q` at `dx0 = 0`.
    pub q_c: DVector<f64>,
    /// `dq / d(dx0)`.
    pub gq: DMatrix<f64>,
    /// `b` at `dx0 = 0`.
    pub b_c: DVector<f64>,
    /// `db / d(dx0)`.
    pub gb: DMatrix<f64>,
}

impl QpWithX0 {
    /// The split QP for `qp` with an initial state of `nx` entries.
    pub fn new(qp: Qp, nx: usize) -> Self {
        let (n, m) = (qp.n, qp.m());
        QpWithX0 { qp, q_c: DVector::zeros(n), gq: DMatrix::zeros(n, nx), b_c: DVector::zeros(m), gb: DMatrix::zeros(m, nx) }
    }

    /// Feedback: `q` and `b` for the initial-state step `dx0`.
    pub fn insert_x0(&mut self, dx0: &DVectorView<f64>) {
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
        out.qp.p[(c, c)] = s.quadratic_weight();
        out.q_c[c] = 0.5 * s.penalty.l1;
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
