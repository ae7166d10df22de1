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
    /// The field directions lie on two cones (two tilts of a turntable axis, or a sweep and the
    /// same sweep turned over): besides the ellipsoid they lie on the product of the two cones'
    /// planes, a second quadric, so the ellipsoid through them, and the nine parameters, are not
    /// unique. The offsets-only model is still determined.
    TwoCones,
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
            Degeneracy::TwoCones => "attitudes span two cones (two tilts of the turntable axis)",
            Degeneracy::IllConditioned => "the calibration problem is hopelessly ill-conditioned",
        }
    }
}

/// "x", "y" or "z".
fn axis_name(axis: usize) -> &'static str {
    ["x", "y", "z"].get(axis).copied().unwrap_or("?")
}

/// A number in at most four significant digits, without trailing zeros.
fn short(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-3..1e6).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{x:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{x:.3e}")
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

/// The accepted range of an implausible parameter, in words.
fn accepted_range(parameter: &str, lower: f64, upper: f64) -> String {
    if parameter.starts_with('θ') {
        format!("|θ| ≤ {} rad", short(upper))
    } else if parameter.starts_with('|') {
        format!("|b| ≤ {} nT", short(upper))
    } else {
        format!("[{}, {}]", short(lower), short(upper))
    }
}

/// Whether the readings' magnitude and the reference field disagree by more than a factor 2.
fn units_disagree(median_magnitude_nt: f64, field_nt: f64) -> bool {
    !(0.5..=2.0).contains(&(median_magnitude_nt / field_nt))
}

/// The likely cause of an implausible parameter.
fn implausible_cause(
    common_scale: Option<f64>,
    median_magnitude_nt: f64,
    field_nt: f64,
    accepting_profile: Option<crate::SensorProfile>,
) -> String {
    if let Some(profile) = accepting_profile {
        profile_accepts(profile)
    } else if let Some(g) = common_scale {
        format!(
            "all three scale factors are about {}: a wrong field or units",
            short(g)
        )
    } else if units_disagree(median_magnitude_nt, field_nt) {
        magnitudes(median_magnitude_nt, field_nt)
    } else {
        "check that the vectors and the reference belong together and are in nT".into()
    }
}

/// The cause when another sensor profile's limits accept the fit.
fn profile_accepts(profile: crate::SensorProfile) -> String {
    format!(
        "the {} sensor profile accepts this fit: is the sensor one?",
        profile.name()
    )
}

fn magnitudes(median_magnitude_nt: f64, field_nt: f64) -> String {
    format!(
        "the readings' size is {} nT, the reference's {} nT: a wrong field or units",
        short(median_magnitude_nt),
        short(field_nt)
    )
}

/// The likely cause of a poor fit.
fn poor_fit_cause(
    robust_scale_nt: Option<f64>,
    median_magnitude_nt: f64,
    field_nt: f64,
    accepting_profile: Option<crate::SensorProfile>,
) -> String {
    if let Some(profile) = accepting_profile {
        profile_accepts(profile)
    } else if let Some(scale) = robust_scale_nt {
        format!(
            "heavy-tailed residuals (robust scale {} nT): fit robustly or drop outliers",
            short(scale)
        )
    } else if units_disagree(median_magnitude_nt, field_nt) {
        magnitudes(median_magnitude_nt, field_nt)
    } else {
        "check that the vectors and the reference belong together and are in nT".into()
    }
}

/// The first line of an [`SolveError::Unidentifiable`]: the cause and what to do, in a sentence.
fn unidentifiable_line(
    reason: Degeneracy,
    model: crate::ModelKind,
    n_samples: usize,
    condition_number: f64,
    offsets_condition_number: f64,
    design_ratio: f64,
    direction_design_ratio: f64,
) -> String {
    use crate::ModelKind;
    use crate::gate::{MAX_CONDITION, MIN_SAMPLES, MIN_SAMPLES_OFFSETS};
    // A thermal fit starts from the nine-parameter one: its gate speaks for it.
    let model = if model.is_thermal() {
        ModelKind::Full
    } else {
        model
    };
    match (model, reason) {
        (ModelKind::Full, Degeneracy::TooFewSamples) => format!(
            "{}, at least {MIN_SAMPLES} needed: record more attitudes (a few dozen, spread over the sphere)",
            plural(n_samples, "sample")
        ),
        (ModelKind::OffsetsOnly, Degeneracy::TooFewSamples) => format!(
            "{}, at least {MIN_SAMPLES_OFFSETS} needed for the offsets-only model: record more samples",
            plural(n_samples, "sample")
        ),
        // The offsets-only model is offered only where it is itself determined (not, for
        // example, for samples that are all one reading).
        (ModelKind::Full, Degeneracy::OneDirection) if offsets_condition_number > MAX_CONDITION => "all samples point near one direction, so neither scale and angles nor the offsets can be fitted: record more headings and tilts".into(),
        (ModelKind::Full, Degeneracy::OneDirection) => "all samples point near one direction, so scale and angles cannot be fitted: record more headings and tilts, or fit the offsets-only model".into(),
        (ModelKind::Full, Degeneracy::SingleCone) => "the attitudes span one cone or plane (rotation about a single axis): tilt the turntable axis and add attitudes about a second axis".into(),
        (ModelKind::Full, Degeneracy::TwoCones) => format!(
            "the attitudes lie on two cones (two tilts), which do not fix the nine parameters (σ9/σ1 {direction_design_ratio:.1e}): add a third tilt"
        ),
        (ModelKind::Full, Degeneracy::IllConditioned) => {
            let measured = if condition_number.is_finite() {
                format!("condition number {}, limit {MAX_CONDITION:.0e}", short(condition_number))
            } else if design_ratio.is_finite() {
                format!("design σ9/σ1 {}", short(design_ratio))
            } else {
                "singular normal matrix".into()
            };
            format!(
                "the attitudes do not determine every parameter ({measured}): add attitudes that spread the field over the sphere, or fit the offsets-only model"
            )
        }
        (ModelKind::OffsetsOnly | ModelKind::Thermal | ModelKind::ThermalFull, _) => format!(
            "the field directions do not vary enough to fix even the three offsets (condition number {}): record samples at other headings",
            short(offsets_condition_number)
        ),
    }
}

/// `"1 sample"`, `"2 samples"`.
pub(crate) fn plural(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// The errors of [`crate::fit`], [`crate::linear_fit`], [`crate::refine`] and [`crate::assess`].
#[derive(Clone, Debug, PartialEq, thiserror::Error, Serialize, Deserialize)]
#[non_exhaustive]
pub enum SolveError {
    /// A calibration method of the solver registry gave no estimate (`--solver`).
    #[error("solver {method}: {reason}")]
    MethodRefused {
        /// The method's name.
        method: String,
        /// Why, in the method's words.
        reason: String,
    },
    /// Not enough samples for the model.
    #[error("{}, the model needs at least {needed}: record more attitudes", plural(*n, "sample"))]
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
    /// The temperatures cannot determine the thermal model's terms (the reason and the fix).
    #[error("{reason}")]
    ThermalUndetermined {
        /// What the temperatures lack, and what to do.
        reason: String,
    },
    /// A probe temperature outside what a thermometer can report.
    #[error(
        "sample {index} (0-based): the temperature {value_c} °C is outside −80…150 °C; check the temperature column's units (°C) or drop that sample"
    )]
    InvalidTemperature {
        /// The sample.
        index: usize,
        /// Its temperature, °C.
        value_c: f64,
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
    /// The attitudes do not determine the model (the identifiability gate refused). The numbers
    /// are those [`crate::Identifiability`] measured; NaN where a check did not get that far.
    #[error("{}", unidentifiable_line(*reason, *model, *n_samples, *condition_number, *offsets_condition_number, *design_ratio, *direction_design_ratio))]
    Unidentifiable {
        /// The kind of degeneracy.
        reason: Degeneracy,
        /// The model that was refused.
        model: crate::ModelKind,
        /// Samples given.
        n_samples: usize,
        /// Ascending eigenvalues of the covariance of the offset-corrected unit directions.
        direction_eigenvalues: [f64; 3],
        /// Ascending eigenvalues of the readings' covariance over their mean squared distance
        /// from the centre ([`crate::Identifiability::spread_eigenvalues`]).
        spread_eigenvalues: [f64; 3],
        /// The same for the raw directions `Bm/|Bm|`.
        raw_direction_eigenvalues: [f64; 3],
        /// Condition number of the column-scaled full problem (NaN when not measured).
        condition_number: f64,
        /// Condition number of the column-scaled offsets-only problem (NaN when not measured).
        offsets_condition_number: f64,
        /// `σ9/σ1` of the scaled quadric design (NaN when not measured).
        design_ratio: f64,
        /// `σ9/σ1` of the quadric design on the whitened directions
        /// ([`crate::Identifiability::direction_design_ratio`]; NaN when not measured).
        direction_design_ratio: f64,
    },
    /// One component of the readings is the same at every sample: a dead or disconnected channel.
    #[error(
        "the {} channel reads {value_nt} nT at every sample: that axis is dead or disconnected; repair the sensor or its wiring",
        axis_name(*axis)
    )]
    DeadChannel {
        /// The axis, 0 = x.
        axis: usize,
        /// The constant reading (nT).
        value_nt: f64,
    },
    /// The fitted quadric is not an ellipsoid, so no sensor model produces the data.
    #[error(
        "the samples do not lie on an ellipsoid: check that the vector and reference columns belong together and are in nT"
    )]
    NotEllipsoid,
    /// The Gauss-Newton iteration stopped at `max_iterations` without converging
    /// ([`crate::Plausibility::require_convergence`]).
    #[error(
        "the fit did not converge in {iterations} iterations: allow more iterations, or check the data (a fit that keeps wandering does not describe them)"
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
        "implausible fit: {parameter} = {}{}, outside {}; {}",
        short(*value),
        unit_of(parameter),
        accepted_range(parameter, *lower, *upper),
        implausible_cause(*common_scale, *median_magnitude_nt, *field_nt, *accepting_profile)
    )]
    Implausible {
        /// The parameter (`"kz"`, `"θy"`, `"|b|"`).
        parameter: String,
        /// Its fitted value (1, rad or nT).
        value: f64,
        /// The smallest accepted value (−∞ for none).
        lower: f64,
        /// The largest accepted value.
        upper: f64,
        /// The scale factor all three axes share, when they agree (a units mistake).
        common_scale: Option<f64>,
        /// The readings' median magnitude about their fitted centre, `|Bm − c|` (nT).
        median_magnitude_nt: f64,
        /// The median reference field (nT).
        field_nt: f64,
        /// A sensor profile whose limits accept the fit, when one does.
        accepting_profile: Option<crate::SensorProfile>,
    },
    /// The residual is too large for the model to describe the data ([`crate::Plausibility`]).
    #[error(
        "the model does not describe the data (σ̂ {} nT > {percent} % of field); {}",
        short(*sigma_nt),
        poor_fit_cause(*robust_scale_nt, *median_magnitude_nt, *field_nt, *accepting_profile)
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
        /// The readings' median magnitude about their fitted centre, `|Bm − c|` (nT).
        median_magnitude_nt: f64,
        /// The robust residual scale 1.4826·MAD (nT) when it is far below σ̂ (heavy-tailed
        /// residuals: a few outliers dominate) and the fit was not robust; else `None`.
        robust_scale_nt: Option<f64>,
        /// A sensor profile whose limits accept the fit, when one does.
        accepting_profile: Option<crate::SensorProfile>,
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

