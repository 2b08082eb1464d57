//! What the integration tests share: the IPOPT references they compare
//! against (read by `generated_examples::gallery`, which the examples use
//! too).

pub use generated_examples::gallery::{reference, Reference};
