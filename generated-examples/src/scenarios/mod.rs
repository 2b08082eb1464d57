//! The scenarios of SCENARIOS.md, as library code the binaries and tests share.

pub mod chapter6;
pub mod latency;
pub mod loop6;
pub mod s4;
pub mod s5;
