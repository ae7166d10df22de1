//! The error model of a three-axis fluxgate magnetometer (seed paper, Eq. 1–15).
//!
//! A fluxgate with scale factors `K = diag(kx, ky, kz)`, non-orthogonality angles
//! `θ = (θx, θy, θz)` (rad, Eq. 2) and offsets `b` (nT, added in the true frame) measures
//!
//! ```text
//! Bm = A(θ) K (Bt + b)                       (Eq. 5)
//! Bt = K⁻¹ A⁻¹ Bm − b = L Bm − b             (Eq. 6, 9)
//! |Bt|² = Bmᵀ M Bm + pᵀ Bm + c10             (Eq. 14, 15), M = LᵀL, p = −2 Lᵀ b, c10 = |b|²
//! ```
//!
//! This crate is pure arithmetic on `[f64; 3]` and `[[f64; 3]; 3]` (row-major): the forward and
//! inverse model, the correction matrix `L` (the paper's l1..l6), the ten quadric coefficients
//! c1..c10, the conversions between them and the analytic derivatives the solver needs; the
//! shapes every crate shares: [`ModelKind`] (which parameters a model has, named and ordered
//! once), [`ParameterMatrix`] (covariances over them), [`ParameterSigma`] (standard errors), [`Correction`] (the inverse
//! model as one matrix and offset, for batches) and [`Rotation`] (proper rotations).
//! The temperature-dependent model `Bm = A(θ(T)) K(T) (Bt + b(T))` is [`ThermalModel`], its
//! kinds [`ModelKind::Thermal`] and [`ModelKind::ThermalFull`].
//! It must not know about files, solvers, sessions or probes: it depends on serde only.
//! The conventions are written down once, in `docs/model.md`.
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

mod correction;
mod date;
mod error;
mod mat3;
mod matrix;
mod model;
mod parameters;
mod quadric;
pub mod rotation;
mod sigma;
mod stats;
mod thermal;
mod units;

pub use correction::Correction;
pub use date::{SessionDate, deserialize_optional_date};
pub use error::{ModelError, Result};
pub use mat3::{Mat3, Vec3};
pub use matrix::ParameterMatrix;
pub use model::ErrorModel;
pub use parameters::{
    ModelKind, PARAMETER_NAMES, PARAMETER_UNITS, Parameter, STATIC_PARAMETERS,
    THERMAL_FULL_PARAMETERS, THERMAL_PARAMETERS,
};
pub use quadric::Quadric;
pub use rotation::Rotation;
pub use sigma::ParameterSigma;
pub use stats::median;
pub use thermal::ThermalModel;
pub use units::{PLAUSIBLE_FIELD_NT, Units};

/// The largest magnitude a reading can have, nT (1e12 nT = 1000 T): anything beyond is not a
/// magnetometer reading, and its square would use up the arithmetic's headroom. Readers and the
/// solver refuse it.
pub const MAX_READING_NT: f64 = 1e12;

/// Small 3×3 helpers shared by the crates of the pipeline (row-major, no allocation).
pub mod linalg {
    pub use crate::mat3::{
        det3, dot, mat_mul, mat_t_vec, mat_vec, norm, transpose, upper_inverse, upper_t_solve,
    };
}
