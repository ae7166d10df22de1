//! The integration tests of this crate, in one binary: each file of tests/ linked once, not once per file.

mod common;
mod errors;
mod formats;
mod props;
mod real_data;
mod speed;
