//! The tangents of the last solution on its factorization: to a new
//! initial state (the advanced-step MPC) and to a new state gradient (the
//! advanced-step MHE's measurement).

use super::factor::SweepStage;
use super::{Prepared, RiccatiIpm, StageDims};
use crate::linalg::{axpy, copy_matrix};
use crate::qp::{OcpQp, Tangents};
use nalgebra::DMatrix;

impl<D: StageDims> RiccatiIpm<D> {
    /// Whether [`RiccatiIpm::tangent_into`] can run: the last solve left a
    /// complete factorization, that of its last iteration (its Newton system
    /// one step before the solution), which serves as well as one at the
    /// solution and costs nothing (benches/NOTES.md).
    pub(super) fn tangent_ready(&self) -> bool {
        self.has_factorization() && !self.free_x0
    }

    /// The change of the last solution, to first order, when the gradient
    /// of stage `k`'s state moves by `dq` (for an estimator: a measurement
    /// that differs from the one the QP was solved with), into `dx`
    /// (`nx x (N + 1)`) and `du` (`nu x N`): one Riccati vector pass and
    /// forward sweep on the last factorization ([`RiccatiIpm::has_factorization`]).
    /// Uses the iterations' scratch buffers, which a solve sets anew.
    pub(super) fn gradient_tangent_into(&mut self, k: usize, dq: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>) {
        let (nx, n) = (D::NX, self.n);
        assert!(self.factored && k <= n && dq.len() == nx && dx.shape() == self.xp.shape() && du.shape() == self.up.shape());
        // The scratch buffers below held the prepared start's residuals.
        if let Prepared::Factorized { norms, presolved } = &mut self.prepared {
            (*norms, *presolved) = (None, false);
        }
        self.presolved = false;
        self.gx.as_mut_slice().fill(0.0);
        self.gu.as_mut_slice().fill(0.0);
        self.re.as_mut_slice().fill(0.0);
        self.slack_omega.fill(0.0);
        self.gx.as_mut_slice()[k * nx..(k + 1) * nx].copy_from_slice(dq);
        self.vector_pass();
        copy_matrix(dx, &self.xp);
        copy_matrix(du, &self.up);
    }

    /// Whether the factors hold a complete factorization of the last
    /// solve's Newton system (that of its last iteration).
    pub(super) fn has_factorization(&self) -> bool {
        self.factored
    }

    /// The last solution moved to first order to the initial step
    /// `dx0 + delta` (MPC: `x_0` fixed), into `dx` (`nx x (N + 1)`) and `du`
    /// (`nu x N`): `x, u` plus their tangent along `delta`, from the
    /// factorization [`RiccatiIpm::tangent_ready`] tells of. The tangent is
    /// that of the interior point's own central path near the solution, so
    /// a row active there stays (almost exactly) active and an inactive one
    /// does not pull: a forward sweep `u_k = -L_k^-T Y_k x_k`,
    /// `x_{k+1} = A_k x_k + B_k u_k` from `x_0 = delta`, O(N nx nu).
    // Not inlined: one symbol per phase in a profile.
    #[inline(never)]
    pub(super) fn tangent_into(&self, delta: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>) {
        let (nx, nu, n) = (D::NX, D::NU, self.n);
        assert!(self.tangent_ready() && delta.len() == nx && dx.shape() == (nx, n + 1) && du.shape() == (nu, n));
        let (xs, us) = (dx.as_mut_slice(), du.as_mut_slice());
        xs[..nx].copy_from_slice(delta);
        for k in 0..n {
            let (before, after) = xs.split_at_mut((k + 1) * nx);
            let xk = &before[k * nx..];
            let xn = &mut after[..nx];
            let uk = &mut us[k * nu..(k + 1) * nu];
            let stage = SweepStage {
                chol: self.chol.slice(k),
                chol_inv: &self.chol_inv.as_slice()[k * nu..(k + 1) * nu],
                ylt: self.ylt.slice(k),
                a: self.a_sp.stage(k),
                b: self.b_sp.stage(k),
            };
            stage.step((nx, nu), xk, None, uk, xn);
        }
        axpy(1.0, self.x.as_slice(), xs);
        axpy(1.0, self.u.as_slice(), us);
    }
}

impl<D: StageDims> Tangents for RiccatiIpm<D> {
    fn initial_state_ready(&self) -> bool {
        self.tangent_ready()
    }

    fn move_initial_state(&self, delta: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>) {
        self.tangent_into(delta, dx, du);
    }

    fn tangent_satisfies_hard_rows(&mut self, qp: &OcpQp, dx: &DMatrix<f64>, du: &DMatrix<f64>) -> bool {
        // Row by row: most problems have few such rows (S1 none), and a
        // pass over every row would double the tangent step's cost.
        let allowed = 1e2 * self.settings.tolerance;
        let (xs, us) = (dx.as_slice(), du.as_slice());
        self.checked_rows
            .iter()
            .all(|&(r, k)| self.c.row_product(r, k, xs, us, (D::NX, D::NU)) - qp.rhs[r] <= allowed * (1.0 + qp.rhs[r].abs()))
    }

    fn gradient_ready(&self) -> bool {
        self.has_factorization()
    }

    fn move_state_gradient(&mut self, stage: usize, dq: &[f64], dx: &mut DMatrix<f64>, du: &mut DMatrix<f64>) {
        self.gradient_tangent_into(stage, dq, dx, du);
    }
}
