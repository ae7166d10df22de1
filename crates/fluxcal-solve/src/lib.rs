//! Scalar calibration of a three-axis fluxgate: from vector readings `Bm(n)` and a reference
//! magnitude `B0(n)`, estimate the nine parameters of `Bm = A(θ) K (Bt + b)` (fluxcal-model) with
//! their uncertainty.
//!
//! The pipeline of [`fit`] (equations in `docs/solver.md`):
//! 1. **Validation** of the options ([`FitOptions::check`] → [`CheckedFitOptions`], which the
//!    numerical code takes) and of the input, once, at the edge ([`SolveError`] names the
//!    option, or the sample and value).
//! 2. **Identifiability gate** ([`assess`], [`Identifiability`]): attitudes on one cone, near one
//!    direction or too ill-conditioned are refused with the measured numbers and advice.
//! 3. **Linear step** ([`linear_fit`]): the quadric regressors regressed on `B0²` (not `B0`, as
//!    the paper's Eq. 16 has it) by Householder QR and a small SVD; the weak direction (exactly
//!    null for a constant reference) fixed by the physical constraint `c10 = |b|²`, a quartic.
//! 4. **Gauss-Newton** with Levenberg-Marquardt damping on the nine physical parameters
//!    ([`refine`]), analytic Jacobian, column scaling, cost never increasing; optional Huber IRLS.
//! 5. **Uncertainty**: `σ̂²(JᵀJ)⁻¹`, or a cluster-robust sandwich when samples share reference
//!    epochs; [`with_row_noise`] recomputes it from noise variances measured outside the fit,
//!    one per row, scaled up by the Birge factor when the residuals scatter more.
//! 6. **Plausibility** ([`Plausibility`], in [`FitOptions`]): a fit that did not converge, whose
//!    scale factors, angles or offsets no real fluxgate has, or whose residual is above 1 % of the
//!    field is refused, with the parameter, its value, the accepted range and the likely causes.
//!
//! [`solver`] puts this fit, its variants and the literature's methods (the seed paper's linear
//! method as published, the MEMS ellipsoid fit, a scipy-like Levenberg-Marquardt) behind one
//! object-safe trait, with a registry by name that a user's method joins (docs/solvers.md).
//!
//! [`fit_thermal`] fits the temperature-dependent kinds (`K(T)`, `b(T)`, optionally `θ(T)`) from
//! each sample's probe temperature, started from the nine-parameter fit, behind a gate that
//! refuses temperatures that cannot determine them ([`ThermalGate`]).
//!
//! This crate must not know about files, command lines, sessions, probes or data frames (no
//! polars): it takes slices and returns plain, serialisable structs. It uses faer for the tall
//! least-squares problems (a blocked tall-skinny QR, block by block in cache) and the small
//! decompositions, and plain `[f64; 3]` arithmetic in the per-sample hot loops, where faer is not
//! the right tool. The passes over the samples run on the current rayon pool over chunks of a
//! fixed size, reduced in chunk order: a fit is bit-for-bit the same with any number of threads
//! and from run to run.
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]
// Index loops mirror the equations of the small dense kernels; `!(x > 0.0)` is the deliberate
// NaN-rejecting form of a positivity test.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

mod checked;
mod covariance;
mod data;
mod dense;
mod error;
mod fit;
mod gate;
mod gauss_newton;
mod kernel;
mod linear;
mod par;
mod plausibility;
mod poly;
mod robust;
mod row_noise;
pub mod solver;
mod thermal;
mod types;

pub use checked::{CheckedFitOptions, FitOption};
pub use error::{Degeneracy, Result, SolveError};
pub use fit::{
    assess, evaluate_at, field_error, fit, fit_checked, linear_fit, refine, refine_checked,
};
pub use gate::{
    CONE_EIGENVALUE, ConditionSource, Identifiability, MAX_CONDITION, MIN_DESIGN_RATIO,
    MIN_DIRECTION_DESIGN_RATIO, MIN_SAMPLES, MIN_SAMPLES_OFFSETS, ONE_DIRECTION_EIGENVALUE,
    SUBSAMPLED_START_ABOVE, SUBSAMPLED_START_ROWS,
};
pub use row_noise::{BirgeRule, CONSISTENCY_LEVEL, RowNoise, SigmaSource, with_row_noise};
pub use thermal::{
    MIN_SPAN_C, MIN_THERMAL_SHARE, TEMPERATURE_RANGE_C, ThermalFit, ThermalGate, ThermalOptions,
    fit_thermal,
};
pub use types::{
    Convergence, Fit, FitOptions, GnSolver, LinearFit, ModelKind, Plausibility, Reference,
    ResidualStats, Robust, RobustReport, Samples, SensorProfile, StopReason,
};

/// The largest magnitude (nT) accepted for a vector component or a reference value.
pub const MAX_ABS_NT: f64 = data::MAX_ABS_NT;
