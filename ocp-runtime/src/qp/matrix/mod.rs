//! General QP solvers on the stagewise QP: the QP is written out as
//! matrices, sparse (every stage's variables) or condensed (the states
//! eliminated), and handed to a solver of [`dense::QpBackend`] (clarabel).

use alloc::{boxed::Box, string::String, vec::Vec};
mod clarabel;
mod condensed;
mod dense;
mod sparse;

use super::step_measure::{soft_row_correction, SlackSides};
use super::{OcpQp, OcpQpSolver, QpStatus, Rows};
use crate::settings::{ClarabelSettings, QpForm};
use condensed::Condensed;
use dense::{QpBackend, QpWithX0};
use nalgebra::{DMatrix, DVectorView};
use sparse::Sparse;

/// The matrices of one form.
#[allow(clippy::large_enum_variant, reason = "one builder per solver, made once and never moved on the real-time path")]
enum Builder {
    Condensed(Condensed),
    Sparse(Sparse),
}

impl Builder {
    fn out(&self) -> &QpWithX0 {
        match self {
            Builder::Condensed(c) => &c.out,
            Builder::Sparse(s) => &s.out,
        }
    }
}

/// A stagewise QP written as matrices for a general solver.
pub(crate) struct MatrixSolver {
    builder: Builder,
    backend: Box<dyn QpBackend>,
    rows: Rows,
    nx: usize,
    /// Per slack, its rows, for the step measure.
    slack_sides: Vec<SlackSides>,
    /// The slacks' penalties `(l1, l2)`.
    penalties: (Vec<f64>, Vec<f64>),
}

impl MatrixSolver {
    /// The QP of `n` stages of sizes `(nx, nu, ng, ngn)` with the catalog
    /// `rows`, in the form and with the tolerances of `settings`.
    pub fn clarabel(
        (nx, nu, ng, ngn): (usize, usize, usize, usize),
        n: usize,
        rows: Rows,
        settings: &ClarabelSettings,
    ) -> Result<Self, String> {
        let builder = match settings.form {
            QpForm::Condensed => Builder::Condensed(Condensed::new(nx, nu, ng, ngn, n, &rows)),
            QpForm::Sparse => Builder::Sparse(Sparse::new(nx, nu, n, &rows)),
        };
        let backend = Box::new(clarabel::ClarabelBackend::new(&builder.out().qp, settings)?);
        let slack_sides = rows.slack_sides();
        let penalties = rows.slacks.iter().map(|s| (s.penalty.l1, s.quadratic_weight())).unzip();
        Ok(MatrixSolver { builder, backend, rows, nx, slack_sides, penalties })
    }

    fn slack_offset(&self) -> usize {
        match &self.builder {
            Builder::Condensed(c) => c.slack_offset(),
            Builder::Sparse(s) => s.slack_offset(),
        }
    }
}

impl OcpQpSolver for MatrixSolver {
    fn prepare(&mut self, qp: &OcpQp) -> bool {
        if !qp.matrices_are_finite() {
            return false;
        }
        match &mut self.builder {
            Builder::Condensed(c) => c.build(qp, &self.rows),
            Builder::Sparse(s) => s.build(qp, &self.rows),
        }
        self.backend.update_matrices(&self.builder.out().qp);
        true
    }

    fn solve(&mut self, _qp: &OcpQp, dx0: &[f64]) -> QpStatus {
        let out = match &mut self.builder {
            Builder::Condensed(c) => &mut c.out,
            Builder::Sparse(s) => &mut s.out,
        };
        out.insert_x0(&DVectorView::from_slice(dx0, self.nx));
        let status = self.backend.solve(&out.qp);
        if status.is_usable() && !self.backend.primal().iter().all(|v| v.is_finite()) {
            return QpStatus::Failed;
        }
        status
    }

    fn iterations(&self) -> u32 {
        self.backend.iterations()
    }

    fn step_into(&self, qp: &OcpQp, dx0: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>) {
        let z = self.backend.primal();
        match &self.builder {
            Builder::Condensed(c) => c.expand(z, qp, dx0, dx, du),
            Builder::Sparse(s) => s.expand(z, dx, du),
        }
    }

    fn kkt_and_slack(&self, ocp: &OcpQp) -> (f64, f64) {
        let qp = &self.builder.out().qp;
        let z = self.backend.primal();
        let g: f64 = qp.q.iter().zip(z).map(|(q, z)| q * z).sum::<f64>();
        let mut rows: f64 = self.backend.dual().iter().zip(qp.b.iter()).map(|(l, b)| (l * b).abs()).sum();
        let slacks = &z[self.slack_offset()..];
        // On the catalog's right-hand sides at the linearization point:
        // the sparse form's own, the condensed form's once its step is zero.
        let (l1, l2) = (&self.penalties.0, &self.penalties.1);
        let (to_g, to_rows) = soft_row_correction(&self.slack_sides, (l1, l2), (ocp.rhs.as_slice(), self.row_multipliers()), slacks);
        rows += to_rows;
        ((g + to_g).abs() + rows, slacks.iter().fold(0.0f64, |m, &s| m.max(s)))
    }

    fn row_multipliers(&self) -> &[f64] {
        // The catalog's rows sit below the equalities (the sparse form's dynamics).
        &self.backend.dual()[self.builder.out().qp.m_eq..]
    }

    fn multiplier_bound(&self) -> f64 {
        crate::linalg::max_abs(self.backend.dual())
    }

    fn tolerance(&self) -> f64 {
        self.backend.tolerance()
    }

    fn set_tolerance(&mut self, tol: f64) {
        self.backend.set_tolerance(tol);
    }

    fn needs_semidefinite_blocks(&self) -> bool {
        // clarabel needs its whole Hessian semidefinite: the sparse form's
        // is the stage blocks themselves, the condensed form's their
        // reduction to the dynamics.
        matches!(self.builder, Builder::Sparse(_))
    }

    fn size(&self) -> (usize, usize) {
        let qp = &self.builder.out().qp;
        (qp.n, qp.m())
    }
}
