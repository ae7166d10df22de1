//! The attitude planner of fluxcal: how good a calibration will be before it is made, and which
//! turntable attitudes make it best.
//!
//! - [`predict`]: the predicted standard errors of every probe's parameters (the nine, and on a
//!   thermal configuration the temperature terms α, β, γ of the model kind the session is fitted
//!   with) and of every alignment rotation for a session of a lab configuration visiting given
//!   attitudes, with the noise model of the simulator and the estimator of `fluxcal calibrate`
//!   (plateau means, unweighted least squares, the reference's noise shared by every probe).
//! - [`plan`]: the attitudes, from a grid of candidates the turntable reaches, that minimise the
//!   worst σ of the nine static parameters (as the field error it makes, nT), by a greedy start
//!   and exchanges;
//!   [`plan_continuation`] the next attitudes of a session already calibrated.
//! - [`planned_config_ron`], [`Prediction::to_file`]: the planned configuration (an explicit
//!   attitude list that `fluxcal simulate lab` runs) and the prediction in the calibration file's
//!   shape.
//!
//! Everything is deterministic (no random numbers). The method and its checks are in
//! `docs/planning.md`. This crate predicts and chooses; it must not simulate, fit, read sessions
//! or know the command line. It takes the lab configuration of `fluxcal-sim` and the calibration
//! file of `fluxcal-calfile` as its inputs, and from `fluxcal-solve` only the thermal gate's
//! thresholds, so that it refuses what the fit would refuse.
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]
// Index loops mirror the small dense kernels' equations; `!(x > 0.0)` is the deliberate
// NaN-rejecting form of a positivity test.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

mod error;
mod exchange;
mod experiment;
mod linalg;
mod plan;
mod predict;

pub use error::{PlanError, Result};
pub use experiment::{
    Experiment, PLATEAU_MIN_DURATION_S, PLATEAU_WINDOW_S, PlateauTemperatures, ProbePrior, Slot,
};
pub use plan::{
    MAX_PLANNED_ATTITUDES, Plan, PlanOptions, PredictedSensor, PredictedThermal, PredictionFile,
    candidate_attitudes, default_attitudes, plan, plan_continuation, planned_config,
    planned_config_ron,
};
pub use predict::{MIN_ATTITUDES, Prediction, ProbePrediction, Worst, field_scale, predict};
