//! The aligner's errors: each says what is wrong with which input and what to do about it.

use thiserror::Error;

/// Why the aligner refused its input.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum AlignError {
    /// No probe was given.
    #[error("no probes given: pass one slice of calibrated vectors per probe")]
    NoProbes,
    /// The reference index does not name a probe.
    #[error(
        "reference probe {reference} does not exist (there are {probes} probes, indices 0..{probes})"
    )]
    ReferenceOutOfRange {
        /// The requested reference.
        reference: usize,
        /// How many probes were given.
        probes: usize,
    },
    /// A probe has a different number of epochs than the reference.
    #[error(
        "probe {probe} has {len} vectors but the reference has {expected}: all probes must be sampled at the same epochs"
    )]
    LengthMismatch {
        /// The offending probe.
        probe: usize,
        /// Its number of vectors.
        len: usize,
        /// The reference's number of vectors.
        expected: usize,
    },
    /// Too few epochs (with positive weight) to determine and check a rotation.
    #[error("{epochs} usable epochs, at least {minimum} are needed (with positive weight)")]
    TooFewEpochs {
        /// Usable epochs found.
        epochs: usize,
        /// The minimum.
        minimum: usize,
    },
    /// A vector component is NaN or infinite.
    #[error("probe {probe}, epoch {epoch}, component {component} is not finite ({value})")]
    NonFinite {
        /// The probe.
        probe: usize,
        /// The epoch.
        epoch: usize,
        /// 0 = x, 1 = y, 2 = z.
        component: usize,
        /// The value found.
        value: f64,
    },
    /// The weights do not match the epochs.
    #[error("{len} weights given for {expected} epochs: give one weight per epoch or none")]
    WeightsLength {
        /// Number of weights.
        len: usize,
        /// Number of epochs.
        expected: usize,
    },
    /// A weight is negative or not finite.
    #[error("weight of epoch {epoch} is {value}: weights must be finite and ≥ 0")]
    InvalidWeight {
        /// The epoch.
        epoch: usize,
        /// The value found.
        value: f64,
    },
    /// An option is out of its range.
    #[error("option `{name}`: {text}")]
    InvalidOption {
        /// The option's field name.
        name: &'static str,
        /// What is wrong and the accepted range.
        text: String,
    },
    /// The field directions seen by a probe do not determine a rotation.
    #[error(
        "probe {probe}: the field directions spread by only {spread_rad:.3e} rad (minimum {minimum_rad:.3e} rad) — \
         a rotation needs at least two independent directions: record more attitudes (turn the bar about \
         more than one axis)"
    )]
    Degenerate {
        /// The probe whose vectors are (nearly) all parallel (or zero).
        probe: usize,
        /// Measured spread of the directions, rad (see [`crate::direction_spread_rad`]).
        spread_rad: f64,
        /// The required spread, rad.
        minimum_rad: f64,
    },
    /// The 3×3 SVD did not converge (not expected for finite input).
    #[error("probe {probe}: the SVD of the cross-covariance did not converge")]
    SvdFailed {
        /// The probe.
        probe: usize,
    },
    /// The best rotation still leaves residuals larger than the caller accepts.
    #[error(
        "probe {probe}: residual {rms_nt:.3} nT rms after rotation exceeds the limit {limit_nt:.3} nT — \
         the field was not uniform, the probes are not synchronous, a probe is mis-calibrated, or an axis is \
         wired with the wrong sign (a reflection cannot be fixed by a rotation)"
    )]
    ResidualTooLarge {
        /// The probe.
        probe: usize,
        /// Per-component residual σ after rotation, nT.
        rms_nt: f64,
        /// The limit from [`crate::AlignOptions::max_residual_nt`].
        limit_nt: f64,
    },
    /// Probe positions cannot define baselines.
    #[error("positions: {text}")]
    InvalidPositions {
        /// What is wrong.
        text: String,
    },
    /// Buffers handed to a batch function have the wrong shape.
    #[error("buffer `{name}`: length {len}, expected {expected}")]
    BufferShape {
        /// Which buffer.
        name: &'static str,
        /// Its length.
        len: usize,
        /// The length required.
        expected: usize,
    },
}

/// Result with [`AlignError`].
pub type Result<T> = std::result::Result<T, AlignError>;
