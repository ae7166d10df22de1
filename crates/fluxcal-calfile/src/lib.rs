//! The calibration file: what `fluxcal fit` and `fluxcal calibrate` write and `fluxcal apply` reads.
//!
//! The schema ([`CalibrationFile`], documented in `docs/formats.md`) holds one entry per probe: the
//! nine parameters of the error model with their standard errors and correlation, the total-field
//! error before and after correction, and — for a gradiometer — the probe's position and its
//! alignment rotation into the common frame. Later versions extend it with optional fields only.
//!
//! This crate knows the file formats (JSON or RON, by extension), atomic writing and how to apply
//! a calibration to readings ([`SensorCalibration::correction`]). It depends on the model crate
//! only: it must not know how the parameters were estimated (no solver: reading a calibration
//! file compiles neither faer nor rayon), nor anything about sessions, polars or the command line.
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

pub mod compare;
mod error;
mod io;
pub mod parse_words;
mod schema;

pub use error::{CalfileError, Result};
/// The standard errors' shape, `std_error: { scale, theta, offset }` (the model crate's type).
pub use fluxcal_model::{Correction, ParameterSigma};
pub use io::{Format, persist, temp_file_beside, write_atomically};
pub use schema::{
    AlignmentEntry, CalibrationFile, ConvergenceEntry, ErrorStats, ModelName, ParameterValue,
    SensorCalibration, SigmaFrom, SigmaScaling, SigmaSourceEntry, ThermalEntry, ThermalSigma,
};
