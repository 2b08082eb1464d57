//! The float functions (`sqrt`, `sin`, `exp`, ..) where `core` has none.
//!
//! With `std` the inherent `f64` methods are found first, so results are
//! the platform's, unchanged; without it, method calls resolve to
//! `num_traits::Float`, which `libm` implements. Modules and emitted model
//! code import this trait anonymously; under `std` it is unused.

#[doc(hidden)]
pub use num_traits::float::Float;
