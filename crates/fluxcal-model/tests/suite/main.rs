//! The integration tests of this crate, in one binary: each file of tests/ linked once, not once per file.

mod no_panic;
mod round_trips;
