//! The integration tests of this crate, in one binary: each file of tests/ linked once, not once per file.

mod alignment;
mod continuous;
mod correlated_rows;
mod fuzz_readers;
mod joint;
mod planning;
mod real_recordings;
mod sessions;
mod spikes;
mod thermal;
mod wiring;
