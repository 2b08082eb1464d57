//! The NLP's multiplier estimates, taken from each QP solution along the
//! step: what the exact Hessian contracts its second derivatives with, and
//! what the KKT residuals of `solve` are measured with.

use crate::linalg::col;
use crate::qp::riccati::shift_map;
use crate::qp::{OcpQp, RowKind, Rows};
use alloc::vec::Vec;
use nalgebra::{DMatrix, DVector};

/// Multiplier estimates in QP units (half the cost).
pub(crate) struct Multipliers {
    /// Of the dynamics, one column per stage `0..N`.
    nu: DMatrix<f64>,
    /// Of the catalog's rows, in its order.
    lambda: DVector<f64>,
    /// Of the path constraints (`ng x N`: a row's upper side less its lower
    /// side) and of the terminal ones, from `lambda`.
    mu: DMatrix<f64>,
    mu_n: DVector<f64>,
    /// The estimates before the last QP's, for a shortened step.
    nu_prev: DMatrix<f64>,
    lambda_prev: DVector<f64>,
    /// Per row, the row one stage later in the same place (as the Riccati
    /// IPM shifts its warm start), and the scratch of that shift.
    shift_src: Vec<usize>,
    lambda_shifted: DVector<f64>,
}

impl Multipliers {
    /// Zero estimates for `n` stages of `nx` states, `ng` path and `ngn`
    /// terminal constraints, over the catalog `rows`.
    pub fn new((nx, ng, ngn): (usize, usize, usize), n: usize, rows: &Rows) -> Self {
        Multipliers {
            nu: DMatrix::zeros(nx, n),
            lambda: DVector::zeros(rows.len()),
            mu: DMatrix::zeros(ng, n),
            mu_n: DVector::zeros(ngn),
            nu_prev: DMatrix::zeros(nx, n),
            lambda_prev: DVector::zeros(rows.len()),
            shift_src: shift_map(rows, n),
            lambda_shifted: DVector::zeros(rows.len()),
        }
    }

    /// The dynamics' estimates.
    pub fn nu(&self) -> &DMatrix<f64> {
        &self.nu
    }

    /// The rows' estimates.
    pub fn lambda(&self) -> &[f64] {
        self.lambda.as_slice()
    }

    /// Stage `k`'s path constraints' estimates.
    pub fn mu(&self, k: usize) -> &[f64] {
        col(&self.mu, k)
    }

    /// The terminal constraints' estimates.
    pub fn mu_n(&self) -> &[f64] {
        self.mu_n.as_slice()
    }

    /// Takes the multipliers of the QP just solved (its step and row
    /// multipliers `lambda`) as the estimates, the full step's; the ones
    /// before are kept for [`Multipliers::shorten`].
    pub fn take(&mut self, qp: &OcpQp, rows: &Rows, step: (&DMatrix<f64>, &DMatrix<f64>), lambda: &[f64]) {
        core::mem::swap(&mut self.nu, &mut self.nu_prev);
        core::mem::swap(&mut self.lambda, &mut self.lambda_prev);
        qp.dynamics_multipliers(rows, step, lambda, &mut self.nu);
        self.lambda.as_mut_slice().copy_from_slice(lambda);
        self.derive_constraints(rows);
    }

    /// After a step shortened to `alpha` of the QP's: the estimates the
    /// same fraction of the way from the previous ones to the QP's.
    pub fn shorten(&mut self, alpha: f64, rows: &Rows) {
        if alpha == 1.0 {
            return;
        }
        let blend = |est: &mut [f64], prev: &[f64]| est.iter_mut().zip(prev).for_each(|(e, p)| *e = p + alpha * (*e - p));
        blend(self.nu.as_mut_slice(), self.nu_prev.as_slice());
        blend(self.lambda.as_mut_slice(), self.lambda_prev.as_slice());
        self.derive_constraints(rows);
    }

    /// The path and terminal constraints' estimates from the rows'.
    fn derive_constraints(&mut self, rows: &Rows) {
        self.mu.fill(0.0);
        self.mu_n.fill(0.0);
        for (row, &l) in rows.rows.iter().zip(self.lambda.iter()) {
            let l = if row.upper { l } else { -l };
            match row.kind {
                RowKind::Path { k, i } => self.mu[(i, k)] += l,
                RowKind::Terminal { i } => self.mu_n[i] += l,
                RowKind::Control { .. } | RowKind::State { .. } | RowKind::Slack { .. } => {}
            }
        }
    }

    /// Every estimate one stage forward, as the guess is shifted: the
    /// rows' too, which the convexity check reads as the active set.
    pub fn shift(&mut self, rows: &Rows) {
        let rows_nu = self.nu.nrows();
        self.nu.as_mut_slice().copy_within(rows_nu.., 0);
        self.lambda_shifted.as_mut_slice().copy_from_slice(self.lambda.as_slice());
        for (l, &src) in self.lambda.iter_mut().zip(&self.shift_src) {
            *l = self.lambda_shifted[src];
        }
        self.derive_constraints(rows);
    }

    /// Every estimate zero.
    pub fn forget(&mut self) {
        for m in [&mut self.nu, &mut self.mu, &mut self.nu_prev] {
            m.fill(0.0);
        }
        for v in [&mut self.lambda, &mut self.mu_n, &mut self.lambda_prev] {
            v.fill(0.0);
        }
    }
}
