//! Synchronous multi-sensor session loader (work in progress: the session description only).
#![warn(missing_docs)]

mod spec;

pub use spec::{PlateauSpec, SampleMode, ScalarSource, SensorSpec, SessionSpec, TimingSpec, VectorSource};
