//! Linear algebra without allocation for the real-time path: kernels on
//! nalgebra matrices ([`dense`]), on slices of the stage sizes
//! ([`sized`]), over iteration vectors ([`vector`]), and those that index
//! unchecked ([`unchecked`]: sparse columns, entry lists, triangular
//! solves).

mod dense;
mod sized;
#[cfg(test)]
mod tests;
mod unchecked;
mod vector;

pub use dense::*;
pub use sized::*;
pub use unchecked::*;
pub use vector::*;
