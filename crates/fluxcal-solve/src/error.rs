//! What can go wrong in a fit, said so that the user can act on it.

use serde::{Deserialize, Serialize};

/// Why the attitudes of a session cannot determine the nine-parameter model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Degeneracy {
    /// Fewer samples than the model has unknowns plus one.
    TooFewSamples,
    /// The field directions lie on one cone or one plane (rotation about a single axis): one
    /// eigenvalue of the direction covariance is near zero.
    SingleCone,
    /// The field directions stay near one direction (or along one arc): two eigenvalues of the
    /// direction covariance are near zero. Only the offsets-only model is supported.
    OneDirection,
    /// The column-scaled problem is so ill-conditioned that the estimates would be noise.
    IllConditioned,
}

impl Degeneracy {
    /// A short, human-readable description.
    pub fn describe(self) -> &'static str {
        match self {
            Degeneracy::TooFewSamples => "too few samples",
            Degeneracy::SingleCone => {
                "attitudes span one cone (rotation about a single axis) or one plane"
            }
            Degeneracy::OneDirection => "all samples point near one direction",
            Degeneracy::IllConditioned => "the calibration problem is hopelessly ill-conditioned",
        }
    }
}

/// The unit of a parameter named in [`SolveError::Implausible`], with a leading space.
fn unit_of(parameter: &str) -> &'static str {
    if parameter.starts_with('θ') {
        " rad"
    } else if parameter.starts_with('b') || parameter.starts_with('|') {
        " nT"
    } else {
        ""
    }
}

/// The errors of [`crate::fit`], [`crate::linear_fit`], [`crate::refine`] and [`crate::assess`].
#[derive(Clone, Debug, PartialEq, thiserror::Error, Serialize, Deserialize)]
#[non_exhaustive]
pub enum SolveError {
    /// Not enough samples for the model.
    #[error("{n} samples given, the model needs at least {needed}: record more attitudes")]
    TooFewSamples {
        /// Samples given.
        n: usize,
        /// Samples needed.
        needed: usize,
    },
    /// Two per-sample inputs have different lengths.
    #[error("{what} has {found} entries but there are {expected} vector samples")]
    LengthMismatch {
        /// Which input (`"reference"` or `"cluster"`).
        what: String,
        /// The number of vector samples.
        expected: usize,
        /// The length found.
        found: usize,
    },
    /// A sample is NaN or infinite.
    #[error("sample {index} (0-based): {what} is not a finite number; drop or repair that sample")]
    NonFiniteSample {
        /// 0-based sample index.
        index: usize,
        /// Which value (`"vector x"`, `"reference"`, ...).
        what: String,
    },
    /// A sample is finite but physically absurd (the arithmetic would overflow).
    #[error(
        "sample {index} (0-based): {what} = {value_nt:e} nT is outside ±{limit_nt:e} nT; check the units and the file"
    )]
    SampleOutOfRange {
        /// 0-based sample index.
        index: usize,
        /// Which value.
        what: String,
        /// The value found.
        value_nt: f64,
        /// The accepted magnitude.
        limit_nt: f64,
    },
    /// A reference magnitude is zero or negative.
    #[error(
        "sample {index} (0-based): reference field {value_nt} nT is not positive; check the reference column"
    )]
    NonPositiveReference {
        /// 0-based sample index (0 for a constant reference).
        index: usize,
        /// The value found.
        value_nt: f64,
    },
    /// A fit option is out of range.
    #[error("option {option}: {reason}")]
    InvalidOption {
        /// Which option.
        option: crate::FitOption,
        /// What is wrong and what is accepted.
        reason: String,
    },
    /// The attitudes do not determine the model (the identifiability gate refused).
    #[error("{}: {measured}; {advice}", reason.describe())]
    Unidentifiable {
        /// The kind of degeneracy.
        reason: Degeneracy,
        /// The measured numbers behind the verdict.
        measured: String,
        /// What to do.
        advice: String,
    },
    /// The fitted quadric is not an ellipsoid, so no sensor model produces the data.
    #[error(
        "the samples do not lie on an ellipsoid (the fitted quadric is not positive definite): check that the vector and reference columns belong together and are in nT"
    )]
    NotEllipsoid,
    /// The Gauss-Newton iteration stopped at `max_iterations` without converging
    /// ([`crate::Plausibility::require_convergence`]).
    #[error(
        "the fit did not converge: {iterations} Gauss-Newton iterations, the last step {last_step:.2e} of the parameter vector (tolerance {tolerance:.0e}), the last cost change {last_cost_change_nt2:.3e} nT² of {final_cost_nt2:.3e} nT²; raise --max-iterations (FitOptions::max_iterations), or check the data: a fit that keeps wandering does not describe them"
    )]
    NotConverged {
        /// Iterations run (Jacobian evaluations, summed over robust stages).
        iterations: usize,
        /// The last step tried, column-scaled, relative to the column-scaled parameter vector.
        last_step: f64,
        /// The relative tolerance the step had to meet.
        tolerance: f64,
        /// How much the last accepted step lowered the cost (nT²; 0 if none was accepted).
        last_cost_change_nt2: f64,
        /// The cost at the end (nT²).
        final_cost_nt2: f64,
    },
    /// A fitted parameter is outside what a real fluxgate can have ([`crate::Plausibility`]).
    #[error(
        "implausible fit: {parameter} = {value:.4e}{}, outside the accepted {accepted}; {advice}",
        unit_of(parameter)
    )]
    Implausible {
        /// The parameter (`"kz"`, `"θy"`, `"|b|"`).
        parameter: String,
        /// Its fitted value.
        value: f64,
        /// The accepted range, in words.
        accepted: String,
        /// The likely causes and what to do.
        advice: String,
    },
    /// The residual is too large for the model to describe the data ([`crate::Plausibility`]).
    #[error(
        "the model does not describe these data: residual σ̂ {sigma_nt:.4e} nT is above {limit_nt:.4e} nT ({percent} % of the median reference field {field_nt:.6e} nT); {advice}"
    )]
    PoorFit {
        /// The residual σ̂ (nT).
        sigma_nt: f64,
        /// The accepted σ̂ (nT).
        limit_nt: f64,
        /// `max_residual_over_field` in per cent.
        percent: f64,
        /// The median reference field (nT).
        field_nt: f64,
        /// The likely causes and what to do.
        advice: String,
    },
    /// The starting model given to [`crate::refine`] is not a valid sensor model.
    #[error("the starting model is invalid: {reason}")]
    InvalidStart {
        /// The model crate's explanation.
        reason: String,
    },
    /// A decomposition failed (should not happen on validated input; report it).
    #[error("numerical failure: {what}")]
    Numerical {
        /// What failed.
        what: String,
    },
}
