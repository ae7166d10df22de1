//! The integration tests of this crate, in one binary: each file of tests/ linked once, not once per file.

mod align;
mod common;
mod gradient;
mod no_panic;
mod throughput;
