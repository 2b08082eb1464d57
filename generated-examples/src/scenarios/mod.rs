//! The scenarios of SCENARIOS.md, as library code the binaries and tests share.

pub mod s5;
