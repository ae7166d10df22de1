//! The gradiometer aligner: rotations that bring several scalar-calibrated fluxgate probes into one
//! frame, and the field gradient along the bar.
//!
//! Scalar calibration fixes each probe's scale factors, non-orthogonality and offsets but cannot see
//! how the probe is turned on the bar, so the differences between probes are wrong by up to
//! |B| × angle (hundreds of nT for tenths of a degree at 50 000 nT). In a uniform field every probe
//! sees the same vector; [`align`] finds each probe's rotation `R_i` with
//!
//! ```text
//! B_common = R_i · B_probe_i_calibrated        (R_i proper, row-major; R_ref = I)
//! ```
//!
//! by orthogonal Procrustes / Wahba (SVD of the 3×3 cross-covariance with the determinant fix), with
//! the covariance of each rotation from the residual scatter and the attitude spread. [`gradients`]
//! and [`Baselines`] turn aligned fields into the gradient along the bar (nT/m). The method, the
//! uncertainty formula and the conventions are written down in `docs/alignment.md`.
//!
//! This crate takes calibrated vectors as slices of `[f64; 3]` and returns numbers. It must not know
//! about files, sessions, polars or the calibration solver: loading, calibrating and writing results
//! belong to the crates before and after it. faer is used only for the 3×3 SVD (correctness over
//! speed); per-sample work — rotating, differencing — is plain loops on `[f64; 3]` with no allocation.
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

mod alignment;
mod error;
mod gradient;
mod procrustes;
mod rotation;
mod uncertainty;

pub use alignment::{AlignOptions, Alignment, DifferenceStats, MIN_EPOCHS, align};
pub use error::{AlignError, Result};
pub use gradient::{
    Baselines, Gradient, GradientComparison, GradientStats, gradient_stats, gradients,
};
pub use procrustes::direction_spread_rad;
pub use rotation::{
    IDENTITY, angle_between, apply, axis_angle_to_matrix, matrix_to_axis_angle,
    orthogonality_error, rotate_in_place, rotate_into, rotation_angle, rotation_from_small_angles,
    rotation_vector,
};
