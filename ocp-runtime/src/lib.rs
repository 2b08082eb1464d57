#![no_std]
#![warn(missing_docs)]
//! The runtime of generated optimal-control solvers: the [`OcpModel`] trait
//! that `ocp!` implements, and the real-time iteration solver that drives it.
//!
//! Everything a solver needs is allocated in its `new`; `prepare`,
//! `feedback` and `shift` take `&mut self` and never allocate, nor do the
//! estimators' updates.
//!
//! Both the MPC and the MHE can split their step around the new data: the
//! QP is solved beforehand at a prediction and the data, when it arrives,
//! moves the solution along its tangent ([`RtiSolver::prepare_advanced`],
//! [`Mhe::prepare_update`] and [`Mhe::finish_update`]).
//!
//! Features: `macros` (default) re-exports the macros; `std` (default) adds
//! the clarabel back end, `std::error::Error` for [`SolverError`] and a
//! clock on `std::time::Instant`. Without `std` the crate is `no_std` with
//! `alloc`: the float functions come from `libm`, and [`Timings`] stay zero
//! until [`RtiSolver::set_clock`] is given a [`Clock`].
//!
//! What a program gets from this one dependency: `ocp!` and `mhe!`, which
//! compile a declared problem into an [`OcpModel`]; [`RtiSolver`], the
//! real-time iteration MPC, Gauss-Newton by default (and [`RtiSolver::solve`]
//! to convergence, by default with the exact Hessian and a filter line
//! search, [`Globalization`]); [`Mhe`] and [`Ekf`], the estimators; each QP back
//! end's settings ([`RiccatiSettings`], [`ClarabelSettings`]). The
//! smallest complete MPC:
//!
//! ```
//! use ocp_runtime::{ocp, RtiSolver, SolverSettings};
//!
//! ocp! {
//!     /// A point mass driven to the origin.
//!     pub struct Mass;
//!     horizon = 10;
//!     state p, v;
//!     control f;
//!     dynamics ode(rk4, dt = 0.1) { der(p) = v; der(v) = f; }
//!     stage_residual { p; v; f; }
//!     terminal_residual { p; v; }
//!     bounds { -1.0 <= f <= 1.0; }
//! }
//!
//! # fn main() -> Result<(), ocp_runtime::SolverError> {
//! let mut mpc = RtiSolver::<Mass>::new(SolverSettings::default())?;
//! let report = mpc.solve(&[1.0, 0.0])?;
//! assert!(report.converged && mpc.control()[0] < 0.0);
//! # Ok(())
//! # }
//! ```

#[macro_use]
extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

mod ekf;
mod error;
mod linalg;
mod math;
mod mhe;
pub mod model;
mod qp;
mod rti;
mod settings;
mod timing;

#[cfg(feature = "macros")]
pub use ocp_macros::{mhe, ocp};

/// What the code `ocp!` and `mhe!` emit names; not an API.
#[doc(hidden)]
pub mod __private {
    pub use crate::math::Float;
}

/// The README's examples, run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
pub struct ReadmeDoctests;

pub use ekf::Ekf;
pub use error::SolverError;
pub use mhe::{Mhe, MheReport, MheSettings};
pub use model::{wrap_angle, CodegenStats, ModelError, OcpModel, SoftPenalty};
pub use qp::QpStatus;
pub use rti::{KktResiduals, RtiSolver, SecondOrder, SolveReport, StepReport};
pub use settings::{
    ClarabelSettings, Globalization, Hessian, IpmTuning, KktTolerances, QpForm, QpSettings, Regularization, RiccatiSettings,
    SolverSettings, Termination,
};
pub use timing::{Clock, Timings};
