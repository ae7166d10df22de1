//! The umbrella error: every crate's one error enum, so a program using `fluxcal` matches one
//! type (and reaches each crate's typed cause through it).

/// Any error of the fluxcal crates.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An error model is not a real sensor ([`fluxcal_model::ModelError`]).
    #[error(transparent)]
    Model(#[from] fluxcal_model::ModelError),
    /// A fit refused its input or its answer ([`fluxcal_solve::SolveError`]).
    #[error(transparent)]
    Solve(#[from] fluxcal_solve::SolveError),
    /// A calibration file could not be read, written or used ([`fluxcal_calfile::CalfileError`]).
    #[error(transparent)]
    Calfile(#[from] fluxcal_calfile::CalfileError),
    /// A session could not be prepared ([`fluxcal_prep::PrepareError`]).
    #[error(transparent)]
    Prepare(#[from] fluxcal_prep::PrepareError),
    /// A session or data file could not be read or written ([`fluxcal_read::SessionError`]).
    #[cfg(feature = "session")]
    #[error(transparent)]
    Read(#[from] fluxcal_read::SessionError),
    /// A simulation could not be run or written ([`fluxcal_sim::SimError`]).
    #[error(transparent)]
    Sim(#[from] fluxcal_sim::SimError),
    /// The probes could not be aligned ([`fluxcal_align::AlignError`]).
    #[error(transparent)]
    Align(#[from] fluxcal_align::AlignError),
    /// A session calibration stopped ([`crate::pipeline::PipelineError`]).
    #[error(transparent)]
    Pipeline(#[from] crate::pipeline::PipelineError),
    /// A calibration could not be applied ([`crate::apply::ApplyError`]).
    #[error(transparent)]
    Apply(#[from] crate::apply::ApplyError),
    /// A session's units cannot be right ([`crate::units_check::UnitsFault`]).
    #[error(transparent)]
    Units(#[from] crate::units_check::UnitsFault),
    /// Readings no working sensor gives ([`crate::readings_check::ReadingFault`]).
    #[error(transparent)]
    Readings(#[from] crate::readings_check::ReadingFault),
    /// Scale factors that share a factor no fluxgate shows ([`crate::scale_check::CommonScale`]).
    #[error(transparent)]
    CommonScale(#[from] crate::scale_check::CommonScale),
    /// A fit's rows are too correlated for an honest σ
    /// ([`crate::correlated_rows::CorrelatedRowsError`]).
    #[error(transparent)]
    CorrelatedRows(#[from] crate::correlated_rows::CorrelatedRowsError),
    /// No plan could be made ([`fluxcal_plan::PlanError`]).
    #[error(transparent)]
    Plan(#[from] fluxcal_plan::PlanError),
    /// A report could not be written ([`fluxcal_report::ReportError`]).
    #[cfg(feature = "report")]
    #[error(transparent)]
    Report(#[from] fluxcal_report::ReportError),
}

/// `std::result::Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl From<fluxcal_prep::ClockOffsetError> for Error {
    fn from(error: fluxcal_prep::ClockOffsetError) -> Self {
        Error::Prepare(error.into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_crate_error_converts_and_keeps_its_message() {
        let solve = fluxcal_solve::SolveError::TooFewSamples { n: 1, needed: 10 };
        let text = solve.to_string();
        let e: Error = solve.into();
        assert!(matches!(
            e,
            Error::Solve(fluxcal_solve::SolveError::TooFewSamples { n: 1, .. })
        ));
        assert_eq!(e.to_string(), text);
        assert!(text.starts_with("1 sample,"), "{text}");
        let e: Error = fluxcal_model::ModelError::NotOrthonormal.into();
        assert!(matches!(e, Error::Model(_)));
        let e: Error = fluxcal_prep::PrepareError::NoReference.into();
        assert!(matches!(
            e,
            Error::Prepare(fluxcal_prep::PrepareError::NoReference)
        ));
    }
}
