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
//! and [`Baselines`] turn aligned fields into the gradient along the bar (nT/m).
//!
//! The epochs may be static plateaus (means over each dwell) or, for a session rotated
//! continuously, every synchronous sample: the logger samples all probes at the same instants, so
//! the field is the same at every probe at each one. Neighbouring samples then share noise, and
//! [`blocks_from_labels`], [`resample_blocks`] and [`rotation_spread`] give the block bootstrap
//! over time that the σ of such an alignment needs. The method, the
//! uncertainty formula and the conventions are written down in `docs/alignment.md`.
//!
//! ```
//! use fluxcal_align::{align, apply, axis_angle_to_matrix, rotation_angle, AlignOptions};
//! use fluxcal_model::linalg::transpose;
//!
//! // Probe 1 is turned 0.5° about z: it reads Q₁ᵀ B for the field B that the reference reads.
//! let q1 = axis_angle_to_matrix(&[0.0, 0.0, 1.0], 0.5_f64.to_radians());
//! let reference = vec![[50_000.0, 0.0, 0.0], [0.0, 50_000.0, 0.0], [0.0, 0.0, 50_000.0], [3e4, 3e4, 2e4]];
//! let probe1: Vec<[f64; 3]> = reference.iter().map(|b| apply(&transpose(&q1), b)).collect();
//!
//! let a = align(&[&reference, &probe1], 0, &AlignOptions::default())?;
//! assert!((rotation_angle(&a.rotations[1]) - 0.5_f64.to_radians()).abs() < 1e-12);
//! assert!(a.before[1].max_nt > 400.0 && a.after[1].max_nt < 1e-9);
//! # Ok::<(), fluxcal_align::AlignError>(())
//! ```
//!
//! This crate takes calibrated vectors as slices of `[f64; 3]` and returns numbers. It must not know
//! about files, sessions, polars or the calibration solver: loading, calibrating and writing results
//! belong to the crates before and after it. faer is used only for the 3×3 SVD (correctness over
//! speed); per-sample work — rotating, differencing — is plain loops on `[f64; 3]` with no allocation.
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

mod alignment;
mod bootstrap;
mod error;
mod gradient;
mod procrustes;
mod rotation;
mod uncertainty;
mod wiring;

pub use alignment::{AlignOptions, Alignment, DifferenceStats, MIN_EPOCHS, align};
pub use bootstrap::{
    RotationSpread, SplitMix64, blocks_from_labels, resample_blocks, rotation_spread,
};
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
pub use wiring::{AXES, SignedPermutation, WiringDiagnosis, diagnose_wiring};
