use std::fmt;

/// Why a set of numbers is not a valid fluxgate error model.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ModelError {
    /// A parameter is NaN or infinite.
    NotFinite {
        /// Which parameter (for example `"scale[1]"`).
        parameter: &'static str,
    },
    /// A scale factor is zero or negative.
    NonPositiveScale {
        /// The axis, 0 = x.
        axis: usize,
        /// The offending value.
        value: f64,
    },
    /// A non-orthogonality angle is not inside (−π/2, π/2) rad, so the axes are degenerate.
    AngleOutOfRange {
        /// The axis, 0 = x.
        axis: usize,
        /// The sine the conversion would need (|sin| ≥ 1).
        sine: f64,
    },
    /// The quadratic form of a quadric is not positive definite: the samples do not lie on an
    /// ellipsoid, so no fluxgate error model produces them.
    NotEllipsoid,
    /// A matrix meant as a rotation is not orthonormal.
    NotOrthonormal,
    /// A matrix meant as a rotation is a reflection (determinant −1).
    Reflection,
    /// A batch's input and output slices have different lengths.
    LengthMismatch {
        /// Vectors in the input.
        input: usize,
        /// Room in the output.
        output: usize,
    },
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::NotFinite { parameter } => {
                write!(f, "parameter {parameter} is not a finite number")
            }
            ModelError::NonPositiveScale { axis, value } => write!(
                f,
                "scale factor of axis {} is {value}; it must be positive",
                ["x", "y", "z"][*axis]
            ),
            ModelError::AngleOutOfRange { axis, sine } => write!(
                f,
                "non-orthogonality of axis {} would need sin θ = {sine}; the axes are degenerate",
                ["x", "y", "z"][*axis]
            ),
            ModelError::NotEllipsoid => write!(
                f,
                "the fitted quadric is not an ellipsoid (its quadratic form is not positive definite)"
            ),
            ModelError::NotOrthonormal => write!(f, "the matrix is not orthonormal"),
            ModelError::Reflection => write!(
                f,
                "the matrix is a reflection (determinant −1), not a rotation"
            ),
            ModelError::LengthMismatch { input, output } => write!(
                f,
                "{input} vectors in but room for {output} out; the two must have the same length"
            ),
        }
    }
}

impl std::error::Error for ModelError {}

/// `std::result::Result` with [`ModelError`].
pub type Result<T> = std::result::Result<T, ModelError>;
