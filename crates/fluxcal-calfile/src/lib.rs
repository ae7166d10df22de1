//! The calibration file: what `fluxcal fit` and `fluxcal calibrate` write and `fluxcal apply` reads.
//!
//! The schema ([`CalibrationFile`], documented in `docs/formats.md`) holds one entry per probe: the
//! nine parameters of the error model with their standard errors and correlation, the total-field
//! error before and after correction, and — for a gradiometer — the probe's position and its
//! alignment rotation into the common frame. Later versions extend it with optional fields only.
//!
//! This crate knows the file formats (JSON or RON, by extension), atomic writing and how to apply
//! a calibration to readings. It must not know how the parameters were estimated beyond the
//! solver's result type, nor anything about sessions, polars or the command line.
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

mod apply;
mod error;
mod io;
mod schema;

pub use apply::Corrector;
pub use error::{CalfileError, Result};
pub use io::{Format, persist, temp_file_beside, write_atomically};
pub use schema::{
    AlignmentEntry, CalibrationFile, ConvergenceEntry, ErrorStats, ModelName, SensorCalibration,
    StdErrors,
};
