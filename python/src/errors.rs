//! The facade's errors as Python exceptions: `fluxcal.FluxcalError` and its three kinds (bad
//! input, data that cannot determine the parameters, refused faults), carrying the CLI's first
//! line as the message, a hint in the package's words and the numbers behind a refusal.

use fluxcal::pipeline::PipelineError;
use fluxcal::solve::SolveError;
use fluxcal::{ApplyError, Error};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Which of `fluxcal._errors`' classes an error raises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// `InputError`: files, options, values that cannot be used.
    Input,
    /// `UnderdeterminedError`: data that cannot determine the parameters.
    Underdetermined,
    /// `FaultError`: a fault found and refused (wiring, clock, units, an implausible result).
    Fault,
}

impl Kind {
    fn class_name(self) -> &'static str {
        match self {
            Kind::Input => "InputError",
            Kind::Underdetermined => "UnderdeterminedError",
            Kind::Fault => "FaultError",
        }
    }
}

fn solve_kind(e: &SolveError) -> Kind {
    match e {
        SolveError::TooFewSamples { .. }
        | SolveError::Unidentifiable { .. }
        | SolveError::DeadChannel { .. }
        | SolveError::NotEllipsoid => Kind::Underdetermined,
        SolveError::Implausible { .. }
        | SolveError::PoorFit { .. }
        | SolveError::NotConverged { .. } => Kind::Fault,
        _ => Kind::Input,
    }
}

fn kind(e: &Error) -> Kind {
    match e {
        Error::Solve(e) => solve_kind(e),
        Error::Pipeline(e) => match e {
            PipelineError::Fit { error, .. }
            | PipelineError::Options(error)
            | PipelineError::FitOfEverySample { error, .. } => solve_kind(error),
            PipelineError::TooFewPlateaus { .. } => Kind::Underdetermined,
            PipelineError::Wiring(_)
            | PipelineError::ClockOffset(_)
            | PipelineError::ClockOffsetMismatch(_) => Kind::Fault,
            _ => Kind::Input,
        },
        Error::Apply(
            ApplyError::Disagreement(_) | ApplyError::Units { .. } | ApplyError::Unaligned { .. },
        )
        | Error::Units(_) => Kind::Fault,
        _ => Kind::Input,
    }
}

/// What to do, in the package's words (keyword arguments, not the CLI's flags).
fn hint(e: &Error) -> Option<&'static str> {
    let solve = match e {
        Error::Solve(e) => Some(e),
        Error::Pipeline(
            PipelineError::Fit { error, .. } | PipelineError::FitOfEverySample { error, .. },
        ) => Some(&**error),
        _ => None,
    };
    match (e, solve) {
        (_, Some(SolveError::Unidentifiable { .. })) => {
            Some("model=\"offsets\" fits the offsets-only model")
        }
        (_, Some(SolveError::PoorFit { .. } | SolveError::Implausible { .. })) => Some(
            "check the reference and the units of the readings (units=); robust=\"huber\" down-weights outliers",
        ),
        (Error::Pipeline(PipelineError::TooFewPlateaus { .. }), _) => {
            Some("mode=\"all\" fits every sample instead of plateau rows")
        }
        (Error::Pipeline(PipelineError::Wiring(_)), _) => {
            Some("no_align=True calibrates each probe without aligning them")
        }
        (Error::Apply(ApplyError::Unaligned { .. }), _) => {
            Some("allow_unaligned=True writes the gradients anyway")
        }
        (Error::Apply(ApplyError::Disagreement(_)), _) => Some(
            "allow_disagreement=True writes the output anyway, if the probes really see fields that different",
        ),
        _ => None,
    }
}

/// The numbers behind a refusal (what `fluxcal --verbose` prints after the first line).
fn details(e: &Error) -> Vec<String> {
    match e {
        Error::Solve(e) => e.details().into_iter().collect(),
        Error::Pipeline(e) => e.details().into_iter().collect(),
        Error::Prepare(e) => e.details().into_iter().collect(),
        _ => Vec::new(),
    }
}

/// The error and its causes on one line, a cause whose text the message already holds left out
/// (as the CLI prints it, without `error: `).
fn one_line(e: &(dyn std::error::Error + 'static)) -> String {
    let mut message = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        cause = c.source();
    }
    message
}

/// The exception for `error`; `context` (a file name) goes before the message, as the CLI's.
pub fn to_py(py: Python<'_>, error: impl Into<Error>, context: Option<&str>) -> PyErr {
    let error: Error = error.into();
    let mut message = one_line(&error);
    if let Some(context) = context
        && !message.starts_with(context)
    {
        message = format!("{context}: {message}");
    }
    // Values the caller gave that the solver cannot use: a ValueError naming the argument.
    if let Error::Solve(
        SolveError::NonFiniteSample { what, .. } | SolveError::SampleOutOfRange { what, .. },
    ) = &error
    {
        let argument = if what.contains("reference") {
            "reference"
        } else {
            "vectors"
        };
        return PyValueError::new_err(format!("{argument}: {message}"));
    }
    if let Error::Solve(SolveError::NonPositiveReference { .. }) = &error {
        return PyValueError::new_err(format!("reference: {message}"));
    }
    let kind = kind(&error);
    raise(
        py,
        kind.class_name(),
        &message,
        hint(&error),
        details(&error),
    )
}

/// `fluxcal._errors.<class_name>(message)` with its `hint` and `details`.
pub fn raise(
    py: Python<'_>,
    class_name: &str,
    message: &str,
    hint: Option<&str>,
    details: Vec<String>,
) -> PyErr {
    let made = (|| -> PyResult<PyErr> {
        let class = py.import("fluxcal._errors")?.getattr(class_name)?;
        let instance = class.call1((message,))?;
        instance.setattr("hint", hint)?;
        instance.setattr("details", details)?;
        Ok(PyErr::from_value(instance))
    })();
    made.unwrap_or_else(|e| e)
}

/// An `InputError` of the package's own (an argument the facade never sees).
pub fn input_error(py: Python<'_>, message: String) -> PyErr {
    raise(py, Kind::Input.class_name(), &message, None, Vec::new())
}
