//! An extended Kalman filter on the same generated model as the MHE: the
//! discrete dynamics `F` (with `dF/dx`, `dF/du`) for the prediction, the
//! measurement rows of the stage residual (with their Jacobian) for the
//! update, angle rows wrapped. Allocation-free after `new`.

use crate::error::{check_input, check_nonnegative, check_symmetric, SolverError};
use crate::linalg::{gemm, gemm_nt, is_positive_semidefinite, spd_inverse_in_place};
use crate::model::wrap_angle;
use crate::model::OcpModel;
use nalgebra::{DMatrix, DVector};

/// An EKF for the `mhe!` model `M`.
pub struct Ekf<M: OcpModel> {
    x: DVector<f64>,
    p: DMatrix<f64>,
    params: DVector<f64>,
    /// Input noise covariance (diagonal), measurement noise covariance (diagonal).
    q_u: DVector<f64>,
    r_y: DVector<f64>,
    f: DVector<f64>,
    fx: DMatrix<f64>,
    fu: DMatrix<f64>,
    res: DVector<f64>,
    jx: DMatrix<f64>,
    ju: DMatrix<f64>,
    h: DMatrix<f64>,
    s: DMatrix<f64>,
    s_work: DMatrix<f64>,
    k: DMatrix<f64>,
    ph: DMatrix<f64>,
    tmp_xx: DMatrix<f64>,
    tmp_xx2: DMatrix<f64>,
    tmp_xu: DMatrix<f64>,
    zero_u: DVector<f64>,
    innov: DVector<f64>,
    _model: core::marker::PhantomData<M>,
}

impl<M: OcpModel> Ekf<M> {
    /// A filter with input-noise and measurement-noise standard deviations
    /// (not negative).
    pub fn new(input_std: &[f64], meas_std: &[f64]) -> Result<Self, SolverError> {
        let (nx, nu, nm, ny) = (M::NX, M::NU, M::NMEAS, M::NY);
        if nm == 0 {
            return Err(SolverError::Settings("Ekf needs a model declared with mhe!"));
        }
        check_input("input standard deviations", nu, input_std)?;
        check_input("measurement standard deviations", nm, meas_std)?;
        check_nonnegative("input standard deviations", 0, input_std)?;
        check_nonnegative("measurement standard deviations", 0, meas_std)?;
        Ok(Ekf {
            x: DVector::zeros(nx),
            p: DMatrix::identity(nx, nx),
            params: DVector::zeros(M::NP),
            q_u: DVector::from_iterator(nu, input_std.iter().map(|s| s * s)),
            r_y: DVector::from_iterator(nm, meas_std.iter().map(|s| s * s)),
            f: DVector::zeros(nx),
            fx: DMatrix::zeros(nx, nx),
            fu: DMatrix::zeros(nx, nu),
            res: DVector::zeros(ny),
            jx: DMatrix::zeros(ny, nx),
            ju: DMatrix::zeros(ny, nu),
            h: DMatrix::zeros(nm, nx),
            s: DMatrix::zeros(nm, nm),
            s_work: DMatrix::zeros(nm, nm),
            k: DMatrix::zeros(nx, nm),
            ph: DMatrix::zeros(nx, nm),
            tmp_xx: DMatrix::zeros(nx, nx),
            tmp_xx2: DMatrix::zeros(nx, nx),
            tmp_xu: DMatrix::zeros(nx, nu),
            zero_u: DVector::zeros(nu),
            innov: DVector::zeros(nm),
            _model: core::marker::PhantomData,
        })
    }

    /// Sets the estimate and its covariance (column-major, symmetric
    /// positive semidefinite); a refused one changes nothing.
    pub fn initialize(&mut self, x0: &[f64], p0: &[f64]) -> Result<(), SolverError> {
        check_input("initial estimate", M::NX, x0)?;
        check_input("initial covariance", M::NX * M::NX, p0)?;
        let n = M::NX;
        check_symmetric(0, n, p0)?;
        if !is_positive_semidefinite(p0, n, self.tmp_xx.as_mut_slice()) {
            return Err(SolverError::NotDefinite { what: "initial covariance", stage: 0, reason: "is not positive semidefinite" });
        }
        self.x.copy_from_slice(x0);
        self.p.copy_from_slice(p0);
        Ok(())
    }

