//! Linear algebra without allocation for the real-time path: kernels on
//! nalgebra matrices ([`dense`]), on slices of the stage sizes
//! ([`sized`]), per-stage matrices in one buffer ([`StageMatrices`]), their eigenvalues ([`eigen`]), over iteration vectors ([`vector`]), and those that index
//! unchecked ([`unchecked`]: sparse columns, entry lists, triangular
//! solves).

mod dense;
mod eigen;
mod sized;
mod stage_matrices;
#[cfg(test)]
mod tests;
mod unchecked;
mod vector;

pub use dense::*;
pub use eigen::*;
pub use sized::*;
pub use stage_matrices::{BlockMut, StageMatrices};
pub use unchecked::*;
pub use vector::*;
