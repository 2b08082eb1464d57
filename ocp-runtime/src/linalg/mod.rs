//! Linear algebra without allocation for the real-time path: kernels on
//! nalgebra matrices ([`dense`]), on slices of the stage sizes
//! ([`sized`]), per-stage matrices and lists in one buffer ([`StageMatrices`], [`StageLists`]), their eigenvalues ([`eigen`]), over iteration vectors ([`vector`]), and those that index
//! unchecked ([`unchecked`]: sparse columns, entry lists, triangular
//! solves).

mod dense;
mod eigen;
mod sized;
mod stagewise;
#[cfg(test)]
mod tests;
mod unchecked;
mod vector;

pub use dense::*;
pub use eigen::*;
pub use sized::*;
pub use stagewise::{BlockMut, StageLists, StageMatrices};
pub use unchecked::*;
pub use vector::*;
