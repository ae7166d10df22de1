//! fluxcal: scalar calibration of three-axis fluxgate magnetometers, alone or as the probes of an
//! inline gradiometer.
//!
//! This facade is what a survey-processing crate depends on. It re-exports the pipeline's crates,
//! each usable alone:
//!
//! | crate | what it is for |
//! |---|---|
//! | [`model`] | the error model `Bm = A K (Bt + b)`, the quadric, conversions (serde only) |
//! | [`solve`] | the fit: faer QR quadric step, Gauss-Newton, σ, identifiability gate |
//! | [`calfile`] | the calibration file: schema, JSON/RON, atomic writes, applying it |
//! | `session` | session files (CSV, Parquet, XYZ), time alignment, plateaus (feature `session`, pulls polars) |
//! | `sim` | simulated calibrations and gradiometer sessions (feature `session`) |
//! | `align` | rotations of calibrated probes into one frame (feature `session`) |
//!
//! ```
//! use fluxcal::{ErrorModel, FitOptions, Reference, Samples, fit};
//!
//! // A sensor with known errors, read at 32 attitudes in a 50 000 nT field (noise-free).
//! let truth = ErrorModel { scale: [1.004, 0.998, 1.002], theta_rad: [0.01, -0.002, 0.004],
//!                          offset_nt: [120.0, -40.0, 25.0] };
//! let mut readings = Vec::new();
//! for i in 0..4 {
//!     for j in 0..8 {
//!         let (a1, a2) = ((-60.0 + 40.0 * i as f64).to_radians(), (45.0 * j as f64).to_radians());
//!         let bt = [50_000.0 * a1.cos() * a2.cos(), 50_000.0 * a1.cos() * a2.sin(), 50_000.0 * a1.sin()];
//!         readings.push(truth.measure(&bt));
//!     }
//! }
//! let samples = Samples { vector_nt: &readings, reference: Reference::Constant(50_000.0), cluster: None };
//! let result = fit(&samples, &FitOptions::default()).expect("well-spread attitudes");
//! assert!((result.model.scale[0] - 1.004).abs() < 1e-9);
//! ```
#![warn(missing_docs)]

#[doc(no_inline)]
pub use fluxcal_calfile::{CalibrationFile, Corrector, SensorCalibration};
#[doc(no_inline)]
pub use fluxcal_model::{ErrorModel, Quadric};
#[doc(no_inline)]
pub use fluxcal_solve::{Fit, FitOptions, Reference, Samples, fit};

pub use fluxcal_calfile as calfile;
pub use fluxcal_model as model;
pub use fluxcal_solve as solve;

#[cfg(feature = "session")]
pub mod pipeline;
#[cfg(feature = "session")]
pub mod report_input;
#[cfg(feature = "session")]
pub use fluxcal_align as align;
#[cfg(feature = "session")]
pub use fluxcal_session as session;
#[cfg(feature = "session")]
#[doc(no_inline)]
pub use fluxcal_session::Session;
#[cfg(feature = "session")]
pub use fluxcal_sim as sim;