    /// Sets the online parameters.
    pub fn set_parameters(&mut self, p: &[f64]) -> Result<(), SolverError> {
        check_input("parameters", M::NP, p)?;
        self.params.copy_from_slice(p);
        Ok(())
    }

    /// Prediction through one interval under the input reading `u`.
    pub fn predict(&mut self, u: &[f64]) -> Result<(), SolverError> {
        check_input("input reading", M::NU, u)?;
        M::dynamics_jac(
            self.x.as_slice(),
            u,
            self.params.as_slice(),
            self.f.as_mut_slice(),
            self.fx.as_mut_slice(),
            self.fu.as_mut_slice(),
        )?;
        self.x.copy_from(&self.f);
        // P = X P X' + U Q U'
        gemm(1.0, &self.fx, &self.p, 0.0, &mut self.tmp_xx);
        gemm_nt(1.0, &self.tmp_xx, &self.fx, 0.0, &mut self.p);
        for j in 0..M::NU {
            for i in 0..M::NX {
                self.tmp_xu[(i, j)] = self.fu[(i, j)] * self.q_u[j];
            }
        }
        gemm_nt(1.0, &self.tmp_xu, &self.fu, 1.0, &mut self.p);
        Ok(())
    }

    /// Measurement update with `y`; the innovation of angle rows is wrapped.
    /// An innovation covariance that cannot be inverted (no measurement
    /// noise on a known state) is reported, and the estimate is kept.
    #[allow(clippy::needless_range_loop, reason = "`i` indexes the reading, the residual, the angle flags and the innovation together")]
    pub fn correct(&mut self, y: &[f64]) -> Result<(), SolverError> {
        check_input("measurement", M::NMEAS, y)?;
        let nm = M::NMEAS;
        M::stage_residual_jac(
            self.x.as_slice(),
            self.zero_u.as_slice(),
            self.params.as_slice(),
            self.res.as_mut_slice(),
            self.jx.as_mut_slice(),
            self.ju.as_mut_slice(),
        )?;
        self.h.copy_from(&self.jx.rows(0, nm));
        for i in 0..nm {
            let mut v = y[i] - self.res[i];
            if M::STAGE_RESIDUAL_ANGLES[i] {
                v = wrap_angle(v);
            }
            self.innov[i] = v;
        }
        // S = H P H' + R, K = P H' S^-1.
        gemm_nt(1.0, &self.p, &self.h, 0.0, &mut self.ph);
        gemm(1.0, &self.h, &self.ph, 0.0, &mut self.s);
        for i in 0..nm {
            self.s[(i, i)] += self.r_y[i];
        }
        if !spd_inverse_in_place(&mut self.s, &mut self.s_work) {
            // Nothing of the estimate was written yet.
            return Err(SolverError::Singular { what: "innovation covariance" });
        }
        gemm(1.0, &self.ph, &self.s, 0.0, &mut self.k);
        self.x.gemv(1.0, &self.k, &self.innov, 1.0);
        // P = P - K H P, symmetrized.
        gemm(1.0, &self.k, &self.h, 0.0, &mut self.tmp_xx);
        gemm(-1.0, &self.tmp_xx, &self.p, 0.0, &mut self.tmp_xx2);
        self.p += &self.tmp_xx2;
        let n = M::NX;
        for i in 0..n {
            for j in 0..i {
                let v = 0.5 * (self.p[(i, j)] + self.p[(j, i)]);
                self.p[(i, j)] = v;
                self.p[(j, i)] = v;
            }
        }
        Ok(())
    }

    /// The estimate.
    pub fn estimate(&self) -> &[f64] {
        self.x.as_slice()
    }

    /// Its covariance.
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.p
    }
}
