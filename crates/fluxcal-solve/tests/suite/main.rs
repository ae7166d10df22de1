//! The integration tests of this crate, in one binary: each file of tests/ linked once, not once per file.

mod common;
mod determinism;
mod exact_recovery;
mod gate;
mod gate_offsets;
mod gate_two_cones;
mod monte_carlo;
mod no_panic;
mod parameter_shape;
mod plausibility;
mod robust;
mod solvers;
mod subsampled_start;
mod thermal;
