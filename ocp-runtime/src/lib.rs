//! The runtime of generated optimal-control solvers: the [`OcpModel`] trait
//! that `ocp!` implements, and the solvers that drive it.

pub mod model;

pub use model::{CodegenStats, ModelError, OcpModel, SoftPenalty};
