//! The curvature a Gauss-Newton Hessian leaves out: the exact Hessian of
//! each stage's Lagrangian (with the multipliers of the last QP, taken
//! along the step), the exact Hessian of a general cost, and the
//! regularization that keeps the stage blocks convex.

use crate::linalg::{col, map_eigenvalues};
use crate::model::{ModelError, OcpModel};
use crate::qp::{OcpQp, RowKind, Rows};
use crate::settings::{Hessian, Regularization};
use nalgebra::{DMatrix, DVector};

/// The multiplier estimates and the buffers of the exact Hessian.
pub(crate) struct Curvature {
    exact: bool,
    regularization: Regularization,
    /// The multipliers' estimates: of the dynamics (`nx x N`), of the path
    /// constraints (`ng x N`) and of the terminal ones, in QP units.
    nu: DMatrix<f64>,
    mu: DMatrix<f64>,
    mu_n: DVector<f64>,
    /// The estimates before the last QP's, for a shortened step.
    nu_prev: DMatrix<f64>,
    mu_prev: DMatrix<f64>,
    mu_n_prev: DVector<f64>,
    /// The Lagrangians' multiplier arguments (see [`OcpModel::stage_hessian`]).
    lam: Vec<f64>,
    lam_n: Vec<f64>,
    /// The Hessians the model writes at their nonzeros (its zeros kept).
    hess: Vec<f64>,
    hess_n: Vec<f64>,
    /// One stage block `[Q S; S' R]` and the eigen-decomposition's scratch.
    block: Vec<f64>,
    vectors: Vec<f64>,
    scaled: Vec<f64>,
}

impl Curvature {
    /// The buffers for `n` stages of `M`.
    pub fn new<M: OcpModel>(n: usize, hessian: Hessian, regularization: Regularization) -> Self {
        let (nx, nz) = (M::NX, M::NX + M::NU);
        Curvature {
            exact: hessian == Hessian::Exact,
            regularization,
            nu: DMatrix::zeros(nx, n),
            mu: DMatrix::zeros(M::NG, n),
            mu_n: DVector::zeros(M::NGN),
            nu_prev: DMatrix::zeros(nx, n),
            mu_prev: DMatrix::zeros(M::NG, n),
            mu_n_prev: DVector::zeros(M::NGN),
            lam: vec![0.0; M::STAGE_MULTIPLIERS],
            lam_n: vec![0.0; M::TERMINAL_MULTIPLIERS],
            hess: vec![0.0; nz * nz],
            hess_n: vec![0.0; nx * nx],
            block: vec![0.0; nz * nz],
            vectors: vec![0.0; nz * nz],
            scaled: vec![0.0; nz * nz],
        }
    }

    /// Whether the QP's Hessian needs more than Gauss-Newton: the exact
    /// Hessian was asked for, or the model has a general cost.
    pub fn active<M: OcpModel>(&self) -> bool {
        self.exact || M::HAS_STAGE_COST || M::HAS_TERMINAL_COST
    }

    /// Adds stage `k`'s curvature at `(x, u, p)` to its blocks `(Q, S, R)`:
    /// the general cost's (half its Hessian: QP units), and with the exact
    /// Hessian the residuals' (contracted with `w_res = W (r - yref)`), the
    /// dynamics' and the path constraints' (with their multipliers).
    pub fn add_stage<M: OcpModel>(
        &mut self,
        k: usize,
        (x, u, p): (&[f64], &[f64], &[f64]),
        w_res: &[f64],
        (q, s, r): (&mut DMatrix<f64>, &mut DMatrix<f64>, &mut DMatrix<f64>),
    ) -> Result<(), ModelError> {
        let (nx, ny, ng) = (M::NX, M::NY, M::NG);
        let lam = &mut self.lam;
        lam.fill(0.0);
        lam[ny] = if M::HAS_STAGE_COST { 0.5 } else { 0.0 };
        if self.exact {
            lam[..ny].copy_from_slice(w_res);
            lam[ny + 1..ny + 1 + nx].copy_from_slice(col(&self.nu, k));
            lam[ny + 1 + nx..ny + 1 + nx + ng].copy_from_slice(col(&self.mu, k));
        } else if !M::HAS_STAGE_COST {
            return Ok(());
        }
        M::stage_hessian(x, u, p, lam, &mut self.hess)?;
        let nz = nx + M::NU;
        for &e in M::STAGE_HESSIAN_NZ {
            let (i, j, h) = (e % nz, e / nz, self.hess[e]);
            match (i < nx, j < nx) {
                (true, true) => q[(i, j)] += h,
                (true, false) => s[(i, j - nx)] += h,
                (false, false) => r[(i - nx, j - nx)] += h,
                (false, true) => {} // S' is S's mirror
            }
        }
        Ok(())
    }

