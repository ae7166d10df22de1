//! Preparing a synchronous multi-sensor fluxgate session for the fit, in memory.
//!
//! A [`Session`] holds one vector stream (every probe on one time base) and an optional scalar
//! reference on its own clock, with the [`SessionSpec`] it was described by. This crate finds
//! isolated spikes ([`vector_spikes`]), static plateaus ([`detect_plateaus`]), brings the reference
//! to the vector time stamps ([`align_reference`]), estimates the clock offset between the two
//! streams ([`estimate_clock_offset`]) and builds the fit's rows ([`prepare_fit_samples`]).
//!
//! What this crate must not know: files of any kind (reading them is `fluxcal-read`'s job), polars,
//! the calibration model or any solver, the command line, how a result is reported. Its inputs are
//! checked where they are used, and bad input is an error, never a panic.
#![warn(missing_docs)]

mod numbers;
mod session;
mod spec;
// Time alignment, plateaus and fit samples.
mod despike;
mod noise;
mod plateau;
mod prepare;
mod timing;

pub use despike::{
    SpikeError, reference_spikes, series_spikes, vector_spikes, without_reference_spikes,
};
pub use noise::{MIN_NOISE_DOF, NoNoiseEstimate, WithinPlateauNoise, within_plateau_noise};
pub use numbers::{median_step, plural, short_number, significant};
pub use plateau::{
    Plateau, PlateauError, detect_plateaus, detect_plateaus_excluding, static_mask,
    static_mask_excluding,
};
pub use prepare::{
    AUTO_MIN_PLATEAUS, CLUSTER_INTERVALS, FitSamples, ModeChoice, PlateauMean, PlateauReference,
    PrepareError, PrepareReport, ProbeSamples, prepare_fit_samples,
};
pub use session::{ProbeStream, ReferenceStream, Session, VectorStream};
pub use spec::{
    PlateauSpec, SampleMode, ScalarSource, SensorClass, SensorSpec, SessionSpec, SpikeSpec,
    TemperatureSource, ThermalSpec, TimingSpec, VectorSource,
};
pub use timing::{
    Aligned, ClockOffsetError, ClockOffsetEstimate, SampleAlignment, TimeAlignError,
    align_reference, estimate_clock_offset, golden_minimum, reference_times_on_vector_clock,
};

/// `std::result::Result` with the crate's error, [`PrepareError`].
pub type Result<T> = std::result::Result<T, PrepareError>;
