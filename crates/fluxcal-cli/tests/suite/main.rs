//! The integration tests of this crate, in one binary: each file of tests/ linked once, not once per file.

mod bad_input;
mod cli;
mod common;
mod compare;
mod continuous;
mod faults;
mod hostile_messages;
mod hostile_outputs;
mod hostile_plausibility;
mod hostile_session;
mod joint;
mod messages;
mod outputs;
mod plan;
mod plausibility;
mod progress;
mod real_recordings;
mod report;
mod solvers;
mod thermal;
mod two_cones;
mod units_and_profiles;
