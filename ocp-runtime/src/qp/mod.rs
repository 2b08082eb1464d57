//! The QP that one RTI step solves, in one form for every back end:
//!
//! `min 1/2 z' P z + q' z  s.t.  A_eq z = b_eq,  A_in z <= b_in`
//!
//! with the rows of `A` stacked (equalities first). Values live in dense
//! scratch matrices that the condensing or the sparse builder writes; the
//! sparsity pattern is fixed when the QP is created, and only entries inside
//! it are ever written, so every update keeps the pattern.

pub mod clarabel;
pub mod riccati_ipm;


use nalgebra::{DMatrix, DVector};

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

/// What a QP solve ended with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved to the back end's tolerance.
    Solved,
    /// Solved to a reduced accuracy.
    AlmostSolved,
    /// No point satisfies the (linearized, hard) constraints.
    Infeasible,
    /// Iteration limit reached.
    MaxIterations,
    /// A numerical failure or lack of progress.
    Failed,
}

impl QpStatus {
    /// Whether the solution can be used.
    pub fn is_usable(self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::AlmostSolved)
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
}
