//! Algorithm 6.1, the Chapter 6 loop: each sample, every observed robot's
//! MHE on its newest range/bearing reading and odometry, then the
//! centralized MPC from the stacked estimates with the observing robot's
//! speeds as parameters, its first controls applied to the simulated
//! plant. Scenarios S1, S2 (aerial) and S3 (ground).
//!
//! `plant` is the simulated world (references, plant, noisy readings),
//! `config` a run's settings and scenario data, `estimators` and
//! `controller` the two halves of a sample, `run` the loop, `summary` what
//! it records and reports, `outputs` its tables and figures, `report` its
//! rows of the side-by-side report.

mod config;
mod controller;
mod estimators;
mod outputs;
mod plant;
pub mod report;
mod run;
mod summary;

pub use config::{stacked_weights, Faults, LoopConfig, Scenario};
pub use outputs::{print_tables, write_outputs};
pub use plant::{measure, plant_step, s1_observer, s1_references, Circle, Noise, Observer};
pub use run::run;
pub use summary::{Sample, Stat, Summary, COLLISION_ACTIVE_BAND};
