//! Linear algebra without allocation for the real-time path: kernels on
//! nalgebra matrices ([`dense`]), on slices of the stage sizes
//! ([`sized`]), per-stage matrices in one buffer ([`StageBlocks`]), their eigenvalues ([`eigen`]), over iteration vectors ([`vector`]), and those that index
//! unchecked ([`unchecked`]: sparse columns, entry lists, triangular
//! solves).

mod dense;
mod eigen;
mod sized;
mod stage_blocks;
#[cfg(test)]
mod tests;
mod unchecked;
mod vector;

pub use dense::*;
pub use eigen::*;
pub use sized::*;
pub use stage_blocks::{BlockMut, StageBlocks};
pub use unchecked::*;
pub use vector::*;
