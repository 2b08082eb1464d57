//! The curvature a Gauss-Newton Hessian leaves out: the exact Hessian of
//! each stage's Lagrangian (with the multiplier estimates of
//! [`Multipliers`]), the exact Hessian of a general cost, and the
//! regularization that keeps the stage blocks convex.

use super::convexity::ReducedHessian;
use super::multipliers::Multipliers;
use super::report::SecondOrder;
use crate::linalg::{add_to_diagonal, col, map_eigenvalues, BlockMut};
use crate::model::{ModelError, OcpModel};
use crate::qp::{OcpQp, Rows};
use crate::settings::{Hessian, Regularization};
use alloc::vec::Vec;
use nalgebra::DMatrix;

/// The multiplier estimates and the buffers of the exact Hessian.
pub(crate) struct Curvature {
    /// The QPs take the exact Hessian: the RTI loop's setting, or
    /// `solve`'s while it runs.
    pub exact: bool,
    regularization: Regularization,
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
    /// [`Regularization::Convexify`]'s check and its last shift.
    reduced: ReducedHessian,
    last_shift: f64,
    /// The last preparation's shift: 0 where its Hessian was convex as it
    /// is, infinite where no shift tried made it so.
    shift_now: f64,
}

/// [`Regularization::Convexify`]'s first shift, and the largest it tries.
const FIRST_SHIFT: f64 = 1e-4;
const LARGEST_SHIFT: f64 = 1e12;

/// The remembered shift after a QP convex as it is: a third of it, but not
/// below the first shift, so that a long run of convex QPs does not leave
/// the next search hundreds of factors of ten to climb.
fn decayed(last_shift: f64) -> f64 {
    if last_shift > FIRST_SHIFT {
        (last_shift / 3.0).max(FIRST_SHIFT)
    } else {
        last_shift
    }
}

/// The first shift a search tries after the remembered one.
fn first_trial(last_shift: f64) -> f64 {
    if last_shift > 0.0 {
        last_shift / 3.0
    } else {
        FIRST_SHIFT
    }
}

