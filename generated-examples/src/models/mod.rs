//! The thesis's problems, declared with `ocp!`.

pub mod aerial;
pub mod unicycle;

pub use aerial::{AerialMpcS1, AerialMpcS2};
pub use unicycle::{UnicycleQuadratic, UnicycleQuartic};