    /// Adds the terminal curvature at `(x_N, p_N)` to `Q_N`.
    pub fn add_terminal<M: OcpModel>(&mut self, (x, p): (&[f64], &[f64]), w_res: &[f64], q: &mut DMatrix<f64>) -> Result<(), ModelError> {
        let nyn = M::NYN;
        let lam = &mut self.lam_n;
        lam.fill(0.0);
        lam[nyn] = if M::HAS_TERMINAL_COST { 0.5 } else { 0.0 };
        if self.exact {
            lam[..nyn].copy_from_slice(w_res);
            lam[nyn + 1..].copy_from_slice(self.mu_n.as_slice());
        } else if !M::HAS_TERMINAL_COST {
            return Ok(());
        }
        M::terminal_hessian(x, p, lam, &mut self.hess_n)?;
        for &e in M::TERMINAL_HESSIAN_NZ {
            q.as_mut_slice()[e] += self.hess_n[e];
        }
        Ok(())
    }

    /// Makes the stage block `[Q S; S' R]` (`R`, `S` empty at stage `N`)
    /// convex as the settings say. Where its eigenproblem fails (a value
    /// not finite) the block is left as it was, for the back end's checks.
    pub fn regularize(&mut self, q: &mut DMatrix<f64>, s: &mut DMatrix<f64>, r: &mut DMatrix<f64>) {
        let Some(f) = self.regularization.map() else { return };
        let (nx, nu) = (q.nrows(), r.nrows());
        let nz = nx + nu;
        let b = &mut self.block[..nz * nz];
        for j in 0..nz {
            for i in 0..nz {
                b[i + j * nz] = match (i < nx, j < nx) {
                    (true, true) => q[(i, j)],
                    (true, false) => s[(i, j - nx)],
                    (false, true) => s[(j, i - nx)],
                    (false, false) => r[(i - nx, j - nx)],
                };
            }
        }
        if !map_eigenvalues(b, &mut self.vectors, &mut self.scaled, nz, f) {
            return;
        }
        for j in 0..nz {
            for i in 0..nz {
                let v = b[i + j * nz];
                match (i < nx, j < nx) {
                    (true, true) => q[(i, j)] = v,
                    (true, false) => s[(i, j - nx)] = v,
                    (false, false) => r[(i - nx, j - nx)] = v,
                    (false, true) => {}
                }
            }
        }
    }

    /// Takes the multipliers of the QP just solved (its step `(dx, du)`
    /// and row multipliers `lambda`) as the estimates, the full step's;
    /// the estimates before it are kept for [`Curvature::shorten`].
    pub fn take_qp_multipliers(&mut self, qp: &OcpQp, rows: &Rows, step: (&DMatrix<f64>, &DMatrix<f64>), lambda: &[f64]) {
        if !self.exact {
            return;
        }
        std::mem::swap(&mut self.nu, &mut self.nu_prev);
        std::mem::swap(&mut self.mu, &mut self.mu_prev);
        std::mem::swap(&mut self.mu_n, &mut self.mu_n_prev);
        qp.dynamics_multipliers(rows, step, lambda, &mut self.nu);
        self.mu.fill(0.0);
        self.mu_n.fill(0.0);
        for (row, &l) in rows.rows.iter().zip(lambda) {
            let l = if row.upper { l } else { -l };
            match row.kind {
                RowKind::Path { k, i } => self.mu[(i, k)] += l,
                RowKind::Terminal { i } => self.mu_n[i] += l,
                RowKind::Control { .. } | RowKind::State { .. } | RowKind::Slack { .. } => {}
            }
        }
    }

    /// After a step shortened to `alpha` of the QP's: the estimates the
    /// same fraction of the way from the previous ones to the QP's.
    pub fn shorten(&mut self, alpha: f64) {
        if !self.exact || alpha == 1.0 {
            return;
        }
        let blend = |est: &mut [f64], prev: &[f64]| est.iter_mut().zip(prev).for_each(|(e, p)| *e = p + alpha * (*e - p));
        blend(self.nu.as_mut_slice(), self.nu_prev.as_slice());
        blend(self.mu.as_mut_slice(), self.mu_prev.as_slice());
        blend(self.mu_n.as_mut_slice(), self.mu_n_prev.as_slice());
    }

    /// The estimates one stage forward, as the guess is shifted.
    pub fn shift(&mut self) {
        for m in [&mut self.nu, &mut self.mu] {
            let rows = m.nrows();
            m.as_mut_slice().copy_within(rows.., 0);
        }
    }

    /// The estimates forgotten: the next Hessian is the Gauss-Newton one
    /// plus the costs' curvature.
    pub fn forget(&mut self) {
        for m in [&mut self.nu, &mut self.mu, &mut self.nu_prev, &mut self.mu_prev] {
            m.fill(0.0);
        }
        self.mu_n.fill(0.0);
        self.mu_n_prev.fill(0.0);
    }
}