impl SolveError {
    /// The numbers behind the verdict, for a verbose report (`None` when the first line says all).
    pub fn details(&self) -> Option<String> {
        use crate::gate::{
            CONE_EIGENVALUE, MAX_CONDITION, MIN_DESIGN_RATIO, MIN_DIRECTION_DESIGN_RATIO,
            ONE_DIRECTION_EIGENVALUE,
        };
        match self {
            SolveError::Unidentifiable {
                direction_eigenvalues: [l1, l2, l3],
                spread_eigenvalues: [s1, s2, s3],
                raw_direction_eigenvalues: [r1, r2, r3],
                condition_number,
                offsets_condition_number,
                design_ratio,
                direction_design_ratio,
                ..
            } => Some(format!(
                "offset-corrected direction-covariance eigenvalues {l1:.2e}, {l2:.2e}, {l3:.2e} (one-direction limit {ONE_DIRECTION_EIGENVALUE:.0e} on the second, cone limit {CONE_EIGENVALUE:.0e} on the smallest); reading spread {s1:.2e}, {s2:.2e}, {s3:.2e}; raw directions {r1:.2e}, {r2:.2e}, {r3:.2e}; condition number {condition_number:.3e} (offsets only {offsets_condition_number:.3e}; limit {MAX_CONDITION:.0e}); design σ9/σ1 {design_ratio:.3e} (limit {MIN_DESIGN_RATIO:.0e}); on the whitened directions {direction_design_ratio:.3e} (two-cone limit {MIN_DIRECTION_DESIGN_RATIO:.0e})"
            )),
            SolveError::NotConverged {
                last_step,
                tolerance,
                last_cost_change_nt2,
                final_cost_nt2,
                ..
            } => Some(format!(
                "the last step {last_step:.2e} of the parameter vector (tolerance {tolerance:.0e}), the last cost change {last_cost_change_nt2:.3e} nT² of {final_cost_nt2:.3e} nT²"
            )),
            SolveError::PoorFit {
                sigma_nt,
                limit_nt,
                field_nt,
                median_magnitude_nt,
                ..
            } => Some(format!(
                "σ̂ {sigma_nt:.4e} nT, limit {limit_nt:.4e} nT, median reference field {field_nt:.6e} nT, median |Bm − centre| {median_magnitude_nt:.6e} nT"
            )),
            SolveError::Implausible {
                parameter,
                value,
                lower,
                upper,
                field_nt,
                median_magnitude_nt,
                common_scale,
                ..
            } => Some(format!(
                "{parameter} = {value:.6e}, accepted [{lower:e}, {upper:e}]; median reference field {field_nt:.6e} nT, median |Bm − centre| {median_magnitude_nt:.6e} nT{}",
                common_scale
                    .map(|g| format!(
                        "; the reference field is {} times what the readings say",
                        short(1.0 / g)
                    ))
                    .unwrap_or_default()
            )),
            _ => None,
        }
    }
}

/// `std::result::Result` with [`SolveError`].
pub type Result<T> = std::result::Result<T, SolveError>;
