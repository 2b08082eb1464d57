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

#[cfg(test)]
mod tests {
    //! The bookkeeping on a hand-made catalog: two stages, each with a path
    //! constraint's upper and lower row, then a terminal upper row.

    use super::*;
    use crate::qp::rows::{Row, RowsByKind};

    const N: usize = 2;

    fn rows() -> Rows {
        let row = |kind, upper| Row { kind, upper, slack: None, constant_coefficients: false };
        let path = |k| [row(RowKind::Path { k, i: 0 }, true), row(RowKind::Path { k, i: 0 }, false)];
        let mut catalog = Vec::new();
        catalog.extend(path(0));
        catalog.extend(path(1));
        catalog.push(row(RowKind::Terminal { i: 0 }, true));
        Rows { rows: catalog, slacks: Vec::new(), stage_start: Vec::from([0, 2, 4, 5]), by_kind: RowsByKind::default() }
    }

    /// Estimates for 2 states, 1 path and 1 terminal constraint.
    fn with(lambda: [f64; 5]) -> (Multipliers, Rows) {
        let rows = rows();
        let mut m = Multipliers::new((2, 1, 1), N, &rows);
        m.lambda.as_mut_slice().copy_from_slice(&lambda);
        m.derive_constraints(&rows);
        (m, rows)
    }

    #[test]
    fn a_constraint_is_its_upper_row_less_its_lower_one() {
        let (m, _) = with([3.0, 1.0, 0.0, 2.0, 5.0]);
        assert_eq!((m.mu(0), m.mu(1), m.mu_n()), (&[2.0][..], &[-2.0][..], &[5.0][..]));
        assert_eq!(m.lambda(), [3.0, 1.0, 0.0, 2.0, 5.0]);
    }

    #[test]
    fn take_keeps_the_estimates_before_and_shorten_blends_towards_them() {
        let (mut m, rows) = with([3.0, 1.0, 0.0, 2.0, 5.0]);
        m.nu.copy_from_slice(&[1.0, 2.0, 3.0, 4.0]);
        // A QP with only a state gradient: its dynamics' multipliers are the
        // next stage's gradient, nu_{k-1} = q_{x,k}.
        let mut qp = OcpQp::new((2, 1, 1, 1), N, &rows);
        qp.q_x.copy_from_slice(&[0.0, 0.0, 10.0, 20.0, 30.0, 40.0]);
        let (dx, du) = (DMatrix::zeros(2, N + 1), DMatrix::zeros(1, N));
        m.take(&qp, &rows, (&dx, &du), &[7.0, 0.0, 1.0, 1.0, -1.0]);
        assert_eq!(m.nu.as_slice(), [10.0, 20.0, 30.0, 40.0]);
        assert_eq!((m.mu(0), m.mu(1), m.mu_n()), (&[7.0][..], &[0.0][..], &[-1.0][..]));
        // A quarter of the way from the estimates before.
        m.shorten(0.25, &rows);
        assert_eq!(m.nu.as_slice(), [3.25, 6.5, 9.75, 13.0]);
        assert_eq!(m.lambda(), [4.0, 0.75, 0.25, 1.75, 3.5]);
        assert_eq!((m.mu(0), m.mu(1), m.mu_n()), (&[3.25][..], &[-1.5][..], &[3.5][..]));
        // A full step keeps the QP's.
        m.take(&qp, &rows, (&dx, &du), &[7.0, 0.0, 1.0, 1.0, -1.0]);
        m.shorten(1.0, &rows);
        assert_eq!(m.lambda(), [7.0, 0.0, 1.0, 1.0, -1.0]);
    }

    #[test]
    fn shift_moves_every_estimate_one_stage_forward_and_forget_zeroes_them() {
        let (mut m, rows) = with([3.0, 1.0, 0.0, 2.0, 5.0]);
        m.nu.copy_from_slice(&[1.0, 2.0, 3.0, 4.0]);
        m.shift(&rows);
        // Stage 0's rows take stage 1's; the last stage's and the terminal
        // row keep theirs, as the Riccati IPM's warm start does.
        assert_eq!(m.lambda(), [0.0, 2.0, 0.0, 2.0, 5.0]);
        assert_eq!(m.nu.as_slice(), [3.0, 4.0, 3.0, 4.0]);
        assert_eq!((m.mu(0), m.mu(1)), (&[-2.0][..], &[-2.0][..]));
        m.forget();
        assert!(m.lambda().iter().chain(m.nu.as_slice()).chain(m.mu(0)).chain(m.mu(1)).chain(m.mu_n()).all(|&v| v == 0.0));
        assert!(m.nu_prev.iter().chain(m.lambda_prev.iter()).all(|&v| v == 0.0));
    }
}
