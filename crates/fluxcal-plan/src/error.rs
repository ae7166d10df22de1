//! What can stop a plan: a configuration that describes no usable session, a calibration that
//! does not belong to it, or a request the model cannot meet.

/// The planner's result type.
pub type Result<T, E = PlanError> = std::result::Result<T, E>;

/// Why no plan could be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// The lab configuration itself is invalid (the simulator's check).
    #[error(transparent)]
    Config(#[from] fluxcal_sim::SimError),
    /// The configuration is valid for the simulator but its sessions cannot be calibrated as
    /// planned (for example dwells too short to hold a plateau with a reference sample).
    #[error("{parameter} {reason}")]
    Unplannable {
        /// The configuration field, as a path (`turntable.dwell_s`).
        parameter: String,
        /// What is wrong and what to change.
        reason: String,
    },
    /// Fewer attitudes asked for than the nine-parameter fit needs.
    #[error(
        "{asked} attitudes in all: a plateau fit of nine parameters needs at least {needed} (one \
         plateau per attitude, more plateaus than parameters); ask for more attitudes (with fewer, \
         `fluxcal calibrate` fits every sample, moves included, which is not predicted)"
    )]
    TooFewAttitudes {
        /// Attitudes the session would have.
        asked: usize,
        /// The solver's minimum.
        needed: usize,
    },
    /// The candidate attitudes cannot hold the number asked for (each is used at most once).
    #[error(
        "{asked} new attitudes asked for but only {available} candidates on a {step_deg}° grid; \
         ask for fewer or use a finer candidate step"
    )]
    TooManyAttitudes {
        /// New attitudes asked for.
        asked: usize,
        /// Candidates available.
        available: usize,
        /// The candidate grid's step, degrees.
        step_deg: f64,
    },
    /// A probe of the configuration is missing from the calibration file given with `--from`.
    #[error(
        "probe {probe:?} of the configuration is not in the calibration file; give the calibration \
         of the session this configuration describes"
    )]
    ProbeNotCalibrated {
        /// The probe's name.
        probe: String,
    },
    /// The calibration file's entry cannot serve as the probe's approximate errors.
    #[error("probe {probe:?}: {reason}; plan from the nine-parameter calibration of the session")]
    UnusableCalibration {
        /// The probe's name.
        probe: String,
        /// Why.
        reason: String,
    },
    /// The attitudes do not determine the nine parameters of a probe (the information matrix is
    /// singular).
    #[error(
        "the attitudes do not determine the nine parameters of probe {probe:?} (the information \
         matrix is singular); spread the attitudes over more field directions"
    )]
    Undetermined {
        /// The probe's name.
        probe: String,
    },
    /// The planned session's temperatures cannot determine a probe's temperature terms: the
    /// thermal fit's gate would refuse them.
    #[error(
        "probe {probe:?}: {reason}; `fluxcal calibrate` would keep nine parameters. Widen \
         thermal.chamber (levels ≥ 10 °C apart, each running every attitude), or plan without the \
         thermal block"
    )]
    ThermalUndetermined {
        /// The probe's name.
        probe: String,
        /// What the temperatures lack.
        reason: String,
    },
    /// A planning option is outside its domain.
    #[error("{option} {reason}")]
    InvalidOption {
        /// The option.
        option: String,
        /// What it must be.
        reason: String,
    },
}