impl Curvature {
    /// The buffers for `n` stages of `M`.
    pub fn new<M: OcpModel>(n: usize, hessian: Hessian, regularization: Regularization) -> Self {
        let (nx, nz) = (M::NX, M::NX + M::NU);
        Curvature {
            exact: hessian == Hessian::Exact,
            regularization,
            lam: vec![0.0; M::STAGE_MULTIPLIERS],
            lam_n: vec![0.0; M::TERMINAL_MULTIPLIERS],
            hess: vec![0.0; nz * nz],
            hess_n: vec![0.0; nx * nx],
            block: vec![0.0; nz * nz],
            vectors: vec![0.0; nz * nz],
            scaled: vec![0.0; nz * nz],
            reduced: ReducedHessian::new(nx, M::NU, n),
            last_shift: 0.0,
            shift_now: 0.0,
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
        (k, est): (usize, &Multipliers),
        (x, u, p): (&[f64], &[f64], &[f64]),
        w_res: &[f64],
        (mut q, mut s, mut r): (BlockMut<'_>, BlockMut<'_>, BlockMut<'_>),
    ) -> Result<(), ModelError> {
        let (nx, ny, ng) = (M::NX, M::NY, M::NG);
        let lam = &mut self.lam;
        lam.fill(0.0);
        lam[ny] = if M::HAS_STAGE_COST { 0.5 } else { 0.0 };
        if self.exact {
            lam[..ny].copy_from_slice(w_res);
            lam[ny + 1..ny + 1 + nx].copy_from_slice(col(est.nu(), k));
            lam[ny + 1 + nx..ny + 1 + nx + ng].copy_from_slice(est.mu(k));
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
    pub fn add_terminal<M: OcpModel>(
        &mut self,
        est: &Multipliers,
        (x, p): (&[f64], &[f64]),
        w_res: &[f64],
        q: &mut [f64],
    ) -> Result<(), ModelError> {
        let nyn = M::NYN;
        let lam = &mut self.lam_n;
        lam.fill(0.0);
        lam[nyn] = if M::HAS_TERMINAL_COST { 0.5 } else { 0.0 };
        if self.exact {
            lam[..nyn].copy_from_slice(w_res);
            lam[nyn + 1..].copy_from_slice(est.mu_n());
        } else if !M::HAS_TERMINAL_COST {
            return Ok(());
        }
        M::terminal_hessian(x, p, lam, &mut self.hess_n)?;
        for &e in M::TERMINAL_HESSIAN_NZ {
            q[e] += self.hess_n[e];
        }
        Ok(())
    }

    /// Makes the stage block `[Q S; S' R]` (`R`, `S` empty at stage `N`)
    /// convex as the settings say. Where its eigenproblem fails (a value
    /// not finite) the block is left as it was, for the back end's checks.
    pub fn regularize(&mut self, (mut q, mut s, mut r): (BlockMut<'_>, BlockMut<'_>, BlockMut<'_>)) {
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

    /// Whether the last convexification held a soft row at its kink as a
    /// hard row (see [`ReducedHessian::held_kinks`]); only
    /// [`Regularization::Convexify`] checks, so never under another.
    pub fn held_kinks(&self) -> bool {
        self.reduced.held_kinks()
    }

    /// [`Regularization::Convexify`] on the whole QP: its Hessian blocks
    /// shifted by the smallest `delta I` tried that makes it strictly convex
    /// on the dynamics and the rows `active` holds (the catalog and the
    /// multiplier estimates; none where it is). Where the QP then fails
    /// (its active set moved off those rows), [`RtiSolver`](super::RtiSolver)
    /// convexifies again without them and solves once more. Where no shift up to 1e12 does,
    /// the blocks are left for the back end to refuse. Returns the shift.
    pub fn convexify(&mut self, qp: &mut OcpQp, active: Option<(&Rows, &[f64])>, free_x0: bool) -> f64 {
        if self.regularization != Regularization::Convexify {
            return 0.0;
        }
        self.shift_now = 0.0;
        if self.reduced.is_convex(qp, active, 0.0, free_x0) {
            self.last_shift = decayed(self.last_shift);
            return 0.0;
        }
        let mut shift = first_trial(self.last_shift);
        while !self.reduced.is_convex(qp, active, shift, free_x0) {
            shift *= 10.0;
            if shift > LARGEST_SHIFT {
                self.shift_now = f64::INFINITY;
                return 0.0;
            }
        }
        self.last_shift = shift;
        self.shift_now = shift;
        let (nx, nu) = (qp.q_x.nrows(), qp.r_u.nrows());
        for (blocks, size) in [(&mut qp.q_xx, nx), (&mut qp.r_uu, nu)] {
            for k in 0..blocks.len() {
                add_to_diagonal(blocks.slice_mut(k), size, shift);
            }
        }
        shift
    }

    /// What the last preparation's convexification found of the exact
    /// Hessian, or `None` where it did not check it (Gauss-Newton, or
    /// another [`Regularization`]).
    pub fn second_order(&self) -> Option<SecondOrder> {
        if !self.exact || self.regularization != Regularization::Convexify {
            return None;
        }
        Some(if self.shift_now == 0.0 { SecondOrder::PositiveDefinite } else { SecondOrder::Indefinite })
    }

    /// Where the last preparation had to shift `qp`'s exact Hessian (which
    /// holds that shift): a direction of negative curvature of the Hessian
    /// as it was, into `(dx, du)`, and its curvature (QP units). See
    /// [`ReducedHessian::negative_direction`].
    pub fn negative_direction(
        &mut self,
        (qp, active): (&OcpQp, Option<(&Rows, &[f64])>),
        free_x0: bool,
        step: (&mut DMatrix<f64>, &mut DMatrix<f64>),
    ) -> Option<f64> {
        if self.second_order() != Some(SecondOrder::Indefinite) {
            return None;
        }
        let held = if self.shift_now.is_finite() { self.shift_now } else { 0.0 };
        self.reduced.negative_direction((qp, active), -held, free_x0, step)
    }
}

#[cfg(test)]
mod tests {
    //! The blockwise regularizations against nalgebra's eigendecomposition.

    use super::*;
    use nalgebra::SymmetricEigen;

    fn curvature(regularization: Regularization, (nx, nu): (usize, usize)) -> Curvature {
        let nz = nx + nu;
        Curvature {
            exact: true,
            regularization,
            lam: Vec::new(),
            lam_n: Vec::new(),
            hess: Vec::new(),
            hess_n: Vec::new(),
            block: vec![0.0; nz * nz],
            vectors: vec![0.0; nz * nz],
            scaled: vec![0.0; nz * nz],
            reduced: ReducedHessian::new(nx, nu, 1),
            last_shift: 0.0,
            shift_now: 0.0,
        }
    }

    /// A stage block whole, then as `Q`, `S`, `R`.
    type Parts = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

    /// An indefinite stage block `[Q S; S' R]` (eigenvalues of both signs,
    /// one near zero) split into its parts.
    fn indefinite() -> Parts {
        let whole = DMatrix::from_row_slice(3, 3, &[2.0, 0.5, -1.5, 0.5, -1.0, 0.25, -1.5, 0.25, 0.01]);
        let (q, s, r) =
            (whole.view((0, 0), (2, 2)).into_owned(), whole.view((0, 2), (2, 1)).into_owned(), whole.view((2, 2), (1, 1)).into_owned());
        (whole, q, s, r)
    }

    fn joined(q: &DMatrix<f64>, s: &DMatrix<f64>, r: &DMatrix<f64>) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(3, 3);
        m.view_mut((0, 0), (2, 2)).copy_from(q);
        m.view_mut((0, 2), (2, 1)).copy_from(s);
        m.view_mut((2, 0), (1, 2)).copy_from(&s.transpose());
        m.view_mut((2, 2), (1, 1)).copy_from(r);
        m
    }

    #[test]
    fn project_and_mirror_map_the_blocks_eigenvalues() {
        type EigenvalueMap = fn(f64) -> f64;
        let maps: [(Regularization, EigenvalueMap); 2] = [
            (Regularization::Project { min_eigenvalue: 0.1 }, |l| l.max(0.1)),
            (Regularization::Mirror { min_eigenvalue: 0.1 }, |l| l.abs().max(0.1)),
        ];
        for (regularization, map) in maps {
            let (whole, mut q, mut s, mut r) = indefinite();
            curvature(regularization, (2, 1)).regularize((q.as_view_mut(), s.as_view_mut(), r.as_view_mut()));
            let eig = SymmetricEigen::new(whole);
            let mapped = DMatrix::from_diagonal(&eig.eigenvalues.map(map));
            let want = &eig.eigenvectors * mapped * eig.eigenvectors.transpose();
            let got = joined(&q, &s, &r);
            assert!((&got - &want).amax() < 1e-12, "{regularization:?}: {got} against {want}");
        }
    }

    #[test]
    fn a_run_of_convex_qps_leaves_a_short_search() {
        // Falling by thirds without a floor, 100 convex QPs would start a
        // search for a shift of 1 near 1e-48 (49 trials, each a factorization).
        let mut last = 1.0;
        for _ in 0..1000 {
            last = decayed(last);
        }
        assert_eq!(last, FIRST_SHIFT);
        let trials = |start: f64| (0..).scan(start, |s, _| Some(core::mem::replace(s, *s * 10.0))).take_while(|&s| s < 1.0).count();
        assert_eq!(trials(first_trial(last)), 5, "from a third of the first shift up to 1");
        assert_eq!(first_trial(0.0), FIRST_SHIFT, "the first search starts at the first shift");
        assert_eq!(first_trial(3.0), 1.0, "a third of the last shift");
        assert_eq!(decayed(3.0), 1.0);
        assert_eq!(decayed(2e-4), FIRST_SHIFT, "not below the first shift");
        assert_eq!(decayed(5e-5), 5e-5, "a smaller shift found by a search is kept");
        assert_eq!(decayed(0.0), 0.0);
    }

    #[test]
    fn no_regularization_or_a_failed_eigenproblem_leaves_the_blocks() {
        for (regularization, poison) in [(Regularization::None, false), (Regularization::Project { min_eigenvalue: 0.1 }, true)] {
            let (_, mut q, mut s, mut r) = indefinite();
            if poison {
                q[(1, 1)] = f64::NAN;
            }
            let before = (q.clone(), s.clone(), r.clone());
            curvature(regularization, (2, 1)).regularize((q.as_view_mut(), s.as_view_mut(), r.as_view_mut()));
            let same = |a: &DMatrix<f64>, b: &DMatrix<f64>| a.iter().zip(b.iter()).all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(same(&q, &before.0) && same(&s, &before.1) && same(&r, &before.2), "{regularization:?}");
        }
    }
}
