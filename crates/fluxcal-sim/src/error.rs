//! What can go wrong: a configuration that describes no experiment, or a file that cannot be
//! read or written.

use std::path::PathBuf;

use fluxcal_calfile::parse_words::ron_error_words;
use fluxcal_model::ModelError;

/// The simulator's result type.
pub type Result<T, E = SimError> = std::result::Result<T, E>;

/// Why a simulation could not be run or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A configuration value is outside its domain (not finite, not positive, empty, …).
    #[error("invalid configuration: {parameter} {reason}")]
    InvalidParameter {
        /// The parameter, as a path into the configuration (for example `"fluxgate.rate_hz"`).
        parameter: String,
        /// What is wrong with it and what it must be.
        reason: String,
    },
    /// The turntable schedule (or the paper's attitude grid) has no attitude.
    #[error("invalid configuration: {parameter} has no attitude; give at least one")]
    NoAttitudes {
        /// Where the attitudes should have been.
        parameter: String,
    },
    /// A sensor's error model is not a real sensor.
    #[error("invalid error model of {sensor}: {source}")]
    InvalidModel {
        /// The sensor (probe name, or `"model"` for the paper's single sensor).
        sensor: String,
        /// What [`fluxcal_model::ErrorModel::validate`] found.
        #[source]
        source: ModelError,
    },
    /// The parameters make data no fit could take: a value that overflowed to ±∞ or NaN, or
    /// that is beyond ±[`fluxcal_model::MAX_READING_NT`] (a noise level of 1e308 nT, say).
    #[error(
        "simulated {what}, sample {index}: {value:e} nT is not a finite number within \
         ±{limit_nt:e} nT; lower the noise levels or the field"
    )]
    UnusableData {
        /// Which values (`"vector readings"`, `"reference"`).
        what: &'static str,
        /// 0-based sample index.
        index: usize,
        /// The value (nT).
        value: f64,
        /// The largest magnitude accepted (nT).
        limit_nt: f64,
    },
    /// A RON configuration does not parse.
    #[error("{origin}:{line}:{col}: {message}")]
    Parse {
        /// The file, or `"<string>"` for text given in memory.
        origin: String,
        /// Line of the error, 1-based.
        line: usize,
        /// Column of the error, 1-based.
        col: usize,
        /// What the parser expected.
        message: String,
    },
    /// A file or directory could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A description could not be serialized to RON (should not happen for the simulator's types).
    #[error("cannot serialize {what} to RON: {source}")]
    Serialize {
        /// What was being written.
        what: &'static str,
        /// The serializer's error.
        #[source]
        source: ron::Error,
    },
}

impl SimError {
    pub(crate) fn invalid(parameter: impl Into<String>, reason: impl Into<String>) -> Self {
        SimError::InvalidParameter {
            parameter: parameter.into(),
            reason: reason.into(),
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| SimError::Io { path, source }
    }

    pub(crate) fn parse(origin: impl Into<String>, err: ron::error::SpannedError) -> Self {
        SimError::Parse {
            origin: origin.into(),
            line: err.span.start.line,
            col: err.span.start.col,
            message: ron_error_words(&err.code, CONFIG_SECTIONS),
        }
    }
}

/// The configurations' types by their place in the file, for parser messages.
const CONFIG_SECTIONS: &[(&str, &str)] = &[
    ("LabConfig", "the lab configuration"),
    ("PaperConfig", "the paper configuration"),
    ("AmbientConfig", "ambient"),
    ("DriftConfig", "ambient.drift"),
    ("ProbeConfig", "a probe entry"),
    ("MountingRotation", "mounting"),
    ("ErrorModel", "model"),
    ("FluxgateConfig", "fluxgate"),
    ("ReferenceConfig", "reference"),
    ("TurntableConfig", "turntable"),
    ("AttitudeSchedule", "turntable.attitudes"),
    ("Attitude", "an attitude"),
    ("AttitudeGrid", "attitudes"),
    ("Motion", "motion"),
    ("TumbleConfig", "motion"),
    ("AirborneConfig", "motion"),
];

/// Checks that `value` is finite.
pub(crate) fn finite(parameter: &str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(SimError::invalid(
            parameter,
            format!("is {value}; it must be a finite number"),
        ))
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(parameter: &str, value: f64) -> Result<f64> {
    finite(parameter, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(SimError::invalid(
            parameter,
            format!("is {value}; it must be positive"),
        ))
    }
}

/// Checks that `value` is finite and not negative.
pub(crate) fn non_negative(parameter: &str, value: f64) -> Result<f64> {
    finite(parameter, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(SimError::invalid(
            parameter,
            format!("is {value}; it must be zero or positive"),
        ))
    }
}

/// Checks that simulated `values` (`per_sample` of them a sample) are finite and within
/// ±[`fluxcal_model::MAX_READING_NT`] (the readers and the solver refuse anything else).
pub(crate) fn usable_data(
    what: &'static str,
    per_sample: usize,
    values: impl IntoIterator<Item = f64>,
) -> Result<()> {
    let limit_nt = fluxcal_model::MAX_READING_NT;
    match values
        .into_iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite() || v.abs() > limit_nt)
    {
        Some((i, value)) => Err(SimError::UnusableData {
            what,
            index: i / per_sample.max(1),
            value,
            limit_nt,
        }),
        None => Ok(()),
    }
}

/// Checks that every component of `v` is finite.
pub(crate) fn each_finite(parameter: &str, v: &[f64]) -> Result<()> {
    for (i, &x) in v.iter().enumerate() {
        finite(&format!("{parameter}[{i}]"), x)?;
    }
    Ok(())
}
