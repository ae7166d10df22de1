//! fluxcal: scalar calibration of three-axis fluxgate magnetometers, alone or as the probes of an
//! inline gradiometer.
//!
//! This facade is what a survey-processing crate depends on, and the only door the CLI uses. It
//! owns every pipeline — [`fit_columns`] (one probe from x/y/z/F columns), [`paired`] (what a
//! paired fit's file holds: a constant reference, the units guess, the profile checked), [`calibrate_session`]
//! ([`pipeline`]), [`apply`] (a calibration to arrays, or to a session chunk by chunk: corrected
//! vectors, total fields, gradients), [`truth`] (a calibration against a simulation's truth) and,
//! with the feature `report`, `report_data` (the report's numbers) — and re-exports the crates
//! beneath, each usable alone:
//!
//! | crate | what it is for |
//! |---|---|
//! | [`model`] | the error model `Bm = A K (Bt + b)`, the quadric, conversions (serde only) |
//! | [`solve`] | the fit: faer QR quadric step, Gauss-Newton, σ, identifiability gate |
//! | [`calfile`] | the calibration file: schema, JSON/RON, atomic writes, applying it (model only, no solver) |
//! | [`prep`] | a session in memory: spikes, static plateaus, time alignment, clock offset, fit samples (no polars) |
//! | [`align`] | rotations of calibrated probes into one frame, gradients |
//! | [`sim`] | simulated calibrations and gradiometer sessions (no polars) |
//! | `read` | session files (CSV, Parquet, XYZ, the RON description) in, tables out (feature `session`, the default; pulls polars) |
//! | [`plan`] | predicted σ of a planned session and the attitudes that minimise it |
//! | `report` | the report's figures and index (feature `report`) |
//!
//! Without the `session` feature the facade keeps everything but file reading: no polars.
//!
//! ```
//! use fluxcal::{ErrorModel, FitOptions, Reference, Samples, fit};
//!
//! // A sensor with known errors, read at 32 attitudes in a 50 000 nT field (noise-free).
//! let truth = ErrorModel { scale: [1.004, 0.998, 1.002], theta: [0.01, -0.002, 0.004],
//!                          offset: [120.0, -40.0, 25.0] };
//! let mut readings = Vec::new();
//! for i in 0..4 {
//!     for j in 0..8 {
//!         let (a1, a2) = ((-60.0 + 40.0 * i as f64).to_radians(), (45.0 * j as f64).to_radians());
//!         let bt = [50_000.0 * a1.cos() * a2.cos(), 50_000.0 * a1.cos() * a2.sin(), 50_000.0 * a1.sin()];
//!         readings.push(truth.measure(&bt));
//!     }
//! }
//! let samples = Samples { vector_nt: &readings, reference: Reference::Constant(50_000.0), cluster: None, temperature_c: None };
//! let result = fit(&samples, &FitOptions::default()).expect("well-spread attitudes");
//! assert!((result.model.scale[0] - 1.004).abs() < 1e-9);
//! ```
#![warn(missing_docs)]

pub mod agreement;
pub mod apply;
mod calibration;
pub mod clock_check;
mod columns;
pub mod correlated_rows;
mod error;
pub mod overlap_check;
pub mod paired;
pub mod pipeline;
pub mod readings_check;
#[cfg(feature = "report")]
pub mod report_data;
pub mod report_input;
pub mod scale_check;
pub mod survey_checks;
pub mod truth;
pub mod units_check;
pub mod wiring;

pub use error::{Error, Result};

pub use apply::{ApplyError, ChunkBuffers, Disagreement, SurveyCorrection};
#[cfg(feature = "session")]
pub use apply::{CorrectedChunk, CorrectedChunks, apply_session};
pub use calibration::{calibration_entry, thermal_entry};
pub use columns::{constant_column, fit_columns, vector_from_columns};
#[doc(no_inline)]
pub use fluxcal_calfile::{CalibrationFile, SensorCalibration};
#[doc(no_inline)]
pub use fluxcal_model::{Correction, ErrorModel, ParameterSigma, Quadric, Rotation};
#[doc(no_inline)]
pub use fluxcal_prep::Session;
#[cfg(feature = "session")]
#[doc(no_inline)]
pub use fluxcal_read::load_session;
#[doc(no_inline)]
pub use fluxcal_solve::{Fit, FitOptions, Reference, Samples, fit};
pub use paired::{
    PairedFit, column_reference, fit_paired, fit_paired_with, guess_reference_units,
    paired_calibration, thermal_paired_calibration,
};
pub use pipeline::{
    CalibrateOptions, PipelineError, SessionCalibration, Step, calibrate_session,
    calibrate_session_checked, calibrate_session_with_steps,
};
pub use readings_check::{ReadingFault, check_readings, check_session_readings};
pub use scale_check::{CommonScale, check_common_scale};
pub use truth::{TruthComparison, compare_with_truth};
pub use units_check::{UnitsFault, check_units as check_session_units};

pub use fluxcal_align as align;
pub use fluxcal_calfile as calfile;
pub use fluxcal_model as model;
pub use fluxcal_plan as plan;
pub use fluxcal_prep as prep;
#[cfg(feature = "session")]
pub use fluxcal_read as read;
#[cfg(feature = "report")]
pub use fluxcal_report as report;
pub use fluxcal_sim as sim;
pub use fluxcal_solve as solve;
