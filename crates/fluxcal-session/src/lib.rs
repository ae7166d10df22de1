//! Synchronous multi-sensor session loader (work in progress).
#![warn(missing_docs)]

mod session;
mod spec;

pub use session::{ProbeStream, ReferenceStream, Session, VectorStream};
pub use spec::{PlateauSpec, SampleMode, ScalarSource, SensorSpec, SessionSpec, TimingSpec, VectorSource};
