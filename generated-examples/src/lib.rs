#![warn(missing_docs)]
//! The thesis's problems declared with `ocp!`, and the code that runs its
//! scenarios (see `../shared/SCENARIOS.md`).

pub mod cli;
pub mod gallery;
pub mod models;
pub mod report;
pub mod scenarios;
